//! Work limits: what a consumer of a model (the remote node) is willing to pay
//! for it, checked before anything is allocated or computed.
//!
//! [`Model::validate`] says a model is *well formed*; a well-formed model can still
//! be ruinous to use: `dt = 1e-9` makes the duration tables `d_max = μ^D + 4σ^D`
//! steps long and a 60 s plan 6·10¹⁰ steps; duration means of `1e300` make every
//! table as long as the cap allows. [`Model::validate_within`] refuses such a
//! model with the limit named, so that every cost of notes §2 (the duration pmf
//! `K × d_max`, the forward variable `O(K·d_max + K²)` a step) is bounded before
//! it is paid.

use crate::error::ModelError;
use crate::model::Model;

/// What a model may cost its consumer. Every field has a documented default
/// ([`Limits::default`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Smallest `dt`, seconds (default 1e-3: 1 kHz, ten times the learner's
    /// default rate).
    pub min_dt: f64,
    /// Longest stay modelled, `d_max·dt`, seconds: every state's
    /// `(μ^D_i + 4σ^D_i)·dt` must be at most this (default 60 s).
    pub max_stay: f64,
    /// Most states `K` (default 512).
    pub max_states: usize,
    /// Most cells of a duration table, `K·d_max` (default 1 000 000: 8 MB per
    /// table of `f64`).
    pub max_duration_cells: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            min_dt: 1e-3,
            max_stay: 60.0,
            max_states: 512,
            max_duration_cells: 1_000_000,
        }
    }
}

impl Limits {
    /// The limits themselves make sense: every one finite and positive.
    pub fn check(&self) -> Result<(), String> {
        if !(self.min_dt.is_finite() && self.min_dt > 0.0) {
            return Err(format!("min_dt = {}: a finite number > 0", self.min_dt));
        }
        if !(self.max_stay.is_finite() && self.max_stay > 0.0) {
            return Err(format!("max_stay = {}: a finite number > 0", self.max_stay));
        }
        if self.max_states == 0 {
            return Err("max_states = 0: allow at least one state".into());
        }
        if self.max_duration_cells == 0 {
            return Err("max_duration_cells = 0: allow at least one cell".into());
        }
        Ok(())
    }

    /// The `d_max` cap, in steps, for a model with period `dt` and `k` states:
    /// `min(ceil(max_stay/dt), max_duration_cells / k)`, at least 1. A consumer
    /// that tabulates durations with it never exceeds the limits, whatever the
    /// model.
    pub fn d_max_cap(&self, dt: f64, k: usize) -> usize {
        let by_stay = (self.max_stay / dt).ceil();
        let by_stay = if by_stay.is_finite() && by_stay < usize::MAX as f64 {
            by_stay as usize
        } else {
            usize::MAX
        };
        by_stay.min(self.max_duration_cells / k.max(1)).max(1)
    }
}

/// The longest stay of state `i` a duration table holds, in steps:
/// `ceil(μ^D_i + 4·max(σ²^D_i, min_variance)^{1/2})` (as [`crate::DurationModel`]).
pub fn stay_steps(model: &Model, i: usize, min_variance: f64) -> f64 {
    let sigma = model.duration_variances[i].max(min_variance).sqrt();
    (model.duration_means[i] + 4.0 * sigma).ceil()
}

impl Model {
    /// [`Model::validate`], then the [`Limits`]: `dt ≥ min_dt`, `K ≤ max_states`,
    /// every state's longest stay `≤ max_stay` seconds, `K·d_max ≤
    /// max_duration_cells`. `min_variance` is the duration variance floor the
    /// consumer will tabulate with (steps²). The error names the limit.
    pub fn validate_within(&self, limits: &Limits, min_variance: f64) -> Result<(), ModelError> {
        let k = self.state_count();
        // Size first: validate() would otherwise do O(K²) work on a huge model.
        if k > limits.max_states {
            return Err(ModelError::OutsideLimit {
                limit: "max_states",
                detail: format!("{k} states, more than {}", limits.max_states),
            });
        }
        self.validate()?;
        self.check_limits(limits, min_variance)
    }

    /// The [`Limits`] alone, for a model already validated ([`Model::validate`]):
    /// [`Model::validate_within`] without validating again.
    pub fn check_limits(&self, limits: &Limits, min_variance: f64) -> Result<(), ModelError> {
        let k = self.state_count();
        if k > limits.max_states {
            return Err(ModelError::OutsideLimit {
                limit: "max_states",
                detail: format!("{k} states, more than {}", limits.max_states),
            });
        }
        if self.dt < limits.min_dt {
            return Err(ModelError::OutsideLimit {
                limit: "min_dt",
                detail: format!("dt = {:e} s, less than {:e} s", self.dt, limits.min_dt),
            });
        }
        let mut d_max: f64 = 1.0;
        for i in 0..k {
            let steps = stay_steps(self, i, min_variance);
            let seconds = steps * self.dt;
            // NaN (an infinite mean times dt) is outside too.
            if seconds.is_nan() || seconds > limits.max_stay {
                return Err(ModelError::OutsideLimit {
                    limit: "max_stay",
                    detail: format!(
                        "state {i} stays up to {seconds:e} s (mean {:e} steps of {} s), more than {} s",
                        self.duration_means[i], self.dt, limits.max_stay
                    ),
                });
            }
            d_max = d_max.max(steps);
        }
        let cells = d_max * k as f64;
        if cells > limits.max_duration_cells as f64 {
            return Err(ModelError::OutsideLimit {
                limit: "max_duration_cells",
                detail: format!(
                    "{k} states × d_max {d_max} steps = {cells} cells, more than {}",
                    limits.max_duration_cells
                ),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cap_never_exceeds_the_cells() {
        let l = Limits::default();
        assert_eq!(l.d_max_cap(0.01, 10), 6000);
        assert_eq!(l.d_max_cap(1e-9, 10), 100_000);
        assert_eq!(l.d_max_cap(1e-300, 512), 1_000_000 / 512);
        assert_eq!(l.d_max_cap(0.01, 0), 6000);
        assert!(l.check().is_ok());
        assert!(Limits { min_dt: 0.0, ..l }.check().is_err());
    }
}
