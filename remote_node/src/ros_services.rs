//! The remote's ROS 2 services (binary side): its parameters for `ros2 param` and
//! the `std_srvs/srv/Trigger` services `~/hold` and `~/release`.

use anyhow::{anyhow, Result};
use remote_node::{Mode, Nanos, RemoteController, RemoteParams, Settings};
use rosnode::param_table::ParamTable;
use rosnode::Parameters;
use serde_yaml_ng::Value;

/// The Trigger services, in the order [`handle`] takes them.
pub const TRIGGERS: &[&str] = &["hold", "release"];

/// Every parameter in effect, dynamic as the controller says.
pub fn table(params: &RemoteParams) -> Result<ParamTable> {
    let Value::Mapping(flat) = serde_yaml_ng::to_value(params)? else {
        return Err(anyhow!("parameters are not a mapping"));
    };
    let values = flat
        .into_iter()
        .filter_map(|(k, v)| Some((k.as_str()?.to_string(), v)))
        .collect();
    Ok(ParamTable::declare(
        &values,
        RemoteController::DYNAMIC_PARAMETERS,
        describe,
    ))
}

fn describe(name: &str) -> String {
    match name {
        "heartbeat_timeout" => "seconds without a heartbeat before the link counts as lost",
        "resume_delay" => "seconds of steady heartbeat before teleop resumes after a loss",
        "resume_policy" => "teleop (switch back at once) or finish (complete the motion first)",
        "command_timeout" => {
            "seconds after which a teleop command is stale: the arm comes to rest on its pose"
        }
        _ => "see config/remote_node.yaml",
    }
    .to_string()
}

/// The node's check of a parameter change: the whole set must validate.
pub fn validate(p: &Parameters) -> std::result::Result<Settings, String> {
    let params: RemoteParams = p.parse().map_err(|e| e.to_string())?;
    params.validate().map_err(|e| e.to_string())
}

/// What a Trigger call did: success, a one-line message.
pub fn handle(name: &str, controller: &mut RemoteController, now: Nanos) -> (bool, String) {
    match name {
        "hold" => {
            let was = controller.mode();
            controller.hold(now);
            (
                true,
                format!("holding position (was {was:?}) until ~/release"),
            )
        }
        "release" if !controller.held() => (false, "not held".into()),
        "release" => {
            controller.release(now);
            let next = if controller.mode() == Mode::Hold {
                "teleop once the heartbeat is steady"
            } else {
                "running"
            };
            (true, format!("released: {next}"))
        }
        other => (false, format!("unknown service {other}")),
    }
}
