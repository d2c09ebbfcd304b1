//! A whole demonstration at once: `trajectory_msgs/JointTrajectory` on
//! `/operator/demonstration`, the `ros2 topic pub --once` way.
//!
//! A message is checked whole before any of it is learned: its joints must be
//! exactly the operator joints (any order), every point must have one finite
//! position per joint (velocities, accelerations and efforts empty or one per
//! joint, finite), and `time_from_start` must increase strictly. The points are
//! then resampled by `time_from_start` onto `t₀ + n·dt` like joint states
//! ([`crate::resample`]).
//!
//! Users repeat the message (`ros2 topic pub -t 3`, since `--once` loses it about
//! one time in three: `shared/notes/ros2-wire.md`); a message with the same stamp and
//! the same content as one taken within the repeat window is the same
//! demonstration and is taken once ([`RepeatFilter`]).

use std::collections::VecDeque;
use std::hash::{DefaultHasher, Hash, Hasher};

use msgs::{JointTrajectory, Time};
use thiserror::Error;

use crate::resample::Resampler;

/// A trajectory longer than this many steps of `dt` is refused (at 10 ms, 2.7 h).
pub const MAX_STEPS: i64 = 1_000_000;

/// Why a trajectory was rejected. Nothing of it was learned.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrajectoryError {
    /// No points at all.
    #[error("it has no points")]
    NoPoints,
    /// A joint name that is not an operator joint.
    #[error("joint {0:?} is not an operator joint")]
    UnknownJoint(String),
    /// An operator joint that is not in `joint_names`.
    #[error("operator joint {0:?} is missing from joint_names")]
    MissingJoint(String),
    /// A joint named twice.
    #[error("joint {0:?} is named twice")]
    DuplicateJoint(String),
    /// An array of a point with the wrong length.
    #[error("point {point}: {field} has {found} values, expected {expected}")]
    PointLength {
        /// The point, by index.
        point: usize,
        /// The array (`positions`, `velocities`, …).
        field: &'static str,
        /// Its number of values.
        found: usize,
        /// The number of joints.
        expected: usize,
    },
    /// NaN or infinity in a point.
    #[error("point {point}: {field} of {joint} is {value}")]
    NotFinite {
        /// The point, by index.
        point: usize,
        /// The array (`positions`, `velocities`, …).
        field: &'static str,
        /// The joint.
        joint: String,
        /// The value.
        value: f64,
    },
    /// `time_from_start` not later than the previous point's.
    #[error("point {point}: time_from_start {ns} ns is not later than the previous point's")]
    TimeNotIncreasing {
        /// The point, by index.
        point: usize,
        /// Its `time_from_start`, ns.
        ns: i64,
    },
    /// Absurdly long.
    #[error("it lasts {steps} steps of dt, more than the limit of {MAX_STEPS}")]
    TooLong {
        /// Its length in steps of `dt`.
        steps: i64,
    },
    /// A streaming demonstration is being recorded.
    #[error(
        "a demonstration is being recorded from the joint states; send it again after it ends"
    )]
    Busy,
}

impl TrajectoryError {
    /// A short name of the kind of problem, for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            TrajectoryError::NoPoints => "no_points",
            TrajectoryError::UnknownJoint(_) => "unknown_joint",
            TrajectoryError::MissingJoint(_) => "missing_joint",
            TrajectoryError::DuplicateJoint(_) => "duplicate_joint",
            TrajectoryError::PointLength { .. } => "point_length",
            TrajectoryError::NotFinite { .. } => "not_finite",
            TrajectoryError::TimeNotIncreasing { .. } => "time_not_increasing",
            TrajectoryError::TooLong { .. } => "too_long",
            TrajectoryError::Busy => "busy",
        }
    }
}

/// A trajectory that passed every check.
#[derive(Debug)]
pub struct Checked<'a> {
    msg: &'a JointTrajectory,
    /// For each operator joint, its index in the message's `joint_names`.
    order: Vec<usize>,
}

/// Checks `msg` against the operator `joints` and the grid step.
pub fn check<'a>(
    msg: &'a JointTrajectory,
    joints: &[String],
    dt_ns: i64,
) -> Result<Checked<'a>, TrajectoryError> {
    if msg.points.is_empty() {
        return Err(TrajectoryError::NoPoints);
    }
    for (i, name) in msg.joint_names.iter().enumerate() {
        if !joints.contains(name) {
            return Err(TrajectoryError::UnknownJoint(name.clone()));
        }
        if msg.joint_names[..i].contains(name) {
            return Err(TrajectoryError::DuplicateJoint(name.clone()));
        }
    }
    let order = joints
        .iter()
        .map(|j| {
            msg.joint_names
                .iter()
                .position(|n| n == j)
                .ok_or_else(|| TrajectoryError::MissingJoint(j.clone()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let n = msg.joint_names.len();
    let mut prev: Option<i64> = None;
    for (p, point) in msg.points.iter().enumerate() {
        let arrays = [
            ("positions", &point.positions, false),
            ("velocities", &point.velocities, true),
            ("accelerations", &point.accelerations, true),
            ("effort", &point.effort, true),
        ];
        for (field, values, may_be_empty) in arrays {
            if values.len() != n && !(may_be_empty && values.is_empty()) {
                return Err(TrajectoryError::PointLength {
                    point: p,
                    field,
                    found: values.len(),
                    expected: n,
                });
            }
            if let Some((j, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(TrajectoryError::NotFinite {
                    point: p,
                    field,
                    joint: msg.joint_names[j].clone(),
                    value,
                });
            }
        }
        let t = point.time_from_start.to_nanos();
        if let Some(before) = prev {
            if t <= before {
                return Err(TrajectoryError::TimeNotIncreasing { point: p, ns: t });
            }
        }
        prev = Some(t);
    }
    let first = msg.points[0].time_from_start.to_nanos();
    let steps = (prev.unwrap_or(first) - first) / dt_ns;
    if steps > MAX_STEPS {
        return Err(TrajectoryError::TooLong { steps });
    }
    Ok(Checked { msg, order })
}

impl Checked<'_> {
    /// Resamples the points by `time_from_start` onto steps of `dt_ns`, calling
    /// `emit(grid time, sample)` with each grid sample in the operator joints' order;
    /// returns the count.
    pub fn resample(&self, dt_ns: i64, mut emit: impl FnMut(i64, &[f64])) -> u64 {
        let mut r = Resampler::new(dt_ns, self.order.len());
        let mut q = vec![0.0; self.order.len()];
        for point in &self.msg.points {
            for (slot, &i) in q.iter_mut().zip(&self.order) {
                *slot = point.positions[i];
            }
            r.push(point.time_from_start.to_nanos(), &q, &mut emit);
        }
        r.emitted()
    }

    /// Number of points.
    pub fn points(&self) -> usize {
        self.msg.points.len()
    }
}

/// Whether a trajectory is a stored copy rather than a message sent to this node:
/// a transient-local writer (`ros2 topic pub` on Humble) keeps its last sample, and
/// RustDDS hands it even to a volatile reader that joins later, so a node restarted
/// while such a publisher lives would learn the demonstration again. A trajectory
/// written (`written_ns`: the DDS source timestamp if the middleware gives one,
/// else the header stamp; ns since the epoch, 0 = unknown) before the node started
/// (`started_ns`, same clock) is such a copy.
pub fn is_history(written_ns: i64, started_ns: i64) -> bool {
    written_ns != 0 && written_ns < started_ns
}

/// A hash of the whole message (stamp, names, every number's bits).
pub fn fingerprint(msg: &JointTrajectory) -> u64 {
    let mut h = DefaultHasher::new();
    msg.header.stamp.hash(&mut h);
    msg.header.frame_id.hash(&mut h);
    msg.joint_names.hash(&mut h);
    msg.points.len().hash(&mut h);
    for p in &msg.points {
        for values in [&p.positions, &p.velocities, &p.accelerations, &p.effort] {
            values.len().hash(&mut h);
            for v in values {
                v.to_bits().hash(&mut h);
            }
        }
        p.time_from_start.hash(&mut h);
    }
    h.finish()
}

/// Remembers the trajectories taken within the last `window_ns` of monotonic time.
#[derive(Debug, Clone)]
pub struct RepeatFilter {
    window_ns: u64,
    recent: VecDeque<(u64, Time, u64)>,
}

/// At most this many recent trajectories are remembered.
const REMEMBERED: usize = 16;

impl RepeatFilter {
    /// A filter that takes a trajectory seen again within `window_ns` for a repeat.
    pub fn new(window_ns: u64) -> Self {
        Self {
            window_ns,
            recent: VecDeque::new(),
        }
    }

    /// Whether `msg` repeats one seen within the window before `now`. A repeat
    /// renews the window, so a publisher that repeats a message forever
    /// (`ros2 topic pub` at 1 Hz) gives one demonstration, not one per window.
    pub fn is_repeat(&mut self, now: u64, msg: &JointTrajectory) -> bool {
        self.recent
            .retain(|(at, _, _)| now.saturating_sub(*at) <= self.window_ns);
        let f = fingerprint(msg);
        match self
            .recent
            .iter_mut()
            .find(|(_, stamp, g)| *stamp == msg.header.stamp && *g == f)
        {
            Some(entry) => {
                entry.0 = now;
                true
            }
            None => false,
        }
    }

    /// Records that `msg` was taken at `now`.
    pub fn remember(&mut self, now: u64, msg: &JointTrajectory) {
        if self.recent.len() == REMEMBERED {
            self.recent.pop_front();
        }
        self.recent
            .push_back((now, msg.header.stamp, fingerprint(msg)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::{Duration, JointTrajectoryPoint};

    fn joints() -> Vec<String> {
        vec!["a".into(), "b".into()]
    }

    fn traj(names: &[&str], points: &[(f64, [f64; 2])]) -> JointTrajectory {
        JointTrajectory {
            joint_names: names.iter().map(|s| s.to_string()).collect(),
            points: points
                .iter()
                .map(|&(t, q)| JointTrajectoryPoint {
                    positions: q.to_vec(),
                    time_from_start: Duration::from_secs_f64(t).unwrap(),
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn resamples_in_operator_order() {
        // Names reversed; 0.25 s apart onto 0.1 s: 0, 0.1, 0.2, … 0.5.
        let m = traj(
            &["b", "a"],
            &[(0.0, [0.0, 0.0]), (0.25, [2.5, -2.5]), (0.5, [0.0, 0.0])],
        );
        let c = check(&m, &joints(), 100_000_000).unwrap();
        let mut out = Vec::new();
        let n = c.resample(100_000_000, |_, q| out.push(q.to_vec()));
        assert_eq!(n, 6);
        assert_eq!(out[1], vec![-1.0, 1.0]);
        assert_eq!(out[5], vec![0.0, 0.0]);
    }

    #[test]
    fn rejects_malformed_messages_whole() {
        let ok = [(0.0, [0.0, 0.0]), (0.1, [1.0, 1.0])];
        let dt = 10_000_000;
        let kind = |m: &JointTrajectory| check(m, &joints(), dt).err().map(|e| e.kind());
        assert_eq!(kind(&traj(&["a", "b"], &[])), Some("no_points"));
        assert_eq!(kind(&traj(&["a", "c"], &ok)), Some("unknown_joint"));
        assert_eq!(kind(&traj(&["a", "a"], &ok)), Some("duplicate_joint"));
        let mut m = traj(&["a"], &[(0.0, [0.0, 0.0])]);
        m.points[0].positions.pop();
        assert_eq!(kind(&m), Some("missing_joint"));
        let mut m = traj(&["a", "b"], &ok);
        m.points[1].positions.push(0.0);
        assert_eq!(kind(&m), Some("point_length"));
        let mut m = traj(&["a", "b"], &ok);
        m.points[1].velocities = vec![0.0];
        assert_eq!(kind(&m), Some("point_length"));
        let mut m = traj(&["a", "b"], &ok);
        m.points[1].positions[1] = f64::NAN;
        assert_eq!(kind(&m), Some("not_finite"));
        let mut m = traj(&["a", "b"], &ok);
        m.points[0].velocities = vec![0.0, f64::INFINITY];
        assert_eq!(kind(&m), Some("not_finite"));
        assert_eq!(
            kind(&traj(&["a", "b"], &[(0.1, [0.0, 0.0]), (0.1, [1.0, 1.0])])),
            Some("time_not_increasing")
        );
        assert_eq!(
            kind(&traj(&["a", "b"], &[(0.2, [0.0, 0.0]), (0.1, [1.0, 1.0])])),
            Some("time_not_increasing")
        );
        assert_eq!(
            kind(&traj(&["a", "b"], &[(0.0, [0.0, 0.0]), (1e6, [1.0, 1.0])])),
            Some("too_long")
        );
        assert_eq!(kind(&traj(&["b", "a"], &ok)), None);
    }

    #[test]
    fn repeats_are_recognised_within_the_window() {
        let mut f = RepeatFilter::new(1000);
        let m = traj(&["a", "b"], &[(0.0, [0.0, 0.0]), (0.1, [1.0, 1.0])]);
        assert!(!f.is_repeat(0, &m));
        f.remember(0, &m);
        assert!(f.is_repeat(500, &m));
        let mut other = m.clone();
        other.header.stamp.nanosec += 1;
        assert!(!f.is_repeat(500, &other));
        let mut other = m.clone();
        other.points[1].positions[0] = 1.0 + 1e-15;
        assert!(!f.is_repeat(500, &other));
        // Each repeat renews the window.
        assert!(f.is_repeat(1400, &m));
        assert!(f.is_repeat(2300, &m));
        assert!(!f.is_repeat(3301, &m));
    }

    #[test]
    fn history_is_what_was_written_before_the_start() {
        assert!(is_history(99, 100));
        assert!(!is_history(100, 100));
        assert!(!is_history(0, 100));
    }
}
