//! Properties on virtual time over random event sequences: heartbeats on and off,
//! stalls of the caller, model updates (valid, stale, invalid), bad inputs,
//! feedback loss, goals. Checked at every control tick:
//! - no motion command without fresh feedback;
//! - commands within the position (or velocity) limits, and no step beyond what
//!   the velocity (or acceleration) limit allows in one period (teleop: the
//!   protective stop's deceleration, issue 20; except the
//!   zero-velocity stop of velocity mode when feedback is lost, and the restart
//!   of the reference from the arm when the arm was not following it);
//! - autonomous only with a valid model;
//! - the switch out of teleop at the first tick after the timeout, and not before;
//! - back to teleop only after `resume_delay` of steady heartbeat.

mod common;

use baxter::{NEUTRAL, POSITION_LIMITS, VELOCITY_LIMITS};
use common::*;
use msgs::HsmmModel;
use proptest::prelude::*;
use remote_node::{CommandMode, Event, Mode, Nanos, RemoteParams, ResumePolicy};

#[derive(Debug, Clone, Copy)]
enum ModelEvent {
    Valid,
    Stale,
    NaN,
    WrongSize,
    NotSpd,
    Absurd,
    WrongJoints,
}

#[derive(Debug, Clone)]
struct Segment {
    /// Length, ms.
    length: u64,
    heartbeat: bool,
    feedback: bool,
    /// The operator's target: an offset from neutral (may be out of the limits),
    /// or a malformed command.
    teleop: Option<([f64; 7], bool)>,
    model: Option<ModelEvent>,
    goal: Option<i32>,
    /// The caller does not poll for this many ms at the start (a loaded machine).
    stall: u64,
    /// A malformed joint state arrives at the start.
    bad_state: bool,
}

fn segment() -> impl Strategy<Value = Segment> {
    let model = prop_oneof![
        6 => Just(None),
        3 => Just(Some(ModelEvent::Valid)),
        1 => Just(Some(ModelEvent::Stale)),
        1 => Just(Some(ModelEvent::NaN)),
        1 => Just(Some(ModelEvent::WrongSize)),
        1 => Just(Some(ModelEvent::NotSpd)),
        1 => Just(Some(ModelEvent::Absurd)),
        1 => Just(Some(ModelEvent::WrongJoints)),
    ];
    let target = proptest::array::uniform7(-3.0f64..3.0);
    (
        10u64..1500,
        proptest::bool::weighted(0.6),
        proptest::bool::weighted(0.85),
        proptest::option::weighted(0.7, (target, proptest::bool::weighted(0.1))),
        model,
        proptest::option::weighted(0.1, -2i32..5),
        prop_oneof![8 => Just(0u64), 1 => 0u64..80],
        proptest::bool::weighted(0.1),
    )
        .prop_map(
            |(length, heartbeat, feedback, teleop, model, goal, stall, bad_state)| Segment {
                length,
                heartbeat,
                feedback,
                teleop,
                model,
                goal,
                stall,
                bad_state,
            },
        )
}

fn model_message(event: ModelEvent, revision: &mut u64) -> HsmmModel {
    match event {
        ModelEvent::Valid => {
            *revision += 1;
            HsmmModel::from(&small_model(*revision))
        }
        ModelEvent::Stale => HsmmModel::from(&small_model(revision.saturating_sub(1).max(1))),
        _ => {
            let mut m = HsmmModel::from(&small_model(*revision + 100));
            match event {
                ModelEvent::NaN => m.means[3] = f64::NAN,
                ModelEvent::WrongSize => {
                    m.means.pop();
                }
                ModelEvent::NotSpd => m.covariances[0] = -1.0,
                ModelEvent::Absurd => {
                    m.priors = vec![1e-6; 1_000_000];
                }
                ModelEvent::WrongJoints => m.dimension_names = right_names(),
                _ => unreachable!(),
            }
            m
        }
    }
}

#[derive(Debug, Clone)]
struct Params {
    mode: CommandMode,
    policy: ResumePolicy,
}

fn params_strategy() -> impl Strategy<Value = Params> {
    (
        prop_oneof![Just(CommandMode::Position), Just(CommandMode::Velocity)],
        prop_oneof![Just(ResumePolicy::Teleop), Just(ResumePolicy::Finish)],
    )
        .prop_map(|(mode, policy)| Params { mode, policy })
}

fn check(p: Params, segments: Vec<Segment>) -> Result<(), TestCaseError> {
    let params = RemoteParams {
        command_mode: p.mode,
        resume_policy: p.policy,
        ..RemoteParams::default()
    };
    let settings = params.validate().unwrap();
    let (timeout, period, max_age, resume_delay) = (
        settings.heartbeat_timeout,
        settings.period,
        settings.feedback_max_age,
        settings.resume_delay,
    );
    let accel = settings.limits.acceleration().to_vec();
    // Teleop's protective stop and its speed cap brake up to these (issue 20).
    let protective = settings.protective_stop.deceleration().to_vec();
    let t0: Nanos = 5_000 * MS;
    let mut c = controller(&params, t0);
    let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
    let mut revision = 0;
    let mut valid_model_sent = false;
    let mut last_state_at: Option<Nanos> = None;
    let mut last_state_q = arm.q;
    let mut last_hb: Option<Nanos> = None;
    let mut streak_start: Nanos = 0;
    let mut previous: Option<Vec<f64>> = None;
    let mut t = t0;
    for seg in &segments {
        let end = t + seg.length * MS;
        let stall_until = t + seg.stall * MS;
        if let Some(e) = seg.model {
            let msg = model_message(e, &mut revision);
            let accepted = c.handle_model(t, &msg).is_ok();
            valid_model_sent |= accepted;
            match e {
                ModelEvent::Valid => prop_assert!(accepted, "a valid model was refused"),
                // An older revision is refused; the same one again, or the first
                // model ever, is fine.
                ModelEvent::Stale => {}
                _ => prop_assert!(!accepted, "{e:?} was accepted"),
            }
        }
        if let Some(g) = seg.goal {
            let _ = c.handle_goal(t, g);
        }
        if seg.bad_state {
            let mut s = arm.state();
            s.position[2] = f64::NAN;
            prop_assert!(c.handle_joint_state(t, &s).is_err());
            s.position.pop();
            prop_assert!(c.handle_joint_state(t, &s).is_err());
        }
        while t < end {
            if seg.heartbeat && t.is_multiple_of(50 * MS) {
                if last_hb.is_none_or(|h| t - h > timeout) {
                    streak_start = t;
                }
                c.handle_heartbeat(t);
                last_hb = Some(t);
            }
            if let Some((offset, malformed)) = seg.teleop {
                if t.is_multiple_of(10 * MS) {
                    let q: Vec<f64> = (0..7).map(|i| NEUTRAL[i] + offset[i]).collect();
                    let mut msg = joint_state(&left_names(), &q, &[]);
                    if malformed {
                        msg.position[0] = f64::INFINITY;
                        prop_assert!(c.handle_teleop_command(t, &msg).is_err());
                    } else {
                        c.handle_teleop_command(t, &msg).unwrap();
                    }
                }
            }
            if t.is_multiple_of(10 * MS) {
                arm.step(0.01);
                if seg.feedback {
                    c.handle_joint_state(t, &arm.state()).unwrap();
                    last_state_at = Some(t);
                    last_state_q = arm.q;
                }
            }
            if t >= stall_until {
                let periods = c.periods_due(t);
                let due = periods > 0;
                let before = c.mode();
                let cmd = c.poll_command(t);
                c.plan_pending(t);
                while c.poll_status(t).is_some() {}
                let mut resynced = false;
                let mut events = Vec::new();
                while let Some(e) = c.poll_event() {
                    events.push(e.clone());
                    resynced |= matches!(e, Event::Resynced { .. });
                }
                let after = c.mode();
                if due {
                    let expired = last_hb.is_none_or(|h| t - h > timeout);
                    if before == Mode::Teleop && expired {
                        prop_assert!(
                            matches!(after, Mode::Autonomous | Mode::Hold),
                            "still {after:?} at the first tick after the timeout"
                        );
                        // With a model: autonomous (which may end in the same tick,
                        // when no plan can be made or there is nothing left to do).
                        let went_autonomous = events.iter().any(|e| {
                            matches!(
                                e,
                                Event::ModeChanged {
                                    from: Mode::Teleop,
                                    to: Mode::Autonomous,
                                    ..
                                }
                            )
                        });
                        prop_assert_eq!(went_autonomous, c.model().is_some(), "{:?}", events);
                        if after != Mode::Autonomous && c.model().is_some() {
                            prop_assert!(
                                events.iter().any(|e| matches!(e, Event::PlanFailed { .. }))
                                    || c.plan().is_some_and(|p| p.in_final_state()),
                                "{:?}",
                                events
                            );
                        }
                    }
                    if before == Mode::Teleop && !expired {
                        prop_assert_eq!(after, Mode::Teleop, "left teleop with the link alive");
                    }
                    if before != Mode::Teleop && after == Mode::Teleop && before != Mode::Waiting {
                        let span = last_hb.map_or(0, |h| h - streak_start);
                        prop_assert!(span >= resume_delay, "resumed too soon");
                    }
                    if after == Mode::Autonomous {
                        prop_assert!(valid_model_sent && c.model().is_some());
                    }
                    let fresh = last_state_at.is_some_and(|s| t - s <= max_age);
                    match &cmd {
                        None => {
                            prop_assert!(
                                p.mode == CommandMode::Position && !fresh,
                                "no command with fresh feedback"
                            );
                            previous = None;
                        }
                        Some(cmd) => {
                            let moving = p.mode == CommandMode::Position
                                || cmd.values.iter().any(|v| *v != 0.0);
                            prop_assert!(!moving || fresh, "motion without fresh feedback");
                            prop_assert_eq!(cmd.mode, p.mode);
                            prop_assert_eq!(&cmd.names, &right_names());
                            // A late tick integrates `periods` control periods.
                            let dt = (periods * period) as f64 * 1e-9;
                            for i in 0..7 {
                                let v = cmd.values[i];
                                prop_assert!(v.is_finite());
                                let bound = match p.mode {
                                    CommandMode::Position => {
                                        let l = POSITION_LIMITS[i];
                                        prop_assert!(
                                            v >= l.lower && v <= l.upper,
                                            "joint {i} at {v}"
                                        );
                                        VELOCITY_LIMITS[i] * dt
                                    }
                                    CommandMode::Velocity => {
                                        prop_assert!(v.abs() <= VELOCITY_LIMITS[i] + 1e-12);
                                        if before == Mode::Teleop || after == Mode::Teleop {
                                            protective[i] * dt
                                        } else {
                                            accel[i] * dt
                                        }
                                    }
                                };
                                // A stop for lost feedback (velocity mode) is exempt:
                                // losing feedback is itself the fault.
                                let stop = !fresh;
                                let restart = stop || previous.is_none() || resynced;
                                if let (false, Some(prev)) = (restart, &previous) {
                                    prop_assert!(
                                        (v - prev[i]).abs() <= bound * (1.0 + 1e-9) + 1e-12,
                                        "joint {i} stepped {} > {bound} at {} ms: {before:?} -> {after:?}, fresh {fresh}, resynced {resynced}, prev {prev:?} now {:?}, arm {:?}",
                                        (v - prev[i]).abs(), (t - t0) / MS, cmd.values, arm.q
                                    );
                                } else if p.mode == CommandMode::Position && !stop {
                                    // Restarted from the last joint state.
                                    let q = POSITION_LIMITS[i].clamp(last_state_q[i]);
                                    prop_assert!((v - q).abs() <= bound * (1.0 + 1e-9) + 1e-12);
                                }
                            }
                            previous = fresh.then(|| cmd.values.clone());
                            if p.mode == CommandMode::Velocity && !fresh {
                                previous = None;
                            }
                            arm.held = Some(cmd.clone());
                        }
                    }
                }
            }
            t += MS;
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn safe_on_any_event_sequence(p in params_strategy(), segments in proptest::collection::vec(segment(), 1..12)) {
        check(p, segments)?;
    }
}

/// The same inputs give the same commands, bit for bit (seeded generation).
#[test]
fn runs_are_deterministic() {
    let run = || {
        let mut c = controller(&RemoteParams::default(), 0);
        c.handle_model(0, &HsmmModel::from(&small_model(1)))
            .unwrap();
        let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
        let mut out = Vec::new();
        let mut trace = Trace::default();
        for step in 0..600u64 {
            let t = step * 10 * MS;
            if t < 2_000 * MS && step % 5 == 0 {
                c.handle_heartbeat(t);
            }
            let target: Vec<f64> = (0..7)
                .map(|i| NEUTRAL[i] + 0.1 * (t as f64 * 1e-9).min(1.5))
                .collect();
            c.handle_teleop_command(t, &joint_state(&left_names(), &target, &[]))
                .unwrap();
            arm.step(0.01);
            c.handle_joint_state(t, &arm.state()).unwrap();
            if let Some(cmd) = poll(&mut c, t, &mut trace) {
                out.extend(cmd.values.iter().map(|v| v.to_bits()));
                arm.held = Some(cmd);
            }
        }
        (
            out,
            trace.statuses.iter().map(|s| s.mode).collect::<Vec<_>>(),
        )
    };
    let (a, modes) = run();
    assert_eq!(a, run().0);
    assert!(modes.contains(&Mode::Autonomous), "{modes:?}");
}
