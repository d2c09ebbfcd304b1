//! Shared by the example binaries: choosing a message type by its ROS name at run
//! time, and JSON ↔ message (the serde field names are the `.msg` field names).

use msgs::RosMessage;

/// Something to do with one message type, chosen at run time.
pub trait WithType {
    /// What the action returns.
    type Output;
    /// Runs the action for the message type `M`.
    fn run<M: RosMessage + Send + 'static>(self) -> Self::Output;
}

/// Runs `action` for the type named `name` (`sensor_msgs/JointState` or
/// `sensor_msgs/msg/JointState`); `None` for an unknown name.
pub fn with_type<A: WithType>(name: &str, action: A) -> Option<A::Output> {
    let name = name.replace("/msg/", "/");
    Some(match name.as_str() {
        "builtin_interfaces/Time" => action.run::<msgs::Time>(),
        "builtin_interfaces/Duration" => action.run::<msgs::Duration>(),
        "std_msgs/Header" => action.run::<msgs::Header>(),
        "std_msgs/Bool" => action.run::<msgs::Bool>(),
        "std_msgs/Int32" => action.run::<msgs::Int32>(),
        "sensor_msgs/JointState" => action.run::<msgs::JointState>(),
        "trajectory_msgs/JointTrajectory" => action.run::<msgs::JointTrajectory>(),
        "trajectory_msgs/JointTrajectoryPoint" => action.run::<msgs::JointTrajectoryPoint>(),
        "baxter_core_msgs/JointCommand" => action.run::<msgs::JointCommand>(),
        "hsmm_msgs/HsmmModel" => action.run::<msgs::HsmmModel>(),
        "hsmm_msgs/RemoteStatus" => action.run::<msgs::RemoteStatus>(),
        _ => return None,
    })
}

/// Hex digits of `bytes`.
#[allow(dead_code)]
pub fn to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Bytes of a hex string.
#[allow(dead_code)]
pub fn from_hex(hex: &str) -> Result<Vec<u8>, String> {
    if !hex.len().is_multiple_of(2) {
        return Err("odd number of hex digits".into());
    }
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).map_err(|e| e.to_string()))
        .collect()
}

/// A QoS profile of `msgs::qos` by name: `default`, `latched`, `humble` (what
/// `ros2 topic pub` uses on Humble), `sensor`, `command`.
#[allow(dead_code)]
pub fn qos_by_name(name: &str) -> Option<ros2_client::QosProfile> {
    Some(match name {
        "default" => msgs::qos::ros_default(),
        "latched" => msgs::qos::latched(),
        "humble" => msgs::qos::humble_topic_pub(),
        "sensor" => msgs::qos::sensor(),
        "command" => msgs::qos::command(),
        _ => return None,
    })
}

/// Resolves on SIGINT or SIGTERM, so that the caller can drop its DDS entities and
/// peers see them leave.
#[allow(dead_code)]
pub async fn shutdown_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    match signal(SignalKind::terminate()) {
        Ok(mut term) => {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
        }
        Err(_) => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

/// Prints one JSON line on stdout and flushes it (the test reads it at once).
#[allow(dead_code)]
pub fn emit(value: serde_json::Value) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{value}");
    let _ = out.flush();
}
