//! Model validation: every invalid case is rejected with an error naming it, and
//! the JSON format round-trips.

mod common;

use hsmm::{Model, ModelError};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn learned() -> Model {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let demos = common::path_demos(&mut rng, 4, 0.01);
    common::learn(&demos, &["x", "y"], 0.15, 1e-4)
        .model()
        .unwrap()
}

/// Applies `edit` to a valid model and returns the validation error.
fn reject(edit: impl FnOnce(&mut Model)) -> ModelError {
    let mut m = common::chain_model(4, true);
    m.validate().expect("the base model is valid");
    edit(&mut m);
    m.validate().expect_err("the edited model must be rejected")
}

#[test]
fn valid_models_pass() {
    common::chain_model(4, true).validate().unwrap();
    learned().validate().unwrap();
}

#[test]
fn rejects_every_invalid_case() {
    use ModelError::*;
    let cases: Vec<(ModelError, &str)> = vec![
        (reject(|m| m.dt = 0.0), "dt"),
        (reject(|m| m.dt = f64::NAN), "dt"),
        (reject(|m| m.lambda = -1.0), "lambda"),
        (reject(|m| m.gamma = f64::INFINITY), "gamma"),
        (reject(|m| m.dimension_names.clear()), "dimensions"),
        (reject(|m| m.dimension_names[1] = "x".into()), "\"x\""),
        (
            reject(|m| m.dimension_names[0] = String::new()),
            "dimension_names[0]",
        ),
        (reject(|m| m.initial.pop().map(|_| ()).unwrap()), "initial"),
        (reject(|m| m.means.pop().map(|_| ()).unwrap()), "means"),
        (
            reject(|m| m.means[2] = DVector::zeros(3)),
            "means of state 2",
        ),
        (reject(|m| m.means[1][0] = f64::NAN), "means of state 1"),
        (
            reject(|m| m.covariances[3] = DMatrix::identity(3, 3)),
            "covariances of state 3",
        ),
        (
            reject(|m| m.covariances[2][(0, 0)] = f64::INFINITY),
            "covariances of state 2",
        ),
        (
            reject(|m| m.covariances[1][(0, 1)] = 0.5),
            "state 1 is not symmetric",
        ),
        (
            reject(|m| m.covariances[0] = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0])),
            "state 0 is not positive definite",
        ),
        (
            reject(|m| m.covariances[4] = DMatrix::zeros(2, 2)),
            "state 4 is not positive definite",
        ),
        (
            reject(|m| m.transitions = DMatrix::zeros(4, 4)),
            "transitions",
        ),
        (
            reject(|m| m.transitions[(1, 2)] = 0.5),
            "state 1 sum to 0.5",
        ),
        (
            reject(|m| m.transitions[(1, 2)] = f64::NAN),
            "transitions of state 1",
        ),
        (
            reject(|m| {
                m.transitions[(2, 2)] = 0.5;
                m.transitions[(2, 3)] = 0.5;
            }),
            "self-transition",
        ),
        (
            reject(|m| {
                m.transitions[(2, 3)] = 1.5;
                m.transitions[(2, 0)] = -0.5;
            }),
            "transitions of state 2",
        ),
        (reject(|m| m.priors[0] = 0.9), "priors sums"),
        (reject(|m| m.initial[0] = -0.1), "initial of state 0"),
        (
            reject(|m| m.duration_means[3] = -1.0),
            "duration_means of state 3 is negative",
        ),
        (
            reject(|m| m.duration_variances[2] = -0.5),
            "duration_variances of state 2",
        ),
        (
            reject(|m| m.duration_means[1] = f64::NAN),
            "duration_means of state 1",
        ),
        (reject(|m| m.duration_counts.push(1)), "duration_counts"),
        (
            reject(|m| m.end_probabilities.pop().map(|_| ()).unwrap()),
            "end_probabilities",
        ),
        (
            reject(|m| m.end_probabilities[1] = 1.5),
            "end_probabilities of state 1",
        ),
        (
            reject(|m| m.end_probabilities[0] = f64::NAN),
            "end_probabilities of state 0",
        ),
        (
            reject(|m| m.end_probabilities[3] = 0.5),
            "state 3 is 0.5, but the state is terminal",
        ),
        (reject(|m| m.priors.clear()), "no states"),
        (
            reject(|m| {
                let k = 5000;
                m.priors = vec![1.0 / k as f64; k];
            }),
            "limit",
        ),
    ];
    for (err, needle) in cases {
        let text = err.to_string();
        assert!(text.contains(needle), "{text:?} should name {needle:?}");
        assert!(!matches!(err, Inconsistent { .. }));
    }
}

#[test]
fn rejects_statistics_that_disagree() {
    let base = learned();
    type Edit = Box<dyn Fn(&mut Model)>;
    let edits: Vec<(&str, Edit)> = vec![
        (
            "priors",
            Box::new(|m| m.statistics.as_mut().unwrap().state_counts[0] += 5),
        ),
        (
            "initial",
            Box::new(|m| m.statistics.as_mut().unwrap().start_counts[1] += 1),
        ),
        (
            "transition_counts",
            Box::new(|m| m.statistics.as_mut().unwrap().transition_counts[0][0] = 1),
        ),
        (
            "transitions",
            Box::new(|m| m.statistics.as_mut().unwrap().transition_counts[0][2] += 3),
        ),
        (
            "duration_m2",
            Box::new(|m| m.statistics.as_mut().unwrap().duration_m2[0] = -1.0),
        ),
        (
            "duration_variances",
            Box::new(|m| m.statistics.as_mut().unwrap().duration_m2[0] += 10.0),
        ),
        (
            "state_counts",
            Box::new(|m| {
                m.statistics
                    .as_mut()
                    .unwrap()
                    .state_counts
                    .pop()
                    .map(|_| ())
                    .unwrap()
            }),
        ),
        (
            "end_probabilities",
            Box::new(|m| m.statistics.as_mut().unwrap().end_counts[0] += 1),
        ),
    ];
    for (needle, edit) in edits {
        let mut m = base.clone();
        edit(&mut m);
        let err = m.validate().expect_err(needle);
        assert!(
            err.to_string().contains(needle),
            "{err} should name {needle}"
        );
    }
}

#[test]
fn json_round_trips_exactly() {
    let m = learned();
    let text = m.to_json();
    for key in [
        "dimension_names",
        "dt",
        "lambda",
        "gamma",
        "priors",
        "initial",
        "means",
        "covariances",
        "transitions",
        "state_counts",
        "start_counts",
        "duration_counts",
        "duration_means",
        "duration_variances",
        "transition_counts",
        "duration_m2",
        "end_probabilities",
        "end_counts",
    ] {
        assert!(text.contains(&format!("\"{key}\"")), "missing key {key}");
    }
    assert_eq!(Model::from_json(&text).unwrap(), m);
    // A model without statistics round-trips too.
    let c = common::chain_model(3, false);
    assert_eq!(Model::from_json(&c.to_json()).unwrap(), c);
}

#[test]
fn json_reader_rejects_bad_files() {
    let good: serde_json::Value = serde_json::from_str(&learned().to_json()).unwrap();
    let bad = |edit: &dyn Fn(&mut serde_json::Value)| -> String {
        let mut v = good.clone();
        edit(&mut v);
        Model::from_json(&v.to_string()).unwrap_err().to_string()
    };
    assert!(bad(&|v| v["format"] = "hsmm-model/9".into()).contains("format"));
    assert!(bad(&|v| v["covariances"][0][0][0] = (-1.0).into()).contains("state 0"));
    assert!(bad(&|v| v["covariances"][1] = serde_json::json!([[1.0]]))
        .contains("covariances of state 1"));
    assert!(bad(&|v| v["transitions"][0] = serde_json::json!([1.0])).contains("transitions"));
    assert!(bad(&|v| v["means"][0][0] = serde_json::Value::Null).contains("means"));
    assert!(bad(&|v| {
        v.as_object_mut().unwrap().remove("duration_m2");
    })
    .contains("all together"));
    assert!(bad(&|v| v["surprise"] = 1.into()).contains("surprise"));
    assert!(Model::from_json("{\"format\": ").is_err());
    assert!(Model::from_json("").is_err());
}

/// Goal names (issue 12): only end states, 1–32 of `A–Z a–z 0–9 _ . -`, none or
/// one per state; kept by the file format, absent from files without names.
#[test]
fn goal_names_are_checked_and_kept_by_the_file() {
    let base = common::chain_model(4, true); // end states 3 and 4
    let ends = base.end_states();
    let k = base.state_count();
    let mut named = base.clone();
    named.goal_names = vec![String::new(); k];
    named.goal_names[ends[0]] = "A".into();
    named.goal_names[ends[1]] = "receptacle-B.2".into();
    named.validate().unwrap();
    let back = Model::from_json(&named.to_json()).unwrap();
    assert_eq!(back.goal_names, named.goal_names);
    assert_eq!(back.goal_states_named("A"), vec![ends[0]]);
    assert_eq!(back.goal_name(ends[1]), Some("receptacle-B.2"));
    assert!(!base.to_json().contains("goal_names"));
    for (edit, what) in [
        (
            Box::new(|m: &mut Model| m.goal_names = vec!["A".into()]) as Box<dyn Fn(&mut Model)>,
            "length",
        ),
        (
            Box::new(|m: &mut Model| m.goal_names[0] = "A".into()),
            "not an end state",
        ),
        (
            Box::new(|m: &mut Model| m.goal_names[3] = "A;B".into()),
            "character",
        ),
        (
            Box::new(|m: &mut Model| m.goal_names[3] = "x".repeat(33)),
            "too long",
        ),
    ] {
        let mut m = named.clone();
        edit(&mut m);
        assert!(m.validate().is_err(), "{what}");
    }
}
