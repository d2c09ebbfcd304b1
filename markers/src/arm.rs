//! A model's dimensions as the joints of one of Baxter's arms, and a state's
//! Gaussian carried into the tool's position.
//!
//! A state `i` of the model is `N(μ_i, Σ_i)` over the joint angles `q`. Its tool
//! position is `p = f(q)`, the forward kinematics of the gripper tip
//! (`baxter::tip_position`); to first order about the mean (the linearisation of
//! an extended Kalman filter),
//!
//! `p ~ N(f(μ_i), J Σ_i Jᵀ)`, `J = ∂f/∂q (μ_i)` (`baxter::tip_position_jacobian`).
//!
//! The ellipsoid of `Σ_p = J Σ_i Jᵀ` has the eigenvectors of `Σ_p` as its axes and
//! `√λ` as its standard deviations along them.

use baxter::{Arm, JointVector, JOINT_COUNT};
use nalgebra::{DMatrix, DVector, Matrix3, Point3, Rotation3, SymmetricEigen, UnitQuaternion};
use thiserror::Error;

/// Why a model cannot be drawn over an arm.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ArmError {
    /// Not 7 dimensions.
    #[error("the model has {0} dimensions; markers need the 7 joints of one arm")]
    Dimension(usize),
    /// A dimension that is not a Baxter joint name.
    #[error("dimension {0:?} is not a Baxter joint (left_s0 … right_w2)")]
    NotAJoint(String),
    /// Joints of both arms, or one joint twice.
    #[error("dimension {0:?}: the dimensions must be the 7 joints of one arm, each once")]
    Mixed(String),
}

/// Where each joint `s0 … w2` of an arm is among the model's dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArmMap {
    /// The arm.
    pub arm: Arm,
    /// `index[j]`: the model dimension of joint `j`.
    pub index: [usize; JOINT_COUNT],
}

/// A state's Gaussian in tool-position space (the `base` frame, metres).
#[derive(Debug, Clone, PartialEq)]
pub struct ToolGaussian {
    /// `f(μ)`, the tip position of the mean.
    pub centre: Point3<f64>,
    /// `J Σ Jᵀ`, m².
    pub covariance: Matrix3<f64>,
    /// Standard deviations along the axes, m (`√λ`, eigenvalues clamped at 0).
    pub std_devs: [f64; 3],
    /// Rotation whose columns are the axes (a right-handed eigenbasis).
    pub orientation: UnitQuaternion<f64>,
}

impl ArmMap {
    /// From the model's dimension names (any order of one arm's joints).
    pub fn from_names<S: AsRef<str>>(names: &[S]) -> Result<ArmMap, ArmError> {
        if names.len() != JOINT_COUNT {
            return Err(ArmError::Dimension(names.len()));
        }
        let mut arm = None;
        let mut index = [usize::MAX; JOINT_COUNT];
        for (d, name) in names.iter().enumerate() {
            let name = name.as_ref();
            let (a, joint) =
                Arm::parse_joint_name(name).ok_or_else(|| ArmError::NotAJoint(name.into()))?;
            if *arm.get_or_insert(a) != a || index[joint.index()] != usize::MAX {
                return Err(ArmError::Mixed(name.into()));
            }
            index[joint.index()] = d;
        }
        Ok(ArmMap {
            arm: arm.unwrap_or(Arm::Left),
            index,
        })
    }

    /// The same joints drawn on another arm (the remote's, when the operator's
    /// model is mirrored onto it: the caller maps the values).
    pub fn on(self, arm: Arm) -> ArmMap {
        ArmMap { arm, ..self }
    }

    /// A model-ordered vector as joint angles `s0 … w2`.
    pub fn joints(&self, x: &[f64]) -> JointVector {
        let mut q = [0.0; JOINT_COUNT];
        for (qj, &d) in q.iter_mut().zip(&self.index) {
            *qj = x[d];
        }
        q
    }

    /// The tip position of a model-ordered vector.
    pub fn tip(&self, x: &[f64]) -> Point3<f64> {
        baxter::tip_position(self.arm, &self.joints(x))
    }

    /// The Gaussian `N(μ, Σ)` of joint angles (model order) in tool position.
    pub fn tool_gaussian(&self, mean: &DVector<f64>, covariance: &DMatrix<f64>) -> ToolGaussian {
        let q = self.joints(mean.as_slice());
        let centre = baxter::tip_position(self.arm, &q);
        // J over the model's dimensions: column index[j] is joint j's.
        let jq = baxter::tip_position_jacobian(self.arm, &q);
        let mut j = DMatrix::<f64>::zeros(3, mean.len());
        for (col, &d) in self.index.iter().enumerate() {
            j.set_column(d, &jq.column(col));
        }
        let s = &j * covariance * j.transpose();
        // Symmetrised against rounding before the decomposition.
        let s = Matrix3::from_fn(|r, c| 0.5 * (s[(r, c)] + s[(c, r)]));
        let (std_devs, orientation) = axes(&s);
        ToolGaussian {
            centre,
            covariance: s,
            std_devs,
            orientation,
        }
    }
}

/// Standard deviations and the rotation of a 3×3 covariance's axes.
pub fn axes(s: &Matrix3<f64>) -> ([f64; 3], UnitQuaternion<f64>) {
    let eig = SymmetricEigen::new(*s);
    let mut v = eig.eigenvectors;
    if v.determinant() < 0.0 {
        v.set_column(2, &(-v.column(2)));
    }
    let std = [0, 1, 2].map(|k| eig.eigenvalues[k].max(0.0).sqrt());
    let rotation = Rotation3::from_matrix_unchecked(v);
    (std, UnitQuaternion::from_rotation_matrix(&rotation))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_in_any_order_of_one_arm() {
        let mut names = Arm::Right.joint_name_strings();
        names.swap(0, 6);
        let m = ArmMap::from_names(&names).unwrap();
        assert_eq!(m.arm, Arm::Right);
        assert_eq!(m.index[0], 6);
        assert_eq!(m.index[6], 0);
        assert_eq!(
            m.joints(&[6.0, 1.0, 2.0, 3.0, 4.0, 5.0, 0.0]),
            [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        );
        let mut mixed = Arm::Left.joint_name_strings();
        mixed[3] = "right_e1".into();
        assert!(matches!(
            ArmMap::from_names(&mixed),
            Err(ArmError::Mixed(_))
        ));
        mixed[3] = "left_s0".into();
        assert!(matches!(
            ArmMap::from_names(&mixed),
            Err(ArmError::Mixed(_))
        ));
        mixed[3] = "x".into();
        assert!(matches!(
            ArmMap::from_names(&mixed),
            Err(ArmError::NotAJoint(_))
        ));
        assert_eq!(ArmMap::from_names(&["a"]), Err(ArmError::Dimension(1)));
    }

    #[test]
    fn axes_rebuild_the_covariance() {
        let a = Matrix3::new(3.0, 1.0, 0.5, 1.0, 2.0, 0.2, 0.5, 0.2, 1.0);
        let (std, r) = axes(&a);
        let rm = r.to_rotation_matrix();
        let d = Matrix3::from_diagonal(&nalgebra::Vector3::from(std.map(|s| s * s)));
        let back = rm.matrix() * d * rm.matrix().transpose();
        assert!((back - a).norm() < 1e-12, "{back}");
        assert!((rm.matrix().determinant() - 1.0).abs() < 1e-12);
    }
}
