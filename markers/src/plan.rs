//! [`PlanMarkers`]: what the remote is about to do, over its own arm.
//!
//! - `remote/path` (id 0): the generated reference from the situation to the
//!   goal as a `LINE_STRIP` of tip positions, decimated to
//!   [`MarkerSettings::max_path_points`] (left out when it has fewer than two
//!   points: RViz refuses such a strip);
//! - `remote/current` (id 0, and its label id 1): the state being tracked, a
//!   sphere at the tip position of its mean;
//! - `remote/goals` (id = state, labels id = state + 2¹⁶): each candidate goal, a
//!   sphere as opaque as it is probable, labelled with its probability.
//!
//! As for the model, an array that no longer has a marker the previous one had
//! starts with a `DELETEALL`.

use std::collections::BTreeSet;

use msgs::{Marker, MarkerArray, Point, Pose, Quaternion, Time, Vector3};

use crate::arm::ArmMap;
use crate::model::{delete_all, marker, point};
use crate::style::{self, Kind};
use crate::MarkerSettings;

/// Namespace of the reference path.
pub const NS_PATH: &str = "remote/path";
/// Namespace of the current state.
pub const NS_CURRENT: &str = "remote/current";
/// Namespace of the goals.
pub const NS_GOALS: &str = "remote/goals";

/// Diameter of the current state's and the goals' spheres, m.
const SPHERE: f64 = 0.04;

/// A candidate goal of the remote.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// Its state in the model.
    pub state: usize,
    /// The state's mean (model order).
    pub mean: Vec<f64>,
    /// Its name, `""` if none.
    pub name: String,
    /// The remote's belief that the task heads there, in `[0, 1]`.
    pub probability: f64,
}

/// What the remote plans, in the model's joint space (model order).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plan {
    /// The reference, oldest first.
    pub path: Vec<Vec<f64>>,
    /// The state being tracked and its mean.
    pub current: Option<(usize, Vec<f64>)>,
    /// The candidate goals.
    pub goals: Vec<Goal>,
}

/// Builds the plan's markers, remembering what it drew last.
#[derive(Debug, Clone)]
pub struct PlanMarkers {
    settings: MarkerSettings,
    drawn: BTreeSet<(&'static str, i32)>,
}

impl PlanMarkers {
    /// A builder that has drawn nothing yet.
    pub fn new(settings: MarkerSettings) -> Self {
        Self {
            settings,
            drawn: BTreeSet::new(),
        }
    }

    /// The markers of `plan` drawn on the arm of `map`, stamped `stamp`.
    pub fn build(&mut self, map: &ArmMap, plan: &Plan, stamp: Time) -> MarkerArray {
        let frame = self.settings.frame_id.as_str();
        let mut markers = Vec::new();
        let mut drawn = BTreeSet::new();
        if plan.path.len() >= 2 {
            let points = crate::decimate(plan.path.len(), self.settings.max_path_points)
                .into_iter()
                .map(|k| point(&map.tip(&plan.path[k])))
                .collect();
            markers.push(Marker {
                scale: Vector3 {
                    x: style::LINE_WIDTH,
                    ..Default::default()
                },
                color: style::PATH,
                points,
                ..marker(frame, stamp, NS_PATH, 0, Marker::LINE_STRIP)
            });
            drawn.insert((NS_PATH, 0));
        }
        let sphere = |ns, id, at: Point, color| Marker {
            pose: Pose {
                position: at,
                orientation: Quaternion::IDENTITY,
            },
            scale: Vector3 {
                x: SPHERE,
                y: SPHERE,
                z: SPHERE,
            },
            color,
            ..marker(frame, stamp, ns, id, Marker::SPHERE)
        };
        let label = |ns, id, at: Point, text: String| Marker {
            pose: Pose {
                position: Point {
                    z: at.z + SPHERE,
                    ..at
                },
                orientation: Quaternion::IDENTITY,
            },
            scale: Vector3 {
                z: style::TEXT_HEIGHT,
                ..Default::default()
            },
            color: style::WHITE,
            text,
            ..marker(frame, stamp, ns, id, Marker::TEXT_VIEW_FACING)
        };
        if let Some((state, mean)) = &plan.current {
            let at = point(&map.tip(mean));
            markers.push(sphere(NS_CURRENT, 0, at, style::PATH));
            markers.push(label(NS_CURRENT, 1, at, format!("now: state {state}")));
            drawn.insert((NS_CURRENT, 0));
            drawn.insert((NS_CURRENT, 1));
        }
        for goal in plan.goals.iter().take(self.settings.max_states) {
            let Ok(id) = i32::try_from(goal.state) else {
                continue;
            };
            if id >= 1 << 16 {
                continue;
            }
            let at = point(&map.tip(&goal.mean));
            let p = goal.probability.clamp(0.0, 1.0);
            markers.push(sphere(
                NS_GOALS,
                id,
                at,
                Kind::Rest.color(0.15 + 0.85 * p as f32),
            ));
            let name = if goal.name.is_empty() {
                String::new()
            } else {
                format!(" {}", goal.name)
            };
            markers.push(label(
                NS_GOALS,
                id + (1 << 16),
                at,
                format!("goal {}{name}: {:.0} %", goal.state, 100.0 * p),
            ));
            drawn.insert((NS_GOALS, id));
            drawn.insert((NS_GOALS, id + (1 << 16)));
        }
        if !self.drawn.is_subset(&drawn) {
            markers.insert(0, delete_all(frame, stamp));
        }
        self.drawn = drawn;
        MarkerArray { markers }
    }
}
