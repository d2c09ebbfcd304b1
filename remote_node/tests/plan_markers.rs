//! The plan's markers (`/remote/markers`, issue 23) on virtual time: what
//! `remote_node::plan_view` reads from the controller during an autonomous
//! motion, drawn by `markers::PlanMarkers` — the line strip is the tip (Baxter's
//! forward kinematics, `baxter::tip_position`) of every reference sample, the
//! size is bounded, and once the plan is gone the next array is a `DELETEALL`.

mod common;

use baxter::NEUTRAL;
use common::*;
use markers::plan::{NS_CURRENT, NS_GOALS, NS_PATH};
use markers::{MarkerSettings, PlanMarkers};
use msgs::{HeartbeatFrame, HsmmModel, Intent, Marker, Time};
use remote_node::plan_view::{arm_map, plan_view};
use remote_node::{Mode, Nanos, RemoteController, RemoteParams};

fn mean(model: &hsmm::Model, state: usize) -> [f64; 7] {
    model.means[state].as_slice().try_into().unwrap()
}

/// The operator moves to state 1's mean with heartbeats carrying `intent` for
/// 2 s, then the link is lost; `check` sees the controller every 10 ms after.
fn run(intent: Option<u32>, ms: u64, mut check: impl FnMut(Nanos, &RemoteController)) {
    let model = small_model(1);
    let stop = mean(&model, 1);
    let frame = HeartbeatFrame::format_with(
        "0a1b2c3d4e5f6a7b",
        "small",
        intent
            .map(|state| Intent {
                revision: 1,
                state,
                probability: 1.0,
            })
            .as_ref(),
    );
    let t0: Nanos = 1_000 * MS;
    let mut c = controller(&RemoteParams::default(), t0);
    c.handle_model(t0, &HsmmModel::from(&model)).unwrap();
    let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
    let mut t = t0;
    while t < t0 + ms * MS {
        let rel = (t - t0) / MS;
        if rel < 2_000 {
            if rel.is_multiple_of(50) {
                c.handle_heartbeat_from(t, &frame).unwrap();
            }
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
        check(t - t0, &c);
        t += 10 * MS;
    }
}

fn tip(c: &RemoteController, q: &[f64]) -> [f64; 3] {
    let p = arm_map(c.settings()).tip(q);
    [p.x, p.y, p.z]
}

#[test]
fn the_line_strip_is_the_tip_of_every_reference_sample() {
    let mut builder = PlanMarkers::new(MarkerSettings::default());
    let mut autonomous = 0;
    let mut last_mode = Mode::Waiting;
    let mut deleted_after = None;
    let mut after_delete = Vec::new();
    run(Some(2), 8_000, |rel, c| {
        let view = plan_view(c);
        assert_eq!(view.is_some(), c.mode() == Mode::Autonomous, "at {rel}");
        assert!(!c.waiting_for_goal(), "an intent names the goal");
        let array = builder.build(
            &arm_map(c.settings()),
            &view.clone().unwrap_or_default(),
            Time::ZERO,
        );
        if let Some(plan) = view {
            autonomous += 1;
            let model = c.plan().unwrap().model().clone();
            // The path: the reference now, then the targets ahead to the goal.
            assert_eq!(plan.path[0], c.reference().unwrap().x.as_slice());
            assert_eq!(
                plan.path.last().unwrap(),
                model.tracker.target(2).as_slice()
            );
            let strip = array
                .markers
                .iter()
                .find(|m| m.ns == NS_PATH)
                .expect("a path of at least two points");
            assert_eq!(strip.kind, Marker::LINE_STRIP);
            assert_eq!(
                strip.points.len(),
                plan.path.len(),
                "under the bound: every sample"
            );
            for (p, q) in strip.points.iter().zip(&plan.path) {
                // The tests' own FK, not the builder's.
                let mut joints = [0.0; 7];
                joints.copy_from_slice(q);
                let f = baxter::tip_position(baxter::Arm::Right, &joints);
                assert!(
                    (p.x - f.x).abs() < 1e-12
                        && (p.y - f.y).abs() < 1e-12
                        && (p.z - f.z).abs() < 1e-12
                );
                assert_eq!([p.x, p.y, p.z], tip(c, q));
            }
            let goals: Vec<&Marker> = array.markers.iter().filter(|m| m.ns == NS_GOALS).collect();
            assert_eq!(goals.len(), 2, "goal 2's sphere and label");
            assert_eq!(goals[0].id, 2);
            assert!(goals[1].text.contains("100 %"), "{}", goals[1].text);
            assert!(array.markers.iter().any(|m| m.ns == NS_CURRENT));
        } else if last_mode == Mode::Autonomous {
            // The plan is gone: RViz is told to drop it.
            assert_eq!(array.markers.len(), 1);
            assert_eq!(array.markers[0].action, Marker::DELETEALL);
            deleted_after = Some(autonomous);
        } else if deleted_after.is_some() {
            after_delete.push(array.markers.len());
        }
        last_mode = c.mode();
    });
    assert!(autonomous > 10, "autonomous for {autonomous} ticks");
    assert_eq!(deleted_after, Some(autonomous), "one DELETEALL, at the end");
    assert!(!after_delete.is_empty() && after_delete.iter().all(|&n| n == 0));
}

#[test]
fn the_array_is_bounded_and_uncertain_goals_are_all_drawn() {
    let settings = MarkerSettings {
        max_path_points: 3,
        ..Default::default()
    };
    let mut builder = PlanMarkers::new(settings);
    let mut seen = 0;
    run(Some(3), 3_500, |_, c| {
        if let Some(plan) = plan_view(c) {
            let array = builder.build(&arm_map(c.settings()), &plan, Time::ZERO);
            let strip = array.markers.iter().find(|m| m.ns == NS_PATH);
            if plan.path.len() >= 2 {
                let strip = strip.expect("a strip");
                assert!(strip.points.len() <= 3);
                // The ends are kept: from the reference to the goal.
                let first = arm_map(c.settings()).tip(&plan.path[0]);
                let last = arm_map(c.settings()).tip(plan.path.last().unwrap());
                assert_eq!(strip.points[0].x, first.x);
                assert_eq!(strip.points.last().unwrap().z, last.z);
            }
            // Path, current and its label, one goal and its label.
            assert!(array.markers.len() <= 5, "{}", array.markers.len());
            seen += 1;
        }
    });
    assert!(seen > 0);
    // No intent, arm where the goals part: the plan waits, both goals drawn
    // with their posteriors (the autonomous mode lasts one tick).
    let mut drawn = None;
    run(None, 3_500, |_, c| {
        if let Some(plan) = plan_view(c) {
            drawn.get_or_insert(plan);
        }
    });
    let plan = drawn.expect("an autonomous tick");
    let goals: Vec<usize> = plan.goals.iter().map(|g| g.state).collect();
    assert_eq!(goals.len(), 2, "{goals:?}");
    assert!(goals.contains(&2) && goals.contains(&3));
    let total: f64 = plan.goals.iter().map(|g| g.probability).sum();
    assert!(total > 0.5 && total <= 1.0 + 1e-9, "{total}");
}
