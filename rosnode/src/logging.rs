//! Logging: `tracing` events to standard error and to `/rosout`
//! (`rcl_interfaces/msg/Log`, as every `rcl` node does, so that `ros2 topic echo
//! /rosout` and rqt_console show them), at the level of `--log-level`.
//!
//! Events are queued from the moment [`init_tracing`] runs; [`Rosout::new`] makes
//! the publisher once the node exists and [`Rosout::run`] sends the queue (a
//! bounded one: when nobody drains it, the oldest are dropped, never the node
//! blocked).
//!
//! The DDS stack is kept quiet: RustDDS and ros2-client log every discovery event
//! at info, RustDDS warns about every datagram longer than 1500 bytes (`Message
//! size = N`: a fragmented model message, nothing wrong) and ros2-client warns
//! when `ROS_DISTRO` is unset (the nodes need no ROS 2 install). Only their errors
//! are shown, unless `RUST_LOG` says otherwise.

use std::fmt::Write as _;
use std::sync::{Mutex, OnceLock};

use msgs::{RosMessage, Time};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{Node, Publisher};
use serde::{Deserialize, Serialize};
use tokio::sync::mpsc;
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

use crate::topics::{publisher, TopicError};

/// `rcl_interfaces/msg/Log`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Log {
    /// When, on the system clock.
    pub stamp: Time,
    /// 10 debug, 20 info, 30 warn, 40 error, 50 fatal.
    pub level: u8,
    /// The logger: the node's name.
    pub name: String,
    /// The message, with its fields.
    pub msg: String,
    /// The source file.
    pub file: String,
    /// The module (`rcl`: the function).
    pub function: String,
    /// The source line.
    pub line: u32,
}
impl ros2_client::Message for Log {}
impl RosMessage for Log {
    const PACKAGE: &'static str = "rcl_interfaces";
    const NAME: &'static str = "Log";
}

/// Events waiting for `/rosout`, at most this many.
const QUEUE: usize = 1000;

/// One event, before it has a node name.
#[derive(Debug)]
struct Record {
    stamp: Time,
    level: u8,
    msg: String,
    file: String,
    function: String,
    line: u32,
}

struct Queue {
    tx: mpsc::Sender<Record>,
    rx: Mutex<Option<mpsc::Receiver<Record>>>,
}

fn queue() -> &'static Queue {
    static Q: OnceLock<Queue> = OnceLock::new();
    Q.get_or_init(|| {
        let (tx, rx) = mpsc::channel(QUEUE);
        Queue {
            tx,
            rx: Mutex::new(Some(rx)),
        }
    })
}

/// The `tracing` directive for a ROS level name (debug, info, warn, error,
/// fatal; any case), `None` for another word.
pub fn level_directive(level: &str) -> Option<&'static str> {
    match level.to_ascii_lowercase().as_str() {
        "debug" => Some("debug"),
        "info" => Some("info"),
        "warn" | "warning" => Some("warn"),
        "error" | "fatal" => Some("error"),
        _ => None,
    }
}

/// The levels a node logs at (`RosArgs::log_levels`: `--log-level` as `rcl`
/// reads it).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LogLevels {
    /// The node's logger name (rcl's: namespace as dots, then the node).
    pub logger: String,
    /// The node's level (ROS severity name); `None`: info.
    pub node: Option<String>,
    /// Levels of the DDS stack's loggers by `tracing` target (`rustdds`,
    /// `ros2_client`); those not named log errors only.
    pub stack: Vec<(String, String)>,
}

impl LogLevels {
    /// Only the node's level (`--log-level LEVEL`).
    pub fn node(level: Option<&str>) -> Self {
        Self {
            node: level.map(str::to_string),
            ..Self::default()
        }
    }
}

/// The filter: `RUST_LOG` if set, otherwise the node's level for everything, the
/// DDS stack at errors unless named. An unknown level is an error naming it.
pub fn filter_directives(levels: &LogLevels) -> Result<String, String> {
    let directive = |l: &str| {
        level_directive(l)
            .ok_or_else(|| format!("--log-level {l:?}: not one of debug, info, warn, error, fatal"))
    };
    let node = match &levels.node {
        None => "info",
        Some(l) => directive(l)?,
    };
    let mut out = node.to_string();
    for target in ["rustdds", "ros2_client"] {
        let level = match levels.stack.iter().find(|(t, _)| t == target) {
            Some((_, l)) => directive(l)?,
            None => "error",
        };
        out.push_str(&format!(",{target}={level}"));
    }
    Ok(out)
}

/// Logs to standard error (colours only on a terminal) and queues every event for
/// `/rosout`, at `levels` ([`filter_directives`]; an unknown level is an error
/// naming it).
pub fn init_tracing(levels: &LogLevels) -> Result<(), String> {
    let directives = filter_directives(levels)?;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(directives));
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(fmt)
        .with(RosoutLayer)
        .try_init();
    Ok(())
}

/// Queues events for `/rosout`; events of the DDS stack stay out (publishing them
/// would log again).
struct RosoutLayer;

impl<S: Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let meta = event.metadata();
        let target = meta.target();
        if target.starts_with("rustdds") || target.starts_with("ros2_client") {
            return;
        }
        let mut text = Text::default();
        event.record(&mut text);
        let record = Record {
            stamp: Time::now(),
            level: ros_level(*meta.level()),
            msg: text.finish(),
            file: meta.file().unwrap_or_default().to_string(),
            function: meta.module_path().unwrap_or(target).to_string(),
            line: meta.line().unwrap_or(0),
        };
        // Full: nobody is draining (yet); drop rather than block the node.
        let _ = queue().tx.try_send(record);
    }
}

fn ros_level(level: Level) -> u8 {
    match level {
        Level::TRACE | Level::DEBUG => 10,
        Level::INFO => 20,
        Level::WARN => 30,
        Level::ERROR => 40,
    }
}

/// The message, then `key=value` for the other fields, like the terminal shows.
#[derive(Default)]
struct Text {
    message: String,
    fields: String,
}

impl Text {
    fn finish(self) -> String {
        if self.fields.is_empty() {
            self.message
        } else if self.message.is_empty() {
            self.fields.trim_start().to_string()
        } else {
            format!("{}{}", self.message, self.fields)
        }
    }
}

impl Visit for Text {
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.message = value.to_string();
        } else {
            let _ = write!(self.fields, " {}={value:?}", field.name());
        }
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.message = format!("{value:?}");
        } else {
            let _ = write!(self.fields, " {}={value:?}", field.name());
        }
    }
}

/// The DDS topic of `/parameter_events`.
pub const PARAMETER_EVENTS_TOPIC: &str = "rt/parameter_events";

/// `rcl`'s `/parameter_events` QoS (`rmw_qos_profile_parameter_events`):
/// reliable, volatile, keep-last 1000. ros2-client's writer (made with every
/// node) is transient-local, depth 1: next to rclpy's volatile writers that
/// made `ros2 topic echo /parameter_events` fall back to volatile with a
/// warning. Given to the participant for that topic (`security::context`).
pub fn parameter_events_qos() -> ros2_client::dds::rustdds::QosPolicies {
    use ros2_client::dds::rustdds::{policy, Duration, QosPolicyBuilder};
    QosPolicyBuilder::new()
        .reliability(policy::Reliability::Reliable {
            max_blocking_time: Duration::ZERO,
        })
        .durability(policy::Durability::Volatile)
        .history(policy::History::KeepLast { depth: 1000 })
        .build()
}

/// `rcl`'s `/rosout` QoS (`rcl_qos_profile_rosout_default`, rcl 9.2): reliable,
/// transient-local, keep-last 1000, lifespan 10 s: a late reader gets the lines
/// of the last 10 s, no older (the writer drops expired lines from its
/// history: RustDDS patch 10).
pub fn rosout_qos() -> ros2_client::qos::QosProfile {
    msgs::qos::ros_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1000 })
        .lifespan(Some(ROSOUT_LIFESPAN))
}

/// The lifespan of a `/rosout` line (`rcl`'s).
pub const ROSOUT_LIFESPAN: std::time::Duration = std::time::Duration::from_secs(10);

/// The `/rosout` publisher of one node.
pub struct Rosout {
    name: String,
    publisher: Publisher<Log>,
    rx: mpsc::Receiver<Record>,
}

impl Rosout {
    /// The publisher ([`rosout_qos`]: `rcl`'s, lifespan 10 s), logging as
    /// `name` (rcl's logger name: the node's name, with its namespace as dots).
    /// `None` when the queue was taken already.
    pub fn new(node: &mut Node, name: &str) -> Result<Option<Self>, TopicError> {
        let Some(rx) = queue().rx.lock().ok().and_then(|mut r| r.take()) else {
            return Ok(None);
        };
        let publisher = publisher::<Log>(node, "/rosout", rosout_qos())?;
        Ok(Some(Self {
            name: name.to_string(),
            publisher,
            rx,
        }))
    }

    /// Publishes the queued events as they come, until dropped.
    pub async fn run(mut self) {
        while let Some(r) = self.rx.recv().await {
            let log = Log {
                stamp: r.stamp,
                level: r.level,
                name: self.name.clone(),
                msg: r.msg,
                file: r.file,
                function: r.function,
                line: r.line,
            };
            // A full send window drops the line: logging must never stall the node.
            let _ = self.publisher.publish(log);
        }
    }
}

/// rcl's logger name of a node: `/ns/sub` + `node` → `ns.sub.node`.
pub fn logger_name(namespace: &str, node: &str) -> String {
    let ns: Vec<&str> = namespace.split('/').filter(|s| !s.is_empty()).collect();
    if ns.is_empty() {
        node.to_string()
    } else {
        format!("{}.{node}", ns.join("."))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_levels_and_logger_names() {
        assert_eq!(level_directive("WARN"), Some("warn"));
        assert_eq!(level_directive("fatal"), Some("error"));
        assert_eq!(level_directive("loud"), None);
        assert!(init_tracing(&LogLevels::node(Some("loud")))
            .unwrap_err()
            .contains("loud"));
        assert_eq!(logger_name("/", "operator_node"), "operator_node");
        assert_eq!(logger_name("/lab/a", "op"), "lab.a.op");
        assert_eq!(
            filter_directives(&LogLevels::node(Some("debug"))).unwrap(),
            "debug,rustdds=error,ros2_client=error"
        );
        let named = LogLevels {
            logger: "op".into(),
            node: None,
            stack: vec![("rustdds".into(), "WARN".into())],
        };
        assert_eq!(
            filter_directives(&named).unwrap(),
            "info,rustdds=warn,ros2_client=error"
        );
    }

    #[test]
    fn events_are_queued_with_their_fields() {
        init_tracing(&LogLevels::node(Some("info"))).unwrap();
        tracing::info!(revision = 3, "model published");
        tracing::debug!("not at info");
        let mut rx = queue().rx.lock().unwrap().take().unwrap();
        let r = rx.try_recv().unwrap();
        assert_eq!(r.level, 20);
        assert_eq!(r.msg, "model published revision=3");
        assert!(r.file.ends_with("logging.rs"), "{}", r.file);
        assert!(rx.try_recv().is_err(), "the debug event passed the filter");
    }
}
