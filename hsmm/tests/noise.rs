//! Rest and motion on noisy sensors (issue 19): the speed over a window
//! (`hsmm::rest`, `RestParams::window`), its noise floor, and what they do for the
//! learner. The properties hold for any noise bounded below the stated bound, so
//! they are checked on bounded noise (uniform, and its worst case ±ε); Gaussian
//! noise is checked on the learner's end states.

use hsmm::structure::Structure;
use hsmm::{
    LearnerParams, Model, NoiseFloor, OnlineLearner, RestDetector, RestParams, SpeedEstimator,
    StateKind,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

mod common;

const DT: f64 = 0.01;

fn windowed(window: f64, k: f64) -> RestParams {
    RestParams::new(0.05, 0.03, 0.06, 0.05)
        .unwrap()
        .with_window(window, k)
        .unwrap()
}

/// Noise in `[-eps, eps]`: uniform, or (`worst`) only the extremes, ±ε.
fn noise(rng: &mut ChaCha8Rng, eps: f64, worst: bool) -> f64 {
    if worst {
        if rng.random::<bool>() {
            eps
        } else {
            -eps
        }
    } else {
        rng.random_range(-eps..=eps)
    }
}

/// The largest speed noise bounded by `eps` per dimension can show in `d`
/// dimensions: `√D·ε·G/dt`.
fn noise_speed_bound(d: &RestDetector, dims: usize, eps: f64) -> f64 {
    (dims as f64).sqrt() * eps * d.estimator().unwrap().bound_per_unit()
}

#[test]
fn the_slope_is_exact_on_a_line_and_the_floor_measures_white_noise() {
    let mut e = SpeedEstimator::new(20, DT, 2);
    let mut last = None;
    for n in 0..50 {
        let t = n as f64 * DT;
        last = e.push(&[1.0 + 0.3 * t, -2.0 - 0.4 * t]);
        if n < 19 {
            assert_eq!(last, None);
        }
    }
    assert!((last.unwrap() - 0.5).abs() < 1e-9, "{last:?}");
    // A line has no third difference.
    assert!(e.noise().variance() < 1e-20);
    // White noise: σ = 1e-3 in each of 2 dimensions → σ̂² ≈ 2e-6, and the
    // noise's own speed v_n = √(σ̂²/S)/dt.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let normal = Normal::new(0.0, 1e-3).unwrap();
    let mut e = SpeedEstimator::new(20, DT, 2);
    let mut speeds = Vec::new();
    for _ in 0..20000 {
        let x = [normal.sample(&mut rng), normal.sample(&mut rng)];
        if let Some(v) = e.push(&x) {
            speeds.push(v);
        }
    }
    let var = e.noise().variance();
    assert!((var / 2e-6 - 1.0).abs() < 0.05, "σ̂² = {var}");
    let rms = (speeds.iter().map(|v| v * v).sum::<f64>() / speeds.len() as f64).sqrt();
    assert!(
        (rms / e.noise_speed() - 1.0).abs() < 0.1,
        "rms {rms} vs {}",
        e.noise_speed()
    );
}

#[test]
fn one_difference_loses_the_rest_under_noise_and_the_window_keeps_it() {
    // σ = 0.5 mrad on 7 joints at 100 Hz, at rest: the filtered one-step speed
    // sits near √7·√2·σ/dt ≈ 0.19 rad/s, far above leave_speed; the slope over
    // 0.2 s does not leave rest.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let normal = Normal::new(0.0, 5e-4).unwrap();
    let old = RestParams::new(0.05, 0.03, 0.06, 0.05).unwrap();
    let mut filtered = RestDetector::new(old, DT, 7);
    let mut window = RestDetector::new(windowed(0.2, 3.0), DT, 7);
    filtered.begin();
    window.begin();
    let (mut old_motion, mut new_motion) = (0, 0);
    for _ in 0..2000 {
        let x: Vec<f64> = (0..7).map(|_| normal.sample(&mut rng)).collect();
        old_motion += (filtered.label(&x) == StateKind::Motion) as usize;
        new_motion += (window.label(&x) == StateKind::Motion) as usize;
    }
    assert!(old_motion > 1500, "{old_motion}");
    assert_eq!(new_motion, 0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Noise below the bound never makes a rest into motion: at rest with noise
    /// bounded by ε, where √D·ε·G/dt < leave_speed, every label is `Start`
    /// (the measured noise can only raise the thresholds).
    #[test]
    fn noise_below_the_bound_never_leaves_a_rest(
        seed in 0u64..1000,
        dims in 1usize..8,
        fraction in 0.0f64..0.99,
        window in prop::sample::select(vec![0.05, 0.1, 0.2, 0.4]),
        k in prop::sample::select(vec![0.0, 3.0]),
        worst in any::<bool>(),
        offset in -2.0f64..2.0,
    ) {
        let mut d = RestDetector::new(windowed(window, k), DT, dims);
        let eps = fraction * 0.06 / noise_speed_bound(&d, dims, 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..3 {
            d.begin();
            for _ in 0..300 {
                let x: Vec<f64> = (0..dims).map(|_| offset + noise(&mut rng, eps, worst)).collect();
                prop_assert_eq!(d.label(&x), StateKind::Start);
            }
        }
    }

    /// A true stop is always found, and the rest then holds: after a motion,
    /// once the arm stops (noise bounded by ε with √D·ε·G/dt < enter_speed), the
    /// label is `Rest` at the latest `W` samples after the stop, and stays so.
    #[test]
    fn a_true_stop_is_always_found_and_held(
        seed in 0u64..1000,
        dims in 1usize..8,
        fraction in 0.0f64..0.99,
        window in prop::sample::select(vec![0.05, 0.1, 0.2]),
        speed in 0.2f64..3.0,
        move_steps in 30usize..200,
        worst in any::<bool>(),
    ) {
        // k = 0: thresholds fixed, so that the bound is the enter threshold itself
        // (with k > 0 they only rise, which finds the stop sooner).
        let mut d = RestDetector::new(windowed(window, 0.0), DT, dims);
        let w = d.estimator().unwrap().window();
        let eps = fraction * 0.03 / noise_speed_bound(&d, dims, 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dir: Vec<f64> = (0..dims).map(|i| if i == 0 { 1.0 } else { 0.5 }).collect();
        let norm = dir.iter().map(|x| x * x).sum::<f64>().sqrt();
        d.begin();
        let mut x = vec![0.0; dims];
        let n = |x: &[f64], rng: &mut ChaCha8Rng| -> Vec<f64> {
            x.iter().map(|v| v + noise(rng, eps, worst)).collect()
        };
        for _ in 0..w + 5 {
            d.label(&n(&x, &mut rng));
        }
        let mut moved = false;
        for _ in 0..move_steps {
            for (xi, di) in x.iter_mut().zip(&dir) {
                *xi += speed * DT * di / norm;
            }
            moved |= d.label(&n(&x, &mut rng)) == StateKind::Motion;
        }
        prop_assume!(moved);
        for t in 0..400 {
            let kind = d.label(&n(&x, &mut rng));
            if t + 1 >= w {
                prop_assert_eq!(kind, StateKind::Rest, "sample {} after the stop (W = {})", t, w);
            }
        }
    }

    /// Noise below the bound never ends a motion: moving at a constant speed
    /// with noise bounded by ε, once the label is `Motion` it stays so until the
    /// motion ends, as long as the speed minus the noise's largest effect stays
    /// above the (raised) enter threshold. The raise is bounded from the noise:
    /// every third difference is at most `8ε + |v_d|·dt` per dimension (the
    /// kink where the motion starts), so `σ̂² ≤ Σ_d (8ε + |v_d|dt)²/20`.
    #[test]
    fn noise_below_the_bound_never_ends_a_motion(
        seed in 0u64..1000,
        dims in 1usize..8,
        eps in 0.0f64..3e-3,
        window in prop::sample::select(vec![0.1, 0.2, 0.4]),
        speed in 0.1f64..3.0,
        k in prop::sample::select(vec![0.0, 3.0]),
        worst in any::<bool>(),
    ) {
        let params = windowed(window, k);
        let mut d = RestDetector::new(params, DT, dims);
        let est = d.estimator().unwrap();
        let w = est.window() as f64;
        let s = w * (w * w - 1.0) / 12.0;
        let b = noise_speed_bound(&d, dims, eps);
        let v_d = speed / (dims as f64).sqrt();
        let var_max = dims as f64 * (8.0 * eps + v_d * DT).powi(2) / 20.0;
        let scale_max = (k * (var_max / s).sqrt() / DT / params.enter_speed).max(1.0);
        prop_assume!(speed - b > scale_max * params.leave_speed * 1.001);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        d.begin();
        let mut x = vec![0.0; dims];
        for _ in 0..50 {
            let y: Vec<f64> = x.iter().map(|v| v + noise(&mut rng, eps, worst)).collect();
            d.label(&y);
        }
        let mut moving = false;
        for t in 0..600 {
            x.iter_mut().for_each(|xi| *xi += v_d * DT);
            let y: Vec<f64> = x.iter().map(|v| v + noise(&mut rng, eps, worst)).collect();
            let kind = d.label(&y);
            if moving {
                prop_assert_eq!(kind, StateKind::Motion, "sample {} of the motion", t);
            }
            moving |= kind == StateKind::Motion;
        }
        prop_assert!(moving, "the motion was never found");
    }
}

/// A 7-joint reach (minimum jerk) between two poses, rests before and after.
fn reach7(from: &[f64], to: &[f64], move_steps: usize, rest: usize) -> Vec<Vec<f64>> {
    let mut out = vec![from.to_vec(); rest];
    for n in 1..=move_steps {
        let t = n as f64 / move_steps as f64;
        let s = t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
        out.push(from.iter().zip(to).map(|(a, b)| a + s * (b - a)).collect());
    }
    out.extend(std::iter::repeat_n(to.to_vec(), rest));
    out
}

/// Three demonstrations to each of four goals, with white noise `sigma` on
/// every joint; the end poses.
fn noisy_goals(sigma: f64, seed: u64) -> (Vec<Vec<Vec<f64>>>, Vec<Vec<f64>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let goals: Vec<Vec<f64>> = (0..4)
        .map(|g| (0..7).map(|j| 0.4 * ((g * 7 + j) as f64).sin()).collect())
        .collect();
    let normal = Normal::new(0.0, sigma.max(1e-300)).unwrap();
    let mut demos = Vec::new();
    for rep in 0..3 {
        for goal in &goals {
            let start: Vec<f64> = (0..7).map(|_| rng.random_range(-0.02..0.02)).collect();
            let end: Vec<f64> = goal
                .iter()
                .map(|g| g + rng.random_range(-0.003..0.003))
                .collect();
            let mut d = reach7(&start, &end, 200 + 20 * rep, 100);
            if sigma > 0.0 {
                for x in &mut d {
                    x.iter_mut().for_each(|v| *v += normal.sample(&mut rng));
                }
            }
            demos.push(d);
        }
    }
    (demos, goals)
}

fn learn(params: RestParams, demos: &[Vec<Vec<f64>>]) -> Model {
    let names = (0..7).map(|j| format!("j{j}")).collect();
    let p = LearnerParams::new(0.2, 1e-4)
        .unwrap()
        .with_rest(params.with_merge(true));
    let mut l = OnlineLearner::new(p, names, DT).unwrap();
    for d in demos {
        l.begin_demonstration();
        for x in d {
            l.observe(x).unwrap();
        }
        l.end_demonstration();
    }
    l.model().unwrap()
}

/// End states (one per goal, each a rest state at its goal) and one start
/// state, under joint noise up to 3 mrad; the one-step speed loses them at 1 mrad.
#[test]
fn end_states_are_the_goals_under_joint_noise() {
    for sigma in [0.0, 1e-4, 3e-4, 1e-3, 3e-3] {
        let (demos, goals) = noisy_goals(sigma, 11);
        let m = learn(windowed(0.2, 3.0), &demos);
        let st = Structure::of(&m);
        let kinds = &common::rest_statistics(&m).kinds;
        assert_eq!(
            st.start_states.len(),
            1,
            "σ = {sigma}: {:?}",
            st.start_states
        );
        assert_eq!(st.end_states.len(), 4, "σ = {sigma}: {:?}", st.end_states);
        for g in &goals {
            let (e, dist) = st
                .end_states
                .iter()
                .map(|&e| {
                    let d: f64 = m.means[e]
                        .iter()
                        .zip(g)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f64>()
                        .sqrt();
                    (e, d)
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert_eq!(kinds[e], StateKind::Rest, "σ = {sigma}");
            assert!(
                dist < 0.005,
                "σ = {sigma}: end state {e} {dist} rad from its goal"
            );
        }
    }
    let (demos, _) = noisy_goals(1e-3, 11);
    let old = learn(RestParams::new(0.05, 0.03, 0.06, 0.05).unwrap(), &demos);
    let kinds = &common::rest_statistics(&old).kinds;
    assert!(
        !kinds.contains(&StateKind::Rest),
        "the one-step speed found a rest at 1 mrad: {kinds:?}"
    );
}

#[test]
fn the_noise_floor_is_saved_resumed_and_checked() {
    let (demos, _) = noisy_goals(1e-3, 5);
    let params = windowed(0.2, 3.0);
    let whole = learn(params, &demos);
    let noise = common::rest_statistics(&whole).noise.unwrap();
    assert!(
        noise.count > 0 && (noise.variance() / 7e-6 - 1.0).abs() < 0.1,
        "{noise:?}"
    );
    // Learning, saving, reloading and learning on equals learning in one go.
    let first = learn(params, &demos[..5]);
    let mut resumed =
        OnlineLearner::from_model(&Model::from_json(&first.to_json()).unwrap()).unwrap();
    for d in &demos[5..] {
        resumed.begin_demonstration();
        for x in d {
            resumed.observe(x).unwrap();
        }
        resumed.end_demonstration();
    }
    assert_eq!(resumed.model().unwrap().to_json(), whole.to_json());
    // The file refuses a missing, a stray and a broken noise floor.
    let v: serde_json::Value = serde_json::from_str(&whole.to_json()).unwrap();
    let refused = |w: serde_json::Value| Model::from_json(&w.to_string()).unwrap_err().to_string();
    let mut missing = v.clone();
    missing.as_object_mut().unwrap().remove("rest_noise");
    assert!(refused(missing).contains("rest_noise"));
    let mut stray = v.clone();
    stray["rest"].as_object_mut().unwrap().remove("window");
    assert!(refused(stray).contains("rest_noise"));
    let mut negative = v.clone();
    negative["rest_noise"]["sum_squares"] = (-1.0).into();
    assert!(refused(negative).contains("rest_noise.sum_squares"));
    let mut bad_window = v.clone();
    bad_window["rest"]["window"] = (-0.2).into();
    assert!(refused(bad_window).contains("rest.window"));
    assert_eq!(NoiseFloor::default().variance(), 0.0);
    assert!(RestParams::new(0.05, 0.03, 0.06, 0.05)
        .unwrap()
        .with_window(0.2, f64::NAN)
        .is_err());
}
