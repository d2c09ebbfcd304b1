//! The fast forward variable against the direct form of eq. (1).
#![allow(clippy::needless_range_loop)] // the reference is clearer written with indices

mod common;

use hsmm::forward::{Chain, Emissions, ForwardFilter};
use hsmm::{DurationSettings, Model};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Eq. (1) written out, unscaled:
/// `α_{i,t} = Π_i p_i(t) ∏_{s=1..t} N_{s,i} + Σ_j Σ_{d=1..t−1} α_{j,t−d} (1 − τ_j) a_ji p_i(d) ∏_{s=t−d+1..t} N_{s,i}`,
/// with `p_i(d) = 0` beyond `d_max` (`τ_j = 0` is the paper's eq. (1)), and the
/// ended mass `ω_{i,t} = N_{t,i} (ω_{i,t−1} + τ_i α_{i,t−1})`. `obs[t][i]` is `N_{t+1,i}`.
/// Returns `(α, ω)` per step.
fn direct(model: &Model, chain: &Chain, obs: &[Vec<f64>]) -> Vec<(Vec<f64>, Vec<f64>)> {
    let k = model.state_count();
    let d_max = chain.durations().d_max();
    let p = |i: usize, d: usize| {
        if d >= 1 && d <= d_max {
            chain.durations().pmf(i)[d - 1]
        } else {
            0.0
        }
    };
    let prod =
        |i: usize, from: usize, to: usize| (from..=to).map(|s| obs[s - 1][i]).product::<f64>();
    let tau = |j: usize| chain.end_probability(j);
    let mut alpha: Vec<Vec<f64>> = vec![];
    let mut omega: Vec<Vec<f64>> = vec![];
    for t in 1..=obs.len() {
        let mut row = vec![0.0; k];
        let mut ended = vec![0.0; k];
        for i in 0..k {
            let mut a = model.initial[i] * p(i, t) * prod(i, 1, t);
            for j in 0..k {
                for d in 1..t {
                    a += alpha[t - d - 1][j]
                        * (1.0 - tau(j))
                        * model.transitions[(j, i)]
                        * p(i, d)
                        * prod(i, t - d + 1, t);
                }
            }
            row[i] = a;
            if t > 1 {
                ended[i] = obs[t - 1][i] * (omega[t - 2][i] + tau(i) * alpha[t - 2][i]);
            }
        }
        alpha.push(row);
        omega.push(ended);
    }
    alpha.into_iter().zip(omega).collect()
}

fn random_obs<R: Rng>(rng: &mut R, k: usize, t: usize) -> Vec<Vec<f64>> {
    (0..t)
        .map(|_| (0..k).map(|_| rng.random::<f64>() + 0.01).collect())
        .collect()
}

proptest! {
    /// The fast form's `β_t(i, 1)`, rescaled, equals eq. (1)'s `α_{i,t}`.
    #[test]
    fn fast_equals_direct(seed in 0u64..10_000, k in 1usize..6, t in 1usize..25, with_obs in any::<bool>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let model = common::random_model(&mut rng, k, 2);
        let chain = Chain::new(&model, DurationSettings { min_variance: 0.5, max_duration: 12 }).unwrap();
        let obs = if with_obs { random_obs(&mut rng, k, t) } else { vec![vec![1.0; k]; t] };
        let reference = direct(&model, &chain, &obs);
        let mut f = ForwardFilter::new(&chain, &model.initial).unwrap();
        for step in 0..t {
            if step > 0 {
                f.advance();
            }
            let logs: Vec<f64> = obs[step].iter().map(|x| x.ln()).collect();
            f.observe(&logs).unwrap();
            let scale = f.log_scale().exp();
            let (alpha, omega) = &reference[step];
            for (i, a) in f.ending().iter().enumerate() {
                let expected = alpha[i];
                prop_assert!((a * scale - expected).abs() <= 1e-9 * expected.abs() + 1e-14,
                    "t={} i={} fast={} direct={}", step + 1, i, a * scale, expected);
                let (w, expected) = (f.done()[i], omega[i]);
                prop_assert!((w * scale - expected).abs() <= 1e-9 * expected.abs() + 1e-14,
                    "ended: t={} i={} fast={} direct={}", step + 1, i, w * scale, expected);
            }
        }
    }

    /// Forward variables are non-negative and normalised at every step, with or
    /// without observations, and stay finite over long horizons (scaling works).
    #[test]
    fn normalised_and_non_negative(seed in 0u64..10_000, k in 1usize..8) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let model = common::random_model(&mut rng, k, 3);
        let chain = Chain::new(&model, DurationSettings::default()).unwrap();
        let em = Emissions::new(&model);
        let mut f = ForwardFilter::new(&chain, &model.initial).unwrap();
        let mut logs = vec![0.0; k];
        for step in 0..400 {
            if step > 0 { f.advance(); }
            if step % 2 == 0 {
                let x: Vec<f64> = (0..3).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect();
                em.log_likelihoods(&x, &mut logs);
                if f.observe(&logs).is_err() { break; }
            }
            let h = f.occupation();
            prop_assert!(h.iter().all(|&x| x >= 0.0 && x.is_finite()));
            prop_assert!((h.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            prop_assert!(f.table().iter().all(|&x| x >= 0.0));
            prop_assert!(f.log_scale().is_finite());
        }
    }
}

#[test]
fn emissions_are_gaussian_log_densities() {
    let model = common::chain_model(2, false);
    let em = Emissions::new(&model);
    let mut out = [0.0; 2];
    let x = [0.3, -0.2];
    em.log_likelihoods(&x, &mut out);
    // Closed form for the 2×2 covariance [[0.04, 0.01], [0.01, 0.09]].
    let s = &model.covariances[0];
    let det = s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(1, 0)];
    let (dx, dy) = (x[0] - model.means[0][0], x[1] - model.means[0][1]);
    let m2 = (s[(1, 1)] * dx * dx - 2.0 * s[(0, 1)] * dx * dy + s[(0, 0)] * dy * dy) / det;
    let expected = -0.5 * (2.0 * (2.0 * std::f64::consts::PI).ln() + det.ln() + m2);
    assert!((out[0] - expected).abs() < 1e-12);
}

#[test]
fn a_sample_that_nothing_explains_is_refused_without_change() {
    let model = common::chain_model(3, false);
    let chain = Chain::new(&model, DurationSettings::default()).unwrap();
    let mut f = ForwardFilter::new(&chain, &[1.0, 0.0, 0.0]).unwrap();
    let before = f.table().to_vec();
    // Only state 2 explains it, but state 2 cannot be active at t = 1.
    assert!(f.observe(&[-1e4, -1e4, 0.0]).is_err());
    assert_eq!(f.table(), &before[..]);
}
