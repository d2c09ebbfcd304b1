//! Loops and generation that follows the task (issue 19): a skill whose end pose
//! equals the pose it turned from (a valve turned once around), learned with
//! distinct visits (`RestParams::distinct_visits`), and the most likely state
//! sequence (`Generator::most_likely_sequence`) against the most likely state per
//! step on a chained motion.

use hsmm::structure::Structure;
use hsmm::{
    DurationSettings, Generator, LearnerParams, LqrSettings, Model, OnlineLearner, RestParams,
    Start, StateKind, Tracker,
};
use nalgebra::DVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

const DT: f64 = 0.01;
const RADIUS: f64 = 0.3;

fn min_jerk(t: f64) -> f64 {
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// From near (0, 0) to near (1, 0), a pause, once around a circle of radius
/// 0.3 through the pause pose (centre (1, 0.3)), a rest there. Samples, and the
/// index of the turn's first sample.
fn valve(rng: &mut ChaCha8Rng) -> (Vec<Vec<f64>>, usize) {
    let from = [rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02)];
    let handle = [
        1.0 + rng.random_range(-0.003..0.003),
        rng.random_range(-0.003..0.003),
    ];
    let mut out = vec![from.to_vec(); rng.random_range(40..70)];
    let reach = rng.random_range(180..240);
    for n in 1..=reach {
        let s = min_jerk(n as f64 / reach as f64);
        out.push(
            (0..2)
                .map(|i| from[i] + s * (handle[i] - from[i]))
                .collect(),
        );
    }
    out.extend(std::iter::repeat_n(
        handle.to_vec(),
        rng.random_range(30..60),
    ));
    let turn_start = out.len() - 1;
    let turn = rng.random_range(220..300);
    for n in 1..=turn {
        let phi = std::f64::consts::TAU * min_jerk(n as f64 / turn as f64);
        out.push(vec![
            handle[0] + RADIUS * phi.sin(),
            handle[1] + RADIUS * (1.0 - phi.cos()),
        ]);
    }
    out.extend(std::iter::repeat_n(
        handle.to_vec(),
        rng.random_range(100..150),
    ));
    (out, turn_start)
}

fn params(distinct: bool) -> LearnerParams {
    let rest = RestParams::new(0.05, 0.03, 0.06, 0.05)
        .unwrap()
        .with_merge(true)
        .with_progress(0.3)
        .unwrap()
        .with_window(0.2, 3.0)
        .unwrap()
        .with_distinct_visits(distinct)
        .unwrap();
    LearnerParams::new(0.15, 1e-4).unwrap().with_rest(rest)
}

fn learn(p: LearnerParams, demos: &[Vec<Vec<f64>>]) -> Model {
    let mut l = OnlineLearner::new(p, vec!["x".into(), "y".into()], DT).unwrap();
    for d in demos {
        l.begin_demonstration();
        for x in d {
            l.observe(x).unwrap();
        }
        l.end_demonstration();
    }
    l.model().unwrap()
}

/// Whether some state can reach itself through the transitions.
fn has_cycle(m: &Model) -> bool {
    let k = m.state_count();
    (0..k).any(|s| {
        let mut seen = vec![false; k];
        let mut stack = vec![s];
        while let Some(i) = stack.pop() {
            for (j, seen_j) in seen.iter_mut().enumerate() {
                if m.transitions[(i, j)] > 0.0 {
                    if j == s {
                        return true;
                    }
                    if !*seen_j {
                        *seen_j = true;
                        stack.push(j);
                    }
                }
            }
        }
        false
    })
}

fn arc(points: &[DVector<f64>]) -> f64 {
    points.windows(2).map(|w| (&w[1] - &w[0]).norm()).sum()
}

#[test]
fn a_loop_keeps_its_start_and_its_end_apart_and_reproduction_runs_it() {
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let demos: Vec<_> = (0..4).map(|_| valve(&mut rng)).collect();
    let samples: Vec<_> = demos.iter().map(|(d, _)| d.clone()).collect();

    // Without distinct visits: the pause and the end share a rest state, the
    // graph has a cycle and no terminal state.
    let plain = learn(params(false), &samples);
    assert!(has_cycle(&plain), "expected the loop to close a cycle");
    assert!((0..plain.state_count()).all(|i| plain.transitions.row(i).sum() > 0.0));

    let m = learn(params(true), &samples);
    let st = Structure::of(&m);
    let kinds = &common::rest_statistics(&m).kinds;
    assert!(!has_cycle(&m), "distinct visits left a cycle");
    assert_eq!(st.start_states.len(), 1);
    assert_eq!(st.end_states.len(), 1, "{:?}", st.end_states);
    let end = st.end_states[0];
    assert_eq!(kinds[end], StateKind::Rest);
    // The pause: the rest state the turn starts from, a different one at the same pose.
    let pause = (0..m.state_count())
        .find(|&i| kinds[i] == StateKind::Rest && i != end)
        .expect("a pause state");
    assert!((&m.means[pause] - &m.means[end]).norm() < 0.01);

    // Goal-conditioned reproduction from the pause runs the whole loop.
    let generator = Generator::new(&m, DurationSettings::default()).unwrap();
    let tracker = Tracker::new(&m, LqrSettings::new(1.0, 0.0).unwrap()).unwrap();
    let (d0, turn_start) = &demos[0];
    let start = DVector::from_vec(d0[*turn_start].clone());
    let demonstrated: Vec<DVector<f64>> = d0[*turn_start..]
        .iter()
        .map(|x| DVector::from_vec(x.clone()))
        .collect();
    let states = generator
        .most_likely_sequence(&Start::State(pause), 800, Some(end))
        .unwrap();
    let r = tracker
        .rollout(&states, &start, &DVector::zeros(2))
        .unwrap();
    let ratio = arc(&r.positions) / arc(&demonstrated);
    let back = (r.positions.last().unwrap() - &start).norm();
    eprintln!("loop: arc {ratio:.3} of the demonstrated, ends {back:.5} from the turn's start");
    assert!(ratio >= 0.95, "arc {ratio:.3} of the demonstrated");
    assert!(back < 0.01, "ends {back:.4} from where the turn began");
}

/// A chained motion through many states, short ones between long ones: the
/// most likely state per step leaves some out, the most likely sequence visits
/// every state of the chain, in order.
#[test]
fn the_most_likely_sequence_visits_every_state_of_a_chain() {
    let k = 12;
    let mut m = common::chain_model(k, false);
    // Long and short stays alternate, with wide spreads: the short state is
    // never the most likely one at any single step.
    for i in 0..k {
        let long = i % 2 == 0;
        m.duration_means[i] = if long { 60.0 } else { 6.0 };
        m.duration_variances[i] = if long { 400.0 } else { 4.0 };
    }
    m.validate().unwrap();
    let g = Generator::new(&m, DurationSettings::default()).unwrap();
    let steps = 1000;
    let per_step = g.deterministic(&Start::State(0), steps, None).unwrap();
    let sequence = g
        .most_likely_sequence(&Start::State(0), steps, None)
        .unwrap();
    let visited = |s: &[usize]| {
        let mut v: Vec<usize> = s.to_vec();
        v.dedup();
        v
    };
    let chain: Vec<usize> = (0..k).collect();
    assert_eq!(visited(&sequence), chain);
    let missed = k - visited(&per_step).len();
    assert!(
        missed > 0,
        "the per-step argmax visited every state: {:?}",
        visited(&per_step)
    );
    eprintln!(
        "chain of {k}: per-step argmax visits {:?} ({missed} left out); the sequence visits all",
        visited(&per_step)
    );
    // With a goal: the path to it.
    let to_five = g
        .most_likely_sequence(&Start::State(0), steps, Some(k - 1))
        .unwrap();
    assert_eq!(visited(&to_five), chain);
}
