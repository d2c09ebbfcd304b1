//! Benchmarks of the hot paths: one `observe`, generating T = 1000 steps, all
//! LQR gains of a model, and deriving the model from the learner's counts. Run with `cargo bench -p hsmm --bench hsmm`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use hsmm::{
    DurationSettings, Generator, LearnerParams, LqrSettings, Model, OnlineLearner, Start, Tracker,
};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A learner with exactly `k` states in `d` dimensions (centres 10 apart, λ = 1),
/// in the middle of a demonstration, and samples that land near those centres.
fn learner_with(k: usize, d: usize) -> (OnlineLearner, Vec<Vec<f64>>) {
    let names = (0..d).map(|i| format!("q{i}")).collect();
    let mut l = OnlineLearner::new(LearnerParams::new(1.0, 1e-4).unwrap(), names, 0.01).unwrap();
    let centre = |i: usize| -> Vec<f64> {
        (0..d)
            .map(|j| {
                if j == i % d {
                    10.0 * (1 + i / d) as f64
                } else {
                    0.0
                }
            })
            .collect()
    };
    l.begin_demonstration();
    for i in 0..k {
        l.observe(&centre(i)).unwrap();
    }
    assert_eq!(l.state_count(), k);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let samples = (0..4096)
        .map(|n| {
            centre((n / 64) % k)
                .iter()
                .map(|c| c + rng.random_range(-0.05..0.05))
                .collect()
        })
        .collect();
    (l, samples)
}

fn observe(c: &mut Criterion) {
    for (k, d) in [(14, 7), (200, 14)] {
        let (learner, samples) = learner_with(k, d);
        c.bench_function(&format!("observe K={k} D={d}"), |b| {
            b.iter_batched_ref(
                || learner.clone(),
                |l| {
                    for x in &samples {
                        black_box(l.observe(black_box(x)).unwrap());
                    }
                },
                BatchSize::LargeInput,
            )
        });
    }
}

/// A hot-stab-shaped model: a start state, three branches of four states, each
/// ending in a long dwell; K = 14, D = 7; durations 20–100 steps.
pub fn hotstab_shaped_model() -> Model {
    let (k, d) = (14, 7);
    let mut a = DMatrix::zeros(k, k);
    let mut end = vec![0.0; k];
    for branch in 0..3 {
        let first = 1 + branch * 4; // 1, 5, 9
        a[(0, first)] = 1.0 / 3.0;
        let len = if branch == 2 { 4 } else { 3 };
        for s in first..first + len {
            a[(s, s + 1)] = 1.0;
        }
        end[first + len] = 1.0;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let spd = |rng: &mut ChaCha8Rng| {
        let g = DMatrix::from_fn(d, d, |_, _| rng.random_range(-0.05..0.05));
        &g * g.transpose() + DMatrix::identity(d, d) * 1e-4
    };
    let terminal = |i: usize| a.row(i).iter().all(|&x| x == 0.0);
    let model = Model {
        model_id: "bench".into(),
        revision: 1,
        dimension_names: (0..d).map(|i| format!("q{i}")).collect(),
        dt: 0.01,
        lambda: 0.2,
        gamma: 1e-4,
        priors: vec![1.0 / k as f64; k],
        initial: (0..k).map(|i| if i == 0 { 1.0 } else { 0.0 }).collect(),
        means: (0..k)
            .map(|_| DVector::from_fn(d, |_, _| rng.random_range(-1.0..1.0)))
            .collect(),
        covariances: (0..k).map(|_| spd(&mut rng)).collect(),
        end_probabilities: end,
        duration_counts: vec![2; k],
        duration_means: (0..k)
            .map(|i| {
                if i == 0 {
                    50.0
                } else if terminal(i) {
                    100.0
                } else {
                    20.0
                }
            })
            .collect(),
        duration_variances: vec![25.0; k],
        transitions: a.clone(),
        goal_names: Vec::new(),
        statistics: None,
    };
    model.validate().unwrap();
    model
}

fn generate(c: &mut Criterion) {
    let model = hotstab_shaped_model();
    let g = Generator::new(&model, DurationSettings::default()).unwrap();
    c.bench_function("generate T=1000 K=14 deterministic", |b| {
        b.iter(|| black_box(g.deterministic(&Start::Initial, 1000, None).unwrap()))
    });
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    c.bench_function("generate T=1000 K=14 stochastic", |b| {
        b.iter(|| black_box(g.stochastic(&Start::Initial, 1000, None, &mut rng).unwrap()))
    });
    let window: Vec<Vec<f64>> = (0..50)
        .map(|t| model.means[t / 25].iter().copied().collect())
        .collect();
    c.bench_function("situation from 50 samples K=14 D=7", |b| {
        b.iter(|| black_box(g.situation(&window).unwrap()))
    });
}

fn gains(c: &mut Criterion) {
    let model = hotstab_shaped_model();
    let settings = LqrSettings::new(1e-3, 0.0).unwrap();
    c.bench_function("all gains K=14 D=7", |b| {
        b.iter(|| black_box(Tracker::new(&model, settings).unwrap()))
    });
}

/// `OnlineLearner::model()`, which the operator calls for every publication:
/// O(K² + K·D²) since the transition row totals are summed once.
fn model_derivation(c: &mut Criterion) {
    for k in [14, 213, 1000] {
        let (mut l, _) = learner_with(k, 7);
        l.end_demonstration();
        c.bench_function(&format!("model() K={k} D=7"), |b| {
            b.iter(|| black_box(l.model().unwrap()))
        });
    }
}

criterion_group!(benches, observe, generate, gains, model_derivation);
criterion_main!(benches);
