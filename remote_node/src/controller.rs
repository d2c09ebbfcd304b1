//! [`RemoteController`]: the remote node without DDS and without a clock.
//!
//! Inputs are `handle_*(now, message)`; outputs are polled: [`poll_command`]
//! runs a control tick when one is due and returns the joint command,
//! [`poll_status`] a status report when one is due (periodically and after every
//! mode change), [`poll_event`] what the node should log; [`poll_timeout`] says
//! when to call again. `now` is the node's monotonic clock in nanoseconds.
//!
//! # Modes (decided at each control tick)
//! | from | to | when |
//! |---|---|---|
//! | waiting | teleop | a heartbeat within `heartbeat_timeout` |
//! | teleop | autonomous | the first tick with `now − last heartbeat > heartbeat_timeout`, with a model |
//! | teleop | hold | the same, without a model |
//! | autonomous | teleop | `resume_policy: teleop`, heartbeats steady over `resume_delay` |
//! | autonomous | hold / teleop | the motion finished (teleop if the heartbeat is steady) |
//! | autonomous | hold | no plan can be made (no situation, bad explicit goal) |
//! | hold | teleop | heartbeats steady over `resume_delay` |
//!
//! Motion only ever comes from the reference state, stepped within the limits
//! ([`crate::limits`]), so no switch makes the command jump; without fresh joint
//! states no motion is commanded (position mode: nothing is sent, the robot holds
//! its last command; velocity mode: zero velocities).
//!
//! [`poll_command`]: RemoteController::poll_command
//! [`poll_status`]: RemoteController::poll_status
//! [`poll_event`]: RemoteController::poll_event
//! [`poll_timeout`]: RemoteController::poll_timeout

use std::collections::VecDeque;

use hsmm::{Gains, LqrError};
use msgs::{HsmmModel, JointState};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

use crate::autonomy::{posterior_of, GoalBelief, GoalRequest, GoalSource, Plan, PlanError};
use crate::config::{CommandMode, ResumePolicy, Settings};
use crate::feedback::{pick, History, InputError};
use crate::limits::Reference;
use crate::model_cache::{ModelRejected, ModelSession, ModelUpdate, PendingModel};
use crate::output::{Command, Mode, Status};
use crate::pairing::{Foreign, Heard, Pairing};
use crate::session::{Installed, Verdict};
use crate::time::{nanos_to_secs, secs_to_nanos, Nanos};

/// Most control periods one late tick integrates.
pub const MAX_CATCH_UP: u64 = 10;

/// Something worth a log line.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// The mode changed at a tick.
    ModeChanged {
        /// When, on the node's clock.
        at: Nanos,
        /// The mode before.
        from: Mode,
        /// The mode after.
        to: Mode,
    },
    /// An autonomous motion was planned.
    Planned {
        /// When, on the node's clock.
        at: Nanos,
        /// The goal it heads for, with its source and probability; `None`: none (waiting at a branch point).
        goal: Option<GoalBelief>,
        /// The state it starts in.
        first_state: usize,
        /// Its length, control steps.
        steps: usize,
    },
    /// No autonomous motion could be planned: the arm holds.
    PlanFailed {
        /// When, on the node's clock.
        at: Nanos,
        /// Why.
        error: PlanError,
    },
    /// The operator's intent was not used (foreign, stale, malformed).
    IntentIgnored {
        /// When, on the node's clock.
        at: Nanos,
        /// Why it was not used.
        reason: String,
    },
    /// The arm was too far from the reference; the reference restarted from it.
    Resynced {
        /// When, on the node's clock.
        at: Nanos,
        /// The distance that triggered it, rad.
        error: f64,
    },
    /// The remote paired with an operator session ([`crate::pairing`]).
    Paired {
        /// When, on the node's clock.
        at: Nanos,
        /// The session paired with.
        session: String,
        /// Its model id, if it sent one.
        model_id: Option<String>,
        /// The session paired before, if any.
        previous: Option<String>,
        /// The model in use was not the new session's and was dropped (or,
        /// ahead of its announcement, went back to pending).
        dropped_model: bool,
    },
    /// The paired operator was reset: it names another model id
    /// ([`crate::pairing::Heard::Reset`]).
    Reset {
        /// When the heartbeat naming the new id arrived.
        at: Nanos,
        /// The paired session.
        session: String,
        /// The model id it named before.
        from: Option<String>,
        /// The model id it names now.
        to: Option<String>,
        /// The model in use (of the old id) was dropped.
        dropped_model: bool,
    },
    /// A model is kept pending: not (yet) the paired operator's.
    ModelPending {
        /// When.
        at: Nanos,
        /// The model's id.
        model_id: String,
        /// Its revision.
        revision: u64,
        /// Why it is not the paired operator's yet.
        why: crate::pairing::NotYet,
    },
    /// A pending model was found to be the paired operator's and is in use now.
    Adopted {
        /// When.
        at: Nanos,
        /// The model's id.
        model_id: String,
        /// Its revision.
        revision: u64,
    },
}

/// A `/remote/goal` value that cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GoalError {
    /// Below −1.
    #[error("goal {0}: use an end state (>= 0), or -1 to infer the goal")]
    Negative(i32),
    /// No end state of the model in use has this name.
    #[error("no end state of the model in use is named {name:?} (names: {known:?})")]
    UnknownName {
        /// The name asked for.
        name: String,
        /// The end states' names.
        known: Vec<String>,
    },
    /// Not an end state of the model in use.
    #[error("goal {goal} is not an end state of the model in use (end states: {end_states:?})")]
    NotEndState {
        /// The goal asked for.
        goal: usize,
        /// The end states of the model in use.
        end_states: Vec<usize>,
    },
}

/// The operator's intent as the last heartbeat of the paired session carried it.
#[derive(Debug, Clone)]
struct HeardIntent {
    /// The model id the heartbeat named, if any.
    model_id: Option<String>,
    intent: msgs::Intent,
}

/// The operator's command, mapped onto the remote arm.
#[derive(Debug, Clone)]
struct TeleopTarget {
    at: Nanos,
    x: DVector<f64>,
    v: DVector<f64>,
    /// The command carried velocities (else `v` is zero, not a measurement).
    has_velocity: bool,
}

/// The goal belief of teleop to estimate: the forward variable over the goal
/// window costs `O(K·d_max + K²)` a sample (16 ms of CPU for the 26 samples of
/// a K = 35 model in a debug build, more than a control period), so it is not
/// computed on the control loop. The caller takes it
/// ([`RemoteController::take_belief_job`]), runs it on another thread
/// ([`BeliefJob::run`], pure) and hands the result back
/// ([`RemoteController::handle_belief`]).
#[derive(Debug)]
pub struct BeliefJob {
    /// The model it was started with (its result is dropped if another is in
    /// use by then).
    model: std::sync::Arc<crate::PreparedModel>,
    window: Vec<Vec<f64>>,
    weight: f64,
}

/// What a [`BeliefJob`] found: the goal posterior over the window, if the
/// window could be explained by the model.
#[derive(Debug)]
pub struct BeliefEstimate {
    model: std::sync::Arc<crate::PreparedModel>,
    posterior: Option<Vec<(usize, f64)>>,
}

impl BeliefJob {
    /// The goal posterior over the window (the forward filter of
    /// [`hsmm::Generator::situation_start`], one sample at a time).
    pub fn run(self) -> BeliefEstimate {
        let generator = &self.model.generator;
        let posterior = generator
            .situation_start(self.weight)
            .and_then(|mut estimate| {
                for x in &self.window {
                    generator.situation_push(&mut estimate, x)?;
                }
                generator.situation_finish(&estimate)
            })
            .ok()
            .map(|situation| posterior_of(&self.model, &situation));
        BeliefEstimate {
            model: self.model,
            posterior,
        }
    }
}

/// An autonomous motion to plan: [`Plan::new`] samples the model from the
/// arm's situation and rolls the LQR out (26–58 ms of CPU for a K = 35 model in
/// a debug build, several control periods), so it is not computed on the
/// control loop. The caller takes it ([`RemoteController::take_plan_job`]),
/// runs it on another thread ([`PlanJob::run`], pure) and hands the result back
/// ([`RemoteController::handle_plan`]); meanwhile the arm brakes to a hold, as
/// in autonomous mode without a plan. The controller's random generator travels
/// with the job and comes back with its result, so a run is the same whatever
/// thread plans it.
#[derive(Debug)]
pub struct PlanJob {
    /// Which plan request this is (a result for an older one is dropped).
    epoch: u64,
    model: std::sync::Arc<crate::PreparedModel>,
    window: Vec<Vec<f64>>,
    goal_window: Vec<Vec<f64>>,
    request: GoalRequest,
    settings: Settings,
    rng: ChaCha8Rng,
}

/// What a [`PlanJob`] made.
#[derive(Debug)]
pub struct PlanOutcome {
    epoch: u64,
    model: std::sync::Arc<crate::PreparedModel>,
    rng: ChaCha8Rng,
    result: Result<Plan, PlanError>,
}

impl PlanJob {
    /// The plan ([`Plan::new`]).
    pub fn run(mut self) -> PlanOutcome {
        let result = Plan::new(
            self.model.clone(),
            &self.window,
            &self.goal_window,
            self.request,
            &self.settings,
            &mut self.rng,
        );
        PlanOutcome {
            epoch: self.epoch,
            model: self.model,
            rng: self.rng,
            result,
        }
    }
}

/// The remote node's logic (module docs).
#[derive(Debug)]
pub struct RemoteController {
    settings: Settings,
    /// The pairing, the model in use and the pending ones ([`crate::session`]).
    models: ModelSession,
    /// A pending model adopted by a heartbeat, for the caller to prepare
    /// ([`take_model_to_prepare`](Self::take_model_to_prepare)).
    to_prepare: Option<std::sync::Arc<HsmmModel>>,
    rng: ChaCha8Rng,
    mode: Mode,
    status_due_to_change: bool,
    /// Statuses of modes entered and left before a status reported them (two
    /// changes within one tick): every mode entered is reported, in order.
    unreported: VecDeque<Status>,
    /// The mode was entered after the last status.
    mode_unreported: bool,
    events: VecDeque<Event>,
    last_heartbeat: Option<Nanos>,
    /// First heartbeat after the last gap longer than the timeout.
    streak_start: Nanos,
    history: History,
    reference: Option<Reference>,
    teleop_gains: Gains,
    teleop_target: Option<TeleopTarget>,
    plan: Option<Plan>,
    /// Counts the plan requests: a new one at every switch to autonomous and
    /// every re-plan (a result of an older one is dropped).
    plan_epoch: u64,
    /// A plan started, for the caller to take ([`PlanJob`]).
    plan_job: Option<PlanJob>,
    /// One was taken and its result is not back yet (it holds `rng`).
    plan_running: bool,
    goal_request: Option<usize>,
    belief: Option<GoalBelief>,
    /// A belief estimate started, for the caller to take.
    belief_job: Option<BeliefJob>,
    /// One was taken and its result is not back yet.
    belief_running: bool,
    next_tick: Nanos,
    next_status: Nanos,
    /// Held by the user (`~/hold`) until `~/release`.
    held: bool,
    /// The paired operator's intent, from its last heartbeat.
    intent: Option<HeardIntent>,
    /// In hold at a branch point, waiting for the goal to become certain.
    waiting: bool,
    /// Why the node is in its mode (the status' `reason`).
    reason: String,
}

impl RemoteController {
    /// A controller in `waiting`, with no model; the first tick and status are due
    /// at `now`.
    pub fn new(settings: Settings, now: Nanos) -> Result<Self, LqrError> {
        let d = settings.joint_names.len();
        // Teleop tracks its target like a state with Σ = teleop_variance·I (eq. 3).
        let sigma = DMatrix::identity(d, d) * settings.teleop_variance;
        let teleop_gains = Gains::for_covariance(0, &sigma, settings.period_secs, settings.lqr)?;
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(settings.seed),
            goal_request: settings.goal,
            models: ModelSession::new(Pairing::new(
                settings.operator_session.clone(),
                settings.pairing_timeout,
            )),
            to_prepare: None,
            mode: Mode::Waiting,
            status_due_to_change: false,
            unreported: VecDeque::new(),
            mode_unreported: false,
            events: VecDeque::new(),
            last_heartbeat: None,
            streak_start: 0,
            history: History::default(),
            reference: None,
            teleop_gains,
            teleop_target: None,
            plan: None,
            plan_epoch: 0,
            plan_job: None,
            plan_running: false,
            belief: None,
            belief_job: None,
            belief_running: false,
            next_tick: now,
            next_status: now,
            held: false,
            intent: None,
            waiting: false,
            reason: String::new(),
            settings,
        })
    }

    /// The parameters that may change while the node runs (`ros2 param set`);
    /// every other one needs a restart.
    pub const DYNAMIC_PARAMETERS: &'static [&'static str] = &[
        "heartbeat_timeout",
        "resume_delay",
        "resume_policy",
        "command_timeout",
    ];

    /// Takes the [`DYNAMIC_PARAMETERS`](Self::DYNAMIC_PARAMETERS) of `new` (already
    /// validated); the rest of `new` is ignored.
    pub fn apply_dynamic(&mut self, new: &Settings) {
        self.settings.heartbeat_timeout = new.heartbeat_timeout;
        self.settings.resume_delay = new.resume_delay;
        self.settings.resume_policy = new.resume_policy;
        self.settings.command_timeout = new.command_timeout;
    }

    /// `~/hold`: hold position whatever the link does, from the next tick, until
    /// [`release`](Self::release). An autonomous motion is abandoned.
    pub fn hold(&mut self, now: Nanos) {
        self.held = true;
        self.set_mode(now, Mode::Hold);
        self.set_reason("held by ~/hold until ~/release");
    }

    /// `~/release`: the mode machine runs again from hold (teleop once the link
    /// is restored, `resume_delay` of steady heartbeats counted from now).
    pub fn release(&mut self, now: Nanos) {
        if self.held {
            self.held = false;
            self.streak_start = self.streak_start.max(now);
        }
    }

    /// Whether held by [`hold`](Self::hold).
    pub fn held(&self) -> bool {
        self.held
    }

    /// The settings in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The model in use.
    pub fn model(&self) -> Option<&std::sync::Arc<crate::PreparedModel>> {
        self.models.current()
    }

    /// The model in use if it is the paired operator's (paired, its model id,
    /// not ahead of the announcement); `None` before the pairing or while the
    /// model in use is only provisional.
    pub fn paired_model(&self) -> Option<&std::sync::Arc<crate::PreparedModel>> {
        let m = self.models.current()?;
        self.models
            .pairing()
            .model_is_paired(m.model_id(), m.revision())
            .ok()
            .map(|_| m)
    }

    /// The autonomous motion being tracked (or the last one).
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// In hold at a branch point, waiting for the goal to become certain (the
    /// plan that led there is kept: [`plan`](Self::plan)).
    pub fn waiting_for_goal(&self) -> bool {
        self.mode == Mode::Hold && self.waiting
    }

    /// The reference state `[x; ẋ]`, once the arm has been seen.
    pub fn reference(&self) -> Option<&Reference> {
        self.reference.as_ref()
    }

    // ------------------------------------------------------------------ inputs

    /// A heartbeat of the anonymous session (`frame_id` empty): see
    /// [`handle_heartbeat_from`](Self::handle_heartbeat_from).
    pub fn handle_heartbeat(&mut self, now: Nanos) {
        let _ = self.handle_heartbeat_from(now, "");
    }

    /// A heartbeat with `frame_id` (`"<session>;<model_id>"`): it keeps the link
    /// alive only if it is from the paired session ([`crate::pairing`]), and may
    /// pair; a foreign one changes nothing.
    pub fn handle_heartbeat_from(&mut self, now: Nanos, frame_id: &str) -> Result<(), Foreign> {
        let beat = self.models.heartbeat(now, frame_id)?;
        let frame = msgs::HeartbeatFrame::parse(frame_id);
        self.intent = match frame.intent {
            Some(Ok(intent)) => Some(HeardIntent {
                model_id: frame.model_id.map(str::to_string),
                intent,
            }),
            Some(Err(reason)) => {
                self.events
                    .push_back(Event::IntentIgnored { at: now, reason });
                None
            }
            None => None,
        };
        let dropped_model = beat.dropped || beat.demoted;
        match beat.heard {
            Heard::Paired => {}
            Heard::NewPairing {
                session,
                model_id,
                previous,
            } => {
                if previous.is_some() {
                    // Another operator: its link starts now.
                    self.last_heartbeat = None;
                }
                self.events.push_back(Event::Paired {
                    at: now,
                    session,
                    model_id,
                    previous,
                    dropped_model,
                });
            }
            Heard::Reset { session, from, to } => self.events.push_back(Event::Reset {
                at: now,
                session,
                from,
                to,
                dropped_model,
            }),
        }
        if dropped_model {
            self.model_gone(now);
        }
        self.adopt(now);
        self.beat(now);
        Ok(())
    }

    /// The model in use left (dropped, or back to pending): an autonomous motion
    /// on it stops, the arm holds.
    fn model_gone(&mut self, now: Nanos) {
        if self.mode == Mode::Autonomous {
            self.drop_plan();
            self.set_mode(now, Mode::Hold);
            self.set_reason("the model in use is not the paired operator's any more: holding");
        }
    }

    /// Takes the pending models that are the paired operator's now: a prepared
    /// one is installed, a message waits for the caller to prepare it.
    fn adopt(&mut self, now: Nanos) {
        // Each round takes a model out of pending (at most MAX_PENDING).
        for _ in 0..=crate::session::MAX_PENDING {
            if self.to_prepare.is_some() {
                return;
            }
            match self.models.take_adoptable() {
                None => return,
                Some(PendingModel::Message(msg)) => self.to_prepare = Some(msg),
                Some(PendingModel::Prepared(p)) => {
                    let (model_id, revision) = (p.model_id().to_string(), p.revision());
                    if let Ok(Installed::InUse) = self.models.install(p) {
                        self.events.push_back(Event::Adopted {
                            at: now,
                            model_id,
                            revision,
                        });
                        self.model_installed();
                    }
                }
            }
        }
    }

    /// A pending model message a heartbeat found to be the paired operator's:
    /// prepare it ([`crate::model_cache::convert_and_prepare`], off the loop)
    /// and hand it to [`handle_prepared`](Self::handle_prepared).
    pub fn take_model_to_prepare(&mut self) -> Option<std::sync::Arc<HsmmModel>> {
        self.to_prepare.take()
    }

    /// [`take_model_to_prepare`](Self::take_model_to_prepare), prepared and
    /// installed here (for callers that may block, such as tests).
    pub fn adopt_pending(&mut self, now: Nanos) -> Option<Result<ModelUpdate, ModelRejected>> {
        let msg = self.take_model_to_prepare()?;
        let prepared = crate::model_cache::convert_and_prepare(
            &msg,
            &self.settings,
            &crate::model_cache::Cancel::new(),
        );
        Some(prepared.and_then(|p| self.handle_prepared(now, p)))
    }

    /// The operator session followed, if any.
    pub fn pairing(&self) -> &Pairing {
        self.models.pairing()
    }

    fn beat(&mut self, now: Nanos) {
        let gap = self.last_heartbeat.map(|t| now.saturating_sub(t));
        if gap.is_none_or(|g| g > self.settings.heartbeat_timeout) {
            self.streak_start = now;
        }
        self.last_heartbeat = Some(self.last_heartbeat.map_or(now, |t| t.max(now)));
    }

    /// `/robot/joint_states`: the remote arm's joints are picked by name.
    pub fn handle_joint_state(&mut self, now: Nanos, msg: &JointState) -> Result<(), InputError> {
        let q = pick(
            &self.settings.joint_names,
            &msg.name,
            &msg.position,
            "position",
        )?;
        let span = self
            .settings
            .situation_window
            .max(self.settings.goal_window);
        let keep = secs_to_nanos(span + 1.0);
        self.history.push(now, q, keep);
        Ok(())
    }

    /// `/teleop/command`: the operator arm's joints (unmirrored); velocities are
    /// used as the target velocity `μ^ẋ` of eq. (3) when given.
    pub fn handle_teleop_command(
        &mut self,
        now: Nanos,
        msg: &JointState,
    ) -> Result<(), InputError> {
        let names = &self.settings.operator_joint_names;
        let q = pick(names, &msg.name, &msg.position, "position")?;
        let has_velocity = !msg.velocity.is_empty();
        let v = if has_velocity {
            pick(names, &msg.name, &msg.velocity, "velocity")?
        } else {
            DVector::zeros(q.len())
        };
        let map = &self.settings.map;
        self.teleop_target = Some(TeleopTarget {
            at: now,
            x: DVector::from_vec(map.apply_point(q.as_slice())),
            v: DVector::from_vec(map.apply_velocity(v.as_slice())),
            has_velocity,
        });
        Ok(())
    }

    /// `/hsmm/model`: validated, mapped and prepared, or refused (the model in use
    /// stays), or kept pending when it is not (yet) the paired operator's
    /// ([`crate::session`]). A new model drops an explicit goal that is not one
    /// of its end states. The preparation (mapping, duration tables, one Riccati
    /// equation per state) can take a while for a large model: a caller that must
    /// stay responsive does it in two halves, [`precheck_model`](Self::precheck_model)
    /// and [`handle_prepared`](Self::handle_prepared), with
    /// [`crate::model_cache::convert_and_prepare`] elsewhere in between.
    pub fn handle_model(
        &mut self,
        now: Nanos,
        msg: &HsmmModel,
    ) -> Result<ModelUpdate, ModelRejected> {
        match self.precheck_model(msg)? {
            Verdict::Duplicate => Ok(ModelUpdate::Duplicate),
            Verdict::Wait(why) => self.keep_pending(now, msg.clone(), why),
            Verdict::Use => {
                crate::model_cache::check_state_count(msg, &self.settings)?;
                let model = hsmm::Model::try_from(msg)?;
                let prepared = crate::model_cache::prepare(model, &self.settings)?;
                self.handle_prepared(now, prepared)
            }
        }
    }

    /// The O(1) checks of a model message, on its id and revision only
    /// ([`crate::session`]): use it (convert, validate, check the limits and
    /// prepare it: [`crate::model_cache::convert_and_prepare`], on another
    /// thread, then [`handle_prepared`](Self::handle_prepared)), a duplicate,
    /// or keep it pending ([`keep_pending`](Self::keep_pending)); an older
    /// revision of the model in use is refused.
    pub fn precheck_model(&self, msg: &HsmmModel) -> Result<Verdict, ModelRejected> {
        Ok(self.models.verdict(&msg.model_id, msg.revision)?)
    }

    /// Keeps a model message pending (its state count checked first: a message
    /// can declare more states than it carries). A heartbeat that says it is the
    /// paired operator's adopts it ([`take_model_to_prepare`](Self::take_model_to_prepare)).
    pub fn keep_pending(
        &mut self,
        now: Nanos,
        msg: HsmmModel,
        why: crate::pairing::NotYet,
    ) -> Result<ModelUpdate, ModelRejected> {
        crate::model_cache::check_state_count(&msg, &self.settings)?;
        let update = ModelUpdate::Pending {
            model_id: msg.model_id.clone(),
            revision: msg.revision,
            why: why.clone(),
        };
        self.events.push_back(Event::ModelPending {
            at: now,
            model_id: msg.model_id.clone(),
            revision: msg.revision,
            why,
        });
        self.models
            .keep_pending(PendingModel::Message(std::sync::Arc::new(msg)));
        Ok(update)
    }

    /// A model prepared off the loop ([`crate::model_cache::prepare`]) becomes
    /// the one in use, if it is still the newest and the paired operator's (else
    /// it is kept pending).
    pub fn handle_prepared(
        &mut self,
        now: Nanos,
        prepared: crate::PreparedModel,
    ) -> Result<ModelUpdate, ModelRejected> {
        let (model_id, revision, states) = (
            prepared.model_id().to_string(),
            prepared.revision(),
            prepared.model.state_count(),
        );
        match self.models.install(std::sync::Arc::new(prepared))? {
            Installed::Duplicate => Ok(ModelUpdate::Duplicate),
            Installed::Pending(why) => {
                self.events.push_back(Event::ModelPending {
                    at: now,
                    model_id: model_id.clone(),
                    revision,
                    why: why.clone(),
                });
                Ok(ModelUpdate::Pending {
                    model_id,
                    revision,
                    why,
                })
            }
            Installed::InUse => {
                self.model_installed();
                // The heartbeat may have announced more meanwhile.
                self.adopt(now);
                Ok(ModelUpdate::Accepted {
                    model_id,
                    revision,
                    states,
                })
            }
        }
    }

    /// A new model is in use: an explicit goal that is not one of its end
    /// states is dropped.
    fn model_installed(&mut self) {
        if let Some(g) = self.goal_request {
            if !self.models.current().is_some_and(|m| m.is_end_state(g)) {
                self.goal_request = None;
            }
        }
    }

    /// `/remote/goal`: an end state to finish in, or −1 to infer it. A running
    /// autonomous motion is re-planned towards the new goal from where it is.
    pub fn handle_goal(&mut self, _now: Nanos, goal: i32) -> Result<(), GoalError> {
        let request = match goal {
            -1 => None,
            g if g < -1 => return Err(GoalError::Negative(g)),
            g => {
                let g = g as usize;
                if let Some(m) = self.models.current() {
                    if !m.is_end_state(g) {
                        return Err(GoalError::NotEndState {
                            goal: g,
                            end_states: m.model.end_states(),
                        });
                    }
                }
                Some(g)
            }
        };
        if request != self.goal_request {
            self.goal_request = request;
            if self.mode == Mode::Autonomous {
                self.drop_plan();
            }
        }
        Ok(())
    }

    /// `/remote/goal_name`: the goal by the name the operator gave it (the end
    /// states named so in the model in use; the lowest, if several), or `""` to
    /// infer it.
    pub fn handle_goal_name(&mut self, now: Nanos, name: &str) -> Result<(), GoalError> {
        if name.is_empty() {
            return self.handle_goal(now, -1);
        }
        let model = self.models.current().map(|m| &m.model);
        match model.and_then(|m| m.goal_states_named(name).first().copied()) {
            Some(g) => self.handle_goal(now, g as i32),
            None => Err(GoalError::UnknownName {
                name: name.chars().take(40).collect(),
                known: model.map_or(Vec::new(), |m| {
                    let mut names: Vec<String> = m
                        .goal_names
                        .iter()
                        .filter(|n| !n.is_empty())
                        .cloned()
                        .collect();
                    names.dedup();
                    names
                }),
            }),
        }
    }

    // ----------------------------------------------------------------- outputs

    /// When to call [`poll_command`](Self::poll_command) /
    /// [`poll_status`](Self::poll_status) next.
    /// 0 when a status is due at once (after a mode change).
    pub fn poll_timeout(&self) -> Nanos {
        if self.status_due_to_change || !self.unreported.is_empty() {
            return 0;
        }
        self.next_tick.min(self.next_status)
    }

    /// When the next control tick is due.
    pub fn next_tick(&self) -> Nanos {
        self.next_tick
    }

    /// When the last heartbeat arrived, if one did.
    pub fn last_heartbeat(&self) -> Option<Nanos> {
        self.last_heartbeat
    }

    /// Runs the control tick if one is due at `now`: mode machine, controller
    /// step. Returns the command to send, if any.
    pub fn poll_command(&mut self, now: Nanos) -> Option<Command> {
        let periods = self.periods_due(now);
        if periods == 0 {
            return None;
        }
        self.next_tick += periods * self.settings.period;
        if self.next_tick <= now {
            // Later than MAX_CATCH_UP periods: let the reference lag, do not burst.
            self.next_tick = now + self.settings.period;
        }
        self.tick(now, periods)
    }

    /// How many control periods a tick at `now` integrates: 0 when none is due,
    /// 1 on time, more when the caller was late (the reference keeps up with real
    /// time, so a velocity command means what it says), at most
    /// [`MAX_CATCH_UP`].
    pub fn periods_due(&self, now: Nanos) -> u64 {
        if now < self.next_tick {
            0
        } else {
            (1 + (now - self.next_tick) / self.settings.period).min(MAX_CATCH_UP)
        }
    }

    /// A status report, if one is due at `now` (the status period elapsed, or the
    /// mode changed; a mode entered and left within one tick has a report of its
    /// own, before the one of the mode after it: call until `None`). In teleop
    /// a periodic report starts the next estimate of the goal belief, for the
    /// caller to take ([`take_belief_job`](Self::take_belief_job)) and run off
    /// the loop (a report after its result is back shows it).
    pub fn poll_status(&mut self, now: Nanos) -> Option<Status> {
        if let Some(s) = self.unreported.pop_front() {
            return Some(s);
        }
        let periodic = now >= self.next_status;
        if !periodic && !self.status_due_to_change {
            return None;
        }
        if periodic {
            self.next_status += self.settings.status_period;
            if self.next_status <= now {
                self.next_status = now + self.settings.status_period;
            }
            if self.mode == Mode::Teleop && self.belief_job.is_none() && !self.belief_running {
                self.start_belief();
            }
        }
        self.status_due_to_change = false;
        self.mode_unreported = false;
        Some(self.status(now))
    }

    /// The next thing worth logging.
    pub fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    /// The status now (without consuming anything).
    pub fn status(&self, now: Nanos) -> Status {
        let model = self.models.current();
        Status {
            at: now,
            mode: self.mode,
            model_id: model.map_or(String::new(), |m| m.model_id().to_string()),
            revision: model.map_or(0, |m| m.revision()),
            current_state: match (&self.plan, self.mode) {
                (Some(p), Mode::Autonomous) => Some(p.current_state()),
                _ => None,
            },
            since_heartbeat: self
                .last_heartbeat
                .map(|t| nanos_to_secs(now.saturating_sub(t))),
            goal: self.belief,
            reason: self.reason.clone(),
        }
    }

    // ---------------------------------------------------------------- the tick

    fn tick(&mut self, now: Nanos, periods: u64) -> Option<Command> {
        self.update_mode(now);
        let Some(arm) = self.fresh_feedback(now) else {
            // No fresh feedback: no motion. Restart the reference from the arm
            // when feedback returns.
            self.reference = None;
            return match self.settings.command_mode {
                CommandMode::Position => None,
                CommandMode::Velocity => Some(self.command(DVector::zeros(self.dimension()))),
            };
        };
        let t = self.settings.period_secs;
        let limits = &self.settings.limits;
        let mut reference = match self.reference.take() {
            Some(r) => {
                let error = (&r.x - &arm).amax();
                if error > self.settings.max_tracking_error {
                    // The arm is not following: restart the position from it and
                    // keep the velocity, as far as it can still stop before a limit.
                    self.events.push_back(Event::Resynced { at: now, error });
                    limits.restart_at(&r, &arm)
                } else {
                    r
                }
            }
            None => Reference::at_rest(limits.clamp_position(&arm)),
        };
        if self.mode == Mode::Autonomous
            && self.plan.is_none()
            && self.plan_job.is_none()
            && !self.plan_running
        {
            self.start_plan(now);
        }
        for _ in 0..periods {
            reference = self.step(now, reference, t);
        }
        if self.mode == Mode::Autonomous
            && self
                .plan
                .as_ref()
                .is_some_and(|p| p.finished(&reference, &arm, &self.settings))
        {
            let to = if self.link_restored(now) {
                Mode::Teleop
            } else {
                Mode::Hold
            };
            self.set_mode(now, to);
            if to == Mode::Hold {
                let plan = self.plan.as_ref().expect("finished");
                let reason = match plan.wait() {
                    Some(wait) => {
                        self.waiting = true;
                        wait.reason(true)
                    }
                    None => format!("motion finished in state {}", plan.current_state()),
                };
                self.set_reason(&reason);
            }
        }
        let values = match self.settings.command_mode {
            CommandMode::Position => reference.x.clone(),
            CommandMode::Velocity => reference.v.clone(),
        };
        self.reference = Some(reference);
        Some(self.command(values))
    }

    /// One control period of the current mode's controller.
    fn step(&mut self, now: Nanos, reference: Reference, t: f64) -> Reference {
        let limits = &self.settings.limits;
        match self.mode {
            Mode::Waiting | Mode::Hold => limits.brake(&reference, t),
            Mode::Teleop => {
                let protective = &self.settings.protective_stop;
                let timeout = self.settings.command_timeout;
                // Both streams silent for `command_timeout`: the link is dead
                // (issue 20, item 5).
                let dead = self
                    .last_heartbeat
                    .is_none_or(|h| now.saturating_sub(h) > timeout);
                match &self.teleop_target {
                    Some(target) if target.at >= self.streak_start => {
                        let stale = now.saturating_sub(target.at) > timeout;
                        if stale && dead {
                            // A stale command on a dead link: a protective stop
                            // (crate::protective) — the tip runs on at most
                            // `protective_stop.tip_distance`, then the arm holds
                            // where it stopped, never back to the stale pose.
                            return protective.stop_step(limits, &reference, t);
                        }
                        // A stale command on a live link (a late command, the
                        // heartbeat heard): its pose is the last one known, its
                        // velocity is not extrapolated — the reference comes to
                        // rest on that pose within the limits.
                        let zero;
                        let target_v = if stale {
                            zero = DVector::zeros(target.v.len());
                            &zero
                        } else {
                            &target.v
                        };
                        // Eq. (3): u = K^P(μ^x − x) + K^V(μ^ẋ − ẋ).
                        let g = &self.teleop_gains;
                        let u = &g.stiffness * (&target.x - &reference.x)
                            + &g.damping * (target_v - &reference.v);
                        let next = if stale || target.has_velocity {
                            // The target's motion is known (given, or at rest):
                            // never arrive faster than braking can stop on it
                            // (anti-windup).
                            limits.step_toward(&reference, &u, &target.x, target_v, t)
                        } else {
                            limits.step(&reference, &u, t)
                        };
                        // No faster than a protective stop can stop within the
                        // tip distance, should the link die now.
                        protective.cap(limits, &reference, next, t)
                    }
                    _ => protective.stop_step(limits, &reference, t),
                }
            }
            Mode::Autonomous => match &mut self.plan {
                Some(plan) => {
                    let u = plan.control(&reference);
                    plan.advance(self.settings.period);
                    limits.step(&reference, &u, t)
                }
                None => limits.brake(&reference, t),
            },
        }
    }

    fn dimension(&self) -> usize {
        self.settings.joint_names.len()
    }

    fn command(&self, values: DVector<f64>) -> Command {
        Command {
            mode: self.settings.command_mode,
            names: self.settings.joint_names.clone(),
            values: values.iter().copied().collect(),
        }
    }

    fn fresh_feedback(&self, now: Nanos) -> Option<DVector<f64>> {
        let (t, q) = self.history.latest()?;
        (now.saturating_sub(*t) <= self.settings.feedback_max_age).then(|| q.clone())
    }

    fn link_alive(&self, now: Nanos) -> bool {
        self.last_heartbeat
            .is_some_and(|t| now.saturating_sub(t) <= self.settings.heartbeat_timeout)
    }

    /// Alive, and heartbeats received without a gap longer than the timeout over
    /// at least `resume_delay` (from the first of the streak to the last).
    fn link_restored(&self, now: Nanos) -> bool {
        self.link_alive(now)
            && self
                .last_heartbeat
                .is_some_and(|t| t.saturating_sub(self.streak_start) >= self.settings.resume_delay)
    }

    fn update_mode(&mut self, now: Nanos) {
        if self.held {
            return;
        }
        let to = match self.mode {
            Mode::Waiting if self.link_alive(now) => Mode::Teleop,
            Mode::Teleop if !self.link_alive(now) => {
                if self.models.current().is_some() {
                    Mode::Autonomous
                } else {
                    // set_mode clears the reason: set after it.
                    self.set_mode(now, Mode::Hold);
                    self.set_reason("link lost and no model: holding");
                    Mode::Hold
                }
            }
            // Waiting at a branch point: commit once a goal is known.
            Mode::Hold
                if self.waiting
                    && !self.link_restored(now)
                    && (self.goal_request.is_some()
                        || matches!(self.intent_request(), Ok(Some(_)))) =>
            {
                Mode::Autonomous
            }
            Mode::Autonomous
                if self.settings.resume_policy == ResumePolicy::Teleop
                    && self.link_restored(now) =>
            {
                Mode::Teleop
            }
            Mode::Hold if self.link_restored(now) => Mode::Teleop,
            same => same,
        };
        self.set_mode(now, to);
    }

    fn set_mode(&mut self, now: Nanos, to: Mode) {
        if to == self.mode {
            return;
        }
        self.events.push_back(Event::ModeChanged {
            at: now,
            from: self.mode,
            to,
        });
        if self.mode_unreported && self.unreported.len() < 8 {
            // The mode being left was entered since the last status: report it
            // before it goes (a tick changes the mode at most a few times).
            let left = self.status(now);
            self.unreported.push_back(left);
        }
        self.mode_unreported = true;
        if to == Mode::Autonomous {
            // Plan afresh from where the arm is now (the last plan is kept until
            // then, for inspection).
            self.drop_plan();
        }
        self.waiting = false;
        self.reason.clear();
        self.mode = to;
        self.status_due_to_change = true;
    }

    fn set_reason(&mut self, reason: &str) {
        if self.reason != reason {
            self.reason = reason.to_string();
            self.status_due_to_change = true;
        }
    }

    /// The arm's samples of the last `span` ns at the model's `dt`, the latest
    /// as many as fit in a third of `max_loop_work` (a plan estimates up to
    /// three times: the goal, the situation, the situation towards a goal).
    fn window(&self, model: &crate::PreparedModel, span: Nanos) -> Vec<Vec<f64>> {
        let mut window = self.history.resampled(
            secs_to_nanos(model.model.dt),
            span,
            self.settings.feedback_max_age,
        );
        let d_max = model.generator.chain().durations().d_max();
        let fit = (self.settings.loop_steps(model.model.state_count(), d_max) / 3).max(1);
        if window.len() > fit {
            window.drain(..window.len() - fit);
        }
        window
    }

    /// The paired operator's intent as a goal for the model in use: `Ok(None)`
    /// without one, `Err` with the reason it cannot be used (another model id,
    /// an older revision than the model in use, not an end state of it).
    fn intent_request(&self) -> Result<Option<GoalRequest>, String> {
        let (Some(heard), Some(model)) = (&self.intent, self.models.current()) else {
            return Ok(None);
        };
        let i = heard.intent;
        if let Some(id) = &heard.model_id {
            if id != model.model_id() {
                return Err(format!(
                    "intent for model {id:?}, the model in use is {:?}",
                    model.model_id()
                ));
            }
        }
        if i.revision < model.revision() {
            return Err(format!(
                "intent for revision {}, older than revision {} in use",
                i.revision,
                model.revision()
            ));
        }
        let state = i.state as usize;
        if !model.is_end_state(state) {
            return Err(format!(
                "intent names state {state}, not an end state of the model in use"
            ));
        }
        Ok(Some(GoalRequest::Intent {
            state,
            probability: i.probability,
            revision: i.revision,
        }))
    }

    /// Any plan in use or being made is void (a new request: a switch to
    /// autonomous, a new goal, the model gone). A job not taken yet gives the
    /// random generator back; a running one's result will be dropped.
    fn drop_plan(&mut self) {
        self.plan = None;
        self.plan_epoch += 1;
        if let Some(job) = self.plan_job.take() {
            self.rng = job.rng;
        }
    }

    /// Starts the plan of an autonomous motion as a [`PlanJob`]: the goal
    /// request and the windows of the arm's samples as they are now.
    fn start_plan(&mut self, now: Nanos) {
        let Some(model) = self.models.current().cloned() else {
            return;
        };
        let request = match self.goal_request {
            Some(g) => GoalRequest::Explicit(g),
            None => match self.intent_request() {
                Ok(Some(r)) => r,
                Ok(None) => GoalRequest::Infer,
                Err(reason) => {
                    self.events
                        .push_back(Event::IntentIgnored { at: now, reason });
                    GoalRequest::Infer
                }
            },
        };
        // What the status says until the plan is back (`handle_plan`).
        let reason = match request {
            GoalRequest::Explicit(g) => {
                format!("planning: goal {} requested", goal_label(&model, g))
            }
            GoalRequest::Intent {
                state,
                probability,
                revision,
            } => format!(
                "planning: goal {} from the operator's intent (revision {revision}, p {probability:.2})",
                goal_label(&model, state)
            ),
            GoalRequest::Infer => "planning: the goal inferred from the arm's motion".to_string(),
        };
        self.set_reason(&reason);
        let window = self.window(&model, secs_to_nanos(self.settings.situation_window));
        // The same window unless the goal's is set apart (empty: the same).
        let goal_window = if self.settings.goal_window == self.settings.situation_window {
            Vec::new()
        } else {
            self.window(&model, secs_to_nanos(self.settings.goal_window))
        };
        self.plan_job = Some(PlanJob {
            epoch: self.plan_epoch,
            model,
            window,
            goal_window,
            request,
            settings: self.settings.clone(),
            // Back with the result (`handle_plan`); a placeholder meanwhile.
            rng: std::mem::replace(&mut self.rng, ChaCha8Rng::seed_from_u64(0)),
        });
    }

    /// The plan to make, if one was started (at most one runs at a time; hand
    /// its result back with [`handle_plan`](Self::handle_plan)).
    pub fn take_plan_job(&mut self) -> Option<PlanJob> {
        let job = self.plan_job.take()?;
        self.plan_running = true;
        Some(job)
    }

    /// [`take_plan_job`](Self::take_plan_job), made and handed back here (for
    /// callers that may block, such as tests); whether there was one.
    pub fn plan_pending(&mut self, now: Nanos) -> bool {
        match self.take_plan_job() {
            Some(job) => {
                self.handle_plan(now, Some(job.run()));
                true
            }
            None => false,
        }
    }

    /// The result of a [`PlanJob`] (`None`: it was lost, e.g. its thread
    /// panicked). Used if it answers the request in force (still autonomous,
    /// same model, no re-plan since); else dropped, and the next tick plans
    /// afresh.
    pub fn handle_plan(&mut self, now: Nanos, outcome: Option<PlanOutcome>) {
        self.plan_running = false;
        let Some(PlanOutcome {
            epoch,
            model,
            rng,
            result,
        }) = outcome
        else {
            // The generator went with the job: a new one, still seeded.
            self.rng = ChaCha8Rng::seed_from_u64(self.settings.seed ^ self.plan_epoch);
            if self.mode == Mode::Autonomous {
                self.set_mode(now, Mode::Hold);
                self.set_reason("cannot finish the task alone: the planning thread failed");
            }
            return;
        };
        self.rng = rng;
        let current = self.models.current();
        if epoch != self.plan_epoch
            || self.mode != Mode::Autonomous
            || self.plan.is_some()
            || !current.is_some_and(|m| std::sync::Arc::ptr_eq(m, &model))
        {
            return;
        }
        match result {
            Ok(plan) => {
                self.belief = plan.goal();
                self.events.push_back(Event::Planned {
                    at: now,
                    goal: plan.goal(),
                    first_state: plan.current_state(),
                    steps: plan.states().len(),
                });
                let named = |g: usize| goal_label(plan.model(), g);
                let reason = match (plan.goal(), plan.wait()) {
                    (_, Some(wait)) => wait.reason(false),
                    (Some(g), None) => match g.source {
                        GoalSource::Request => format!("goal {} requested", named(g.state)),
                        GoalSource::Intent { revision } => format!(
                            "goal {} from the operator's intent (revision {revision}, p {:.2})",
                            named(g.state),
                            g.probability
                        ),
                        GoalSource::Inferred => {
                            format!("goal {} inferred (p {:.3})", named(g.state), g.probability)
                        }
                    },
                    (None, None) => String::new(),
                };
                let hold_here = plan.wait().is_some_and(|w| !w.ahead);
                self.plan = Some(plan);
                if hold_here {
                    self.set_mode(now, Mode::Hold);
                    self.waiting = true;
                }
                self.set_reason(&reason);
            }
            Err(error) => {
                self.set_mode(now, Mode::Hold);
                self.set_reason(&format!("cannot finish the task alone: {error}"));
                self.events.push_back(Event::PlanFailed { at: now, error });
            }
        }
    }

    /// In teleop: the goal the operator heads for — requested, the operator's
    /// intent, or inferred from the arm's own motion (the goal posterior over
    /// `goal_window`, as an autonomous phase would see it). Started at a status
    /// report as a [`BeliefJob`] for the caller to run off the loop; a report
    /// after its result is back shows it.
    fn start_belief(&mut self) {
        let Some(model) = self.models.current().cloned() else {
            return;
        };
        let window = self.window(&model, secs_to_nanos(self.settings.goal_window));
        if window.is_empty() {
            return;
        }
        self.belief_job = Some(BeliefJob {
            model,
            window,
            weight: self.settings.goal_evidence_weight,
        });
    }

    /// The goal belief to estimate, if one was started (at most one runs at a
    /// time: the next starts at the first status report after its result is
    /// handed back with [`handle_belief`](Self::handle_belief)).
    pub fn take_belief_job(&mut self) -> Option<BeliefJob> {
        let job = self.belief_job.take()?;
        self.belief_running = true;
        Some(job)
    }

    /// The result of a [`BeliefJob`] (`None`: it was lost, e.g. its thread
    /// panicked): shown from the next report, if the node is still in teleop on
    /// the model it was started with.
    pub fn handle_belief(&mut self, estimate: Option<BeliefEstimate>) {
        self.belief_running = false;
        let Some(BeliefEstimate { model, posterior }) = estimate else {
            return;
        };
        let current = self.models.current();
        if self.mode != Mode::Teleop || !current.is_some_and(|m| std::sync::Arc::ptr_eq(m, &model))
        {
            return;
        }
        let Some(posterior) = posterior else {
            return;
        };
        let request = match self.goal_request {
            Some(g) => GoalRequest::Explicit(g),
            None => self
                .intent_request()
                .ok()
                .flatten()
                .unwrap_or(GoalRequest::Infer),
        };
        // In teleop the belief is shown whatever its probability.
        self.belief = crate::autonomy::decide(request, &posterior, 0.0).ok();
    }
}

/// An end state as the status names it: `4 (red)`, or `4` if it has no name.
fn goal_label(model: &crate::PreparedModel, g: usize) -> String {
    match model.model.goal_name(g) {
        Some(name) => format!("{g} ({name})"),
        None => g.to_string(),
    }
}
