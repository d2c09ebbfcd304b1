//! Markers (`visualization_msgs/MarkerArray`) that show a learned HSMM over
//! Baxter's arm, and the remote's plan, for RViz or Foxglove. Pure: a model (or a
//! plan) and a stamp in, a message out; the nodes publish it.
//!
//! # Layout
//! - [`arm`]: the model's dimensions as the joints of one arm, and the tool
//!   position of a joint vector (forward kinematics) with its covariance
//!   propagated by the position Jacobian, `Σ_p = J Σ_q Jᵀ`.
//! - [`model`]: [`ModelMarkers`], one revision of a model as ellipsoids (one per
//!   state), labels and transition arrows; removes what a smaller model no longer
//!   has with `DELETEALL`.
//! - [`plan`]: [`PlanMarkers`], the remote's reference path, current state and
//!   goals with their probabilities.
//! - [`style`]: colours and sizes.
//!
//! # Bounds
//! A model draws at most [`MarkerSettings::max_states`] states (the most
//! visited, by prior) and [`MarkerSettings::max_arrows`] transitions (the most
//! probable); a path at most [`MarkerSettings::max_path_points`] points (evenly
//! decimated, the ends kept). A message is then at most
//! `1 + 2·max_states + max_arrows` markers (plus the plan's few).

pub mod arm;
pub mod model;
pub mod plan;
pub mod style;

pub use arm::{ArmError, ArmMap, ToolGaussian};
pub use model::ModelMarkers;
pub use plan::{Goal, Plan, PlanMarkers};
pub use style::Kind;

/// What every marker builder needs: frame and bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerSettings {
    /// `header.frame_id` of every marker: the robot's base frame (Baxter's
    /// `base`).
    pub frame_id: String,
    /// Most states drawn.
    pub max_states: usize,
    /// Most transition arrows drawn.
    pub max_arrows: usize,
    /// Most points of a path.
    pub max_path_points: usize,
    /// The ellipsoid's half-axes are this many standard deviations (1: the 1-σ
    /// ellipsoid).
    pub sigmas: f64,
}

impl Default for MarkerSettings {
    fn default() -> Self {
        Self {
            frame_id: "base".into(),
            max_states: 64,
            max_arrows: 128,
            max_path_points: 200,
            sigmas: 2.0,
        }
    }
}

/// Evenly spaced indices of at most `max` (≥ 2) of `0..n`, first and last kept.
pub fn decimate(n: usize, max: usize) -> Vec<usize> {
    let max = max.max(2);
    if n <= max {
        return (0..n).collect();
    }
    // round(k·(n−1)/(max−1)), k = 0 … max−1: strictly increasing since n > max.
    (0..max)
        .map(|k| (k * (n - 1) + (max - 1) / 2) / (max - 1))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_the_ends_and_the_bound() {
        assert_eq!(decimate(3, 200), vec![0, 1, 2]);
        let d = decimate(1001, 5);
        assert_eq!(d, vec![0, 250, 500, 750, 1000]);
        let d = decimate(10_000, 200);
        assert_eq!(d.len(), 200);
        assert_eq!((d[0], d[199]), (0, 9_999));
        assert!(d.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(decimate(0, 10), Vec::<usize>::new());
    }
}
