//! Comparing two models of the same data (the paper's Fig. 7: online vs batch):
//! per-sample log-likelihoods (HSMM and GMM views), states matched one to one by
//! the Hungarian method on the distances between means, and the differences of the
//! matched states' Gaussians, transitions and durations.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::em::{gmm_log_likelihood, log_likelihood, EmError, EmSettings};
use crate::gaussian::Gaussian;
use crate::model::Model;

/// How well one model explains the data.
#[derive(Debug, Clone, Serialize)]
pub struct Fit {
    /// The model's number of states `K`.
    pub states: usize,
    /// `log p(data)/N` under the HSMM ([`log_likelihood`]).
    pub hsmm_log_likelihood_per_sample: f64,
    /// `Σ_t log Σ_i π_i N(ξ_t | μ_i, Σ_i) / N`.
    pub gmm_log_likelihood_per_sample: f64,
}

/// One matched pair of states.
#[derive(Debug, Clone, Serialize)]
pub struct Match {
    /// The state of model `a`.
    pub a: usize,
    /// The state of model `b` matched to it.
    pub b: usize,
    /// `‖μ^a − μ^b‖₂`.
    pub mean_distance: f64,
    /// `½ (KL(a‖b) + KL(b‖a))` of the two Gaussians, nats.
    pub covariance_divergence: f64,
    /// `|μ^D_a − μ^D_b|`, steps.
    pub duration_mean_difference: f64,
}

/// The whole comparison (`hsmm compare`).
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The number of samples `N` in the data.
    pub samples: usize,
    /// How well model `a` explains the data.
    pub a: Fit,
    /// How well model `b` explains the data.
    pub b: Fit,
    /// `min(K_a, K_b)` pairs, by increasing state of `a`.
    pub matches: Vec<Match>,
    /// Mean of the matched pairs' `mean_distance`.
    pub mean_distance_mean: f64,
    /// Largest matched pair's `mean_distance`.
    pub mean_distance_max: f64,
    /// Mean of the matched pairs' `covariance_divergence`.
    pub covariance_divergence_mean: f64,
    /// Mean of the matched pairs' `duration_mean_difference`.
    pub duration_mean_difference_mean: f64,
    /// `½ Σ_j |a_ij − b_{m(i)m(j)}|` averaged over matched `i` (total variation of
    /// the rows, successors outside the matching counted as mismatches).
    pub transition_difference_mean: f64,
    /// Total variation between the matched initial distributions.
    pub initial_difference: f64,
}

/// Compares `a` and `b` on `data` (both must have its dimension).
pub fn compare(
    a: &Model,
    b: &Model,
    data: &[Vec<Vec<f64>>],
    settings: &EmSettings,
) -> Result<Comparison, EmError> {
    let n: usize = data.iter().map(Vec::len).sum();
    let fit = |m: &Model| -> Result<Fit, EmError> {
        Ok(Fit {
            states: m.state_count(),
            hsmm_log_likelihood_per_sample: log_likelihood(m, data, settings)? / n as f64,
            gmm_log_likelihood_per_sample: gmm_log_likelihood(m, data)? / n as f64,
        })
    };
    let (fa, fb) = (fit(a)?, fit(b)?);
    let (ka, kb) = (a.state_count(), b.state_count());
    let cost = DMatrix::from_fn(ka, kb, |i, j| (&a.means[i] - &b.means[j]).norm());
    let pairs = hungarian(&cost);
    let mut map_ab = vec![None; ka];
    let mut map_ba = vec![None; kb];
    for &(i, j) in &pairs {
        map_ab[i] = Some(j);
        map_ba[j] = Some(i);
    }
    let matches: Vec<Match> = pairs
        .iter()
        .map(|&(i, j)| Match {
            a: i,
            b: j,
            mean_distance: cost[(i, j)],
            covariance_divergence: symmetric_kl(a, i, b, j),
            duration_mean_difference: (a.duration_means[i] - b.duration_means[j]).abs(),
        })
        .collect();
    let avg = |f: &dyn Fn(&Match) -> f64| matches.iter().map(f).sum::<f64>() / matches.len() as f64;
    let row_tv = |i: usize, j: usize| -> f64 {
        let mut tv = 0.0;
        for (x, m) in map_ab.iter().enumerate() {
            let pb = m.map_or(0.0, |y| b.transitions[(j, y)]);
            tv += (a.transitions[(i, x)] - pb).abs();
        }
        // Mass of b's row on states of b that no state of a matched.
        for (y, m) in map_ba.iter().enumerate() {
            if m.is_none() {
                tv += b.transitions[(j, y)];
            }
        }
        0.5 * tv
    };
    let mut init_tv = 0.0;
    for (x, m) in map_ab.iter().enumerate() {
        init_tv += (a.initial[x] - m.map_or(0.0, |y| b.initial[y])).abs();
    }
    for (y, m) in map_ba.iter().enumerate() {
        if m.is_none() {
            init_tv += b.initial[y];
        }
    }
    Ok(Comparison {
        samples: n,
        a: fa,
        b: fb,
        mean_distance_mean: avg(&|m| m.mean_distance),
        mean_distance_max: matches.iter().map(|m| m.mean_distance).fold(0.0, f64::max),
        covariance_divergence_mean: avg(&|m| m.covariance_divergence),
        duration_mean_difference_mean: avg(&|m| m.duration_mean_difference),
        transition_difference_mean: avg(&|m| row_tv(m.a, m.b)),
        initial_difference: 0.5 * init_tv,
        matches,
    })
}

/// `½ (KL(N_a‖N_b) + KL(N_b‖N_a))`, with
/// `KL(0‖1) = ½ (tr(Σ₁⁻¹Σ₀) + Δμᵀ Σ₁⁻¹ Δμ − D + ln |Σ₁|/|Σ₀|)`.
fn symmetric_kl(a: &Model, i: usize, b: &Model, j: usize) -> f64 {
    let kl = |m0: &Model, s0: usize, m1: &Model, s1: usize| -> f64 {
        let g0 = Gaussian::new(&m0.means[s0], &m0.covariances[s0]).expect("validated model");
        let g1 = Gaussian::new(&m1.means[s1], &m1.covariances[s1]).expect("validated model");
        let diff = &m0.means[s0] - &m1.means[s1];
        let d = diff.len() as f64;
        0.5 * (g1.trace_inverse_times(&m0.covariances[s0])
            + g1.trace_inverse_times(&(&diff * diff.transpose()))
            - d
            + g1.log_det()
            - g0.log_det())
    };
    0.5 * (kl(a, i, b, j) + kl(b, j, a, i))
}

/// A minimum-cost one-to-one assignment of the rows to the columns of `cost`
/// (`n × m`; `min(n, m)` pairs, sorted by row): the Hungarian method with row and
/// column potentials (Kuhn 1955; Jonker–Volgenant shortest augmenting paths),
/// `O(n² m)`.
pub fn hungarian(cost: &DMatrix<f64>) -> Vec<(usize, usize)> {
    let (rows, cols) = (cost.nrows(), cost.ncols());
    let transposed = rows > cols;
    let c = if transposed {
        cost.transpose()
    } else {
        cost.clone()
    };
    let (n, m) = (c.nrows(), c.ncols()); // n ≤ m
                                         // 1-based, with a virtual column 0 (e-maxx formulation).
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1]; // p[j]: row matched to column j
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=m {
                if !used[j] {
                    let cur = c[(i0 - 1, j - 1)] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out: Vec<(usize, usize)> = (1..=m)
        .filter(|&j| p[j] != 0)
        .map(|j| {
            if transposed {
                (j - 1, p[j] - 1)
            } else {
                (p[j] - 1, j - 1)
            }
        })
        .collect();
    out.sort_unstable();
    out
}
