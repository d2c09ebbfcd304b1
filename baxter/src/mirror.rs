//! Left ↔ right mirroring.
//!
//! Baxter's arms are mirror images of each other in the `base` frame's `x–z`
//! plane: joint angles `(s0, s1, e0, e1, w0, w1, w2)` of one arm and
//! `(−s0, s1, −e0, e1, −w0, w1, −w2)` of the other put the gripper tips at
//! mirrored points (`y → −y`). Velocities mirror the same way. The flipped joints
//! (`s0, e0, w0, w2`) have limits symmetric about zero, so a configuration within
//! the limits stays within them (source: `shared/notes/baxter.md`).

use crate::joints::{Arm, JointVector, JOINT_COUNT};

/// The sign each joint gets under mirroring, `s0 … w2`.
pub const MIRROR_SIGNS: JointVector = [-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0];

/// The other arm's joint values (positions or velocities) for the mirrored motion.
/// Mirroring twice gives back `q`.
pub fn mirror_joints(q: &JointVector) -> JointVector {
    let mut out = [0.0; JOINT_COUNT];
    for ((o, x), s) in out.iter_mut().zip(q).zip(MIRROR_SIGNS) {
        *o = s * x;
    }
    out
}

/// Why [`mirror_model`] refused a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MirrorError {
    /// The model's dimensions are not exactly one arm's joints `s0 … w2`.
    #[error("the model's dimensions {found:?} are not one arm's joints (left_s0 … left_w2 or right_s0 … right_w2, in that order)")]
    NotAnArm {
        /// The model's dimension names.
        found: Vec<String>,
    },
    /// Mapping failed (cannot happen for a valid model: the mirror is orthogonal).
    #[error(transparent)]
    Map(#[from] hsmm::MapError),
}

/// The mirror from `from`'s joints to the other arm's as an affine map
/// `x ↦ Mx + b`: `M = diag(−1, 1, −1, 1, −1, 1, −1)`, `b = 0`, output dimensions
/// named after the other arm's joints. Applied to a model (`hsmm::Model::map`) it
/// gives `μ' = Mμ`, `Σ' = MΣMᵀ` (the same correlations with flipped signs); applied
/// to a point or velocity it is [`mirror_joints`].
pub fn mirror_map(from: Arm) -> hsmm::LinearMap {
    hsmm::LinearMap::diagonal(&MIRROR_SIGNS, from.other().joint_name_strings())
        .expect("a 7×7 diagonal of ±1 with 7 names is a well-formed map")
}

/// A model learned on one arm, mirrored onto the other. The arm is recognised from
/// the model's dimension names, which must be that arm's seven joints in order.
pub fn mirror_model(model: &hsmm::Model) -> Result<hsmm::Model, MirrorError> {
    let from = Arm::BOTH
        .into_iter()
        .find(|arm| {
            model
                .dimension_names
                .iter()
                .map(String::as_str)
                .eq(arm.joint_names())
        })
        .ok_or_else(|| MirrorError::NotAnArm {
            found: model.dimension_names.clone(),
        })?;
    Ok(model.map(&mirror_map(from))?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::joints::{within_limits, POSITION_LIMITS};
    use proptest::prelude::*;

    fn within_limits_strategy() -> impl Strategy<Value = JointVector> {
        let [a, b, c, d, e, f, g] = POSITION_LIMITS.map(|l| l.lower..=l.upper);
        (a, b, c, d, e, f, g).prop_map(|(a, b, c, d, e, f, g)| [a, b, c, d, e, f, g])
    }

    #[test]
    fn signs_flip_the_roll_joints() {
        let q = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
        assert_eq!(mirror_joints(&q), [-1.0, 2.0, -3.0, 4.0, -5.0, 6.0, -7.0]);
    }

    #[test]
    fn the_map_is_the_joint_mirror_and_renames() {
        let map = mirror_map(Arm::Left);
        assert_eq!(map.output_names, Arm::Right.joint_name_strings());
        let q = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.7];
        assert_eq!(map.apply_point(&q), mirror_joints(&q).to_vec());
        assert_eq!(
            mirror_map(Arm::Right).output_names,
            Arm::Left.joint_name_strings()
        );
    }

    proptest! {
        #[test]
        fn mirroring_twice_is_identity_and_keeps_limits(q in within_limits_strategy()) {
            let m = mirror_joints(&q);
            prop_assert!(within_limits(&m));
            prop_assert_eq!(mirror_joints(&m), q);
            let back = mirror_map(Arm::Right).apply_point(&mirror_map(Arm::Left).apply_point(&q));
            prop_assert_eq!(back, q.to_vec());
        }
    }
}
