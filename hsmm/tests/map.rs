//! Linear maps of a model.

mod common;

use hsmm::{LinearMap, MapError};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn mapping_a_model_equals_learning_on_mapped_samples() {
    // Learning is equivariant under a rigid map (distances are preserved), so the
    // mapped model must equal the model learned from mapped demonstrations.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let demos = common::path_demos(&mut rng, 4, 0.01);
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let map = LinearMap::new(
        DMatrix::from_row_slice(2, 2, &[c, -s, s, c]),
        DVector::from_vec(vec![0.5, -1.0]),
        vec!["u".into(), "v".into()],
    )
    .unwrap();
    let mapped_demos: Vec<Vec<Vec<f64>>> = demos
        .iter()
        .map(|d| d.iter().map(|x| map.apply_point(x)).collect())
        .collect();
    let a = common::learn(&demos, &["x", "y"], 0.15, 1e-4)
        .model()
        .unwrap()
        .map(&map)
        .unwrap();
    let b = common::learn(&mapped_demos, &["u", "v"], 0.15, 1e-4)
        .model()
        .unwrap();
    assert_eq!(a.state_count(), b.state_count());
    assert_eq!(a.dimension_names, b.dimension_names);
    for i in 0..a.state_count() {
        assert!((&a.means[i] - &b.means[i]).amax() < 1e-9);
        assert!((&a.covariances[i] - &b.covariances[i]).amax() < 1e-9);
    }
    assert_eq!(a.transitions, b.transitions);
    assert_eq!(a.duration_means, b.duration_means);
}

#[test]
fn a_reflection_applied_twice_is_the_identity() {
    let m = common::chain_model(3, true);
    let flip = LinearMap::diagonal(&[1.0, -1.0], vec!["x".into(), "y".into()]).unwrap();
    let once = m.map(&flip).unwrap();
    assert_eq!(once.means[3][1], -5.0);
    assert_eq!(once.covariances[0][(0, 1)], -0.01);
    assert_eq!(once.map(&flip).unwrap(), m);
}

#[test]
fn bad_maps_are_errors() {
    let m = common::chain_model(3, false);
    assert!(matches!(
        LinearMap::new(
            DMatrix::identity(2, 2),
            DVector::zeros(3),
            vec!["a".into(), "b".into()]
        ),
        Err(MapError::Shape(_))
    ));
    assert!(matches!(
        LinearMap::diagonal(&[1.0, f64::NAN], vec!["a".into(), "b".into()]),
        Err(MapError::NotFinite)
    ));
    let wrong =
        LinearMap::diagonal(&[1.0, 1.0, 1.0], vec!["a".into(), "b".into(), "c".into()]).unwrap();
    assert!(matches!(
        m.map(&wrong),
        Err(MapError::WrongDimension { .. })
    ));
    // A rank-deficient map makes every covariance singular.
    let flat = LinearMap::diagonal(&[1.0, 0.0], vec!["a".into(), "b".into()]).unwrap();
    assert!(matches!(m.map(&flat), Err(MapError::InvalidResult(_))));
}
