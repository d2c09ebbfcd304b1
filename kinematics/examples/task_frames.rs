//! A first offline measurement of the task-parameterised HSMM (issue 21):
//! hot-stab demonstrations on Baxter's left arm with the mock-up panel at a
//! different pose for each (±10 cm, ±20° about the vertical), joint trajectories
//! by IK, a TP-HSMM on the tool pose (position and tool axis) in the frames
//! `base` and `panel`, and a joint-space HSMM on the same demonstrations; then
//! the end point of each at new panel poses (the end state's mean, where the LQR
//! comes to rest) against the actual receptacle.
//!
//! Run: `nice cargo run -p kinematics --example task_frames [λ]` (the figures in
//! `docs/task-frames.md`).

#[path = "../tests/common/mod.rs"]
mod common;

use baxter::{Arm, NEUTRAL};
use hsmm::{Frame, LearnerParams, Model, OnlineLearner, TpLearner};
use kinematics::{IkSettings, Target};
use nalgebra::{Point3, Rotation3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The nominal receptacle: in front of the left arm, approached along +x.
const NOMINAL: [f64; 3] = [0.85, 0.35, 0.05];
const DT: f64 = 0.01;

struct Panel {
    yaw: f64,
    t: Vector3<f64>,
}

impl Panel {
    fn r(&self) -> Rotation3<f64> {
        Rotation3::from_euler_angles(0.0, 0.0, self.yaw)
    }
    /// The receptacle is the panel frame's origin, approached along its x axis.
    fn axis(&self) -> Vector3<f64> {
        self.r() * Vector3::x()
    }
    fn frame(&self) -> Frame {
        Frame::position_axis(self.r().matrix(), &self.t).unwrap()
    }
}

/// Tool samples `[p; a]` and joint samples of one demonstration.
fn demonstration(
    chain: &kinematics::Chain,
    panel: &Panel,
    rng: &mut ChaCha8Rng,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>, usize) {
    let settings = IkSettings {
        max_iterations: 60,
        ..Default::default()
    };
    let start = chain.forward(&NEUTRAL).unwrap();
    let p0 = start.translation.vector;
    let a0 = start.rotation * Vector3::z();
    let goal = panel.t;
    let pre = goal - panel.axis() * 0.05;
    let mut path = Vec::new();
    let n = 200;
    for k in 0..=n {
        let s = k as f64 / n as f64;
        let s = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
        path.push((
            p0 + (pre - p0) * s,
            (a0 * (1.0 - s) + panel.axis() * s).normalize(),
        ));
    }
    for k in 1..=60 {
        path.push((pre + (goal - pre) * (k as f64 / 60.0), panel.axis()));
    }
    for _ in 0..80 {
        path.push((goal, panel.axis()));
    }
    let encoder = Normal::new(0.0, 2e-4).unwrap();
    let mut q = NEUTRAL.to_vec();
    let (mut tool, mut joints) = (Vec::new(), Vec::new());
    let mut misses = 0;
    for (p, a) in path {
        let target = Target::PositionAxis {
            position: Point3::from(p),
            axis: Unit::new_normalize(a),
        };
        let s = chain.solve(&target, &q, &NEUTRAL, &settings).unwrap();
        misses += (!s.converged) as usize;
        q = s.q;
        // What the robot's joint states would say: encoder noise.
        let measured: Vec<f64> = q.iter().map(|v| v + encoder.sample(rng)).collect();
        let pose = chain.forward(&measured).unwrap();
        let (tp, ta) = (pose.translation.vector, pose.rotation * Vector3::z());
        tool.push(vec![tp.x, tp.y, tp.z, ta.x, ta.y, ta.z]);
        joints.push(measured);
    }
    (tool, joints, misses)
}

/// The end state: the end state with the longest mean stay.
fn end_state(model: &Model) -> usize {
    *model
        .end_states()
        .iter()
        .max_by(|&&a, &&b| model.duration_means[a].total_cmp(&model.duration_means[b]))
        .unwrap()
}

fn main() {
    // λ of the TP-HSMM, metres (first argument; default 0.03).
    let lambda: f64 = std::env::args()
        .nth(1)
        .map_or(0.03, |a| a.parse().expect("λ in metres, e.g. 0.03"));
    let chain = common::baxter_chain(Arm::Left);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let nominal = Vector3::from(NOMINAL);
    let dims: Vec<String> = ["x", "y", "z", "ax", "ay", "az"].map(String::from).to_vec();
    let mut tp = TpLearner::new(
        LearnerParams::new(lambda, 1e-5).unwrap(),
        vec!["base".into(), "panel".into()],
        dims,
        DT,
    )
    .unwrap();
    let mut js = OnlineLearner::new(
        LearnerParams::new(0.15, 1e-4).unwrap(),
        Arm::Left.joint_name_strings(),
        DT,
    )
    .unwrap();
    let demos = 12;
    let mut misses = 0;
    for _ in 0..demos {
        let panel = Panel {
            yaw: rng.random_range(-20f64..20.0).to_radians(),
            t: nominal
                + Vector3::new(
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                ),
        };
        let (tool, joints, m) = demonstration(&chain, &panel, &mut rng);
        misses += m;
        let frames = [Frame::identity(6), panel.frame()];
        tp.begin_demonstration();
        js.begin_demonstration();
        for (x, q) in tool.iter().zip(&joints) {
            tp.observe(x, &frames).unwrap();
            js.observe(q).unwrap();
        }
        tp.end_demonstration();
        js.end_demonstration();
    }
    let tp = tp.model().unwrap();
    let js = js.model().unwrap();
    let js_end = end_state(&js);
    let q_end: Vec<f64> = js.means[js_end].iter().copied().collect();
    let js_point = chain.forward(&q_end).unwrap().translation.vector;
    println!(
        "{demos} demonstrations ({misses} IK waypoints not converged), TP-HSMM (λ = {lambda} m) {} states, joint-space HSMM (λ = 0.15 rad) {} states",
        tp.state_count(),
        js.state_count()
    );
    println!("| panel offset (x, y, z) cm, yaw ° | inside | TP-HSMM end point error, mm | joint-space model, mm |");
    println!("|---|---|---|---|");
    let mut test_rng = ChaCha8Rng::seed_from_u64(2026);
    let (mut inside_ok, mut outside_ok) = (0, 0);
    for k in 0..12 {
        let inside = k < 8;
        let (reach, turn): (f64, f64) = if inside { (0.1, 20.0) } else { (0.2, 40.0) };
        let panel = Panel {
            yaw: test_rng.random_range(-turn..turn).to_radians(),
            t: nominal
                + Vector3::new(
                    test_rng.random_range(-reach..reach),
                    test_rng.random_range(-reach..reach),
                    test_rng.random_range(-reach..reach),
                ),
        };
        let model = tp.product(&[Frame::identity(6), panel.frame()]).unwrap();
        let i = end_state(&model);
        let end = Vector3::new(model.means[i][0], model.means[i][1], model.means[i][2]);
        let e_tp = (end - panel.t).norm();
        let e_js = (js_point - panel.t).norm();
        if e_tp < 0.01 {
            if inside {
                inside_ok += 1
            } else {
                outside_ok += 1
            }
        }
        let o = (panel.t - nominal) * 100.0;
        println!(
            "| {:+.1}, {:+.1}, {:+.1}, {:+.0} | {} | {:.1} | {:.1} |",
            o.x,
            o.y,
            o.z,
            panel.yaw.to_degrees(),
            if inside { "yes" } else { "no" },
            e_tp * 1e3,
            e_js * 1e3
        );
    }
    println!("within 1 cm: {inside_ok}/8 inside the demonstrated range, {outside_ok}/4 outside");
}
