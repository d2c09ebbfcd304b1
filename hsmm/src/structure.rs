//! What a model's graph says about the skill: where demonstrations start, where
//! they branch, and which states each demonstration goes through.
//!
//! A model that generalises has a few start states shared by all demonstrations,
//! a branch point per decision (one successor per goal), and demonstrations of the
//! same goal that go through the same states; a model that memorises has one chain
//! per demonstration. [`Structure`] and [`visited_states`] measure which it is.

use std::collections::BTreeSet;

use crate::model::Model;
use crate::rest::{RestDetector, StateKind};

/// The graph of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Structure {
    /// States some demonstration started in (`Π_i > 0`).
    pub start_states: Vec<usize>,
    /// States with two or more successors (`a_ij > 0` for several `j`), each with
    /// its successors.
    pub branch_points: Vec<(usize, Vec<usize>)>,
    /// States the task can end in (`τ_i > 0`).
    pub end_states: Vec<usize>,
}

impl Structure {
    /// Reads the graph off a (valid) model.
    pub fn of(model: &Model) -> Self {
        let k = model.state_count();
        let start_states = (0..k).filter(|&i| model.initial[i] > 0.0).collect();
        let branch_points = (0..k)
            .filter_map(|i| {
                let successors: Vec<usize> = (0..k)
                    .filter(|&j| model.transitions[(i, j)] > 0.0)
                    .collect();
                (successors.len() >= 2).then_some((i, successors))
            })
            .collect();
        Self {
            start_states,
            branch_points,
            end_states: model.end_states(),
        }
    }
}

/// The states a demonstration goes through, assigning each sample as the learner
/// would (nearest mean among the states of the sample's kind when the model was
/// learned with the rest-aware extension, among all states otherwise), without
/// learning from it. Samples must have the model's dimension.
pub fn visited_states(model: &Model, demonstration: &[Vec<f64>]) -> BTreeSet<usize> {
    let rest = model.statistics.as_ref().and_then(|s| s.rest.as_ref());
    let mut detector = rest.map(|r| RestDetector::new(r.params, model.dt, model.dimension()));
    let kinds = rest.map(|r| r.kinds.as_slice());
    let mut visited = BTreeSet::new();
    for x in demonstration {
        let kind = detector.as_mut().map(|d| d.label(x));
        let mut best: Option<(usize, f64)> = None;
        for (i, mean) in model.means.iter().enumerate() {
            if let (Some(kind), Some(kinds)) = (kind, kinds) {
                if kinds[i] != kind && has_kind(kinds, kind) {
                    continue;
                }
            }
            let d2: f64 = mean.iter().zip(x).map(|(m, v)| (v - m) * (v - m)).sum();
            if best.is_none_or(|(_, b)| d2 < b) {
                best = Some((i, d2));
            }
        }
        if let Some((i, _)) = best {
            visited.insert(i);
        }
    }
    visited
}

fn has_kind(kinds: &[StateKind], kind: StateKind) -> bool {
    kinds.contains(&kind)
}

/// `|A ∩ B| / |A ∪ B|` (1 for two empty sets).
pub fn jaccard(a: &BTreeSet<usize>, b: &BTreeSet<usize>) -> f64 {
    let union = a.union(b).count();
    if union == 0 {
        1.0
    } else {
        a.intersection(b).count() as f64 / union as f64
    }
}
