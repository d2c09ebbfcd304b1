//! State-sequence generation (notes §3).

mod common;

use hsmm::{DurationSettings, GenerateError, Generator, Start};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn runs(states: &[usize]) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = vec![];
    for &s in states {
        match out.last_mut() {
            Some((q, n)) if *q == s => *n += 1,
            _ => out.push((s, 1)),
        }
    }
    out
}

#[test]
fn deterministic_follows_the_chain_with_mean_durations() {
    let model = common::chain_model(4, false); // durations 6, 8, 10, 12
    let g = Generator::new(
        &model,
        DurationSettings {
            min_variance: 0.25,
            max_duration: 100,
        },
    )
    .unwrap();
    let states = g.deterministic(&Start::Initial, 60, None).unwrap();
    let r = runs(&states);
    assert_eq!(r.iter().map(|x| x.0).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
    // Close to the mean durations (argmax switches when the next state dominates).
    for (i, &(_, n)) in r.iter().take(3).enumerate() {
        let mean = model.duration_means[i];
        assert!(
            (n as f64 - mean).abs() <= 2.0,
            "state {i} lasted {n}, mean {mean}"
        );
    }
    // The terminal state holds to the end.
    assert_eq!(*states.last().unwrap(), 3);
    // Same answer every time.
    assert_eq!(g.deterministic(&Start::Initial, 60, None).unwrap(), states);
}

#[test]
fn stochastic_durations_and_branches_follow_the_model() {
    let model = common::chain_model(3, true); // 0 → 1 (0.7) | 3 (0.3); 1 → 2
    let g = Generator::new(&model, DurationSettings::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut to_one, mut first) = (0, vec![]);
    let n = 2000;
    for _ in 0..n {
        let s = g.stochastic(&Start::Initial, 80, None, &mut rng).unwrap();
        let r = runs(&s);
        assert_eq!(r[0].0, 0);
        first.push(r[0].1 as f64);
        if r[1].0 == 1 {
            to_one += 1;
            assert_eq!(r[2].0, 2);
        } else {
            assert_eq!(r[1].0, 3);
            assert_eq!(r.len(), 2, "terminal 3 holds to the end");
        }
    }
    let p = to_one as f64 / n as f64;
    assert!((p - 0.7).abs() < 0.04, "branch probability {p}");
    let mean = first.iter().sum::<f64>() / n as f64;
    let var = first.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    assert!((mean - 6.0).abs() < 0.15, "mean duration {mean}");
    assert!((var - 2.0).abs() < 0.4, "duration variance {var}");
}

#[test]
fn seeded_sampling_is_reproducible() {
    let model = common::chain_model(3, true);
    let g = Generator::new(&model, DurationSettings::default()).unwrap();
    let a = g
        .stochastic(&Start::Initial, 50, None, &mut ChaCha8Rng::seed_from_u64(1))
        .unwrap();
    let b = g
        .stochastic(&Start::Initial, 50, None, &mut ChaCha8Rng::seed_from_u64(1))
        .unwrap();
    assert_eq!(a, b);
}

#[test]
fn goal_conditioning_reaches_the_goal_or_refuses() {
    let model = common::chain_model(3, true); // terminals 2 and 3
    let g = Generator::new(&model, DurationSettings::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for goal in [2, 3] {
        for _ in 0..200 {
            let s = g
                .stochastic(&Start::Initial, 80, Some(goal), &mut rng)
                .unwrap();
            assert_eq!(*s.last().unwrap(), goal);
        }
        let s = g.deterministic(&Start::Initial, 80, Some(goal)).unwrap();
        assert_eq!(*s.last().unwrap(), goal);
    }
    // From state 1 only terminal 2 can be reached.
    assert_eq!(
        g.deterministic(&Start::State(1), 10, Some(3)).unwrap_err(),
        GenerateError::GoalUnreachable { goal: 3 }
    );
    assert!(matches!(
        g.deterministic(&Start::Initial, 10, Some(1)),
        Err(GenerateError::GoalNotEndState { state: 1, .. })
    ));
    assert!(matches!(
        g.deterministic(&Start::Initial, 10, Some(9)),
        Err(GenerateError::NoSuchState { state: 9, .. })
    ));
}

#[test]
fn goal_probabilities_follow_the_branches() {
    let model = common::chain_model(3, true);
    let g = Generator::new(&model, DurationSettings::default()).unwrap();
    let p = g.goal_probabilities(&[1.0, 0.0, 0.0, 0.0]);
    assert_eq!(p.len(), 2);
    assert!((p[0].1 - 0.7).abs() < 1e-9 && p[0].0 == 2);
    assert!((p[1].1 - 0.3).abs() < 1e-9 && p[1].0 == 3);
    let p = g.goal_probabilities(&[0.0, 1.0, 0.0, 0.0]);
    assert!((p[0].1 - 1.0).abs() < 1e-9);
}

#[test]
fn elapsed_time_shortens_the_remaining_stay() {
    let model = common::chain_model(3, false); // state 0 lasts about 6 steps
    let g = Generator::new(
        &model,
        DurationSettings {
            min_variance: 0.25,
            max_duration: 100,
        },
    )
    .unwrap();
    let fresh = runs(&g.deterministic(&Start::State(0), 40, None).unwrap())[0].1;
    let later = runs(
        &g.deterministic(
            &Start::Elapsed {
                state: 0,
                elapsed: 4,
            },
            40,
            None,
        )
        .unwrap(),
    )[0]
    .1;
    assert!(
        fresh >= 5 && later <= 3,
        "fresh {fresh}, after 4 steps {later}"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for _ in 0..100 {
        let s = g
            .stochastic(
                &Start::Elapsed {
                    state: 0,
                    elapsed: 5,
                },
                40,
                None,
                &mut rng,
            )
            .unwrap();
        assert!(runs(&s)[0].1 <= 4);
    }
}

#[test]
fn situation_from_one_sample_is_the_most_likely_state() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..50 {
        let model = common::random_model(&mut rng, 6, 2);
        let g = Generator::new(&model, DurationSettings::default()).unwrap();
        let x = [
            rand::Rng::random::<f64>(&mut rng) - 0.5,
            rand::Rng::random::<f64>(&mut rng) - 0.5,
        ];
        let mut logs = vec![0.0; 6];
        g.emissions().log_likelihoods(&x, &mut logs);
        let best = (0..6)
            .max_by(|&a, &b| {
                (model.priors[a].ln() + logs[a]).total_cmp(&(model.priors[b].ln() + logs[b]))
            })
            .unwrap();
        assert_eq!(g.situation(&[x]).unwrap().most_likely_state, best);
    }
}

#[test]
fn situation_uses_the_motion_not_just_the_nearest_gaussian() {
    // Two states share a position but are told apart by what came before:
    // 0 → 1 → 2 along x; state 3 sits at the same place as state 1 but follows 4.
    let mut model = common::chain_model(3, false);
    let n = 5;
    model.priors = vec![0.2; n];
    model.initial = vec![0.5, 0.0, 0.0, 0.0, 0.5];
    model
        .means
        .push(nalgebra::DVector::from_vec(vec![1.0, 0.0])); // state 3, like state 1
    model
        .means
        .push(nalgebra::DVector::from_vec(vec![1.0, 3.0])); // state 4
    model.covariances.push(model.covariances[0].clone());
    model.covariances.push(model.covariances[0].clone());
    let mut a = nalgebra::DMatrix::zeros(n, n);
    a[(0, 1)] = 1.0;
    a[(1, 2)] = 1.0;
    a[(4, 3)] = 1.0;
    a[(3, 2)] = 1.0;
    model.transitions = a;
    model.duration_counts = vec![5; n];
    model.duration_means = vec![6.0; n];
    model.duration_variances = vec![2.0; n];
    model.end_probabilities = vec![0.0, 0.0, 1.0, 0.0, 0.0];
    model.validate().unwrap();
    let g = Generator::new(&model, DurationSettings::default()).unwrap();
    let mut window: Vec<[f64; 2]> = (0..6).map(|_| [1.0, 3.0]).collect();
    window.extend((0..3).map(|_| [1.0, 0.0]));
    let s = g.situation(&window).unwrap();
    assert_eq!(s.most_likely_state, 3, "{:?}", s.state_probabilities);
    let mut window: Vec<[f64; 2]> = (0..6).map(|_| [0.0, 0.0]).collect();
    window.extend((0..3).map(|_| [1.0, 0.0]));
    assert_eq!(g.situation(&window).unwrap().most_likely_state, 1);
    // Generation continues from there, with the time already spent counted.
    let next = g.deterministic(&Start::Situation(s), 10, None).unwrap();
    assert_eq!(next[0], 3);
    assert!(next.contains(&2) && runs(&next)[0].1 <= 5);
}

#[test]
fn bad_inputs_are_errors() {
    let model = common::chain_model(3, false);
    let g = Generator::new(&model, DurationSettings::default()).unwrap();
    assert_eq!(
        g.situation::<[f64; 2]>(&[]).unwrap_err(),
        GenerateError::NoObservations
    );
    assert!(matches!(
        g.situation(&[[0.0]]),
        Err(GenerateError::BadObservation { index: 0, .. })
    ));
    assert!(matches!(
        g.situation(&[[0.0, 0.0], [f64::NAN, 0.0]]),
        Err(GenerateError::BadObservation { index: 1, .. })
    ));
    assert!(g
        .deterministic(&Start::Distribution(vec![0.5, 0.5]), 5, None)
        .is_err());
    assert!(g
        .deterministic(&Start::Distribution(vec![0.5, 0.6, -0.1]), 5, None)
        .is_err());
    assert!(g.deterministic(&Start::State(3), 5, None).is_err());
    for bad in [
        DurationSettings {
            min_variance: 0.0,
            max_duration: 10,
        },
        DurationSettings {
            min_variance: f64::NAN,
            max_duration: 10,
        },
        DurationSettings {
            min_variance: 1.0,
            max_duration: 0,
        },
    ] {
        assert!(matches!(
            Generator::new(&model, bad),
            Err(GenerateError::BadSetting { .. })
        ));
    }
}

proptest! {
    /// Every generated sequence is a path of the model: it starts where allowed,
    /// moves only along non-zero transitions, and never leaves a terminal state.
    #[test]
    fn sequences_are_paths_of_the_model(seed in 0u64..5000, k in 1usize..8, det in any::<bool>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let model = common::random_model(&mut rng, k, 2);
        let g = Generator::new(&model, DurationSettings::default()).unwrap();
        let s = if det {
            g.deterministic(&Start::Initial, 120, None).unwrap()
        } else {
            g.stochastic(&Start::Initial, 120, None, &mut rng).unwrap()
        };
        prop_assert_eq!(s.len(), 120);
        if !det {
            prop_assert!(model.initial[s[0]] > 0.0);
            for w in s.windows(2) {
                if w[0] != w[1] {
                    prop_assert!(model.transitions[(w[0], w[1])] > 0.0);
                    prop_assert!(!model.is_terminal(w[0]));
                }
            }
        }
    }
}

/// A model whose end states are equally likely (the reach-and-turn skill of
/// `tests/world/reachturn.py`, seed 1, four goals, three demonstrations each,
/// `hsmm learn --lambda 0.3 --gamma 1e-4`: 13 states). Once the mass has
/// settled their probabilities are equal up to rounding, and the deterministic
/// sequence used to swap between two of them 20 times as rounding decided
/// (issue 12): a near-tie keeps the current choice.
#[test]
fn deterministic_generation_does_not_flicker_on_near_ties() {
    let model = hsmm::Model::from_json(include_str!("data/reachturn_equal_goals.json")).unwrap();
    let g = Generator::new(&model, DurationSettings::default()).unwrap();
    let states = g.deterministic(&Start::Initial, 3000, None).unwrap();
    let r = runs(&states);
    // Every state is entered once: no state comes back after another.
    let mut seen = std::collections::BTreeSet::new();
    for (s, _) in &r {
        assert!(seen.insert(*s), "state {s} entered twice: {r:?}");
    }
}

/// The situation estimated one sample at a time, suspended between samples
/// (`situation_start` / `situation_push` / `situation_finish`, what the remote
/// spreads over its control ticks), is the window's at once, bit for bit; an
/// estimate is refused by a generator of another size.
#[test]
fn a_situation_estimated_sample_by_sample_is_the_same() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..20 {
        let model = common::random_model(&mut rng, 6, 2);
        let g = Generator::new(&model, DurationSettings::default()).unwrap();
        let window: Vec<[f64; 2]> = (0..12)
            .map(|_| {
                [
                    rand::Rng::random::<f64>(&mut rng) - 0.5,
                    rand::Rng::random::<f64>(&mut rng) - 0.5,
                ]
            })
            .collect();
        for weight in [1.0, 0.3] {
            let whole = g.situation_tempered(&window, weight).unwrap();
            let mut estimate = g.situation_start(weight).unwrap();
            for x in &window {
                let copy = estimate.clone();
                g.situation_push(&mut estimate, x).unwrap();
                assert_eq!(estimate.samples(), copy.samples() + 1);
            }
            let parts = g.situation_finish(&estimate).unwrap();
            assert_eq!(parts.table, whole.table);
            assert_eq!(parts.done, whole.done);
            assert_eq!(parts.state_probabilities, whole.state_probabilities);
            assert_eq!(parts.most_likely_state, whole.most_likely_state);
            assert_eq!(parts.restarted_at, whole.restarted_at);
        }
    }
    let g = Generator::new(
        &common::random_model(&mut rng, 6, 2),
        DurationSettings::default(),
    )
    .unwrap();
    let other = Generator::new(
        &common::random_model(&mut rng, 4, 2),
        DurationSettings::default(),
    )
    .unwrap();
    let mut estimate = g.situation_start(1.0).unwrap();
    assert!(other.situation_push(&mut estimate, &[0.0, 0.0]).is_err());
    assert!(matches!(
        g.situation_finish(&g.situation_start(1.0).unwrap()),
        Err(GenerateError::NoObservations)
    ));
    assert!(g.situation_start(0.0).is_err());
}
