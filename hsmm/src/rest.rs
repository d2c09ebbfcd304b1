//! Rest-aware learning: an extension of Algorithm 1 that keeps the arm's pauses
//! apart from its motion.
//!
//! Plain DP-means (notes §1) lets a Gaussian take in whatever lies within `λ`; at a
//! `λ` coarse enough for demonstrations of the same goal to share their states,
//! the end state also takes in the slow end of the approach and its mean sits
//! short of where the arm stopped (2.6 cm at λ = 0.1 rad on the hot-stab task).
//! Here every sample is first labelled by what the arm is doing, from its own
//! speed, and is only ever assigned to a state of the same [`StateKind`]:
//!
//! - start ([`StateKind::Start`]), at rest before the demonstration's first motion;
//! - motion ([`StateKind::Motion`]), moving;
//! - rest ([`StateKind::Rest`]), at rest after some motion (a pause, the goal).
//!
//! A rest state's mean is then the mean of the poses the arm rested in, not a blend
//! with the approach, and rests get their own, finer threshold `λ_rest` (the goal is
//! where precision matters), while the start and the motion use the coarse `λ`.
//!
//! The speed is `‖ξ_t − ξ_{t−1}‖ / dt`, low-pass filtered with time constant
//! `τ`: `v̂_t = v̂_{t−1} + β (‖ξ_t − ξ_{t−1}‖/dt − v̂_{t−1})`, `β = 1 − e^{−dt/τ}`
//! (sensor noise alone must not look like motion). The arm leaves rest when
//! `v̂ > leave_speed` and comes to rest when `v̂ < enter_speed` (hysteresis, so a
//! speed hovering at a threshold does not flicker). Memory: the previous sample
//! and one number; nothing else is kept.
//!
//! **Merging** ([`RestParams::merge`], off unless chosen): DP-means means move as
//! they learn, so two states of one kind can come to lie within their kind's
//! threshold of each other; a sample near both then goes to whichever is nearer,
//! and demonstrations of one goal end up in different states (docs/compact-models.md:
//! on the reach-and-turn skill, merging leaves 3–6 motion and 0–4 rest
//! states fewer, of 23–30). With merging, after every update the updated state
//! is merged with the nearest state of its kind whose mean lies within the
//! threshold, **if no transition joins the two** — then the merged statistics
//! are exactly those the learner would hold had every sample of both been
//! assigned to one state (counts, means, covariances, start, end and transition
//! counts, and the runs, whose set does not change: Chan et al.'s pooled
//! Welford). Two adjacent states are never merged: their runs would have been
//! one, which the statistics cannot recover without the samples.
//!
//! **Progress-aware assignment** ([`RestParams::progress_beta`] `= β`, off at 0):
//! a motion sample is assigned on `ξ = [q, β·p]` instead of `q`, where `p` is the
//! time in seconds since the current motion began (`p = 0` at the first sample
//! labelled motion after a start or a rest, `+dt` per further motion sample,
//! reset at each demonstration). Each state keeps the running mean `p̄_i` of the
//! `p` of its samples (one number; start and rest samples count with `p = 0`, and
//! only motion states use it). For a motion sample and a motion state the
//! distance is `‖q − μ_i‖² + (β(p − p̄_i))²`, compared against `λ` as usual; a
//! new motion state starts with `p̄ = p`; two motion states are merged when
//! `‖μ_a − μ_b‖² + (β(p̄_a − p̄_b))² ≤ λ²`, and the merged `p̄` is the
//! count-weighted mean — exact, since `p` depends only on the samples. The
//! Gaussians stay over `q`: the model consumers see is unchanged. A demonstration
//! that passes a place late (or early) thus keeps to its own states rather than
//! joining another goal's that lie near in `q` (docs/learner.md).

use serde::{Deserialize, Serialize};

use crate::error::LearnError;

/// What the arm was doing when a state was opened; samples are only ever
/// assigned to states of their own kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StateKind {
    /// At rest before the demonstration's first motion.
    Start,
    /// Moving.
    Motion,
    /// At rest after some motion: a pause, or the goal.
    Rest,
}

impl StateKind {
    /// The name used in files and logs.
    pub fn name(self) -> &'static str {
        match self {
            StateKind::Start => "start",
            StateKind::Motion => "motion",
            StateKind::Rest => "rest",
        }
    }
}

/// `⟨λ_rest, enter_speed, leave_speed, τ⟩`, checked once.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestParams {
    /// `λ_rest`: distance threshold among rest states (units of the samples).
    pub lambda: f64,
    /// Below this filtered speed the arm comes to rest (units per second).
    pub enter_speed: f64,
    /// Above this filtered speed the arm leaves rest; `> enter_speed`.
    pub leave_speed: f64,
    /// `τ`, seconds: time constant of the speed filter.
    pub time_constant: f64,
    /// Merge two states of one kind whose means come within the kind's threshold
    /// and that no transition joins (see the module documentation). Absent from a
    /// file: `false`.
    #[serde(default, skip_serializing_if = "is_false")]
    pub merge: bool,
    /// `β`, units of the samples per second: the weight of the time since the
    /// motion began in the assignment of motion samples (see the module
    /// documentation); `0` (the default, and absent from a file) turns it off.
    /// Finite and not negative.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub progress_beta: f64,
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl RestParams {
    /// Checks that every value is finite and positive and `enter < leave`.
    pub fn new(
        lambda: f64,
        enter_speed: f64,
        leave_speed: f64,
        time_constant: f64,
    ) -> Result<Self, LearnError> {
        let params = Self {
            lambda,
            enter_speed,
            leave_speed,
            time_constant,
            merge: false,
            progress_beta: 0.0,
        };
        params.check()?;
        Ok(params)
    }

    /// With or without merging ([`RestParams::merge`]).
    pub fn with_merge(mut self, merge: bool) -> Self {
        self.merge = merge;
        self
    }

    /// With progress-aware assignment of weight `beta` ([`RestParams::progress_beta`];
    /// `0`: off). Checked: finite and not negative.
    pub fn with_progress(mut self, beta: f64) -> Result<Self, LearnError> {
        self.progress_beta = beta;
        self.check()?;
        Ok(self)
    }

    /// Whether progress-aware assignment is on (`β > 0`).
    pub fn progress(&self) -> bool {
        self.progress_beta > 0.0
    }

    /// The checks of [`RestParams::new`] and [`RestParams::with_progress`], for
    /// values read from a file.
    pub fn check(&self) -> Result<(), LearnError> {
        for (name, value) in [
            ("rest.lambda", self.lambda),
            ("rest.enter_speed", self.enter_speed),
            ("rest.leave_speed", self.leave_speed),
            ("rest.time_constant", self.time_constant),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(LearnError::BadParameter { name, value });
            }
        }
        if self.enter_speed >= self.leave_speed {
            return Err(LearnError::BadParameter {
                name: "rest.enter_speed (must be below rest.leave_speed)",
                value: self.enter_speed,
            });
        }
        if !(self.progress_beta.is_finite() && self.progress_beta >= 0.0) {
            return Err(LearnError::NegativeParameter {
                name: "rest.progress_beta",
                value: self.progress_beta,
            });
        }
        Ok(())
    }
}

/// Labels the samples of one demonstration with a [`StateKind`].
#[derive(Debug, Clone)]
pub struct RestDetector {
    params: RestParams,
    /// `β = 1 − e^{−dt/τ}`.
    beta: f64,
    dt: f64,
    previous: Vec<f64>,
    has_previous: bool,
    /// `v̂`.
    speed: f64,
    at_rest: bool,
    moved: bool,
}

impl RestDetector {
    /// A detector for samples taken every `dt` seconds (`dt > 0`, checked by the
    /// learner). Call [`RestDetector::begin`] before each demonstration.
    pub fn new(params: RestParams, dt: f64, dimension: usize) -> Self {
        Self {
            params,
            beta: 1.0 - (-dt / params.time_constant).exp(),
            dt,
            previous: vec![0.0; dimension],
            has_previous: false,
            speed: 0.0,
            at_rest: true,
            moved: false,
        }
    }

    /// The parameters.
    pub fn params(&self) -> RestParams {
        self.params
    }

    /// A new demonstration starts at rest, with no motion yet.
    pub fn begin(&mut self) {
        self.has_previous = false;
        self.speed = 0.0;
        self.at_rest = true;
        self.moved = false;
    }

    /// The filtered speed `v̂` after the last sample.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// The kind of sample `x` (of the detector's dimension, finite: checked by the
    /// learner), given the samples before it in this demonstration.
    pub fn label(&mut self, x: &[f64]) -> StateKind {
        if self.has_previous {
            let step: f64 = x
                .iter()
                .zip(&self.previous)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            self.speed += self.beta * (step / self.dt - self.speed);
        }
        self.previous.copy_from_slice(x);
        self.has_previous = true;
        if self.at_rest && self.speed > self.params.leave_speed {
            self.at_rest = false;
            self.moved = true;
        } else if !self.at_rest && self.speed < self.params.enter_speed {
            self.at_rest = true;
        }
        match (self.at_rest, self.moved) {
            (false, _) => StateKind::Motion,
            (true, false) => StateKind::Start,
            (true, true) => StateKind::Rest,
        }
    }
}
