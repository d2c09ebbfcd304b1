//! Picking the operator arm's joints out of a `sensor_msgs/JointState` by name.
//!
//! Baxter publishes every joint of the robot, in no fixed order
//! (`shared/notes/baxter.md`), so joints are looked up by name. A message that
//! cannot give every operator joint a finite position is dropped whole, with the
//! reason, and never reaches the learner.

use std::fmt;

use msgs::JointState;

/// Why a joint state was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DropReason {
    /// An operator joint is not in `name`.
    MissingJoint,
    /// An operator joint appears twice in `name`.
    DuplicateJoint,
    /// `position` is not as long as `name`, or `velocity` is neither empty nor as
    /// long as `name`.
    LengthMismatch,
    /// An operator joint's position or velocity is NaN or infinite.
    NotFinite,
    /// The stamp is not later than the previous joint state's (out of order or
    /// repeated).
    StaleStamp,
    /// The stamp is malformed (`nanosec ≥ 10⁹`) or further from the node's clock
    /// than `max_stamp_skew`.
    BadStamp,
}

impl DropReason {
    /// Every reason, for reports.
    pub const ALL: [DropReason; 6] = [
        DropReason::MissingJoint,
        DropReason::DuplicateJoint,
        DropReason::LengthMismatch,
        DropReason::NotFinite,
        DropReason::StaleStamp,
        DropReason::BadStamp,
    ];

    /// Index into per-reason counters.
    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for DropReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DropReason::MissingJoint => "an operator joint is missing",
            DropReason::DuplicateJoint => "an operator joint is named twice",
            DropReason::LengthMismatch => "the arrays differ in length from name",
            DropReason::NotFinite => "a position or velocity is NaN or infinite",
            DropReason::StaleStamp => "the stamp is not later than the previous one",
            DropReason::BadStamp => "the stamp is malformed or too far from the node's clock",
        })
    }
}

/// A dropped message: the reason and, where there is one, the joint.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dropped {
    /// Why it was dropped.
    pub reason: DropReason,
    /// The joint concerned, or the array lengths, for the warning.
    pub detail: String,
}

/// Picks the configured joints; remembers where they were in the last message
/// so that a fixed order costs one comparison per joint.
#[derive(Debug, Clone)]
pub struct JointPicker {
    joints: Vec<String>,
    /// Index of each operator joint in the last message's `name`.
    cache: Vec<usize>,
}

impl JointPicker {
    /// A picker for `joints`, in the model's order.
    pub fn new(joints: Vec<String>) -> Self {
        let cache = vec![usize::MAX; joints.len()];
        Self { joints, cache }
    }

    /// The operator joints.
    pub fn joints(&self) -> &[String] {
        &self.joints
    }

    /// Fills `positions` (and `velocities`, emptied when the message has none) in
    /// the model's joint order.
    pub fn pick(
        &mut self,
        msg: &JointState,
        positions: &mut Vec<f64>,
        velocities: &mut Vec<f64>,
    ) -> Result<(), Dropped> {
        let n = msg.name.len();
        if msg.position.len() != n || !(msg.velocity.is_empty() || msg.velocity.len() == n) {
            return Err(Dropped {
                reason: DropReason::LengthMismatch,
                detail: format!(
                    "{n} names, {} positions, {} velocities",
                    msg.position.len(),
                    msg.velocity.len()
                ),
            });
        }
        positions.clear();
        velocities.clear();
        for (k, joint) in self.joints.iter().enumerate() {
            let cached = self.cache[k];
            let index = if msg.name.get(cached) == Some(joint) {
                cached
            } else {
                let found = msg.name.iter().position(|x| x == joint);
                let Some(i) = found else {
                    return Err(Dropped {
                        reason: DropReason::MissingJoint,
                        detail: joint.clone(),
                    });
                };
                self.cache[k] = i;
                i
            };
            // A repeated name makes the message ambiguous.
            if msg.name[index + 1..].contains(joint) || msg.name[..index].contains(joint) {
                return Err(Dropped {
                    reason: DropReason::DuplicateJoint,
                    detail: joint.clone(),
                });
            }
            let p = msg.position[index];
            let v = msg.velocity.get(index).copied().unwrap_or(0.0);
            if !p.is_finite() || !v.is_finite() {
                return Err(Dropped {
                    reason: DropReason::NotFinite,
                    detail: format!("{joint} (position {p}, velocity {v})"),
                });
            }
            positions.push(p);
            if !msg.velocity.is_empty() {
                velocities.push(v);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(names: &[&str], position: Vec<f64>, velocity: Vec<f64>) -> JointState {
        JointState {
            name: names.iter().map(|s| s.to_string()).collect(),
            position,
            velocity,
            ..Default::default()
        }
    }

    fn reason(p: &mut JointPicker, m: &JointState) -> Option<DropReason> {
        p.pick(m, &mut Vec::new(), &mut Vec::new())
            .err()
            .map(|d| d.reason)
    }

    #[test]
    fn picks_by_name_in_any_order() {
        let mut p = JointPicker::new(vec!["a".into(), "b".into()]);
        let (mut q, mut v) = (Vec::new(), Vec::new());
        p.pick(
            &msg(&["x", "b", "a"], vec![9.0, 2.0, 1.0], vec![]),
            &mut q,
            &mut v,
        )
        .unwrap();
        assert_eq!((q.clone(), v.clone()), (vec![1.0, 2.0], vec![]));
        p.pick(
            &msg(&["a", "b"], vec![3.0, 4.0], vec![0.3, 0.4]),
            &mut q,
            &mut v,
        )
        .unwrap();
        assert_eq!((q, v), (vec![3.0, 4.0], vec![0.3, 0.4]));
    }

    #[test]
    fn drops_with_a_reason() {
        let mut p = JointPicker::new(vec!["a".into(), "b".into()]);
        let r = |p: &mut JointPicker, m| reason(p, &m);
        assert_eq!(
            r(&mut p, msg(&["a"], vec![1.0], vec![])),
            Some(DropReason::MissingJoint)
        );
        assert_eq!(
            r(&mut p, msg(&["a", "b", "a"], vec![1.0; 3], vec![])),
            Some(DropReason::DuplicateJoint)
        );
        assert_eq!(
            r(&mut p, msg(&["a", "b"], vec![1.0], vec![])),
            Some(DropReason::LengthMismatch)
        );
        assert_eq!(
            r(&mut p, msg(&["a", "b"], vec![1.0, 2.0], vec![1.0])),
            Some(DropReason::LengthMismatch)
        );
        assert_eq!(
            r(&mut p, msg(&["a", "b"], vec![1.0, f64::NAN], vec![])),
            Some(DropReason::NotFinite)
        );
        assert_eq!(
            r(
                &mut p,
                msg(&["a", "b"], vec![1.0, 2.0], vec![f64::INFINITY, 0.0])
            ),
            Some(DropReason::NotFinite)
        );
        // Other joints may be anything.
        assert_eq!(
            r(
                &mut p,
                msg(&["a", "b", "c"], vec![1.0, 2.0, f64::NAN], vec![])
            ),
            None
        );
    }
}
