//! Gaussian pieces shared by the batch learners ([`crate::em`], [`crate::hmm`]):
//! log-densities `log N(ξ | μ, Σ)` of every sample under every state, the weighted
//! M-step of one Gaussian with the `γI` regulariser, and seeded k-means++.

use nalgebra::{DMatrix, DVector};
use rand::Rng;

use crate::duration::sample_index;

/// A Gaussian prepared for evaluating log-densities (Cholesky factor cached).
#[derive(Debug, Clone)]
pub struct Gaussian {
    mean: DVector<f64>,
    /// Lower Cholesky factor `L` of `Σ = L Lᵀ`.
    chol: DMatrix<f64>,
    /// `−½ (D log 2π + log |Σ|)`.
    log_norm: f64,
}

impl Gaussian {
    /// `None` when `Σ` is not positive definite.
    pub fn new(mean: &DVector<f64>, cov: &DMatrix<f64>) -> Option<Self> {
        let chol = cov.clone().cholesky()?.l();
        let d = mean.len() as f64;
        let log_det: f64 = 2.0 * chol.diagonal().iter().map(|x| x.ln()).sum::<f64>();
        Some(Self {
            mean: mean.clone(),
            chol,
            log_norm: -0.5 * (d * (2.0 * std::f64::consts::PI).ln() + log_det),
        })
    }

    /// `log N(x | μ, Σ)`.
    pub fn log_density(&self, x: &[f64]) -> f64 {
        let diff =
            DVector::from_iterator(x.len(), x.iter().zip(self.mean.iter()).map(|(a, b)| a - b));
        let z = self
            .chol
            .solve_lower_triangular(&diff)
            .expect("a Cholesky factor has a non-zero diagonal");
        self.log_norm - 0.5 * z.norm_squared()
    }

    /// `log |Σ|`.
    pub fn log_det(&self) -> f64 {
        2.0 * self.chol.diagonal().iter().map(|x| x.ln()).sum::<f64>()
    }

    /// `tr(Σ⁻¹ M)` for a symmetric `M`.
    pub fn trace_inverse_times(&self, m: &DMatrix<f64>) -> f64 {
        let y = self
            .chol
            .solve_lower_triangular(m)
            .expect("non-zero diagonal");
        let x = self
            .chol
            .transpose()
            .solve_upper_triangular(&y)
            .expect("non-zero diagonal");
        x.trace()
    }
}

/// `log N(ξ_t | μ_j, Σ_j)` for every sample `t` (rows) and state `j` (columns),
/// row-major `T × K`. `None` when some `Σ_j` is not positive definite (its index).
pub fn log_densities(
    samples: &[Vec<f64>],
    means: &[DVector<f64>],
    covariances: &[DMatrix<f64>],
) -> Result<Vec<f64>, usize> {
    let k = means.len();
    let gaussians: Vec<Gaussian> = (0..k)
        .map(|j| Gaussian::new(&means[j], &covariances[j]).ok_or(j))
        .collect::<Result<_, _>>()?;
    let mut out = Vec::with_capacity(samples.len() * k);
    for x in samples {
        out.extend(gaussians.iter().map(|g| g.log_density(x)));
    }
    Ok(out)
}

/// Weighted first and second moments of the samples for one state, accumulated
/// over E-steps: `n = Σ w_t`, `s = Σ w_t ξ_t`, `S = Σ w_t ξ_t ξ_tᵀ`.
#[derive(Debug, Clone)]
pub struct Moments {
    /// `n = Σ w_t`.
    pub weight: f64,
    /// `s = Σ w_t ξ_t`.
    pub sum: DVector<f64>,
    /// `S = Σ w_t ξ_t ξ_tᵀ`.
    pub outer: DMatrix<f64>,
}

impl Moments {
    /// No samples yet, in `d` dimensions.
    pub fn zeros(d: usize) -> Self {
        Self {
            weight: 0.0,
            sum: DVector::zeros(d),
            outer: DMatrix::zeros(d, d),
        }
    }

    /// Adds `w · ξ`.
    pub fn add(&mut self, w: f64, x: &[f64]) {
        if w == 0.0 {
            return;
        }
        let d = x.len();
        self.weight += w;
        for r in 0..d {
            self.sum[r] += w * x[r];
            let wr = w * x[r];
            for (c, xc) in x.iter().enumerate().take(r + 1) {
                self.outer[(r, c)] += wr * xc;
            }
        }
    }

    /// Fills the upper triangle of `outer` (only the lower one is accumulated).
    fn outer_full(&self) -> DMatrix<f64> {
        let mut m = self.outer.clone();
        for r in 0..m.nrows() {
            for c in r + 1..m.ncols() {
                m[(r, c)] = m[(c, r)];
            }
        }
        m
    }

    /// The weighted mean `x̄ = s/n` and the centred scatter `S_c = S − n x̄ x̄ᵀ`.
    pub fn mean_and_scatter(&self) -> (DVector<f64>, DMatrix<f64>) {
        let mean = &self.sum / self.weight;
        let mut scatter = self.outer_full() - (&mean * mean.transpose()) * self.weight;
        // Symmetrise against rounding.
        scatter = (&scatter + scatter.transpose()) * 0.5;
        (mean, scatter)
    }
}

/// The M-step of one Gaussian: `μ = x̄`, `Σ = S_c/n + γI` (the regulariser of
/// Algorithm 1, so that a state with few or collinear samples stays positive
/// definite — hmmlearn's `GaussianHMM` fails there, the motivation).
pub fn regularised_fit(m: &Moments, gamma: f64) -> (DVector<f64>, DMatrix<f64>) {
    let (mean, scatter) = m.mean_and_scatter();
    let d = mean.len();
    let cov = scatter / m.weight + DMatrix::identity(d, d) * gamma;
    (mean, cov)
}

/// The expected complete-data log-likelihood of one Gaussian's share of the data,
/// `Q(μ, Σ) = Σ_t w_t log N(ξ_t | μ, Σ)`, from the moments. `None` if `Σ` is not
/// positive definite. Used to keep an M-step only when it does not lower `Q`
/// (generalised EM), so the data log-likelihood never decreases.
pub fn expected_log_likelihood(
    m: &Moments,
    mean: &DVector<f64>,
    cov: &DMatrix<f64>,
) -> Option<f64> {
    let g = Gaussian::new(mean, cov)?;
    let (xbar, scatter) = m.mean_and_scatter();
    let diff = &xbar - mean;
    let spread = scatter + (&diff * diff.transpose()) * m.weight;
    let d = mean.len() as f64;
    Some(
        -0.5 * (m.weight * (d * (2.0 * std::f64::consts::PI).ln() + g.log_det())
            + g.trace_inverse_times(&spread)),
    )
}

/// Seeded k-means (k-means++ seeding, then Lloyd iterations until no label
/// changes, at most `max_iter`). Returns the label of every sample. Fewer distinct
/// samples than `k` is the caller's problem: some clusters then stay empty.
pub fn kmeans<R: Rng + ?Sized>(
    samples: &[&[f64]],
    k: usize,
    max_iter: usize,
    rng: &mut R,
) -> Vec<usize> {
    let n = samples.len();
    let dist2 =
        |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum() };
    let mut centres: Vec<Vec<f64>> = Vec::with_capacity(k);
    centres.push(samples[rng.random_range(0..n)].to_vec());
    let mut nearest: Vec<f64> = samples.iter().map(|x| dist2(x, &centres[0])).collect();
    while centres.len() < k {
        let next = if nearest.iter().all(|&d| d == 0.0) {
            rng.random_range(0..n)
        } else {
            sample_index(&nearest, rng)
        };
        centres.push(samples[next].to_vec());
        let c = centres.last().expect("just pushed");
        for (d, x) in nearest.iter_mut().zip(samples) {
            *d = d.min(dist2(x, c));
        }
    }
    let mut labels = vec![usize::MAX; n];
    for _ in 0..max_iter.max(1) {
        let mut changed = false;
        for (t, x) in samples.iter().enumerate() {
            let mut best = (0, f64::INFINITY);
            for (j, c) in centres.iter().enumerate() {
                let d = dist2(x, c);
                if d < best.1 {
                    best = (j, d);
                }
            }
            if labels[t] != best.0 {
                labels[t] = best.0;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let dim = samples[0].len();
        let mut sums = vec![vec![0.0; dim]; k];
        let mut counts = vec![0usize; k];
        for (t, x) in samples.iter().enumerate() {
            counts[labels[t]] += 1;
            for (s, v) in sums[labels[t]].iter_mut().zip(x.iter()) {
                *s += v;
            }
        }
        for j in 0..k {
            if counts[j] > 0 {
                centres[j] = sums[j].iter().map(|s| s / counts[j] as f64).collect();
            }
        }
    }
    labels
}

/// `log Σ exp(x)`, `−∞` for an empty or all-`−∞` input.
pub fn log_sum_exp(xs: impl Iterator<Item = f64> + Clone) -> f64 {
    let top = xs.clone().fold(f64::NEG_INFINITY, f64::max);
    if top == f64::NEG_INFINITY {
        return top;
    }
    top + xs.map(|x| (x - top).exp()).sum::<f64>().ln()
}

/// `ln x`, with `ln 0 = −∞`.
pub fn ln(x: f64) -> f64 {
    if x > 0.0 {
        x.ln()
    } else {
        f64::NEG_INFINITY
    }
}
