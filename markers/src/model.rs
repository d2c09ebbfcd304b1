//! [`ModelMarkers`]: one revision of a model as markers.
//!
//! Per drawn state `i` (namespace `hsmm/states`, id `i`): a `SPHERE` marker, the
//! ellipsoid of its Gaussian in tool position ([`crate::arm`]) — centre `f(μ_i)`,
//! axes the eigenvectors of `J Σ_i Jᵀ`, diameters `2·sigmas·√λ` — coloured by
//! [`Kind`]; a label (`hsmm/labels`, id `i`): its number, its mean duration
//! `μ^D_i·dt` in seconds and its goal name. Per drawn transition `a_ij > 0`
//! (`hsmm/transitions`, id `i·2¹⁶ + j`): an arrow from centre to centre, more
//! opaque the likelier.
//!
//! A marker stays in RViz until replaced or deleted, so when a revision no longer
//! has a marker the previous one had (a merge left fewer states, a transition
//! went), the array starts with a `DELETEALL`.

use std::collections::BTreeSet;

use msgs::{Header, Marker, MarkerArray, Point, Pose, Quaternion, Time, Vector3};

use crate::arm::{ArmError, ArmMap};
use crate::style::{self, Kind};
use crate::MarkerSettings;

/// Namespace of the ellipsoids.
pub const NS_STATES: &str = "hsmm/states";
/// Namespace of the labels.
pub const NS_LABELS: &str = "hsmm/labels";
/// Namespace of the transition arrows.
pub const NS_TRANSITIONS: &str = "hsmm/transitions";

/// Builds the markers of successive model revisions (it remembers what it drew
/// last, for the deletions).
#[derive(Debug, Clone)]
pub struct ModelMarkers {
    settings: MarkerSettings,
    drawn: BTreeSet<(&'static str, i32)>,
}

/// `geometry_msgs/Point` of a nalgebra point.
pub(crate) fn point(p: &nalgebra::Point3<f64>) -> Point {
    Point {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

pub(crate) fn marker(frame_id: &str, stamp: Time, ns: &str, id: i32, kind: i32) -> Marker {
    Marker {
        header: Header {
            stamp,
            frame_id: frame_id.to_string(),
        },
        ns: ns.to_string(),
        id,
        kind,
        action: Marker::ADD,
        ..Default::default()
    }
}

/// The `DELETEALL` marker RViz expects first when markers are to go.
pub fn delete_all(frame_id: &str, stamp: Time) -> Marker {
    Marker {
        action: Marker::DELETEALL,
        ..marker(frame_id, stamp, "", 0, Marker::SPHERE)
    }
}

/// The states drawn: all, or the `max` most visited (by prior, ties by index),
/// in index order.
fn chosen_states(model: &hsmm::Model, max: usize) -> Vec<usize> {
    let k = model.state_count();
    let mut states: Vec<usize> = (0..k).collect();
    if k > max {
        states.sort_by(|&a, &b| model.priors[b].total_cmp(&model.priors[a]).then(a.cmp(&b)));
        states.truncate(max);
        states.sort_unstable();
    }
    states
}

impl ModelMarkers {
    /// A builder that has drawn nothing yet.
    pub fn new(settings: MarkerSettings) -> Self {
        Self {
            settings,
            drawn: BTreeSet::new(),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &MarkerSettings {
        &self.settings
    }

    /// The markers of `model`, stamped `stamp`.
    ///
    /// # Errors
    /// [`ArmError`] when the model's dimensions are not the joints of one arm;
    /// nothing is remembered then.
    pub fn build(&mut self, model: &hsmm::Model, stamp: Time) -> Result<MarkerArray, ArmError> {
        let map = ArmMap::from_names(&model.dimension_names)?;
        let s = &self.settings;
        let frame = s.frame_id.as_str();
        let states = chosen_states(model, s.max_states);
        let mut markers = Vec::with_capacity(1 + 2 * states.len() + s.max_arrows);
        let mut centres = vec![None; model.state_count()];
        for &i in &states {
            let Ok(id) = i32::try_from(i) else { continue };
            let g = map.tool_gaussian(&model.means[i], &model.covariances[i]);
            let kind = Kind::of(model, i);
            let diameters = g
                .std_devs
                .map(|sd| (2.0 * s.sigmas * sd).max(style::MIN_DIAMETER));
            let q = g.orientation.quaternion();
            let pose = Pose {
                position: point(&g.centre),
                orientation: Quaternion {
                    x: q.i,
                    y: q.j,
                    z: q.k,
                    w: q.w,
                },
            };
            markers.push(Marker {
                pose,
                scale: Vector3 {
                    x: diameters[0],
                    y: diameters[1],
                    z: diameters[2],
                },
                color: kind.color(style::ELLIPSOID_ALPHA),
                ..marker(frame, stamp, NS_STATES, id, Marker::SPHERE)
            });
            let seconds = model.duration_means[i] * model.dt;
            let mut text = format!("{i} · {seconds:.2} s");
            if let Some(name) = model.goal_name(i) {
                text.push_str(&format!(" · {name}"));
            }
            let lift = 0.5 * diameters.iter().copied().fold(0.0, f64::max) + style::TEXT_HEIGHT;
            markers.push(Marker {
                pose: Pose {
                    position: Point {
                        z: g.centre.z + lift,
                        ..point(&g.centre)
                    },
                    orientation: Quaternion::IDENTITY,
                },
                scale: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: style::TEXT_HEIGHT,
                },
                color: style::WHITE,
                text,
                ..marker(frame, stamp, NS_LABELS, id, Marker::TEXT_VIEW_FACING)
            });
            centres[i] = Some(g.centre);
        }
        let mut arrows: Vec<(usize, usize, f64)> = Vec::new();
        for &i in &states {
            for &j in &states {
                let a = model.transitions[(i, j)];
                if i != j && a > 0.0 && i < 1 << 15 && j < 1 << 16 {
                    arrows.push((i, j, a));
                }
            }
        }
        arrows.sort_by(|x, y| y.2.total_cmp(&x.2).then((x.0, x.1).cmp(&(y.0, y.1))));
        arrows.truncate(s.max_arrows);
        for (i, j, a) in arrows {
            let (Some(from), Some(to)) = (centres[i], centres[j]) else {
                continue;
            };
            let length = (to - from).norm();
            markers.push(Marker {
                scale: Vector3 {
                    x: style::ARROW_SHAFT,
                    y: 2.0 * style::ARROW_SHAFT,
                    z: (0.3 * length).min(0.03),
                },
                color: msgs::ColorRGBA {
                    a: 0.25 + 0.75 * a as f32,
                    ..style::WHITE
                },
                points: vec![point(&from), point(&to)],
                ..marker(
                    frame,
                    stamp,
                    NS_TRANSITIONS,
                    (i as i32) << 16 | j as i32,
                    Marker::ARROW,
                )
            });
        }
        let drawn: BTreeSet<(&'static str, i32)> = markers
            .iter()
            .map(|m| {
                let ns = match m.ns.as_str() {
                    NS_STATES => NS_STATES,
                    NS_LABELS => NS_LABELS,
                    _ => NS_TRANSITIONS,
                };
                (ns, m.id)
            })
            .collect();
        if !self.drawn.is_subset(&drawn) {
            markers.insert(0, delete_all(frame, stamp));
        }
        self.drawn = drawn;
        Ok(MarkerArray { markers })
    }
}
