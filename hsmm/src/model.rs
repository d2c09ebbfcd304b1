//! The learned model `θ*` of Algorithm 1 and its validation.
//!
//! A [`Model`] is what consumers (sampling, LQR, the remote node) need:
//! `{π_i, μ_i, Σ_i, a_ij, Π_i, μ^D_i, σ²^D_i}` plus the period `dt` and the
//! `λ`, `γ` it was learned with. A model written by the learner also carries
//! [`LearningStatistics`], the raw counts from which the probabilities are derived,
//! so that learning can resume from it; a model that came over the wire has none.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::rest::{NoiseFloor, RestParams, StateKind};

/// Tolerance for "sums to one" and for symmetry of covariances.
pub const PROBABILITY_TOLERANCE: f64 = 1e-6;

/// Largest state count a model may have. A sanity bound against absurd inputs,
/// far above any demonstrated skill (the paper's hot-stab model has 14 states).
pub const MAX_STATES: usize = 4096;

/// Largest dimension a model may have.
pub const MAX_DIMENSION: usize = 256;

/// The raw counts behind a learned model (section 1 of the algorithm notes).
///
/// Everything here is a count or a running sum: `n_i`, `s_i`, `c_ij`, `M2_i`.
/// Together with [`Model::duration_counts`] and [`Model::duration_means`] they are
/// the complete state of the online learner.
#[derive(Debug, Clone, PartialEq)]
pub struct LearningStatistics {
    /// `n_i`: samples assigned to state `i`.
    pub state_counts: Vec<u64>,
    /// `s_i`: demonstrations that started in state `i`.
    pub start_counts: Vec<u64>,
    /// `c_ij`: transitions from `i` to `j ≠ i`, K×K (diagonal always zero).
    pub transition_counts: Vec<Vec<u64>>,
    /// `M2_i`: Welford's sum of squared duration deviations, in steps².
    pub duration_m2: Vec<f64>,
    /// `e_i`: demonstrations that ended in state `i`.
    pub end_counts: Vec<u64>,
    /// Present when the model was learned with the rest-aware extension
    /// ([`crate::rest`]): its parameters and each state's kind.
    pub rest: Option<RestStatistics>,
}

/// What the rest-aware learner needs beyond the counts to resume.
#[derive(Debug, Clone, PartialEq)]
pub struct RestStatistics {
    /// The extension's parameters.
    pub params: RestParams,
    /// The kind of each state.
    pub kinds: Vec<StateKind>,
    /// `p̄_i`, each state's mean progress (seconds since its samples' motion
    /// began; [`RestParams::progress_beta`]): present exactly when `β > 0`.
    pub progress_means: Option<Vec<f64>>,
    /// The noise floor measured so far (the speed over a window,
    /// [`RestParams::window`] `> 0`): present exactly then.
    pub noise: Option<NoiseFloor>,
}

/// A hidden semi-Markov model with Gaussian observations and Gaussian durations.
///
/// Sizes: `K` states ([`Model::state_count`]) of dimension `D` ([`Model::dimension`]).
/// Durations are in steps of `dt`. Use [`Model::validate`] before trusting a model
/// built by hand; the learner and the JSON reader only produce valid ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "crate::file::ModelFile", into = "crate::file::ModelFile")]
pub struct Model {
    /// Identity of the learning history (opaque; may be empty).
    pub model_id: String,
    /// Grows whenever a parameter changes.
    pub revision: u64,
    /// Names of the `D` dimensions, e.g. joint names.
    pub dimension_names: Vec<String>,
    /// Sampling period of the learner, seconds.
    pub dt: f64,
    /// `λ`: DP-means distance threshold.
    pub lambda: f64,
    /// `γ`: covariance regulariser.
    pub gamma: f64,
    /// `π_i = n_i / Σ_k n_k`.
    pub priors: Vec<f64>,
    /// `Π_i = s_i / Σ_k s_k`.
    pub initial: Vec<f64>,
    /// `μ_i ∈ R^D`.
    pub means: Vec<DVector<f64>>,
    /// `Σ_i`, D×D symmetric positive definite.
    pub covariances: Vec<DMatrix<f64>>,
    /// `a_ij`, K×K; each row is stochastic, or all zero for a terminal state.
    pub transitions: DMatrix<f64>,
    /// `τ_i = e_i / (e_i + Σ_j c_ij)`: the probability that a stay of `i` ends the
    /// task rather than moving on (1 for a terminal state). An extension of the
    /// paper's model: without it, an end state that a demonstration ever left, if
    /// only by noise at a cluster boundary, would never let a generated motion stop.
    pub end_probabilities: Vec<f64>,
    /// `m_i`: completed runs of state `i`.
    pub duration_counts: Vec<u64>,
    /// `μ^D_i`, steps.
    pub duration_means: Vec<f64>,
    /// `σ²^D_i` (sample variance; 0 with fewer than two runs), steps².
    pub duration_variances: Vec<f64>,
    /// Names the operator gave its goals: empty, or one per state — `""` for an
    /// unnamed state; only end states are named (`A`, `B`, …: 1–32 of
    /// `A–Z a–z 0–9 _ . -`). Not learned: the operator node keeps them.
    pub goal_names: Vec<String>,
    /// Raw counts; present when the model came from the learner.
    pub statistics: Option<LearningStatistics>,
}

/// Whether `name` may name a goal: 1–32 characters of `A–Z a–z 0–9 _ . -`.
pub fn valid_goal_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 32
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'.' | b'-'))
}

impl Model {
    /// `K`, the number of states.
    pub fn state_count(&self) -> usize {
        self.priors.len()
    }

    /// `D`, the dimension of an observation.
    pub fn dimension(&self) -> usize {
        self.dimension_names.len()
    }

    /// A state with no outgoing transition (an all-zero row of `a`).
    pub fn is_terminal(&self, state: usize) -> bool {
        self.transitions.row(state).iter().all(|&a| a == 0.0)
    }

    /// Indices of the terminal states (no outgoing transition).
    pub fn terminal_states(&self) -> Vec<usize> {
        (0..self.state_count())
            .filter(|&i| self.is_terminal(i))
            .collect()
    }

    /// Indices of the states in which the task can end (`τ_i > 0`): the terminal
    /// states and every state some demonstration ended in. These are the goals.
    pub fn end_states(&self) -> Vec<usize> {
        (0..self.state_count())
            .filter(|&i| self.end_probabilities[i] > 0.0)
            .collect()
    }

    /// Checks everything a consumer could choke on; the first problem found is
    /// returned, naming the field and the state.
    pub fn validate(&self) -> Result<(), ModelError> {
        let k = self.state_count();
        let d = self.dimension();
        check_scalar("dt", self.dt)?;
        check_scalar("lambda", self.lambda)?;
        check_scalar("gamma", self.gamma)?;
        if k == 0 {
            return Err(ModelError::Empty);
        }
        if k > MAX_STATES {
            return Err(ModelError::TooLarge {
                field: "priors",
                len: k,
                max: MAX_STATES,
            });
        }
        if d == 0 {
            return Err(ModelError::NoDimensions);
        }
        if d > MAX_DIMENSION {
            return Err(ModelError::TooLarge {
                field: "dimension_names",
                len: d,
                max: MAX_DIMENSION,
            });
        }
        for (i, name) in self.dimension_names.iter().enumerate() {
            if name.is_empty() {
                return Err(ModelError::BadDimensionName { index: i });
            }
            if self.dimension_names[..i].contains(name) {
                return Err(ModelError::DuplicateDimensionName { name: name.clone() });
            }
        }
        check_len("initial", self.initial.len(), k)?;
        check_len("means", self.means.len(), k)?;
        check_len("covariances", self.covariances.len(), k)?;
        check_len("duration_counts", self.duration_counts.len(), k)?;
        check_len("duration_means", self.duration_means.len(), k)?;
        check_len("duration_variances", self.duration_variances.len(), k)?;
        check_len("end_probabilities", self.end_probabilities.len(), k)?;
        if !self.goal_names.is_empty() {
            check_len("goal_names", self.goal_names.len(), k)?;
            for (i, name) in self.goal_names.iter().enumerate() {
                if name.is_empty() {
                    continue;
                }
                if !valid_goal_name(name) {
                    return Err(ModelError::BadGoalName {
                        state: i,
                        reason: "use 1-32 characters of A-Z a-z 0-9 _ . -".into(),
                    });
                }
                if !(self.end_probabilities[i] > 0.0 || self.is_terminal_row(i)) {
                    return Err(ModelError::BadGoalName {
                        state: i,
                        reason: "only end states can be named".into(),
                    });
                }
            }
        }
        if self.transitions.nrows() != k || self.transitions.ncols() != k {
            return Err(ModelError::Shape {
                field: "transitions",
                state: None,
                expected: format!("{k}x{k}"),
                found: format!("{}x{}", self.transitions.nrows(), self.transitions.ncols()),
            });
        }
        check_distribution("priors", &self.priors)?;
        check_distribution("initial", &self.initial)?;
        for i in 0..k {
            let mean = &self.means[i];
            if mean.len() != d {
                return Err(ModelError::Shape {
                    field: "means",
                    state: Some(i),
                    expected: format!("{d}"),
                    found: format!("{}", mean.len()),
                });
            }
            if let Some(x) = mean.iter().find(|x| !x.is_finite()) {
                return Err(ModelError::NotFinite {
                    field: "means",
                    state: Some(i),
                    value: *x,
                });
            }
            check_covariance(i, &self.covariances[i], d)?;
            check_transition_row(i, &self.transitions)?;
            check_end_probability(i, self.end_probabilities[i], self.is_terminal(i))?;
            let (mean_d, var_d) = (self.duration_means[i], self.duration_variances[i]);
            for (field, value) in [("duration_means", mean_d), ("duration_variances", var_d)] {
                if !value.is_finite() {
                    return Err(ModelError::NotFinite {
                        field,
                        state: Some(i),
                        value,
                    });
                }
                if value < 0.0 {
                    return Err(ModelError::Negative {
                        field,
                        state: i,
                        value,
                    });
                }
            }
        }
        if let Some(stats) = &self.statistics {
            self.check_statistics(stats)?;
        }
        Ok(())
    }

    /// The counts must have the model's sizes and agree with its probabilities.
    fn check_statistics(&self, s: &LearningStatistics) -> Result<(), ModelError> {
        let k = self.state_count();
        check_len("state_counts", s.state_counts.len(), k)?;
        check_len("start_counts", s.start_counts.len(), k)?;
        check_len("transition_counts", s.transition_counts.len(), k)?;
        check_len("duration_m2", s.duration_m2.len(), k)?;
        check_len("end_counts", s.end_counts.len(), k)?;
        if let Some(rest) = &s.rest {
            check_len("state_kinds", rest.kinds.len(), k)?;
            match rest.params.check() {
                Err(crate::LearnError::BadParameter { name, value }) => {
                    return Err(ModelError::NotPositive { field: name, value })
                }
                Err(crate::LearnError::NegativeParameter { name, value }) => {
                    return Err(ModelError::NegativeWeight { field: name, value })
                }
                _ => {}
            }
            match (&rest.noise, rest.params.window > 0.0) {
                (None, false) => {}
                (None, true) => {
                    return Err(ModelError::Requires {
                        field: "rest_noise",
                        reason:
                            "missing, but rest.window > 0 needs the measured noise floor to resume",
                    })
                }
                (Some(_), false) => {
                    return Err(ModelError::Requires {
                        field: "rest_noise",
                        reason: "given, but rest.window is 0 (no speed over a window)",
                    })
                }
                (Some(n), true) => {
                    if let Err(crate::LearnError::NegativeParameter { name, value }) = n.check() {
                        return Err(ModelError::NegativeWeight { field: name, value });
                    }
                }
            }
            match (&rest.progress_means, rest.params.progress()) {
                (None, false) => {}
                (None, true) => {
                    return Err(ModelError::Requires {
                        field: "progress_means",
                        reason: "missing, but rest.progress_beta > 0 needs each state's mean progress to resume",
                    })
                }
                (Some(_), false) => {
                    return Err(ModelError::Requires {
                        field: "progress_means",
                        reason: "given, but rest.progress_beta is 0 (progress-aware assignment off)",
                    })
                }
                (Some(p), true) => {
                    check_len("progress_means", p.len(), k)?;
                    for (i, &value) in p.iter().enumerate() {
                        if !value.is_finite() {
                            return Err(ModelError::NotFinite {
                                field: "progress_means",
                                state: Some(i),
                                value,
                            });
                        }
                        if value < 0.0 {
                            return Err(ModelError::Negative {
                                field: "progress_means",
                                state: i,
                                value,
                            });
                        }
                    }
                }
            }
        }
        let inconsistent = |field: &'static str, state: Option<usize>| {
            Err(ModelError::Inconsistent { field, state })
        };
        let n_total: u64 = s.state_counts.iter().sum();
        let s_total: u64 = s.start_counts.iter().sum();
        for i in 0..k {
            if s.state_counts[i] == 0 {
                return inconsistent("state_counts", Some(i));
            }
            if !close(self.priors[i], s.state_counts[i] as f64 / n_total as f64) {
                return inconsistent("priors", Some(i));
            }
            if s_total == 0 || !close(self.initial[i], s.start_counts[i] as f64 / s_total as f64) {
                return inconsistent("initial", Some(i));
            }
            let row = &s.transition_counts[i];
            check_len("transition_counts", row.len(), k)?;
            if row[i] != 0 {
                return inconsistent("transition_counts", Some(i));
            }
            let row_total: u64 = row.iter().sum();
            for (j, &c) in row.iter().enumerate() {
                let a = if row_total == 0 {
                    0.0
                } else {
                    c as f64 / row_total as f64
                };
                if !close(self.transitions[(i, j)], a) {
                    return inconsistent("transitions", Some(i));
                }
            }
            let ends = s.end_counts[i];
            let tau = if row_total == 0 {
                1.0
            } else {
                ends as f64 / (ends + row_total) as f64
            };
            if !close(self.end_probabilities[i], tau) {
                return inconsistent("end_probabilities", Some(i));
            }
            let m2 = s.duration_m2[i];
            if !m2.is_finite() || m2 < 0.0 {
                return inconsistent("duration_m2", Some(i));
            }
            let m = self.duration_counts[i];
            let var = if m >= 2 { m2 / (m - 1) as f64 } else { 0.0 };
            if !close_rel(self.duration_variances[i], var) {
                return inconsistent("duration_variances", Some(i));
            }
        }
        Ok(())
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= PROBABILITY_TOLERANCE
}

fn close_rel(a: f64, b: f64) -> bool {
    (a - b).abs() <= PROBABILITY_TOLERANCE * (1.0 + a.abs().max(b.abs()))
}

fn check_scalar(field: &'static str, value: f64) -> Result<(), ModelError> {
    if !value.is_finite() {
        return Err(ModelError::NotFinite {
            field,
            state: None,
            value,
        });
    }
    if value <= 0.0 {
        return Err(ModelError::NotPositive { field, value });
    }
    Ok(())
}

fn check_len(field: &'static str, len: usize, expected: usize) -> Result<(), ModelError> {
    if len != expected {
        return Err(ModelError::Shape {
            field,
            state: None,
            expected: expected.to_string(),
            found: len.to_string(),
        });
    }
    Ok(())
}

fn check_distribution(field: &'static str, p: &[f64]) -> Result<(), ModelError> {
    for (i, &x) in p.iter().enumerate() {
        if !x.is_finite() {
            return Err(ModelError::NotFinite {
                field,
                state: Some(i),
                value: x,
            });
        }
        if !(0.0..=1.0 + PROBABILITY_TOLERANCE).contains(&x) {
            return Err(ModelError::NotProbability {
                field,
                state: i,
                value: x,
            });
        }
    }
    let sum: f64 = p.iter().sum();
    if !close(sum, 1.0) {
        return Err(ModelError::NotNormalized { field, sum });
    }
    Ok(())
}

fn check_covariance(i: usize, s: &DMatrix<f64>, d: usize) -> Result<(), ModelError> {
    if s.nrows() != d || s.ncols() != d {
        return Err(ModelError::Shape {
            field: "covariances",
            state: Some(i),
            expected: format!("{d}x{d}"),
            found: format!("{}x{}", s.nrows(), s.ncols()),
        });
    }
    if let Some(x) = s.iter().find(|x| !x.is_finite()) {
        return Err(ModelError::NotFinite {
            field: "covariances",
            state: Some(i),
            value: *x,
        });
    }
    let scale = s.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    for r in 0..d {
        for c in 0..r {
            if (s[(r, c)] - s[(c, r)]).abs() > PROBABILITY_TOLERANCE * scale.max(1e-300) {
                return Err(ModelError::NotSymmetric { state: i });
            }
        }
    }
    if s.clone().cholesky().is_none() {
        return Err(ModelError::NotPositiveDefinite { state: i });
    }
    Ok(())
}

fn check_end_probability(i: usize, tau: f64, terminal: bool) -> Result<(), ModelError> {
    if !tau.is_finite() {
        return Err(ModelError::NotFinite {
            field: "end_probabilities",
            state: Some(i),
            value: tau,
        });
    }
    if !(0.0..=1.0).contains(&tau) {
        return Err(ModelError::NotProbability {
            field: "end_probabilities",
            state: i,
            value: tau,
        });
    }
    if terminal && tau != 1.0 {
        return Err(ModelError::TerminalMustEnd {
            state: i,
            value: tau,
        });
    }
    Ok(())
}

fn check_transition_row(i: usize, a: &DMatrix<f64>) -> Result<(), ModelError> {
    let row = a.row(i);
    for (j, &x) in row.iter().enumerate() {
        if !x.is_finite() {
            return Err(ModelError::NotFinite {
                field: "transitions",
                state: Some(i),
                value: x,
            });
        }
        if !(0.0..=1.0 + PROBABILITY_TOLERANCE).contains(&x) {
            return Err(ModelError::NotProbability {
                field: "transitions",
                state: i,
                value: x,
            });
        }
        if j == i && x != 0.0 {
            return Err(ModelError::SelfTransition { state: i });
        }
    }
    let sum: f64 = row.iter().sum();
    if sum != 0.0 && !close(sum, 1.0) {
        return Err(ModelError::BadTransitionRow { state: i, sum });
    }
    Ok(())
}

impl Model {
    /// Whether row `i` of the transitions is all zero (a terminal state), for
    /// validation before the end probabilities are known to be consistent.
    fn is_terminal_row(&self, i: usize) -> bool {
        i < self.transitions.nrows() && self.transitions.row(i).iter().all(|&a| a == 0.0)
    }

    /// The end states named `name` ([`Model::goal_names`]), lowest first.
    pub fn goal_states_named(&self, name: &str) -> Vec<usize> {
        self.goal_names
            .iter()
            .enumerate()
            .filter(|(_, n)| n.as_str() == name && !name.is_empty())
            .map(|(i, _)| i)
            .collect()
    }

    /// The name of state `i`, if it has one.
    pub fn goal_name(&self, i: usize) -> Option<&str> {
        self.goal_names
            .get(i)
            .map(String::as_str)
            .filter(|n| !n.is_empty())
    }
}
