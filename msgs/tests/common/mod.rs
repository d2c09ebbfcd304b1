//! A valid model to build messages from.

use hsmm::Model;
use nalgebra::{DMatrix, DVector};

/// Baxter's left-arm joint names.
pub const LEFT: [&str; 7] = [
    "left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2",
];

/// A valid `k`-state model over `names`: a left-to-right chain ending in a
/// terminal state, distinct SPD covariances with correlations, exact values.
pub fn chain_model(k: usize, names: &[&str]) -> Model {
    let d = names.len();
    let mut transitions = DMatrix::zeros(k, k);
    for i in 0..k.saturating_sub(1) {
        transitions[(i, i + 1)] = 1.0;
    }
    let covariances = (0..k)
        .map(|i| {
            // A·Aᵀ + I with A lower triangular: symmetric positive definite.
            let a = DMatrix::from_fn(d, d, |r, c| {
                if c <= r {
                    0.125 * (1 + r + c + i) as f64
                } else {
                    0.0
                }
            });
            &a * a.transpose() + DMatrix::identity(d, d)
        })
        .collect();
    let mut initial = vec![0.0; k];
    initial[0] = 1.0;
    Model {
        model_id: "0f8c2b1e-7d4a-4c3b-9e2f-5a6b7c8d9e0f".to_string(),
        revision: 42,
        dimension_names: names.iter().map(|s| s.to_string()).collect(),
        dt: 0.02,
        lambda: 0.35,
        gamma: 1e-4,
        priors: vec![1.0 / k as f64; k],
        initial,
        means: (0..k)
            .map(|i| DVector::from_fn(d, |r, _| 0.1 * i as f64 - 0.03 * r as f64))
            .collect(),
        covariances,
        transitions,
        // Only the last state, which is terminal, ends the task.
        end_probabilities: (0..k).map(|i| if i + 1 == k { 1.0 } else { 0.0 }).collect(),
        duration_counts: (0..k as u64).map(|i| 6 + i).collect(),
        duration_means: (0..k).map(|i| 10.0 + i as f64).collect(),
        duration_variances: (0..k).map(|i| 2.5 + 0.5 * i as f64).collect(),
        goal_names: Vec::new(),
        statistics: None,
    }
}
