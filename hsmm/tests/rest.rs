//! The rest-aware extension of the learner (`hsmm::rest`): kinds, end states at
//! the rest, resumption, the state cap, the file format.

use hsmm::structure::{jaccard, visited_states, Structure};
use hsmm::{LearnerParams, Model, OnlineLearner, RestDetector, RestParams, StateKind};
use proptest::prelude::*;

mod common;
use common::reach;
use std::collections::BTreeSet;

fn rest_params() -> RestParams {
    RestParams::new(0.05, 0.03, 0.06, 0.05).unwrap()
}

fn learner(lambda: f64, rest: Option<RestParams>) -> OnlineLearner {
    let mut params = LearnerParams::new(lambda, 1e-4).unwrap();
    if let Some(r) = rest {
        params = params.with_rest(r);
    }
    OnlineLearner::new(params, vec!["x".into(), "y".into()], 0.01).unwrap()
}

/// Learns `demos` in order; returns the states each one was assigned to.
fn learn(l: &mut OnlineLearner, demos: &[Vec<Vec<f64>>]) -> Vec<BTreeSet<usize>> {
    demos
        .iter()
        .map(|d| {
            l.begin_demonstration();
            let visited = d.iter().map(|x| l.observe(x).unwrap().state).collect();
            l.end_demonstration();
            visited
        })
        .collect()
}

fn kinds(m: &Model) -> Vec<StateKind> {
    common::rest_statistics(m).kinds.clone()
}

#[test]
fn the_end_state_is_the_rest_itself() {
    let demo = reach([0.0, 0.0], [1.0, 0.5], 200, 100);
    // Plain Algorithm 1 at a coarse λ: the end state takes in the slow end of the
    // approach, so its mean falls short of where the arm stopped.
    let mut plain = learner(0.3, None);
    learn(&mut plain, std::slice::from_ref(&demo));
    let m = plain.model().unwrap();
    let end = m.end_states()[0];
    let short = ((m.means[end][0] - 1.0).powi(2) + (m.means[end][1] - 0.5).powi(2)).sqrt();
    assert!(short > 0.01, "plain end state {short} from the rest");
    // Rest-aware at the same λ: the end state is a rest state at the rest pose.
    let mut aware = learner(0.3, Some(rest_params()));
    learn(&mut aware, &[demo]);
    let m = aware.model().unwrap();
    let end = m.end_states()[0];
    assert_eq!(kinds(&m)[end], StateKind::Rest);
    let off = ((m.means[end][0] - 1.0).powi(2) + (m.means[end][1] - 0.5).powi(2)).sqrt();
    assert!(off < 1e-3, "rest-aware end state {off} from the rest");
    let start = m.initial.iter().position(|&p| p > 0.0).unwrap();
    assert_eq!(kinds(&m)[start], StateKind::Start);
    assert!(m.means[start].norm() < 1e-3);
}

#[test]
fn demonstrations_of_one_goal_share_their_states() {
    // Two demonstrations to each of two goals, starting a little apart.
    let demos = vec![
        reach([0.0, 0.0], [1.0, 0.0], 150, 80),
        reach([0.02, -0.01], [0.0, 1.0], 170, 90),
        reach([-0.01, 0.02], [1.01, 0.01], 160, 70),
        reach([0.01, 0.01], [0.01, 1.0], 140, 100),
    ];
    let mut l = learner(0.3, Some(rest_params()));
    let v = learn(&mut l, &demos);
    let m = l.model().unwrap();
    let st = Structure::of(&m);
    assert_eq!(st.start_states.len(), 1);
    assert_eq!(st.end_states.len(), 2);
    // Tracing the demonstrations through the final model finds the same sharing.
    let traced: Vec<_> = demos.iter().map(|d| visited_states(&m, d)).collect();
    assert!(jaccard(&traced[0], &traced[2]) >= 0.8, "{traced:?}");
    assert!(jaccard(&traced[1], &traced[3]) >= 0.8, "{traced:?}");
    assert!(jaccard(&v[0], &v[2]) >= 0.8, "{v:?}");
    assert!(jaccard(&v[1], &v[3]) >= 0.8, "{v:?}");
    assert!(jaccard(&v[0], &v[1]) < 1.0);
    // A state visited by two demonstrations has a duration spread.
    for i in 0..m.state_count() {
        if v.iter().filter(|s| s.contains(&i)).count() > 1 {
            assert!(
                m.duration_variances[i] > 0.0,
                "state {i}: {:?} {:?} {:?} {:?}",
                v,
                m.duration_counts,
                m.duration_means,
                kinds(&m)
            );
        }
    }
}

#[test]
fn hysteresis_keeps_a_speed_between_the_thresholds_where_it_was() {
    let mut d = RestDetector::new(rest_params(), 0.01, 1);
    d.begin();
    let mut x = 0.0;
    // Constant speed 0.045: between enter (0.03) and leave (0.06): stays at rest.
    for _ in 0..200 {
        x += 0.045 * 0.01;
        assert_eq!(d.label(&[x]), StateKind::Start);
    }
    // Fast: moves.
    for _ in 0..100 {
        x += 0.5 * 0.01;
        d.label(&[x]);
    }
    assert_eq!(d.label(&[x + 0.005]), StateKind::Motion);
    // Back to 0.045: still moving.
    for _ in 0..200 {
        x += 0.045 * 0.01;
        assert_eq!(d.label(&[x]), StateKind::Motion);
    }
    // Stopped: at rest after motion.
    let mut last = StateKind::Motion;
    for _ in 0..100 {
        last = d.label(&[x]);
    }
    assert_eq!(last, StateKind::Rest);
}

#[test]
fn the_state_cap_holds() {
    let params = LearnerParams::new(0.01, 1e-4)
        .unwrap()
        .with_max_states(3)
        .unwrap();
    let mut l = OnlineLearner::new(params, vec!["x".into()], 0.01).unwrap();
    l.begin_demonstration();
    let mut capped = 0;
    for n in 0..100 {
        let a = l.observe(&[n as f64]).unwrap();
        capped += a.capped as usize;
        assert!(l.state_count() <= 3);
    }
    l.end_demonstration();
    assert_eq!(capped, 97);
    assert!(l.model().unwrap().validate().is_ok());
    assert!(LearnerParams::new(0.1, 1e-4)
        .unwrap()
        .with_max_states(0)
        .is_err());
}

#[test]
fn rest_parameters_are_checked() {
    assert!(RestParams::new(0.1, 0.06, 0.03, 0.05).is_err());
    assert!(RestParams::new(0.0, 0.03, 0.06, 0.05).is_err());
    assert!(RestParams::new(0.1, 0.03, 0.06, f64::NAN).is_err());
}

fn learned_model() -> Model {
    let mut l = learner(0.3, Some(rest_params()));
    learn(
        &mut l,
        &[
            reach([0.0, 0.0], [1.0, 0.0], 150, 80),
            reach([0.0, 0.0], [0.0, 1.0], 150, 80),
        ],
    );
    l.model().unwrap()
}

#[test]
fn the_file_keeps_the_kinds_and_refuses_broken_ones() {
    let m = learned_model();
    let text = m.to_json();
    assert_eq!(Model::from_json(&text).unwrap(), m);
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let kinds_only = {
        let mut w = v.clone();
        w.as_object_mut().unwrap().remove("rest");
        w
    };
    let e = Model::from_json(&kinds_only.to_string()).unwrap_err();
    assert!(e.to_string().contains("rest and state_kinds"), "{e}");
    let short = {
        let mut w = v.clone();
        w["state_kinds"].as_array_mut().unwrap().pop();
        w
    };
    let e = Model::from_json(&short.to_string()).unwrap_err();
    assert!(e.to_string().contains("state_kinds"), "{e}");
    let bad_kind = {
        let mut w = v.clone();
        w["state_kinds"][0] = "sleeping".into();
        w
    };
    assert!(Model::from_json(&bad_kind.to_string()).is_err());
    v["rest"]["enter_speed"] = 1.0.into();
    let e = Model::from_json(&v.to_string()).unwrap_err();
    assert!(e.to_string().contains("rest.enter_speed"), "{e}");
}

proptest! {
    /// Learning in one go equals learning, saving, reloading and learning on,
    /// bit for bit (without and with progress-aware assignment, with the filtered
    /// one-step speed and with the speed over a window); and every
    /// sample joins a state of its own kind.
    #[test]
    fn resumes_exactly_and_keeps_kinds_apart(
        goals in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 1..5),
        split in 0usize..5,
        steps in 60usize..150,
        beta in prop::sample::select(vec![0.0, 0.3, 1.0]),
        window in prop::sample::select(vec![0.0, 0.2]),
        distinct in any::<bool>(),
    ) {
        let rest_params = || {
            rest_params()
                .with_progress(beta)
                .unwrap()
                .with_window(window, 3.0)
                .unwrap()
                .with_distinct_visits(distinct && beta > 0.0)
                .unwrap()
        };
        let demos: Vec<_> = goals
            .iter()
            .map(|&(x, y)| reach([0.0, 0.0], [x, y], steps, 40))
            .collect();
        let split = split.min(demos.len());
        let mut whole = learner(0.2, Some(rest_params()));
        for d in &demos {
            whole.begin_demonstration();
            for x in d {
                let a = whole.observe(x).unwrap();
                let kinds = kinds(&whole.model().unwrap());
                prop_assert_eq!(kinds[a.state], a.kind);
            }
            whole.end_demonstration();
        }
        let mut first = learner(0.2, Some(rest_params()));
        learn(&mut first, &demos[..split]);
        let mut resumed = match first.model() {
            Some(m) => OnlineLearner::from_model(&Model::from_json(&m.to_json()).unwrap()).unwrap(),
            None => learner(0.2, Some(rest_params())),
        };
        learn(&mut resumed, &demos[split..]);
        prop_assert_eq!(resumed.model().unwrap().to_json(), whole.model().unwrap().to_json());
    }
}
