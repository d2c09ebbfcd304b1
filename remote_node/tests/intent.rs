//! The operator's intent on the heartbeat and the confidence gate, on virtual
//! time (issue 12): with the arm where the goals part, an inferred goal is not
//! certain, so the remote waits there; an intent of the paired operator for the
//! model in use names the goal and the remote finishes there; a foreign, stale
//! or malformed intent is never used.

mod common;

use baxter::NEUTRAL;
use common::*;
use msgs::{HeartbeatFrame, HsmmModel, Intent};
use proptest::prelude::*;
use remote_node::autonomy::GoalSource;
use remote_node::{Event, Mode, Nanos, RemoteController, RemoteParams, Status};

/// `small_model`'s state means (operator arm): 0 → 1 → {2, 3}.
fn mean(model: &hsmm::Model, state: usize) -> [f64; 7] {
    model.means[state].as_slice().try_into().unwrap()
}

struct Outcome {
    c: RemoteController,
    arm: [f64; 7],
    events: Vec<Event>,
    reason: String,
    /// Every command, to check the limits.
    commands: Vec<Vec<f64>>,
    statuses: Vec<Status>,
}

/// The operator moves to `stop` (teleop), heartbeats carrying `frame` until
/// `cut_ms`, then the link is lost; runs `ms` in all.
fn run(params: &RemoteParams, stop: [f64; 7], frame: &str, cut_ms: u64, ms: u64) -> Outcome {
    run_with(&small_model(1), params, stop, frame, cut_ms, ms, |_| {})
}

/// [`run`] with `model`, and `setup` called on the controller once the model
/// is in use.
fn run_with(
    model: &hsmm::Model,
    params: &RemoteParams,
    stop: [f64; 7],
    frame: &str,
    cut_ms: u64,
    ms: u64,
    setup: impl FnOnce(&mut RemoteController),
) -> Outcome {
    let t0: Nanos = 1_000 * MS;
    let mut c = controller(params, t0);
    c.handle_model(t0, &HsmmModel::from(model)).unwrap();
    setup(&mut c);
    let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
    let mut trace = Trace::default();
    let mut events = Vec::new();
    let mut t = t0;
    while t < t0 + ms * MS {
        let rel = (t - t0) / MS;
        if rel < cut_ms {
            if rel.is_multiple_of(50) {
                c.handle_heartbeat_from(t, frame).unwrap();
            }
            // A straight move to `stop` over the first second, then still.
            let s = (rel as f64 / 1000.0).min(1.0);
            let q: Vec<f64> = (0..7)
                .map(|i| NEUTRAL[i] + s * (stop[i] - NEUTRAL[i]))
                .collect();
            c.handle_teleop_command(t, &joint_state(&left_names(), &q, &[]))
                .unwrap();
        }
        arm.step(0.01);
        c.handle_joint_state(t, &arm.state()).unwrap();
        let cmd = c.poll_command(t);
        c.plan_pending(t);
        if let Some(cmd) = &cmd {
            trace.commands.push((t, cmd.clone()));
            arm.held = Some(cmd.clone());
        }
        while let Some(s) = c.poll_status(t) {
            trace.statuses.push(s);
        }
        while let Some(e) = c.poll_event() {
            events.push(e);
        }
        // The teleop goal belief, run at once (the node runs it on a thread).
        if let Some(job) = c.take_belief_job() {
            c.handle_belief(Some(job.run()));
        }
        t += 10 * MS;
    }
    Outcome {
        reason: trace.statuses.last().unwrap().reason.clone(),
        arm: arm.q,
        c,
        events,
        commands: trace
            .commands
            .iter()
            .map(|(_, c)| c.values.clone())
            .collect(),
        statuses: trace.statuses,
    }
}

fn dist(a: &[f64; 7], b: &[f64; 7]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn frame(intent: Option<Intent>, model_id: &str) -> String {
    HeartbeatFrame::format_with("0a1b2c3d4e5f6a7b", model_id, intent.as_ref())
}

fn intent(revision: u64, state: u32) -> Intent {
    Intent {
        revision,
        state,
        probability: 1.0,
    }
}

#[test]
fn at_the_branch_point_the_remote_waits_instead_of_guessing() {
    let model = small_model(1);
    let o = run(
        &RemoteParams::default(),
        mean(&model, 1),
        &frame(None, "small"),
        2_000,
        6_000,
    );
    assert_eq!(o.c.mode(), Mode::Hold);
    assert!(o.reason.starts_with("goal uncertain"), "{}", o.reason);
    assert!(o.c.plan().is_some_and(|p| p.goal().is_none()));
    // It stayed where the goals part, near neither end state.
    let here = baxter::mirror_joints(&mean(&model, 1));
    for g in [2, 3] {
        let end = baxter::mirror_joints(&mean(&model, g));
        assert!(
            dist(&o.arm, &here) < dist(&o.arm, &end),
            "closer to end state {g}"
        );
    }
}

/// Autonomous → hold within one tick (the plan waits at the branch point at
/// once): the autonomous mode still has a status of its own (issue 20: it never
/// showed on `/remote/status`), every mode entered is reported in order.
#[test]
fn every_mode_entered_is_reported() {
    let model = small_model(1);
    let o = run(
        &RemoteParams::default(),
        mean(&model, 1),
        &frame(None, "small"),
        2_000,
        6_000,
    );
    let entered: Vec<Mode> = o
        .events
        .iter()
        .filter_map(|e| match e {
            Event::ModeChanged { to, .. } => Some(*to),
            _ => None,
        })
        .collect();
    assert_eq!(entered, [Mode::Teleop, Mode::Autonomous, Mode::Hold]);
    let mut reported: Vec<Mode> = o.statuses.iter().map(|s| s.mode).collect();
    reported.dedup();
    assert_eq!(reported, entered);
}

#[test]
fn the_operators_intent_names_the_goal() {
    let model = small_model(1);
    for goal in [2u32, 3] {
        let o = run(
            &RemoteParams::default(),
            mean(&model, 1),
            &frame(Some(intent(1, goal)), "small"),
            2_000,
            8_000,
        );
        let plan = o.c.plan().expect("planned");
        let belief = plan.goal().expect("a goal");
        assert_eq!(belief.state, goal as usize);
        assert_eq!(belief.source, GoalSource::Intent { revision: 1 });
        assert!(o.reason.starts_with("motion finished"), "{}", o.reason);
        let end = baxter::mirror_joints(&mean(&model, goal as usize));
        assert!(dist(&o.arm, &end) < 0.01, "{:?} vs {end:?}", o.arm);
    }
}

/// (An intent for another model id cannot reach the plan: the pairing takes
/// heartbeats and models of the paired model id only — `tests/pairing.rs`.)
#[test]
fn stale_or_malformed_intents_are_never_used() {
    let model = small_model(3);
    let cases = [
        // An older revision than the model in use: its states may mean others.
        ("older revision", frame(Some(intent(2, 2)), "small")),
        // Not an end state.
        ("not an end state", frame(Some(intent(3, 1)), "small")),
        // Malformed.
        ("malformed", "0a1b2c3d4e5f6a7b/3,2;small".to_string()),
    ];
    for (label, f) in cases {
        // The operator announced revision 3 first (an intent's revision is its
        // announcement: an older one comes from a reordered heartbeat, and the
        // announcement never goes down).
        let announce = |c: &mut RemoteController| {
            let first = HeartbeatFrame::format_announcing("0a1b2c3d4e5f6a7b", "small", 3, None);
            c.handle_heartbeat_from(1_000 * MS, &first).unwrap();
        };
        let o = run_with(
            &model,
            &RemoteParams::default(),
            mean(&model, 1),
            &f,
            2_000,
            6_000,
            announce,
        );
        let used =
            o.c.plan()
                .and_then(|p| p.goal())
                .is_some_and(|g| matches!(g.source, GoalSource::Intent { .. }));
        assert!(!used, "{label}: intent used");
        assert!(
            o.events
                .iter()
                .any(|e| matches!(e, Event::IntentIgnored { .. })),
            "{label}: not reported"
        );
        assert!(
            o.reason.starts_with("goal uncertain"),
            "{label}: {}",
            o.reason
        );
    }
    // The same intent for the revision in use is used.
    let o = run_with(
        &model,
        &RemoteParams::default(),
        mean(&model, 1),
        &frame(Some(intent(3, 2)), "small"),
        2_000,
        6_000,
        |_| {},
    );
    assert_eq!(o.c.plan().and_then(|p| p.goal()).map(|g| g.state), Some(2));
}

#[test]
fn a_late_intent_commits_a_waiting_remote() {
    // The link drops with no intent (wait at the branch point), comes back for
    // a few heartbeats carrying the intent (less than resume_delay: no teleop),
    // and drops again: the remote finishes at the intended end state.
    let model = small_model(1);
    let params = RemoteParams::default();
    let t0: Nanos = 1_000 * MS;
    let mut c = controller(&params, t0);
    c.handle_model(t0, &HsmmModel::from(&small_model(1)))
        .unwrap();
    let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
    let stop = mean(&model, 1);
    let plain = frame(None, "small");
    let with = frame(Some(intent(1, 3)), "small");
    let mut t = t0;
    while t < t0 + 12_000 * MS {
        let rel = (t - t0) / MS;
        let beat = match rel {
            0..2_000 => Some(&plain),
            5_000..5_200 => Some(&with),
            _ => None,
        };
        if let Some(f) = beat {
            if rel.is_multiple_of(50) {
                c.handle_heartbeat_from(t, f).unwrap();
            }
        }
        if rel < 2_000 {
            let s = (rel as f64 / 1000.0).min(1.0);
            let q: Vec<f64> = (0..7)
                .map(|i| NEUTRAL[i] + s * (stop[i] - NEUTRAL[i]))
                .collect();
            c.handle_teleop_command(t, &joint_state(&left_names(), &q, &[]))
                .unwrap();
        }
        arm.step(0.01);
        c.handle_joint_state(t, &arm.state()).unwrap();
        if let Some(cmd) = c.poll_command(t) {
            arm.held = Some(cmd);
        }
        c.plan_pending(t);
        while c.poll_status(t).is_some() {}
        while c.poll_event().is_some() {}
        if rel == 4_900 {
            assert_eq!(c.mode(), Mode::Hold, "waiting before the intent");
            assert!(c.plan().is_some_and(|p| p.goal().is_none()));
        }
        t += 10 * MS;
    }
    let end = baxter::mirror_joints(&mean(&model, 3));
    assert!(dist(&arm.q, &end) < 0.01, "{:?} vs {end:?}", arm.q);
    assert_eq!(
        c.plan().and_then(|p| p.goal()).map(|g| g.source),
        Some(GoalSource::Intent { revision: 1 })
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Whatever the threshold and wherever along the motion the link drops, an
    /// inferred goal is committed to only at or above `goal_confidence`, and
    /// every command stays within the limits (waits included).
    #[test]
    fn never_commits_below_the_threshold(
        theta in 0.3f64..1.0,
        along in 0.0f64..1.6,
        weight in 0.01f64..1.0,
    ) {
        let model = small_model(1);
        // Somewhere from the start, through state 1, towards end state 2.
        let (a, b) = if along < 1.0 { (0, 1) } else { (1, 2) };
        let s = if along < 1.0 { along } else { along - 1.0 };
        let (ma, mb) = (mean(&model, a), mean(&model, b));
        let mut stop = [0.0; 7];
        for i in 0..7 {
            stop[i] = ma[i] + s * (mb[i] - ma[i]);
        }
        let params = RemoteParams {
            goal_confidence: theta,
            goal_evidence_weight: weight,
            ..RemoteParams::default()
        };
        let o = run(&params, stop, &frame(None, "small"), 2_000, 5_000);
        for e in &o.events {
            if let Event::Planned { goal: Some(g), .. } = e {
                prop_assert!(g.source != GoalSource::Inferred || g.probability >= theta,
                    "committed at {} < {theta}", g.probability);
            }
        }
        let limits = &params.validate().unwrap().limits;
        for cmd in &o.commands {
            for (i, x) in cmd.iter().enumerate() {
                prop_assert!(*x >= limits.lower()[i] - 1e-9 && *x <= limits.upper()[i] + 1e-9);
            }
        }
        for w in o.commands.windows(2) {
            for ((a, b), v) in w[0].iter().zip(&w[1]).zip(limits.velocity()) {
                prop_assert!((b - a).abs() <= v * 0.01 + 1e-9);
            }
        }
    }
}

#[test]
fn goals_by_name() {
    let mut model = small_model(1);
    model.goal_names = vec!["".into(), "".into(), "A".into(), "B".into()];
    let params = RemoteParams::default();
    let t0: Nanos = 1_000 * MS;
    let mut c = controller(&params, t0);
    c.handle_model(t0, &HsmmModel::from(&model)).unwrap();
    c.handle_goal_name(t0, "B").unwrap();
    let e = c.handle_goal_name(t0, "C").unwrap_err().to_string();
    assert!(
        e.contains("\"C\"") && e.contains("\"A\"") && e.contains("\"B\""),
        "{e}"
    );
    // Driven to the branch point and cut: finishes at B (state 3), says so.
    let o = run_with(
        &model,
        &params,
        mean(&model, 1),
        &frame(None, "small"),
        2_000,
        8_000,
        |c| c.handle_goal_name(t0, "B").unwrap(),
    );
    let reason = o
        .statuses
        .iter()
        .find(|s| s.mode == Mode::Autonomous)
        .map_or(String::new(), |s| s.reason.clone());
    assert!(reason.contains("3 (B)"), "{reason}");
    let end = baxter::mirror_joints(&mean(&model, 3));
    assert!(dist(&o.arm, &end) < 0.01);
}

/// In teleop the status shows the goal the operator heads for, inferred from
/// the arm's motion: estimated off the control loop from a status report on,
/// it is in the reports that follow.
#[test]
fn the_teleop_belief_is_reported_while_the_link_is_up() {
    let model = small_model(1);
    for goal in [2usize, 3] {
        let o = run(
            &RemoteParams::default(),
            mean(&model, goal),
            &frame(None, "small"),
            3_000,
            3_000,
        );
        assert_eq!(o.c.mode(), Mode::Teleop);
        let last = o.statuses.last().unwrap();
        let belief = last.goal.expect("a belief in teleop");
        assert_eq!(
            (belief.state, belief.source),
            (goal, GoalSource::Inferred),
            "{last:?}"
        );
        // Every report from the second on carries one.
        let reported = o
            .statuses
            .iter()
            .skip(2)
            .filter(|s| s.goal.is_some())
            .count();
        assert_eq!(reported, o.statuses.len() - 2);
    }
}

/// The belief runs off the loop: one job at a time, and a result that comes
/// back after another model came into use is not shown (it was the old
/// model's).
#[test]
fn a_teleop_belief_of_a_replaced_model_is_dropped() {
    let model = small_model(1);
    let t0: Nanos = 1_000 * MS;
    let mut c = controller(&RemoteParams::default(), t0);
    c.handle_model(t0, &HsmmModel::from(&model)).unwrap();
    let mut arm = SimArm::new(baxter::mirror_joints(&mean(&model, 2)));
    let mut trace = Trace::default();
    let mut held = None;
    let mut t = t0;
    // Teleop at goal 2 until a job is started; it is held, not run.
    while t < t0 + 3_000 * MS {
        if ((t - t0) / MS).is_multiple_of(50) {
            c.handle_heartbeat_from(t, &frame(None, "small")).unwrap();
        }
        c.handle_teleop_command(t, &joint_state(&left_names(), &mean(&model, 2), &[]))
            .unwrap();
        arm.step(0.01);
        c.handle_joint_state(t, &arm.state()).unwrap();
        // Not `poll`, which runs the job at once.
        c.poll_command(t);
        while let Some(s) = c.poll_status(t) {
            trace.statuses.push(s);
        }
        if held.is_none() {
            held = c.take_belief_job();
        } else {
            assert!(c.take_belief_job().is_none(), "a second job while one runs");
        }
        t += 10 * MS;
    }
    let job = held.expect("a belief job in teleop");
    assert_eq!(c.mode(), Mode::Teleop);
    // Another revision comes into use; then the old job's result arrives.
    c.handle_model(t, &HsmmModel::from(&small_model(2)))
        .unwrap();
    c.handle_belief(Some(job.run()));
    poll(&mut c, t + 100 * MS, &mut trace);
    assert!(
        trace.statuses.last().unwrap().goal.is_none(),
        "{:?}",
        trace.statuses.last()
    );
    // The next job, on the model in use, is shown.
    let mut shown = false;
    for _ in 0..30 {
        t += 10 * MS;
        c.handle_heartbeat_from(t, &frame(None, "small")).unwrap();
        arm.step(0.01);
        c.handle_joint_state(t, &arm.state()).unwrap();
        poll(&mut c, t, &mut trace);
        shown |= trace
            .statuses
            .last()
            .unwrap()
            .goal
            .is_some_and(|g| g.state == 2);
    }
    assert!(shown, "{:?}", trace.statuses.last());
}
