//! The DDS side of the binary: subscriptions and publishers, and the one loop
//! that feeds the controller and sends what it says.

use rosnode::topics::{non_blocking, publisher, subscription};
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::Result;
use futures::StreamExt;
use msgs::{qos, Header, HsmmModel, Int32, JointCommand, JointState, RemoteStatus, Time};
use remote_node::model_cache::prepare;
use remote_node::{
    Event, ModelRejected, ModelUpdate, Nanos, PreparedModel, RateLimiter, RemoteController,
    RemoteParams, Settings,
};
use ros2_client::{Node, Publisher, WriteError};
use tracing::{debug, info, warn};

/// Counts for the last log line.
#[derive(Debug, Default)]
struct Stats {
    commands: u64,
    statuses: u64,
    dropped: u64,
    models_accepted: u64,
    models_rejected: u64,
}

/// Runs the node until Ctrl-C / SIGTERM.
pub async fn serve(
    node: &mut Node,
    params: &RemoteParams,
    settings: Settings,
    domain_id: u16,
    mut param_changes: tokio::sync::mpsc::UnboundedReceiver<rosnode::services::Applied>,
    triggers: &rosnode::services::Triggers,
) -> Result<()> {
    let command_pub: Publisher<JointCommand> = publisher(
        node,
        &params.joint_command_topic,
        non_blocking(qos::command()),
    )?;
    let status_pub: Publisher<RemoteStatus> =
        publisher(node, &params.status_topic, non_blocking(qos::ros_default()))?;
    let states = subscription::<JointState>(node, &params.joint_states_topic, qos::sensor())?;
    let teleop = subscription::<JointState>(node, &params.teleop_command_topic, qos::sensor())?;
    let heartbeat = subscription::<Header>(node, &params.heartbeat_topic, qos::ros_default())?;
    let models = subscription::<HsmmModel>(node, &params.model_topic, qos::latched())?;
    let goals = subscription::<Int32>(node, &params.goal_topic, qos::ros_default())?;

    let origin = Instant::now();
    let now = || origin.elapsed().as_nanos() as Nanos;
    let mut controller = RemoteController::new(settings, now())?;
    info!(
        domain_id,
        joint_states = %params.joint_states_topic,
        command = %params.joint_command_topic,
        model = %params.model_topic,
        heartbeat = %params.heartbeat_topic,
        "remote_node running"
    );
    let mut warnings = RateLimiter::new(1_000_000_000);
    let mut stats = Stats::default();

    let mut state_stream = pin!(states.async_stream());
    let mut teleop_stream = pin!(teleop.async_stream());
    let mut heartbeat_stream = pin!(heartbeat.async_stream());
    let mut model_stream = pin!(models.async_stream());
    let mut goal_stream = pin!(goals.async_stream());
    let mut shutdown = pin!(rosnode::shutdown_signal());
    let mut calls = pin!(triggers.calls());
    // A model being prepared off the loop, and the batch that came in meanwhile.
    let mut preparing: Option<Preparation> = None;
    let mut queued: Option<Vec<HsmmModel>> = None;

    loop {
        let t = now();
        if let Some(cmd) = controller.poll_command(t) {
            match command_pub.publish(cmd.to_message()) {
                Ok(()) => stats.commands += 1,
                Err(WriteError::WouldBlock { .. }) => stats.dropped += 1,
                Err(e) => warn!("cannot publish the joint command: {e}"),
            }
        }
        while let Some(status) = controller.poll_status(t) {
            match status_pub.publish(status.to_message(Time::now())) {
                Ok(()) => stats.statuses += 1,
                Err(WriteError::WouldBlock { .. }) => stats.dropped += 1,
                Err(e) => warn!("cannot publish the status: {e}"),
            }
        }
        while let Some(event) = controller.poll_event() {
            log_event(&event, &mut warnings);
        }
        let deadline = origin + Duration::from_nanos(controller.poll_timeout());
        tokio::select! {
            Some(r) = state_stream.next() => match r {
                Ok((msg, _)) => {
                    if let Err(e) = controller.handle_joint_state(now(), &msg) {
                        if let Some(n) = warnings.allow("joint_states", now()) {
                            warn!(held_back = n, "ignored a joint state: {e}");
                        }
                    }
                }
                Err(e) => warn!("joint state not decoded: {e}"),
            },
            Some(r) = teleop_stream.next() => match r {
                Ok((msg, _)) => {
                    if let Err(e) = controller.handle_teleop_command(now(), &msg) {
                        if let Some(n) = warnings.allow("teleop_command", now()) {
                            warn!(held_back = n, "ignored a teleop command: {e}");
                        }
                    }
                }
                Err(e) => warn!("teleop command not decoded: {e}"),
            },
            Some(r) = heartbeat_stream.next() => match r {
                Ok(_) => controller.handle_heartbeat(now()),
                Err(e) => warn!("heartbeat not decoded: {e}"),
            },
            Some(r) = model_stream.next() => match r {
                Ok((first, _)) => {
                    // A late reader may be handed several old revisions at once:
                    // they are offered highest first.
                    let mut batch = vec![first];
                    while let Ok(Some((msg, _))) = models.take() {
                        batch.push(msg);
                    }
                    match &preparing {
                        Some(_) => queued = Some(batch),
                        None => preparing = start_preparing(&controller, batch, &mut stats),
                    }
                }
                Err(e) => warn!("model message not decoded: {e}"),
            },
            Some(done) = async {
                match &mut preparing {
                    Some(job) => Some(job.await),
                    None => std::future::pending().await,
                }
            } => {
                preparing = None;
                match done {
                    Ok(Ok(prepared)) => install(&mut controller, prepared, now(), &mut stats),
                    Ok(Err(e)) => {
                        stats.models_rejected += 1;
                        warn!("model rejected, keeping the model in use: {e}");
                    }
                    Err(e) => warn!("model preparation failed: {e}"),
                }
                if let Some(batch) = queued.take() {
                    preparing = start_preparing(&controller, batch, &mut stats);
                }
            },
            Some(r) = goal_stream.next() => match r {
                Ok((msg, _)) => match controller.handle_goal(now(), msg.data) {
                    Ok(()) => info!(goal = msg.data, "goal set (-1: infer)"),
                    Err(e) => warn!("ignored goal {}: {e}", msg.data),
                },
                Err(e) => warn!("goal not decoded: {e}"),
            },
            Some(call) = calls.next() => {
                let name = triggers.name(&call).to_string();
                let (ok, message) = crate::ros_services::handle(&name, &mut controller, now());
                triggers.answer(call, ok, message);
            },
            Some(applied) = param_changes.recv() => {
                match crate::ros_services::validate(&applied.parameters) {
                    Ok(new) => controller.apply_dynamic(&new),
                    Err(e) => warn!("a parameter change passed validation once but not now: {e}"),
                }
            },
            _ = tokio::time::sleep_until(deadline.into()) => {}
            _ = &mut shutdown => break,
        }
    }
    info!(
        commands = stats.commands,
        statuses = stats.statuses,
        dropped = stats.dropped,
        models_accepted = stats.models_accepted,
        models_rejected = stats.models_rejected,
        "stopped"
    );
    Ok(())
}

/// A model being mapped and prepared on a blocking thread.
type Preparation = tokio::task::JoinHandle<Result<PreparedModel, ModelRejected>>;

/// Screens a batch of model messages, highest revision first (of the model_id
/// received last), and starts preparing the first that passes; a duplicate or
/// a stale one ends the batch, an invalid one is reported and the next is tried.
fn start_preparing(
    controller: &RemoteController,
    mut batch: Vec<HsmmModel>,
    stats: &mut Stats,
) -> Option<Preparation> {
    let newest_id = batch.last().map(|m| m.model_id.clone()).unwrap_or_default();
    batch.sort_by_key(|m| (m.model_id != newest_id, std::cmp::Reverse(m.revision)));
    for (i, msg) in batch.iter().enumerate() {
        match controller.screen_model(msg) {
            Ok(Some(model)) => {
                if batch.len() > i + 1 {
                    debug!(
                        skipped = batch.len() - i - 1,
                        "older model samples of the same batch skipped"
                    );
                }
                let settings = controller.settings().clone();
                return Some(tokio::task::spawn_blocking(move || {
                    prepare(model, &settings)
                }));
            }
            Ok(None) => return None,
            Err(e) => {
                stats.models_rejected += 1;
                warn!(
                    model_id = %msg.model_id,
                    revision = msg.revision,
                    "model rejected, keeping the model in use: {e}"
                );
                if matches!(e, ModelRejected::Stale { .. }) {
                    return None;
                }
            }
        }
    }
    None
}

fn install(
    controller: &mut RemoteController,
    prepared: PreparedModel,
    now: Nanos,
    stats: &mut Stats,
) {
    match controller.handle_prepared(now, prepared) {
        Ok(ModelUpdate::Accepted {
            model_id,
            revision,
            states,
        }) => {
            stats.models_accepted += 1;
            info!(%model_id, revision, states, "model in use");
        }
        Ok(ModelUpdate::Duplicate) => {}
        Err(e) => {
            stats.models_rejected += 1;
            warn!("model rejected, keeping the model in use: {e}");
        }
    }
}

fn log_event(event: &Event, warnings: &mut RateLimiter) {
    match event {
        Event::ModeChanged { at, from, to } => {
            info!(
                at_s = *at as f64 * 1e-9,
                "mode {} -> {}",
                from.name(),
                to.name()
            )
        }
        Event::Planned {
            goal,
            first_state,
            steps,
            ..
        } => info!(
            goal = goal.map_or(-1, |g| g.state as i64),
            probability = goal.map_or(0.0, |g| g.probability),
            explicit = goal.is_some_and(|g| g.explicit),
            first_state,
            steps,
            "autonomous motion planned"
        ),
        Event::PlanFailed { error, .. } => warn!("cannot finish the task alone, holding: {error}"),
        Event::Resynced { at, error } => {
            if let Some(n) = warnings.allow("resync", *at) {
                warn!(
                    held_back = n,
                    "the arm is {error:.3} rad from the reference: restarting it from the arm"
                );
            }
        }
    }
}
