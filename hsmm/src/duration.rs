//! Duration probabilities `p_i(d) = N(d | μ^D_i, max(σ²^D_i, floor))` over
//! `d = 1..d_max`, renormalised over that range (notes §2).

use rand::Rng;

use crate::error::GenerateError;
use crate::model::Model;

/// How a consumer turns the learned duration statistics into probabilities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DurationSettings {
    /// Floor of the duration variance, steps² (a state seen once has variance 0).
    pub min_variance: f64,
    /// Cap of `d_max`, steps.
    pub max_duration: usize,
}

impl Default for DurationSettings {
    fn default() -> Self {
        Self {
            min_variance: 1.0,
            max_duration: 10_000,
        }
    }
}

impl DurationSettings {
    /// `min_variance` finite and positive, `max_duration` at least 1.
    pub fn validate(&self) -> Result<(), GenerateError> {
        if !(self.min_variance.is_finite() && self.min_variance > 0.0) {
            return Err(GenerateError::BadSetting {
                name: "min_duration_variance",
                value: self.min_variance,
            });
        }
        if self.max_duration == 0 {
            return Err(GenerateError::BadSetting {
                name: "max_duration",
                value: 0.0,
            });
        }
        Ok(())
    }
}

/// The duration pmf of every state as a `K × d_max` table.
#[derive(Debug, Clone)]
pub struct DurationModel {
    d_max: usize,
    /// Row `i`: `p_i(1), …, p_i(d_max)`.
    pmf: Vec<f64>,
    /// Row `i`: `S_i(d) = Σ_{d' ≥ d} p_i(d')`, the probability of lasting `d` or more.
    survival: Vec<f64>,
}

impl DurationModel {
    /// Tabulates the pmf. `d_max = max_i ceil(μ^D_i + 4σ^D_i)`, at least 1, capped
    /// by `settings.max_duration`.
    pub fn new(model: &Model, settings: DurationSettings) -> Result<Self, GenerateError> {
        settings.validate()?;
        let k = model.state_count();
        let sigma = |i: usize| {
            model.duration_variances[i]
                .max(settings.min_variance)
                .sqrt()
        };
        let d_max = (0..k)
            .map(|i| (model.duration_means[i] + 4.0 * sigma(i)).ceil() as usize)
            .max()
            .unwrap_or(1)
            .clamp(1, settings.max_duration);
        let mut pmf = vec![0.0; k * d_max];
        let mut survival = vec![0.0; k * d_max];
        for i in 0..k {
            let (mu, var) = (model.duration_means[i], sigma(i).powi(2));
            let row = &mut pmf[i * d_max..(i + 1) * d_max];
            // In log space, relative to the largest term, so that a mean far beyond
            // d_max still leaves a usable (if truncated) distribution.
            let log_p = |d: usize| -(d as f64 - mu).powi(2) / (2.0 * var);
            let top = (1..=d_max).map(log_p).fold(f64::NEG_INFINITY, f64::max);
            for (d, p) in (1..=d_max).zip(row.iter_mut()) {
                *p = (log_p(d) - top).exp();
            }
            let total: f64 = row.iter().sum();
            row.iter_mut().for_each(|p| *p /= total);
            let surv = &mut survival[i * d_max..(i + 1) * d_max];
            let mut tail = 0.0;
            for d in (0..d_max).rev() {
                tail += row[d];
                surv[d] = tail;
            }
        }
        Ok(Self {
            d_max,
            pmf,
            survival,
        })
    }

    /// `d_max`, steps.
    pub fn d_max(&self) -> usize {
        self.d_max
    }

    /// `p_i(1..=d_max)`.
    pub fn pmf(&self, state: usize) -> &[f64] {
        &self.pmf[state * self.d_max..(state + 1) * self.d_max]
    }

    /// `S_i(1..=d_max)`: probability that a stay lasts at least `d` steps.
    pub fn survival(&self, state: usize) -> &[f64] {
        &self.survival[state * self.d_max..(state + 1) * self.d_max]
    }

    /// A duration `d ≥ 1` drawn from `p_i`.
    pub fn sample<R: Rng + ?Sized>(&self, state: usize, rng: &mut R) -> usize {
        sample_index(self.pmf(state), rng) + 1
    }

    /// The remaining duration `r ≥ 1` of a stay that has already lasted `elapsed`
    /// steps: `P(r) ∝ p_i(elapsed + r)`. When the pmf has no mass beyond `elapsed`
    /// (the stay is already longer than any modelled one) the stay ends next step.
    pub fn remaining_pmf(&self, state: usize, elapsed: usize) -> Vec<f64> {
        let p = self.pmf(state);
        let mut out: Vec<f64> = (1..=self.d_max)
            .map(|r| p.get(elapsed + r - 1).copied().unwrap_or(0.0))
            .collect();
        let total: f64 = out.iter().sum();
        if total > 0.0 {
            out.iter_mut().for_each(|x| *x /= total);
        } else {
            out[0] = 1.0;
        }
        out
    }
}

/// An index drawn with probability proportional to `weights` (non-negative, not
/// all zero; the last positive index is returned if rounding leaves a remainder).
pub(crate) fn sample_index<R: Rng + ?Sized>(weights: &[f64], rng: &mut R) -> usize {
    let total: f64 = weights.iter().sum();
    let mut u = rng.random::<f64>() * total;
    let mut last = 0;
    for (i, &w) in weights.iter().enumerate() {
        if w > 0.0 {
            if u < w {
                return i;
            }
            u -= w;
            last = i;
        }
    }
    last
}
