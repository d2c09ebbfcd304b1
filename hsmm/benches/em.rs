//! Batch EM against online learning on the same data: one EM iteration
//! (E-step, M-step, E-step) and one likelihood pass of a K = 14, D = 7 chain on
//! six 480-sample demonstrations (2 880 samples, hot-stab sized), and online
//! learning of the same samples. Run with `cargo bench -p hsmm --bench em`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use hsmm::em::{fit, log_likelihood};
use hsmm::{
    DurationSettings, EmSettings, Generator, Init, LearnerParams, Model, OnlineLearner, Start,
};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A left-to-right chain of `k` states along a curve in 7-D, 30 ± 5-step stays,
/// the last one terminal.
fn chain(k: usize) -> Model {
    let d = 7;
    let mut a = DMatrix::zeros(k, k);
    for i in 0..k - 1 {
        a[(i, i + 1)] = 1.0;
    }
    let mut end = vec![0.0; k];
    end[k - 1] = 1.0;
    let model = Model {
        model_id: "bench".into(),
        revision: 1,
        dimension_names: (0..d).map(|i| format!("q{i}")).collect(),
        dt: 0.01,
        lambda: 0.1,
        gamma: 1e-4,
        priors: vec![1.0 / k as f64; k],
        initial: (0..k).map(|i| if i == 0 { 1.0 } else { 0.0 }).collect(),
        means: (0..k)
            .map(|i| DVector::from_fn(d, |j, _| ((i as f64) * 0.1 * (j + 1) as f64).sin()))
            .collect(),
        covariances: vec![DMatrix::identity(d, d) * 1e-3; k],
        transitions: a,
        end_probabilities: end,
        duration_counts: vec![6; k],
        duration_means: vec![30.0; k],
        duration_variances: vec![25.0; k],
        goal_names: Vec::new(),
        statistics: None,
    };
    model.validate().unwrap();
    model
}

fn demos(model: &Model, n: usize, steps: usize) -> Vec<Vec<Vec<f64>>> {
    let g = Generator::new(model, DurationSettings::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..n)
        .map(|_| {
            g.stochastic(&Start::Initial, steps, None, &mut rng)
                .unwrap()
                .iter()
                .map(|&q| {
                    model.means[q]
                        .iter()
                        .map(|m| m + rng.random_range(-0.05..0.05))
                        .collect()
                })
                .collect()
        })
        .collect()
}

fn em(c: &mut Criterion) {
    let model = chain(14);
    let data = demos(&model, 6, 480);
    let names = model.dimension_names.clone();
    let one = EmSettings {
        max_iter: 1,
        tolerance: 0.0,
        ..EmSettings::default()
    };
    let mut group = c.benchmark_group("em");
    group.sample_size(10);
    group.bench_function("HSMM log-likelihood, K=14 D=7, 6x480 samples", |b| {
        b.iter(|| black_box(log_likelihood(&model, &data, &EmSettings::default()).unwrap()))
    });
    group.bench_function("one EM iteration, K=14 D=7, 6x480 samples", |b| {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        b.iter(|| black_box(fit(&data, &names, 0.01, Init::Model(&model), &one, &mut rng).unwrap()))
    });
    group.bench_function("online learning of the same 2880 samples", |b| {
        b.iter(|| {
            let mut l =
                OnlineLearner::new(LearnerParams::new(0.1, 1e-4).unwrap(), names.clone(), 0.01)
                    .unwrap();
            for demo in &data {
                l.begin_demonstration();
                for x in demo {
                    l.observe(x).unwrap();
                }
                l.end_demonstration();
            }
            black_box(l.state_count())
        })
    });
    group.finish();
}

criterion_group!(benches, em);
criterion_main!(benches);
