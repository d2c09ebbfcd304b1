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
//! **The speed, without a window** ([`RestParams::window`] `= 0`, the form of
//! models learned before it existed): `‖ξ_t − ξ_{t−1}‖ / dt`, low-pass filtered
//! with time constant `τ`: `v̂_t = v̂_{t−1} + β (‖ξ_t − ξ_{t−1}‖/dt − v̂_{t−1})`,
//! `β = 1 − e^{−dt/τ}`. Memory: the previous sample and one number. One
//! difference of noisy samples is noise divided by `dt`: white joint noise of
//! σ = 0.2 mrad at 50 Hz already lifts `v̂` at rest to `enter_speed` = 0.03 rad/s
//! (issue 19), and no rest is found any more.
//!
//! **The speed over a window** ([`RestParams::window`] `> 0` seconds, `W` samples,
//! [`SpeedEstimator`]): the norm of the least-squares slope of a straight line
//! fitted to the last `W` samples, per dimension
//! `b_d = Σ_k (k − k̄) ξ_{k,d} / (S·dt)`, `S = Σ_k (k − k̄)² = W(W²−1)/12`. White
//! noise of variance `σ_d²` gives the slope a variance `σ_d²/(S·dt²)` — `S` grows as
//! `W³`, where one difference has `2σ²/dt²` — and noise bounded by `ε` moves it by
//! at most `ε·G/dt`, `G = Σ_k |k − k̄| / S` (the bound the property tests use). The
//! **noise floor** is estimated online from the third differences
//! `Δ³ξ_t = ξ_t − 3ξ_{t−1} + 3ξ_{t−2} − ξ_{t−3}`: for white noise
//! `E‖Δ³ξ‖² = 20·Σ_d σ_d²`, while a smooth motion contributes only its jerk times
//! `dt³` (under 0.04 mrad at 50 Hz for the project's reaches), so every sample,
//! moving or not, counts. `σ̂² = Σ‖Δ³ξ‖² / (20·n)` over all samples learned so far
//! (two numbers, [`NoiseFloor`], saved in the model file and carried across
//! demonstrations), and the noise's own speed is `v_n = √(σ̂²/(S·dt²))` (RMS of the
//! slope of pure noise). Both thresholds are then raised together by
//! `s = max(1, k·v_n / enter_speed)` (`k` = [`RestParams::noise_multiple`]): at rest
//! the slope of pure noise stays far below `k·v_n` (for `k = 3` and 7 joints
//! `P(‖b‖ > 3 v_n) = P(χ²₇ > 63) < 10⁻¹⁰`), while measured noise below
//! `enter_speed/k` changes nothing. Until `W` samples of a demonstration are in,
//! the speed counts as 0 (a demonstration starts at rest). Memory: `W` samples
//! and three numbers.
//!
//! Either way, the arm leaves rest when the speed exceeds `leave_speed` and comes
//! to rest when it falls below `enter_speed` (hysteresis, so a speed hovering at a
//! threshold does not flicker).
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
//!
//! **Loops** ([`RestParams::distinct_visits`], off unless chosen): a task that
//! comes back to where it rested before — a valve turned once around ends where
//! the turn began — would put its pause and its end in one rest state, so the
//! model has a cycle, no terminal state, and generation to "the end" stops at
//! once; and the loop's motion, passing where the approach passed, joins the
//! approach's motion states and closes a cycle there too. With distinct visits
//! a sample is never assigned to a state that its own demonstration visited and
//! left (a stay continues as usual), and two states are never merged when the
//! transitions lead from one to the other (a merge would close the same cycle).
//! Also, as for progress in a motion, a rest sample's progress `p` is its
//! **stage**, the number of motions its demonstration has completed, and it joins
//! only rest states of its own stage (a rest state's `p̄` is its stage; needs
//! progress-aware assignment, `β > 0`): the pause before the turn (stage 1) and
//! the end after it (stage 2) lie at one pose but are different steps of the task,
//! whichever demonstration comes first. So the loop's motion and its end get
//! states of their own, after the pause: the task graph stays acyclic (a path
//! that crosses itself, likewise). Memory: one flag per
//! state for the demonstration under way (not saved: learning resumes between
//! demonstrations).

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
    /// Seconds: the speed is the least-squares slope over this window, with
    /// thresholds raised by the measured noise (see the module documentation);
    /// `0` (absent from a file: the models of before) keeps the low-pass
    /// filtered one-step speed of time constant [`RestParams::time_constant`].
    /// Finite, not negative; a window covers at least 4 samples.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub window: f64,
    /// `k`: with a window, both speed thresholds are raised by
    /// `max(1, k·v_n/enter_speed)`, `v_n` the speed of the measured noise; `0`
    /// (absent from a file): never raised. Finite, not negative.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub noise_multiple: f64,
    /// A sample never joins a state that its demonstration left earlier, and
    /// two states of which one can reach the other are never merged (see the module documentation, "Loops"). Absent from a file: `false`.
    #[serde(default, skip_serializing_if = "is_false")]
    pub distinct_visits: bool,
}

/// The window the operator node and `hsmm learn --rest-window` default to, s.
pub const DEFAULT_WINDOW: f64 = 0.3;
/// The noise multiple `k` they default to.
pub const DEFAULT_NOISE_MULTIPLE: f64 = 3.0;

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
            window: 0.0,
            noise_multiple: 0.0,
            distinct_visits: false,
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

    /// With the speed over a window of `window` seconds and thresholds raised at
    /// `noise_multiple` times the measured noise's speed ([`RestParams::window`],
    /// [`RestParams::noise_multiple`]; `0, 0`: the filtered one-step speed).
    /// Checked: finite and not negative.
    pub fn with_window(mut self, window: f64, noise_multiple: f64) -> Result<Self, LearnError> {
        self.window = window;
        self.noise_multiple = noise_multiple;
        self.check()?;
        Ok(self)
    }

    /// With or without distinct visits ([`RestParams::distinct_visits`]);
    /// checked: it needs progress-aware assignment (`β > 0`).
    pub fn with_distinct_visits(mut self, distinct: bool) -> Result<Self, LearnError> {
        self.distinct_visits = distinct;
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
        if self.distinct_visits && !self.progress() {
            return Err(LearnError::BadParameter {
                name: "rest.progress_beta (rest.distinct_visits needs progress-aware assignment)",
                value: self.progress_beta,
            });
        }
        for (name, value) in [
            ("rest.progress_beta", self.progress_beta),
            ("rest.window", self.window),
            ("rest.noise_multiple", self.noise_multiple),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(LearnError::NegativeParameter { name, value });
            }
        }
        Ok(())
    }
}

/// `Σ‖Δ³ξ‖²` and the number of third differences in it: the running noise
/// estimate `σ̂² = sum_squares / (20·count)` (summed over the dimensions) of
/// the speed over a window (see the module documentation). Saved in the model
/// file, so that learning resumes with the noise it had measured.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseFloor {
    /// `Σ‖Δ³ξ_t‖²` over every third difference seen (units of the samples²).
    pub sum_squares: f64,
    /// How many third differences that is.
    pub count: u64,
}

impl NoiseFloor {
    /// `σ̂² = Σ_d σ̂_d²`, `0` before the first third difference. White noise of
    /// variance `σ_d²` per dimension has `E‖Δ³ξ‖² = 20·Σ_d σ_d²`
    /// (`1 + 9 + 9 + 1`).
    pub fn variance(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_squares / (20.0 * self.count as f64)
        }
    }

    /// Finite and not negative (for values read from a file).
    pub fn check(&self) -> Result<(), LearnError> {
        if !(self.sum_squares.is_finite() && self.sum_squares >= 0.0) {
            return Err(LearnError::NegativeParameter {
                name: "rest_noise.sum_squares",
                value: self.sum_squares,
            });
        }
        Ok(())
    }
}

/// The speed of a stream of samples as the least-squares slope over the last
/// `W` samples, and the noise floor from their third differences (module
/// documentation). Memory: `W` samples and three numbers, whatever the length
/// of the stream. Deterministic; [`SpeedEstimator::begin`] forgets the window
/// (a new recording) but keeps the noise floor.
#[derive(Debug, Clone)]
pub struct SpeedEstimator {
    window: usize,
    dt: f64,
    dimension: usize,
    /// The last `window` samples, a ring: sample `j` of the ring at
    /// `j·dimension`; `head` is where the next one goes.
    ring: Vec<f64>,
    head: usize,
    filled: usize,
    /// `S = W(W²−1)/12`.
    s: f64,
    noise: NoiseFloor,
}

impl SpeedEstimator {
    /// Fewest samples a window may have: the third difference needs 4.
    pub const MIN_WINDOW: usize = 4;

    /// An estimator over `window` samples (at least [`SpeedEstimator::MIN_WINDOW`],
    /// raised to it otherwise) taken every `dt` seconds.
    pub fn new(window: usize, dt: f64, dimension: usize) -> Self {
        let window = window.max(Self::MIN_WINDOW);
        let w = window as f64;
        Self {
            window,
            dt,
            dimension,
            ring: vec![0.0; window * dimension],
            head: 0,
            filled: 0,
            s: w * (w * w - 1.0) / 12.0,
            noise: NoiseFloor::default(),
        }
    }

    /// The window in samples for `seconds` at period `dt`: `round(seconds/dt)`,
    /// at least [`SpeedEstimator::MIN_WINDOW`].
    pub fn samples_for(seconds: f64, dt: f64) -> usize {
        ((seconds / dt).round() as usize).max(Self::MIN_WINDOW)
    }

    /// `W`.
    pub fn window(&self) -> usize {
        self.window
    }

    /// A new recording: the window is emptied; the noise floor stays.
    pub fn begin(&mut self) {
        self.head = 0;
        self.filled = 0;
    }

    /// The noise floor measured so far.
    pub fn noise(&self) -> NoiseFloor {
        self.noise
    }

    /// Sets the noise floor (resuming from a file).
    pub fn set_noise(&mut self, noise: NoiseFloor) {
        self.noise = noise;
    }

    /// `v_n = √(σ̂²/(S·dt²))`: the RMS speed the slope shows on pure noise of the
    /// measured floor.
    pub fn noise_speed(&self) -> f64 {
        (self.noise.variance() / self.s).sqrt() / self.dt
    }

    /// `G/dt`, `G = Σ_k |k − k̄| / S`: noise bounded by `ε` in every dimension of
    /// `D` moves the speed by at most `√D·ε·G/dt` (for tests and bounds).
    pub fn bound_per_unit(&self) -> f64 {
        let mid = (self.window as f64 - 1.0) / 2.0;
        let g: f64 = (0..self.window)
            .map(|k| (k as f64 - mid).abs())
            .sum::<f64>()
            / self.s;
        g / self.dt
    }

    /// The `j`-th newest sample in the window (`0` = newest).
    fn back(&self, j: usize) -> &[f64] {
        let i = (self.head + self.window - 1 - j) % self.window;
        &self.ring[i * self.dimension..(i + 1) * self.dimension]
    }

    /// Takes sample `x` (of the estimator's dimension, finite); returns the speed
    /// `‖b‖` once the window is full, `None` before.
    pub fn push(&mut self, x: &[f64]) -> Option<f64> {
        let d = self.dimension;
        let i = self.head;
        self.ring[i * d..(i + 1) * d].copy_from_slice(x);
        self.head = (self.head + 1) % self.window;
        self.filled = (self.filled + 1).min(self.window);
        if self.filled >= 4 {
            let (a, b, c, e) = (self.back(0), self.back(1), self.back(2), self.back(3));
            let sq: f64 = (0..d)
                .map(|k| {
                    let t = a[k] - 3.0 * b[k] + 3.0 * c[k] - e[k];
                    t * t
                })
                .sum();
            self.noise.sum_squares += sq;
            self.noise.count += 1;
        }
        if self.filled < self.window {
            return None;
        }
        let mid = (self.window as f64 - 1.0) / 2.0;
        let mut norm2 = 0.0;
        for k in 0..d {
            // Oldest first: position j of the window is the (W−1−j)-th newest.
            let mut slope = 0.0;
            for j in 0..self.window {
                slope += (j as f64 - mid) * self.back(self.window - 1 - j)[k];
            }
            slope /= self.s * self.dt;
            norm2 += slope * slope;
        }
        Some(norm2.sqrt())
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
    /// The speed over a window, when [`RestParams::window`] `> 0`.
    window: Option<SpeedEstimator>,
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
            window: (params.window > 0.0).then(|| {
                SpeedEstimator::new(
                    SpeedEstimator::samples_for(params.window, dt),
                    dt,
                    dimension,
                )
            }),
        }
    }

    /// The noise floor measured so far (with a window; `None` without).
    pub fn noise(&self) -> Option<NoiseFloor> {
        self.window.as_ref().map(|w| w.noise())
    }

    /// Sets the noise floor (resuming; no effect without a window).
    pub fn set_noise(&mut self, noise: NoiseFloor) {
        if let Some(w) = &mut self.window {
            w.set_noise(noise);
        }
    }

    /// `s = max(1, k·v_n/enter_speed)`: the factor both thresholds are raised
    /// by (1 without a window or with `k = 0`).
    pub fn threshold_scale(&self) -> f64 {
        match &self.window {
            Some(w) if self.params.noise_multiple > 0.0 => {
                (self.params.noise_multiple * w.noise_speed() / self.params.enter_speed).max(1.0)
            }
            _ => 1.0,
        }
    }

    /// The speed estimator, with a window.
    pub fn estimator(&self) -> Option<&SpeedEstimator> {
        self.window.as_ref()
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
        if let Some(w) = &mut self.window {
            w.begin();
        }
    }

    /// The speed after the last sample: filtered `v̂`, or over the window.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// The kind of sample `x` (of the detector's dimension, finite: checked by the
    /// learner), given the samples before it in this demonstration.
    pub fn label(&mut self, x: &[f64]) -> StateKind {
        if let Some(w) = &mut self.window {
            self.speed = w.push(x).unwrap_or(0.0);
            let scale = self.threshold_scale();
            return self.decide(
                self.params.enter_speed * scale,
                self.params.leave_speed * scale,
            );
        }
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
        self.decide(self.params.enter_speed, self.params.leave_speed)
    }

    /// The hysteresis on `self.speed` and the kind it gives.
    fn decide(&mut self, enter: f64, leave: f64) -> StateKind {
        if self.at_rest && self.speed > leave {
            self.at_rest = false;
            self.moved = true;
        } else if !self.at_rest && self.speed < enter {
            self.at_rest = true;
        }
        match (self.at_rest, self.moved) {
            (false, _) => StateKind::Motion,
            (true, false) => StateKind::Start,
            (true, true) => StateKind::Rest,
        }
    }
}
