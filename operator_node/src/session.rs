//! [`OperatorSession`]: the operator node's whole behaviour, with no I/O and no
//! clock (the quinn-proto shape of `shared/notes/style.md`).
//!
//! Inputs are `handle_*` calls, each with `now`, monotonic nanoseconds from any
//! fixed origin. Outputs are pulled with [`OperatorSession::poll_output`] until it
//! returns `None`; [`OperatorSession::poll_timeout`] says when to call it again if
//! no input arrives first.
//!
//! What it decides:
//! - **which samples are learned**: joint states are checked
//!   ([`crate::select`]), put on the model's grid ([`crate::resample`]) on their
//!   header stamps (receive time `now` when a stamp is zero), and go to the learner
//!   while a demonstration runs. Demonstrations are delimited by the recording gate,
//!   by arm motion ([`crate::segment`]; until the gate is first used) or come whole
//!   as trajectories ([`crate::trajectory`]).
//! - **when the model is published**: only when its revision changed since the last
//!   publication; while a demonstration runs at most once per
//!   `model_publish_interval`; always at its end; never while idle.
//! - **when it is saved**: at the end of every demonstration that changed it, and
//!   on shutdown.
//! - **heartbeat and teleoperation timing**: a heartbeat every period (missed ones
//!   are skipped, not bunched); each accepted joint state forwarded at most once and
//!   at most at the teleoperation rate.

use hsmm::{Model, OnlineLearner};
use msgs::{JointState, JointTrajectory, Time};
use tracing::{debug, info, warn};

use crate::resample::Resampler;
use crate::segment::{Segmenter, Sink};
use crate::select::{DropReason, Dropped, JointPicker};
use crate::settings::Settings;
use crate::trajectory::{self, RepeatFilter, TrajectoryError};
use crate::warn::RateLimit;

/// At most one warning that the model cannot be saved per this many ns (a
/// minute; issue 20: disk full or read-only).
pub const SAVE_WARNING_INTERVAL_NS: u64 = 60_000_000_000;

/// How learning starts.
#[derive(Debug, Clone)]
pub enum Start {
    /// From scratch, under a new model id.
    Fresh {
        /// The new model's id.
        model_id: String,
    },
    /// From a saved model (checked compatible with the settings: see
    /// [`crate::persist::check_compatible`]).
    Resume(Box<Model>),
}

/// What a goal name did ([`OperatorSession::handle_goal_name`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GoalNamed {
    /// A known name: its end state is the declared goal.
    Declared(usize),
    /// A new name: it will name the end state of the next demonstration.
    Pending,
    /// The goal and any pending name were cleared.
    Cleared,
}

/// What the session asks the binary to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Publish this model on the latched model topic.
    PublishModel(Box<Model>),
    /// Save this model to the model file (atomically).
    SaveModel(Box<Model>),
    /// Publish a heartbeat (stamped by the binary with its clock).
    Heartbeat,
    /// Publish the operator arm's joint state on the teleoperation topic.
    TeleopCommand(TeleopCommand),
}

/// The operator arm's latest joint state, operator joints only, unmirrored.
#[derive(Debug, Clone, PartialEq)]
pub struct TeleopCommand {
    /// The joint state's header stamp (zero if it had none).
    pub stamp: Time,
    /// In the order of the configured joints.
    pub positions: Vec<f64>,
    /// Empty when the joint state had none.
    pub velocities: Vec<f64>,
}

/// Where a demonstration came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The recording gate.
    Gate,
    /// Automatic segmentation by arm motion.
    Motion,
    /// A `JointTrajectory` message.
    Trajectory,
}

impl Source {
    fn name(self) -> &'static str {
        match self {
            Source::Gate => "gate",
            Source::Motion => "motion",
            Source::Trajectory => "trajectory",
        }
    }
}

/// A demonstration that was learned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Demonstration {
    /// How it was delimited (gate, motion or trajectory).
    pub source: Source,
    /// Grid samples learned.
    pub samples: u64,
    /// Grid time of the first sample, ns (sensor time of the joint states, or
    /// `time_from_start` of a trajectory); the others follow every `dt`.
    pub first_ns: i64,
}

/// Counters, for logs and tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// Joint states accepted.
    pub joint_states: u64,
    /// Joint states dropped, per [`DropReason::index`].
    pub dropped: [u64; DropReason::ALL.len()],
    /// Grid samples made from joint states.
    pub grid_samples: u64,
    /// Samples given to the learner.
    pub learned_samples: u64,
    /// Demonstrations learned (of any source).
    pub demonstrations: u64,
    /// Motion candidates too short to keep.
    pub discarded: u64,
    /// Recording-gate messages.
    pub recording_messages: u64,
    /// Trajectories learned.
    pub trajectories: u64,
    /// Trajectories ignored as repeats.
    pub trajectory_repeats: u64,
    /// Trajectories rejected (malformed or busy).
    pub trajectories_rejected: u64,
    /// Model publications handed out.
    pub publications: u64,
    /// Saves asked for.
    pub saves: u64,
    /// Saves that failed (disk full, read-only).
    pub failed_saves: u64,
    /// Heartbeats sent.
    pub heartbeats: u64,
    /// Heartbeats not sent because no joint state came within
    /// `heartbeat_input_timeout`.
    pub heartbeats_withheld: u64,
    /// Teleop commands sent.
    pub teleop_commands: u64,
    /// The last demonstration learned.
    pub last_demonstration: Option<Demonstration>,
    /// Merges of two states (state indices above the removed one moved down).
    pub merges: u64,
    /// Recordings learned through `~/learn_bag` ([`OperatorSession::adopt`]).
    pub bags: u64,
}

impl Stats {
    /// Joint states dropped for `reason`.
    pub fn dropped(&self, reason: DropReason) -> u64 {
        self.dropped[reason.index()]
    }
}

/// What a trajectory message did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectoryOutcome {
    /// Learned as one demonstration of this many grid samples.
    Learned {
        /// Grid samples learned.
        samples: u64,
    },
    /// The same message as one taken moments ago: ignored.
    Repeat,
}

/// Whether the joint-state times are header stamps or receive times.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Clock {
    Stamp,
    Receive,
}

/// A streaming demonstration under way.
#[derive(Debug, Clone, Copy)]
struct Running {
    source: Source,
    samples: u64,
    first_ns: Option<i64>,
}

impl Running {
    fn new(source: Source) -> Self {
        Self {
            source,
            samples: 0,
            first_ns: None,
        }
    }
}

/// The learner plus what the session records about demonstrations; the
/// segmenter's [`Sink`].
struct Learning {
    learner: OnlineLearner,
    running: Option<Running>,
    ended: Vec<Demonstration>,
    learned_samples: u64,
    discarded: u64,
    /// The state-cap warning was shown in this demonstration (once each).
    cap_warned: bool,
    /// Merges of states the session has not applied to its goal and names yet.
    merges: Vec<hsmm::Merge>,
}

impl Learning {
    fn begin(&mut self, source: Source) {
        self.end();
        self.cap_warned = false;
        self.learner.begin_demonstration();
        self.running = Some(Running::new(source));
    }

    fn observe(&mut self, t: i64, q: &[f64]) {
        let Some(run) = self.running.as_mut() else {
            return;
        };
        match self.learner.observe(q) {
            Ok(a) => {
                if a.capped && !self.cap_warned {
                    self.cap_warned = true;
                    warn!(
                        states = self.learner.state_count(),
                        "the model has reached max_states: new samples join their nearest state \
                         instead of opening a new one (raise max_states, or check the input)"
                    );
                }
                if let Some(m) = a.merged {
                    self.merges.push(m);
                }
                run.first_ns.get_or_insert(t);
                run.samples += 1;
                self.learned_samples += 1;
            }
            // Unreachable: samples are checked finite and of the model's size.
            Err(e) => warn!("sample not learned: {e}"),
        }
    }

    /// Ends the running demonstration; one without samples changed nothing and
    /// is not reported.
    fn end(&mut self) {
        if let Some(run) = self.running.take() {
            self.learner.end_demonstration();
            match run.first_ns {
                Some(first_ns) => self.ended.push(Demonstration {
                    source: run.source,
                    samples: run.samples,
                    first_ns,
                }),
                None => debug!(
                    source = run.source.name(),
                    "empty demonstration: nothing learned"
                ),
            }
        }
    }
}

impl Sink for Learning {
    fn begin(&mut self) {
        Learning::begin(self, Source::Motion);
    }
    fn sample(&mut self, t: i64, q: &[f64]) {
        self.observe(t, q);
    }
    fn end(&mut self) {
        Learning::end(self);
    }
    fn discard(&mut self, len: usize) {
        self.discarded += 1;
        debug!(
            samples = len,
            "motion too short to be a demonstration; discarded"
        );
    }
}

/// The operator node's logic. See the module docs.
pub struct OperatorSession {
    settings: Settings,
    learning: Learning,
    picker: JointPicker,
    resampler: Resampler,
    clock: Option<Clock>,
    /// `Some` while automatic segmentation is in use.
    segmenter: Option<Segmenter>,
    gate_on: bool,
    repeats: RepeatFilter,
    // Publish and save policy.
    published_revision: Option<u64>,
    last_publish_at: Option<u64>,
    publish_due: bool,
    saved_revision: Option<u64>,
    save_due: bool,
    /// The revision whose save failed: published without a second try.
    failed_save: Option<u64>,
    // Link timing.
    next_heartbeat: Option<u64>,
    next_teleop: u64,
    teleop_fresh: bool,
    latest_stamp: Time,
    latest_positions: Vec<f64>,
    latest_velocities: Vec<f64>,
    shutting_down: bool,
    stats: Stats,
    warnings: [RateLimit; DropReason::ALL.len()],
    /// The warning that a save failed: one a minute.
    save_warning: RateLimit,
    /// When the last joint state was accepted (the heartbeat's input).
    last_input: Option<u64>,
    /// The end state the operator's console declared (`/operator/goal`).
    goal: Option<usize>,
    /// The names of the goals, per state (`""`: unnamed); kept in the model file.
    goal_names: Vec<String>,
    /// A name declared before its goal exists: it names the end state of the next
    /// demonstration.
    pending_name: Option<String>,
    /// States were merged since the last publication: state indices of the
    /// published model are stale.
    merged_unpublished: bool,
    // Scratch for picking.
    positions: Vec<f64>,
    velocities: Vec<f64>,
}

impl OperatorSession {
    /// A session started at `now`. With [`Start::Resume`] the model is published
    /// once at the first [`poll_output`](Self::poll_output) (the remote may have
    /// missed it); it is already saved.
    pub fn new(settings: Settings, start: Start, now: u64) -> Result<Self, hsmm::LearnError> {
        let start_names = match &start {
            Start::Resume(model) => Some(model.goal_names.clone()),
            Start::Fresh { .. } => None,
        };
        let (learner, resumed) = match start {
            Start::Fresh { model_id } => {
                let mut l =
                    OnlineLearner::new(settings.learner, settings.joints.clone(), settings.dt)?;
                l.set_model_id(model_id);
                (l, None)
            }
            Start::Resume(model) => {
                let mut l =
                    OnlineLearner::from_model_capped(&model, settings.learner.max_states())?;
                // `rest.merge` applies to a resumed model too (persist::check_compatible).
                l.set_merge(settings.learner.rest().is_some_and(|r| r.merge));
                (l, Some(model.revision))
            }
        };
        let goal_names = match &start_names {
            Some(names) => names.clone(),
            None => Vec::new(),
        };
        let d = settings.joints.len();
        let segmenter = settings
            .segmentation
            .map(|cfg| Segmenter::new(cfg, settings.dt, d));
        Ok(Self {
            learning: Learning {
                learner,
                running: None,
                ended: Vec::new(),
                learned_samples: 0,
                discarded: 0,
                cap_warned: false,
                merges: Vec::new(),
            },
            picker: JointPicker::new(settings.joints.clone()),
            resampler: Resampler::new(settings.dt_ns, d),
            clock: None,
            segmenter,
            gate_on: false,
            repeats: RepeatFilter::new(settings.repeat_window_ns),
            published_revision: None,
            last_publish_at: None,
            publish_due: resumed.is_some(),
            saved_revision: resumed,
            save_due: false,
            failed_save: None,
            next_heartbeat: settings.heartbeat_period_ns.map(|_| now),
            next_teleop: now,
            teleop_fresh: false,
            latest_stamp: Time::ZERO,
            latest_positions: Vec::with_capacity(d),
            latest_velocities: Vec::with_capacity(d),
            shutting_down: false,
            stats: Stats::default(),
            warnings: Default::default(),
            save_warning: RateLimit::default(),
            last_input: None,
            goal: None,
            goal_names,
            pending_name: None,
            merged_unpublished: false,
            positions: Vec::with_capacity(d),
            velocities: Vec::with_capacity(d),
            settings,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The parameters that may change while the node runs (`ros2 param set`);
    /// every other one needs a restart.
    pub const DYNAMIC_PARAMETERS: &'static [&'static str] = &[
        "model_publish_rate",
        "teleop_rate",
        "warn_interval",
        "learn_bag.file",
        "learn_bag.joint_states_topic",
        "learn_bag.recording_topic",
        "learn_bag.demonstration_topic",
    ];

    /// Takes the [`DYNAMIC_PARAMETERS`](Self::DYNAMIC_PARAMETERS) of `new` (already
    /// validated); the rest of `new` is ignored.
    pub fn apply_dynamic(&mut self, new: &Settings) {
        self.settings.model_publish_interval_ns = new.model_publish_interval_ns;
        self.settings.teleop_period_ns = new.teleop_period_ns;
        self.settings.warn_interval_ns = new.warn_interval_ns;
        self.settings.learn_bag.clone_from(&new.learn_bag);
    }

    /// Takes `learned` (a recording learned on top of this session's model,
    /// [`crate::learn_bag`]) as the model's next revision: saved, then published,
    /// as at the end of a demonstration. Returns the new revision.
    ///
    /// A declared goal keeps its state (by index when the recording merged no
    /// states, else by its name; an unnamed one is cleared); goal names come with
    /// the model; a pending goal name still names the next live demonstration.
    ///
    /// # Errors
    /// [`Refused`](crate::learn_bag::Refused), changing nothing: a demonstration
    /// runs, or the model is no longer the one the recording was learned on
    /// (reset, or changed by live demonstrations).
    pub fn adopt(
        &mut self,
        learned: crate::learn_bag::Learned,
    ) -> Result<u64, crate::learn_bag::Refused> {
        use crate::learn_bag::Refused;
        if self.in_demonstration() || self.shutting_down {
            return Err(Refused::Demonstration);
        }
        if learned.base.model_id != self.model_id() {
            return Err(Refused::Reset {
                from: learned.base.model_id,
                to: self.model_id().to_string(),
            });
        }
        if learned.base.revision != self.revision() {
            return Err(Refused::Changed {
                from: learned.base.revision,
                to: self.revision(),
            });
        }
        let mut learner =
            OnlineLearner::from_model_capped(&learned.model, self.settings.learner.max_states())
                .map_err(|e| Refused::Learner(e.to_string()))?;
        learner.set_merge(self.settings.learner.rest().is_some_and(|r| r.merge));
        let new_names = learned.model.goal_names.clone();
        let merged = learned.stats.merges > 0;
        self.goal = match self.goal {
            Some(g) if !merged => Some(g),
            Some(g) => self
                .goal_names
                .get(g)
                .filter(|n| !n.is_empty())
                .and_then(|n| new_names.iter().position(|m| m == n)),
            None => None,
        };
        self.goal_names = new_names;
        self.merged_unpublished |= merged;
        self.learning.learner = learner;
        self.learning.learned_samples += learned.stats.learned_samples;
        self.learning.discarded += learned.stats.discarded;
        self.stats.demonstrations += learned.stats.demonstrations;
        self.stats.merges += learned.stats.merges;
        if learned.stats.last_demonstration.is_some() {
            self.stats.last_demonstration = learned.stats.last_demonstration;
        }
        self.stats.bags += 1;
        self.save_due = true;
        self.publish_due = true;
        info!(
            demonstrations = learned.stats.demonstrations,
            samples = learned.stats.learned_samples,
            revision = self.revision(),
            states = self.learning.learner.state_count(),
            "recording learned"
        );
        Ok(self.revision())
    }

    /// The id of the model learned now.
    pub fn model_id(&self) -> &str {
        self.learning.learner.model_id()
    }

    /// Counters.
    pub fn stats(&self) -> Stats {
        let mut s = self.stats.clone();
        s.learned_samples = self.learning.learned_samples;
        s.discarded = self.learning.discarded;
        s
    }

    /// `/operator/goal`: the end state the operator is heading for (`hsmm
    /// info` lists the end states); −1 clears it. Refused, changing nothing,
    /// when it is not an end state of the model now.
    pub fn handle_goal(&mut self, goal: i32) -> Result<Option<usize>, String> {
        if goal == -1 {
            self.goal = None;
            return Ok(None);
        }
        let ends = self.model().map(|m| m.end_states()).unwrap_or_default();
        match usize::try_from(goal) {
            Ok(state) if ends.contains(&state) => {
                self.goal = Some(state);
                Ok(self.goal)
            }
            _ => Err(format!(
                "goal {goal} is not an end state of the model now (end states: {ends:?}); -1 clears the goal"
            )),
        }
    }

    /// The operator's intent for its heartbeat: the declared goal, for the
    /// revision published last (the newest the remote can hold), probability 1.
    pub fn intent(&self) -> Option<msgs::Intent> {
        if self.merged_unpublished {
            return None;
        }
        Some(msgs::Intent {
            revision: self.published_revision?,
            state: u32::try_from(self.goal?).ok()?,
            probability: 1.0,
        })
    }

    /// The heartbeat's `frame_id` for the operator session `session_id`
    /// ([`msgs::HeartbeatFrame`]): the model id learned under now (a `~/reset`
    /// changes it, and the remote drops the old model), the newest revision
    /// published (0 before the first: the remote uses no revision ahead of it),
    /// and the intent, if any.
    pub fn heartbeat_frame(&self, session_id: &str) -> String {
        msgs::HeartbeatFrame::format_announcing(
            session_id,
            self.learning.learner.model_id(),
            self.published_revision.unwrap_or(0),
            self.intent().as_ref(),
        )
    }

    /// The model's revision now.
    pub fn revision(&self) -> u64 {
        self.learning.learner.revision()
    }

    /// The model now (`None` before the first sample).
    pub fn model(&self) -> Option<Model> {
        let mut model = self.learning.learner.model()?;
        if self.goal_names.iter().any(|n| !n.is_empty()) {
            let mut names = self.goal_names.clone();
            names.resize(model.state_count(), String::new());
            model.goal_names = names;
        }
        Some(model)
    }

    /// `/operator/goal_name`: the goal by the name the operator gave it. A known
    /// name declares its end state (as [`handle_goal`](Self::handle_goal)); a new
    /// one names the end state of the next demonstration (and declares it once
    /// that has ended); `""` clears the goal and a pending name.
    pub fn handle_goal_name(&mut self, name: &str) -> Result<GoalNamed, String> {
        if name.is_empty() {
            self.goal = None;
            self.pending_name = None;
            return Ok(GoalNamed::Cleared);
        }
        if !hsmm::model::valid_goal_name(name) {
            return Err(format!(
                "goal name {:?}: use 1-32 characters of A-Z a-z 0-9 _ . -",
                name.chars().take(40).collect::<String>()
            ));
        }
        match self.goal_names.iter().position(|n| n == name) {
            Some(state) => {
                self.goal = Some(state);
                self.pending_name = None;
                Ok(GoalNamed::Declared(state))
            }
            None => {
                self.pending_name = Some(name.to_string());
                Ok(GoalNamed::Pending)
            }
        }
    }

    /// The name of the end state of the demonstration that just ended, if one
    /// was pending; the goal becomes that state.
    fn name_ended_demonstration(&mut self) {
        let (Some(name), Some(state)) = (
            self.pending_name.clone(),
            self.learning.learner.last_end_state(),
        ) else {
            return;
        };
        self.pending_name = None;
        if self.goal_names.len() <= state {
            self.goal_names.resize(state + 1, String::new());
        }
        let old = &self.goal_names[state];
        if !old.is_empty() && old != &name {
            warn!(state, name = %name, already = %old, "end state already named: keeping its name");
        } else {
            info!(state, name = %name, "goal named");
            self.goal_names[state] = name;
        }
        self.goal = Some(state);
    }

    /// Whether a demonstration is being learned right now.
    pub fn in_demonstration(&self) -> bool {
        self.learning.learner.in_demonstration()
    }

    /// Whether automatic segmentation is still in use.
    pub fn auto_segmentation(&self) -> bool {
        self.segmenter.is_some()
    }

    /// A `sensor_msgs/JointState` received at `now`, with the node's wall clock
    /// `wall_ns` (ns since the epoch, as stamps are): a non-zero stamp further
    /// than `max_stamp_skew` from it is dropped and counted
    /// ([`DropReason::BadStamp`]), so that one stamp an hour ahead cannot blind
    /// the operator for that hour, and `sec = 2³¹−1` cannot make the resampler
    /// fill a 12-year gap.
    pub fn handle_joint_state_at(&mut self, now: u64, wall_ns: i64, msg: &JointState) {
        if self.shutting_down {
            return;
        }
        if msg.header.stamp != Time::ZERO {
            let ahead = self.settings.max_stamp_skew_ns as i64;
            let age = self.settings.max_stamp_age_ns as i64;
            if let Err(e) = msgs::check_stamp(msg.header.stamp, wall_ns, ahead, age) {
                self.drop_input(
                    now,
                    Dropped {
                        reason: DropReason::BadStamp,
                        detail: e.to_string(),
                    },
                );
                return;
            }
        }
        self.handle_joint_state(now, msg);
    }

    /// A `sensor_msgs/JointState` received at `now` (its stamp not checked
    /// against a wall clock: [`handle_joint_state_at`](Self::handle_joint_state_at)
    /// does that; a malformed `nanosec ≥ 10⁹` is refused here).
    pub fn handle_joint_state(&mut self, now: u64, msg: &JointState) {
        if self.shutting_down {
            return;
        }
        if msg.header.stamp.nanosec >= 1_000_000_000 {
            self.drop_input(
                now,
                Dropped {
                    reason: DropReason::BadStamp,
                    detail: format!("nanosec = {} is not below 1e9", msg.header.stamp.nanosec),
                },
            );
            return;
        }
        if let Err(d) = self
            .picker
            .pick(msg, &mut self.positions, &mut self.velocities)
        {
            self.drop_input(now, d);
            return;
        }
        let (clock, t) = if msg.header.stamp == Time::ZERO {
            (Clock::Receive, now as i64)
        } else {
            (Clock::Stamp, msg.header.stamp.to_nanos())
        };
        if self.clock.is_some_and(|c| c != clock) {
            warn!(
                "joint states switched between stamped and unstamped (zero stamp): \
                 the resampling starts over"
            );
            self.restart_stream();
        }
        self.clock = Some(clock);
        if !self.resampler.accepts(t) {
            let last = self.resampler.last_time().unwrap_or(0);
            self.drop_input(
                now,
                Dropped {
                    reason: DropReason::StaleStamp,
                    detail: format!("stamp {t} ns after {last} ns"),
                },
            );
            return;
        }
        self.stats.joint_states += 1;
        self.last_input = Some(self.last_input.map_or(now, |t| t.max(now)));
        self.latest_stamp = msg.header.stamp;
        self.latest_positions.clone_from(&self.positions);
        self.latest_velocities.clone_from(&self.velocities);
        self.teleop_fresh = self.settings.teleop_period_ns.is_some();

        let (learning, segmenter, grid) = (
            &mut self.learning,
            &mut self.segmenter,
            &mut self.stats.grid_samples,
        );
        let gate_on = self.gate_on;
        self.resampler.push(t, &self.positions, |tg, q| {
            *grid += 1;
            if gate_on {
                learning.observe(tg, q);
            } else if let Some(seg) = segmenter.as_mut() {
                seg.push(tg, q, learning);
            }
        });
        self.after_learning();
    }

    /// A recording-gate message (`std_msgs/Bool`) received at `now`.
    pub fn handle_recording(&mut self, _now: u64, on: bool) {
        if self.shutting_down {
            return;
        }
        self.stats.recording_messages += 1;
        if let Some(mut seg) = self.segmenter.take() {
            info!("recording gate in use: automatic segmentation by motion is off from now on");
            seg.finish(&mut self.learning);
        }
        match (on, self.gate_on) {
            (true, false) => {
                self.gate_on = true;
                self.resampler.reset();
                self.learning.begin(Source::Gate);
                info!("recording: demonstration started");
            }
            (false, true) => {
                self.gate_on = false;
                self.learning.end();
                self.resampler.reset();
            }
            _ => debug!(on, "recording gate unchanged"),
        }
        self.after_learning();
    }

    /// A whole demonstration (`trajectory_msgs/JointTrajectory`) received at `now`.
    pub fn handle_trajectory(
        &mut self,
        now: u64,
        msg: &JointTrajectory,
    ) -> Result<TrajectoryOutcome, TrajectoryError> {
        let result = self.take_trajectory(now, msg);
        match &result {
            Ok(TrajectoryOutcome::Repeat) => {
                self.stats.trajectory_repeats += 1;
                info!("trajectory repeated (same stamp and content): ignored");
            }
            Ok(TrajectoryOutcome::Learned { .. }) => self.stats.trajectories += 1,
            Err(e) => {
                self.stats.trajectories_rejected += 1;
                warn!("trajectory rejected: {e}");
            }
        }
        self.after_learning();
        result
    }

    fn take_trajectory(
        &mut self,
        now: u64,
        msg: &JointTrajectory,
    ) -> Result<TrajectoryOutcome, TrajectoryError> {
        let checked = trajectory::check(msg, &self.settings.joints, self.settings.dt_ns)?;
        if self.repeats.is_repeat(now, msg) {
            return Ok(TrajectoryOutcome::Repeat);
        }
        if self.shutting_down || self.gate_on || self.learning.running.is_some() {
            return Err(TrajectoryError::Busy);
        }
        self.learning.begin(Source::Trajectory);
        let learning = &mut self.learning;
        let samples = checked.resample(self.settings.dt_ns, |t, q| learning.observe(t, q));
        self.learning.end();
        self.repeats.remember(now, msg);
        Ok(TrajectoryOutcome::Learned { samples })
    }

    /// Ctrl-C / SIGTERM at `now`: a running demonstration ends (what was learned
    /// stays learned), then the model is saved and published if it changed. After
    /// this, only those outputs come; inputs are ignored.
    pub fn handle_shutdown(&mut self, _now: u64) {
        if self.shutting_down {
            return;
        }
        if let Some(seg) = self.segmenter.as_mut() {
            seg.finish(&mut self.learning);
        }
        self.gate_on = false;
        self.learning.end();
        self.after_learning();
        self.shutting_down = true;
        self.save_due = true;
        self.publish_due = true;
    }

    /// The binary could not save the model (disk full, read-only directory):
    /// learning and the heartbeat go on, the next end of a demonstration (or the
    /// shutdown) tries again, and the revision is not published (the binary's
    /// [`crate::persist::PublishGate::save_failed`]). Returns the warning to log —
    /// one a minute ([`SAVE_WARNING_INTERVAL_NS`]), naming the file's error and
    /// how many failures it sums up — or `None` within the minute.
    pub fn handle_save_failed(&mut self, now: u64, error: &str) -> Option<String> {
        self.saved_revision = None;
        self.failed_save = Some(self.revision());
        self.stats.failed_saves += 1;
        let held_back = self.save_warning.allow(now, SAVE_WARNING_INTERVAL_NS)?;
        let more = if held_back > 0 {
            format!(" ({held_back} more failed saves in the last minute not shown)")
        } else {
            String::new()
        };
        Some(format!(
            "cannot save the model (revision {}): {error}; learning and the heartbeat go on, \
             revisions that could not be saved are not published{more}",
            self.revision()
        ))
    }

    /// The next output, if one is due at `now`.
    ///
    /// A revision is saved before it is published (durable before seen): a remote
    /// can never hold a revision that a restarted operator no longer has, so a
    /// kill -9 in the middle of a demonstration loses no published revision.
    pub fn poll_output(&mut self, now: u64) -> Option<Output> {
        let revision = self.revision();
        let changed = self.unpublished();
        let publish_now =
            changed && (self.publish_due || self.publish_time().is_some_and(|t| now >= t));
        let unsaved = self.saved_revision != Some(revision) && self.failed_save != Some(revision);
        if self.save_due || (publish_now && unsaved) {
            self.save_due = false;
            if self.saved_revision != Some(revision) {
                if let Some(model) = self.model() {
                    self.saved_revision = Some(revision);
                    self.stats.saves += 1;
                    return Some(Output::SaveModel(Box::new(model)));
                }
            }
        }
        if publish_now {
            if let Some(model) = self.model() {
                self.publish_due = false;
                self.published_revision = Some(revision);
                self.merged_unpublished = false;
                self.last_publish_at = Some(now);
                self.stats.publications += 1;
                return Some(Output::PublishModel(Box::new(model)));
            }
        }
        self.publish_due = false;
        if self.shutting_down {
            return None;
        }
        if let (Some(next), Some(period)) = (self.next_heartbeat, self.settings.heartbeat_period_ns)
        {
            if now >= next {
                // The next beat one period on; if the caller was late by more
                // than a period, skip the missed ones instead of bunching them.
                let after = next.saturating_add(period);
                self.next_heartbeat = Some(if after <= now { now + period } else { after });
                if self.input_alive(now) {
                    self.stats.heartbeats += 1;
                    return Some(Output::Heartbeat);
                }
                // Blind: no heartbeat, so the remote does not take the link for alive.
                self.stats.heartbeats_withheld += 1;
            }
        }
        if let Some(period) = self.settings.teleop_period_ns {
            if self.teleop_fresh && now >= self.next_teleop {
                self.teleop_fresh = false;
                self.next_teleop = now.saturating_add(period);
                self.stats.teleop_commands += 1;
                return Some(Output::TeleopCommand(TeleopCommand {
                    stamp: self.latest_stamp,
                    positions: self.latest_positions.clone(),
                    velocities: self.latest_velocities.clone(),
                }));
            }
        }
        None
    }

    /// When [`poll_output`](Self::poll_output) has something next if no input comes
    /// first (a time in the past: now). `None`: nothing until the next input.
    pub fn poll_timeout(&self) -> Option<u64> {
        let changed = self.unpublished();
        if self.save_due || (self.publish_due && changed) {
            return Some(0);
        }
        if self.shutting_down {
            return None;
        }
        let publish = if changed { self.publish_time() } else { None };
        let teleop = self.teleop_fresh.then_some(self.next_teleop);
        [self.next_heartbeat, publish, teleop]
            .into_iter()
            .flatten()
            .min()
    }

    /// Whether the model changed since it was last published (a model never
    /// published counts as changed once it has a sample).
    fn unpublished(&self) -> bool {
        let revision = self.revision();
        match self.published_revision {
            Some(p) => p != revision,
            None => revision > 0,
        }
    }

    /// When a publication during a demonstration is allowed, if one runs.
    fn publish_time(&self) -> Option<u64> {
        if !self.learning.learner.in_demonstration() {
            return None;
        }
        let interval = self.settings.model_publish_interval_ns?;
        Some(match self.last_publish_at {
            Some(t) => t.saturating_add(interval),
            None => 0,
        })
    }

    /// States the learner merged: the declared goal and the goal names follow
    /// them to their new indices (a merged-away name goes to the state it went
    /// into, unless that one has a name). Until the next publication the remote
    /// holds the old indices, so the heartbeat carries no intent meanwhile.
    fn apply_merges(&mut self) {
        for m in std::mem::take(&mut self.learning.merges) {
            if m.removed < self.goal_names.len() {
                let gone = self.goal_names.remove(m.removed);
                let kept = &mut self.goal_names[m.kept];
                if kept.is_empty() {
                    *kept = gone;
                } else if !gone.is_empty() && *kept != gone {
                    warn!(kept = m.kept, name = %kept, dropped = %gone, "two named goals merged: keeping the first name");
                }
            }
            self.goal = self.goal.map(|g| m.map(g));
            self.merged_unpublished = true;
            self.stats.merges += 1;
            debug!(kept = m.kept, removed = m.removed, "states merged");
        }
    }

    /// Logs the demonstrations that ended and schedules saving and publishing.
    fn after_learning(&mut self) {
        self.apply_merges();
        if !self.learning.ended.is_empty() {
            self.name_ended_demonstration();
        }
        for demo in std::mem::take(&mut self.learning.ended) {
            self.stats.demonstrations += 1;
            self.stats.last_demonstration = Some(demo);
            self.save_due = true;
            self.publish_due = true;
            info!(
                source = demo.source.name(),
                samples = demo.samples,
                first_ns = demo.first_ns,
                dt_ns = self.settings.dt_ns,
                revision = self.revision(),
                states = self.learning.learner.state_count(),
                "demonstration learned"
            );
        }
    }

    fn restart_stream(&mut self) {
        if let Some(seg) = self.segmenter.as_mut() {
            seg.finish(&mut self.learning);
        }
        self.resampler.reset();
    }

    /// Whether a joint state was accepted within `heartbeat_input_timeout`
    /// (always, when the timeout is off).
    fn input_alive(&self, now: u64) -> bool {
        match self.settings.heartbeat_input_timeout_ns {
            None => true,
            Some(timeout) => self
                .last_input
                .is_some_and(|t| now.saturating_sub(t) <= timeout),
        }
    }

    fn drop_input(&mut self, now: u64, d: Dropped) {
        let i = d.reason.index();
        self.stats.dropped[i] += 1;
        if let Some(held_back) = self.warnings[i].allow(now, self.settings.warn_interval_ns) {
            warn!(
                dropped = self.stats.dropped[i],
                since_last_warning = held_back + 1,
                "joint state dropped: {} ({})",
                d.reason,
                d.detail
            );
        }
    }
}
