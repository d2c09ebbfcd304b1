//! The session on virtual time: resampling, demonstrations, the publish policy,
//! heartbeat and teleoperation timing, bad input, resuming. No sleeps, no DDS.

mod common;

use common::*;
use hsmm::{Model, OnlineLearner};
use msgs::Time;
use operator_node::{DropReason, Output, Source, Start, TrajectoryError, TrajectoryOutcome};
use proptest::prelude::*;

/// Every publication is of a revision saved just before (durable before seen),
/// and nothing is saved twice.
fn assert_saved_before_published(d: &Driver) {
    let mut saved = None;
    for (_, out) in &d.outputs {
        match out {
            Output::SaveModel(m) => {
                assert_ne!(
                    saved,
                    Some(m.revision),
                    "revision {} saved twice",
                    m.revision
                );
                saved = Some(m.revision);
            }
            Output::PublishModel(m) => assert_eq!(
                saved,
                Some(m.revision),
                "revision {} published before it was saved",
                m.revision
            ),
            _ => {}
        }
    }
}

/// The model after one recorded pass of the motion at these sensor times.
fn learn_stream(times: &[i64]) -> (Model, u64) {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    record(&mut d, times, 10 * SEC);
    let samples = d.session.stats().last_demonstration.unwrap().samples;
    (d.session.model().unwrap(), samples)
}

#[test]
fn durations_do_not_depend_on_the_input_rate() {
    let (reference, n) = learn_stream(&stamps(MOTION_SECONDS, 0.001, 0.0, 0));
    assert_eq!(n, 751);
    // (what, input period, stamps)
    let streams = [
        ("20 Hz", 0.05, stamps(MOTION_SECONDS, 0.05, 0.0, 0)),
        ("100 Hz", 0.01, stamps(MOTION_SECONDS, 0.01, 0.0, 0)),
        (
            "jittery 100 Hz (±45 %)",
            0.01,
            stamps(MOTION_SECONDS, 0.01, 0.45, 1),
        ),
        (
            "jittery 1 kHz (±49 %)",
            0.001,
            stamps(MOTION_SECONDS, 0.001, 0.49, 2),
        ),
        (
            "jittery 20 Hz (±30 %)",
            0.05,
            stamps(MOTION_SECONDS, 0.05, 0.3, 3),
        ),
    ];
    let grid = settings(|_| {}).dt;
    for (what, period, times) in streams {
        // A state boundary is where the speed over the rest window crosses a
        // threshold; between two input samples the grid is interpolated, so the
        // crossing is known to half an input period: one grid step at 100 Hz and
        // faster, three at 20 Hz (measured: 2 at 20 Hz, 3 with ±30 % jitter).
        let bound = 1.0 + (0.5 * period / grid).floor();
        let (m, samples) = learn_stream(&times);
        assert_eq!(samples, n, "{what}: samples");
        assert_eq!(m.state_count(), reference.state_count(), "{what}: states");
        for i in 0..m.state_count() {
            let (a, b) = (m.duration_means[i], reference.duration_means[i]);
            assert!(
                (a - b).abs() <= bound,
                "{what}: state {i} lasts {a} steps, at 1 kHz {b} (bound {bound})"
            );
            assert_eq!(m.duration_counts[i], reference.duration_counts[i], "{what}");
        }
    }
}

/// An independent implementation of the resampling rule of `resample.rs`.
fn reference_resample(times: &[i64], values: &[Vec<f64>], dt: i64) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    let mut g = times[0];
    while g <= *times.last().unwrap() {
        let b = times.partition_point(|&t| t < g);
        if times[b] == g {
            out.push(values[b].clone());
        } else {
            let a = b - 1;
            let w = (g - times[a]) as f64 / (times[b] - times[a]) as f64;
            out.push(
                values[a]
                    .iter()
                    .zip(&values[b])
                    .map(|(x, y)| (1.0 - w) * x + w * y)
                    .collect(),
            );
        }
        g += dt;
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// What the session learns equals the learner fed with the reference
    /// resampling of the same stamps: nothing else reaches the learner.
    #[test]
    fn learns_exactly_the_resampled_samples(gaps in prop::collection::vec(1_000_000i64..60_000_000, 20..200)) {
        let mut times = vec![0i64];
        for g in &gaps {
            times.push(times.last().unwrap() + g);
        }
        let (model, _) = learn_stream(&times);
        let values: Vec<Vec<f64>> = times.iter().map(|&t| motion(t as f64 * 1e-9)).collect();
        let s = settings(|_| {});
        let mut l = OnlineLearner::new(s.learner, joints(), s.dt).unwrap();
        l.set_model_id("test");
        l.begin_demonstration();
        for q in reference_resample(&times, &values, s.dt_ns) {
            l.observe(&q).unwrap();
        }
        l.end_demonstration();
        let reference = l.model().unwrap();
        prop_assert!(model == reference, "models differ");
    }
}

#[test]
fn publishes_rate_limited_while_recording_always_at_the_end_never_idle() {
    for (rate, during) in [(2.0, 10), (10.0, 50), (0.0, 0)] {
        let mut d = Driver::new(settings(|c| {
            c.segmentation_enabled = false;
            c.model_publish_rate = rate;
        }));
        let feed = |d: &mut Driver, from: u64, seconds: u64, rest: bool| {
            for k in 0..seconds * 100 {
                let t = from + k * SEC / 100;
                let q = if rest {
                    motion(0.0)
                } else {
                    motion((k as f64 / 100.0) % 7.5)
                };
                d.joint_state(t, &joint_state(t as i64, &q));
            }
        };
        // Idle: joint states flow, nothing is published.
        feed(&mut d, 10 * SEC, 10, true);
        assert_eq!(d.count(is_publish), 0);
        // 5 s of demonstration at 100 Hz.
        d.recording(20 * SEC, true);
        feed(&mut d, 20 * SEC + SEC / 1000, 5, false);
        assert_eq!(
            d.count(is_publish),
            during,
            "rate {rate} Hz, while recording"
        );
        let end = d.now + SEC / 1000;
        d.recording(end, false);
        assert_eq!(
            d.count(is_publish),
            during + 1,
            "rate {rate} Hz, at the end"
        );
        assert_saved_before_published(&d);
        // Idle again, then silence even with the timer running.
        feed(&mut d, 26 * SEC, 10, true);
        d.advance_to(60 * SEC);
        assert_eq!(d.count(is_publish), during + 1, "rate {rate} Hz, idle");
        // Growing revisions; while recording at least 1/rate apart (the one at the
        // end comes at once).
        let p = d.publications();
        for w in p.windows(2) {
            assert!(w[1].1.revision > w[0].1.revision);
        }
        for w in p[..p.len() - 1].windows(2) {
            assert!(w[1].0 - w[0].0 >= (SEC as f64 / rate) as u64);
        }
        // The last one is the final model.
        assert_eq!(p.last().unwrap().1, d.session.model().unwrap());
    }
}

#[test]
fn segments_by_motion_until_the_gate_is_used() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = true));
    assert!(d.session.auto_segmentation());
    // Rest 2 s, reach from A to B (2 s), rest 2 s: one demonstration.
    let reach = |t: f64| motion((t - 1.0).clamp(0.0, 3.0));
    let mut t = 10 * SEC;
    for k in 0..=600 {
        let q = reach(k as f64 / 100.0);
        d.joint_state(t, &joint_state(T0 + k * 10_000_000, &q));
        t += SEC / 100;
    }
    let s = d.session.stats();
    assert_eq!(s.demonstrations, 1);
    let demo = s.last_demonstration.unwrap();
    assert_eq!(demo.source, Source::Motion);
    // The 2 s reach less its slow ends (below 0.1 rad/s), plus the pre-roll (0.3 s)
    // and the rest at the end (0.5 s): about 2.57 s.
    assert!((240..=270).contains(&demo.samples), "{demo:?}");
    assert_saved_before_published(&d);
    assert!(d.count(is_publish) >= 2);
    assert!(!d.session.in_demonstration());

    // The gate switches motion segmentation off: the next reach is not learned.
    d.recording(t, false);
    assert!(!d.session.auto_segmentation());
    let revision = d.session.revision();
    for k in 0..=600 {
        let q = reach(k as f64 / 100.0);
        d.joint_state(t, &joint_state(T0 + (601 + k) * 10_000_000, &q));
        t += SEC / 100;
    }
    assert_eq!(d.session.revision(), revision);
    assert_eq!(d.session.stats().demonstrations, 1);
}

#[test]
fn bad_joint_states_are_counted_and_never_learned() {
    let times = stamps(MOTION_SECONDS, 0.01, 0.0, 0);
    let (clean, _) = learn_stream(&times);
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    d.recording(10 * SEC, true);
    let mut expected = [0u64; DropReason::ALL.len()];
    for (k, &t) in times.iter().enumerate() {
        let now = 10 * SEC + 1_000_000 + t as u64;
        let good = joint_state(T0 + t, &motion(t as f64 * 1e-9));
        d.joint_state(now, &good);
        // After each good one, a bad one of each kind in turn.
        let mut bad = good.clone();
        let reason = DropReason::ALL[k % DropReason::ALL.len()];
        match reason {
            DropReason::MissingJoint => {
                let i = bad.name.iter().position(|n| n == "left_e1").unwrap();
                bad.name.remove(i);
                bad.position.remove(i);
                bad.velocity.remove(i);
            }
            DropReason::DuplicateJoint => {
                bad.name[0] = "left_w2".into();
            }
            DropReason::LengthMismatch => {
                bad.position.pop();
            }
            DropReason::NotFinite => {
                let i = bad.name.iter().position(|n| n == "left_s1").unwrap();
                bad.position[i] = if k % 2 == 0 { f64::NAN } else { f64::INFINITY };
            }
            DropReason::StaleStamp => {
                bad.header.stamp = Time::from_nanos(T0 + t - 1);
                for p in bad.position.iter_mut() {
                    *p += 0.5;
                }
            }
            DropReason::BadStamp => {}
        }
        // Bad ones carry a later stamp (except the stale one) so they would change
        // the model if they got through.
        if reason != DropReason::StaleStamp {
            bad.header.stamp = Time::from_nanos(T0 + t + 1);
        }
        if reason == DropReason::BadStamp {
            bad.header.stamp.nanosec = 1_000_000_000 + (k as u32 % 7);
        }
        d.joint_state(now + 1, &bad);
        expected[reason.index()] += 1;
    }
    let end = d.now + 1;
    d.recording(end, false);
    let s = d.session.stats();
    assert_eq!(s.dropped, expected);
    assert_eq!(s.joint_states, times.len() as u64);
    assert_same_model(&d.session.model().unwrap(), &clean, "with bad input");
    // A joint state of other joints only, and NaN in a joint that is not the
    // operator's, are fine and harmless respectively.
    let mut other = joint_state(T0 + 100 * SEC as i64, &motion(0.0));
    other.position[0] = f64::NAN;
    d.joint_state(d.now + 1, &other);
    assert_eq!(d.session.stats().joint_states, times.len() as u64 + 1);
}

#[test]
fn a_trajectory_is_one_demonstration_however_often_it_is_repeated() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    let stamp = Time {
        sec: 1_765_000_000,
        nanosec: 5,
    };
    let msg = trajectory(0.05, stamp);
    let mut outcomes = Vec::new();
    for k in 0..3 {
        d.advance_to(10 * SEC + k * SEC / 10);
        outcomes.push(d.session.handle_trajectory(d.now, &msg));
        d.drain();
    }
    assert_eq!(outcomes[0], Ok(TrajectoryOutcome::Learned { samples: 751 }));
    assert_eq!(
        outcomes[1..],
        [Ok(TrajectoryOutcome::Repeat), Ok(TrajectoryOutcome::Repeat)]
    );
    let s = d.session.stats();
    assert_eq!(
        (s.trajectories, s.trajectory_repeats, s.demonstrations),
        (1, 2, 1)
    );
    assert_eq!((d.count(is_publish), d.count(is_save)), (1, 1));

    // It is the same model as the motion streamed at the same points.
    let times: Vec<i64> = (0..=150).map(|k| k * 50_000_000).collect();
    let (streamed, _) = learn_stream(&times);
    let mut from_traj = d.session.model().unwrap();
    from_traj.model_id = streamed.model_id.clone();
    assert_same_model(&from_traj, &streamed, "trajectory vs stream");

    // Another stamp is another demonstration.
    let mut again = msg.clone();
    again.header.stamp.sec += 1;
    let now = d.now + SEC;
    d.advance_to(now);
    assert!(matches!(
        d.session.handle_trajectory(now, &again),
        Ok(TrajectoryOutcome::Learned { .. })
    ));
    // The same message after the repeat window is too.
    let now = d.now + 20 * SEC;
    d.advance_to(now);
    assert!(matches!(
        d.session.handle_trajectory(now, &msg),
        Ok(TrajectoryOutcome::Learned { .. })
    ));
    assert_eq!(d.session.stats().demonstrations, 3);
}

#[test]
fn malformed_or_busy_trajectories_are_rejected_whole() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    let good = trajectory(0.1, Time::ZERO);
    let mut bad = good.clone();
    bad.points[40].positions[3] = f64::NAN;
    let e = d.session.handle_trajectory(d.now, &bad).unwrap_err();
    assert_eq!(e.kind(), "not_finite");
    let mut bad = good.clone();
    bad.joint_names[6] = "right_w2".into();
    assert_eq!(
        d.session.handle_trajectory(d.now, &bad).unwrap_err(),
        TrajectoryError::UnknownJoint("right_w2".into())
    );
    let mut bad = good.clone();
    bad.points[10].time_from_start = bad.points[9].time_from_start;
    assert_eq!(
        d.session.handle_trajectory(d.now, &bad).unwrap_err().kind(),
        "time_not_increasing"
    );
    let mut bad = good.clone();
    bad.points[10].positions.pop();
    assert_eq!(
        d.session.handle_trajectory(d.now, &bad).unwrap_err().kind(),
        "point_length"
    );
    d.drain();
    assert_eq!(d.session.revision(), 0);
    assert!(d.session.model().is_none());
    // While a recording runs, a trajectory must wait.
    d.recording(d.now + 1, true);
    assert_eq!(
        d.session.handle_trajectory(d.now, &good),
        Err(TrajectoryError::Busy)
    );
    d.recording(d.now + 1, false);
    assert!(d.session.handle_trajectory(d.now, &good).is_ok());
    d.drain();
    assert_eq!(d.session.stats().trajectories_rejected, 5);
    assert_eq!(d.count(is_publish), 1);
}

#[test]
fn heartbeats_keep_their_period_and_skip_rather_than_bunch() {
    let mut d = Driver::new(settings(|c| {
        c.heartbeat_rate = 20.0;
        // Beat without input (the input gate has its own test, tests/hostile.rs).
        c.heartbeat_input_timeout = 0.0;
    }));
    let start = d.now;
    d.advance_to(start + 10 * SEC);
    // Beats at start, +50 ms, …, +10 s.
    assert_eq!(d.count(is_heartbeat), 201);
    // The caller was stuck for a second: one beat now, the next a period later.
    let late = d.now + SEC;
    let mut beats = 0;
    while let Some(o) = d.session.poll_output(late) {
        beats += usize::from(o == Output::Heartbeat);
    }
    assert_eq!(beats, 1);
    assert_eq!(d.session.poll_timeout(), Some(late + SEC / 20));
    let quiet = settings(|c| c.heartbeat_rate = 0.0);
    let mut d = Driver::new(quiet);
    d.advance_to(100 * SEC);
    assert!(d.outputs.is_empty());
    assert_eq!(d.session.poll_timeout(), None);
}

#[test]
fn teleop_commands_forward_each_joint_state_at_most_at_the_control_rate() {
    for (input_hz, expected) in [(1000u64, 100usize), (20, 20), (100, 100)] {
        let mut d = Driver::new(settings(|c| {
            c.teleop_rate = 100.0;
            c.heartbeat_rate = 0.0;
        }));
        let start = d.now;
        let mut last = Vec::new();
        for k in 0..input_hz {
            let t = start + k * SEC / input_hz;
            last = motion(1.0 + k as f64 / input_hz as f64);
            d.joint_state(t, &joint_state(T0 + (t - start) as i64, &last));
        }
        d.advance_to(start + 2 * SEC);
        let n = d.count(is_teleop);
        assert!(
            n.abs_diff(expected) <= 1,
            "{input_hz} Hz input: {n} commands"
        );
        let Some((_, Output::TeleopCommand(cmd))) =
            d.outputs.iter().rev().find(|(_, o)| is_teleop(o))
        else {
            panic!("no command")
        };
        assert_eq!(cmd.positions, last);
        assert_eq!(cmd.velocities, vec![0.0; 7]);
    }
}

#[test]
fn resuming_continues_exactly_and_keeps_the_id() {
    let s = settings(|c| c.segmentation_enabled = false);
    let first = stamps(MOTION_SECONDS, 0.01, 0.0, 0);
    let second: Vec<i64> = first.iter().map(|t| t + 20 * SEC as i64).collect();
    // One session, two demonstrations.
    let mut one = Driver::new(s.clone());
    record(&mut one, &first, 10 * SEC);
    record(&mut one, &second, 10 * SEC);
    // The same with a restart in between: shutdown saves, the next session resumes.
    let mut a = Driver::new(s.clone());
    record(&mut a, &first, 10 * SEC);
    a.session.handle_shutdown(a.now);
    a.drain();
    let saved = a.saves().last().unwrap().clone();
    assert_eq!(saved, a.session.model().unwrap());
    let mut b = Driver::start(s, Start::Resume(Box::new(saved.clone())));
    // The loaded model is published once at start, not saved again.
    assert_eq!(b.publications().len(), 1);
    assert_eq!(b.publications()[0].1, saved);
    assert_eq!(b.count(is_save), 0);
    record(&mut b, &second, 10 * SEC);
    let resumed = b.session.model().unwrap();
    assert!(resumed.revision > saved.revision);
    assert_eq!(resumed.model_id, "test");
    assert_same_model(&resumed, &one.session.model().unwrap(), "resumed");
}

#[test]
fn shutdown_in_the_middle_ends_the_demonstration_and_saves() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    d.recording(10 * SEC, true);
    for k in 0..300i64 {
        let t = 10 * SEC + k as u64 * SEC / 100;
        d.joint_state(
            t,
            &joint_state(T0 + k * 10_000_000, &motion(k as f64 / 100.0)),
        );
    }
    let publications = d.count(is_publish);
    assert!(d.session.in_demonstration());
    let before = d.session.revision();
    d.session.handle_shutdown(d.now);
    let mut out = Vec::new();
    while let Some(o) = d.session.poll_output(d.now) {
        out.push(o);
    }
    assert_eq!(out.len(), 2, "{out:?}");
    let (Output::SaveModel(saved), Output::PublishModel(published)) = (&out[0], &out[1]) else {
        panic!("expected save then publish, got {out:?}");
    };
    assert_eq!(saved, published);
    assert!(saved.revision > before);
    // The last run was closed: every state's runs are counted.
    assert!(saved.duration_counts.iter().all(|&m| m >= 1));
    // Then nothing, not even heartbeats, and inputs are ignored.
    d.session.handle_joint_state(
        d.now + SEC,
        &joint_state(T0 + 100 * SEC as i64, &motion(0.0)),
    );
    assert_eq!(d.session.poll_output(d.now + 100 * SEC), None);
    assert_eq!(d.session.poll_timeout(), None);
    assert_eq!(d.count(is_publish), publications);
}

#[test]
fn unstamped_joint_states_use_the_receive_time() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    d.recording(10 * SEC, true);
    // 20 Hz, stamps zero: the receive times are the sample times.
    for k in 0..=40u64 {
        let t = 10 * SEC + k * SEC / 20;
        d.joint_state(t, &joint_state(0, &motion(k as f64 / 20.0)));
        // A duplicate delivered at the same instant is stale.
        d.session
            .handle_joint_state(t, &joint_state(0, &motion(9.0)));
    }
    d.recording(d.now + 1, false);
    let s = d.session.stats();
    assert_eq!(s.last_demonstration.unwrap().samples, 201);
    assert_eq!(s.dropped(DropReason::StaleStamp), 41);
}

/// `/operator/goal` (issue 12): only an end state of the model now is taken;
/// the intent names the revision published last, so the remote can check it
/// against the model it holds; −1 clears it.
#[test]
fn the_declared_goal_becomes_the_heartbeats_intent() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    assert!(d.session.handle_goal(0).is_err(), "no model yet");
    assert_eq!(d.session.intent(), None);
    record(&mut d, &stamps(MOTION_SECONDS, 0.01, 0.0, 0), 10 * SEC);
    d.advance_to(d.now + 2 * SEC);
    let model = d.session.model().unwrap();
    let ends = model.end_states();
    let end = ends[0];
    let not_end = (0..model.state_count())
        .find(|s| !ends.contains(s))
        .unwrap();
    let e = d.session.handle_goal(not_end as i32).unwrap_err();
    assert!(e.contains("not an end state"), "{e}");
    assert!(d.session.handle_goal(-7).is_err());
    assert_eq!(d.session.intent(), None, "a refused goal changes nothing");
    assert_eq!(d.session.handle_goal(end as i32), Ok(Some(end)));
    let published = d.publications().last().unwrap().1.revision;
    let intent = d.session.intent().unwrap();
    assert_eq!(intent.state as usize, end);
    assert_eq!(intent.revision, published);
    assert_eq!(intent.probability, 1.0);
    assert_eq!(d.session.handle_goal(-1), Ok(None));
    assert_eq!(d.session.intent(), None);
}

/// `/operator/goal_name` (issue 12): a new name names the end state of the next
/// demonstration and declares it; the name is in the published and saved
/// model, survives a restart, and declares the goal again by name.
#[test]
fn a_goal_name_names_the_next_demonstrations_end() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    assert_eq!(
        d.session.handle_goal_name("A"),
        Ok(operator_node::GoalNamed::Pending)
    );
    assert!(d.session.handle_goal_name("no;way").is_err());
    record(&mut d, &stamps(MOTION_SECONDS, 0.01, 0.0, 0), 10 * SEC);
    d.advance_to(d.now + 2 * SEC);
    let published = d.publications().last().unwrap().1.clone();
    let saved = d.saves().last().unwrap().clone();
    let end = published.goal_states_named("A");
    assert_eq!(end.len(), 1, "{:?}", published.goal_names);
    assert!(published.end_states().contains(&end[0]));
    assert_eq!(saved.goal_names, published.goal_names);
    assert_eq!(d.session.intent().map(|i| i.state as usize), Some(end[0]));
    // After a restart from the file the name is known: it declares the goal.
    let mut again = Driver::start(
        settings(|c| c.segmentation_enabled = false),
        Start::Resume(Box::new(saved)),
    );
    assert_eq!(again.session.intent(), None);
    assert_eq!(
        again.session.handle_goal_name("A"),
        Ok(operator_node::GoalNamed::Declared(end[0]))
    );
    again.advance_to(again.now + SEC);
    assert_eq!(
        again.session.intent().map(|i| i.state as usize),
        Some(end[0])
    );
    assert_eq!(
        again.session.handle_goal_name(""),
        Ok(operator_node::GoalNamed::Cleared)
    );
    assert_eq!(again.session.intent(), None);
}

/// A trajectory at 100 Hz: rest at `from` 0.5 s, a minimum-jerk reach to `to` in
/// 1.5 s, rest there `rest` seconds.
fn reach_trajectory(from: &[f64], to: &[f64], rest: f64, sec: i32) -> msgs::JointTrajectory {
    let n_move = 150;
    let n_rest = (rest * 100.0) as usize;
    let mut points: Vec<Vec<f64>> = vec![from.to_vec(); 50];
    for k in 1..=n_move {
        let x = k as f64 / n_move as f64;
        let s = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
        points.push(from.iter().zip(to).map(|(f, t)| f + s * (t - f)).collect());
    }
    points.extend(std::iter::repeat_n(to.to_vec(), n_rest));
    msgs::JointTrajectory {
        header: msgs::Header {
            stamp: Time { sec, nanosec: 0 },
            frame_id: String::new(),
        },
        joint_names: joints(),
        points: points
            .into_iter()
            .enumerate()
            .map(|(i, positions)| msgs::JointTrajectoryPoint {
                positions,
                time_from_start: msgs::Duration::from_nanos(i as i64 * 10_000_000),
                ..Default::default()
            })
            .collect(),
    }
}

/// Online merging (`rest.merge`, on by default) moves states to new indices:
/// the declared goal and its name follow the state they went into, and the
/// heartbeat carries no intent while the published model still has the old
/// indices.
#[test]
fn a_named_goal_follows_a_merge() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    let a = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0];
    let at = |dx: f64| -> Vec<f64> {
        let mut e = a.to_vec();
        e[0] += 0.5 + dx;
        e
    };
    // Two rests 0.2 rad apart (> rest.lambda 0.14): two end states; the second named B.
    for (n, (dx, rest)) in [(0.0, 1.0), (0.2, 1.0)].into_iter().enumerate() {
        if n == 1 {
            d.session.handle_goal_name("B").unwrap();
        }
        let now = d.now + SEC;
        d.advance_to(now);
        let msg = reach_trajectory(&a, &at(dx), rest, 1_765_000_000 + n as i32);
        d.session.handle_trajectory(d.now, &msg).unwrap();
        d.drain();
    }
    let before = d.session.model().unwrap();
    let b = before.goal_states_named("B");
    assert_eq!(b.len(), 1, "{:?}", before.goal_names);
    assert_eq!(before.end_states().len(), 2, "{:?}", before.end_states());
    assert_eq!(d.session.intent().map(|i| i.state as usize), Some(b[0]));
    // A long rest between them, nearer B's: it joins B's rest state and pulls its
    // mean within rest.lambda of the first; the two merge into the lower index.
    let now = d.now + SEC;
    d.advance_to(now);
    let msg = reach_trajectory(&a, &at(0.12), 4.0, 1_765_000_010);
    d.session.handle_trajectory(d.now, &msg).unwrap();
    assert_eq!(d.session.intent(), None, "published indices are stale");
    d.drain();
    let after = d.publications().last().unwrap().1.clone();
    let ends = after.end_states();
    assert_eq!(ends.len(), 1, "{ends:?}");
    assert_eq!(after.goal_states_named("B"), ends, "{:?}", after.goal_names);
    let intent = d.session.intent().unwrap();
    assert_eq!(intent.state as usize, ends[0]);
    assert_eq!(intent.revision, after.revision);
    let stats = after.statistics.as_ref().unwrap();
    assert_eq!(stats.end_counts[ends[0]], 3);
    // Without merging the three rests stay two end states.
    let mut plain = Driver::new(settings(|c| {
        c.segmentation_enabled = false;
        c.rest_merge = false;
    }));
    for (n, (dx, rest)) in [(0.0, 1.0), (0.2, 1.0), (0.12, 4.0)]
        .into_iter()
        .enumerate()
    {
        let now = plain.now + SEC;
        plain.advance_to(now);
        let msg = reach_trajectory(&a, &at(dx), rest, 1_765_000_000 + n as i32);
        plain.session.handle_trajectory(plain.now, &msg).unwrap();
        plain.drain();
    }
    assert_eq!(plain.session.model().unwrap().end_states().len(), 2);
}

/// Disk full for three minutes (issue 20): a save fails every 5 s; the
/// heartbeat goes on, and the warning comes once a minute, naming the error and
/// how many failures it sums up.
#[test]
fn a_full_disk_is_said_once_a_minute_and_the_heartbeat_goes_on() {
    let mut d = Driver::new(settings(|_| {}));
    let start = d.now;
    let mut warnings = Vec::new();
    let q = motion(0.0);
    let mut t = start;
    while t < start + 180 * SEC {
        // Joint states at 100 Hz: the heartbeat's input.
        d.joint_state(t, &joint_state(t as i64, &q));
        if (t - start).is_multiple_of(5 * SEC) {
            if let Some(line) = d
                .session
                .handle_save_failed(d.now, "No space left on device (os error 28)")
            {
                warnings.push((d.now - start, line));
            }
        }
        t += 10_000_000;
    }
    d.advance_to(start + 180 * SEC);
    let at: Vec<u64> = warnings.iter().map(|(t, _)| t / SEC).collect();
    assert_eq!(at, [0, 60, 120], "{warnings:?}");
    assert!(warnings[0].1.contains("No space left on device"));
    assert!(
        warnings[1].1.contains("11 more failed saves"),
        "{}",
        warnings[1].1
    );
    assert_eq!(d.session.stats().failed_saves, 36);
    // The heartbeat went on (withheld only without input, and input came).
    // 20 Hz over 180 s.
    assert!(d.count(is_heartbeat) >= 3590, "{}", d.count(is_heartbeat));
}
