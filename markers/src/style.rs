//! Colours and sizes of the markers.

use msgs::ColorRGBA;

/// What a state is, for its colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Where demonstrations begin (`Π_i > 0`, or the learner's start kind).
    Start,
    /// Moving.
    Motion,
    /// At rest after a motion, or an end state (`τ_i > 0`): a goal.
    Rest,
}

impl Kind {
    /// The kind of state `i`: an end state is [`Kind::Rest`]; otherwise the
    /// rest-aware learner's kind when the model has it, else [`Kind::Start`] for
    /// an initial state and [`Kind::Motion`] for the others.
    pub fn of(model: &hsmm::Model, i: usize) -> Kind {
        if model.end_probabilities[i] > 0.0 {
            return Kind::Rest;
        }
        let learned = model
            .statistics
            .as_ref()
            .and_then(|s| s.rest.as_ref())
            .and_then(|r| r.kinds.get(i).copied());
        match learned {
            Some(hsmm::StateKind::Start) => Kind::Start,
            Some(hsmm::StateKind::Motion) => Kind::Motion,
            Some(hsmm::StateKind::Rest) => Kind::Rest,
            None if model.initial[i] > 0.0 => Kind::Start,
            None => Kind::Motion,
        }
    }

    /// Its colour: start blue, motion amber, rest/goal green.
    pub fn color(self, alpha: f32) -> ColorRGBA {
        let (r, g, b) = match self {
            Kind::Start => (0.20, 0.45, 1.00),
            Kind::Motion => (1.00, 0.70, 0.10),
            Kind::Rest => (0.15, 0.80, 0.35),
        };
        ColorRGBA { r, g, b, a: alpha }
    }
}

/// Opacity of the ellipsoids.
pub const ELLIPSOID_ALPHA: f32 = 0.45;
/// Height of the labels, m.
pub const TEXT_HEIGHT: f64 = 0.03;
/// Shaft diameter of a transition arrow, m (head: twice as wide).
pub const ARROW_SHAFT: f64 = 0.006;
/// Width of the reference path, m.
pub const LINE_WIDTH: f64 = 0.008;
/// Smallest drawn diameter of an ellipsoid axis, m: a degenerate direction is
/// still visible (only the drawing is floored, not the covariance).
pub const MIN_DIAMETER: f64 = 1e-3;

/// White, opaque.
pub const WHITE: ColorRGBA = ColorRGBA {
    r: 1.0,
    g: 1.0,
    b: 1.0,
    a: 1.0,
};
/// The path's colour: magenta.
pub const PATH: ColorRGBA = ColorRGBA {
    r: 0.90,
    g: 0.20,
    b: 0.90,
    a: 1.0,
};
