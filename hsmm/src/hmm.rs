//! Baum–Welch for a Gaussian HMM with full covariances: the HMM special case of
//! batch learning (durations geometric, self-transitions allowed), kept so that the
//! shared Gaussian pieces ([`crate::gaussian`]) and our E-step bookkeeping can be
//! checked against an independent implementation (hmmlearn's `GaussianHMM`, in the
//! Python test tier), iteration by iteration.
//!
//! E-step: forward–backward in log space (Rabiner 1989, eqs. 18–27, with logs for
//! the scaling). M-step: `π ∝ Σ γ_1`, `a_ij ∝ Σ_t ξ_t(i, j)`, `μ_i = x̄_i`,
//! `Σ_i = S_i/n_i + γI` — hmmlearn's M-step with `covars_prior = 0` when `γ → 0`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::em::EmError;
use crate::error::ModelError;
use crate::gaussian::{ln, log_densities, log_sum_exp, regularised_fit, Moments};

/// A Gaussian HMM: `startprob` (K), `transmat` (K×K rows), `means` (K×D),
/// `covars` (K×D×D), the names and layout of hmmlearn's attributes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianHmm {
    /// Initial state probabilities (K).
    pub startprob: Vec<f64>,
    /// Transition matrix, rows of K.
    pub transmat: Vec<Vec<f64>>,
    /// Means (K×D).
    pub means: Vec<Vec<f64>>,
    /// Full covariances (K×D×D).
    pub covars: Vec<Vec<Vec<f64>>>,
}

impl GaussianHmm {
    /// Sizes agree, probabilities are distributions (within 1e-6).
    pub fn validate(&self) -> Result<(usize, usize), String> {
        let k = self.startprob.len();
        if k == 0 {
            return Err("startprob is empty".into());
        }
        let d = self.means.first().map_or(0, Vec::len);
        if d == 0 {
            return Err("means[0] is empty".into());
        }
        let dist = |name: &str, p: &[f64]| -> Result<(), String> {
            if p.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(format!("{name} has a negative or non-finite entry"));
            }
            let s: f64 = p.iter().sum();
            if (s - 1.0).abs() > 1e-6 {
                return Err(format!("{name} sums to {s}, not 1"));
            }
            Ok(())
        };
        dist("startprob", &self.startprob)?;
        if self.transmat.len() != k || self.means.len() != k || self.covars.len() != k {
            return Err(format!("transmat, means and covars must have {k} entries"));
        }
        for i in 0..k {
            if self.transmat[i].len() != k {
                return Err(format!(
                    "transmat[{i}] has {} entries, expected {k}",
                    self.transmat[i].len()
                ));
            }
            dist(&format!("transmat[{i}]"), &self.transmat[i])?;
            if self.means[i].len() != d || self.means[i].iter().any(|x| !x.is_finite()) {
                return Err(format!("means[{i}] must be {d} finite numbers"));
            }
            if self.covars[i].len() != d || self.covars[i].iter().any(|r| r.len() != d) {
                return Err(format!("covars[{i}] must be {d}x{d}"));
            }
            if self.cov(i).cholesky().is_none() {
                return Err(format!("covars[{i}] is not symmetric positive definite"));
            }
        }
        Ok((k, d))
    }

    fn mean(&self, i: usize) -> DVector<f64> {
        DVector::from_vec(self.means[i].clone())
    }

    fn cov(&self, i: usize) -> DMatrix<f64> {
        let d = self.covars[i].len();
        DMatrix::from_fn(d, d, |r, c| self.covars[i][r][c])
    }
}

/// What [`fit_hmm`] returns.
#[derive(Debug, Clone, Serialize)]
pub struct HmmResult {
    /// The fitted model.
    pub model: GaussianHmm,
    /// `log p(data | θ)` before each M-step (hmmlearn's `monitor_.history`), then
    /// of the final model.
    pub log_likelihoods: Vec<f64>,
}

/// Runs exactly `iterations` Baum–Welch steps from `init` (no early stop, so that
/// the run can be compared step by step with another implementation).
pub fn fit_hmm(
    data: &[Vec<Vec<f64>>],
    init: &GaussianHmm,
    iterations: usize,
    gamma: f64,
) -> Result<HmmResult, EmError> {
    let (k, d) = init.validate().map_err(EmError::BadInit)?;
    if !(gamma.is_finite() && gamma >= 0.0) {
        return Err(EmError::BadSetting {
            name: "gamma",
            value: gamma,
        });
    }
    for (s, seq) in data.iter().enumerate() {
        for (t, x) in seq.iter().enumerate() {
            if x.len() != d {
                return Err(EmError::Dimension {
                    sequence: s,
                    sample: t,
                    expected: d,
                    found: x.len(),
                });
            }
        }
    }
    let mut model = init.clone();
    let mut history = Vec::with_capacity(iterations + 1);
    for it in 0..=iterations {
        let means: Vec<_> = (0..k).map(|i| model.mean(i)).collect();
        let covs: Vec<_> = (0..k).map(|i| model.cov(i)).collect();
        let l_start: Vec<f64> = model.startprob.iter().map(|&x| ln(x)).collect();
        let l_trans: Vec<f64> = model.transmat.iter().flatten().map(|&x| ln(x)).collect();
        let mut start = vec![0.0; k];
        let mut trans = vec![0.0; k * k];
        let mut moments = vec![Moments::zeros(d); k];
        let mut total = 0.0;
        for (s, seq) in data.iter().enumerate() {
            let t_len = seq.len();
            if t_len == 0 {
                continue;
            }
            // A covariance that lost positive definiteness (γ = 0 on degenerate
            // data: hmmlearn's failure) is reported with its state.
            let lb = log_densities(seq, &means, &covs)
                .map_err(|state| EmError::Invalid(ModelError::NotPositiveDefinite { state }))?;
            let mut la = vec![f64::NEG_INFINITY; t_len * k];
            for j in 0..k {
                la[j] = l_start[j] + lb[j];
            }
            for t in 1..t_len {
                for j in 0..k {
                    la[t * k + j] =
                        log_sum_exp((0..k).map(|i| la[(t - 1) * k + i] + l_trans[i * k + j]))
                            + lb[t * k + j];
                }
            }
            let log_l = log_sum_exp(la[(t_len - 1) * k..].iter().copied());
            if !log_l.is_finite() {
                return Err(EmError::Impossible { sequence: s });
            }
            total += log_l;
            let mut lbk = vec![0.0; t_len * k];
            for t in (0..t_len - 1).rev() {
                for i in 0..k {
                    lbk[t * k + i] =
                        log_sum_exp((0..k).map(|j| {
                            l_trans[i * k + j] + lb[(t + 1) * k + j] + lbk[(t + 1) * k + j]
                        }));
                }
            }
            for t in 0..t_len {
                for j in 0..k {
                    let g = (la[t * k + j] + lbk[t * k + j] - log_l).exp();
                    moments[j].add(g, &seq[t]);
                    if t == 0 {
                        start[j] += g;
                    }
                }
                if t + 1 < t_len {
                    for i in 0..k {
                        for j in 0..k {
                            trans[i * k + j] += (la[t * k + i]
                                + l_trans[i * k + j]
                                + lb[(t + 1) * k + j]
                                + lbk[(t + 1) * k + j]
                                - log_l)
                                .exp();
                        }
                    }
                }
            }
        }
        history.push(total);
        if it == iterations {
            break;
        }
        let s_total: f64 = start.iter().sum();
        model.startprob = start.iter().map(|x| x / s_total).collect();
        for i in 0..k {
            let row: f64 = trans[i * k..(i + 1) * k].iter().sum();
            if row > 0.0 {
                model.transmat[i] = trans[i * k..(i + 1) * k].iter().map(|x| x / row).collect();
            }
            if moments[i].weight > 0.0 {
                let (mean, cov) = regularised_fit(&moments[i], gamma);
                model.means[i] = mean.iter().copied().collect();
                model.covars[i] = (0..d)
                    .map(|r| (0..d).map(|c| cov[(r, c)]).collect())
                    .collect();
            }
        }
    }
    Ok(HmmResult {
        model,
        log_likelihoods: history,
    })
}
