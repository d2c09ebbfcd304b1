//! Work limits (`Model::validate_within`) and the absorption probabilities of
//! any valid chain, slow-mixing ones included, in bounded work.

mod common;

use hsmm::{Chain, DurationSettings, Limits, Model, ModelError};
use nalgebra::DMatrix;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn limit_of(e: ModelError) -> &'static str {
    match e {
        ModelError::OutsideLimit { limit, .. } => limit,
        other => panic!("expected a limit, got {other}"),
    }
}

#[test]
fn a_model_outside_the_limits_is_refused_naming_the_limit() {
    let limits = Limits::default();
    let ok = common::chain_model(4, true);
    ok.validate_within(&limits, 1.0).unwrap();

    let mut tiny_dt = ok.clone();
    tiny_dt.dt = 1e-9;
    assert_eq!(
        limit_of(tiny_dt.validate_within(&limits, 1.0).unwrap_err()),
        "min_dt"
    );

    let mut huge_stay = ok.clone();
    huge_stay.dt = 1e-3;
    huge_stay.duration_means[2] = 1e300;
    let e = huge_stay.validate_within(&limits, 1.0).unwrap_err();
    assert!(e.to_string().contains("state 2"), "{e}");
    assert_eq!(limit_of(e), "max_stay");

    // Each state within max_stay, but K·d_max too many cells.
    let mut cells = ok.clone();
    cells.dt = 1e-3;
    cells.duration_means = vec![50_000.0; cells.state_count()];
    let few = Limits {
        max_duration_cells: 100_000,
        ..limits
    };
    assert_eq!(
        limit_of(cells.validate_within(&few, 1.0).unwrap_err()),
        "max_duration_cells"
    );

    let small = Limits {
        max_states: 3,
        ..limits
    };
    assert_eq!(
        limit_of(ok.validate_within(&small, 1.0).unwrap_err()),
        "max_states"
    );
    // The message says which limit and by how much.
    let e = tiny_dt
        .validate_within(&limits, 1.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("min_dt") && e.contains("1e-9"), "{e}");
}

#[test]
fn an_invalid_model_is_still_refused_as_invalid() {
    let mut m = common::chain_model(3, false);
    m.priors[0] = f64::NAN;
    assert!(matches!(
        m.validate_within(&Limits::default(), 1.0),
        Err(ModelError::NotFinite { .. })
    ));
}

/// `h` by iterating its equation (the reference: slow but obviously right).
fn absorption_by_iteration(chain: &Chain, model: &Model) -> DMatrix<f64> {
    let k = model.state_count();
    let tau: Vec<f64> = (0..k).map(|i| chain.end_probability(i)).collect();
    let mut h = DMatrix::<f64>::zeros(k, k);
    for _ in 0..200_000 {
        let mut change: f64 = 0.0;
        for i in 0..k {
            for g in 0..k {
                if tau[g] == 0.0 {
                    continue;
                }
                let own = if i == g { tau[i] } else { 0.0 };
                let moving: f64 = (0..k).map(|j| chain.transition(i, j) * h[(j, g)]).sum();
                let v = own + (1.0 - tau[i]) * moving;
                change = change.max((v - h[(i, g)]).abs());
                h[(i, g)] = v;
            }
        }
        if change < 1e-14 {
            break;
        }
    }
    h
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn absorption_solves_its_equation(seed in 0u64..1000, k in 2usize..12) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let model = common::random_model(&mut rng, k, 2);
        let chain = Chain::new(&model, DurationSettings::default()).unwrap();
        let h = chain.absorption();
        let reference = absorption_by_iteration(&chain, &model);
        prop_assert!((&h - &reference).amax() < 1e-9, "{h} vs {reference}");
        // Rows are (sub)probability distributions over the end states.
        for i in 0..k {
            let s: f64 = h.row(i).iter().sum();
            prop_assert!((-1e-12..=1.0 + 1e-9).contains(&s));
        }
    }
}

/// A cycle 0 → 1 → … → K−1 → 0 whose only exit is a 1e-9 chance at state 0:
/// iterating the equation would take ~1e9 sweeps; the direct solve is exact.
#[test]
fn a_slow_mixing_chain_is_solved_exactly() {
    let k = 60;
    let mut model = common::chain_model(k, false);
    model.transitions = DMatrix::zeros(k, k);
    for i in 0..k {
        model.transitions[(i, (i + 1) % k)] = 1.0;
    }
    model.end_probabilities = vec![0.0; k];
    model.end_probabilities[0] = 1e-9;
    model.priors = vec![1.0 / k as f64; k];
    model.validate().unwrap();
    let chain = Chain::new(&model, DurationSettings::default()).unwrap();
    let h = chain.absorption();
    // Every stay eventually ends in state 0, the only end state.
    for i in 0..k {
        assert!((h[(i, 0)] - 1.0).abs() < 1e-6, "h[{i},0] = {}", h[(i, 0)]);
    }
}

/// A closed cycle that can never end next to a branch that ends: the cycle's
/// rows are 0, the others solved.
#[test]
fn states_that_cannot_end_have_no_absorption() {
    let mut model = common::chain_model(3, false); // 0 → 1 → 2 (terminal)
    let k = 5;
    let mut m = DMatrix::zeros(k, k);
    m[(0, 1)] = 0.5;
    m[(0, 3)] = 0.5;
    m[(1, 2)] = 1.0;
    m[(3, 4)] = 1.0;
    m[(4, 3)] = 1.0;
    model.transitions = m;
    model.priors = vec![0.2; k];
    model.initial = vec![1.0, 0.0, 0.0, 0.0, 0.0];
    model.means = (0..k)
        .map(|i| nalgebra::DVector::from_vec(vec![i as f64, 0.0]))
        .collect();
    model.covariances = vec![DMatrix::identity(2, 2) * 0.1; k];
    model.end_probabilities = vec![0.0, 0.0, 1.0, 0.0, 0.0];
    model.duration_counts = vec![1; k];
    model.duration_means = vec![5.0; k];
    model.duration_variances = vec![1.0; k];
    model.validate().unwrap();
    let chain = Chain::new(&model, DurationSettings::default()).unwrap();
    let h = chain.absorption();
    assert!((h[(0, 2)] - 0.5).abs() < 1e-12);
    assert!((h[(1, 2)] - 1.0).abs() < 1e-12);
    assert_eq!(h[(3, 2)], 0.0);
    assert_eq!(h[(4, 2)], 0.0);
}
