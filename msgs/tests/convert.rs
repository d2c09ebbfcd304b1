//! `HsmmModel` ↔ `hsmm::Model`: round trips and every kind of malformed message.

mod common;

use common::{chain_model, LEFT};
use hsmm::{Model, ModelError};
use msgs::convert::ConvertError;
use msgs::{from_cdr, model_to_message, to_cdr, HsmmModel, Time};
use proptest::prelude::*;

fn message() -> HsmmModel {
    HsmmModel::from(&chain_model(14, &LEFT))
}

fn convert(msg: &HsmmModel) -> Result<Model, ConvertError> {
    Model::try_from(msg)
}

#[test]
fn model_message_model_is_the_same_model() {
    for k in [1, 2, 14] {
        let model = chain_model(k, &LEFT);
        let stamp = Time {
            sec: 1_700_000_000,
            nanosec: 5,
        };
        let msg = model_to_message(&model, stamp);
        assert_eq!(msg.stamp, stamp);
        assert_eq!(msg.means.len(), k * 7);
        assert_eq!(msg.covariances.len(), k * 28);
        assert_eq!(convert(&msg), Ok(model.clone()));
        // Through the wire too.
        let back: HsmmModel = from_cdr(&to_cdr(&msg).unwrap()).unwrap();
        assert_eq!(convert(&back), Ok(model));
    }
}

#[test]
fn fields_land_where_the_msg_file_says() {
    let mut model = chain_model(3, &["a", "b"]);
    model.transitions =
        nalgebra::DMatrix::from_row_slice(3, 3, &[0.0, 0.25, 0.75, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let msg = HsmmModel::from(&model);
    assert_eq!(msg.transition_from, vec![0, 0, 1]);
    assert_eq!(msg.transition_to, vec![1, 2, 2]);
    assert_eq!(msg.transition_probabilities, vec![0.25, 0.75, 1.0]);
    let s = &model.covariances[1];
    assert_eq!(msg.covariances[3..6], [s[(0, 0)], s[(1, 0)], s[(1, 1)]]);
    assert_eq!(msg.means[2..4], [model.means[1][0], model.means[1][1]]);
    assert_eq!(msg.distance_threshold, model.lambda);
    assert_eq!(msg.covariance_regularizer, model.gamma);
    assert_eq!(msg.stamp, Time::ZERO);
}

#[test]
fn every_packed_length_is_checked() {
    type Edit = fn(&mut HsmmModel);
    let cases: [(&str, Edit, usize, usize); 9] = [
        ("initial", |m| m.initial.push(0.0), 14, 15),
        (
            "means",
            |m| {
                m.means.pop();
            },
            98,
            97,
        ),
        ("covariances", |m| m.covariances.extend([1.0; 7]), 392, 399),
        (
            "transition_to",
            |m| {
                m.transition_to.pop();
            },
            13,
            12,
        ),
        (
            "transition_probabilities",
            |m| m.transition_probabilities.push(0.5),
            13,
            14,
        ),
        (
            "end_probabilities",
            |m| m.end_probabilities.push(0.0),
            14,
            15,
        ),
        ("duration_counts", |m| m.duration_counts.clear(), 14, 0),
        ("duration_means", |m| m.duration_means.push(1.0), 14, 15),
        (
            "duration_variances",
            |m| {
                m.duration_variances.pop();
            },
            14,
            13,
        ),
    ];
    for (field, edit, expected, found) in cases {
        let mut msg = message();
        edit(&mut msg);
        match convert(&msg) {
            Err(ConvertError::Length {
                field: f,
                expected: e,
                found: n,
                k: 14,
                d: 7,
                ..
            }) => {
                assert_eq!((f, e, n), (field, expected, found))
            }
            other => panic!("{field}: {other:?}"),
        }
    }
}

#[test]
fn a_state_count_mismatch_between_priors_and_the_rest() {
    // One prior too many: K = 15, so every other per-state field is short.
    let mut msg = message();
    msg.priors.push(0.0);
    let err = convert(&msg).unwrap_err();
    assert!(
        matches!(
            err,
            ConvertError::Length {
                field: "initial",
                expected: 15,
                found: 14,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("K = 15"), "{err}");
}

#[test]
fn absurd_sizes_are_refused_before_allocating() {
    let mut msg = message();
    msg.priors = vec![0.0; 1_000_000];
    assert_eq!(
        convert(&msg),
        Err(ConvertError::TooLarge {
            field: "priors",
            len: 1_000_000,
            max: hsmm::model::MAX_STATES
        })
    );
    let mut msg = message();
    msg.dimension_names = (0..100_000).map(|i| format!("j{i}")).collect();
    assert!(matches!(
        convert(&msg),
        Err(ConvertError::TooLarge {
            field: "dimension_names",
            ..
        })
    ));
}

#[test]
fn empty_model_is_invalid() {
    let mut msg = message();
    for v in [
        &mut msg.priors,
        &mut msg.initial,
        &mut msg.means,
        &mut msg.covariances,
        &mut msg.transition_probabilities,
        &mut msg.end_probabilities,
        &mut msg.duration_means,
        &mut msg.duration_variances,
    ] {
        v.clear();
    }
    msg.duration_counts.clear();
    msg.transition_from.clear();
    msg.transition_to.clear();
    assert_eq!(convert(&msg), Err(ConvertError::Invalid(ModelError::Empty)));
}

#[test]
fn nan_anywhere_is_rejected_naming_the_field() {
    type Edit = fn(&mut HsmmModel);
    let cases: [(&str, Edit); 9] = [
        ("dt", |m| m.dt = f64::NAN),
        ("lambda", |m| m.distance_threshold = f64::NAN),
        ("gamma", |m| m.covariance_regularizer = f64::INFINITY),
        ("priors", |m| m.priors[3] = f64::NAN),
        ("means", |m| m.means[20] = f64::NAN),
        ("covariances", |m| m.covariances[30] = f64::NAN),
        ("end_probabilities", |m| m.end_probabilities[2] = f64::NAN),
        ("duration_means", |m| m.duration_means[0] = f64::NAN),
        ("duration_variances", |m| {
            m.duration_variances[13] = f64::NEG_INFINITY
        }),
    ];
    for (field, edit) in cases {
        let mut msg = message();
        edit(&mut msg);
        match convert(&msg) {
            Err(ConvertError::Invalid(ModelError::NotFinite { field: f, .. })) => {
                assert_eq!(f, field)
            }
            other => panic!("{field}: {other:?}"),
        }
    }
}

#[test]
fn non_positive_definite_covariance_is_rejected_naming_the_state() {
    let mut msg = message();
    // State 5's Σ: make S10 larger than sqrt(S00·S11), so it is indefinite.
    let base = 5 * 28;
    msg.covariances[base + 1] = 10.0 * (msg.covariances[base] * msg.covariances[base + 2]).sqrt();
    assert_eq!(
        convert(&msg),
        Err(ConvertError::Invalid(ModelError::NotPositiveDefinite {
            state: 5
        }))
    );
    // A zero covariance is singular.
    let mut msg = message();
    msg.covariances[28..56].fill(0.0);
    assert_eq!(
        convert(&msg),
        Err(ConvertError::Invalid(ModelError::NotPositiveDefinite {
            state: 1
        }))
    );
}

#[test]
fn probabilities_are_checked() {
    let mut msg = message();
    msg.priors[0] += 0.5;
    assert!(matches!(
        convert(&msg),
        Err(ConvertError::Invalid(ModelError::NotNormalized {
            field: "priors",
            ..
        }))
    ));
    let mut msg = message();
    msg.transition_to[0] = 0; // a_00: self-transitions are not allowed
    assert_eq!(
        convert(&msg),
        Err(ConvertError::Invalid(ModelError::SelfTransition {
            state: 0
        }))
    );
    let mut msg = message();
    msg.dimension_names[3] = "left_s0".into();
    assert!(matches!(
        convert(&msg),
        Err(ConvertError::Invalid(
            ModelError::DuplicateDimensionName { .. }
        ))
    ));
}

#[test]
fn errors_say_what_is_wrong() {
    let mut msg = message();
    msg.means.pop();
    let text = convert(&msg).unwrap_err().to_string();
    assert!(
        text.contains("means") && text.contains("97") && text.contains("98"),
        "{text}"
    );
}

proptest! {
    /// Random valid sizes and values survive model → message → bytes → message → model.
    #[test]
    fn round_trip_any_size(k in 1usize..20, d in 1usize..9, scale in 1e-6f64..1e6, revision: u64) {
        let names: Vec<String> = (0..d).map(|i| format!("joint_{i}")).collect();
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let mut model = chain_model(k, &refs);
        model.revision = revision;
        for s in &mut model.covariances {
            *s *= scale;
        }
        for m in &mut model.means {
            *m *= scale;
        }
        let msg = HsmmModel::from(&model);
        let back: HsmmModel = from_cdr(&to_cdr(&msg).unwrap()).unwrap();
        prop_assert_eq!(&back, &msg);
        prop_assert_eq!(Model::try_from(&back), Ok(model));
    }
}

#[test]
fn goal_names_travel_and_their_length_is_checked() {
    let mut model = chain_model(3, &["x", "y"]);
    let ends = model.end_states();
    model.goal_names = vec![String::new(); model.state_count()];
    model.goal_names[ends[0]] = "A".into();
    let msg = HsmmModel::from(&model);
    assert_eq!(msg.goal_names, model.goal_names);
    assert_eq!(convert(&msg).unwrap().goal_names, model.goal_names);
    let mut short = msg.clone();
    short.goal_names.pop();
    let e = convert(&short).unwrap_err().to_string();
    assert!(e.contains("goal_names"), "{e}");
    let mut none = msg;
    none.goal_names.clear();
    assert!(convert(&none).unwrap().goal_names.is_empty());
}
