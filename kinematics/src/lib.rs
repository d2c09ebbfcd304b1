//! A serial arm's kinematics read from its URDF: forward kinematics of a tool,
//! the geometric Jacobian, and damped-least-squares differential IK that keeps
//! every joint within its limits and pulls the redundancy toward a rest posture.
//!
//! # Layout
//! - [`chain`]: [`Chain`], the joints from a base link to a tip link of a URDF
//!   (a file, or the `/robot_description` string), FK and Jacobian.
//! - [`ik`]: [`IkSettings`], [`Target`], one differential step
//!   ([`Chain::ik_step`], a control tick's worth) and the iterated solve
//!   ([`Chain::solve`]).
//!
//! # Why not the `k` crate
//! `k` 0.32 (openrr) is the obvious choice, but it depends on nalgebra 0.30 and
//! `urdf-rs` 0.9, while this workspace is on nalgebra 0.34: its `Isometry3` and
//! `DVector` would be another crate's types, converted at every call, and two
//! linear-algebra stacks compiled. Its IK (Jacobian pseudo-inverse) also has no
//! null-space term. So the URDF is parsed with `urdf-rs` 0.10 (openrr, the
//! parser `k` itself uses) and the chain is the few lines below.
//!
//! ```
//! let urdf = r#"<robot name="r">
//!   <link name="base"/><link name="l1"/><link name="tip"/>
//!   <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
//!     <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
//!   <joint name="t" type="fixed"><parent link="l1"/><child link="tip"/>
//!     <origin xyz="1 0 0"/></joint>
//! </robot>"#;
//! let chain = kinematics::Chain::from_urdf_str(urdf, "base", "tip").unwrap();
//! let pose = chain.forward(&[std::f64::consts::FRAC_PI_2]).unwrap();
//! assert!((pose.translation.vector - nalgebra::Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
//! ```

pub mod chain;
pub mod ik;

pub use chain::{Chain, ChainJoint, JointKind, KinematicsError};
pub use ik::{IkSettings, IkSolution, Target};
