//! Online merging of states (`RestParams::merge`): a merge leaves the learner
//! exactly as if every sample of the two states had been assigned to one; pairs
//! that cannot be merged are refused and change nothing; the automatic merge
//! fires when two unjoined means of one kind come within the threshold, the
//! trace follows it, and learning resumes bit for bit.

use hsmm::{LearnerParams, Merge, Model, OnlineLearner, RestParams, StateKind};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

mod common;
use common::{reach, remap};

const GAMMA: f64 = 1e-3;

fn learner(lambda: f64, rest_lambda: f64, merge: bool) -> OnlineLearner {
    let rest = RestParams::new(rest_lambda, 0.03, 0.06, 0.05)
        .unwrap()
        .with_merge(merge);
    let params = LearnerParams::new(lambda, GAMMA).unwrap().with_rest(rest);
    OnlineLearner::new(params, vec!["x".into(), "y".into()], 0.01).unwrap()
}

fn kinds(m: &Model) -> Vec<StateKind> {
    common::rest_statistics(m).kinds.clone()
}

/// Brute-force statistics of samples with their final labels: what a learner
/// that had assigned each sample to its label would hold.
fn check_against_recount(model: &Model, demos: &[Vec<Vec<f64>>], labels: &[Vec<usize>]) {
    let k = model.state_count();
    let stats = model.statistics.as_ref().unwrap();
    let mut samples: Vec<Vec<&Vec<f64>>> = vec![vec![]; k];
    let mut starts = vec![0u64; k];
    let mut ends = vec![0u64; k];
    let mut transitions = vec![vec![0u64; k]; k];
    let mut runs: Vec<Vec<f64>> = vec![vec![]; k];
    for (demo, lab) in demos.iter().zip(labels) {
        let mut prev: Option<(usize, f64)> = None;
        for (x, &q) in demo.iter().zip(lab) {
            samples[q].push(x);
            prev = match prev {
                None => {
                    starts[q] += 1;
                    Some((q, 1.0))
                }
                Some((p, n)) if p == q => Some((p, n + 1.0)),
                Some((p, n)) => {
                    runs[p].push(n);
                    transitions[p][q] += 1;
                    Some((q, 1.0))
                }
            };
        }
        if let Some((p, n)) = prev {
            runs[p].push(n);
            ends[p] += 1;
        }
    }
    assert_eq!(stats.transition_counts, transitions);
    assert_eq!(stats.start_counts, starts);
    assert_eq!(stats.end_counts, ends);
    for i in 0..k {
        let n = samples[i].len() as f64;
        assert_eq!(stats.state_counts[i], samples[i].len() as u64, "state {i}");
        let mean = samples[i]
            .iter()
            .fold(DVector::zeros(2), |a, x| a + DVector::from_column_slice(x))
            / n;
        let mut cov = DMatrix::identity(2, 2) * GAMMA;
        for x in &samples[i] {
            let e = DVector::from_column_slice(x) - &mean;
            cov += &e * e.transpose() / n;
        }
        assert!((&model.means[i] - &mean).amax() < 1e-9, "mean {i}");
        assert!(
            (&model.covariances[i] - &cov).amax() < 1e-9,
            "covariance {i}"
        );
        assert_eq!(model.duration_counts[i], runs[i].len() as u64, "runs {i}");
        if !runs[i].is_empty() {
            let m = runs[i].iter().sum::<f64>() / runs[i].len() as f64;
            let m2: f64 = runs[i].iter().map(|d| (d - m).powi(2)).sum();
            assert!(
                (model.duration_means[i] - m).abs() < 1e-9,
                "duration mean {i}"
            );
            assert!((stats.duration_m2[i] - m2).abs() < 1e-7, "M2 {i}");
        }
    }
}

/// Demonstrations to random goals from near the origin, every one with a rest.
fn demos_strategy() -> impl Strategy<Value = Vec<Vec<Vec<f64>>>> {
    prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, 40usize..120, 5usize..40), 1..6).prop_map(
        |goals| {
            goals
                .into_iter()
                .map(|(x, y, steps, rest)| reach([0.0, 0.0], [x, y], steps, rest))
                .collect()
        },
    )
}

proptest! {
    /// Merging two states (here: the first admissible pair, at a random point,
    /// possibly mid-demonstration) gives exactly the statistics of assigning all
    /// their samples to one state: counts, means, covariances, starts, ends,
    /// transitions, runs.
    #[test]
    fn a_merge_is_as_if_the_samples_had_gone_to_one_state(
        demos in demos_strategy(),
        at_demo in 0usize..6,
        at_sample in 0usize..400,
        lambda in 0.05f64..0.4,
    ) {
        let mut l = learner(lambda, lambda / 2.0, false);
        let mut labels: Vec<Vec<usize>> = Vec::new();
        let at_demo = at_demo.min(demos.len() - 1);
        let mut merged = false;
        for (n, d) in demos.iter().enumerate() {
            l.begin_demonstration();
            labels.push(Vec::new());
            for (t, x) in d.iter().enumerate() {
                if !merged && n == at_demo && t == at_sample.min(d.len() - 1) && l.state_count() > 0 {
                    let m = l.model().unwrap();
                    let ks = kinds(&m);
                    let c = &m.statistics.as_ref().unwrap().transition_counts;
                    let k = m.state_count();
                    let pair = (0..k)
                        .flat_map(|a| (a + 1..k).map(move |b| (a, b)))
                        .find(|&(a, b)| ks[a] == ks[b] && c[a][b] == 0 && c[b][a] == 0);
                    if let Some((a, b)) = pair {
                        let merge = l.merge_states(b, a).unwrap();
                        prop_assert_eq!(merge, Merge { kept: a, removed: b });
                        prop_assert_eq!(l.state_count(), k - 1);
                        remap(&mut labels, merge);
                        merged = true;
                    }
                }
                let a = l.observe(x).unwrap();
                prop_assert!(a.merged.is_none());
                labels.last_mut().unwrap().push(a.state);
            }
            l.end_demonstration();
        }
        let model = l.model().unwrap();
        model.validate().unwrap();
        check_against_recount(&model, &demos, &labels);
    }

    /// With merging on, the learner's own merges keep the statistics exact too
    /// (labels remapped through every reported merge), every sample joins a
    /// state of its own kind, and learning resumed from the saved model equals
    /// learning in one go, bit for bit.
    #[test]
    fn automatic_merges_are_exact_and_resume_bit_for_bit(
        demos in demos_strategy(),
        split in 0usize..6,
        lambda in 0.05f64..0.4,
    ) {
        let mut whole = learner(lambda, lambda / 2.0, true);
        let mut labels: Vec<Vec<usize>> = Vec::new();
        for d in &demos {
            whole.begin_demonstration();
            labels.push(Vec::new());
            for x in d {
                let a = whole.observe(x).unwrap();
                if let Some(m) = a.merged {
                    remap(&mut labels, m);
                }
                prop_assert_eq!(kinds(&whole.model().unwrap())[a.state], a.kind);
                labels.last_mut().unwrap().push(a.state);
            }
            whole.end_demonstration();
        }
        let model = whole.model().unwrap();
        check_against_recount(&model, &demos, &labels);

        let split = split.min(demos.len());
        let mut first = learner(lambda, lambda / 2.0, true);
        for d in &demos[..split] {
            first.begin_demonstration();
            for x in d {
                first.observe(x).unwrap();
            }
            first.end_demonstration();
        }
        let mut resumed = match first.model() {
            Some(m) => OnlineLearner::from_model(&Model::from_json(&m.to_json()).unwrap()).unwrap(),
            None => learner(lambda, lambda / 2.0, true),
        };
        for d in &demos[split..] {
            resumed.begin_demonstration();
            for x in d {
                resumed.observe(x).unwrap();
            }
            resumed.end_demonstration();
        }
        prop_assert_eq!(resumed.model().unwrap().to_json(), model.to_json());
    }
}

/// Three reaches to the right whose rests lie 0.06, then 0.03, from the first:
/// the second opens a rest state of its own (0.06 > λ_rest = 0.05); the third
/// rests between them, joins the first, pulls its mean within λ_rest of the
/// second, and the two rests merge (no transition joins them).
fn three_rests() -> Vec<Vec<Vec<f64>>> {
    vec![
        reach([0.0, 0.0], [1.0, 0.0], 100, 60),
        reach([0.0, 0.0], [1.06, 0.0], 100, 60),
        reach([0.0, 0.0], [1.03, 0.0], 100, 200),
    ]
}

#[test]
fn two_rests_that_come_close_merge_and_the_trace_follows() {
    for merge in [false, true] {
        let mut l = learner(0.3, 0.05, merge);
        let mut visited: Vec<Vec<usize>> = Vec::new();
        let mut merges = Vec::new();
        for d in three_rests() {
            l.begin_demonstration();
            visited.push(Vec::new());
            for x in &d {
                let a = l.observe(x).unwrap();
                if let Some(m) = a.merged {
                    merges.push(m);
                    remap(&mut visited, m);
                }
                visited.last_mut().unwrap().push(a.state);
            }
            l.end_demonstration();
        }
        let m = l.model().unwrap();
        let ks = kinds(&m);
        let rests: Vec<usize> = (0..m.state_count())
            .filter(|&i| ks[i] == StateKind::Rest)
            .collect();
        let ends: Vec<usize> = visited.iter().map(|v| *v.last().unwrap()).collect();
        if merge {
            // (The motion states of the three reaches, whose means also come
            // within λ of each other off the chain, merge too.)
            assert!(!merges.is_empty());
            assert_eq!(rests.len(), 1, "{ks:?} {merges:?}");
            // All three end in the one rest state, and it holds all their rest samples.
            assert!(ends.iter().all(|&e| e == rests[0]), "{ends:?}");
            assert_eq!(m.statistics.as_ref().unwrap().end_counts[rests[0]], 3);
            assert_eq!(m.duration_counts[rests[0]], 3);
            assert!(m.duration_variances[rests[0]] > 0.0);
            let x = m.means[rests[0]][0];
            assert!(x > 1.0 && x < 1.06, "{x}");
        } else {
            assert!(merges.is_empty());
            assert_eq!(rests.len(), 2, "{ks:?}");
            assert_ne!(ends[0], ends[1]);
        }
        check_against_recount(&m, &three_rests(), &visited);
    }
}

#[test]
fn pairs_that_cannot_merge_are_refused_and_change_nothing() {
    let mut l = learner(0.3, 0.05, false);
    for d in three_rests() {
        l.begin_demonstration();
        for x in &d {
            l.observe(x).unwrap();
        }
        l.end_demonstration();
    }
    let before = l.model().unwrap().to_json();
    let m = l.model().unwrap();
    let ks = kinds(&m);
    let c = &m.statistics.as_ref().unwrap().transition_counts;
    let k = m.state_count();
    let joined = (0..k)
        .flat_map(|a| (0..k).map(move |b| (a, b)))
        .find(|&(a, b)| c[a][b] > 0 && ks[a] == ks[b])
        .expect("a reach of length 1 at λ = 0.3 has a chain of motion states");
    let other_kind = (1..k).find(|&b| ks[b] != ks[0]).unwrap();
    for (a, b, says) in [
        (0, 0, "two different"),
        (0, k, "two different"),
        (0, other_kind, "is start"),
        (joined.0, joined.1, "a transition joins"),
    ] {
        let e = l.merge_states(a, b).unwrap_err().to_string();
        assert!(e.contains(says), "{a}, {b}: {e}");
        assert_eq!(l.model().unwrap().to_json(), before);
    }
}

#[test]
fn the_file_keeps_the_merge_flag() {
    let mut l = learner(0.3, 0.05, true);
    l.begin_demonstration();
    for x in &three_rests()[0] {
        l.observe(x).unwrap();
    }
    l.end_demonstration();
    let text = l.model().unwrap().to_json();
    assert!(text.contains("\"merge\": true"), "{text}");
    let m = Model::from_json(&text).unwrap();
    assert!(
        m.statistics
            .as_ref()
            .unwrap()
            .rest
            .as_ref()
            .unwrap()
            .params
            .merge
    );
    // Without merging the key is absent, so files of before read as they were.
    let mut plain = learner(0.3, 0.05, false);
    plain.begin_demonstration();
    plain.observe(&[0.0, 0.0]).unwrap();
    plain.end_demonstration();
    let text = plain.model().unwrap().to_json();
    assert!(!text.contains("merge"), "{text}");
    assert!(
        !Model::from_json(&text)
            .unwrap()
            .statistics
            .unwrap()
            .rest
            .unwrap()
            .params
            .merge
    );
}
