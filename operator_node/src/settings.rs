//! Parameters, validated once into typed [`Settings`] ("parse, don't validate").
//!
//! [`Config`] is what users write: the ROS 2 parameters of the node, flat dotted
//! names as `rosnode::Parameters` hands them over (a nested map `segmentation:
//! {start_speed: …}` in a parameter file is the name `segmentation.start_speed`).
//! Every key has a default; `config/operator_node.yaml` lists them all and a test
//! holds the two equal. [`Config::validate`] turns it into [`Settings`] or an error
//! naming the key.

use std::path::PathBuf;

use hsmm::LearnerParams;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The node's parameters as written (defaults in [`Config::default`]).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Joints of the operator arm, looked up by name in every joint state; the
    /// model's dimensions, in this order.
    pub joints: Vec<String>,
    /// The model's sampling period, seconds: joint states are resampled onto it.
    pub dt: f64,
    /// `λ`, the DP-means distance threshold (rad, Euclidean over the joints).
    pub lambda: f64,
    /// `γ`, the covariance regulariser (rad²).
    pub gamma: f64,
    /// Rest-aware learning (`hsmm::rest`): pauses of the arm get states of their
    /// own, so end states are where the arm stopped. Off: Algorithm 1 exactly.
    #[serde(rename = "rest.enabled")]
    pub rest_enabled: bool,
    /// `λ_rest`, the distance threshold among rest states (rad).
    #[serde(rename = "rest.lambda")]
    pub rest_lambda: f64,
    /// The arm comes to rest when its filtered joint speed falls below this (rad/s) …
    #[serde(rename = "rest.enter_speed")]
    pub rest_enter_speed: f64,
    /// … and leaves rest when it rises above this (rad/s).
    #[serde(rename = "rest.leave_speed")]
    pub rest_leave_speed: f64,
    /// Time constant of the speed filter (s; only with `rest.window` 0).
    #[serde(rename = "rest.time_constant")]
    pub rest_time_constant: f64,
    /// Seconds: the joint speed is the least-squares slope over this window, and
    /// the speed thresholds rise with the measured joint noise
    /// (`hsmm::RestParams::window`); 0: the filtered one-step speed of before.
    #[serde(rename = "rest.window")]
    pub rest_window: f64,
    /// `k` of `hsmm::RestParams::noise_multiple`: the enter threshold is kept at
    /// least `k` times the speed the measured noise alone shows (0: never raised).
    #[serde(rename = "rest.noise_multiple")]
    pub rest_noise_multiple: f64,
    /// A sample never rejoins a state its demonstration left, a rest joins only
    /// rests of its stage, no assignment or merge closes a cycle
    /// (`hsmm::RestParams::distinct_visits`; needs `rest.progress_beta` > 0).
    #[serde(rename = "rest.distinct_visits")]
    pub rest_distinct_visits: bool,
    /// Merge two states of one kind whose means come within their threshold and
    /// that no transition joins (`hsmm::RestParams::merge`).
    #[serde(rename = "rest.merge")]
    pub rest_merge: bool,
    /// Progress-aware assignment (`hsmm::RestParams::progress_beta`): motion
    /// samples are assigned on `[q, β·p]`, `p` the seconds since the motion
    /// began (rad/s; 0: off).
    #[serde(rename = "rest.progress_beta")]
    pub rest_progress_beta: f64,
    /// Cap on the number of states; at the cap a sample goes to its nearest state
    /// (with a warning) instead of opening a new one.
    pub max_states: i64,
    /// Where the model is saved and resumed from (`~/` is the home directory).
    pub model_file: String,
    /// Start from scratch even if the model file exists or is bad (it is kept
    /// aside, renamed with a `.bad-<time>` / `.prev-<time>` suffix).
    pub fresh: bool,
    /// Seed of the model-id generator; negative: from the operating system.
    pub seed: i64,
    /// Topic name; default `/robot/joint_states`.
    #[serde(rename = "topics.joint_states")]
    pub joint_states_topic: String,
    /// Topic name; default `/operator/recording`.
    #[serde(rename = "topics.recording")]
    pub recording_topic: String,
    /// Topic name; default `/operator/demonstration`.
    #[serde(rename = "topics.demonstration")]
    pub demonstration_topic: String,
    /// Topic name; default `/operator/goal`.
    #[serde(rename = "topics.goal")]
    pub goal_topic: String,
    /// Topic name; default `/operator/goal_name`.
    #[serde(rename = "topics.goal_name")]
    pub goal_name_topic: String,
    /// Topic name; default `/hsmm/model`.
    #[serde(rename = "topics.model")]
    pub model_topic: String,
    /// Topic name; default `/teleop/heartbeat`.
    #[serde(rename = "topics.heartbeat")]
    pub heartbeat_topic: String,
    /// Topic name; default `/teleop/command`.
    #[serde(rename = "topics.teleop_command")]
    pub teleop_topic: String,
    /// `visualization_msgs/MarkerArray` of every published revision (latched).
    #[serde(rename = "topics.markers")]
    pub markers_topic: String,
    /// Markers of the model (the `markers` crate): off, none are published.
    #[serde(rename = "markers.enabled")]
    pub markers_enabled: bool,
    /// `header.frame_id` of the markers: the robot's base frame.
    #[serde(rename = "markers.frame_id")]
    pub markers_frame_id: String,
    /// Most states drawn (the most visited); the arrows are capped at twice this.
    #[serde(rename = "markers.max_states")]
    pub markers_max_states: i64,
    /// Heartbeats per second; 0: none.
    pub heartbeat_rate: f64,
    /// The heartbeat stops when no joint state was accepted for this long,
    /// seconds (a blind operator is not reported alive); 0: beat regardless.
    pub heartbeat_input_timeout: f64,
    /// Joint states whose header stamp is further than this (seconds) ahead of
    /// the node's clock are dropped and counted (a zero stamp is "no time").
    pub max_stamp_skew: f64,
    /// ... or older than this (seconds): a message may wait in a queue while the
    /// node is busy, so this bound is looser.
    pub max_stamp_age: f64,
    /// Largest rate of `/teleop/command`, Hz; each joint state is forwarded at
    /// most once; 0: none.
    pub teleop_rate: f64,
    /// Largest rate of model publications while a demonstration runs, Hz; 0: only
    /// at its end.
    pub model_publish_rate: f64,
    /// Automatic segmentation by arm motion (until the recording gate is used in
    /// that run). Off unless chosen: a restarted operator must not take ordinary
    /// teleoperation for demonstrations.
    #[serde(rename = "segmentation.enabled")]
    pub segmentation_enabled: bool,
    /// A demonstration starts when the joint speed (rad/s, Euclidean norm of the
    /// joint velocities) stays above this for `start_time`.
    #[serde(rename = "segmentation.start_speed")]
    pub start_speed: f64,
    /// … and ends when it stays below this (< `start_speed`) for `stop_time`.
    #[serde(rename = "segmentation.stop_speed")]
    pub stop_speed: f64,
    /// Seconds above `start_speed` that start a demonstration.
    #[serde(rename = "segmentation.start_time")]
    pub start_time: f64,
    /// Seconds below `stop_speed` that end it.
    #[serde(rename = "segmentation.stop_time")]
    pub stop_time: f64,
    /// Shorter demonstrations (rest at the end included) are discarded, seconds.
    #[serde(rename = "segmentation.min_duration")]
    pub min_duration: f64,
    /// Seconds of samples before the motion was detected that belong to it.
    #[serde(rename = "segmentation.pre_roll")]
    pub pre_roll: f64,
    /// Seconds: the joint speed is the least-squares slope over this window, and
    /// both speeds rise with the measured joint noise (`hsmm::SpeedEstimator`);
    /// 0: one difference of two grid samples (noise of 0.2 mrad at 100 Hz
    /// already shows 0.04 rad/s).
    #[serde(rename = "segmentation.window")]
    pub segmentation_window: f64,
    /// Both speeds are raised so that `stop_speed` stays at least this many
    /// times the speed the measured noise alone shows (0: never raised).
    #[serde(rename = "segmentation.noise_multiple")]
    pub segmentation_noise_multiple: f64,
    /// A `JointTrajectory` equal to one taken within this many seconds (same
    /// stamp, same content) is a repeat (`ros2 topic pub -t 3`) and is ignored.
    pub trajectory_repeat_window: f64,
    /// Seconds between two warnings about the same kind of bad input.
    pub warn_interval: f64,
    /// The recording `~/learn_bag` learns from: an MCAP file (`~/` is the home
    /// directory); empty: none named yet.
    #[serde(rename = "learn_bag.file")]
    pub learn_bag_file: String,
    /// The joint-state topic in that recording; empty: `topics.joint_states`.
    #[serde(rename = "learn_bag.joint_states_topic")]
    pub learn_bag_joint_states_topic: String,
    /// The recording-gate topic in it; empty: `topics.recording`.
    #[serde(rename = "learn_bag.recording_topic")]
    pub learn_bag_recording_topic: String,
    /// The trajectory topic in it; empty: `topics.demonstration`.
    #[serde(rename = "learn_bag.demonstration_topic")]
    pub learn_bag_demonstration_topic: String,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            joints: baxter::Arm::Left.joint_name_strings(),
            dt: 0.01,
            lambda: 0.2,
            gamma: 1e-4,
            rest_enabled: true,
            rest_lambda: 0.14,
            rest_enter_speed: 0.03,
            rest_leave_speed: 0.06,
            rest_time_constant: 0.05,
            rest_window: hsmm::rest::DEFAULT_WINDOW,
            rest_noise_multiple: hsmm::rest::DEFAULT_NOISE_MULTIPLE,
            rest_distinct_visits: false,
            rest_merge: true,
            rest_progress_beta: 0.3,
            max_states: 512,
            model_file: "~/.ros/operator_node/model.json".into(),
            fresh: false,
            seed: -1,
            joint_states_topic: msgs::topics::JOINT_STATES.into(),
            recording_topic: msgs::topics::RECORDING.into(),
            goal_topic: msgs::topics::OPERATOR_GOAL.into(),
            goal_name_topic: msgs::topics::OPERATOR_GOAL_NAME.into(),
            demonstration_topic: msgs::topics::DEMONSTRATION.into(),
            model_topic: msgs::topics::MODEL.into(),
            heartbeat_topic: msgs::topics::HEARTBEAT.into(),
            teleop_topic: msgs::topics::TELEOP_COMMAND.into(),
            markers_topic: msgs::topics::MODEL_MARKERS.into(),
            markers_enabled: true,
            markers_frame_id: "base".into(),
            markers_max_states: 64,
            heartbeat_rate: 20.0,
            heartbeat_input_timeout: 0.5,
            max_stamp_skew: 2.0,
            max_stamp_age: 60.0,
            teleop_rate: 100.0,
            model_publish_rate: 2.0,
            segmentation_enabled: false,
            start_speed: 0.1,
            stop_speed: 0.03,
            start_time: 0.1,
            stop_time: 0.5,
            min_duration: 1.0,
            pre_roll: 0.3,
            segmentation_window: hsmm::rest::DEFAULT_WINDOW,
            segmentation_noise_multiple: hsmm::rest::DEFAULT_NOISE_MULTIPLE,
            trajectory_repeat_window: 10.0,
            warn_interval: 5.0,
            learn_bag_file: String::new(),
            learn_bag_joint_states_topic: String::new(),
            learn_bag_recording_topic: String::new(),
            learn_bag_demonstration_topic: String::new(),
        }
    }
}

/// A parameter with a value the node cannot use.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("parameter {key}: {reason}")]
pub struct SettingsError {
    /// The parameter's name, e.g. `segmentation.stop_speed`.
    pub key: &'static str,
    /// What is wrong and what would do.
    pub reason: String,
}

fn bad(key: &'static str, reason: impl Into<String>) -> SettingsError {
    SettingsError {
        key,
        reason: reason.into(),
    }
}

/// The topics, checked to be valid ROS 2 names.
#[derive(Debug, Clone, PartialEq)]
pub struct Topics {
    /// Topic of `sensor_msgs/JointState` in.
    pub joint_states: String,
    /// Topic of the recording gate, `std_msgs/Bool` in.
    pub recording: String,
    /// Topic of whole demonstrations, `trajectory_msgs/JointTrajectory` in.
    pub demonstration: String,
    /// Topic of the declared goal, `std_msgs/Int32` in.
    pub goal: String,
    /// Topic of the goal by name, `std_msgs/String` in.
    pub goal_name: String,
    /// Topic of the model, `hsmm_msgs/HsmmModel` out (latched).
    pub model: String,
    /// Topic of the heartbeat, `std_msgs/Header` out.
    pub heartbeat: String,
    /// Topic of teleop commands, `sensor_msgs/JointState` out.
    pub teleop_command: String,
    /// Topic of the model's markers, `visualization_msgs/MarkerArray` out.
    pub markers: String,
}

/// What `~/learn_bag` reads: the `learn_bag.*` parameters, the topics resolved
/// (an empty one is the node's own).
#[derive(Debug, Clone, PartialEq)]
pub struct LearnBag {
    /// As configured (`~/` not yet expanded: see [`LearnBag::path`]); empty: none.
    pub file: String,
    /// The recording's topics.
    pub topics: bag::Topics,
}

impl LearnBag {
    /// The file with a leading `~/` replaced by `home`; `None` when none is named.
    pub fn path(&self, home: Option<&std::path::Path>) -> Option<PathBuf> {
        if self.file.is_empty() {
            return None;
        }
        Some(rosnode::files::expand_home(&self.file, home))
    }
}

/// Automatic segmentation, in grid steps of `dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segmentation {
    /// rad/s.
    pub start_speed: f64,
    /// rad/s, below `start_speed` (the hysteresis).
    pub stop_speed: f64,
    /// Consecutive steps above `start_speed` that start a demonstration (≥ 1).
    pub start_steps: usize,
    /// Consecutive steps below `stop_speed` that end it (≥ 1).
    pub stop_steps: usize,
    /// Shortest demonstration kept, steps.
    pub min_steps: usize,
    /// Steps before the detection that belong to the demonstration.
    pub pre_roll_steps: usize,
    /// Samples of the least-squares speed window (≥ 4); 0: one difference.
    pub window_steps: usize,
    /// `k`: both speeds are raised to keep `stop_speed ≥ k·v_n`, `v_n` the speed
    /// of the measured noise (0: never).
    pub noise_multiple: f64,
}

/// Everything the node needs, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The operator joints, the model's dimensions in this order.
    pub joints: Vec<String>,
    /// `dt` in seconds, as the model carries it.
    pub dt: f64,
    /// `dt` in nanoseconds, the resampling grid's step.
    pub dt_ns: i64,
    /// The learner's parameters (λ, γ, rest-aware rules, `max_states`).
    pub learner: LearnerParams,
    /// As configured (`~/` not yet expanded: see [`Settings::model_path`]).
    pub model_file: String,
    /// Start from scratch, setting an existing model file aside.
    pub fresh: bool,
    /// Seed of the model-id generator; `None`: from the operating system.
    pub seed: Option<u64>,
    /// The topic names.
    pub topics: Topics,
    /// Heartbeat period, ns; `None`: no heartbeat.
    pub heartbeat_period_ns: Option<u64>,
    /// `None`: the heartbeat does not depend on the input.
    pub heartbeat_input_timeout_ns: Option<u64>,
    /// Joint states stamped further ahead of the node's clock are dropped, ns.
    pub max_stamp_skew_ns: u64,
    /// Joint states stamped further behind it are dropped, ns.
    pub max_stamp_age_ns: u64,
    /// Smallest interval between teleop commands, ns; `None`: none sent.
    pub teleop_period_ns: Option<u64>,
    /// `None`: publish only at the end of a demonstration.
    pub model_publish_interval_ns: Option<u64>,
    /// `None`: automatic segmentation off.
    pub segmentation: Option<Segmentation>,
    /// A trajectory seen again within this window is a repeat, ns.
    pub repeat_window_ns: u64,
    /// Least interval between two warnings of one kind, ns.
    pub warn_interval_ns: u64,
    /// `None`: no markers.
    pub markers: Option<markers::MarkerSettings>,
    /// What `~/learn_bag` learns from.
    pub learn_bag: LearnBag,
}

impl Default for Settings {
    fn default() -> Self {
        Config::default()
            .validate()
            .expect("the default parameters are valid")
    }
}

impl Settings {
    /// The model file with a leading `~/` replaced by `home`.
    pub fn model_path(&self, home: Option<&std::path::Path>) -> PathBuf {
        rosnode::files::expand_home(&self.model_file, home)
    }
}

/// Seconds → nanoseconds for a checked, non-negative, finite value.
fn nanos(seconds: f64) -> u64 {
    (seconds * 1e9).round() as u64
}

fn non_negative(key: &'static str, value: f64, unit: &str) -> Result<f64, SettingsError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(bad(
            key,
            format!("{value} is not a finite number ≥ 0 ({unit})"),
        ))
    }
}

/// `Some(period)` for a positive rate, `None` for 0.
fn period(key: &'static str, rate: f64) -> Result<Option<u64>, SettingsError> {
    let rate = non_negative(key, rate, "Hz; 0 turns it off")?;
    if rate == 0.0 {
        return Ok(None);
    }
    if rate > 10_000.0 {
        return Err(bad(key, format!("{rate} Hz is more than 10 kHz")));
    }
    Ok(Some(nanos(1.0 / rate)))
}

/// Whole steps of `dt` covering `seconds`, at least `min`.
fn steps(seconds: f64, dt: f64, min: usize) -> usize {
    // A tolerance so that 0.1 s at dt 0.01 is 10 steps, not 11.
    ((seconds / dt - 1e-9).ceil().max(0.0) as usize).max(min)
}

/// Checks a ROS 2 topic name (absolute or relative; `~` and substitutions are not
/// supported).
pub fn check_topic(key: &'static str, name: &str) -> Result<(), SettingsError> {
    let problem = if name.is_empty() || name == "/" {
        Some("is empty")
    } else if name.ends_with('/') {
        Some("ends with '/'")
    } else if name.contains("//") {
        Some("contains '//'")
    } else if !name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
    {
        Some("may only contain letters, digits, '_' and '/'")
    } else if name
        .trim_start_matches('/')
        .split('/')
        .any(|part| part.starts_with(|c: char| c.is_ascii_digit()))
    {
        Some("has a part that starts with a digit")
    } else {
        None
    };
    match problem {
        Some(p) => Err(bad(key, format!("topic name {name:?} {p}"))),
        None => Ok(()),
    }
}

impl Config {
    /// Checks every value; the first bad one is the error.
    pub fn validate(&self) -> Result<Settings, SettingsError> {
        if self.joints.is_empty() {
            return Err(bad("joints", "the list of operator joints is empty"));
        }
        for (i, j) in self.joints.iter().enumerate() {
            if j.is_empty() {
                return Err(bad("joints", format!("joint name {i} is empty")));
            }
            if self.joints[..i].contains(j) {
                return Err(bad("joints", format!("joint {j:?} is listed twice")));
            }
        }
        if !(self.dt.is_finite() && (1e-6..=10.0).contains(&self.dt)) {
            return Err(bad(
                "dt",
                format!("{} is not a period between 1e-6 and 10 seconds", self.dt),
            ));
        }
        let dt_ns = nanos(self.dt) as i64;
        let learner = LearnerParams::new(self.lambda, self.gamma).map_err(|_| {
            if !(self.lambda.is_finite() && self.lambda > 0.0) {
                bad(
                    "lambda",
                    format!("{} is not a finite number > 0", self.lambda),
                )
            } else {
                bad(
                    "gamma",
                    format!("{} is not a finite number > 0", self.gamma),
                )
            }
        })?;
        let learner = self.with_rest(learner)?;
        if self.model_file.trim().is_empty() {
            return Err(bad(
                "model_file",
                "is empty: give the path of the model file",
            ));
        }
        let topics = Topics {
            joint_states: self.joint_states_topic.clone(),
            recording: self.recording_topic.clone(),
            demonstration: self.demonstration_topic.clone(),
            goal: self.goal_topic.clone(),
            goal_name: self.goal_name_topic.clone(),
            model: self.model_topic.clone(),
            heartbeat: self.heartbeat_topic.clone(),
            teleop_command: self.teleop_topic.clone(),
            markers: self.markers_topic.clone(),
        };
        for (key, name) in [
            ("topics.joint_states", &topics.joint_states),
            ("topics.recording", &topics.recording),
            ("topics.demonstration", &topics.demonstration),
            ("topics.goal", &topics.goal),
            ("topics.goal_name", &topics.goal_name),
            ("topics.model", &topics.model),
            ("topics.heartbeat", &topics.heartbeat),
            ("topics.teleop_command", &topics.teleop_command),
            ("topics.markers", &topics.markers),
        ] {
            check_topic(key, name)?;
        }
        let heartbeat_period_ns = period("heartbeat_rate", self.heartbeat_rate)?;
        let teleop_period_ns = period("teleop_rate", self.teleop_rate)?;
        let input_timeout =
            non_negative("heartbeat_input_timeout", self.heartbeat_input_timeout, "s")?;
        let skew = non_negative("max_stamp_skew", self.max_stamp_skew, "s")?;
        if skew == 0.0 {
            return Err(bad("max_stamp_skew", "0 s: allow some skew, e.g. 2"));
        }
        let age = non_negative("max_stamp_age", self.max_stamp_age, "s")?;
        if age < skew {
            return Err(bad(
                "max_stamp_age",
                format!("{age} s is less than max_stamp_skew ({skew} s)"),
            ));
        }
        let model_publish_interval_ns = period("model_publish_rate", self.model_publish_rate)?;

        let start_speed = non_negative("segmentation.start_speed", self.start_speed, "rad/s")?;
        let stop_speed = non_negative("segmentation.stop_speed", self.stop_speed, "rad/s")?;
        if stop_speed >= start_speed {
            return Err(bad(
                "segmentation.stop_speed",
                format!(
                    "{stop_speed} rad/s must be below segmentation.start_speed ({start_speed} rad/s): \
                     the gap between them is the hysteresis"
                ),
            ));
        }
        let start_time = non_negative("segmentation.start_time", self.start_time, "s")?;
        let stop_time = non_negative("segmentation.stop_time", self.stop_time, "s")?;
        let min_duration = non_negative("segmentation.min_duration", self.min_duration, "s")?;
        let pre_roll = non_negative("segmentation.pre_roll", self.pre_roll, "s")?;
        let window = non_negative("segmentation.window", self.segmentation_window, "s")?;
        let noise_multiple = non_negative(
            "segmentation.noise_multiple",
            self.segmentation_noise_multiple,
            "",
        )?;
        for (key, value) in [
            ("segmentation.start_time", start_time),
            ("segmentation.stop_time", stop_time),
            ("segmentation.min_duration", min_duration),
            ("segmentation.pre_roll", pre_roll),
            ("segmentation.window", window),
        ] {
            if value / self.dt > 1e6 {
                return Err(bad(
                    key,
                    format!("{value} s is more than a million steps of dt"),
                ));
            }
        }
        let segmentation = self.segmentation_enabled.then(|| Segmentation {
            start_speed,
            stop_speed,
            start_steps: steps(start_time, self.dt, 1),
            stop_steps: steps(stop_time, self.dt, 1),
            min_steps: steps(min_duration, self.dt, 1),
            pre_roll_steps: steps(pre_roll, self.dt, 0),
            window_steps: if window > 0.0 {
                hsmm::SpeedEstimator::samples_for(window, self.dt)
            } else {
                0
            },
            noise_multiple,
        });
        let repeat = non_negative(
            "trajectory_repeat_window",
            self.trajectory_repeat_window,
            "s",
        )?;
        let warn = non_negative("warn_interval", self.warn_interval, "s")?;
        let markers = if self.markers_enabled {
            if !(1..=4096).contains(&self.markers_max_states) {
                return Err(bad(
                    "markers.max_states",
                    format!("{} is not between 1 and 4096", self.markers_max_states),
                ));
            }
            if self.markers_frame_id.is_empty() {
                return Err(bad(
                    "markers.frame_id",
                    "is empty: give the robot's base frame (Baxter: base)",
                ));
            }
            let max = self.markers_max_states as usize;
            Some(markers::MarkerSettings {
                frame_id: self.markers_frame_id.clone(),
                max_states: max,
                max_arrows: 2 * max,
                ..Default::default()
            })
        } else {
            None
        };
        let or_own = |key: &'static str, given: &str, own: &str| -> Result<String, SettingsError> {
            if given.is_empty() {
                return Ok(own.to_string());
            }
            check_topic(key, given)?;
            Ok(given.to_string())
        };
        let learn_bag = LearnBag {
            file: self.learn_bag_file.clone(),
            topics: bag::Topics {
                joint_states: or_own(
                    "learn_bag.joint_states_topic",
                    &self.learn_bag_joint_states_topic,
                    &topics.joint_states,
                )?,
                recording: Some(or_own(
                    "learn_bag.recording_topic",
                    &self.learn_bag_recording_topic,
                    &topics.recording,
                )?),
                demonstration: Some(or_own(
                    "learn_bag.demonstration_topic",
                    &self.learn_bag_demonstration_topic,
                    &topics.demonstration,
                )?),
            },
        };
        Ok(Settings {
            joints: self.joints.clone(),
            dt: self.dt,
            dt_ns,
            learner,
            model_file: self.model_file.clone(),
            fresh: self.fresh,
            seed: u64::try_from(self.seed).ok(),
            topics,
            heartbeat_period_ns,
            heartbeat_input_timeout_ns: (input_timeout > 0.0)
                .then(|| nanos(input_timeout.min(1e9))),
            max_stamp_skew_ns: nanos(skew.min(1e9)),
            max_stamp_age_ns: nanos(age.min(1e9)),
            teleop_period_ns,
            model_publish_interval_ns,
            segmentation,
            repeat_window_ns: nanos(repeat.min(1e9)),
            warn_interval_ns: nanos(warn.min(1e9)),
            markers,
            learn_bag,
        })
    }

    /// The rest-aware extension and the state cap on top of `⟨λ, γ⟩`.
    fn with_rest(&self, learner: LearnerParams) -> Result<LearnerParams, SettingsError> {
        let max = hsmm::model::MAX_STATES as i64;
        if !(1..=max).contains(&self.max_states) {
            return Err(bad(
                "max_states",
                format!(
                    "{} is not a state count between 1 and {max}",
                    self.max_states
                ),
            ));
        }
        let learner = learner
            .with_max_states(self.max_states as usize)
            .expect("checked above");
        if !self.rest_enabled {
            return Ok(learner);
        }
        for (key, value) in [
            ("rest.lambda", self.rest_lambda),
            ("rest.enter_speed", self.rest_enter_speed),
            ("rest.leave_speed", self.rest_leave_speed),
            ("rest.time_constant", self.rest_time_constant),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(key, format!("{value} is not a finite number > 0")));
            }
        }
        let rest = hsmm::RestParams::new(
            self.rest_lambda,
            self.rest_enter_speed,
            self.rest_leave_speed,
            self.rest_time_constant,
        )
        .map_err(|_| {
            bad(
                "rest.enter_speed",
                format!(
                    "{} rad/s must be below rest.leave_speed ({} rad/s): the gap is the hysteresis",
                    self.rest_enter_speed, self.rest_leave_speed
                ),
            )
        })?;
        let rest = rest
            .with_merge(self.rest_merge)
            .with_progress(self.rest_progress_beta)
            .map_err(|_| {
                bad(
                    "rest.progress_beta",
                    format!(
                        "{} is not a finite number >= 0 (rad/s; 0: off)",
                        self.rest_progress_beta
                    ),
                )
            })?;
        let rest = rest
            .with_window(self.rest_window, self.rest_noise_multiple)
            .map_err(|e| {
                let (key, value) = match e {
                    hsmm::LearnError::NegativeParameter { name, value } => (name, value),
                    _ => ("rest.window", self.rest_window),
                };
                bad(key, format!("{value} is not a finite number >= 0 (0: off)"))
            })?
            .with_distinct_visits(self.rest_distinct_visits)
            .map_err(|_| {
                bad(
                    "rest.distinct_visits",
                    "needs progress-aware assignment (rest.progress_beta > 0)".to_string(),
                )
            })?;
        Ok(learner.with_rest(rest))
    }

    /// The topic names, for remapping before validation.
    pub fn topics_mut(&mut self) -> [&mut String; 7] {
        [
            &mut self.joint_states_topic,
            &mut self.recording_topic,
            &mut self.demonstration_topic,
            &mut self.model_topic,
            &mut self.heartbeat_topic,
            &mut self.teleop_topic,
            &mut self.markers_topic,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_in_steps() {
        let s = Settings::default();
        assert_eq!(s.dt_ns, 10_000_000);
        assert_eq!(s.heartbeat_period_ns, Some(50_000_000));
        assert_eq!(s.segmentation, None, "motion segmentation must be chosen");
        let chosen = Config {
            segmentation_enabled: true,
            ..Config::default()
        };
        let seg = chosen.validate().unwrap().segmentation.unwrap();
        assert_eq!(
            (
                seg.start_steps,
                seg.stop_steps,
                seg.min_steps,
                seg.pre_roll_steps
            ),
            (10, 50, 100, 30)
        );
        assert_eq!((seg.window_steps, seg.noise_multiple), (30, 3.0));
        assert_eq!(s.seed, None);
        assert_eq!(s.joints.len(), 7);
    }

    #[test]
    fn each_bad_value_names_its_key() {
        type Edit = fn(&mut Config);
        let cases: &[(&str, Edit)] = &[
            ("rest.lambda", |c| c.rest_lambda = 0.0),
            ("rest.progress_beta", |c| c.rest_progress_beta = -0.1),
            ("rest.progress_beta", |c| c.rest_progress_beta = f64::NAN),
            ("rest.time_constant", |c| c.rest_time_constant = f64::NAN),
            ("rest.window", |c| c.rest_window = -0.2),
            ("rest.distinct_visits", |c| {
                c.rest_distinct_visits = true;
                c.rest_progress_beta = 0.0
            }),
            ("rest.noise_multiple", |c| {
                c.rest_noise_multiple = f64::INFINITY
            }),
            ("rest.enter_speed", |c| c.rest_enter_speed = 0.1),
            ("max_states", |c| c.max_states = 0),
            ("joints", |c| c.joints.clear()),
            ("joints", |c| c.joints.push("left_s0".into())),
            ("dt", |c| c.dt = 0.0),
            ("dt", |c| c.dt = f64::NAN),
            ("lambda", |c| c.lambda = -1.0),
            ("gamma", |c| c.gamma = f64::INFINITY),
            ("topics.model", |c| c.model_topic = "/hsmm//model".into()),
            ("topics.heartbeat", |c| {
                c.heartbeat_topic = "/tele op".into()
            }),
            ("heartbeat_rate", |c| c.heartbeat_rate = -20.0),
            ("segmentation.stop_speed", |c| c.stop_speed = 0.2),
            ("segmentation.pre_roll", |c| c.pre_roll = f64::NAN),
            ("segmentation.window", |c| c.segmentation_window = -1.0),
            ("segmentation.noise_multiple", |c| {
                c.segmentation_noise_multiple = f64::NAN
            }),
            ("model_file", |c| c.model_file = " ".into()),
            ("learn_bag.recording_topic", |c| {
                c.learn_bag_recording_topic = "/rec ording".into()
            }),
        ];
        for (key, edit) in cases {
            let mut c = Config::default();
            edit(&mut c);
            let e = c.validate().unwrap_err();
            assert_eq!(e.key, *key, "{e}");
            assert!(
                e.to_string().starts_with(&format!("parameter {key}: ")),
                "{e}"
            );
        }
    }

    #[test]
    fn learn_bag_topics_default_to_the_nodes() {
        let s = Config {
            joint_states_topic: "/arm/joint_states".into(),
            learn_bag_demonstration_topic: "/recorded/demo".into(),
            learn_bag_file: "~/bags/a.mcap".into(),
            ..Config::default()
        }
        .validate()
        .unwrap();
        let t = &s.learn_bag.topics;
        assert_eq!(t.joint_states, "/arm/joint_states");
        assert_eq!(t.recording.as_deref(), Some("/operator/recording"));
        assert_eq!(t.demonstration.as_deref(), Some("/recorded/demo"));
        assert_eq!(
            s.learn_bag.path(Some(std::path::Path::new("/home/u"))),
            Some(PathBuf::from("/home/u/bags/a.mcap"))
        );
        assert_eq!(Settings::default().learn_bag.path(None), None);
    }

    #[test]
    fn zero_rates_turn_things_off() {
        let c = Config {
            heartbeat_rate: 0.0,
            model_publish_rate: 0.0,
            segmentation_enabled: false,
            seed: 7,
            ..Config::default()
        };
        let s = c.validate().unwrap();
        assert_eq!(s.heartbeat_period_ns, None);
        assert_eq!(s.model_publish_interval_ns, None);
        assert_eq!(s.segmentation, None);
        assert_eq!(s.seed, Some(7));
    }

    #[test]
    fn home_expansion() {
        let s = Settings::default();
        let p = s.model_path(Some(std::path::Path::new("/home/op")));
        assert_eq!(p, PathBuf::from("/home/op/.ros/operator_node/model.json"));
    }
}
