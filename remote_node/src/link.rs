//! The DDS side of the binary: subscriptions and publishers, and the one loop
//! that feeds the controller and sends what it says.

use rosnode::topics::{non_blocking, publisher, subscription};
use std::pin::pin;
use std::time::{Duration, Instant};

use anyhow::Result;
use futures::StreamExt;
use msgs::{
    qos, Float64MultiArray, Header, HsmmModel, Int32, JointCommand, JointState, JointTrajectory,
    RemoteStatus, StdString, Time,
};
use remote_node::model_cache::{convert_and_prepare, Cancel};
use remote_node::{
    CommandEncoder, CommandInterface, CommandMessage, Event, ModelRejected, ModelUpdate, Nanos,
    PreparedModel, RateLimiter, RemoteController, RemoteParams, Settings, Verdict,
};
use ros2_client::{Node, Publisher, WriteError};
use rosnode::escape;
use tracing::{debug, info, warn};

/// Counts for the last log line.
#[derive(Debug, Default)]
struct Stats {
    commands: u64,
    statuses: u64,
    dropped: u64,
    models_accepted: u64,
    models_rejected: u64,
    foreign_heartbeats: u64,
    /// The latest a control tick ran after it was due, ns.
    max_tick_late: Nanos,
    /// Ticks later than one period.
    late_ticks: u64,
    /// The most CPU time one loop iteration took, ns ...
    max_iteration_cpu: u64,
    /// ... of which the ticks' work before the select (commands, status,
    /// markers), ns ...
    max_iteration_ticks: u64,
    /// ... and the select branch it ran.
    max_iteration_branch: &'static str,
    /// Joint states and teleop commands dropped for their stamp.
    bad_stamps: u64,
    /// Messages refused because their payload did not decode (truncated,
    /// malformed), on any topic.
    undecodable: u64,
}

/// Runs the node until Ctrl-C / SIGTERM.
pub async fn serve(
    node: &mut Node,
    model_node: &mut Node,
    params: &RemoteParams,
    settings: Settings,
    domain_id: u16,
    mut param_changes: tokio::sync::mpsc::UnboundedReceiver<rosnode::services::Applied>,
    triggers: &rosnode::services::Triggers,
) -> Result<()> {
    let command_pub = CommandPublisher::new(node, &params.joint_command_topic, &settings)?;
    let status_pub: Publisher<RemoteStatus> =
        publisher(node, &params.status_topic, non_blocking(qos::ros_default()))?;
    let states = subscription::<JointState>(node, &params.joint_states_topic, qos::sensor())?;
    // Best-effort readers: a lost heartbeat or command never waits for a repair.
    let teleop = subscription::<JointState>(node, &params.teleop_command_topic, qos::freshest())?;
    let heartbeat = subscription::<Header>(node, &params.heartbeat_topic, qos::freshest())?;
    let models = subscription::<HsmmModel>(model_node, &params.model_topic, qos::latched())?;
    let goals = subscription::<Int32>(node, &params.goal_topic, qos::ros_default())?;
    let goal_names = subscription::<StdString>(node, &params.goal_name_topic, qos::ros_default())?;

    let origin = Instant::now();
    let now = || origin.elapsed().as_nanos() as Nanos;
    let mut plan_markers = match &settings.markers {
        Some(m) => Some(crate::plan_markers::PlanMarkerPublisher::new(
            node,
            &params.markers_topic,
            m,
            remote_node::plan_view::arm_map(&settings),
            now(),
        )?),
        None => None,
    };
    let mut controller = RemoteController::new(settings, now())?;
    info!(
        domain_id,
        joint_states = %params.joint_states_topic,
        command = %params.joint_command_topic,
        command_interface = params.command_interface.name(),
        model = %params.model_topic,
        heartbeat = %params.heartbeat_topic,
        markers = %if plan_markers.is_some() { params.markers_topic.as_str() } else { "(off)" },
        "remote_node running"
    );
    let mut warnings = RateLimiter::new(1_000_000_000);
    // Model refusals name the reason: up to 10 a second, the rest counted.
    let mut refusals = RateLimiter::with_burst(1_000_000_000, 10);
    let max_skew = (
        controller.settings().max_stamp_skew as i64,
        controller.settings().max_stamp_age as i64,
    );
    let mut stats = Stats::default();

    let mut state_stream = pin!(states.async_stream());
    let mut teleop_stream = pin!(teleop.async_stream());
    let mut heartbeat_stream = pin!(heartbeat.async_stream());
    // Model messages are decoded on a thread of their own: a 600-state message is
    // 3 MB of CDR (137 ms to decode in a debug build), which must not delay a
    // control tick.
    let mut model_batches = decode_models_off_the_loop(models)?;
    let mut goal_stream = pin!(goals.async_stream());
    let mut goal_name_stream = pin!(goal_names.async_stream());
    let mut shutdown = pin!(rosnode::shutdown_signal());
    let mut calls = pin!(triggers.calls());
    // A model being prepared off the loop (a newer one supersedes it).
    let mut preparing: Option<Preparation> = None;
    // The teleop goal belief being estimated off the loop.
    let mut believing: Option<tokio::task::JoinHandle<remote_node::BeliefEstimate>> = None;
    let mut planning: Option<tokio::task::JoinHandle<remote_node::PlanOutcome>> = None;
    // The model file: the model it keeps is screened and prepared like one
    // received (remote_node::model_store).
    let (mut keeper, kept) =
        crate::model_file::open(&params.model_file, controller.settings().max_states);
    if let Some(msg) = kept {
        preparing = start_preparing(
            &mut controller,
            vec![msg],
            None,
            &mut stats,
            &mut refusals,
            now(),
        );
    }

    let mut cpu_at_top = thread_cpu_ns();
    let mut cpu_at_select = cpu_at_top;
    // The select branch the last iteration ran: where its CPU time went.
    let mut branch = "start";
    loop {
        // CPU time the loop thread spent since the last top: the work of one
        // iteration (waiting in the select costs none). Whatever the model, it
        // must stay below a control period; the largest is logged at the end,
        // split into the ticks' work before the select and the select's branch.
        let cpu = thread_cpu_ns();
        let spent = cpu.saturating_sub(cpu_at_top);
        if spent > stats.max_iteration_cpu {
            stats.max_iteration_cpu = spent;
            stats.max_iteration_ticks = cpu_at_select.saturating_sub(cpu_at_top);
            stats.max_iteration_branch = branch;
        }
        cpu_at_top = cpu;
        let t = now();
        // How late this tick runs (work on the loop, or the machine not running
        // the node): the largest is logged at the end, a late one warned about.
        if t >= controller.next_tick() {
            let late = t - controller.next_tick();
            stats.max_tick_late = stats.max_tick_late.max(late);
            let period = controller.settings().period;
            if late > period {
                stats.late_ticks += 1;
            }
            // A tick a period or two late is the scheduler on a busy machine
            // (counted, logged at exit); five periods is worth a warning.
            if late > 5 * period {
                if let Some(n) = warnings.allow("late_tick", t) {
                    warn!(
                        held_back = n,
                        late_ms = late as f64 * 1e-6,
                        "control tick late"
                    );
                }
            }
        }
        if let Some(cmd) = controller.poll_command(t) {
            match command_pub.publish(&cmd) {
                Ok(()) => stats.commands += 1,
                Err(Sent::WouldBlock) => stats.dropped += 1,
                Err(Sent::Failed(e)) => {
                    if let Some(n) = warnings.allow("publish_command", t) {
                        warn!(held_back = n, "cannot publish the joint command: {e}");
                    }
                }
            }
        }
        while let Some(status) = controller.poll_status(t) {
            match status_pub.publish(status.to_message(Time::now())) {
                Ok(()) => stats.statuses += 1,
                Err(WriteError::WouldBlock { .. }) => stats.dropped += 1,
                Err(e) => {
                    if let Some(n) = warnings.allow("publish_status", t) {
                        warn!(held_back = n, "cannot publish the status: {e}");
                    }
                }
            }
        }
        while let Some(event) = controller.poll_event() {
            log_event(&event, &mut warnings);
        }
        if let Some(msg) = controller.take_model_to_prepare() {
            // A pending model a heartbeat adopted: prepared like any other.
            let job = spawn_preparation(&controller, msg);
            if let Some(old) = preparing.replace(job) {
                old.cancel.cancel();
                debug!(model_id = %escape(&old.model_id), revision = old.revision, "preparation superseded");
            }
        }
        if let Some(k) = &mut keeper {
            k.poll(&controller, now());
        }
        if let Some(job) = controller.take_plan_job() {
            // The autonomous motion's plan, on a thread of the blocking pool; the
            // arm brakes to a hold until it is back (one at a time).
            planning = Some(tokio::task::spawn_blocking(move || job.run()));
        }
        if let Some(job) = controller.take_belief_job() {
            // The teleop goal belief: a forward filter over the goal window, on
            // a thread of the blocking pool (the controller runs one at a time).
            believing = Some(tokio::task::spawn_blocking(move || job.run()));
        }
        if let Some(m) = plan_markers.as_mut() {
            match m.poll(&controller, t) {
                Ok(()) => {}
                Err(WriteError::WouldBlock { .. }) => stats.dropped += 1,
                Err(e) => {
                    if let Some(n) = warnings.allow("publish_markers", t) {
                        warn!(held_back = n, "cannot publish the plan's markers: {e}");
                    }
                }
            }
        }
        let wake = plan_markers
            .as_ref()
            .map_or(controller.poll_timeout(), |m| {
                m.next_due().min(controller.poll_timeout())
            });
        let deadline = origin + Duration::from_nanos(wake);
        cpu_at_select = thread_cpu_ns();
        tokio::select! {
            Some(r) = state_stream.next() => {
                branch = "joint_states";
                match r {
                    Ok((msg, _)) => {
                        if !stamp_ok(&msg, max_skew, &mut stats, &mut warnings, now()) {
                            continue;
                        }
                        if let Err(e) = controller.handle_joint_state(now(), &msg) {
                            if let Some(n) = warnings.allow("joint_states", now()) {
                                warn!(held_back = n, "ignored a joint state: {e}");
                            }
                        }
                    }
                    Err(e) => {
                        stats.undecodable += 1;
                        if let Some(n) = warnings.allow("joint_state_decode", now()) {
                            warn!(held_back = n, topic = %params.joint_states_topic, "joint state not decoded, refused: {e}");
                        }
                    }
                }
            }
            Some(r) = teleop_stream.next() => {
                branch = "teleop";
                match r {
                    Ok((msg, _)) => {
                        if !stamp_ok(&msg, max_skew, &mut stats, &mut warnings, now()) {
                            continue;
                        }
                        if let Err(e) = controller.handle_teleop_command(now(), &msg) {
                            if let Some(n) = warnings.allow("teleop_command", now()) {
                                warn!(held_back = n, "ignored a teleop command: {e}");
                            }
                        }
                    }
                    Err(e) => {
                        stats.undecodable += 1;
                        if let Some(n) = warnings.allow("teleop_decode", now()) {
                            warn!(held_back = n, topic = %params.teleop_command_topic, "teleop command not decoded, refused: {e}");
                        }
                    }
                }
            }
            Some(r) = heartbeat_stream.next() => {
                branch = "heartbeat";
                match r {
                    Ok((beat, _)) => {
                        if let Err(e) = controller.handle_heartbeat_from(now(), &beat.frame_id) {
                            stats.foreign_heartbeats += 1;
                            if let Some(n) = warnings.allow("foreign_heartbeat", now()) {
                                warn!(held_back = n, "{}", escape(&e.to_string()));
                            }
                        }
                    }
                    Err(e) => {
                        stats.undecodable += 1;
                        if let Some(n) = warnings.allow("heartbeat_decode", now()) {
                            warn!(held_back = n, topic = %params.heartbeat_topic, "heartbeat not decoded, refused: {e}");
                        }
                    }
                }
            }
            Some(r) = model_batches.recv() => {
                branch = "model";
                match r {
                    Ok(batch) => {
                        if let Some(job) = start_preparing(&mut controller, batch, preparing.as_ref(), &mut stats, &mut refusals, now()) {
                            if let Some(old) = preparing.replace(job) {
                                // Superseded: it stops at its next stage; its result is dropped.
                                old.cancel.cancel();
                                debug!(model_id = %escape(&old.model_id), revision = old.revision, "preparation superseded");
                            }
                        }
                    }
                    Err(e) => {
                        stats.models_rejected += 1;
                        stats.undecodable += 1;
                        if let Some(n) = warnings.allow("model_decode", now()) {
                            warn!(held_back = n, topic = %params.model_topic, "model message not decoded, refused: {e}");
                        }
                    }
                }
            }
            Some(done) = async {
                match &mut preparing {
                    Some(job) => {
                        let deadline = tokio::time::sleep_until(job.deadline.into());
                        tokio::select! {
                            r = &mut job.handle => Some(Some(r)),
                            _ = deadline => Some(None),
                        }
                    }
                    None => std::future::pending().await,
                }
            } => {
                branch = "prepared_model";
                let job = preparing.take();
                match done {
                    Some(Ok(Ok(prepared))) => install(&mut controller, prepared, now(), &mut stats),
                    Some(Ok(Err(e))) => {
                        stats.models_rejected += 1;
                        if let Some(n) = refusals.allow("model_rejected", now()) {
                            warn!(held_back = n, "model rejected, keeping the model in use: {}", escape(&e.to_string()));
                        }
                    }
                    Some(Err(e)) => {
                        if let Some(n) = warnings.allow("preparation_failed", now()) {
                            warn!(held_back = n, "model preparation failed: {e}");
                        }
                    }
                    None => if let Some(job) = job {
                        // Over max_prepare_time: stopped at its next stage, refused.
                        job.cancel.cancel();
                        stats.models_rejected += 1;
                        warn!(
                            model_id = %escape(&job.model_id),
                            revision = job.revision,
                            "model refused: its preparation took longer than max_prepare_time"
                        );
                    },
                }
            },
            Some(r) = async {
                match &mut planning {
                    Some(handle) => Some(handle.await),
                    None => std::future::pending().await,
                }
            } => {
                branch = "plan";
                planning = None;
                if let Err(e) = &r {
                    warn!("planning the autonomous motion failed: {e}");
                }
                controller.handle_plan(now(), r.ok());
            }
            Some(r) = async {
                match &mut believing {
                    Some(handle) => Some(handle.await),
                    None => std::future::pending().await,
                }
            } => {
                branch = "belief";
                believing = None;
                if let Err(e) = &r {
                    warn!("the goal belief's estimate failed: {e}");
                }
                controller.handle_belief(r.ok());
            }
            r = async {
                match &mut keeper {
                    Some(k) => k.saved().await,
                    None => std::future::pending().await,
                }
            } => {
                branch = "model_file";
                if let Some(k) = &mut keeper {
                    k.done(r, now());
                }
            }
            Some(r) = goal_stream.next() => {
                branch = "goal";
                match r {
                    Ok((msg, _)) => match controller.handle_goal(now(), msg.data) {
                        Ok(()) => info!(goal = msg.data, "goal set (-1: infer)"),
                        Err(e) => {
                            if let Some(n) = warnings.allow("goal", now()) {
                                warn!(held_back = n, "ignored goal {}: {e}", msg.data);
                            }
                        }
                    },
                    Err(e) => {
                        stats.undecodable += 1;
                        if let Some(n) = warnings.allow("goal_decode", now()) {
                            warn!(held_back = n, topic = %params.goal_topic, "goal not decoded, refused: {e}");
                        }
                    }
                }
            }
            Some(r) = goal_name_stream.next() => {
                branch = "goal_name";
                match r {
                    Ok((msg, _)) => match controller.handle_goal_name(now(), &msg.data) {
                        Ok(()) => info!(name = %escape(&msg.data), "goal set by name (empty: infer)"),
                        Err(e) => {
                            if let Some(n) = warnings.allow("goal", now()) {
                                warn!(held_back = n, "ignored goal name {}: {e}", escape(&msg.data));
                            }
                        }
                    },
                    Err(e) => {
                        stats.undecodable += 1;
                        if let Some(n) = warnings.allow("goal_decode", now()) {
                            warn!(held_back = n, topic = %params.goal_name_topic, "goal name not decoded, refused: {e}");
                        }
                    }
                }
            }
            Some(call) = calls.next() => {
                branch = "service";
                let name = triggers.name(&call).to_string();
                let (ok, message) = crate::ros_services::handle(&name, &mut controller, now());
                triggers.answer(call, ok, message);
            },
            Some(applied) = param_changes.recv() => {
                branch = "parameters";
                match crate::ros_services::validate(&applied.parameters) {
                    Ok(new) => controller.apply_dynamic(&new),
                    Err(e) => warn!("a parameter change passed validation once but not now: {e}"),
                }
            },
            _ = tokio::time::sleep_until(deadline.into()) => branch = "timer",
            _ = &mut shutdown => break,
        }
    }
    if let Some(job) = preparing.take() {
        // Not waited for: the runtime is shut down with a 100 ms timeout.
        job.cancel.cancel();
    }
    info!(
        commands = stats.commands,
        statuses = stats.statuses,
        dropped = stats.dropped,
        models_accepted = stats.models_accepted,
        models_rejected = stats.models_rejected,
        foreign_heartbeats = stats.foreign_heartbeats,
        bad_stamps = stats.bad_stamps,
        undecodable = stats.undecodable,
        max_tick_late_ms = stats.max_tick_late as f64 * 1e-6,
        late_ticks = stats.late_ticks,
        max_iteration_cpu_ms = stats.max_iteration_cpu as f64 * 1e-6,
        max_iteration_ticks_ms = stats.max_iteration_ticks as f64 * 1e-6,
        max_iteration_branch = stats.max_iteration_branch,
        marker_arrays = plan_markers.as_ref().map_or(0, |m| m.sent),
        "stopped"
    );
    Ok(())
}

/// The joint command writer of the arm's interface.
struct CommandPublisher {
    encoder: CommandEncoder,
    writer: CommandWriter,
}

enum CommandWriter {
    Baxter(Publisher<JointCommand>),
    ForwardPosition(Publisher<Float64MultiArray>),
    JointTrajectory(Publisher<JointTrajectory>),
}

/// Why a command was not sent.
enum Sent {
    /// The reliable send window is full (counted as dropped).
    WouldBlock,
    /// Any other write error.
    Failed(String),
}

impl<D> From<WriteError<D>> for Sent {
    fn from(e: WriteError<D>) -> Self {
        match e {
            WriteError::WouldBlock { .. } => Sent::WouldBlock,
            other => Sent::Failed(other.to_string()),
        }
    }
}

impl CommandPublisher {
    /// A writer on `topic` of the type `settings.command_interface` takes. QoS:
    /// reliable, volatile, depth 1 — matched by Baxter's reader and by
    /// ros2_control's controllers (`rclcpp::SystemDefaultsQoS`, reliable).
    fn new(node: &mut Node, topic: &str, settings: &Settings) -> Result<Self> {
        let qos = non_blocking(qos::command());
        let writer = match settings.command_interface {
            CommandInterface::Baxter => CommandWriter::Baxter(publisher(node, topic, qos)?),
            CommandInterface::ForwardPosition => {
                CommandWriter::ForwardPosition(publisher(node, topic, qos)?)
            }
            CommandInterface::JointTrajectory => {
                CommandWriter::JointTrajectory(publisher(node, topic, qos)?)
            }
        };
        Ok(Self {
            encoder: CommandEncoder::new(
                settings.command_interface,
                settings.controller_order.clone(),
                settings.trajectory_time_from_start,
            ),
            writer,
        })
    }

    fn publish(&self, command: &remote_node::Command) -> Result<(), Sent> {
        match (&self.writer, self.encoder.encode(command)) {
            (CommandWriter::Baxter(w), CommandMessage::Baxter(m)) => Ok(w.publish(m)?),
            (CommandWriter::ForwardPosition(w), CommandMessage::ForwardPosition(m)) => {
                Ok(w.publish(m)?)
            }
            (CommandWriter::JointTrajectory(w), CommandMessage::JointTrajectory(m)) => {
                Ok(w.publish(m)?)
            }
            _ => Err(Sent::Failed(format!(
                "no writer for command_interface {}",
                self.encoder.interface().name()
            ))),
        }
    }
}

/// CPU time of the calling thread, ns (0 where it cannot be read).
fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0;
    if ok {
        ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
    } else {
        0
    }
}

/// Reads and decodes the model subscription on a thread of its own; each item
/// is what was there to take at once (a late reader may be handed several old
/// revisions: they are offered highest first), or a decoding error.
fn decode_models_off_the_loop(
    models: ros2_client::Subscription<HsmmModel>,
) -> Result<tokio::sync::mpsc::Receiver<Result<Vec<HsmmModel>, String>>> {
    let (tx, rx) = tokio::sync::mpsc::channel(2);
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    std::thread::Builder::new()
        .name("model-decoder".into())
        .spawn(move || {
            runtime.block_on(async move {
                let mut stream = pin!(models.async_stream());
                while let Some(r) = stream.next().await {
                    let item = match r {
                        Ok((first, _)) => {
                            let mut batch = vec![first];
                            while let Ok(Some((msg, _))) = models.take() {
                                batch.push(msg);
                            }
                            Ok(batch)
                        }
                        Err(e) => Err(e.to_string()),
                    };
                    if tx.send(item).await.is_err() {
                        break;
                    }
                }
            })
        })?;
    Ok(rx)
}

/// A model being mapped and prepared on a blocking thread.
struct Preparation {
    handle: tokio::task::JoinHandle<Result<PreparedModel, ModelRejected>>,
    cancel: Cancel,
    model_id: String,
    revision: u64,
    /// Abandoned (cancelled, the model refused) after this.
    deadline: Instant,
}

/// Screens a batch of model messages, highest revision first (of the model_id
/// received last), and starts preparing the first that passes and is newer
/// than the one being prepared (if any); a duplicate or a stale one ends the
/// batch, one that is not (yet) the paired operator's is kept pending
/// ([`remote_node::session`]) and the next is tried, an invalid one is reported
/// and the next is tried.
fn start_preparing(
    controller: &mut RemoteController,
    mut batch: Vec<HsmmModel>,
    running: Option<&Preparation>,
    stats: &mut Stats,
    refusals: &mut RateLimiter,
    now: Nanos,
) -> Option<Preparation> {
    let newest_id = batch.last().map(|m| m.model_id.clone()).unwrap_or_default();
    batch.sort_by_key(|m| (m.model_id != newest_id, std::cmp::Reverse(m.revision)));
    let count = batch.len();
    for (i, msg) in batch.into_iter().enumerate() {
        if running.is_some_and(|r| r.model_id == msg.model_id && msg.revision <= r.revision) {
            // Not newer than the one being prepared: nothing to do.
            return None;
        }
        let refused = match controller.precheck_model(&msg) {
            Ok(Verdict::Use) => {
                if count > i + 1 {
                    debug!(
                        skipped = count - i - 1,
                        "older model samples of the same batch skipped"
                    );
                }
                return Some(spawn_preparation(controller, std::sync::Arc::new(msg)));
            }
            Ok(Verdict::Duplicate) => return None,
            Ok(Verdict::Wait(why)) => {
                let reason = why.to_string();
                match controller.keep_pending(now, msg.clone(), why) {
                    Ok(_) => {
                        if let Some(n) = refusals.allow("model_pending", now) {
                            info!(
                                model_id = %escape(&msg.model_id),
                                revision = msg.revision,
                                held_back = n,
                                "model kept pending, not used (yet): {}",
                                escape(&reason)
                            );
                        }
                        continue;
                    }
                    Err(e) => e,
                }
            }
            Err(e) => e,
        };
        stats.models_rejected += 1;
        if let Some(n) = refusals.allow("model_rejected", now) {
            warn!(
                model_id = %escape(&msg.model_id),
                revision = msg.revision,
                held_back = n,
                "model rejected, keeping the model in use: {}",
                escape(&refused.to_string())
            );
        }
        if matches!(refused, ModelRejected::Stale { .. }) {
            return None;
        }
    }
    None
}

/// Starts converting, validating and preparing a model off the loop.
fn spawn_preparation(controller: &RemoteController, msg: std::sync::Arc<HsmmModel>) -> Preparation {
    let settings = controller.settings().clone();
    let cancel = Cancel::new();
    let token = cancel.clone();
    let deadline = Instant::now() + Duration::from_nanos(settings.max_prepare_time);
    Preparation {
        model_id: msg.model_id.clone(),
        revision: msg.revision,
        handle: tokio::task::spawn_blocking(move || convert_and_prepare(&msg, &settings, &token)),
        cancel,
        deadline,
    }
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
            info!(model_id = %escape(&model_id), revision, states, "model in use");
        }
        Ok(ModelUpdate::Duplicate) => {}
        // Logged by its event.
        Ok(ModelUpdate::Pending { .. }) => {}
        Err(e) => {
            stats.models_rejected += 1;
            warn!(
                "model rejected, keeping the model in use: {}",
                escape(&e.to_string())
            );
        }
    }
}

/// A joint state's stamp is zero ("no time") or well formed and within
/// `max_skew` ns of the node's clock; otherwise it is dropped, counted and
/// warned about at a limited rate.
fn stamp_ok(
    msg: &JointState,
    (max_ahead, max_age): (i64, i64),
    stats: &mut Stats,
    warnings: &mut RateLimiter,
    now: Nanos,
) -> bool {
    if msg.header.stamp == Time::ZERO {
        return true;
    }
    match msgs::check_stamp(msg.header.stamp, Time::now().to_nanos(), max_ahead, max_age) {
        Ok(_) => true,
        Err(e) => {
            stats.bad_stamps += 1;
            if let Some(n) = warnings.allow("stamp", now) {
                warn!(
                    held_back = n,
                    dropped = stats.bad_stamps,
                    "joint state dropped: {e}"
                );
            }
            false
        }
    }
}

fn log_event(event: &Event, warnings: &mut RateLimiter) {
    match event {
        Event::Paired {
            session,
            model_id,
            previous,
            dropped_model,
            ..
        } => {
            let model_id = model_id.as_deref().map_or("(any)".into(), escape);
            match previous {
                Some(p) => warn!(
                    session = %escape(session),
                    %model_id,
                    previous = %escape(p),
                    dropped_model,
                    "paired with a new operator session (the previous one was silent for pairing_timeout)"
                ),
                None => {
                    info!(session = %escape(session), %model_id, dropped_model, "paired with the operator session")
                }
            }
        }
        Event::Reset {
            session,
            from,
            to,
            dropped_model,
            ..
        } => {
            let name = |m: &Option<String>| -> String {
                m.as_deref()
                    .map_or("(any)".into(), |s| escape(s).into_owned())
            };
            warn!(
                session = %escape(session),
                from = %name(from),
                to = %name(to),
                dropped_model,
                "the paired operator was reset: its models are those of the new model id"
            )
        }
        Event::ModelPending {
            at,
            model_id,
            revision,
            why,
        } => {
            if let Some(n) = warnings.allow("model_pending", *at) {
                info!(
                    held_back = n,
                    model_id = %escape(model_id),
                    revision,
                    "model kept pending: {}",
                    escape(&why.to_string())
                );
            }
        }
        Event::Adopted {
            model_id, revision, ..
        } => info!(model_id = %escape(model_id), revision, "pending model adopted"),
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
        Event::PlanFailed { at, error } => {
            if let Some(n) = warnings.allow("plan_failed", *at) {
                warn!(
                    held_back = n,
                    "cannot finish the task alone, holding: {error}"
                );
            }
        }
        Event::IntentIgnored { at, reason } => {
            if let Some(n) = warnings.allow("intent", *at) {
                warn!(held_back = n, "operator intent ignored: {}", escape(reason));
            }
        }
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
