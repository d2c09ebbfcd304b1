//! Mirroring a whole model onto the other arm.

use baxter::{mirror_joints, mirror_map, mirror_model, Arm, MirrorError, MIRROR_SIGNS};
use hsmm::Model;
use nalgebra::{DMatrix, DVector};

/// Two states over `arm`'s joints, with correlated covariances.
fn model(arm: Arm) -> Model {
    let cov = |k: f64| {
        let a = DMatrix::from_fn(7, 7, |r, c| {
            if c <= r {
                0.1 * (1.0 + k + (r * c) as f64)
            } else {
                0.0
            }
        });
        &a * a.transpose() + DMatrix::identity(7, 7) * 0.01
    };
    Model {
        model_id: "m".into(),
        revision: 3,
        dimension_names: arm.joint_name_strings(),
        dt: 0.02,
        lambda: 0.3,
        gamma: 1e-4,
        priors: vec![0.5, 0.5],
        initial: vec![1.0, 0.0],
        means: vec![
            DVector::from_column_slice(&[0.1, -0.5, 0.2, 0.8, -0.3, 1.2, 0.4]),
            DVector::from_column_slice(&[0.3, -0.2, -0.1, 1.0, 0.2, 0.9, -0.6]),
        ],
        covariances: vec![cov(0.0), cov(1.0)],
        transitions: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]),
        end_probabilities: vec![0.0, 1.0],
        duration_counts: vec![6, 6],
        duration_means: vec![20.0, 30.0],
        duration_variances: vec![4.0, 9.0],
        goal_names: Vec::new(),
        statistics: None,
    }
}

#[test]
fn left_model_becomes_a_right_model() {
    let left = model(Arm::Left);
    left.validate().unwrap();
    let right = mirror_model(&left).unwrap();
    assert_eq!(right.dimension_names, Arm::Right.joint_name_strings());
    for (l, r) in left.means.iter().zip(&right.means) {
        let q: [f64; 7] = l.as_slice().try_into().unwrap();
        assert_eq!(r.as_slice(), mirror_joints(&q));
    }
    // Σ'_ij = s_i s_j Σ_ij: correlations between a flipped and an unflipped joint
    // change sign, the rest stay.
    for (l, r) in left.covariances.iter().zip(&right.covariances) {
        for i in 0..7 {
            for j in 0..7 {
                assert_eq!(r[(i, j)], MIRROR_SIGNS[i] * MIRROR_SIGNS[j] * l[(i, j)]);
            }
        }
    }
    assert_eq!(right.transitions, left.transitions);
    assert_eq!(right.duration_means, left.duration_means);
    // And back.
    assert_eq!(mirror_model(&right).unwrap(), left);
    assert_eq!(left.map(&mirror_map(Arm::Left)).unwrap(), right);
}

#[test]
fn a_model_of_other_dimensions_is_refused() {
    let mut m = model(Arm::Left);
    m.dimension_names.swap(0, 1);
    assert!(matches!(
        mirror_model(&m),
        Err(MirrorError::NotAnArm { .. })
    ));
    m.dimension_names = Arm::Right.joint_name_strings();
    m.dimension_names[6] = "left_w2".into();
    assert!(matches!(
        mirror_model(&m),
        Err(MirrorError::NotAnArm { .. })
    ));
}
