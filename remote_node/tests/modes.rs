//! The mode machine on virtual time, scenario by scenario: the exact tick of
//! each switch, both resume policies, goals, model revisions, feedback loss.

mod common;

use baxter::NEUTRAL;
use common::*;
use msgs::HsmmModel;
use remote_node::{
    CommandMode, GoalError, Mode, ModelRejected, ModelUpdate, Nanos, RemoteController,
    RemoteParams, ResumePolicy,
};

/// A world stepping every 10 ms: the arm, optional heartbeat and teleop target.
struct Run {
    c: RemoteController,
    arm: SimArm,
    t: Nanos,
    trace: Trace,
    heartbeat: bool,
    feedback: bool,
    target: Option<[f64; 7]>,
}

impl Run {
    fn new(params: RemoteParams) -> Self {
        let t = 1_000 * MS;
        Self {
            c: controller(&params, t),
            arm: SimArm::new(baxter::mirror_joints(&NEUTRAL)),
            t,
            trace: Trace::default(),
            heartbeat: false,
            feedback: true,
            target: None,
        }
    }

    fn with_model(mut self) -> Self {
        self.c
            .handle_model(self.t, &HsmmModel::from(&small_model(1)))
            .unwrap();
        self
    }

    /// Runs for `ms`; returns the time of the first tick at which the mode became
    /// `watch`, if it did.
    fn run(&mut self, ms: u64, watch: Option<Mode>) -> Option<Nanos> {
        let end = self.t + ms * MS;
        let mut seen = None;
        while self.t < end {
            if self.heartbeat && self.t.is_multiple_of(50 * MS) {
                self.c.handle_heartbeat(self.t);
            }
            if let Some(q) = self.target {
                self.c
                    .handle_teleop_command(self.t, &joint_state(&left_names(), &q, &[]))
                    .unwrap();
            }
            self.arm.step(0.01);
            if self.feedback {
                self.c
                    .handle_joint_state(self.t, &self.arm.state())
                    .unwrap();
            }
            if let Some(cmd) = poll(&mut self.c, self.t, &mut self.trace) {
                self.arm.held = Some(cmd);
            }
            if seen.is_none() && Some(self.c.mode()) == watch {
                seen = Some(self.t);
            }
            self.t += 10 * MS;
        }
        seen
    }
}

/// The defaults with the goal gate at its floor: these tests are about the mode
/// machine, and `small_model`'s two goals are equally likely from where the
/// arm starts, so the default gate would wait there (tests/intent.rs).
fn committing() -> RemoteParams {
    RemoteParams {
        goal_confidence: 1e-6,
        ..RemoteParams::default()
    }
}

fn offset(o: [f64; 7]) -> [f64; 7] {
    let mut q = NEUTRAL;
    for i in 0..7 {
        q[i] += o[i];
    }
    q
}

#[test]
fn waiting_holds_still_and_teleop_follows_mirrored() {
    let mut r = Run::new(RemoteParams::default());
    let start = r.arm.q;
    r.run(500, None);
    assert_eq!(r.c.mode(), Mode::Waiting);
    assert!(r
        .trace
        .commands
        .iter()
        .all(|(_, c)| c.values == start.to_vec()));
    r.heartbeat = true;
    let target = offset([0.2, -0.1, 0.1, 0.2, -0.3, 0.1, 0.2]);
    r.target = Some(target);
    r.run(3_000, None);
    assert_eq!(r.c.mode(), Mode::Teleop);
    let want = baxter::mirror_joints(&target);
    for i in 0..7 {
        assert!(
            (r.arm.q[i] - want[i]).abs() < 1e-3,
            "joint {i}: {:?} vs {want:?}",
            r.arm.q
        );
    }
}

#[test]
fn the_switch_is_at_the_first_tick_after_the_timeout() {
    let mut r = Run::new(committing()).with_model();
    r.heartbeat = true;
    r.run(1_000, None);
    let last = r.c.last_heartbeat().unwrap();
    r.heartbeat = false;
    let at = r
        .run(2_000, Some(Mode::Autonomous))
        .expect("went autonomous");
    // Ticks every 10 ms; expired when now − last > 0.5 s.
    assert_eq!(at - last, 510 * MS);
    let s = r
        .trace
        .statuses
        .iter()
        .find(|s| s.mode == Mode::Autonomous)
        .unwrap();
    assert_eq!(s.at, at);
    assert!((s.since_heartbeat.unwrap() - 0.51).abs() < 1e-9);
    assert!(s.current_state.is_some() && s.goal.is_some());
}

#[test]
fn without_a_model_the_arm_holds() {
    let mut r = Run::new(RemoteParams::default());
    r.heartbeat = true;
    r.target = Some(offset([0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
    r.run(300, None);
    r.heartbeat = false;
    r.target = None;
    assert!(r.run(1_000, Some(Mode::Hold)).is_some());
    let held = r.arm.q;
    r.run(1_000, None);
    assert_eq!(r.c.mode(), Mode::Hold);
    let moved = (0..7)
        .map(|i| (r.arm.q[i] - held[i]).abs())
        .fold(0.0, f64::max);
    assert!(moved < 1e-9, "{moved}");
    // The hold says why (issue 20: the reason was empty).
    assert_eq!(r.c.status(r.t).reason, "link lost and no model: holding");
}

#[test]
fn resume_teleop_waits_for_a_steady_heartbeat() {
    let mut r = Run::new(committing()).with_model();
    r.heartbeat = true;
    r.run(500, None);
    r.heartbeat = false;
    r.run(600, None);
    assert_eq!(r.c.mode(), Mode::Autonomous);
    r.heartbeat = true;
    let back_from = r.t;
    let at = r.run(2_000, Some(Mode::Teleop)).expect("back to teleop");
    // resume_delay = 0.5 s after the first heartbeat (sent on the 50 ms grid).
    let first_beat = back_from.div_ceil(50 * MS) * 50 * MS;
    assert_eq!(at - first_beat, 500 * MS);
}

#[test]
fn resume_finish_completes_the_motion_first() {
    let params = RemoteParams {
        goal_confidence: 1e-6,
        resume_policy: ResumePolicy::Finish,
        ..RemoteParams::default()
    };
    let mut r = Run::new(params).with_model();
    r.heartbeat = true;
    r.run(500, None);
    r.heartbeat = false;
    r.run(600, None);
    assert_eq!(r.c.mode(), Mode::Autonomous);
    r.heartbeat = true;
    r.run(1_000, None);
    assert_eq!(
        r.c.mode(),
        Mode::Autonomous,
        "left the motion before it finished"
    );
    let at = r
        .run(20_000, Some(Mode::Teleop))
        .expect("finished, then teleop");
    let modes: Vec<Mode> = r.trace.statuses.iter().map(|s| s.mode).collect();
    assert!(!modes.contains(&Mode::Hold), "{modes:?}");
    // It ended at a goal: state 2 or 3 of the model, mirrored.
    let plan = r.c.plan().unwrap();
    let end = *plan.states().last().unwrap();
    assert!(end == 2 || end == 3);
    let mu = plan.model().model.means[end].clone();
    let q = r
        .trace
        .commands
        .iter()
        .rev()
        .find(|(t, _)| *t <= at)
        .unwrap();
    for i in 0..7 {
        assert!(
            (q.1.values[i] - mu[i]).abs() < 0.003,
            "{:?} vs {mu}",
            q.1.values
        );
    }
}

#[test]
fn goals_explicit_or_inferred() {
    let mut r = Run::new(committing()).with_model();
    assert!(matches!(
        r.c.handle_goal(r.t, 1),
        Err(GoalError::NotEndState { goal: 1, .. })
    ));
    assert!(matches!(
        r.c.handle_goal(r.t, -5),
        Err(GoalError::Negative(-5))
    ));
    r.c.handle_goal(r.t, 3).unwrap();
    r.heartbeat = true;
    r.run(500, None);
    r.heartbeat = false;
    r.run(8_000, None);
    let plan = r.c.plan().unwrap();
    assert_eq!(plan.goal().map(|g| (g.state, g.explicit)), Some((3, true)));
    assert_eq!(*plan.states().last().unwrap(), 3);
    let s = r.trace.statuses.last().unwrap();
    assert!(s.goal.is_some_and(|g| g.explicit && g.state == 3));
    // Back to inference; the parameter sets the initial goal too.
    r.c.handle_goal(r.t, -1).unwrap();
    let p = RemoteParams {
        goal: 2,
        ..RemoteParams::default()
    };
    let mut r = Run::new(p).with_model();
    r.heartbeat = true;
    r.run(500, None);
    r.heartbeat = false;
    r.run(3_000, None);
    assert_eq!(*r.c.plan().unwrap().states().last().unwrap(), 2);
}

#[test]
fn model_revisions() {
    let mut r = Run::new(committing());
    let m = |rev| HsmmModel::from(&small_model(rev));
    // Paired (a hand-written heartbeat: no model id, no revision announced);
    // before any pairing an older revision would wait pending, not be refused.
    r.c.handle_heartbeat(r.t);
    assert!(matches!(
        r.c.handle_model(r.t, &m(5)),
        Ok(ModelUpdate::Accepted { revision: 5, .. })
    ));
    assert_eq!(r.c.handle_model(r.t, &m(5)), Ok(ModelUpdate::Duplicate));
    assert!(matches!(
        r.c.handle_model(r.t, &m(4)),
        Err(ModelRejected::Stale {
            revision: 4,
            current: 5,
            ..
        })
    ));
    assert!(matches!(
        r.c.handle_model(r.t, &m(6)),
        Ok(ModelUpdate::Accepted { revision: 6, .. })
    ));
    // Another learning history may start again at a low revision.
    let mut other = m(1);
    other.model_id = "other".into();
    assert!(r.c.handle_model(r.t, &other).is_ok());
    assert_eq!(r.c.status(r.t).model_id, "other");
    // A plan keeps the model it was made with.
    r.heartbeat = true;
    r.run(500, None);
    r.heartbeat = false;
    r.run(600, None);
    assert_eq!(r.c.mode(), Mode::Autonomous);
    let mut newer = m(7);
    newer.model_id = "other".into();
    r.c.handle_model(r.t, &newer).unwrap();
    assert_eq!(r.c.plan().unwrap().model().revision(), 1);
    assert_eq!(r.c.status(r.t).revision, 7);
}

#[test]
fn feedback_loss_stops_motion() {
    for mode in [CommandMode::Position, CommandMode::Velocity] {
        let params = RemoteParams {
            command_mode: mode,
            ..RemoteParams::default()
        };
        let mut r = Run::new(params).with_model();
        r.heartbeat = true;
        r.target = Some(offset([0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        r.run(300, None);
        r.feedback = false;
        let before = r.trace.commands.len();
        r.run(1_000, None);
        let after: Vec<_> = r.trace.commands[before..].iter().collect();
        match mode {
            // Up to feedback_max_age (0.2 s) of commands, then none.
            CommandMode::Position => assert!(after.len() <= 21, "{}", after.len()),
            CommandMode::Velocity => {
                let stops = after
                    .iter()
                    .filter(|(_, c)| c.values.iter().all(|v| *v == 0.0))
                    .count();
                assert!(
                    stops >= 79 && after.len() <= 101,
                    "{stops} of {}",
                    after.len()
                );
            }
        }
        // Feedback back: the reference restarts from the arm, at rest.
        r.feedback = true;
        let before = r.trace.commands.len();
        r.run(50, None);
        let first = &r.trace.commands[before].1;
        if mode == CommandMode::Position {
            for i in 0..7 {
                assert!((first.values[i] - r.arm.q[i]).abs() < 0.02);
            }
        }
    }
}

#[test]
fn hold_overrides_the_link_until_release() {
    let mut r = Run::new(committing()).with_model();
    r.heartbeat = true;
    r.run(1_000, None);
    assert_eq!(r.c.mode(), Mode::Teleop);
    r.c.hold(r.t);
    assert!(r.c.held());
    r.run(500, None);
    assert_eq!(r.c.mode(), Mode::Hold, "held although the link is alive");
    // The link drops while held: no autonomous motion.
    r.heartbeat = false;
    assert_eq!(r.run(2_000, Some(Mode::Autonomous)), None);
    assert_eq!(r.c.mode(), Mode::Hold);
    // Released with the link back: teleop after resume_delay of steady heartbeat.
    r.heartbeat = true;
    let released = r.t;
    r.c.release(r.t);
    assert!(!r.c.held());
    let at = r.run(2_000, Some(Mode::Teleop)).expect("back to teleop");
    assert!(
        at - released >= 500 * MS,
        "teleop {} ms after release",
        (at - released) / MS
    );
}

#[test]
fn dynamic_parameters_apply_at_once() {
    let mut r = Run::new(committing()).with_model();
    r.heartbeat = true;
    r.run(1_000, None);
    let longer = RemoteParams {
        heartbeat_timeout: 2.0,
        control_rate: 50.0, // not dynamic: ignored
        ..Default::default()
    };
    r.c.apply_dynamic(&longer.validate().unwrap());
    assert_eq!(r.c.settings().heartbeat_timeout, 2_000 * MS);
    assert_eq!(r.c.settings().period, 10 * MS);
    r.heartbeat = false;
    let last = r.c.last_heartbeat().unwrap();
    let at = r
        .run(3_000, Some(Mode::Autonomous))
        .expect("went autonomous");
    assert_eq!(at - last, 2_010 * MS);
}
