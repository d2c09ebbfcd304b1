//! IK over 10 000 random reachable targets on Baxter's right arm (URDF written
//! from the `baxter` crate's numbers): the success rate and the mean time per
//! `solve` (printed once), then criterion's timing of `solve` and of one
//! `ik_step` (a control tick). Run: `nice cargo bench -p kinematics --bench ik`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Instant;

use baxter::{Arm, NEUTRAL};
use criterion::{criterion_group, criterion_main, Criterion};
use kinematics::{IkSettings, Target};
use nalgebra::{Point3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TARGETS: usize = 10_000;

fn targets(chain: &kinematics::Chain) -> Vec<(Target, Target)> {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    (0..TARGETS)
        .map(|_| {
            let q: Vec<f64> = chain
                .joints()
                .iter()
                .map(|j| rng.random_range(j.lower..=j.upper))
                .collect();
            let pose = chain.forward(&q).unwrap();
            let position = Point3::from(pose.translation.vector);
            let axis = Unit::new_normalize(pose.rotation * Vector3::z());
            (Target::PositionAxis { position, axis }, Target::Pose(pose))
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let chain = common::baxter_chain(Arm::Right);
    let settings = IkSettings::default();
    let targets = targets(&chain);
    for (name, pick) in [("position+axis", 0usize), ("pose", 1)] {
        let mut ok = 0;
        let mut iterations = 0;
        let start = Instant::now();
        for t in &targets {
            let target = if pick == 0 { &t.0 } else { &t.1 };
            let s = chain.solve(target, &NEUTRAL, &NEUTRAL, &settings).unwrap();
            assert!(chain.within_limits(&s.q));
            ok += s.converged as usize;
            iterations += s.iterations;
        }
        let elapsed = start.elapsed();
        println!(
            "ik {name}: {ok}/{TARGETS} converged ({:.1} %), {:.1} steps and {:.1} µs per solve on average",
            100.0 * ok as f64 / TARGETS as f64,
            iterations as f64 / TARGETS as f64,
            elapsed.as_secs_f64() * 1e6 / TARGETS as f64
        );
    }
    let mut i = 0;
    c.bench_function("ik solve position+axis (from neutral)", |b| {
        b.iter(|| {
            i = (i + 1) % TARGETS;
            black_box(
                chain
                    .solve(&targets[i].0, &NEUTRAL, &NEUTRAL, &settings)
                    .unwrap(),
            )
        })
    });
    let q = NEUTRAL.to_vec();
    c.bench_function("ik step position+axis (one control tick)", |b| {
        b.iter(|| {
            i = (i + 1) % TARGETS;
            black_box(
                chain
                    .ik_step(&targets[i].0, &q, &NEUTRAL, &settings)
                    .unwrap(),
            )
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
