//! Shared by the session tests: a virtual-time driver and synthetic motions.

#![allow(dead_code)]

use hsmm::Model;
use msgs::{Header, JointState, JointTrajectory, JointTrajectoryPoint, Time};
use operator_node::{Config, OperatorSession, Output, Settings, Start};

pub const SEC: u64 = 1_000_000_000;
/// Sensor time of the first joint state (an epoch stamp, as a robot sends).
pub const T0: i64 = 1_765_000_000_000_000_000;

pub fn joints() -> Vec<String> {
    baxter::Arm::Left.joint_name_strings()
}

/// λ of the session tests, pinned rather than the default: the test motion has a
/// handful of states at 0.1 rad, so a state boundary is crossed a few times, not
/// dozens (20 Hz input is interpolated linearly and lags a curved motion by a few
/// mrad, which may move a boundary crossing by a step).
pub const LAMBDA: f64 = 0.1;

/// The default settings (with [`LAMBDA`]) and some edits.
pub fn settings(edit: impl FnOnce(&mut Config)) -> Settings {
    let mut c = Config {
        lambda: LAMBDA,
        ..Config::default()
    };
    edit(&mut c);
    c.validate().expect("valid test settings")
}

/// Drives a session on virtual time and keeps every output with its time.
pub struct Driver {
    pub session: OperatorSession,
    pub now: u64,
    pub outputs: Vec<(u64, Output)>,
}

impl Driver {
    pub fn new(settings: Settings) -> Self {
        Self::start(
            settings,
            Start::Fresh {
                model_id: "test".into(),
            },
        )
    }

    pub fn start(settings: Settings, start: Start) -> Self {
        let now = 5 * SEC;
        let mut d = Self {
            session: OperatorSession::new(settings, start, now).expect("session"),
            now,
            outputs: Vec::new(),
        };
        d.drain();
        d
    }

    /// Takes every output due now.
    pub fn drain(&mut self) {
        while let Some(out) = self.session.poll_output(self.now) {
            self.outputs.push((self.now, out));
        }
    }

    /// Advances the clock to `t`, firing every timer on the way, as the binary's
    /// loop does.
    pub fn advance_to(&mut self, t: u64) {
        assert!(t >= self.now, "time goes forward");
        loop {
            self.drain();
            match self.session.poll_timeout() {
                // After a full drain nothing may be due any more.
                Some(next) if next <= self.now => {
                    panic!(
                        "poll_timeout says {next} is due at {}, poll_output gives nothing",
                        self.now
                    )
                }
                Some(next) if next <= t => self.now = next,
                _ => break,
            }
        }
        self.now = t;
        self.drain();
    }

    pub fn joint_state(&mut self, at: u64, msg: &JointState) {
        self.advance_to(at);
        self.session.handle_joint_state(self.now, msg);
        self.drain();
    }

    pub fn recording(&mut self, at: u64, on: bool) {
        self.advance_to(at);
        self.session.handle_recording(self.now, on);
        self.drain();
    }

    pub fn count(&self, what: fn(&Output) -> bool) -> usize {
        self.outputs.iter().filter(|(_, o)| what(o)).count()
    }

    pub fn publications(&self) -> Vec<(u64, Model)> {
        self.outputs
            .iter()
            .filter_map(|(t, o)| match o {
                Output::PublishModel(m) => Some((*t, (**m).clone())),
                _ => None,
            })
            .collect()
    }

    pub fn saves(&self) -> Vec<Model> {
        self.outputs
            .iter()
            .filter_map(|(_, o)| match o {
                Output::SaveModel(m) => Some((**m).clone()),
                _ => None,
            })
            .collect()
    }
}

pub fn is_publish(o: &Output) -> bool {
    matches!(o, Output::PublishModel(_))
}
pub fn is_save(o: &Output) -> bool {
    matches!(o, Output::SaveModel(_))
}
pub fn is_heartbeat(o: &Output) -> bool {
    matches!(o, Output::Heartbeat)
}
pub fn is_teleop(o: &Output) -> bool {
    matches!(o, Output::TeleopCommand(_))
}

fn min_jerk(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
}

/// A reach like the hot-stab ones: rest at A for 1 s, reach B in 2 s, rest 1 s,
/// reach C in 2 s, rest 1.5 s (7.5 s in all). `t` in seconds.
pub fn motion(t: f64) -> Vec<f64> {
    let a = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0];
    let b = [0.3, -0.2, -0.4, 1.2, 0.3, 0.8, 0.2];
    let c = [0.6, -0.5, -0.1, 1.6, 0.0, 0.4, -0.3];
    let (from, to, s) = if t < 1.0 {
        (a, a, 0.0)
    } else if t < 3.0 {
        (a, b, min_jerk((t - 1.0) / 2.0))
    } else if t < 4.0 {
        (b, b, 0.0)
    } else {
        (b, c, min_jerk((t - 4.0) / 2.0))
    };
    from.iter().zip(to).map(|(f, t)| f + s * (t - f)).collect()
}

pub const MOTION_SECONDS: f64 = 7.5;

/// A joint state of the whole robot in a fixed, non-standard order: the right arm,
/// `head_pan`, then the left arm.
pub fn joint_state(stamp_ns: i64, left: &[f64]) -> JointState {
    let mut name: Vec<String> = baxter::Arm::Right.joint_name_strings();
    name.push("head_pan".into());
    name.extend(joints());
    let mut position = vec![0.1; 8];
    position.extend_from_slice(left);
    JointState {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: String::new(),
        },
        velocity: vec![0.0; name.len()],
        effort: Vec::new(),
        name,
        position,
    }
}

/// A trajectory of `motion` sampled every `step` seconds.
pub fn trajectory(step: f64, stamp: Time) -> JointTrajectory {
    let n = (MOTION_SECONDS / step).round() as usize;
    JointTrajectory {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        joint_names: joints(),
        points: (0..=n)
            .map(|i| {
                let ns = (i as f64 * step * 1e9).round() as i64;
                JointTrajectoryPoint {
                    positions: motion(ns as f64 * 1e-9),
                    time_from_start: msgs::Duration::from_nanos(ns),
                    ..Default::default()
                }
            })
            .collect(),
    }
}

/// Sensor times (ns after `T0`) of joint states over `0..=seconds`: every
/// `period` seconds, each shifted by up to `jitter`·period (the first and last
/// exactly on the ends, so that every stream covers the same span).
pub fn stamps(seconds: f64, period: f64, jitter: f64, seed: u64) -> Vec<i64> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = (seconds / period).round() as i64;
    (0..=n)
        .map(|k| {
            let shift = if k == 0 || k == n {
                0.0
            } else {
                rng.random_range(-jitter..=jitter) * period
            };
            ((k as f64 * period + shift) * 1e9).round() as i64
        })
        .collect()
}

/// Feeds the motion at the given sensor times (ns after `T0`) inside one recording,
/// each received at `start` + its time + 1 ms.
pub fn record(d: &mut Driver, times: &[i64], start: u64) {
    d.recording(start + times[0] as u64, true);
    for &t in times {
        let q = motion((t - times[0]) as f64 * 1e-9);
        d.joint_state(start + t as u64 + 1_000_000, &joint_state(T0 + t, &q));
    }
    let end = d.now + 1_000_000;
    d.recording(end, false);
}

/// Asserts two models are equal, reporting the first differing line of their JSON
/// rather than both models.
pub fn assert_same_model(a: &Model, b: &Model, what: &str) {
    if a == b {
        return;
    }
    let (ja, jb) = (a.to_json(), b.to_json());
    let diff = ja
        .lines()
        .zip(jb.lines())
        .enumerate()
        .find(|(_, (x, y))| x != y)
        .map(|(i, (x, y))| format!("line {i}: {x:?} vs {y:?}"))
        .unwrap_or_else(|| "lengths differ".into());
    panic!("{what}: models differ at {diff}");
}
