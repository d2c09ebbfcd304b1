//! Progress-aware assignment (`RestParams::progress_beta`): off at β = 0, bit for
//! bit the learner without it; with β > 0 the per-state mean progress stays exact
//! under merging (a brute-force recount), learning resumes bit for bit, and the
//! file refuses missing, extra, short or bad progress means.

use hsmm::{LearnerParams, Model, OnlineLearner, RestParams, StateKind};
use proptest::prelude::*;

mod common;
use common::{reach, remap};

const GAMMA: f64 = 1e-3;
const DT: f64 = 0.01;

fn rest(rest_lambda: f64, merge: bool, beta: f64) -> RestParams {
    RestParams::new(rest_lambda, 0.03, 0.06, 0.05)
        .unwrap()
        .with_merge(merge)
        .with_progress(beta)
        .unwrap()
}

fn learner(lambda: f64, rest: RestParams) -> OnlineLearner {
    let params = LearnerParams::new(lambda, GAMMA).unwrap().with_rest(rest);
    OnlineLearner::new(params, vec!["x".into(), "y".into()], DT).unwrap()
}

/// Learns `demos`; returns the label of every sample, remapped through every
/// merge to the final indices, and each sample's kind.
fn learn(l: &mut OnlineLearner, demos: &[Vec<Vec<f64>>]) -> (Vec<Vec<usize>>, Vec<Vec<StateKind>>) {
    let mut labels: Vec<Vec<usize>> = Vec::new();
    let mut kinds = Vec::new();
    for d in demos {
        l.begin_demonstration();
        labels.push(Vec::new());
        kinds.push(Vec::new());
        for x in d {
            let a = l.observe(x).unwrap();
            if let Some(m) = a.merged {
                remap(&mut labels, m);
            }
            labels.last_mut().unwrap().push(a.state);
            kinds.last_mut().unwrap().push(a.kind);
        }
        l.end_demonstration();
    }
    (labels, kinds)
}

fn progress_means(m: &Model) -> Option<Vec<f64>> {
    common::rest_statistics(m).progress_means.clone()
}

/// The progress `p` of every sample, recomputed from the kinds alone: 0 at the
/// first motion sample after a start or rest sample (or at the start of a
/// demonstration), `+dt` per further motion sample; 0 for start and rest samples.
fn recount_progress(kinds: &[Vec<StateKind>]) -> Vec<Vec<f64>> {
    kinds
        .iter()
        .map(|demo| {
            let mut p = 0.0;
            let mut previous = None;
            demo.iter()
                .map(|&k| {
                    let here = if k == StateKind::Motion {
                        p = if previous == Some(StateKind::Motion) {
                            p + DT
                        } else {
                            0.0
                        };
                        p
                    } else {
                        0.0
                    };
                    previous = Some(k);
                    here
                })
                .collect()
        })
        .collect()
}

/// Demonstrations to random goals from near the origin, every one with a rest;
/// some with a pause half-way (a second motion, whose progress restarts at 0).
fn demos_strategy() -> impl Strategy<Value = Vec<Vec<Vec<f64>>>> {
    prop::collection::vec(
        (
            -1.0f64..1.0,
            -1.0f64..1.0,
            40usize..120,
            5usize..40,
            prop::bool::ANY,
        ),
        1..6,
    )
    .prop_map(|goals| {
        goals
            .into_iter()
            .map(|(x, y, steps, rest, pause)| {
                if pause {
                    let mut d = reach([0.0, 0.0], [x / 2.0, y / 2.0], steps / 2 + 20, rest);
                    let second = reach([x / 2.0, y / 2.0], [x, y], steps, rest);
                    d.extend(second.into_iter().skip(rest));
                    d
                } else {
                    reach([0.0, 0.0], [x, y], steps, rest)
                }
            })
            .collect()
    })
}

/// The demonstrations and the model of `hsmm learn --lambda 0.3 --gamma 1e-3
/// --rest-lambda 0.05 --rest-merge` on them, written by the learner before
/// progress-aware assignment existed (commit 144a731).
const DEMOS: &str = include_str!("data/rest_merge_demos.json");
const MODEL_BEFORE: &str = include_str!("data/rest_merge_model_144a731.json");

#[test]
fn beta_zero_is_the_learner_of_before_bit_for_bit() {
    let file: serde_json::Value = serde_json::from_str(DEMOS).unwrap();
    let demos: Vec<Vec<Vec<f64>>> = serde_json::from_value(file["demonstrations"].clone()).unwrap();
    let mut l = learner(0.3, rest(0.05, true, 0.0));
    l.set_model_id("");
    learn(&mut l, &demos);
    let text = l.model().unwrap().to_json();
    assert_eq!(text.trim_end(), MODEL_BEFORE.trim_end());
    assert!(!text.contains("progress"), "{text}");
    // And the same with β left at its default.
    let plain = RestParams::new(0.05, 0.03, 0.06, 0.05)
        .unwrap()
        .with_merge(true);
    assert_eq!(plain.progress_beta, 0.0);
    let mut l = learner(0.3, plain);
    learn(&mut l, &demos);
    assert_eq!(l.model().unwrap().to_json(), text);
}

#[test]
fn progress_changes_the_assignment_and_is_saved() {
    let file: serde_json::Value = serde_json::from_str(DEMOS).unwrap();
    let demos: Vec<Vec<Vec<f64>>> = serde_json::from_value(file["demonstrations"].clone()).unwrap();
    let mut l = learner(0.3, rest(0.05, true, 0.3));
    learn(&mut l, &demos);
    let m = l.model().unwrap();
    let text = m.to_json();
    assert!(text.contains("\"progress_beta\": 0.3"), "{text}");
    let p = progress_means(&m).unwrap();
    assert_eq!(p.len(), m.state_count());
    assert!(p.iter().any(|&x| x > 0.0));
    assert_ne!(text.trim_end(), MODEL_BEFORE.trim_end());
    assert_eq!(Model::from_json(&text).unwrap(), m);
}

proptest! {
    /// With β > 0 and merging, every state's `p̄` is the mean progress of the
    /// samples it holds under the final labels (start and rest samples count as
    /// 0), through every merge; motion samples join motion states only; and
    /// learning resumed from the saved model equals learning in one go, bit for bit.
    #[test]
    fn progress_means_are_exact_and_resume_bit_for_bit(
        demos in demos_strategy(),
        split in 0usize..6,
        lambda in 0.05f64..0.4,
        beta in 0.05f64..2.0,
    ) {
        let params = rest(lambda / 2.0, true, beta);
        let mut whole = learner(lambda, params);
        let (labels, kinds) = learn(&mut whole, &demos);
        let model = whole.model().unwrap();
        let p = progress_means(&model).unwrap();
        let k = model.state_count();
        let progress = recount_progress(&kinds);
        let mut sums = vec![0.0; k];
        let mut counts = vec![0u64; k];
        for ((lab, pr), kd) in labels.iter().zip(&progress).zip(&kinds) {
            for ((&q, &x), &kind) in lab.iter().zip(pr).zip(kd) {
                sums[q] += x;
                counts[q] += 1;
                let state_kind = model.statistics.as_ref().unwrap().rest.as_ref().unwrap().kinds[q];
                prop_assert_eq!(state_kind, kind);
            }
        }
        for i in 0..k {
            prop_assert_eq!(counts[i], model.statistics.as_ref().unwrap().state_counts[i]);
            let mean = sums[i] / counts[i] as f64;
            prop_assert!((p[i] - mean).abs() <= 1e-9 * (1.0 + mean), "state {}: {} vs {}", i, p[i], mean);
        }

        let split = split.min(demos.len());
        let mut first = learner(lambda, params);
        learn(&mut first, &demos[..split]);
        let mut resumed = match first.model() {
            Some(m) => OnlineLearner::from_model(&Model::from_json(&m.to_json()).unwrap()).unwrap(),
            None => learner(lambda, params),
        };
        learn(&mut resumed, &demos[split..]);
        prop_assert_eq!(resumed.model().unwrap().to_json(), model.to_json());
    }

    /// A merge by hand (any admissible pair, at any point) keeps `p̄` the
    /// count-weighted mean of the two.
    #[test]
    fn a_merge_by_hand_pools_the_progress_means(
        demos in demos_strategy(),
        lambda in 0.05f64..0.4,
    ) {
        let mut l = learner(lambda, rest(lambda / 2.0, false, 0.5));
        learn(&mut l, &demos);
        let m = l.model().unwrap();
        let ks = m.statistics.as_ref().unwrap().rest.as_ref().unwrap().kinds.clone();
        let c = m.statistics.as_ref().unwrap().transition_counts.clone();
        let n = m.statistics.as_ref().unwrap().state_counts.clone();
        let p = progress_means(&m).unwrap();
        let k = m.state_count();
        let pair = (0..k)
            .flat_map(|a| (a + 1..k).map(move |b| (a, b)))
            .find(|&(a, b)| ks[a] == ks[b] && c[a][b] == 0 && c[b][a] == 0);
        if let Some((a, b)) = pair {
            l.merge_states(a, b).unwrap();
            let after = progress_means(&l.model().unwrap()).unwrap();
            let expected = (n[a] as f64 * p[a] + n[b] as f64 * p[b]) / (n[a] + n[b]) as f64;
            prop_assert_eq!(after[a], expected);
            prop_assert_eq!(after.len(), k - 1);
        }
    }
}

fn saved_with_progress() -> serde_json::Value {
    let mut l = learner(0.3, rest(0.05, true, 0.3));
    learn(
        &mut l,
        &[
            reach([0.0, 0.0], [1.0, 0.0], 150, 80),
            reach([0.0, 0.0], [0.0, 1.0], 150, 80),
        ],
    );
    serde_json::from_str(&l.model().unwrap().to_json()).unwrap()
}

fn refused(v: &serde_json::Value) -> String {
    Model::from_json(&v.to_string()).unwrap_err().to_string()
}

#[test]
fn the_file_refuses_missing_extra_and_bad_progress_means() {
    let v = saved_with_progress();
    assert!(Model::from_json(&v.to_string()).is_ok());

    // β > 0 without the means: cannot resume.
    let mut w = v.clone();
    w.as_object_mut().unwrap().remove("progress_means");
    let e = refused(&w);
    assert!(e.contains("progress_means") && e.contains("missing"), "{e}");

    // The means with β = 0 (absent): refused, not silently dropped.
    let mut w = v.clone();
    w["rest"].as_object_mut().unwrap().remove("progress_beta");
    let e = refused(&w);
    assert!(
        e.contains("progress_means") && e.contains("progress_beta is 0"),
        "{e}"
    );

    // Without rest-aware learning at all.
    let mut w = v.clone();
    w.as_object_mut().unwrap().remove("rest");
    w.as_object_mut().unwrap().remove("state_kinds");
    let e = refused(&w);
    assert!(e.contains("progress_means"), "{e}");

    // Wrong length.
    let mut w = v.clone();
    w["progress_means"].as_array_mut().unwrap().pop();
    let e = refused(&w);
    assert!(
        e.contains("progress_means") && e.contains("expected size"),
        "{e}"
    );

    // Negative, or not a number.
    let mut w = v.clone();
    w["progress_means"][1] = (-0.5).into();
    let e = refused(&w);
    assert!(
        e.contains("progress_means") && e.contains("negative"),
        "{e}"
    );
    let mut w = v.clone();
    w["progress_means"][1] = "fast".into();
    let e = refused(&w);
    assert!(e.contains("progress_means"), "{e}");

    // A bad β.
    let mut w = v.clone();
    w["rest"]["progress_beta"] = (-0.3).into();
    let e = refused(&w);
    assert!(e.contains("rest.progress_beta"), "{e}");
}

#[test]
fn beta_is_checked() {
    let r = RestParams::new(0.05, 0.03, 0.06, 0.05).unwrap();
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let e = r.with_progress(bad).unwrap_err().to_string();
        assert!(e.contains("rest.progress_beta"), "{e}");
    }
    assert!(r.with_progress(0.0).is_ok());
    assert!(!r.with_progress(0.0).unwrap().progress());
    assert!(r.with_progress(0.3).unwrap().progress());
}
