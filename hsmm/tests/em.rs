//! Batch HSMM EM (`hsmm::em`), the HMM special case (`hsmm::hmm`) and model
//! comparison (`hsmm::compare`).

mod common;

use hsmm::compare::hungarian;
use hsmm::em::{fit, gmm_log_likelihood, log_likelihood};
use hsmm::hmm::{fit_hmm, GaussianHmm};
use hsmm::{
    compare, Chain, DurationModel, DurationSettings, EmError, EmSettings, Emissions, ForwardFilter,
    Generator, Init, Model, Start,
};
use nalgebra::DMatrix;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn names(d: usize) -> Vec<String> {
    (0..d).map(|i| format!("x{i}")).collect()
}

/// Demonstrations drawn from a model: a stochastic state sequence, then a sample
/// of each state's Gaussian at every step.
fn sample_demos(model: &Model, n: usize, steps: usize, seed: u64) -> Vec<Vec<Vec<f64>>> {
    let generator = Generator::new(model, DurationSettings::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).unwrap();
    (0..n)
        .map(|_| {
            let states = generator
                .stochastic(&Start::Initial, steps, None, &mut rng)
                .unwrap();
            states
                .iter()
                .map(|&q| {
                    let l = model.covariances[q].clone().cholesky().unwrap().l();
                    let z = nalgebra::DVector::from_fn(model.dimension(), |_, _| {
                        normal.sample(&mut rng)
                    });
                    (&model.means[q] + l * z).iter().copied().collect()
                })
                .collect()
        })
        .collect()
}

fn non_decreasing(history: &[f64]) {
    for w in history.windows(2) {
        assert!(
            w[1] >= w[0] - 1e-9 * w[0].abs(),
            "log-likelihood decreased: {} -> {} in {history:?}",
            w[0],
            w[1]
        );
    }
}

#[test]
fn log_likelihood_equals_the_forward_filters_scale() {
    // Two independent implementations of the same HSMM likelihood: the log-space
    // stay-based recursion of em.rs and the normalised (state, remaining) table of
    // forward.rs.
    let model = common::chain_model(4, true);
    let demos = sample_demos(&model, 3, 40, 11);
    let settings = DurationSettings::default();
    let chain = Chain::new(&model, settings).unwrap();
    let d_max = DurationModel::new(&model, settings).unwrap().d_max();
    let emissions = Emissions::new(&model);
    for demo in &demos {
        let mut f = ForwardFilter::new(&chain, &model.initial).unwrap();
        let mut ll = vec![0.0; model.state_count()];
        for (t, x) in demo.iter().enumerate() {
            if t > 0 {
                f.advance();
            }
            emissions.log_likelihoods(x, &mut ll);
            f.observe(&ll).unwrap();
        }
        let em_settings = EmSettings {
            max_duration: Some(d_max),
            ..EmSettings::default()
        };
        let ours = log_likelihood(&model, std::slice::from_ref(demo), &em_settings).unwrap();
        assert!(
            (ours - f.log_scale()).abs() < 1e-8 * ours.abs().max(1.0),
            "em {ours} vs forward {}",
            f.log_scale()
        );
    }
}

#[test]
fn em_from_kmeans_never_lowers_the_likelihood_and_recovers_the_means() {
    let truth = common::chain_model(4, false);
    let demos = sample_demos(&truth, 6, 40, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let settings = EmSettings {
        max_iter: 30,
        tolerance: 0.0,
        ..EmSettings::default()
    };
    let r = fit(
        &demos,
        &names(2),
        0.01,
        Init::KMeans { states: 4 },
        &settings,
        &mut rng,
    )
    .unwrap();
    assert_eq!(r.log_likelihoods.len(), 31);
    non_decreasing(&r.log_likelihoods);
    assert!(r.log_likelihoods.last().unwrap() > &r.log_likelihoods[0]);
    r.model.validate().unwrap();
    let cmp = compare(&truth, &r.model, &demos, &EmSettings::default()).unwrap();
    assert!(cmp.mean_distance_max < 0.15, "{cmp:#?}");
    // The chain 0 → 1 → 2 → 3 is found: each matched state moves on to the next.
    for m in &cmp.matches {
        if m.a < 3 {
            let next = cmp.matches.iter().find(|x| x.a == m.a + 1).unwrap().b;
            assert!(
                r.model.transitions[(m.b, next)] > 0.9,
                "{}",
                r.model.transitions
            );
        }
    }
    // Durations of the middle states (6 + 2i steps) are recovered within 1.5 steps.
    for m in cmp.matches.iter().filter(|m| (1..3).contains(&m.a)) {
        assert!(m.duration_mean_difference < 1.5, "{m:?}");
    }
}

#[test]
fn em_from_the_online_model_improves_it_and_stays_a_valid_model() {
    let truth = common::chain_model(3, true);
    let demos = sample_demos(&truth, 8, 40, 21);
    let online = common::learn(&demos, &["x", "y"], 0.6, 1e-3)
        .model()
        .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let settings = EmSettings {
        max_iter: 20,
        tolerance: 0.0,
        ..EmSettings::default()
    };
    let r = fit(
        &demos,
        &names(2),
        0.01,
        Init::Model(&online),
        &settings,
        &mut rng,
    )
    .unwrap();
    non_decreasing(&r.log_likelihoods);
    assert_eq!(r.model.state_count(), online.state_count());
    // Round trip through the file format, and the model can be sampled.
    let back = Model::from_json(&r.model.to_json()).unwrap();
    assert_eq!(back, r.model);
    let g = Generator::new(&back, DurationSettings::default()).unwrap();
    let states = g.stochastic(&Start::Initial, 100, None, &mut rng).unwrap();
    assert_eq!(states.len(), 100);
    // Zeros of the online model's transition graph stay zeros.
    for i in 0..online.state_count() {
        for j in 0..online.state_count() {
            if online.transitions[(i, j)] == 0.0 {
                assert_eq!(r.model.transitions[(i, j)], 0.0);
            }
        }
    }
    let before = log_likelihood(&online, &demos, &EmSettings::default()).unwrap();
    let after = log_likelihood(&r.model, &demos, &EmSettings::default()).unwrap();
    assert!(after > before, "{before} -> {after}");
}

#[test]
fn degenerate_seven_dimensional_data_with_many_states_stays_positive_definite() {
    // hmmlearn's failure mode: a joint that never moves, two that move together,
    // and more states than the data can support. γI keeps every Σ_i SPD.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let demos: Vec<Vec<Vec<f64>>> = (0..3)
        .map(|_| {
            (0..200)
                .map(|t| {
                    let s = t as f64 / 200.0 + rng.random_range(-0.002..0.002);
                    vec![0.3, s, 2.0 * s, -s, (3.0 * s).sin(), 0.1 * s * s, 1.0]
                })
                .collect()
        })
        .collect();
    let settings = EmSettings {
        max_iter: 15,
        tolerance: 0.0,
        ..EmSettings::default()
    };
    let r = fit(
        &demos,
        &names(7),
        0.01,
        Init::KMeans { states: 59 },
        &settings,
        &mut rng,
    )
    .unwrap();
    r.model.validate().unwrap();
    non_decreasing(&r.log_likelihoods);
    for s in &r.model.covariances {
        let min = s.clone().symmetric_eigen().eigenvalues.min();
        assert!(min >= 0.99e-4, "smallest eigenvalue {min}");
    }
}

#[test]
fn ten_thousand_samples_do_not_underflow() {
    let truth = common::chain_model(5, false);
    let demo = sample_demos(&truth, 1, 10_000, 4).remove(0);
    assert_eq!(demo.len(), 10_000);
    let ll = log_likelihood(&truth, std::slice::from_ref(&demo), &EmSettings::default()).unwrap();
    assert!(ll.is_finite());
    let gmm = gmm_log_likelihood(&truth, std::slice::from_ref(&demo)).unwrap();
    assert!(gmm.is_finite());
    // Most of the sequence is the absorbing last state: the HSMM explains the data
    // at least as well as the mixture (which spreads the prior over all states).
    assert!(ll > gmm, "{ll} vs {gmm}");
}

#[test]
fn bad_inputs_are_named() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let s = EmSettings::default();
    let demos = vec![vec![vec![0.0, 1.0], vec![0.0]]];
    let e = fit(
        &demos,
        &names(2),
        0.01,
        Init::KMeans { states: 1 },
        &s,
        &mut rng,
    )
    .unwrap_err();
    assert_eq!(
        e,
        EmError::Dimension {
            sequence: 0,
            sample: 1,
            expected: 2,
            found: 1
        }
    );
    assert!(e.to_string().contains("demonstration 0, sample 1"));
    let demos = vec![vec![vec![0.0, f64::NAN]]];
    let e = fit(
        &demos,
        &names(2),
        0.01,
        Init::KMeans { states: 1 },
        &s,
        &mut rng,
    )
    .unwrap_err();
    assert!(matches!(e, EmError::NotFinite { .. }));
    let demos = vec![vec![vec![0.0, 1.0]; 3]];
    let e = fit(
        &demos,
        &names(2),
        0.01,
        Init::KMeans { states: 4 },
        &s,
        &mut rng,
    )
    .unwrap_err();
    assert_eq!(
        e,
        EmError::TooFewSamples {
            states: 4,
            samples: 3
        }
    );
    let e = fit(
        &[vec![]],
        &names(2),
        0.01,
        Init::KMeans { states: 1 },
        &s,
        &mut rng,
    )
    .unwrap_err();
    assert_eq!(e, EmError::NoData);
    let bad = EmSettings { gamma: 0.0, ..s };
    let e = fit(
        &demos,
        &names(2),
        0.01,
        Init::KMeans { states: 1 },
        &bad,
        &mut rng,
    )
    .unwrap_err();
    assert!(e.to_string().contains("gamma"), "{e}");
}

#[test]
fn comparing_a_model_with_itself_shows_no_difference() {
    let model = common::chain_model(4, true);
    let demos = sample_demos(&model, 2, 30, 1);
    let c = compare(&model, &model, &demos, &EmSettings::default()).unwrap();
    assert_eq!(c.matches.len(), model.state_count());
    for m in &c.matches {
        assert_eq!(m.a, m.b);
        assert!(m.covariance_divergence.abs() < 1e-12);
    }
    assert_eq!(c.mean_distance_max, 0.0);
    assert!(c.transition_difference_mean.abs() < 1e-12);
    assert_eq!(
        c.a.hsmm_log_likelihood_per_sample,
        c.b.hsmm_log_likelihood_per_sample
    );
}

#[test]
fn hmm_baum_welch_never_lowers_the_likelihood() {
    let truth = common::chain_model(3, false);
    let demos = sample_demos(&truth, 4, 50, 8);
    let init = GaussianHmm {
        startprob: vec![0.5, 0.3, 0.2],
        transmat: vec![
            vec![0.8, 0.1, 0.1],
            vec![0.1, 0.8, 0.1],
            vec![0.1, 0.1, 0.8],
        ],
        means: vec![vec![0.5, 0.2], vec![1.5, -0.1], vec![2.5, 0.3]],
        covars: vec![vec![vec![1.0, 0.0], vec![0.0, 1.0]]; 3],
    };
    let r = fit_hmm(&demos, &init, 25, 1e-6).unwrap();
    assert_eq!(r.log_likelihoods.len(), 26);
    non_decreasing(&r.log_likelihoods);
    assert!(r.log_likelihoods[25] > r.log_likelihoods[0] + 1.0);
}

/// Every assignment of `n ≤ m` rows to distinct columns, the cheapest's cost.
fn brute_force(cost: &DMatrix<f64>) -> f64 {
    fn go(cost: &DMatrix<f64>, row: usize, used: &mut Vec<bool>) -> f64 {
        if row == cost.nrows() {
            return 0.0;
        }
        let mut best = f64::INFINITY;
        for j in 0..cost.ncols() {
            if !used[j] {
                used[j] = true;
                best = best.min(cost[(row, j)] + go(cost, row + 1, used));
                used[j] = false;
            }
        }
        best
    }
    go(cost, 0, &mut vec![false; cost.ncols()])
}

proptest! {
    #[test]
    fn hungarian_finds_the_cheapest_assignment(n in 1usize..6, m in 1usize..6, seed in 0u64..1000) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let cost = DMatrix::from_fn(n, m, |_, _| rng.random_range(0.0..10.0));
        let pairs = hungarian(&cost);
        prop_assert_eq!(pairs.len(), n.min(m));
        let mut rows: Vec<_> = pairs.iter().map(|p| p.0).collect();
        let mut cols: Vec<_> = pairs.iter().map(|p| p.1).collect();
        rows.dedup();
        cols.sort_unstable();
        cols.dedup();
        prop_assert_eq!(rows.len(), n.min(m));
        prop_assert_eq!(cols.len(), n.min(m));
        let total: f64 = pairs.iter().map(|&(i, j)| cost[(i, j)]).sum();
        let best = if n <= m { brute_force(&cost) } else { brute_force(&cost.transpose()) };
        prop_assert!((total - best).abs() < 1e-9, "{} vs {}", total, best);
    }
}
