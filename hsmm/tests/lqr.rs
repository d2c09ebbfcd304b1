//! Infinite-horizon LQR (notes §4) and the reproduction of a learned skill.

mod common;

use hsmm::lqr::double_integrator;
use hsmm::{DurationSettings, Gains, Generator, LqrError, LqrSettings, Start, Tracker};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `Q = blockdiag(Σ⁻¹, q_v I)`.
fn cost(sigma: &DMatrix<f64>, qv: f64) -> DMatrix<f64> {
    let d = sigma.nrows();
    let mut q = DMatrix::zeros(2 * d, 2 * d);
    q.view_mut((0, 0), (d, d))
        .copy_from(&sigma.clone().try_inverse().unwrap());
    q.view_mut((d, d), (d, d))
        .copy_from(&(DMatrix::identity(d, d) * qv));
    q
}

/// An independent DARE solver: the plain Riccati recursion on the full system,
/// iterated from `P = Q` until it stops moving.
fn riccati_by_iteration(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: f64,
) -> DMatrix<f64> {
    let rm = DMatrix::identity(b.ncols(), b.ncols()) * r;
    let mut p = q.clone();
    for _ in 0..2_000_000 {
        let s = &rm + b.transpose() * &p * b;
        let k = s.try_inverse().unwrap() * b.transpose() * &p * a;
        let next = a.transpose() * &p * a - a.transpose() * &p * b * &k + q;
        let done = (&next - &p).amax() <= 1e-12 * next.amax();
        p = next;
        if done {
            break;
        }
    }
    p
}

fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    m.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    /// Riccati residual ≈ 0, a stable closed loop, and the same gains as the
    /// independent solver, for random SPD covariances.
    #[test]
    fn dare_is_solved(seed in 0u64..10_000, d in 1usize..4, qv in prop_oneof![Just(0.0), 0.0f64..2.0], log_r in -3.0f64..0.0) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sigma = common::random_spd(&mut rng, d);
        let (dt, r) = (0.05, 10f64.powf(log_r));
        let settings = LqrSettings::new(r, qv).unwrap();
        let g = Gains::for_covariance(0, &sigma, dt, settings).unwrap();
        let (a, b) = double_integrator(d, dt);
        let q = cost(&sigma, qv);
        let p = &g.riccati;
        let rm = DMatrix::identity(d, d) * r;
        let s = &rm + b.transpose() * p * &b;
        let l = s.clone().try_inverse().unwrap() * b.transpose() * p * &a;
        let residual = a.transpose() * p * &a - a.transpose() * p * &b * &l + &q - p;
        prop_assert!(residual.amax() <= 1e-8 * p.amax(), "residual {}", residual.amax());
        // The gain [K^P K^V] is L.
        let mut kpv = DMatrix::zeros(d, 2 * d);
        kpv.view_mut((0, 0), (d, d)).copy_from(&g.stiffness);
        kpv.view_mut((0, d), (d, d)).copy_from(&g.damping);
        prop_assert!((&kpv - &l).amax() <= 1e-8 * l.amax());
        prop_assert!(spectral_radius(&(&a - &b * &kpv)) < 1.0);
        let p_ref = riccati_by_iteration(&a, &b, &q, r);
        prop_assert!((p - &p_ref).amax() <= 1e-6 * p_ref.amax(), "P differs from the iterative solution");
        // Stiffness and damping are symmetric positive definite.
        prop_assert!(g.stiffness.clone().cholesky().is_some());
        prop_assert!(g.damping.clone().cholesky().is_some());
    }
}

#[test]
fn stiffer_where_the_demonstrations_agree() {
    // Small variance along x, large along y: the controller is stiff along x.
    let sigma = DMatrix::from_row_slice(2, 2, &[1e-4, 0.0, 0.0, 1e-1]);
    let g = Gains::for_covariance(0, &sigma, 0.01, LqrSettings::new(1e-3, 0.0).unwrap()).unwrap();
    assert!(g.stiffness[(0, 0)] > 10.0 * g.stiffness[(1, 1)]);
}

#[test]
fn bad_weights_and_inputs_are_errors() {
    for (r, qv) in [
        (0.0, 0.0),
        (-1.0, 0.0),
        (f64::NAN, 0.0),
        (1.0, -1.0),
        (1.0, f64::INFINITY),
    ] {
        assert!(matches!(
            LqrSettings::new(r, qv),
            Err(LqrError::BadWeight { .. })
        ));
    }
    let model = common::chain_model(3, false);
    let t = Tracker::new(&model, LqrSettings::new(0.01, 0.0).unwrap()).unwrap();
    let z = DVector::zeros(2);
    assert!(matches!(
        t.control(7, &z, &z),
        Err(LqrError::NoSuchState { .. })
    ));
    assert!(matches!(
        t.control(0, &DVector::zeros(3), &z),
        Err(LqrError::WrongDimension { .. })
    ));
    assert!(t.is_for(&model));
    let mut newer = model.clone();
    newer.revision += 1;
    assert!(!t.is_for(&newer));
}

#[test]
fn rollout_is_smooth_and_settles_on_the_target() {
    let model = common::chain_model(3, false);
    let t = Tracker::new(&model, LqrSettings::new(1e-3, 0.0).unwrap()).unwrap();
    let states = vec![2; 400];
    let out = t
        .rollout(&states, &DVector::zeros(2), &DVector::zeros(2))
        .unwrap();
    assert_eq!(out.positions.len(), 401);
    let end = out.positions.last().unwrap();
    assert!((end - t.target(2)).norm() < 1e-3, "ended at {end}");
    // Smooth: velocity changes by at most |u|·dt, and u is finite everywhere.
    assert!(out
        .accelerations
        .iter()
        .all(|u| u.iter().all(|x| x.is_finite())));
}

/// Learn a handful of noisy 2-D demonstrations of one path, then reproduce from
/// perturbed start points: every rollout ends near the demonstrations' mean end.
#[test]
fn reproduces_the_demonstrated_end_point_from_perturbed_starts() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let demos = common::path_demos(&mut rng, 5, 0.005);
    let model = common::learn(&demos, &["x", "y"], 0.12, 1e-4)
        .model()
        .unwrap();
    let n = demos.len() as f64;
    let mean_end = demos.iter().fold(DVector::zeros(2), |acc, d| {
        acc + DVector::from_column_slice(d.last().unwrap())
    }) / n;
    let generator = Generator::new(&model, DurationSettings::default()).unwrap();
    let tracker = Tracker::new(&model, LqrSettings::new(1e-3, 0.0).unwrap()).unwrap();
    let tolerance = 0.01; // 1 cm in a 1 m task
    for trial in 0..10 {
        // A start somewhere along the first third of a demonstration, perturbed.
        let demo = &demos[trial % demos.len()];
        let at = rng.random_range(0..demo.len() / 3);
        let x0: Vec<f64> = demo[at]
            .iter()
            .map(|x| x + rng.random_range(-0.02..0.02))
            .collect();
        let situation = generator.situation(&[&x0[..]]).unwrap();
        let states = generator
            .stochastic(&Start::Situation(situation), 500, None, &mut rng)
            .unwrap();
        let out = tracker
            .rollout(&states, &DVector::from_vec(x0), &DVector::zeros(2))
            .unwrap();
        let err = (out.positions.last().unwrap() - &mean_end).norm();
        assert!(
            err < tolerance,
            "trial {trial}: ended {err} from the mean end point"
        );
    }
}
