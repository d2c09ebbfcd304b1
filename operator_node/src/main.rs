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
//!
//! Beside it: `cli` (flags and parameters into `Settings`), `startup` (resume or
//! start fresh from the model file), `link` (the outputs: model, heartbeat,
//! commands, saves), `ros_services` (the node's services and parameters) and
//! `bag_service` (`~/learn_bag`, on a worker thread).

mod bag_service;
mod cli;
mod link;
mod ros_services;
mod startup;

use rosnode::topics::subscription;
use std::path::Path;
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context as _, Result};
use clap::Parser;
use futures::StreamExt;
use link::{refuse_undecodable, Link};
use msgs::qos;
use msgs::{Bool, Int32, JointState, JointTrajectory, StdString, Time};
use operator_node::persist::{self, SaveDone, Saver};
use operator_node::{trajectory, GoalNamed, OperatorSession, Settings, Start};
use ros2_client::Node;
use tracing::{error, info, warn};

pub(crate) const NODE_NAME: &str = "operator_node";

fn main() {
    rosnode::exit_on_error(NODE_NAME, run());
}

fn run() -> Result<()> {
    let (own, ros) = rosnode::split_args(std::env::args())?;
    let cli = cli::Cli::parse_from(own);
    rosnode::init_tracing(&ros.log_levels(NODE_NAME)).map_err(|e| anyhow!(e))?;
    let node_name = ros.node_name.clone().unwrap_or_else(|| NODE_NAME.into());
    let (config, settings) = cli::parameters(&cli, &ros, &node_name)?;
    if cli.print_parameters {
        print!("{}", serde_yaml_ng::to_string(&cli::printable(&config)?)?);
        return Ok(());
    }
    let domain_id = rosnode::domain_id_from_env()?;
    let security = rosnode::security::from_env(ros.enclave.as_deref())?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    // Ctrl-C / SIGTERM from now on end the node cleanly, during start-up too.
    rosnode::install_shutdown_signal(&runtime)?;
    let home = rosnode::files::home_dir();
    let path = settings.model_path(home.as_deref());
    match persist::remove_stale_temps(&path) {
        Ok(removed) => {
            for file in removed {
                info!(file = %file.display(), "removed the temporary file of an interrupted save");
            }
        }
        Err(e) => warn!(file = %path.display(), "cannot clean up temporary files: {e}"),
    }
    let start = startup::start_from_file(&path, &settings)?;

    let context = rosnode::security::context(domain_id, &security)
        .map_err(|e| anyhow!("cannot join DDS domain {domain_id}: {e}"))?;
    let namespace = ros.namespace.clone().unwrap_or_else(|| "/".into());
    let (mut node, surface, param_changes, triggers) = rosnode::surface::open(
        &context,
        &namespace,
        &node_name,
        ros_services::table(&config)?,
        Box::new(|p: &rosnode::Parameters| ros_services::validate(p).map(|_| ())),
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
    let marker_settings = settings.markers.clone();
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
    let mut bags = bag_service::BagService::default();
    // Messages refused because they did not decode (truncated, malformed).
    let mut undecodable = 0u64;
    let mut link = Link::open(
        node,
        &topics,
        joints,
        (path.to_path_buf(), saver),
        session_id[..16].to_string(),
        marker_settings,
    )?;

    loop {
        let t = now();
        while let Some(out) = session.poll_output(t) {
            link.handle(out, &session);
        }
        let retry = link
            .has_pending_model()
            .then(|| t + RETRY.as_nanos() as u64);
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
            Some(done) = saved.recv() => link.saved(&mut session, done, now()),
            Some(call) = calls.next() => match triggers.name(&call).to_string() {
                name if name == bag_service::NAME => bags.call(call, &session, triggers),
                name => {
                    let (ok, message) = ros_services::handle(&name, &mut session, path, now());
                    triggers.answer(call, ok, message);
                }
            },
            done = bags.done() => bags.finish(done, &mut session, triggers),
            Some(applied) = param_changes.recv() => match ros_services::validate(&applied.parameters) {
                Ok(new) => session.apply_dynamic(&new),
                Err(e) => error!("a parameter change passed validation once but not now: {e}"),
            },
            _ = timer => link.retry_model(),
            _ = &mut shutdown => break,
        }
    }

    info!("shutting down");
    bags.shut_down(triggers);
    let models_before = link.models_sent();
    session.handle_shutdown(now());
    while let Some(out) = session.poll_output(now()) {
        link.handle(out, &session);
    }
    // The last save finishes (it is never abandoned), then its model goes out.
    while link.saving() {
        match saved.recv().await {
            Some(done) => link.saved(&mut session, done, now()),
            None => break,
        }
        while let Some(out) = session.poll_output(now()) {
            link.handle(out, &session);
        }
    }
    // Give the last model a moment to reach the readers that are matched.
    let give_up = Instant::now() + Duration::from_secs(1);
    while link.has_pending_model() && Instant::now() < give_up {
        tokio::time::sleep(RETRY).await;
        link.retry_model();
    }
    // A model written during shutdown: a moment for repairs before its writer
    // goes. Otherwise none (shutdown within 0.5 s: rosnode::shut_down takes
    // 0.2-0.3 s).
    if link.models_sent() > models_before || link.has_pending_model() {
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let s = session.stats();
    info!(
        demonstrations = s.demonstrations,
        samples = s.learned_samples,
        joint_states = s.joint_states,
        dropped = ?s.dropped,
        publications = s.publications,
        models_sent = link.models_sent(),
        saves = s.saves,
        undecodable,
        "stopped"
    );
    Ok(())
}
