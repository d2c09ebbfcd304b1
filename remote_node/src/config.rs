//! The node's parameters (`config/remote_node.yaml`), and their validation into
//! typed [`Settings`] once, at start-up.
//!
//! [`RemoteParams`] is what a ROS 2 parameter file, `-p name:=value` and the
//! command-line flags fill in (`rosnode::Parameters::parse`): every field has a
//! default, an unknown key is an error. [`RemoteParams::validate`] turns it into
//! [`Settings`], or a [`ConfigError`] that names the key and says what would do.

use baxter::{Arm, JOINT_COUNT, POSITION_LIMITS, VELOCITY_LIMITS};
use hsmm::{DurationSettings, LinearMap, LqrSettings};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::interface::{CommandInterface, JointOrder};
use crate::limits::Limits;
use crate::protective::ProtectiveStop;
use crate::time::{secs_to_nanos, Nanos};

/// How the node commands the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CommandMode {
    /// `JointCommand.POSITION_MODE`: the command is the reference position `x`.
    Position,
    /// `JointCommand.VELOCITY_MODE`: the command is the reference velocity `ẋ`.
    Velocity,
}

/// What to do when the heartbeat comes back during an autonomous motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ResumePolicy {
    /// Return to teleoperation (after `resume_delay` of steady heartbeat).
    Teleop,
    /// Finish the autonomous motion first, then return to teleoperation.
    Finish,
}

/// How the rest of the task is generated at the switch to autonomous.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Generation {
    /// States and durations drawn with the seeded RNG (Sec. III-C, stochastic).
    Stochastic,
    /// The most likely state at every step (Sec. III-C, deterministic).
    Deterministic,
}

/// How operator-arm joint values (model dimensions, teleop commands) map onto the
/// remote arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MapKind {
    /// Baxter's left ↔ right mirror (`baxter::mirror_map`).
    Mirror,
    /// The same joint values, renamed to the remote arm's joints.
    Identity,
    /// `x ↦ Mx + b` with `map_matrix` (row-major, 7×7) and `map_offset` (7).
    Affine,
}

/// Every parameter of the node, with its default. Names are the ROS parameter
/// names; `topics.*` are written as a nested map in a parameter file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RemoteParams {
    /// The teleoperated arm, `right` or `left`.
    pub arm: String,
    /// The operator's arm: the joints the model and the teleop commands are in.
    pub operator_arm: String,
    /// `mirror`, `identity` or `affine`.
    pub map: MapKind,
    /// `affine` only: `M`, 49 numbers row by row.
    pub map_matrix: Vec<f64>,
    /// `affine` only: `b`, 7 numbers.
    pub map_offset: Vec<f64>,
    /// Control ticks per second, Hz.
    pub control_rate: f64,
    /// `position` or `velocity`.
    pub command_mode: CommandMode,
    /// `baxter` (`baxter_core_msgs/JointCommand`), `forward_position`
    /// (ros2_control `forward_command_controller`, `std_msgs/Float64MultiArray`)
    /// or `joint_trajectory` (ros2_control `joint_trajectory_controller`,
    /// `trajectory_msgs/JointTrajectory`).
    pub command_interface: CommandInterface,
    /// The robot's names of the arm's 7 joints, in the model's order (Baxter's
    /// `s0 s1 e0 e1 w0 w1 w2`): picked by name from the joint states and
    /// commanded. Empty: Baxter's `<arm>_s0 … <arm>_w2`.
    pub joint_names: Vec<String>,
    /// ros2_control only: the controller's `joints` parameter, the order of its
    /// command values (each of `joint_names` once). Empty: `joint_names`' order.
    pub controller_joints: Vec<String>,
    /// `joint_trajectory` only: seconds after receipt at which the controller is
    /// to reach each command's point.
    pub trajectory_time_from_start: f64,
    /// Seconds without a heartbeat after which the link counts as lost.
    pub heartbeat_timeout: f64,
    /// `teleop` or `finish`.
    pub resume_policy: ResumePolicy,
    /// Seconds of steady heartbeat before leaving autonomous or hold for teleop.
    pub resume_delay: f64,
    /// A teleop command older than this (seconds) is stale: the arm comes to
    /// rest on its pose, its velocity is not extrapolated.
    pub command_timeout: f64,
    /// Joint states older than this (seconds) are not fresh: no motion.
    pub feedback_max_age: f64,
    /// If the arm is farther than this (rad, any joint) from the reference, the
    /// reference restarts from the arm.
    pub max_tracking_error: f64,
    /// Status messages per second, Hz (and one on every mode change).
    pub status_rate: f64,
    /// The end state to finish in; −1: infer it.
    pub goal: i64,
    /// `stochastic` or `deterministic`.
    pub generation: Generation,
    /// Seed of the generator's RNG (ChaCha8).
    pub seed: u64,
    /// Seconds of motion generated at the switch to autonomous.
    pub horizon: f64,
    /// Seconds of the arm's own motion the situation is estimated from.
    pub situation_window: f64,
    /// Seconds of the arm's own motion the goal is inferred from (longer than
    /// the situation window: the goal needs the evidence of the whole approach).
    pub goal_window: f64,
    /// Evidence one sample carries in goal inference, in (0, 1]: the weight of
    /// its log-likelihood (a tempered likelihood; 1 counts every sample as
    /// independent, which makes the goal probability overconfident).
    pub goal_evidence_weight: f64,
    /// An inferred goal is committed to only if its probability is at least this;
    /// below it the remote follows the motion shared by the likely goals to the
    /// branch point and waits there (mode hold, with the reason in the status).
    pub goal_confidence: f64,
    /// End states whose means put the tip within this (m) of each other are
    /// one goal (two demonstrations to one receptacle that ended in two states).
    pub goal_same_place: f64,
    /// `r` of `R = r·I` (eq. 2), the cost of acceleration.
    pub lqr_r: f64,
    /// `q_v`, the velocity weight of `Q` (eq. 2); 0 for a position-only model.
    pub lqr_qv: f64,
    /// Variance (rad²) of the Gaussian the teleop target is tracked with: the
    /// teleop gains are those of a state with `Σ = teleop_variance·I`.
    pub teleop_variance: f64,
    /// Floor of every state's duration variance, steps².
    pub min_duration_variance: f64,
    /// Floor of every state's duration standard deviation as a fraction of its
    /// mean duration (operators do not repeat their timing to the step).
    pub min_duration_spread: f64,
    /// Longest stay modelled, seconds (caps `d_max`).
    pub max_stay: f64,
    /// Models with more states are refused.
    pub max_states: usize,
    /// Models with a smaller `dt` (seconds) are refused.
    pub min_dt: f64,
    /// Models whose duration tables would hold more cells (`K·d_max`) are refused.
    pub max_duration_cells: usize,
    /// Most steps of a generated motion: the horizon is cut to it.
    pub max_plan_steps: usize,
    /// Most work of one computation of a plan or a belief (a situation
    /// estimate, a deterministic plan; both made off the control loop), in
    /// forward-variable cell updates
    /// (`K·d_max + K²` a step): the window or the plan is shortened to fit, and a
    /// model of which not even one step fits is refused.
    pub max_loop_work: usize,
    /// Longest a model's preparation (mapping, duration tables, gains,
    /// absorption) may take, seconds; a longer one is abandoned and the model
    /// refused.
    pub max_prepare_time: f64,
    /// The operator session to follow (the first part of its heartbeat's
    /// `frame_id`); empty: pair with the first session heard.
    pub operator_session: String,
    /// Seconds the paired session must be silent before another may pair; 0:
    /// never (only a restart or `operator_session` changes the pairing).
    pub pairing_timeout: f64,
    /// Joint states (and teleop commands) whose header stamp is more than this
    /// (seconds) ahead of the node's clock are dropped and counted (a zero
    /// stamp is taken as "no time" and not checked) ...
    pub max_stamp_skew: f64,
    /// ... or more than this behind it.
    pub max_stamp_age: f64,
    /// Acceleration limits, rad/s², `s0 … w2`.
    pub acceleration_limits: Vec<f64>,
    /// Fraction of Baxter's velocity limits the reference may use, in (0, 1].
    pub velocity_scale: f64,
    /// Distance (rad) the reference keeps from Baxter's position limits.
    pub position_margin: f64,
    /// Decelerations (rad/s², `s0 … w2`) of the protective stop on a stale
    /// teleop command ([`crate::protective`]), each at least the joint's
    /// acceleration limit.
    #[serde(rename = "protective_stop.deceleration")]
    pub protective_deceleration: Vec<f64>,
    /// Farthest (m) the tip may run on in a protective stop: the teleop speed
    /// is capped so that the stop fits in it.
    #[serde(rename = "protective_stop.tip_distance")]
    pub protective_tip_distance: f64,
    /// An autonomous motion is finished when, in its last state, the reference is
    /// slower than this (rad/s, every joint) ...
    pub settle_velocity: f64,
    /// ... and this close (rad, every joint) to the state's mean and to the arm.
    pub settle_position: f64,
    /// ... or after this many seconds in its last state, whatever the arm does.
    pub settle_timeout: f64,
    /// The plan's markers on `topics.markers` (`remote_node::plan_view`): off,
    /// none are published.
    #[serde(rename = "markers.enabled")]
    pub markers_enabled: bool,
    /// Marker arrays per second (a `DELETEALL` when the plan is gone goes out
    /// at the next one).
    #[serde(rename = "markers.rate")]
    pub markers_rate: f64,
    /// `header.frame_id` of the markers: the robot's base frame.
    #[serde(rename = "markers.frame_id")]
    pub markers_frame_id: String,
    /// Most points of the reference path's `LINE_STRIP` (evenly decimated, the
    /// ends kept), at least 2.
    #[serde(rename = "markers.max_path_points")]
    pub markers_max_path_points: i64,
    /// Where the model in use is kept across a restart ([`crate::model_store`]):
    /// written (atomically) whenever the paired operator's model goes into use,
    /// read on start. Empty: not kept. `~/` is the home directory.
    pub model_file: String,
    /// Topic name; default `/robot/joint_states`.
    #[serde(rename = "topics.joint_states")]
    pub joint_states_topic: String,
    /// Topic name; default `/robot/limb/right/joint_command`.
    #[serde(rename = "topics.joint_command")]
    pub joint_command_topic: String,
    /// Topic name; default `/hsmm/model`.
    #[serde(rename = "topics.model")]
    pub model_topic: String,
    /// Topic name; default `/teleop/heartbeat`.
    #[serde(rename = "topics.heartbeat")]
    pub heartbeat_topic: String,
    /// Topic name; default `/teleop/command`.
    #[serde(rename = "topics.teleop_command")]
    pub teleop_command_topic: String,
    /// Topic name; default `/remote/goal`.
    #[serde(rename = "topics.goal")]
    pub goal_topic: String,
    /// Topic name; default `/remote/goal_name`.
    #[serde(rename = "topics.goal_name")]
    pub goal_name_topic: String,
    /// Topic name; default `/remote/status`.
    #[serde(rename = "topics.status")]
    pub status_topic: String,
    /// Topic name; default `/remote/markers`.
    #[serde(rename = "topics.markers")]
    pub markers_topic: String,
}

impl Default for RemoteParams {
    fn default() -> Self {
        Self {
            arm: "right".into(),
            operator_arm: "left".into(),
            map: MapKind::Mirror,
            map_matrix: Vec::new(),
            map_offset: Vec::new(),
            control_rate: 100.0,
            command_mode: CommandMode::Position,
            command_interface: CommandInterface::Baxter,
            joint_names: Vec::new(),
            controller_joints: Vec::new(),
            trajectory_time_from_start: 0.02,
            heartbeat_timeout: 0.5,
            resume_policy: ResumePolicy::Teleop,
            resume_delay: 0.5,
            command_timeout: 0.1,
            feedback_max_age: 0.2,
            max_tracking_error: 0.3,
            status_rate: 10.0,
            goal: -1,
            generation: Generation::Stochastic,
            seed: 0,
            horizon: 60.0,
            situation_window: 0.25,
            goal_window: 0.25,
            goal_evidence_weight: 0.02,
            goal_confidence: 0.99,
            goal_same_place: 0.01,
            lqr_r: 1.0,
            lqr_qv: 0.0,
            teleop_variance: 1e-4,
            min_duration_variance: 1.0,
            min_duration_spread: 0.2,
            max_stay: 60.0,
            max_states: 512,
            min_dt: 1e-3,
            max_duration_cells: 1_000_000,
            max_plan_steps: 60_000,
            max_loop_work: 2_000_000,
            max_prepare_time: 10.0,
            operator_session: String::new(),
            pairing_timeout: 3.0,
            max_stamp_skew: 2.0,
            max_stamp_age: 60.0,
            acceleration_limits: vec![2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0],
            velocity_scale: 1.0,
            position_margin: 0.0,
            protective_deceleration: vec![8.0, 8.0, 8.0, 8.0, 16.0, 16.0, 16.0],
            protective_tip_distance: 0.02,
            settle_velocity: 0.002,
            settle_position: 0.002,
            settle_timeout: 10.0,
            markers_enabled: true,
            markers_rate: 2.0,
            markers_frame_id: "base".into(),
            markers_max_path_points: 200,
            model_file: String::new(),
            joint_states_topic: msgs::topics::JOINT_STATES.into(),
            joint_command_topic: msgs::topics::RIGHT_JOINT_COMMAND.into(),
            model_topic: msgs::topics::MODEL.into(),
            heartbeat_topic: msgs::topics::HEARTBEAT.into(),
            teleop_command_topic: msgs::topics::TELEOP_COMMAND.into(),
            goal_topic: msgs::topics::GOAL.into(),
            goal_name_topic: msgs::topics::GOAL_NAME.into(),
            status_topic: msgs::topics::REMOTE_STATUS.into(),
            markers_topic: msgs::topics::REMOTE_MARKERS.into(),
        }
    }
}

/// A parameter value the node cannot run with.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("parameter {key}: {reason}")]
pub struct ConfigError {
    /// The parameter's name.
    pub key: &'static str,
    /// What is wrong and what would do.
    pub reason: String,
}

fn bad(key: &'static str, reason: impl Into<String>) -> ConfigError {
    ConfigError {
        key,
        reason: reason.into(),
    }
}

/// A finite number `> 0`.
fn positive(key: &'static str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(bad(key, format!("{value} must be a finite number > 0")))
    }
}

/// A number in `(0, 1]`.
fn fraction(key: &'static str, value: f64) -> Result<f64, ConfigError> {
    if value > 0.0 && value <= 1.0 {
        Ok(value)
    } else {
        Err(bad(key, format!("{value} must be a number in (0, 1]")))
    }
}

/// A finite number `≥ 0`.
fn non_negative(key: &'static str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(bad(key, format!("{value} must be a finite number >= 0")))
    }
}

/// The parameters, checked and in the types the controller uses.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The teleoperated arm.
    pub arm: Arm,
    /// The robot's names of its joints, in the order `s0 … w2`: the joints
    /// picked from the joint states and commanded (`joint_names`, or Baxter's).
    pub joint_names: Vec<String>,
    /// The command message the arm takes.
    pub command_interface: CommandInterface,
    /// The controller's joint order (ros2_control; the arm's order for Baxter).
    pub controller_order: JointOrder,
    /// `joint_trajectory`: the point's `time_from_start`, ns.
    pub trajectory_time_from_start: Nanos,
    /// The operator arm's joint names: a model's dimensions and a teleop
    /// command's joints must be these.
    pub operator_joint_names: Vec<String>,
    /// Operator-arm values → remote-arm values.
    pub map: LinearMap,
    /// Control period `T`, ns.
    pub period: Nanos,
    /// `T`, seconds.
    pub period_secs: f64,
    /// Position or velocity commands.
    pub command_mode: CommandMode,
    /// Heartbeat silence after which the remote goes autonomous, ns.
    pub heartbeat_timeout: Nanos,
    /// What a returning heartbeat does to an autonomous motion.
    pub resume_policy: ResumePolicy,
    /// Steady heartbeat needed before teleop again, ns.
    pub resume_delay: Nanos,
    /// Stale-command age, ns.
    pub command_timeout: Nanos,
    /// Joint states older than this are no feedback, ns.
    pub feedback_max_age: Nanos,
    /// Beyond this distance (rad, any joint) from the arm the reference restarts from it.
    pub max_tracking_error: f64,
    /// Status period, ns.
    pub status_period: Nanos,
    /// The explicit goal from the parameter, if any.
    pub goal: Option<usize>,
    /// Stochastic or deterministic reference generation.
    pub generation: Generation,
    /// Seed of stochastic generation.
    pub seed: u64,
    /// Seconds.
    pub horizon: f64,
    /// Seconds.
    pub situation_window: f64,
    /// Seconds.
    pub goal_window: f64,
    /// In (0, 1].
    pub goal_evidence_weight: f64,
    /// In (0, 1].
    pub goal_confidence: f64,
    /// Metres.
    pub goal_same_place: f64,
    /// LQR weights (`lqr_r`, `lqr_qv`).
    pub lqr: LqrSettings,
    /// Variance of the Gaussian the teleop target is tracked with, rad².
    pub teleop_variance: f64,
    /// `min_variance` of the duration model; `max_duration` is set per model
    /// from [`Settings::max_stay`].
    pub min_duration_variance: f64,
    /// Floor of a duration's standard deviation, as a fraction of its mean.
    pub min_duration_spread: f64,
    /// Seconds.
    pub max_stay: f64,
    /// Largest number of states a model may have.
    pub max_states: usize,
    /// What a model may cost (`min_dt`, `max_stay`, `max_states`,
    /// `max_duration_cells`), checked before it is prepared.
    pub model_limits: hsmm::Limits,
    /// Plans are cut to this many steps.
    pub max_plan_steps: usize,
    /// Forward-variable cell updates one computation of a plan or a belief may do.
    pub max_loop_work: usize,
    /// ns.
    pub max_prepare_time: Nanos,
    /// `None`: pair with the first session heard.
    pub operator_session: Option<String>,
    /// ns; 0: never re-pair.
    pub pairing_timeout: Nanos,
    /// ns.
    pub max_stamp_skew: Nanos,
    /// ns.
    pub max_stamp_age: Nanos,
    /// Position, velocity and acceleration limits of the remote arm.
    pub limits: Limits,
    /// The protective stop on a stale teleop command.
    pub protective_stop: ProtectiveStop,
    /// An autonomous motion is finished when, in its last state, the reference is
    /// slower than this, rad/s …
    pub settle_velocity: f64,
    /// … and this close to the state's mean and to the arm, rad …
    pub settle_position: f64,
    /// … or after this long in its last state, ns.
    pub settle_timeout: Nanos,
    /// The plan's markers (`markers.*`); `None`: off.
    pub markers: Option<PlanMarkerSettings>,
}

/// How the plan's markers are drawn and how often.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanMarkerSettings {
    /// Frame and bounds (`markers.frame_id`, `markers.max_path_points`).
    pub draw: markers::MarkerSettings,
    /// Between two arrays, ns (`1 / markers.rate`).
    pub period: Nanos,
}

impl Settings {
    /// The duration model settings for a model with period `dt` and `k` states:
    /// `d_max` capped so that the tables stay within `max_stay` and
    /// `max_duration_cells` whatever the model ([`hsmm::Limits::d_max_cap`]).
    pub fn durations(&self, dt: f64, k: usize) -> DurationSettings {
        DurationSettings {
            min_variance: self.min_duration_variance,
            max_duration: self.model_limits.d_max_cap(dt, k),
        }
    }

    /// Steps of one plan for a model with period `dt`: `ceil(horizon/dt)`, at
    /// most `max_plan_steps`.
    pub fn plan_steps(&self, dt: f64) -> usize {
        let steps = (self.horizon / dt).ceil();
        if steps.is_finite() && steps < self.max_plan_steps as f64 {
            (steps as usize).max(1)
        } else {
            self.max_plan_steps
        }
    }

    /// How many steps of the forward variable (`K·d_max + K²` cell updates each)
    /// fit in `max_loop_work`.
    pub fn loop_steps(&self, k: usize, d_max: usize) -> usize {
        let per_step = k.saturating_mul(d_max).saturating_add(k.saturating_mul(k));
        self.max_loop_work / per_step.max(1)
    }
}

impl RemoteParams {
    /// Checks every value; the first bad one is the error.
    pub fn validate(&self) -> Result<Settings, ConfigError> {
        let arm: Arm = self
            .arm
            .parse()
            .map_err(|e: baxter::ParseArmError| bad("arm", e.to_string()))?;
        let operator_arm: Arm = self
            .operator_arm
            .parse()
            .map_err(|e: baxter::ParseArmError| bad("operator_arm", e.to_string()))?;
        let map = self.linear_map(arm, operator_arm)?;
        let rate = positive("control_rate", self.control_rate)?;
        if rate > 10_000.0 {
            return Err(bad("control_rate", format!("{rate} Hz: use at most 10000")));
        }
        let period = secs_to_nanos(1.0 / rate);
        let status_rate = positive("status_rate", self.status_rate)?;
        let heartbeat_timeout = positive("heartbeat_timeout", self.heartbeat_timeout)?;
        let feedback_max_age = positive("feedback_max_age", self.feedback_max_age)?;
        let command_timeout = positive("command_timeout", self.command_timeout)?;
        let goal = match self.goal {
            -1 => None,
            g if g >= 0 => Some(g as usize),
            g => {
                return Err(bad(
                    "goal",
                    format!("{g}: use an end state (>= 0) or -1 to infer"),
                ))
            }
        };
        let lqr = LqrSettings::new(self.lqr_r, self.lqr_qv).map_err(|e| {
            let key = if e.to_string().contains("qv") {
                "lqr_qv"
            } else {
                "lqr_r"
            };
            bad(key, e.to_string())
        })?;
        let accel = &self.acceleration_limits;
        if accel.len() != JOINT_COUNT {
            return Err(bad(
                "acceleration_limits",
                format!("{} values: give 7 (s0 … w2), rad/s²", accel.len()),
            ));
        }
        for &a in accel {
            positive("acceleration_limits", a)?;
        }
        let scale = positive("velocity_scale", self.velocity_scale)?;
        if scale > 1.0 {
            return Err(bad(
                "velocity_scale",
                format!("{scale}: at most 1 (Baxter's limits)"),
            ));
        }
        let margin = non_negative("position_margin", self.position_margin)?;
        let lower: Vec<f64> = POSITION_LIMITS.iter().map(|l| l.lower + margin).collect();
        let upper: Vec<f64> = POSITION_LIMITS.iter().map(|l| l.upper - margin).collect();
        if lower.iter().zip(&upper).any(|(l, u)| l >= u) {
            return Err(bad(
                "position_margin",
                format!("{margin} rad leaves no room to move"),
            ));
        }
        let velocity: Vec<f64> = VELOCITY_LIMITS.iter().map(|v| v * scale).collect();
        let limits = Limits::new(lower, upper, velocity, accel.clone());
        let protective_stop = self.protective_stop(arm, accel)?;
        if self.max_states == 0 {
            return Err(bad("max_states", "0: allow at least one state"));
        }
        let model_limits = hsmm::Limits {
            min_dt: positive("min_dt", self.min_dt)?,
            max_stay: positive("max_stay", self.max_stay)?,
            max_states: self.max_states,
            max_duration_cells: self.max_duration_cells,
        };
        if self.max_duration_cells == 0 {
            return Err(bad("max_duration_cells", "0: allow at least one cell"));
        }
        if self.max_plan_steps == 0 {
            return Err(bad("max_plan_steps", "0: allow at least one step"));
        }
        if self.max_loop_work == 0 {
            return Err(bad("max_loop_work", "0: allow some work"));
        }
        let max_prepare_time = positive("max_prepare_time", self.max_prepare_time)?;
        let pairing_timeout = non_negative("pairing_timeout", self.pairing_timeout)?;
        let max_stamp_skew = positive("max_stamp_skew", self.max_stamp_skew)?;
        let max_stamp_age = positive("max_stamp_age", self.max_stamp_age)?;
        if self.operator_session.contains(';')
            || self.operator_session.chars().any(char::is_control)
        {
            return Err(bad(
                "operator_session",
                "a session id has no ';' and no control characters",
            ));
        }
        if !self.model_file.is_empty()
            && (self.model_file.ends_with('/') || self.model_file.chars().any(char::is_control))
        {
            return Err(bad(
                "model_file",
                "a file's path (not a directory's), without control characters; empty: none",
            ));
        }
        if !(0.0..=1.0).contains(&self.min_duration_spread) {
            return Err(bad(
                "min_duration_spread",
                format!("{}: a fraction in [0, 1]", self.min_duration_spread),
            ));
        }
        for (key, topic) in [
            ("topics.joint_states", &self.joint_states_topic),
            ("topics.joint_command", &self.joint_command_topic),
            ("topics.model", &self.model_topic),
            ("topics.heartbeat", &self.heartbeat_topic),
            ("topics.teleop_command", &self.teleop_command_topic),
            ("topics.goal", &self.goal_topic),
            ("topics.goal_name", &self.goal_name_topic),
            ("topics.status", &self.status_topic),
            ("topics.markers", &self.markers_topic),
        ] {
            if topic.trim().is_empty() {
                return Err(bad(key, "empty topic name"));
            }
        }
        let (joint_names, controller_order) = self.joints(arm)?;
        let markers = self.markers()?;
        let trajectory_time_from_start = positive(
            "trajectory_time_from_start",
            self.trajectory_time_from_start,
        )?;
        if trajectory_time_from_start > 10.0 {
            return Err(bad(
                "trajectory_time_from_start",
                format!("{trajectory_time_from_start} s: use at most 10"),
            ));
        }
        Ok(Settings {
            arm,
            joint_names,
            command_interface: self.command_interface,
            controller_order,
            trajectory_time_from_start: secs_to_nanos(trajectory_time_from_start),
            operator_joint_names: operator_arm.joint_name_strings(),
            map,
            period,
            period_secs: period as f64 * 1e-9,
            command_mode: self.command_mode,
            heartbeat_timeout: secs_to_nanos(heartbeat_timeout),
            resume_policy: self.resume_policy,
            resume_delay: secs_to_nanos(non_negative("resume_delay", self.resume_delay)?),
            command_timeout: secs_to_nanos(command_timeout),
            feedback_max_age: secs_to_nanos(feedback_max_age),
            max_tracking_error: positive("max_tracking_error", self.max_tracking_error)?,
            status_period: secs_to_nanos(1.0 / status_rate),
            goal,
            generation: self.generation,
            seed: self.seed,
            horizon: positive("horizon", self.horizon)?,
            situation_window: positive("situation_window", self.situation_window)?,
            goal_window: positive("goal_window", self.goal_window)?,
            goal_evidence_weight: fraction("goal_evidence_weight", self.goal_evidence_weight)?,
            goal_confidence: fraction("goal_confidence", self.goal_confidence)?,
            goal_same_place: non_negative("goal_same_place", self.goal_same_place)?,
            lqr,
            teleop_variance: positive("teleop_variance", self.teleop_variance)?,
            min_duration_variance: positive("min_duration_variance", self.min_duration_variance)?,
            min_duration_spread: self.min_duration_spread,
            max_stay: positive("max_stay", self.max_stay)?,
            max_states: self.max_states,
            model_limits,
            max_plan_steps: self.max_plan_steps,
            max_loop_work: self.max_loop_work,
            max_prepare_time: secs_to_nanos(max_prepare_time),
            operator_session: (!self.operator_session.is_empty())
                .then(|| self.operator_session.clone()),
            pairing_timeout: secs_to_nanos(pairing_timeout),
            max_stamp_skew: secs_to_nanos(max_stamp_skew),
            max_stamp_age: secs_to_nanos(max_stamp_age),
            limits,
            protective_stop,
            settle_velocity: positive("settle_velocity", self.settle_velocity)?,
            settle_position: positive("settle_position", self.settle_position)?,
            settle_timeout: secs_to_nanos(positive("settle_timeout", self.settle_timeout)?),
            markers,
        })
    }

    /// `markers.*`, checked even when off (a bad value is a bad value).
    fn markers(&self) -> Result<Option<PlanMarkerSettings>, ConfigError> {
        let rate = positive("markers.rate", self.markers_rate)?;
        if rate > 100.0 {
            return Err(bad(
                "markers.rate",
                format!("{rate} Hz: markers are for people, use at most 100"),
            ));
        }
        if self.markers_frame_id.trim().is_empty() {
            return Err(bad("markers.frame_id", "empty frame id"));
        }
        let points = self.markers_max_path_points;
        if !(2..=10_000).contains(&points) {
            return Err(bad(
                "markers.max_path_points",
                format!("{points}: a line strip needs 2 points, use 2 … 10000"),
            ));
        }
        let draw = markers::MarkerSettings {
            frame_id: self.markers_frame_id.clone(),
            max_path_points: points as usize,
            ..Default::default()
        };
        Ok(self.markers_enabled.then(|| PlanMarkerSettings {
            draw,
            period: secs_to_nanos(1.0 / rate),
        }))
    }

    /// The robot's joint names (model order) and the controller's order, and the
    /// interface's other demands: position commands, a controller's topic.
    fn joints(&self, arm: Arm) -> Result<(Vec<String>, JointOrder), ConfigError> {
        let names = if self.joint_names.is_empty() {
            arm.joint_name_strings()
        } else {
            if self.joint_names.len() != JOINT_COUNT {
                return Err(bad(
                    "joint_names",
                    format!(
                        "{} names: give 7, the robot's names of the joints s0 s1 e0 e1 w0 w1 w2 \
                         in that order (or none for Baxter's)",
                        self.joint_names.len()
                    ),
                ));
            }
            for (i, name) in self.joint_names.iter().enumerate() {
                if name.trim().is_empty() || name.chars().any(char::is_control) {
                    return Err(bad(
                        "joint_names",
                        format!("name {i} is empty or holds control characters"),
                    ));
                }
                if self.joint_names[..i].contains(name) {
                    return Err(bad("joint_names", format!("{name} is listed twice")));
                }
            }
            self.joint_names.clone()
        };
        let interface = self.command_interface;
        if interface == CommandInterface::Baxter {
            if !self.controller_joints.is_empty() {
                return Err(bad(
                    "controller_joints",
                    "only used with command_interface forward_position or joint_trajectory \
                     (a JointCommand names its joints); leave it empty",
                ));
            }
            return Ok((names.clone(), JointOrder::same(&names)));
        }
        if self.command_mode != CommandMode::Position {
            return Err(bad(
                "command_mode",
                format!(
                    "velocity: command_interface {} sends positions; use position",
                    interface.name()
                ),
            ));
        }
        if self.joint_command_topic.starts_with("/robot/limb/") {
            return Err(bad(
                "topics.joint_command",
                format!(
                    "{} is Baxter's; a {} controller listens on its own topic, e.g. {}",
                    self.joint_command_topic,
                    interface.name(),
                    interface.example_topic()
                ),
            ));
        }
        let order = if self.controller_joints.is_empty() {
            JointOrder::same(&names)
        } else {
            JointOrder::new(&names, &self.controller_joints)
                .map_err(|e| bad("controller_joints", e.to_string()))?
        };
        Ok((names, order))
    }

    /// `protective_stop.*`: 7 decelerations, each finite and at least the
    /// joint's acceleration limit (a protective stop brakes no softer than the
    /// normal limits, which keep the reference from reaching a position limit
    /// faster than `a_max` can stop), and a tip distance in (0, 1] m.
    fn protective_stop(&self, arm: Arm, accel: &[f64]) -> Result<ProtectiveStop, ConfigError> {
        const KEY: &str = "protective_stop.deceleration";
        let b = &self.protective_deceleration;
        if b.len() != JOINT_COUNT {
            return Err(bad(
                KEY,
                format!("{} values: give 7 (s0 … w2), rad/s²", b.len()),
            ));
        }
        for (i, (&b, &a)) in b.iter().zip(accel).enumerate() {
            let joint = baxter::Joint::ALL[i].suffix();
            if !b.is_finite() || b < a {
                return Err(bad(
                    KEY,
                    format!(
                        "{b} rad/s² for {joint}: at least its acceleration limit {a} \
                         (a protective stop brakes no softer than the normal limits)"
                    ),
                ));
            }
        }
        let d = positive("protective_stop.tip_distance", self.protective_tip_distance)?;
        if d > 1.0 {
            return Err(bad(
                "protective_stop.tip_distance",
                format!("{d} m: at most 1"),
            ));
        }
        Ok(ProtectiveStop::new(arm, b.clone(), d))
    }

    fn linear_map(&self, arm: Arm, operator_arm: Arm) -> Result<LinearMap, ConfigError> {
        let names = arm.joint_name_strings();
        let affine_only = |key: &'static str, v: &[f64]| {
            if v.is_empty() {
                Ok(())
            } else {
                Err(bad(key, "only used with map: affine; leave it empty"))
            }
        };
        match self.map {
            MapKind::Mirror => {
                affine_only("map_matrix", &self.map_matrix)?;
                affine_only("map_offset", &self.map_offset)?;
                if arm == operator_arm {
                    return Err(bad(
                        "map",
                        format!("mirror maps one arm onto the other, but arm and operator_arm are both {arm}"),
                    ));
                }
                Ok(baxter::mirror_map(operator_arm))
            }
            MapKind::Identity => {
                affine_only("map_matrix", &self.map_matrix)?;
                affine_only("map_offset", &self.map_offset)?;
                LinearMap::diagonal(&[1.0; JOINT_COUNT], names)
                    .map_err(|e| bad("map", e.to_string()))
            }
            MapKind::Affine => {
                let n = JOINT_COUNT;
                if self.map_matrix.len() != n * n {
                    return Err(bad(
                        "map_matrix",
                        format!(
                            "{} numbers: give 49 (7×7, row by row)",
                            self.map_matrix.len()
                        ),
                    ));
                }
                if self.map_offset.len() != n {
                    return Err(bad(
                        "map_offset",
                        format!("{} numbers: give 7", self.map_offset.len()),
                    ));
                }
                let m = DMatrix::from_row_slice(n, n, &self.map_matrix);
                if m.clone().lu().determinant().abs() < 1e-9 {
                    return Err(bad(
                        "map_matrix",
                        "singular: a model mapped by it would have singular covariances",
                    ));
                }
                LinearMap::new(m, DVector::from_column_slice(&self.map_offset), names)
                    .map_err(|e| bad("map_matrix", e.to_string()))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        let s = RemoteParams::default().validate().unwrap();
        assert_eq!(s.period, 10_000_000);
        assert_eq!(s.joint_names[0], "right_s0");
        assert_eq!(s.operator_joint_names[6], "left_w2");
        assert_eq!(
            s.map.apply_point(&[1.0; 7]),
            vec![-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0]
        );
        assert_eq!(s.goal, None);
        assert_eq!(s.command_interface, CommandInterface::Baxter);
        assert_eq!(s.controller_order.names(), &s.joint_names[..]);
    }

    // A ros2_control arm: its own joint names (the model's order) and a
    // controller that lists them in another order.
    #[test]
    fn ros2_control_arm() {
        let joints: Vec<String> = (1..=7).map(|i| format!("joint{i}")).collect();
        let mut controller = joints.clone();
        controller.reverse();
        let p = RemoteParams {
            command_interface: CommandInterface::ForwardPosition,
            joint_names: joints.clone(),
            controller_joints: controller.clone(),
            joint_command_topic: "/forward_position_controller/commands".into(),
            ..Default::default()
        };
        let s = p.validate().unwrap();
        assert_eq!(s.joint_names, joints);
        assert_eq!(s.controller_order.names(), &controller[..]);
        let values: Vec<f64> = (0..7).map(f64::from).collect();
        assert_eq!(
            s.controller_order.apply(&values),
            vec![6.0, 5.0, 4.0, 3.0, 2.0, 1.0, 0.0]
        );
        let e = RemoteParams {
            controller_joints: vec!["joint1".into(), "wrist".into()],
            ..p
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter controller_joints: joint wrist is not among the arm's joints \
             (joint1, joint2, joint3, joint4, joint5, joint6, joint7)"
        );
    }

    #[test]
    fn bad_values_name_the_key() {
        type Change = Box<dyn Fn(&mut RemoteParams)>;
        let cases: Vec<(&str, Change)> = vec![
            ("control_rate", Box::new(|p| p.control_rate = 0.0)),
            (
                "heartbeat_timeout",
                Box::new(|p| p.heartbeat_timeout = f64::NAN),
            ),
            ("arm", Box::new(|p| p.arm = "middle".into())),
            ("map", Box::new(|p| p.operator_arm = "right".into())),
            (
                "acceleration_limits",
                Box::new(|p| p.acceleration_limits = vec![1.0; 6]),
            ),
            (
                "acceleration_limits",
                Box::new(|p| p.acceleration_limits[3] = -1.0),
            ),
            ("lqr_r", Box::new(|p| p.lqr_r = 0.0)),
            ("lqr_qv", Box::new(|p| p.lqr_qv = -1.0)),
            ("goal", Box::new(|p| p.goal = -2)),
            ("velocity_scale", Box::new(|p| p.velocity_scale = 1.5)),
            ("position_margin", Box::new(|p| p.position_margin = 2.0)),
            (
                "protective_stop.deceleration",
                Box::new(|p| p.protective_deceleration = vec![8.0; 6]),
            ),
            (
                "protective_stop.deceleration",
                Box::new(|p| p.protective_deceleration[3] = 1.0),
            ),
            (
                "protective_stop.deceleration",
                Box::new(|p| p.protective_deceleration[5] = f64::INFINITY),
            ),
            (
                "protective_stop.tip_distance",
                Box::new(|p| p.protective_tip_distance = 0.0),
            ),
            ("map_matrix", Box::new(|p| p.map_matrix = vec![1.0])),
            (
                "map_matrix",
                Box::new(|p| {
                    p.map = MapKind::Affine;
                    p.map_matrix = vec![0.0; 49];
                    p.map_offset = vec![0.0; 7];
                }),
            ),
            ("topics.model", Box::new(|p| p.model_topic = " ".into())),
            (
                "min_duration_spread",
                Box::new(|p| p.min_duration_spread = 2.0),
            ),
            ("min_dt", Box::new(|p| p.min_dt = 0.0)),
            ("max_duration_cells", Box::new(|p| p.max_duration_cells = 0)),
            ("max_plan_steps", Box::new(|p| p.max_plan_steps = 0)),
            ("max_loop_work", Box::new(|p| p.max_loop_work = 0)),
            ("markers.rate", Box::new(|p| p.markers_rate = 0.0)),
            ("markers.rate", Box::new(|p| p.markers_rate = 1e3)),
            (
                "markers.frame_id",
                Box::new(|p| p.markers_frame_id = " ".into()),
            ),
            (
                "markers.max_path_points",
                Box::new(|p| p.markers_max_path_points = 1),
            ),
            ("topics.markers", Box::new(|p| p.markers_topic = "".into())),
            ("max_prepare_time", Box::new(|p| p.max_prepare_time = -1.0)),
            ("pairing_timeout", Box::new(|p| p.pairing_timeout = -1.0)),
            ("max_stamp_skew", Box::new(|p| p.max_stamp_skew = 0.0)),
            (
                "operator_session",
                Box::new(|p| p.operator_session = "a;b".into()),
            ),
            ("model_file", Box::new(|p| p.model_file = "/tmp/".into())),
            (
                "joint_names",
                Box::new(|p| p.joint_names = vec!["j".into(); 6]),
            ),
            (
                "joint_names",
                Box::new(|p| p.joint_names = vec!["j".into(); 7]),
            ),
            (
                "controller_joints",
                Box::new(|p| p.controller_joints = vec!["right_s0".into()]),
            ),
            (
                "topics.joint_command",
                Box::new(|p| p.command_interface = CommandInterface::ForwardPosition),
            ),
            (
                "command_mode",
                Box::new(|p| {
                    p.command_interface = CommandInterface::JointTrajectory;
                    p.command_mode = CommandMode::Velocity;
                }),
            ),
            (
                "controller_joints",
                Box::new(|p| {
                    p.command_interface = CommandInterface::ForwardPosition;
                    p.joint_command_topic = "/c/commands".into();
                    p.controller_joints = vec!["right_s0".into(); 7];
                }),
            ),
            (
                "trajectory_time_from_start",
                Box::new(|p| p.trajectory_time_from_start = 0.0),
            ),
        ];
        for (key, change) in cases {
            let mut p = RemoteParams::default();
            change(&mut p);
            let e = p.validate().unwrap_err();
            assert_eq!(e.key, key, "{e}");
            assert!(
                e.to_string().starts_with(&format!("parameter {key}: ")),
                "{e}"
            );
        }
    }
}
