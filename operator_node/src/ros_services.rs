//! The operator's ROS 2 services (binary side): its parameters for `ros2 param`
//! and the `std_srvs/srv/Trigger` services `~/save`, `~/reset`,
//! `~/start_recording`, `~/stop_recording` (and `~/learn_bag`, answered by
//! `bag_service`).

use std::path::Path;

use anyhow::{anyhow, Result};
use operator_node::persist;
use operator_node::{Config, OperatorSession, Settings, Start};
use rosnode::param_table::ParamTable;
use rosnode::Parameters;
use serde_yaml_ng::Value;

/// The Trigger services, in the order [`handle`] takes them.
/// (`learn_bag` last: [`crate::bag_service`] answers it.)
pub const TRIGGERS: &[&str] = &[
    "save",
    "reset",
    "start_recording",
    "stop_recording",
    crate::bag_service::NAME,
];

/// Every parameter in effect, dynamic as the session says.
pub fn table(config: &Config) -> Result<ParamTable> {
    let Value::Mapping(flat) = serde_yaml_ng::to_value(config)? else {
        return Err(anyhow!("parameters are not a mapping"));
    };
    let values = flat
        .into_iter()
        .filter_map(|(k, v)| Some((k.as_str()?.to_string(), v)))
        .collect();
    Ok(ParamTable::declare(
        &values,
        OperatorSession::DYNAMIC_PARAMETERS,
        describe,
    ))
}

fn describe(name: &str) -> String {
    match name {
        "model_publish_rate" => "largest rate of model publications while a demonstration runs (Hz; 0: only at its end)",
        "teleop_rate" => "largest rate of /teleop/command (Hz; 0: none)",
        "warn_interval" => "seconds between two warnings about the same kind of bad input",
        "lambda" => "DP-means distance threshold (rad); the model file records it: restart with --fresh to change it",
        "gamma" => "covariance regulariser (rad^2); the model file records it",
        "dt" => "the model's sampling period (s)",
        "joints" => "the operator arm's joints, the model's dimensions",
        "model_file" => "where the model is saved and resumed from",
        "learn_bag.file" => "the MCAP recording ~/learn_bag learns from (set it, then call the service)",
        "learn_bag.joint_states_topic" => "its joint-state topic (empty: topics.joint_states)",
        "learn_bag.recording_topic" => "its recording-gate topic (empty: topics.recording)",
        "learn_bag.demonstration_topic" => "its trajectory topic (empty: topics.demonstration)",
        _ => "see config/operator_node.yaml",
    }
    .to_string()
}

/// The node's check of a parameter change: the whole set must validate.
pub fn validate(p: &Parameters) -> std::result::Result<Settings, String> {
    let config: Config = p.parse().map_err(|e| e.to_string())?;
    config.validate().map_err(|e| e.to_string())
}

/// What a Trigger call did: success, a one-line message.
pub fn handle(name: &str, session: &mut OperatorSession, path: &Path, now: u64) -> (bool, String) {
    match name {
        "save" => match session.model() {
            None => (false, "no model yet: nothing to save".into()),
            Some(model) => match persist::save_atomic(path, &model.to_json()) {
                Ok(()) => (
                    true,
                    format!("saved revision {} to {}", model.revision, path.display()),
                ),
                Err(e) => (false, format!("cannot save to {}: {e}", path.display())),
            },
        },
        "reset" => reset(session, path, now),
        "start_recording" | "stop_recording" => {
            let on = name == "start_recording";
            let before = session.stats().demonstrations;
            session.handle_recording(now, on);
            if on {
                (
                    true,
                    "recording: the next arm motion is a demonstration".into(),
                )
            } else if session.stats().demonstrations > before {
                let revision = session.revision();
                (
                    true,
                    format!("demonstration ended: the model is at revision {revision}"),
                )
            } else {
                (
                    true,
                    "recording stopped (no demonstration was learned)".into(),
                )
            }
        }
        other => (false, format!("unknown service {other}")),
    }
}

/// `~/reset`: a new, empty model with a new id; the old file is kept aside as
/// `<file>.prev-<time>`. Refused while a demonstration runs.
fn reset(session: &mut OperatorSession, path: &Path, now: u64) -> (bool, String) {
    if session.in_demonstration() {
        return (false, "a demonstration is running: stop it first".into());
    }
    let kept = if path.exists() {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        match persist::set_aside(path, "prev", secs) {
            Ok(p) => Some(p),
            Err(e) => return (false, format!("cannot move {} aside: {e}", path.display())),
        }
    } else {
        None
    };
    let model_id = operator_node::new_model_id(&mut rand::rng());
    match OperatorSession::new(
        session.settings().clone(),
        Start::Fresh {
            model_id: model_id.clone(),
        },
        now,
    ) {
        Ok(fresh) => {
            *session = fresh;
            let kept = kept.map_or("no file to keep".into(), |p| {
                format!("the old file kept as {}", p.display())
            });
            (true, format!("new model {model_id}; {kept}"))
        }
        Err(e) => (false, format!("cannot start a new model: {e}")),
    }
}
