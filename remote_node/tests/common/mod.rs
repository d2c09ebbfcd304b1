//! Shared by the integration tests: a virtual-time world around one
//! `RemoteController` — a Baxter arm that moves like `baxter_simple_sim`, an
//! operator that sends heartbeats and teleop commands, and the fixtures.
#![allow(dead_code)]

use baxter::{NEUTRAL, POSITION_LIMITS, VELOCITY_LIMITS};
use hsmm::Model;
use msgs::{Header, HsmmModel, JointState};
use nalgebra::{DMatrix, DVector};
use remote_node::{Command, CommandMode, Nanos, RemoteController, RemoteParams, Status};
use serde::Deserialize;

pub const MS: Nanos = 1_000_000;

/// `right_s0 … right_w2`.
pub fn right_names() -> Vec<String> {
    baxter::Arm::Right.joint_name_strings()
}

/// `left_s0 … left_w2`.
pub fn left_names() -> Vec<String> {
    baxter::Arm::Left.joint_name_strings()
}

/// A joint state of `names` at positions `q`.
pub fn joint_state(names: &[String], q: &[f64], v: &[f64]) -> JointState {
    JointState {
        header: Header::default(),
        name: names.to_vec(),
        position: q.to_vec(),
        velocity: v.to_vec(),
        effort: vec![],
    }
}

/// The simulated arm: `vel = clamp(mode == velocity ? cmd : (cmd − pos)/dt, ±v_max)`,
/// `pos = clamp(pos + vel·dt, limits)` every `dt` (`baxter_simple_sim`).
#[derive(Debug, Clone)]
pub struct SimArm {
    pub q: [f64; 7],
    pub held: Option<Command>,
}

impl SimArm {
    pub fn new(q: [f64; 7]) -> Self {
        Self { q, held: None }
    }

    pub fn step(&mut self, dt: f64) {
        let Some(cmd) = &self.held else { return };
        for i in 0..7 {
            let vel = match cmd.mode {
                CommandMode::Velocity => cmd.values[i],
                CommandMode::Position => (cmd.values[i] - self.q[i]) / dt,
            };
            let vel = vel.clamp(-VELOCITY_LIMITS[i], VELOCITY_LIMITS[i]);
            self.q[i] =
                (self.q[i] + vel * dt).clamp(POSITION_LIMITS[i].lower, POSITION_LIMITS[i].upper);
        }
    }

    pub fn state(&self) -> JointState {
        let mut names = right_names();
        names.push("head_pan".into());
        let mut q = self.q.to_vec();
        q.push(0.0);
        joint_state(&names, &q, &[])
    }
}

/// The hot-stab fixtures (`tests/data/make_fixtures.py`).
#[derive(Debug, Deserialize)]
pub struct Check {
    pub dt: f64,
    pub receptacles: std::collections::BTreeMap<String, Receptacle>,
}

#[derive(Debug, Deserialize)]
pub struct Receptacle {
    pub mean_end_point_left: [f64; 3],
    pub held_out: Vec<[f64; 7]>,
}

pub fn hotstab_model() -> Model {
    Model::from_json(include_str!("../data/hotstab_model.json")).expect("fixture model")
}

pub fn hotstab_message() -> HsmmModel {
    HsmmModel::from(&hotstab_model())
}

pub fn hotstab_check() -> Check {
    serde_json::from_str(include_str!("../data/hotstab_check.json")).expect("fixture check")
}

/// A controller with `params`, started at `now`.
pub fn controller(params: &RemoteParams, now: Nanos) -> RemoteController {
    RemoteController::new(params.validate().expect("valid params"), now).expect("controller")
}

/// Everything a run produced, in order.
#[derive(Debug, Default)]
pub struct Trace {
    pub commands: Vec<(Nanos, Command)>,
    pub statuses: Vec<Status>,
}

/// Polls the controller at `now` and records what comes out.
pub fn poll(c: &mut RemoteController, now: Nanos, trace: &mut Trace) -> Option<Command> {
    let cmd = c.poll_command(now);
    // The autonomous motion's plan, made at once here (the node makes it on a
    // thread; the arm brakes meanwhile): the next tick follows it.
    c.plan_pending(now);
    if let Some(cmd) = &cmd {
        trace.commands.push((now, cmd.clone()));
    }
    while let Some(s) = c.poll_status(now) {
        trace.statuses.push(s);
    }
    while c.poll_event().is_some() {}
    // The teleop goal belief, run at once here (the node runs it on a thread).
    if let Some(job) = c.take_belief_job() {
        c.handle_belief(Some(job.run()));
    }
    cmd
}

/// A small valid model over the left arm: a chain near the neutral pose that
/// branches into two end states.
pub fn small_model(revision: u64) -> Model {
    let k = 4;
    let mut transitions = DMatrix::zeros(k, k);
    transitions[(0, 1)] = 1.0;
    transitions[(1, 2)] = 0.5;
    transitions[(1, 3)] = 0.5;
    let offsets = [
        [0.0; 7],
        [0.1, -0.05, 0.0, 0.05, 0.0, 0.0, 0.0],
        [0.2, -0.1, 0.1, 0.1, 0.0, -0.05, 0.0],
        [0.2, 0.0, -0.1, 0.0, 0.1, 0.05, 0.1],
    ];
    Model {
        model_id: "small".into(),
        revision,
        dimension_names: left_names(),
        dt: 0.01,
        lambda: 0.1,
        gamma: 1e-4,
        priors: vec![0.25; k],
        initial: vec![1.0, 0.0, 0.0, 0.0],
        means: offsets
            .iter()
            .map(|o| DVector::from_fn(7, |i, _| NEUTRAL[i] + o[i]))
            .collect(),
        covariances: (0..k).map(|_| DMatrix::identity(7, 7) * 1e-3).collect(),
        transitions,
        end_probabilities: vec![0.0, 0.0, 1.0, 1.0],
        duration_counts: vec![2; k],
        duration_means: vec![30.0, 40.0, 100.0, 100.0],
        duration_variances: vec![25.0; k],
        goal_names: Vec::new(),
        statistics: None,
    }
}
