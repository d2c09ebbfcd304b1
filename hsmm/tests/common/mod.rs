//! Shared helpers of the integration tests: known models and demonstrations.
#![allow(dead_code)]

use hsmm::{LearnerParams, Merge, Model, OnlineLearner, RestStatistics};
use nalgebra::{DMatrix, DVector};
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// Learns a model from demonstrations, fed in order.
pub fn learn(demos: &[Vec<Vec<f64>>], names: &[&str], lambda: f64, gamma: f64) -> OnlineLearner {
    let params = LearnerParams::new(lambda, gamma).unwrap();
    let names = names.iter().map(|s| s.to_string()).collect();
    let mut learner = OnlineLearner::new(params, names, 0.01).unwrap();
    for demo in demos {
        learner.begin_demonstration();
        for x in demo {
            learner.observe(x).unwrap();
        }
        learner.end_demonstration();
    }
    learner
}

/// A hand-made model: states on a line, a left-to-right chain `0 → 1 → … → K−1`
/// with a branch `0 → K` (a second terminal) when `branch` is set.
pub fn chain_model(k: usize, branch: bool) -> Model {
    let total = if branch { k + 1 } else { k };
    let mut transitions = DMatrix::zeros(total, total);
    for i in 0..k - 1 {
        transitions[(i, i + 1)] = 1.0;
    }
    if branch {
        transitions[(0, 1)] = 0.7;
        transitions[(0, k)] = 0.3;
    }
    let mut initial = vec![0.0; total];
    initial[0] = 1.0;
    Model {
        model_id: "chain".into(),
        revision: 1,
        dimension_names: vec!["x".into(), "y".into()],
        dt: 0.01,
        lambda: 1.0,
        gamma: 1e-3,
        priors: vec![1.0 / total as f64; total],
        initial,
        means: (0..total)
            .map(|i| {
                if branch && i == k {
                    DVector::from_vec(vec![0.0, 5.0])
                } else {
                    DVector::from_vec(vec![i as f64, 0.0])
                }
            })
            .collect(),
        covariances: (0..total)
            .map(|_| DMatrix::from_row_slice(2, 2, &[0.04, 0.01, 0.01, 0.09]))
            .collect(),
        end_probabilities: (0..total)
            .map(|i| {
                if transitions.row(i).iter().all(|&a| a == 0.0) {
                    1.0
                } else {
                    0.0
                }
            })
            .collect(),
        transitions,
        duration_counts: vec![5; total],
        duration_means: (0..total).map(|i| 6.0 + 2.0 * i as f64).collect(),
        duration_variances: vec![2.0; total],
        goal_names: Vec::new(),
        statistics: None,
    }
}

/// A random valid model: `k` states in `d` dimensions, random SPD covariances,
/// random sparse transitions with at least one terminal state.
pub fn random_model<R: Rng>(rng: &mut R, k: usize, d: usize) -> Model {
    let mut transitions = DMatrix::zeros(k, k);
    for i in 0..k.saturating_sub(1) {
        // Forward edges only (plus a back edge sometimes), so the last state is terminal.
        let mut row = vec![0.0; k];
        for (j, r) in row.iter_mut().enumerate() {
            if j > i && rng.random::<f64>() < 0.6 || j == i + 1 {
                *r = rng.random::<f64>() + 0.05;
            }
        }
        if i > 0 && rng.random::<f64>() < 0.2 {
            row[i - 1] = rng.random::<f64>() + 0.05;
        }
        let total: f64 = row.iter().sum();
        for j in 0..k {
            transitions[(i, j)] = row[j] / total;
        }
    }
    let dist = |rng: &mut R| {
        let w: Vec<f64> = (0..k).map(|_| rng.random::<f64>() + 0.01).collect();
        let t: f64 = w.iter().sum();
        w.into_iter().map(|x| x / t).collect::<Vec<_>>()
    };
    Model {
        model_id: "random".into(),
        revision: 7,
        dimension_names: (0..d).map(|i| format!("q{i}")).collect(),
        dt: 0.01,
        lambda: 0.5,
        gamma: 1e-3,
        priors: dist(rng),
        initial: dist(rng),
        means: (0..k)
            .map(|_| DVector::from_fn(d, |_, _| rng.random::<f64>() * 2.0 - 1.0))
            .collect(),
        covariances: (0..k).map(|_| random_spd(rng, d)).collect(),
        end_probabilities: (0..k)
            .map(|i| {
                if i == k - 1 {
                    1.0
                } else if rng.random::<f64>() < 0.3 {
                    rng.random::<f64>() * 0.5
                } else {
                    0.0
                }
            })
            .collect(),
        transitions,
        duration_counts: vec![3; k],
        duration_means: (0..k).map(|_| 1.0 + rng.random::<f64>() * 8.0).collect(),
        duration_variances: (0..k).map(|_| rng.random::<f64>() * 4.0).collect(),
        goal_names: Vec::new(),
        statistics: None,
    }
}

/// `G Gᵀ + 0.01 I` for a random `G`.
pub fn random_spd<R: Rng>(rng: &mut R, d: usize) -> DMatrix<f64> {
    let g = DMatrix::from_fn(d, d, |_, _| rng.random::<f64>() * 0.6 - 0.3);
    &g * g.transpose() + DMatrix::identity(d, d) * 0.01
}

/// Noisy 2-D demonstrations of one path (a smooth reach from (0,0) to (1,0.5) with
/// a bump), each with its own timing, ending with a dwell at the goal.
pub fn path_demos<R: Rng>(rng: &mut R, n: usize, noise: f64) -> Vec<Vec<Vec<f64>>> {
    let gauss = Normal::new(0.0, noise).unwrap();
    (0..n)
        .map(|_| {
            let moving = 120 + rng.random_range(0..40);
            let dwell = 60 + rng.random_range(0..20);
            let bump = 0.3 + rng.random::<f64>() * 0.05;
            (0..moving + dwell)
                .map(|t| {
                    let s = (t as f64 / moving as f64).min(1.0);
                    let s = s * s * (3.0 - 2.0 * s);
                    let x = s;
                    let y = 0.5 * s + bump * (std::f64::consts::PI * s).sin();
                    vec![x + gauss.sample(rng), y + gauss.sample(rng)]
                })
                .collect()
        })
        .collect()
}

/// Rest at `from`, a minimum-jerk move to `to` in `move_steps`, rest at `to`.
pub fn reach(from: [f64; 2], to: [f64; 2], move_steps: usize, rest_steps: usize) -> Vec<Vec<f64>> {
    let mut out = vec![from.to_vec(); rest_steps];
    for n in 1..=move_steps {
        let t = n as f64 / move_steps as f64;
        let s = t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
        out.push(vec![
            from[0] + s * (to[0] - from[0]),
            from[1] + s * (to[1] - from[1]),
        ]);
    }
    out.extend(std::iter::repeat_n(to.to_vec(), rest_steps));
    out
}

/// The rest-aware learner's statistics of a model learned with `RestParams`.
pub fn rest_statistics(m: &Model) -> &RestStatistics {
    m.statistics.as_ref().unwrap().rest.as_ref().unwrap()
}

/// Follows a merge in labels learned so far: every label to its index after it.
pub fn remap(labels: &mut [Vec<usize>], m: Merge) {
    for l in labels.iter_mut().flatten() {
        *l = m.map(*l);
    }
}

/// Runs the `hsmm` binary of this package with `args`; its standard output.
/// Panics, with its standard error, when it fails.
pub fn hsmm_ok(args: &[&str]) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hsmm"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "hsmm {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}
