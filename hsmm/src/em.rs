//! Batch learning: explicit-duration HSMM EM (the baseline of the paper's Fig. 7,
//! notes §5), and the data log-likelihood of any model.
//!
//! The model family is the one of [`crate::Model`] and of the forward variable
//! ([`crate::forward`], notes §2): a stay of state `i` lasts `d ∈ 1..d_max` steps
//! with `p_i(d) ∝ N(d | μ^D_i, max(σ²^D_i, floor))`, emits `N(ξ | μ_i, Σ_i)` at each
//! step, then ends the task with probability `τ_i` (the arm stays in `i`, which
//! keeps emitting) or moves to `j` with `(1 − τ_i) a_ij`. A demonstration is
//! cut when recording stops: its last stay may be unfinished (right-censored).
//! Under this semantics the log-likelihood below equals
//! [`crate::ForwardFilter::log_scale`] after filtering the sequence (a test).
//!
//! E-step: forward–backward over stays (Yu 2010, "Hidden semi-Markov models",
//! §3.1 and §4), in log space, so 10⁴-sample sequences do not underflow:
//! - `α*_s(j)`: a stay of `j` starts at `s` (with `ξ_1..s−1`);
//! - `α_t(j)`: a stay of `j` ends at `t` (with `ξ_1..t`);
//! - `ω_t(j)`: the task has ended in `j` by `t` (absorbing);
//! - `β_t(j)`, `β*_s(j)`: the matching backward variables.
//!
//! M-step: exact for `Π`, `a`, `τ` (multinomials); `μ_i = x̄_i`,
//! `Σ_i = S_i/n_i + γI` (the learner's regulariser, which keeps every covariance
//! positive definite however few or collinear its samples); durations by moments
//! of the expected stay lengths (censored stays contribute their conditional
//! expectation). The last two are not exact maximisers of the expected
//! complete-data log-likelihood `Q`, so each is kept only if it does not lower its
//! part of `Q`, else the previous value stays (generalised EM): the data
//! log-likelihood never decreases (a test).

use nalgebra::{DMatrix, DVector};
use rand::Rng;

use crate::error::ModelError;
use crate::gaussian::{
    expected_log_likelihood, kmeans, ln, log_densities, log_sum_exp, regularised_fit, Moments,
};
use crate::model::Model;

/// Duration terms below `exp(−50)` of a state's most likely duration are skipped
/// (a relative error below 2·10⁻²²; it keeps the cost at `O(T·K·(10σ))`).
const SUPPORT_LOG_CUTOFF: f64 = -50.0;

/// Settings of [`fit`] and of the likelihood functions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmSettings {
    /// Most M-steps.
    pub max_iter: usize,
    /// Stop when `|ΔL| ≤ tolerance · |L|` between two iterations.
    pub tolerance: f64,
    /// `γ` of `Σ_i = S_i/n_i + γI`.
    pub gamma: f64,
    /// Floor of the duration variances, steps² (as in [`crate::DurationSettings`]).
    pub min_duration_variance: f64,
    /// `d_max`, steps, fixed for the whole run; `None`: the longest sequence.
    pub max_duration: Option<usize>,
}

impl Default for EmSettings {
    fn default() -> Self {
        Self {
            max_iter: 100,
            tolerance: 1e-6,
            gamma: 1e-4,
            min_duration_variance: 1.0,
            max_duration: None,
        }
    }
}

impl EmSettings {
    /// Every number finite and in range.
    pub fn validate(&self) -> Result<(), EmError> {
        let bad = |name: &'static str, value: f64| Err(EmError::BadSetting { name, value });
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return bad("tolerance", self.tolerance);
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            return bad("gamma", self.gamma);
        }
        if !(self.min_duration_variance.is_finite() && self.min_duration_variance > 0.0) {
            return bad("min_duration_variance", self.min_duration_variance);
        }
        if self.max_duration == Some(0) {
            return bad("max_duration", 0.0);
        }
        Ok(())
    }

    fn d_max(&self, data: &[Vec<Vec<f64>>]) -> usize {
        self.max_duration
            .unwrap_or_else(|| data.iter().map(Vec::len).max().unwrap_or(1))
            .max(1)
    }
}

/// Why batch learning or a likelihood could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EmError {
    /// No sample in any sequence.
    #[error("no samples: every demonstration is empty")]
    NoData,
    /// A sample has the wrong number of values.
    #[error("demonstration {sequence}, sample {sample}: {found} values, expected {expected}")]
    Dimension {
        /// The demonstration, by index.
        sequence: usize,
        /// The sample within it.
        sample: usize,
        /// The number of values expected (the data's dimension).
        expected: usize,
        /// The number of values found.
        found: usize,
    },
    /// A sample holds NaN or infinity.
    #[error("demonstration {sequence}, sample {sample}: not a finite number")]
    NotFinite {
        /// The demonstration, by index.
        sequence: usize,
        /// The sample within it.
        sample: usize,
    },
    /// A setting is out of range.
    #[error("setting {name} = {value} is out of range")]
    BadSetting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// More states asked for than there are samples.
    #[error("{states} states asked for, but only {samples} samples: use fewer states")]
    TooFewSamples {
        /// The number of states asked for.
        states: usize,
        /// The number of samples.
        samples: usize,
    },
    /// The model cannot explain a sequence at all (likelihood exactly zero).
    #[error(
        "demonstration {sequence} has zero likelihood under the model (no state path fits it)"
    )]
    Impossible {
        /// The demonstration, by index.
        sequence: usize,
    },
    /// The starting model does not fit the data.
    #[error("the starting model has {model} dimensions, the demonstrations {data}")]
    InitDimension {
        /// The starting model's dimension.
        model: usize,
        /// The demonstrations' dimension.
        data: usize,
    },
    /// The starting parameters are unusable.
    #[error("bad starting parameters: {0}")]
    BadInit(String),
    /// The result is not a valid model (a bug: EM keeps every parameter valid).
    #[error("EM produced an invalid model: {0}")]
    Invalid(#[from] ModelError),
}

/// How EM starts.
#[derive(Debug, Clone, Copy)]
pub enum Init<'a> {
    /// From a model (e.g. the online one); its zero transitions stay zero.
    Model(&'a Model),
    /// From seeded k-means++ with this many states: Gaussians of the clusters,
    /// starts, transitions, ends and durations counted on the label sequences with
    /// a pseudo-count of 0.1 everywhere (so that EM can still change the graph).
    KMeans {
        /// The number of states `K`.
        states: usize,
    },
}

/// What [`fit`] returns.
#[derive(Debug, Clone)]
pub struct EmResult {
    /// The learned model (no learning statistics: it cannot resume online learning).
    pub model: Model,
    /// `log p(data | θ)` of the initial model and after each M-step; non-decreasing.
    pub log_likelihoods: Vec<f64>,
    /// Whether the relative tolerance was reached before `max_iter`.
    pub converged: bool,
}

/// The HSMM's parameters during EM (same meaning as in [`Model`]).
#[derive(Debug, Clone)]
struct Params {
    initial: Vec<f64>,
    /// `a_ij`, row-major K×K.
    trans: Vec<f64>,
    end: Vec<f64>,
    dur_mean: Vec<f64>,
    dur_var: Vec<f64>,
    means: Vec<DVector<f64>>,
    covs: Vec<DMatrix<f64>>,
}

impl Params {
    fn k(&self) -> usize {
        self.initial.len()
    }

    fn from_model(m: &Model) -> Self {
        let k = m.state_count();
        Self {
            initial: m.initial.clone(),
            trans: (0..k * k).map(|x| m.transitions[(x / k, x % k)]).collect(),
            end: (0..k)
                .map(|i| {
                    if m.is_terminal(i) {
                        1.0
                    } else {
                        m.end_probabilities[i]
                    }
                })
                .collect(),
            dur_mean: m.duration_means.clone(),
            dur_var: m.duration_variances.clone(),
            means: m.means.clone(),
            covs: m.covariances.clone(),
        }
    }
}

/// `log p_i(d)` and `log S_i(d) = log P(D ≥ d)` over `d = 1..d_max`, and the range
/// of `d` worth summing over for each state.
struct Durations {
    d_max: usize,
    log_pmf: Vec<f64>,
    log_surv: Vec<f64>,
    /// `(lo, hi)`, 1-based inclusive.
    support: Vec<(usize, usize)>,
}

impl Durations {
    fn new(mean: &[f64], var: &[f64], floor: f64, d_max: usize) -> Self {
        let k = mean.len();
        let mut log_pmf = vec![f64::NEG_INFINITY; k * d_max];
        let mut log_surv = vec![f64::NEG_INFINITY; k * d_max];
        let mut support = Vec::with_capacity(k);
        for i in 0..k {
            let row = log_pmf_row(mean[i], var[i].max(floor), d_max);
            let top = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let lo = row
                .iter()
                .position(|&l| l - top > SUPPORT_LOG_CUTOFF)
                .unwrap_or(0);
            let hi = row
                .iter()
                .rposition(|&l| l - top > SUPPORT_LOG_CUTOFF)
                .unwrap_or(0);
            support.push((lo + 1, hi + 1));
            let mut tail = f64::NEG_INFINITY;
            for d in (0..d_max).rev() {
                tail = lse2(tail, row[d]);
                log_surv[i * d_max + d] = tail;
            }
            log_pmf[i * d_max..(i + 1) * d_max].copy_from_slice(&row);
        }
        Self {
            d_max,
            log_pmf,
            log_surv,
            support,
        }
    }

    fn lp(&self, i: usize, d: usize) -> f64 {
        self.log_pmf[i * self.d_max + d - 1]
    }

    /// `log P(D_i ≥ r)`, `r ≥ 1`.
    fn ls(&self, i: usize, r: usize) -> f64 {
        if r > self.d_max {
            f64::NEG_INFINITY
        } else {
            self.log_surv[i * self.d_max + r - 1]
        }
    }
}

/// `log p(d)` for `d = 1..d_max` of `N(d | μ, σ²)` renormalised over that range
/// (notes §2; the same pmf as [`crate::DurationModel`]).
fn log_pmf_row(mu: f64, var: f64, d_max: usize) -> Vec<f64> {
    let raw: Vec<f64> = (1..=d_max)
        .map(|d| -(d as f64 - mu).powi(2) / (2.0 * var))
        .collect();
    let norm = log_sum_exp(raw.iter().copied());
    raw.into_iter().map(|l| l - norm).collect()
}

fn lse2(a: f64, b: f64) -> f64 {
    let top = a.max(b);
    if top == f64::NEG_INFINITY {
        top
    } else {
        top + ((a - top).exp() + (b - top).exp()).ln()
    }
}

/// Expected counts of one E-step, summed over the sequences.
struct Stats {
    log_likelihood: f64,
    initial: Vec<f64>,
    trans: Vec<f64>,
    ends: Vec<f64>,
    /// Expected stays of each state (started ones).
    stays: Vec<f64>,
    /// `w_i(d)`: expected complete stays of length `d` (row-major K × d_max).
    dur_weight: Vec<f64>,
    /// Expected censored stays that had lasted `r` when recording stopped.
    censored: Vec<f64>,
    moments: Vec<Moments>,
}

/// Checks the sequences: same dimension `d`, finite numbers; returns the count.
fn check_data(data: &[Vec<Vec<f64>>], d: usize) -> Result<usize, EmError> {
    let mut n = 0;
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
            if x.iter().any(|v| !v.is_finite()) {
                return Err(EmError::NotFinite {
                    sequence: s,
                    sample: t,
                });
            }
        }
        n += seq.len();
    }
    if n == 0 {
        return Err(EmError::NoData);
    }
    Ok(n)
}

/// One sequence's forward–backward (module docs), adding its expected counts to
/// `stats`; returns `log p(ξ_1..T | θ)`.
fn forward_backward(
    p: &Params,
    dur: &Durations,
    seq: &[Vec<f64>],
    index: usize,
    stats: Option<&mut Stats>,
) -> Result<f64, EmError> {
    let k = p.k();
    let t_len = seq.len();
    if t_len == 0 {
        return Ok(0.0);
    }
    let lb = log_densities(seq, &p.means, &p.covs)
        .map_err(|state| EmError::Invalid(ModelError::NotPositiveDefinite { state }))?;
    // C_j[t] = Σ_{s<t} log b_j(ξ_s); B_j(s..e) = exp(C_j[e+1] − C_j[s]).
    let mut cum = vec![0.0; k * (t_len + 1)];
    for j in 0..k {
        for t in 0..t_len {
            cum[j * (t_len + 1) + t + 1] = cum[j * (t_len + 1) + t] + lb[t * k + j];
        }
    }
    let c = |j: usize, t: usize| cum[j * (t_len + 1) + t];
    let l_init: Vec<f64> = p.initial.iter().map(|&x| ln(x)).collect();
    let l_end: Vec<f64> = p.end.iter().map(|&x| ln(x)).collect();
    let l_move: Vec<f64> = p.end.iter().map(|&x| ln(1.0 - x)).collect();
    let l_trans: Vec<f64> = p.trans.iter().map(|&x| ln(x)).collect();
    let ninf = f64::NEG_INFINITY;
    // The transition graph as lists (EM keeps zeros, and the online model's graph
    // is sparse): `preds[j]` = (i, log (1 − τ_i) a_ij), `succs[i]` = (j, log a_ij).
    let mut preds: Vec<Vec<(usize, f64)>> = vec![Vec::new(); k];
    let mut succs: Vec<Vec<(usize, f64)>> = vec![Vec::new(); k];
    for i in 0..k {
        for j in 0..k {
            if l_trans[i * k + j] > ninf {
                succs[i].push((j, l_trans[i * k + j]));
                if l_move[i] > ninf {
                    preds[j].push((i, l_move[i] + l_trans[i * k + j]));
                }
            }
        }
    }

    // Forward.
    let mut ls = vec![ninf; t_len * k]; // α*_t(j)
    let mut le = vec![ninf; t_len * k]; // α_t(j)
    let mut lw = vec![ninf; t_len * k]; // ω_t(j)
    for t in 0..t_len {
        for j in 0..k {
            ls[t * k + j] = if t == 0 {
                l_init[j]
            } else {
                log_sum_exp(preds[j].iter().map(|&(i, w)| le[(t - 1) * k + i] + w))
            };
        }
        for j in 0..k {
            let (lo, hi) = dur.support[j];
            let hi = hi.min(t + 1);
            if lo <= hi {
                le[t * k + j] = log_sum_exp((lo..=hi).map(|d| {
                    ls[(t + 1 - d) * k + j] + dur.lp(j, d) + c(j, t + 1) - c(j, t + 1 - d)
                }));
            }
            if t > 0 {
                lw[t * k + j] =
                    lse2(lw[(t - 1) * k + j], le[(t - 1) * k + j] + l_end[j]) + lb[t * k + j];
            }
        }
    }
    // The last stay, still running when recording stopped (censored), or the task
    // already ended (absorbed).
    let mut l_last = vec![ninf; k];
    for (j, last) in l_last.iter_mut().enumerate() {
        let cens = log_sum_exp(
            (0..t_len).map(|s| ls[s * k + j] + dur.ls(j, t_len - s) + c(j, t_len) - c(j, s)),
        );
        *last = lse2(cens, lw[(t_len - 1) * k + j]);
    }
    let log_l = log_sum_exp(l_last.iter().copied());
    if !log_l.is_finite() {
        return Err(EmError::Impossible { sequence: index });
    }
    let Some(stats) = stats else {
        return Ok(log_l);
    };

    // Backward. lbe[t]: given a stay of j ended at t (t ≤ T−2); lbs[s]: given a
    // stay of j starts at s.
    let mut lbe = vec![ninf; t_len * k];
    let mut lbs = vec![ninf; t_len * k];
    for s in (0..t_len).rev() {
        if s + 1 < t_len {
            for j in 0..k {
                let moving = log_sum_exp(succs[j].iter().map(|&(m, w)| w + lbs[(s + 1) * k + m]));
                lbe[s * k + j] = lse2(l_move[j] + moving, l_end[j] + c(j, t_len) - c(j, s + 1));
            }
        }
        for j in 0..k {
            let (lo, hi) = dur.support[j];
            // Complete stays end at s + d − 1 ≤ T − 2.
            let hi = hi.min(t_len.saturating_sub(1 + s));
            let complete = if lo <= hi {
                log_sum_exp(
                    (lo..=hi)
                        .map(|d| dur.lp(j, d) + c(j, s + d) - c(j, s) + lbe[(s + d - 1) * k + j]),
                )
            } else {
                ninf
            };
            let cens = dur.ls(j, t_len - s) + c(j, t_len) - c(j, s);
            lbs[s * k + j] = lse2(complete, cens);
        }
    }

    // Posteriors.
    stats.log_likelihood += log_l;
    let post = |x: f64| (x - log_l).exp();
    let mut occupancy = vec![0.0; k];
    let mut ended_before = vec![0.0; k];
    for t in 0..t_len {
        for j in 0..k {
            let start = post(ls[t * k + j] + lbs[t * k + j]);
            stats.stays[j] += start;
            if t == 0 {
                stats.initial[j] += start;
            }
            occupancy[j] += start - ended_before[j];
            ended_before[j] = 0.0;
            let absorbed = post(lw[t * k + j] + c(j, t_len) - c(j, t + 1));
            let w = (occupancy[j] + absorbed).clamp(0.0, 1.0);
            stats.moments[j].add(w, &seq[t]);
            if t + 1 < t_len {
                ended_before[j] = post(le[t * k + j] + lbe[t * k + j]);
                if l_move[j] > ninf {
                    for &(m, w) in &succs[j] {
                        stats.trans[j * k + m] +=
                            post(le[t * k + j] + l_move[j] + w + lbs[(t + 1) * k + m]);
                    }
                }
                stats.ends[j] += post(le[t * k + j] + l_end[j] + c(j, t_len) - c(j, t + 1));
            }
            // Durations: complete stays starting at t, censored ones too.
            let (lo, hi) = dur.support[j];
            let hi = hi.min(t_len.saturating_sub(1 + t));
            for d in lo..=hi {
                stats.dur_weight[j * dur.d_max + d - 1] += post(
                    ls[t * k + j] + dur.lp(j, d) + c(j, t + d) - c(j, t) + lbe[(t + d - 1) * k + j],
                );
            }
            let r = t_len - t;
            if r <= dur.d_max {
                stats.censored[j * dur.d_max + r - 1] +=
                    post(ls[t * k + j] + dur.ls(j, r) + c(j, t_len) - c(j, t));
            }
        }
    }
    Ok(log_l)
}

fn e_step(p: &Params, dur: &Durations, data: &[Vec<Vec<f64>>], d: usize) -> Result<Stats, EmError> {
    let k = p.k();
    let mut stats = Stats {
        log_likelihood: 0.0,
        initial: vec![0.0; k],
        trans: vec![0.0; k * k],
        ends: vec![0.0; k],
        stays: vec![0.0; k],
        dur_weight: vec![0.0; k * dur.d_max],
        censored: vec![0.0; k * dur.d_max],
        moments: vec![Moments::zeros(d); k],
    };
    for (s, seq) in data.iter().enumerate() {
        forward_backward(p, dur, seq, s, Some(&mut stats))?;
    }
    Ok(stats)
}

/// Weights below this (expected samples or stays) leave a state's parameters as
/// they were: there is nothing to estimate them from.
const DEAD: f64 = 1e-10;

fn m_step(old: &Params, stats: &Stats, dur: &Durations, settings: &EmSettings) -> Params {
    let k = old.k();
    let mut p = old.clone();
    // Π: exact.
    let total: f64 = stats.initial.iter().sum();
    p.initial = stats.initial.iter().map(|x| x / total).collect();
    for i in 0..k {
        // a_i· and τ_i: one multinomial over {end, move to j}, exact.
        let out: f64 = stats.trans[i * k..(i + 1) * k].iter().sum();
        let all = out + stats.ends[i];
        if all > DEAD {
            p.end[i] = stats.ends[i] / all;
            for j in 0..k {
                p.trans[i * k + j] = if out > 0.0 {
                    stats.trans[i * k + j] / out
                } else {
                    0.0
                };
            }
            if out == 0.0 {
                p.end[i] = 1.0;
            }
        }
        // Durations: moments of the expected stay lengths, censored stays spread
        // over d ≥ r in proportion to p_i(d). Kept if Q does not drop.
        let d_max = dur.d_max;
        let mut w = stats.dur_weight[i * d_max..(i + 1) * d_max].to_vec();
        let mut carried = 0.0;
        for d in 1..=d_max {
            let cm = stats.censored[i * d_max + d - 1];
            let ls = dur.ls(i, d);
            if cm > 0.0 && ls > f64::NEG_INFINITY {
                carried += cm / ls.exp();
            }
            w[d - 1] += carried * dur.lp(i, d).exp();
        }
        let wt: f64 = w.iter().sum();
        if wt > DEAD {
            let mean = (1..=d_max).map(|d| d as f64 * w[d - 1]).sum::<f64>() / wt;
            let var = (1..=d_max)
                .map(|d| (d as f64 - mean).powi(2) * w[d - 1])
                .sum::<f64>()
                / wt;
            let q = |mu: f64, v: f64| -> f64 {
                let row = log_pmf_row(mu, v.max(settings.min_duration_variance), d_max);
                w.iter()
                    .zip(&row)
                    .filter(|(x, _)| **x > 0.0)
                    .map(|(x, l)| x * l)
                    .sum()
            };
            if q(mean, var) >= q(old.dur_mean[i], old.dur_var[i]) {
                p.dur_mean[i] = mean;
                p.dur_var[i] = var;
            }
        }
        // Gaussian: μ = x̄ always (it maximises Q for any Σ); Σ = S/n + γI if that
        // does not lower Q below the old Σ.
        let m = &stats.moments[i];
        if m.weight > DEAD {
            let (mean, cov) = regularised_fit(m, settings.gamma);
            let q_new = expected_log_likelihood(m, &mean, &cov);
            let q_old = expected_log_likelihood(m, &mean, &old.covs[i]);
            p.means[i] = mean;
            if let Some(qn) = q_new {
                if q_old.is_none_or(|qo| qn >= qo) {
                    p.covs[i] = cov;
                }
            }
        }
    }
    p
}

/// Batch EM on `data` (demonstrations of `D`-dimensional samples every `dt`).
/// `rng` is used only by [`Init::KMeans`].
pub fn fit<R: Rng + ?Sized>(
    data: &[Vec<Vec<f64>>],
    dimension_names: &[String],
    dt: f64,
    init: Init<'_>,
    settings: &EmSettings,
    rng: &mut R,
) -> Result<EmResult, EmError> {
    settings.validate()?;
    let d = dimension_names.len();
    let n = check_data(data, d)?;
    let d_max = settings.d_max(data);
    let (mut params, lambda) = match init {
        Init::Model(m) => {
            if m.dimension() != d {
                return Err(EmError::InitDimension {
                    model: m.dimension(),
                    data: d,
                });
            }
            (Params::from_model(m), m.lambda)
        }
        Init::KMeans { states } => {
            if states == 0 {
                return Err(EmError::BadSetting {
                    name: "states",
                    value: 0.0,
                });
            }
            if states > n {
                return Err(EmError::TooFewSamples { states, samples: n });
            }
            (kmeans_init(data, d, states, settings, rng), 1.0)
        }
    };
    let mut history = Vec::new();
    let mut converged = false;
    let mut dur = Durations::new(
        &params.dur_mean,
        &params.dur_var,
        settings.min_duration_variance,
        d_max,
    );
    let mut stats = e_step(&params, &dur, data, d)?;
    history.push(stats.log_likelihood);
    for _ in 0..settings.max_iter {
        let next = m_step(&params, &stats, &dur, settings);
        let next_dur = Durations::new(
            &next.dur_mean,
            &next.dur_var,
            settings.min_duration_variance,
            d_max,
        );
        let next_stats = e_step(&next, &next_dur, data, d)?;
        let (prev, now) = (stats.log_likelihood, next_stats.log_likelihood);
        history.push(now);
        params = next;
        dur = next_dur;
        let done = (now - prev).abs() <= settings.tolerance * prev.abs();
        stats = next_stats;
        if done {
            converged = true;
            break;
        }
    }
    let model = to_model(
        &params,
        &stats,
        n,
        dimension_names,
        dt,
        lambda,
        settings.gamma,
    )?;
    Ok(EmResult {
        model,
        log_likelihoods: history,
        converged,
    })
}

/// `log p(data | model)` under the HSMM (module docs) with a fixed `d_max`
/// (`settings.max_duration`, default the longest sequence) and variance floor.
pub fn log_likelihood(
    model: &Model,
    data: &[Vec<Vec<f64>>],
    settings: &EmSettings,
) -> Result<f64, EmError> {
    settings.validate()?;
    check_data(data, model.dimension())?;
    let p = Params::from_model(model);
    let dur = Durations::new(
        &p.dur_mean,
        &p.dur_var,
        settings.min_duration_variance,
        settings.d_max(data),
    );
    let mut total = 0.0;
    for (s, seq) in data.iter().enumerate() {
        total += forward_backward(&p, &dur, seq, s, None)?;
    }
    Ok(total)
}

/// `Σ_t log Σ_i π_i N(ξ_t | μ_i, Σ_i)`: the model seen as a Gaussian mixture, time
/// and order ignored.
pub fn gmm_log_likelihood(model: &Model, data: &[Vec<Vec<f64>>]) -> Result<f64, EmError> {
    check_data(data, model.dimension())?;
    let k = model.state_count();
    let log_prior: Vec<f64> = model.priors.iter().map(|&x| ln(x)).collect();
    let mut total = 0.0;
    for seq in data {
        let lb = log_densities(seq, &model.means, &model.covariances)
            .map_err(|state| EmError::Invalid(ModelError::NotPositiveDefinite { state }))?;
        for row in lb.chunks(k) {
            total += log_sum_exp(row.iter().zip(&log_prior).map(|(a, b)| a + b));
        }
    }
    Ok(total)
}

/// The starting point of [`Init::KMeans`].
fn kmeans_init<R: Rng + ?Sized>(
    data: &[Vec<Vec<f64>>],
    d: usize,
    k: usize,
    settings: &EmSettings,
    rng: &mut R,
) -> Params {
    const PSEUDO: f64 = 0.1;
    let flat: Vec<&[f64]> = data.iter().flatten().map(|x| x.as_slice()).collect();
    let labels = kmeans(&flat, k, 100, rng);
    let mut moments = vec![Moments::zeros(d); k];
    let mut all = Moments::zeros(d);
    for (x, &l) in flat.iter().zip(&labels) {
        moments[l].add(1.0, x);
        all.add(1.0, x);
    }
    let mut starts = vec![PSEUDO; k];
    let mut trans = vec![PSEUDO; k * k];
    let mut ends = vec![PSEUDO; k];
    let mut runs: Vec<Vec<f64>> = vec![Vec::new(); k];
    let mut offset = 0;
    for seq in data {
        let lab = &labels[offset..offset + seq.len()];
        offset += seq.len();
        let Some(&first) = lab.first() else { continue };
        starts[first] += 1.0;
        let mut run = 1;
        for w in lab.windows(2) {
            if w[0] == w[1] {
                run += 1;
            } else {
                trans[w[0] * k + w[1]] += 1.0;
                runs[w[0]].push(run as f64);
                run = 1;
            }
        }
        let last = *lab.last().expect("non-empty");
        ends[last] += 1.0;
        runs[last].push(run as f64);
    }
    let total: f64 = starts.iter().sum();
    let initial = starts.iter().map(|s| s / total).collect();
    let mut end = vec![0.0; k];
    for i in 0..k {
        trans[i * k + i] = 0.0;
        let out: f64 = trans[i * k..(i + 1) * k].iter().sum();
        end[i] = ends[i] / (ends[i] + out);
        for j in 0..k {
            trans[i * k + j] /= out;
        }
    }
    let mut dur_mean = vec![0.0; k];
    let mut dur_var = vec![0.0; k];
    for i in 0..k {
        let r = &runs[i];
        if r.is_empty() {
            dur_mean[i] = 1.0;
        } else {
            let m = r.iter().sum::<f64>() / r.len() as f64;
            dur_mean[i] = m;
            dur_var[i] = r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / r.len() as f64;
        }
    }
    let (means, covs) = (0..k)
        .map(|i| {
            let m = if moments[i].weight > 0.0 {
                &moments[i]
            } else {
                &all
            };
            regularised_fit(m, settings.gamma)
        })
        .unzip();
    Params {
        initial,
        trans,
        end,
        dur_mean,
        dur_var,
        means,
        covs,
    }
}

fn to_model(
    p: &Params,
    stats: &Stats,
    n: usize,
    dimension_names: &[String],
    dt: f64,
    lambda: f64,
    gamma: f64,
) -> Result<Model, EmError> {
    let k = p.k();
    let occ: Vec<f64> = stats.moments.iter().map(|m| m.weight).collect();
    let occ_total: f64 = occ.iter().sum();
    let priors = occ
        .iter()
        .map(|x| {
            if occ_total > 0.0 {
                x / occ_total
            } else {
                1.0 / n as f64
            }
        })
        .collect();
    let mut transitions = DMatrix::from_fn(k, k, |i, j| p.trans[i * k + j]);
    let mut end = p.end.clone();
    for i in 0..k {
        transitions[(i, i)] = 0.0;
        let sum: f64 = transitions.row(i).iter().sum();
        if sum > 0.0 {
            for j in 0..k {
                transitions[(i, j)] /= sum;
            }
        } else {
            end[i] = 1.0;
        }
        end[i] = end[i].clamp(0.0, 1.0);
    }
    let initial_total: f64 = p.initial.iter().sum();
    let model = Model {
        model_id: "em".into(),
        revision: 1,
        dimension_names: dimension_names.to_vec(),
        dt,
        lambda,
        gamma,
        priors,
        initial: p.initial.iter().map(|x| x / initial_total).collect(),
        means: p.means.clone(),
        covariances: p.covs.iter().map(|s| (s + s.transpose()) * 0.5).collect(),
        transitions,
        end_probabilities: end,
        duration_counts: stats
            .stays
            .iter()
            .map(|x| x.round().max(0.0) as u64)
            .collect(),
        duration_means: p.dur_mean.clone(),
        duration_variances: p.dur_var.clone(),
        goal_names: Vec::new(),
        statistics: None,
    };
    model.validate()?;
    Ok(model)
}
