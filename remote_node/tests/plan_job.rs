//! The autonomous motion's plan is made off the control loop (issue 20): the
//! controller hands out a `PlanJob`, the arm brakes to a hold until its result is
//! back, at most one runs at a time, and a result that no longer answers the
//! request in force (a new goal, a lost job) is never followed. On virtual time.

mod common;

use baxter::NEUTRAL;
use common::*;
use msgs::HsmmModel;
use remote_node::{Mode, Nanos, PlanJob, RemoteController, RemoteParams};

const T0: Nanos = 1_000 * MS;

/// A remote on `small_model`, asked for `goal`, teleoperated at the neutral
/// pose for a second; then the link is lost. Runs on 10 ms ticks and never
/// runs a plan job itself.
struct Sim {
    c: RemoteController,
    arm: SimArm,
    t: Nanos,
    commands: Vec<Vec<f64>>,
}

impl Sim {
    fn new(goal: i64) -> Self {
        let params = RemoteParams {
            goal,
            ..RemoteParams::default()
        };
        let mut c = controller(&params, T0);
        c.handle_model(T0, &HsmmModel::from(&small_model(1)))
            .unwrap();
        Self {
            c,
            arm: SimArm::new(baxter::mirror_joints(&NEUTRAL)),
            t: T0,
            commands: Vec::new(),
        }
    }

    fn tick(&mut self) {
        let rel = (self.t - T0) / MS;
        if rel < 1_000 {
            if rel.is_multiple_of(50) {
                self.c.handle_heartbeat(self.t);
            }
            self.c
                .handle_teleop_command(self.t, &joint_state(&left_names(), &NEUTRAL, &[]))
                .unwrap();
        }
        self.arm.step(0.01);
        self.c
            .handle_joint_state(self.t, &self.arm.state())
            .unwrap();
        if let Some(cmd) = self.c.poll_command(self.t) {
            self.commands.push(cmd.values.clone());
            self.arm.held = Some(cmd);
        }
        while self.c.poll_status(self.t).is_some() {}
        while self.c.poll_event().is_some() {}
        self.t += 10 * MS;
    }

    /// Ticks until the remote switches to autonomous; the plan job it started.
    fn until_switch(&mut self) -> PlanJob {
        for _ in 0..300 {
            self.tick();
            if self.c.mode() == Mode::Autonomous {
                return self.c.take_plan_job().expect("a plan job at the switch");
            }
            assert!(
                self.c.take_plan_job().is_none(),
                "a plan job before the switch"
            );
        }
        panic!("no switch to autonomous: {:?}", self.c.mode());
    }

    fn reason(&self) -> String {
        self.c.status(self.t).reason
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_arm_brakes_while_its_plan_is_made_and_follows_it_once_back() {
    let mut s = Sim::new(2);
    let job = s.until_switch();
    assert_eq!(s.reason(), "planning: goal 2 requested");
    let at_switch = s.commands.len();
    // 200 ms of planning: no plan, no second job, the arm held where it was.
    for _ in 0..20 {
        s.tick();
        assert_eq!(s.c.mode(), Mode::Autonomous);
        assert!(s.c.plan().is_none());
        assert!(s.c.take_plan_job().is_none(), "a second job while one runs");
    }
    let held = &s.commands[at_switch - 1];
    for cmd in &s.commands[at_switch..] {
        assert!(distance(cmd, held) < 1e-9, "moved while planning: {cmd:?}");
    }
    s.c.handle_plan(s.t, Some(job.run()));
    let plan = s.c.plan().expect("the plan is followed");
    assert_eq!(plan.goal().map(|g| g.state), Some(2));
    let start = s.arm.q;
    for _ in 0..600 {
        s.tick();
        assert!(
            s.c.take_plan_job().is_none(),
            "planned again: {}",
            s.reason()
        );
    }
    assert!(distance(&s.arm.q, &start) > 0.05, "the arm did not move");
    assert_eq!(s.c.mode(), Mode::Hold, "{}", s.reason());
    assert!(s.reason().contains("motion finished"), "{}", s.reason());
}

#[test]
fn a_plan_for_a_superseded_request_is_dropped() {
    let mut s = Sim::new(2);
    let old = s.until_switch();
    // A new goal while the plan for the old one is being made: no second job
    // until it is back, and then it is not followed.
    s.c.handle_goal(s.t, 3).unwrap();
    s.tick();
    assert!(s.c.take_plan_job().is_none(), "a second job while one runs");
    s.c.handle_plan(s.t, Some(old.run()));
    assert!(s.c.plan().is_none(), "the plan for goal 2 was followed");
    assert_eq!(s.c.mode(), Mode::Autonomous);
    // The next tick plans for the goal in force.
    s.tick();
    let job = s.c.take_plan_job().expect("a plan for the new goal");
    s.c.handle_plan(s.t, Some(job.run()));
    let plan = s.c.plan().expect("the new plan is followed");
    assert_eq!(plan.goal().map(|g| g.state), Some(3));
}

#[test]
fn a_lost_plan_holds_and_says_why() {
    let mut s = Sim::new(2);
    let job = s.until_switch();
    drop(job);
    s.c.handle_plan(s.t, None);
    assert_eq!(s.c.mode(), Mode::Hold);
    assert!(
        s.reason().contains("planning thread failed"),
        "{}",
        s.reason()
    );
    for _ in 0..50 {
        s.tick();
        assert!(s.c.take_plan_job().is_none(), "planned while holding");
    }
    assert_eq!(s.c.mode(), Mode::Hold);
}

/// The random generator travels with the job: planning on another thread, or
/// after a delay, gives the same plan as planning at once.
#[test]
fn a_plan_made_later_is_the_plan_made_at_once() {
    let mut at_once = Sim::new(-1);
    let job = at_once.until_switch();
    at_once.c.handle_plan(at_once.t, Some(job.run()));
    let mut later = Sim::new(-1);
    let job = later.until_switch();
    let handle = std::thread::spawn(move || job.run());
    for _ in 0..5 {
        later.tick();
    }
    later.c.handle_plan(later.t, Some(handle.join().unwrap()));
    let (a, b) = (at_once.c.plan(), later.c.plan());
    assert_eq!(
        a.map(|p| p.states().to_vec()),
        b.map(|p| p.states().to_vec())
    );
    assert_eq!(a.map(|p| p.goal()), b.map(|p| p.goal()));
}
