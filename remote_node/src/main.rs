//! `remote_node`: the teleoperated side on ROS 2.
//!
//! Start-up (parameters) then one loop: a `select!` over the five subscriptions,
//! a timer at the controller's `poll_timeout()` and the shutdown signal.
//! Everything that decides anything is in the library's [`RemoteController`];
//! this file turns messages into its calls and its outputs into messages and log
//! lines.
//!
//! ```text
//! remote_node [--heartbeat-timeout S] [--control-rate HZ] [--command-mode M] …
//!             [--ros-args -p name:=value -r from:=to --params-file FILE --log-level L]
//! ```
//! Every failure to start is one line on stderr, `remote_node: error: …`, exit 1.

mod link;
mod model_file;
mod plan_markers;
mod ros_services;

use std::path::PathBuf;

use anyhow::{anyhow, Result};
use clap::Parser;
use remote_node::{CommandMode, Generation, RemoteParams, ResumePolicy, Settings};
use rosnode::{ParamSource, Parameters, RosArgs};
use serde_yaml_ng::Value;

/// Command-line flags; each overrides the parameter of the same name.
#[derive(Parser, Debug)]
#[command(
    name = "remote_node",
    version,
    about = "Tracks the operator, or finishes the task with the learned HSMM when the heartbeat times out"
)]
struct Cli {
    /// Seconds without a heartbeat before the link counts as lost (`heartbeat_timeout`).
    #[arg(long)]
    heartbeat_timeout: Option<f64>,
    /// Control ticks per second (`control_rate`).
    #[arg(long)]
    control_rate: Option<f64>,
    /// `position` or `velocity` (`command_mode`).
    #[arg(long, value_parser = parse_enum::<CommandMode>)]
    command_mode: Option<CommandMode>,
    /// `teleop` or `finish` (`resume_policy`).
    #[arg(long, value_parser = parse_enum::<ResumePolicy>)]
    resume_policy: Option<ResumePolicy>,
    /// `stochastic` or `deterministic` (`generation`).
    #[arg(long, value_parser = parse_enum::<Generation>)]
    generation: Option<Generation>,
    /// End state to finish in, −1 to infer it (`goal`).
    #[arg(long, allow_negative_numbers = true)]
    goal: Option<i64>,
    /// Seed of the generator (`seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// A ROS 2 parameter file, read before those given after `--ros-args`.
    #[arg(long)]
    params_file: Vec<PathBuf>,
    /// Print the parameters in effect as a ROS 2 parameter file and exit.
    #[arg(long)]
    print_parameters: bool,
}

fn parse_enum<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    serde_yaml_ng::from_value(Value::String(text.to_string())).map_err(|e| e.to_string())
}

const NODE_NAME: &str = "remote_node";

fn main() {
    rosnode::exit_on_error(NODE_NAME, run());
}

fn run() -> Result<()> {
    let (own, ros) = rosnode::split_args(std::env::args())?;
    let cli = Cli::parse_from(own);
    rosnode::init_tracing(&ros.log_levels(NODE_NAME)).map_err(|e| anyhow!(e))?;
    let node_name = ros.node_name.clone().unwrap_or_else(|| NODE_NAME.into());
    let (params, settings) = parameters(&cli, &ros, &node_name)?;
    if cli.print_parameters {
        print!("{}", serde_yaml_ng::to_string(&printable(&params)?)?);
        return Ok(());
    }
    let domain_id = rosnode::domain_id_from_env()?;
    let security = rosnode::security::from_env(ros.enclave.as_deref())?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    // Ctrl-C / SIGTERM from now on end the node cleanly, during start-up too.
    rosnode::install_shutdown_signal(&runtime)?;
    let context = rosnode::security::context(domain_id, &security)
        .map_err(|e| anyhow!("cannot join DDS domain {domain_id}: {e}"))?;
    let namespace = ros.namespace.clone().unwrap_or_else(|| "/".into());
    let (mut node, surface, param_changes, triggers) = rosnode::surface::open(
        &context,
        &namespace,
        &node_name,
        ros_services::table(&params)?,
        Box::new(|p: &Parameters| ros_services::validate(p).map(|_| ())),
        ros_services::TRIGGERS,
    )?;
    // The model topic on a DDS participant of its own: a participant receives on
    // one event-loop thread, and reassembling a multi-megabyte model message
    // there must not hold up the heartbeat.
    let model_context = rosnode::security::context(domain_id, &security)
        .map_err(|e| anyhow!("cannot join DDS domain {domain_id}: {e}"))?;
    // A hidden node (`/_<name>_models`): `ros2 node list` and `ros2 param list`
    // skip it, so it needs no parameter services; its few endpoints keep a
    // restart's discovery short over a thin uplink (docs/chaos.md).
    let mut model_node =
        rosnode::surface::open_hidden(&model_context, &namespace, &format!("{node_name}_models"))?;
    // No ros2-client spinner: our services need none, and its /clock reader
    // would be listed under no node (`_NODE_NAME_UNKNOWN_`).
    let result = runtime.block_on(async {
        let work = link::serve(
            &mut node,
            &mut model_node,
            &params,
            settings,
            domain_id,
            param_changes,
            &triggers,
        );
        surface.serve(&triggers, work).await
    });
    // Servers before the node and the participant (else RustDDS logs "Cannot
    // remove Reader GUID" for each of their endpoints); the runtime goes with a
    // bounded wait, so a model preparation still running on a blocking thread
    // (cancelled, it stops at its next stage) never holds up SIGTERM.
    drop(triggers);
    drop(model_node);
    rosnode::shut_down(node, runtime, context);
    drop(model_context);
    result
}

/// Files, `-p` overrides, clap flags (strongest), remapping: one `Settings`.
fn parameters(cli: &Cli, ros: &RosArgs, node_name: &str) -> Result<(RemoteParams, Settings)> {
    let mut sources: Vec<ParamSource> = cli
        .params_file
        .iter()
        .cloned()
        .map(ParamSource::File)
        .collect();
    sources.extend(ros.params.iter().cloned());
    let mut p = Parameters::load_sources(node_name, &sources)?;
    rosnode::take_use_sim_time(&mut p)?;
    let number = |x: f64| Value::Number(x.into());
    for (name, value) in [
        ("heartbeat_timeout", cli.heartbeat_timeout),
        ("control_rate", cli.control_rate),
    ] {
        if let Some(v) = value {
            p.set(name, number(v));
        }
    }
    if let Some(m) = &cli.command_mode {
        p.set("command_mode", serde_yaml_ng::to_value(m)?);
    }
    if let Some(m) = &cli.resume_policy {
        p.set("resume_policy", serde_yaml_ng::to_value(m)?);
    }
    if let Some(m) = &cli.generation {
        p.set("generation", serde_yaml_ng::to_value(m)?);
    }
    if let Some(g) = cli.goal {
        p.set("goal", Value::Number(g.into()));
    }
    if let Some(s) = cli.seed {
        p.set("seed", Value::Number(s.into()));
    }
    let mut params: RemoteParams = p.parse()?;
    for topic in [
        &mut params.joint_states_topic,
        &mut params.joint_command_topic,
        &mut params.model_topic,
        &mut params.heartbeat_topic,
        &mut params.teleop_command_topic,
        &mut params.goal_topic,
        &mut params.goal_name_topic,
        &mut params.status_topic,
        &mut params.markers_topic,
    ] {
        *topic = ros.remap(topic);
    }
    let settings = params.validate()?;
    Ok((params, settings))
}

/// The parameters as a ROS 2 parameter file holds them (dotted names nested).
fn printable(params: &RemoteParams) -> Result<Value> {
    use serde_yaml_ng::Mapping;
    let Value::Mapping(flat) = serde_yaml_ng::to_value(params)? else {
        return Err(anyhow!("parameters are not a mapping"));
    };
    let mut nested = Mapping::new();
    for (key, value) in flat {
        let key = key.as_str().unwrap_or_default().to_string();
        match key.split_once('.') {
            Some((group, name)) => {
                let entry = nested
                    .entry(Value::from(group))
                    .or_insert_with(|| Value::Mapping(Mapping::new()));
                let map = entry.as_mapping_mut().ok_or_else(|| anyhow!("{key}"))?;
                map.insert(Value::from(name), value);
            }
            None => {
                nested.insert(Value::from(key), value);
            }
        }
    }
    let mut node = Mapping::new();
    node.insert(Value::from("ros__parameters"), Value::Mapping(nested));
    let mut top = Mapping::new();
    top.insert(Value::from(NODE_NAME), Value::Mapping(node));
    Ok(Value::Mapping(top))
}
