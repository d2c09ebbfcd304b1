//! `operator_node`: the operator side of the teleoperation link on ROS 2.
//!
//! Start-up (parameters, the model file) then one loop: a `select!` over the three
//! subscriptions, a timer at the session's `poll_timeout()` and the shutdown
//! signal. Everything that decides anything is in the library's
//! [`OperatorSession`]; this file turns messages into its calls and its outputs
//! into messages and file writes. The writes run on the saver's thread
//! ([`persist::Saver`]); a model is published when its save has finished
//! ([`persist::PublishGate`]), so the loop never waits for the disk.
//!
//! ```text
//! operator_node [--fresh] [--model-file F] [--lambda L] … [--ros-args -p name:=value
//!               -r from:=to --params-file FILE --log-level LEVEL]
//! ```
//! Every failure to start is one line on stderr, `operator_node: error: …`, exit 1.

mod ros_services;

use rosnode::topics::{non_blocking, publisher, subscription};
use std::path::{Path, PathBuf};
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context as _, Result};
use clap::Parser;
use futures::StreamExt;
use hsmm::Model;
use msgs::qos;
use msgs::{Bool, Header, HsmmModel, Int32, JointState, JointTrajectory, StdString, Time};
use operator_node::persist::{self, Decision, PublishGate, SaveDone, Saver};
use operator_node::{trajectory, Config, GoalNamed, OperatorSession, Output, Settings, Start};
use rand::SeedableRng;
use ros2_client::{Node, Publisher, WriteError};
use rosnode::{ParamSource, Parameters, RosArgs};
use serde_yaml_ng::Value;
use tracing::{debug, error, info, warn};

/// Command-line flags; each overrides the parameter of the same name.
#[derive(Parser, Debug)]
#[command(
    name = "operator_node",
    version,
    about = "Learns the HSMM online from the operator arm and publishes it when it changes"
)]
struct Cli {
    /// Start from scratch: an existing model file is kept aside (parameter `fresh`).
    #[arg(long)]
    fresh: bool,
    /// Model file (parameter `model_file`).
    #[arg(long)]
    model_file: Option<String>,
    /// DP-means distance threshold λ (parameter `lambda`).
    #[arg(long, allow_negative_numbers = true)]
    lambda: Option<f64>,
    /// Covariance regulariser γ (parameter `gamma`).
    #[arg(long, allow_negative_numbers = true)]
    gamma: Option<f64>,
    /// Sampling period of the model, seconds (parameter `dt`).
    #[arg(long, allow_negative_numbers = true)]
    dt: Option<f64>,
    /// Operator joints, comma-separated (parameter `joints`).
    #[arg(long, value_delimiter = ',')]
    joints: Option<Vec<String>>,
    /// Turn automatic segmentation by motion off (parameter `segmentation.enabled`).
    #[arg(long)]
    no_auto_segmentation: bool,
    /// Seed of the model-id generator (parameter `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// A ROS 2 parameter file, read before those given after `--ros-args`.
    #[arg(long)]
    params_file: Vec<PathBuf>,
    /// Print the parameters in effect as YAML and exit.
    #[arg(long)]
    print_parameters: bool,
}

const NODE_NAME: &str = "operator_node";

fn main() {
    rosnode::exit_on_error(NODE_NAME, run());
}

fn run() -> Result<()> {
    let (own, ros) = rosnode::split_args(std::env::args())?;
    let cli = Cli::parse_from(own);
    rosnode::init_tracing(&ros.log_levels(NODE_NAME)).map_err(|e| anyhow!(e))?;
    let node_name = ros.node_name.clone().unwrap_or_else(|| NODE_NAME.into());
    let (config, settings) = parameters(&cli, &ros, &node_name)?;
    if cli.print_parameters {
        print!("{}", serde_yaml_ng::to_string(&printable(&config)?)?);
        return Ok(());
    }
    let domain_id = rosnode::domain_id_from_env()?;
    let security = rosnode::security::from_env(ros.enclave.as_deref())?;
    let home = std::env::var_os("HOME").map(PathBuf::from);
    let path = settings.model_path(home.as_deref());
    match persist::remove_stale_temps(&path) {
        Ok(removed) => {
            for file in removed {
                info!(file = %file.display(), "removed the temporary file of an interrupted save");
            }
        }
        Err(e) => warn!(file = %path.display(), "cannot clean up temporary files: {e}"),
    }
    let start = start_from_file(&path, &settings)?;

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let context = rosnode::security::context(domain_id, &security)
        .map_err(|e| anyhow!("cannot join DDS domain {domain_id}: {e}"))?;
    let namespace = ros.namespace.clone().unwrap_or_else(|| "/".into());
    let (mut node, surface, param_changes, triggers) = rosnode::surface::open(
        &context,
        &namespace,
        &node_name,
        ros_services::table(&config)?,
        Box::new(|p: &Parameters| ros_services::validate(p).map(|_| ())),
        ros_services::TRIGGERS,
    )?;
    // No ros2-client spinner: our parameter services need none, and its /clock
    // reader would be listed under no node (`_NODE_NAME_UNKNOWN_`).
    let result = runtime.block_on(async {
        let work = serve(
            &mut node,
            settings,
            start,
            &path,
            domain_id,
            param_changes,
            &triggers,
        );
        surface.serve(&triggers, work).await
    });
    // Servers before the node and the participant (else RustDDS logs "Cannot
    // remove Reader GUID" for each of their endpoints).
    drop(triggers);
    rosnode::shut_down(node, runtime, context);
    result
}

/// Files, `-p` overrides, clap flags (strongest), remapping: one `Settings`.
fn parameters(cli: &Cli, ros: &RosArgs, node_name: &str) -> Result<(Config, Settings)> {
    let mut sources: Vec<ParamSource> = cli
        .params_file
        .iter()
        .cloned()
        .map(ParamSource::File)
        .collect();
    sources.extend(ros.params.iter().cloned());
    let mut p = Parameters::load_sources(node_name, &sources)?;
    rosnode::take_use_sim_time(&mut p)?;
    let f = |x: f64| Value::Number(x.into());
    if cli.fresh {
        p.set("fresh", Value::Bool(true));
    }
    if let Some(m) = &cli.model_file {
        p.set("model_file", Value::String(m.clone()));
    }
    for (name, value) in [("lambda", cli.lambda), ("gamma", cli.gamma), ("dt", cli.dt)] {
        if let Some(v) = value {
            p.set(name, f(v));
        }
    }
    if let Some(j) = &cli.joints {
        p.set(
            "joints",
            Value::Sequence(j.iter().cloned().map(Value::String).collect()),
        );
    }
    if cli.no_auto_segmentation {
        p.set("segmentation.enabled", Value::Bool(false));
    }
    if let Some(s) = cli.seed {
        p.set("seed", Value::Number(s.into()));
    }
    let mut config: Config = p.parse()?;
    for topic in config.topics_mut() {
        *topic = ros.remap(topic);
    }
    let settings = config.validate()?;
    Ok((config, settings))
}

/// The parameters as a ROS 2 parameter file holds them (dotted names nested).
fn printable(c: &Config) -> Result<Value> {
    use serde_yaml_ng::Mapping;
    let Value::Mapping(flat) = serde_yaml_ng::to_value(c)? else {
        return Err(anyhow!("parameters are not a mapping"));
    };
    let mut params = Mapping::new();
    for (key, value) in flat {
        let key = key.as_str().unwrap_or_default().to_string();
        let mut map = &mut params;
        let mut parts: Vec<&str> = key.split('.').collect();
        let last = parts.pop().unwrap_or_default();
        for part in parts {
            let entry = map
                .entry(Value::from(part))
                .or_insert_with(|| Value::Mapping(Mapping::new()));
            map = entry.as_mapping_mut().ok_or_else(|| anyhow!("{key}"))?;
        }
        map.insert(Value::from(last), value);
    }
    let mut node = Mapping::new();
    node.insert(Value::from("ros__parameters"), Value::Mapping(params));
    let mut top = Mapping::new();
    top.insert(Value::from(NODE_NAME), Value::Mapping(node));
    Ok(Value::Mapping(top))
}

/// Loads the model file and decides how learning starts (see `persist`).
fn start_from_file(path: &Path, settings: &Settings) -> Result<Start> {
    let loaded = persist::load(path, settings);
    let decision =
        persist::decide(loaded, settings.fresh).map_err(|e| anyhow!("{}", e.one_line()))?;
    Ok(match decision {
        Decision::Resume(model) => {
            info!(
                file = %path.display(),
                model_id = %rosnode::escape(&model.model_id),
                revision = model.revision,
                states = model.state_count(),
                "resuming learning from the saved model"
            );
            Start::Resume(model)
        }
        Decision::Fresh | Decision::FreshSetAside(_) => {
            if let Decision::FreshSetAside(kind) = decision {
                let secs = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs());
                let moved = persist::set_aside(path, kind, secs).with_context(|| {
                    format!("cannot move the model file {} aside", path.display())
                })?;
                warn!(file = %path.display(), kept_as = %moved.display(), "starting fresh; the old model file was kept aside");
            }
            let model_id = match settings.seed {
                Some(seed) => {
                    operator_node::new_model_id(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
                }
                None => operator_node::new_model_id(&mut rand::rng()),
            };
            info!(file = %path.display(), %model_id, "learning from scratch");
            Start::Fresh { model_id }
        }
    })
}

/// How long a model message that could not be sent waits before the next try.
const RETRY: Duration = Duration::from_millis(20);

async fn serve(
    node: &mut Node,
    settings: Settings,
    start: Start,
    path: &Path,
    domain_id: u16,
    mut param_changes: tokio::sync::mpsc::UnboundedReceiver<rosnode::services::Applied>,
    triggers: &rosnode::services::Triggers,
) -> Result<()> {
    let topics = settings.topics.clone();
    let joints = settings.joints.clone();
    let model_pub: Publisher<HsmmModel> =
        publisher(node, &topics.model, non_blocking(qos::latched()))?;
    let heartbeat_pub: Publisher<Header> =
        publisher(node, &topics.heartbeat, non_blocking(qos::ros_default()))?;
    let teleop_pub: Publisher<JointState> =
        publisher(node, &topics.teleop_command, non_blocking(qos::sensor()))?;
    let states = subscription::<JointState>(node, &topics.joint_states, qos::sensor())?;
    let recording = subscription::<Bool>(node, &topics.recording, qos::ros_default())?;
    // Reliable + volatile matches both Humble's (transient-local) and Jazzy's
    // (volatile) `ros2 topic pub`.
    let demos = subscription::<JointTrajectory>(node, &topics.demonstration, qos::ros_default())?;
    let goals = subscription::<Int32>(node, &topics.goal, qos::ros_default())?;
    let goal_names = subscription::<StdString>(node, &topics.goal_name, qos::ros_default())?;

    let origin = Instant::now();
    let started_wall = Time::now().to_nanos();
    let now = || origin.elapsed().as_nanos() as u64;
    // Who this operator is for the remote (its pairing): a session id chosen
    // now, and the model id it learns under.
    let model_id = match &start {
        Start::Fresh { model_id } => model_id.clone(),
        Start::Resume(model) => model.model_id.clone(),
    };
    let session_id = operator_node::new_model_id(&mut rand::rng());
    info!(session = &session_id[..16], model_id = %rosnode::escape(&model_id), "operator session");
    let mut session = OperatorSession::new(settings, start, now())?;
    info!(
        domain_id,
        joint_states = %topics.joint_states,
        model = %topics.model,
        "operator_node running"
    );

    let mut states = pin!(states.async_stream());
    let mut recording = pin!(recording.async_stream());
    let mut demos = pin!(demos.async_stream());
    let mut goals = pin!(goals.async_stream());
    let mut goal_names = pin!(goal_names.async_stream());
    let mut shutdown = pin!(rosnode::shutdown_signal());
    let (saved_tx, mut saved) = tokio::sync::mpsc::unbounded_channel::<SaveDone>();
    let saver = Saver::spawn(path.to_path_buf(), move |done| {
        let _ = saved_tx.send(done);
    })
    .context("cannot start the model saver thread")?;
    let mut calls = pin!(triggers.calls());
    // Messages refused because they did not decode (truncated, malformed).
    let mut undecodable = 0u64;
    let mut link = Link {
        model_pub,
        heartbeat_pub,
        teleop_pub,
        joints,
        pending_model: None,
        dropped: 0,
        path: path.to_path_buf(),
        saver,
        gate: PublishGate::default(),
        models_sent: 0,
        session_id: session_id[..16].to_string(),
        model_id: model_id.clone(),
    };

    loop {
        let t = now();
        while let Some(out) = session.poll_output(t) {
            link.handle(out, session.intent());
        }
        let retry = link
            .pending_model
            .as_ref()
            .map(|_| t + RETRY.as_nanos() as u64);
        let deadline = [session.poll_timeout(), retry].into_iter().flatten().min();
        let timer = async {
            match deadline {
                Some(d) => {
                    tokio::time::sleep_until((origin + Duration::from_nanos(d)).into()).await
                }
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            Some(r) = states.next() => match r {
                Ok((msg, _)) => session.handle_joint_state_at(now(), Time::now().to_nanos(), &msg),
                Err(e) => refuse_undecodable(&mut undecodable, "joint state", &topics.joint_states, e),
            },
            Some(r) = recording.next() => match r {
                Ok((msg, _)) => session.handle_recording(now(), msg.data),
                Err(e) => refuse_undecodable(&mut undecodable, "recording message", &topics.recording, e),
            },
            Some(r) = demos.next() => match r {
                Ok((msg, info)) => {
                    let written = info
                        .source_timestamp()
                        .map_or(msg.header.stamp.to_nanos(), |t| t.to_nanos());
                    if trajectory::is_history(written, started_wall) {
                        let age = (started_wall - written) as f64 * 1e-9;
                        warn!(
                            "ignored a trajectory stamped {age:.1} s before this node started: \
                             a stored copy from a publisher that was already running \
                             (or the clocks differ)"
                        );
                    } else {
                        // The session logs what it did with it.
                        let _ = session.handle_trajectory(now(), &msg);
                    }
                }
                Err(e) => refuse_undecodable(&mut undecodable, "trajectory", &topics.demonstration, e),
            },
            Some(r) = goals.next() => match r {
                Ok((msg, _)) => match session.handle_goal(msg.data) {
                    Ok(Some(g)) => info!(goal = g, "operator goal declared: sent as the intent with every heartbeat"),
                    Ok(None) => info!("operator goal cleared"),
                    Err(e) => warn!("/operator/goal refused: {e}"),
                },
                Err(e) => warn!("goal message not decoded: {e}"),
            },
            Some(r) = goal_names.next() => match r {
                Ok((msg, _)) => match session.handle_goal_name(&msg.data) {
                    Ok(GoalNamed::Declared(g)) => info!(goal = g, name = %msg.data, "operator goal declared: sent as the intent with every heartbeat"),
                    Ok(GoalNamed::Pending) => info!(name = %msg.data, "new goal name: it names the end state of the next demonstration"),
                    Ok(GoalNamed::Cleared) => info!("operator goal cleared"),
                    Err(e) => warn!("/operator/goal_name refused: {e}"),
                },
                Err(e) => warn!("goal name message not decoded: {e}"),
            },
            Some(done) = saved.recv() => link.saved(&mut session, done),
            Some(call) = calls.next() => {
                let name = triggers.name(&call).to_string();
                let (ok, message) = ros_services::handle(&name, &mut session, path, now());
                triggers.answer(call, ok, message);
            },
            Some(applied) = param_changes.recv() => match ros_services::validate(&applied.parameters) {
                Ok(new) => session.apply_dynamic(&new),
                Err(e) => error!("a parameter change passed validation once but not now: {e}"),
            },
            _ = timer => link.retry_model(),
            _ = &mut shutdown => break,
        }
    }

    info!("shutting down");
    let models_before = link.models_sent;
    session.handle_shutdown(now());
    while let Some(out) = session.poll_output(now()) {
        link.handle(out, session.intent());
    }
    // The last save finishes (it is never abandoned), then its model goes out.
    while link.gate.saving() {
        match saved.recv().await {
            Some(done) => link.saved(&mut session, done),
            None => break,
        }
        while let Some(out) = session.poll_output(now()) {
            link.handle(out, session.intent());
        }
    }
    // Give the last model a moment to reach the readers that are matched.
    let give_up = Instant::now() + Duration::from_secs(1);
    while link.pending_model.is_some() && Instant::now() < give_up {
        tokio::time::sleep(RETRY).await;
        link.retry_model();
    }
    // A model written during shutdown: a moment for repairs before its writer
    // goes. Otherwise none (shutdown within 0.5 s: rosnode::shut_down takes
    // 0.2-0.3 s).
    if link.models_sent > models_before || link.pending_model.is_some() {
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let s = session.stats();
    info!(
        demonstrations = s.demonstrations,
        samples = s.learned_samples,
        joint_states = s.joint_states,
        dropped = ?s.dropped,
        publications = s.publications,
        models_sent = link.models_sent,
        saves = s.saves,
        undecodable,
        "stopped"
    );
    Ok(())
}

/// A message whose payload did not decode (truncated, malformed) is refused:
/// counted, and logged with its topic (the 1st, 2nd, 4th, 8th, ... time).
fn refuse_undecodable(count: &mut u64, what: &str, topic: &str, e: impl std::fmt::Display) {
    *count += 1;
    if count.is_power_of_two() {
        warn!(topic, refused = *count, "{what} not decoded, refused: {e}");
    }
}

/// The outputs' side: publishers and the model file.
struct Link {
    model_pub: Publisher<HsmmModel>,
    heartbeat_pub: Publisher<Header>,
    teleop_pub: Publisher<JointState>,
    joints: Vec<String>,
    /// A model message that met a full send window; the newest replaces it.
    pending_model: Option<HsmmModel>,
    /// Heartbeats and teleop commands that met a full send window.
    dropped: u64,
    path: PathBuf,
    /// Writes the model file on its own thread.
    saver: Saver,
    /// Models to publish, each waiting for its save.
    gate: PublishGate<Box<Model>>,
    /// Model messages handed to DDS (fewer than the session's publications when
    /// a newer revision replaced one still waiting for its save or a send window).
    models_sent: u64,
    /// The heartbeat's `frame_id` parts ([`msgs::HeartbeatFrame`]).
    session_id: String,
    model_id: String,
}

impl Link {
    fn handle(&mut self, out: Output, intent: Option<msgs::Intent>) {
        match out {
            Output::SaveModel(model) => {
                let ticket = self.saver.request(model);
                self.gate.save_requested(ticket);
            }
            Output::PublishModel(model) => {
                self.gate.publish(model);
                self.release_model();
            }
            Output::Heartbeat => {
                let beat = Header {
                    stamp: Time::now(),
                    frame_id: msgs::HeartbeatFrame::format_with(
                        &self.session_id,
                        &self.model_id,
                        intent.as_ref(),
                    ),
                };
                let r = self.heartbeat_pub.publish(beat);
                self.lossy(r);
            }
            Output::TeleopCommand(cmd) => {
                let stamp = if cmd.stamp == Time::ZERO {
                    Time::now()
                } else {
                    cmd.stamp
                };
                let msg = JointState {
                    header: Header {
                        stamp,
                        frame_id: String::new(),
                    },
                    name: self.joints.clone(),
                    position: cmd.positions,
                    velocity: cmd.velocities,
                    effort: Vec::new(),
                };
                let r = self.teleop_pub.publish(msg);
                self.lossy(r);
            }
        }
    }

    /// A save finished: log it, tell the session if it failed, publish what waited.
    fn saved(&mut self, session: &mut OperatorSession, done: SaveDone) {
        self.gate.save_done(done.ticket);
        match done.result {
            Ok(took) => debug!(
                file = %self.path.display(),
                revision = done.revision,
                ms = took.as_secs_f64() * 1e3,
                "model saved"
            ),
            Err(e) => {
                error!(file = %self.path.display(), revision = done.revision, "cannot save the model: {e}");
                session.handle_save_failed();
            }
        }
        self.release_model();
    }

    /// Publishes the model whose save has finished, if one waits.
    fn release_model(&mut self) {
        if let Some(model) = self.gate.release() {
            let msg = msgs::model_to_message(&model, Time::now());
            debug!(
                revision = msg.revision,
                states = model.state_count(),
                "publishing the model"
            );
            self.pending_model = Some(msg);
            self.retry_model();
        }
    }

    fn retry_model(&mut self) {
        let Some(msg) = self.pending_model.take() else {
            return;
        };
        match self.model_pub.publish(msg) {
            Ok(()) => self.models_sent += 1,
            Err(WriteError::WouldBlock { data }) => self.pending_model = Some(data),
            Err(e) => error!("cannot publish the model: {e}"),
        }
    }

    fn lossy<M>(&mut self, result: std::result::Result<(), WriteError<M>>) {
        match result {
            Ok(()) => {}
            Err(WriteError::WouldBlock { .. }) => {
                self.dropped += 1;
                if self.dropped.is_power_of_two() {
                    warn!(
                        dropped = self.dropped,
                        "a reader is too slow: heartbeats or commands dropped"
                    );
                }
            }
            Err(e) => warn!("publish failed: {e}"),
        }
    }
}
