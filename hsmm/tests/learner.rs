//! The online learner against the contract of the algorithm notes §1.

mod common;

use approx::assert_relative_eq;
use hsmm::{LearnError, LearnerParams, Model, OnlineLearner};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Demonstrations as random walks in a small box, so that states get shared.
fn demos_strategy() -> impl Strategy<Value = Vec<Vec<Vec<f64>>>> {
    let sample = prop::collection::vec(-1.0f64..1.0, 3);
    let demo = prop::collection::vec(sample, 0..40);
    prop::collection::vec(demo, 1..5)
}

/// What the learner should have produced, recomputed by brute force from the
/// samples and the learner's own assignments.
struct Replay {
    assigned: Vec<Vec<Vec<f64>>>,
    starts: Vec<u64>,
    transitions: Vec<Vec<u64>>,
    runs: Vec<Vec<f64>>,
    ends: Vec<u64>,
}

fn replay(demos: &[Vec<Vec<f64>>], lambda: f64, gamma: f64) -> (OnlineLearner, Replay) {
    let params = LearnerParams::new(lambda, gamma).unwrap();
    let mut l = OnlineLearner::new(params, vec!["a".into(), "b".into(), "c".into()], 0.01).unwrap();
    let mut r = Replay {
        assigned: vec![],
        starts: vec![],
        transitions: vec![],
        runs: vec![],
        ends: vec![],
    };
    for demo in demos {
        l.begin_demonstration();
        let mut prev: Option<(usize, f64)> = None;
        for x in demo {
            let a = l.observe(x).unwrap();
            if a.created {
                r.assigned.push(vec![]);
                r.starts.push(0);
                r.runs.push(vec![]);
                r.ends.push(0);
                for row in &mut r.transitions {
                    row.push(0);
                }
                r.transitions.push(vec![0; r.assigned.len()]);
            }
            r.assigned[a.state].push(x.clone());
            prev = match prev {
                None => {
                    r.starts[a.state] += 1;
                    Some((a.state, 1.0))
                }
                Some((p, n)) if p == a.state => Some((p, n + 1.0)),
                Some((p, n)) => {
                    r.runs[p].push(n);
                    r.transitions[p][a.state] += 1;
                    Some((a.state, 1.0))
                }
            };
        }
        l.end_demonstration();
        if let Some((p, n)) = prev {
            r.runs[p].push(n);
            r.ends[p] += 1;
        }
    }
    (l, r)
}

proptest! {
    /// Every covariance equals the biased sample covariance of its samples plus γI,
    /// every mean their average; counts, priors, transitions and duration statistics
    /// agree with a brute-force recount.
    #[test]
    fn statistics_match_a_recount(demos in demos_strategy(), lambda in 0.3f64..2.0, gamma in 1e-4f64..1e-1) {
        let (learner, r) = replay(&demos, lambda, gamma);
        let Some(model) = learner.model() else {
            prop_assert!(demos.iter().all(|d| d.is_empty()));
            return Ok(());
        };
        model.validate().unwrap();
        let n_total: usize = r.assigned.iter().map(|s| s.len()).sum();
        for (i, samples) in r.assigned.iter().enumerate() {
            let n = samples.len() as f64;
            let mean = samples.iter().fold(DVector::zeros(3), |acc, x| acc + DVector::from_column_slice(x)) / n;
            let mut cov = DMatrix::identity(3, 3) * gamma;
            for x in samples {
                let e = DVector::from_column_slice(x) - &mean;
                cov += &e * e.transpose() / n;
            }
            prop_assert!((&model.means[i] - &mean).amax() < 1e-10);
            prop_assert!((&model.covariances[i] - &cov).amax() < 1e-10);
            prop_assert!((model.priors[i] - n / n_total as f64).abs() < 1e-12);
            // DP-means: every sample is within λ of the mean it was compared with,
            // so the learned mean stays within λ of each assigned sample's nearest…
            // the exact check is the recount above; here, the state count is at most N.
            let stats = model.statistics.as_ref().unwrap();
            prop_assert_eq!(stats.start_counts[i], r.starts[i]);
            prop_assert_eq!(&stats.transition_counts[i], &r.transitions[i]);
            let runs = &r.runs[i];
            prop_assert_eq!(model.duration_counts[i], runs.len() as u64);
            if !runs.is_empty() {
                let m = runs.iter().sum::<f64>() / runs.len() as f64;
                prop_assert!((model.duration_means[i] - m).abs() < 1e-9);
                let var = if runs.len() >= 2 {
                    runs.iter().map(|d| (d - m).powi(2)).sum::<f64>() / (runs.len() - 1) as f64
                } else { 0.0 };
                prop_assert!((model.duration_variances[i] - var).abs() < 1e-9);
            }
            prop_assert_eq!(stats.transition_counts[i][i], 0);
            prop_assert_eq!(stats.end_counts[i], r.ends[i]);
            let out: u64 = r.transitions[i].iter().sum();
            let tau = if out == 0 { 1.0 } else { r.ends[i] as f64 / (r.ends[i] + out) as f64 };
            prop_assert!((model.end_probabilities[i] - tau).abs() < 1e-12);
        }
    }

    /// Assignment is DP-means: a new state exactly when every mean is farther than λ.
    #[test]
    fn new_state_iff_farther_than_lambda(demos in demos_strategy(), lambda in 0.3f64..2.0) {
        let params = LearnerParams::new(lambda, 1e-3).unwrap();
        let mut l = OnlineLearner::new(params, vec!["a".into(), "b".into(), "c".into()], 0.01).unwrap();
        for demo in &demos {
            l.begin_demonstration();
            for x in demo {
                let before = l.model();
                let a = l.observe(x).unwrap();
                let nearest = before.as_ref().map(|m| {
                    m.means.iter().map(|mu| (DVector::from_column_slice(x) - mu).norm()).fold(f64::INFINITY, f64::min)
                });
                match nearest {
                    None => prop_assert!(a.created),
                    Some(dist) => prop_assert_eq!(a.created, dist > lambda),
                }
            }
            l.end_demonstration();
        }
    }

    /// The revision grows with every change and never otherwise.
    #[test]
    fn revision_is_monotonic(demos in demos_strategy()) {
        let params = LearnerParams::new(0.5, 1e-3).unwrap();
        let mut l = OnlineLearner::new(params, vec!["a".into(), "b".into(), "c".into()], 0.01).unwrap();
        let mut last = l.revision();
        for demo in &demos {
            l.begin_demonstration();
            prop_assert_eq!(l.revision(), last);
            for x in demo {
                l.observe(x).unwrap();
                prop_assert!(l.revision() > last);
                last = l.revision();
            }
            let before = l.model();
            l.end_demonstration();
            if demo.is_empty() {
                prop_assert_eq!(l.revision(), last);
            } else {
                prop_assert!(l.revision() > last);
                prop_assert!(l.model() != before);
            }
            last = l.revision();
        }
    }
}

#[test]
fn parameters_are_checked_once() {
    for (l, g) in [
        (0.0, 1.0),
        (-1.0, 1.0),
        (f64::NAN, 1.0),
        (1.0, 0.0),
        (1.0, f64::INFINITY),
    ] {
        assert!(matches!(
            LearnerParams::new(l, g),
            Err(LearnError::BadParameter { .. })
        ));
    }
    let p = LearnerParams::new(1.0, 1.0).unwrap();
    assert!(OnlineLearner::new(p, vec![], 0.01).is_err());
    assert!(OnlineLearner::new(p, vec!["a".into(), "a".into()], 0.01).is_err());
    assert!(OnlineLearner::new(p, vec!["a".into()], 0.0).is_err());
}

#[test]
fn bad_samples_change_nothing() {
    let p = LearnerParams::new(0.5, 1e-3).unwrap();
    let mut l = OnlineLearner::new(p, vec!["a".into(), "b".into()], 0.01).unwrap();
    assert_eq!(l.observe(&[0.0, 0.0]), Err(LearnError::NoDemonstration));
    l.begin_demonstration();
    l.observe(&[0.0, 0.0]).unwrap();
    let (before, rev) = (l.model(), l.revision());
    assert!(matches!(
        l.observe(&[0.0]),
        Err(LearnError::WrongDimension {
            expected: 2,
            found: 1
        })
    ));
    let err = l.observe(&[0.0, f64::NAN]).unwrap_err();
    assert!(err.to_string().contains("(b)"), "{err}");
    assert!(l.observe(&[f64::INFINITY, 0.0]).is_err());
    assert_eq!(l.model(), before);
    assert_eq!(l.revision(), rev);
}

#[test]
fn transitions_never_cross_demonstrations() {
    // Demo 1 ends in state A, demo 2 starts in state B: no A → B transition.
    let demos = vec![vec![vec![0.0, 0.0]; 5], vec![vec![10.0, 0.0]; 5]];
    let l = common::learn(&demos, &["x", "y"], 1.0, 1e-3);
    let m = l.model().unwrap();
    assert_eq!(m.state_count(), 2);
    assert!(m.terminal_states() == vec![0, 1]);
    assert_eq!(m.initial, vec![0.5, 0.5]);
    assert_eq!(m.duration_means, vec![5.0, 5.0]);
    assert_eq!(m.end_probabilities, vec![1.0, 1.0]);
}

#[test]
fn an_end_state_left_by_flicker_still_ends_the_task() {
    // Three demonstrations end in B; one flickers B → A → B at the end. B has an
    // outgoing transition, so it is not terminal, but the task ends there 3 times
    // out of the 4 times a stay of B ended.
    let (a, b) = (vec![0.0, 0.0], vec![3.0, 0.0]);
    let plain: Vec<Vec<f64>> = [vec![a.clone(); 5], vec![b.clone(); 8]].concat();
    let flicker: Vec<Vec<f64>> = [
        vec![a.clone(); 5],
        vec![b.clone(); 4],
        vec![a.clone()],
        vec![b.clone(); 4],
    ]
    .concat();
    let m = common::learn(&[plain.clone(), flicker, plain], &["x", "y"], 1.0, 1e-3)
        .model()
        .unwrap();
    assert!(m.terminal_states().is_empty());
    assert_eq!(m.end_states(), vec![1]);
    assert_eq!(m.end_probabilities[1], 0.75);
    assert_eq!(m.end_probabilities[0], 0.0);
}

#[test]
fn memory_does_not_grow_with_samples() {
    // 200k samples from three fixed regions: the state count settles and so does the
    // size of everything the learner keeps (its JSON has a bounded length).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 0.05).unwrap();
    let p = LearnerParams::new(0.5, 1e-3).unwrap();
    let mut l = OnlineLearner::new(p, vec!["x".into(), "y".into()], 0.01).unwrap();
    let mut sizes = vec![];
    for demo in 0..2000 {
        l.begin_demonstration();
        for t in 0..100 {
            let c = (t / 34) as f64 * 3.0;
            l.observe(&[c + noise.sample(&mut rng), noise.sample(&mut rng)])
                .unwrap();
        }
        l.end_demonstration();
        if demo % 500 == 499 {
            sizes.push((l.state_count(), l.model().unwrap().to_json().len()));
        }
    }
    assert!(sizes.iter().all(|&(k, _)| k == 3), "{sizes:?}");
    let (first, last) = (sizes[0].1 as f64, sizes.last().unwrap().1 as f64);
    assert!(
        last < first * 1.1,
        "model grew from {first} to {last} bytes"
    );
}

#[test]
fn recovers_a_known_hsmm() {
    // Ground truth: four well separated 2-D Gaussians, chain 0 → 1 → {2 (p 0.6), 3 (p 0.4)},
    // Gaussian durations; 60 demonstrations drawn from it.
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let centres = [[0.0, 0.0], [4.0, 0.0], [8.0, 3.0], [8.0, -3.0]];
    let dur: [(f64, f64); 4] = [(20.0, 3.0), (15.0, 2.0), (30.0, 4.0), (25.0, 3.0)];
    let noise = Normal::new(0.0, 0.3).unwrap();
    let mut demos = vec![];
    let mut branch_counts = [0usize; 2];
    for _ in 0..60 {
        let last = if rng.random::<f64>() < 0.6 { 2 } else { 3 };
        branch_counts[last - 2] += 1;
        let mut demo = vec![];
        for s in [0, 1, last] {
            let d = Normal::new(dur[s].0, dur[s].1)
                .unwrap()
                .sample(&mut rng)
                .round()
                .max(1.0);
            for _ in 0..d as usize {
                demo.push(vec![
                    centres[s][0] + noise.sample(&mut rng),
                    centres[s][1] + noise.sample(&mut rng),
                ]);
            }
        }
        demos.push(demo);
    }
    let m = common::learn(&demos, &["x", "y"], 2.0, 1e-4)
        .model()
        .unwrap();
    assert_eq!(m.state_count(), 4, "{}", m.to_json());
    // Map learned states to true states by nearest centre.
    let truth: Vec<usize> = m
        .means
        .iter()
        .map(|mu| {
            (0..4)
                .min_by(|&a, &b| {
                    let da = (mu[0] - centres[a][0]).hypot(mu[1] - centres[a][1]);
                    let db = (mu[0] - centres[b][0]).hypot(mu[1] - centres[b][1]);
                    da.total_cmp(&db)
                })
                .unwrap()
        })
        .collect();
    let state_of = |t: usize| truth.iter().position(|&s| s == t).unwrap();
    for t in 0..4 {
        let i = state_of(t);
        assert!((m.means[i][0] - centres[t][0]).abs() < 0.1);
        assert!((m.means[i][1] - centres[t][1]).abs() < 0.1);
        // Covariance ≈ 0.09 I (+γ).
        assert_relative_eq!(m.covariances[i][(0, 0)], 0.09, max_relative = 0.2);
        assert!(m.covariances[i][(0, 1)].abs() < 0.03);
        assert!((m.duration_means[i] - dur[t].0).abs() < 1.5, "state {t}");
        assert_relative_eq!(m.duration_variances[i].sqrt(), dur[t].1, max_relative = 0.4);
    }
    assert_eq!(m.initial[state_of(0)], 1.0);
    assert_eq!(m.transitions[(state_of(0), state_of(1))], 1.0);
    let p2 = m.transitions[(state_of(1), state_of(2))];
    assert_relative_eq!(p2, branch_counts[0] as f64 / 60.0, epsilon = 1e-12);
    assert!((p2 - 0.6).abs() < 0.15);
    assert_eq!(m.terminal_states().len(), 2);
}

#[test]
fn resuming_from_a_saved_model_equals_learning_in_one_go() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let demos = common::path_demos(&mut rng, 6, 0.01);
    let all = common::learn(&demos, &["x", "y"], 0.15, 1e-4);
    let first = common::learn(&demos[..3], &["x", "y"], 0.15, 1e-4);
    let saved = first.model().unwrap().to_json();
    let mut resumed = OnlineLearner::from_model(&Model::from_json(&saved).unwrap()).unwrap();
    assert_eq!(resumed.revision(), first.revision());
    for demo in &demos[3..] {
        resumed.begin_demonstration();
        for x in demo {
            resumed.observe(x).unwrap();
        }
        resumed.end_demonstration();
    }
    assert_eq!(resumed.model(), all.model());
    assert_eq!(resumed.revision(), all.revision());
}

#[test]
fn resuming_needs_statistics() {
    let mut m = common::chain_model(3, false);
    m.statistics = None;
    assert_eq!(
        OnlineLearner::from_model(&m).unwrap_err(),
        LearnError::NoStatistics
    );
}
