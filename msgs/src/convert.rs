//! `hsmm_msgs/HsmmModel` ↔ `hsmm::Model`.
//!
//! Field correspondence: `distance_threshold` ↔ `lambda` (`λ`),
//! `covariance_regularizer` ↔ `gamma` (`γ`); `means` is `K·D` state by state;
//! `covariances` packs the lower triangle of each `Σ_i` row by row
//! (`S00, S10, S11, S20, S21, S22, …`, `D(D+1)/2` per state); the transitions
//! are sparse: `transition_from`, `transition_to`, `transition_probabilities`
//! list the non-zero `a_ij` in row-major order (an omitted `a_ij` is 0, a state
//! without an entry is terminal); `end_probabilities` (`τ_i`) is per state. `K` is
//! the length of `priors`, `D` that of `dimension_names`.
//!
//! On the way in `K` and `D` are bounded and every length is checked against
//! them (naming the field), the number of transition entries against `K²`, all
//! before anything is allocated; then each transition entry (index `< K`,
//! strictly increasing `(i, j)`, probability in `(0, 1]`, each row's entries
//! summing to 1: [`check_transitions`], naming the entry), and the whole model
//! goes through `hsmm::Model::validate`. The message is either a valid model or
//! an error, never a partly applied one. The learning statistics are not sent: a
//! model from a message has `statistics: None`.

use hsmm::model::{MAX_DIMENSION, MAX_STATES, PROBABILITY_TOLERANCE};
use hsmm::{Model, ModelError};
use nalgebra::{DMatrix, DVector};
use thiserror::Error;

use crate::builtin_interfaces::Time;
use crate::hsmm_msgs::HsmmModel;

/// Why an `HsmmModel` message is not a model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConvertError {
    /// More states or dimensions than any model may have: refused before
    /// allocating anything.
    #[error("{field} has {len} entries, more than the limit of {max}: the message cannot describe a model")]
    TooLarge {
        /// The message field.
        field: &'static str,
        /// Its number of entries.
        len: usize,
        /// The largest number allowed.
        max: usize,
    },
    /// A packed array whose length does not follow from `K` and `D`.
    #[error("{field} has {found} entries, expected {expected} ({rule}) for K = {k} states of D = {d} dimensions")]
    Length {
        /// The message field.
        field: &'static str,
        /// The number of entries it should have.
        expected: usize,
        /// The number it has.
        found: usize,
        /// How `expected` follows from `K` and `D`, e.g. `"K·D"`.
        rule: &'static str,
        /// The number of states `K` of the message.
        k: usize,
        /// The number of dimensions `D` of the message.
        d: usize,
    },
    /// A transition entry whose state index is not below `K`.
    #[error("{field}[{index}] is {value}, not a state: the model has K = {k} states (0 to {last})", last = .k.saturating_sub(1))]
    TransitionIndex {
        /// `transition_from` or `transition_to`.
        field: &'static str,
        /// Position of the entry.
        index: usize,
        /// The index it holds.
        value: u32,
        /// The number of states `K` of the message.
        k: usize,
    },
    /// A transition entry whose pair `(i, j)` does not come after the previous
    /// entry's: the pairs must be strictly increasing (sorted, no pair twice).
    #[error("transition_from/transition_to[{index}] is ({from}, {to}), {} ({prev_from}, {prev_to}) at [{}]: list each a_ij once, sorted by (from, to)", if .from == .prev_from && .to == .prev_to { "the same pair as" } else { "not after" }, .index.saturating_sub(1))]
    TransitionOrder {
        /// Position of the entry.
        index: usize,
        /// Its `transition_from`.
        from: u32,
        /// Its `transition_to`.
        to: u32,
        /// The previous entry's `transition_from`.
        prev_from: u32,
        /// The previous entry's `transition_to`.
        prev_to: u32,
    },
    /// A transition probability that is NaN, infinite, 0 or above 1 (an omitted
    /// entry is 0: send no zero entries).
    #[error("transition_probabilities[{index}] is {value}, not a probability in (0, 1] (omit the entries that are 0)")]
    TransitionProbability {
        /// Position of the entry.
        index: usize,
        /// The probability it holds.
        value: f64,
    },
    /// The entries of one state do not sum to 1.
    #[error("transition_probabilities[{first}..={last}], the transitions of state {state}, sum to {sum}, not 1: a state's entries must sum to 1 (a state with no entry is terminal)")]
    TransitionRowSum {
        /// The state whose entries they are.
        state: usize,
        /// Its entries, `first..=last`.
        first: usize,
        /// The last of its entries.
        last: usize,
        /// What they sum to.
        sum: f64,
    },
    /// The arrays fit together, but they do not make a valid model (NaN, a
    /// covariance that is not positive definite, probabilities that do not sum
    /// to one, …).
    #[error("the message does not describe a valid model: {0}")]
    Invalid(#[from] ModelError),
}

/// Number of entries of a packed lower triangle of a `d × d` matrix.
pub fn packed_len(d: usize) -> usize {
    d * (d + 1) / 2
}

/// The lower triangle of `s`, row by row: `S00, S10, S11, S20, S21, S22, …`.
pub fn pack_lower(s: &DMatrix<f64>) -> Vec<f64> {
    let d = s.nrows();
    let mut out = Vec::with_capacity(packed_len(d));
    for r in 0..d {
        for c in 0..=r {
            out.push(s[(r, c)]);
        }
    }
    out
}

/// The symmetric `d × d` matrix whose lower triangle is `packed` (row by row).
/// Panics unless `packed.len() == packed_len(d)`.
pub fn unpack_lower(packed: &[f64], d: usize) -> DMatrix<f64> {
    assert_eq!(
        packed.len(),
        packed_len(d),
        "packed triangle of the wrong length"
    );
    let mut s = DMatrix::zeros(d, d);
    let mut next = packed.iter();
    for r in 0..d {
        for c in 0..=r {
            let x = *next.next().expect("length checked above");
            s[(r, c)] = x;
            s[(c, r)] = x;
        }
    }
    s
}

/// The non-zero entries of `a` in row-major order: `(from, to, a_ij)` as the
/// message's three arrays. An entry equal to 0 (or −0) is left out, so it comes
/// back as +0.
pub fn sparse_transitions(a: &DMatrix<f64>) -> (Vec<u32>, Vec<u32>, Vec<f64>) {
    let (mut from, mut to, mut p) = (Vec::new(), Vec::new(), Vec::new());
    // nalgebra stores column-major: read row by row explicitly.
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            let x = a[(i, j)];
            if x != 0.0 {
                // K ≤ MAX_STATES for any model that converts; a larger one would
                // be refused on the way in anyway.
                from.push(u32::try_from(i).unwrap_or(u32::MAX));
                to.push(u32::try_from(j).unwrap_or(u32::MAX));
                p.push(x);
            }
        }
    }
    (from, to, p)
}

/// Checks the sparse transitions of a message of `k` states: the three arrays of
/// the same length, at most `k²` entries (both before anything is allocated),
/// every index `< k`, the pairs strictly increasing in row-major order, every
/// probability finite and in `(0, 1]` (up to the tolerance of
/// `hsmm::Model::validate`), the entries of each state summing to 1 within
/// [`PROBABILITY_TOLERANCE`]. `O(entries)`, no allocation.
pub fn check_transitions(msg: &HsmmModel, k: usize) -> Result<(), ConvertError> {
    let n = msg.transition_from.len();
    // k ≤ MAX_STATES, so k² does not overflow.
    if n > k * k {
        return Err(ConvertError::TooLarge {
            field: "transition_from",
            len: n,
            max: k * k,
        });
    }
    for (field, found) in [
        ("transition_to", msg.transition_to.len()),
        (
            "transition_probabilities",
            msg.transition_probabilities.len(),
        ),
    ] {
        if found != n {
            return Err(ConvertError::Length {
                field,
                expected: n,
                found,
                rule: "the length of transition_from",
                k,
                d: msg.dimension_names.len(),
            });
        }
    }
    let entries = msg
        .transition_from
        .iter()
        .zip(&msg.transition_to)
        .zip(&msg.transition_probabilities);
    let mut prev: Option<(u32, u32)> = None;
    // The current row: its state, first entry and running sum.
    let mut row: Option<(u32, usize, f64)> = None;
    let row_done = |(state, first, sum): (u32, usize, f64), last: usize| {
        if (sum - 1.0).abs() <= PROBABILITY_TOLERANCE {
            Ok(())
        } else {
            Err(ConvertError::TransitionRowSum {
                state: state as usize,
                first,
                last,
                sum,
            })
        }
    };
    for (index, ((&from, &to), &p)) in entries.enumerate() {
        for (field, value) in [("transition_from", from), ("transition_to", to)] {
            if value as usize >= k {
                return Err(ConvertError::TransitionIndex {
                    field,
                    index,
                    value,
                    k,
                });
            }
        }
        if let Some((prev_from, prev_to)) = prev {
            if (from, to) <= (prev_from, prev_to) {
                return Err(ConvertError::TransitionOrder {
                    index,
                    from,
                    to,
                    prev_from,
                    prev_to,
                });
            }
        }
        prev = Some((from, to));
        if !(p > 0.0 && p <= 1.0 + PROBABILITY_TOLERANCE) {
            return Err(ConvertError::TransitionProbability { index, value: p });
        }
        row = match row {
            Some((state, first, sum)) if state == from => Some((state, first, sum + p)),
            done => {
                if let Some(done) = done {
                    row_done(done, index - 1)?;
                }
                Some((from, index, p))
            }
        };
    }
    if let Some(done) = row {
        row_done(done, n - 1)?;
    }
    Ok(())
}

/// The message for `model`, stamped `stamp`. The learning statistics are left
/// out; the covariances' lower triangles are sent (the model's are symmetric).
pub fn model_to_message(model: &Model, stamp: Time) -> HsmmModel {
    let (transition_from, transition_to, transition_probabilities) =
        sparse_transitions(&model.transitions);
    HsmmModel {
        stamp,
        model_id: model.model_id.clone(),
        revision: model.revision,
        dt: model.dt,
        dimension_names: model.dimension_names.clone(),
        distance_threshold: model.lambda,
        covariance_regularizer: model.gamma,
        priors: model.priors.clone(),
        initial: model.initial.clone(),
        means: model.means.iter().flat_map(|m| m.iter().copied()).collect(),
        covariances: model.covariances.iter().flat_map(pack_lower).collect(),
        transition_from,
        transition_to,
        transition_probabilities,
        end_probabilities: model.end_probabilities.clone(),
        duration_counts: model.duration_counts.clone(),
        duration_means: model.duration_means.clone(),
        duration_variances: model.duration_variances.clone(),
        goal_names: model.goal_names.clone(),
    }
}

/// [`model_to_message`] with a zero stamp.
impl From<&Model> for HsmmModel {
    fn from(model: &Model) -> Self {
        model_to_message(model, Time::ZERO)
    }
}

/// Unpacks and validates; see the module docs.
impl TryFrom<&HsmmModel> for Model {
    type Error = ConvertError;

    fn try_from(msg: &HsmmModel) -> Result<Self, Self::Error> {
        let k = msg.priors.len();
        let d = msg.dimension_names.len();
        if k > MAX_STATES {
            return Err(ConvertError::TooLarge {
                field: "priors",
                len: k,
                max: MAX_STATES,
            });
        }
        if d > MAX_DIMENSION {
            return Err(ConvertError::TooLarge {
                field: "dimension_names",
                len: d,
                max: MAX_DIMENSION,
            });
        }
        // With K and D bounded these products cannot overflow.
        let check = |field, found: usize, expected: usize, rule| {
            if found == expected {
                Ok(())
            } else {
                Err(ConvertError::Length {
                    field,
                    expected,
                    found,
                    rule,
                    k,
                    d,
                })
            }
        };
        check("initial", msg.initial.len(), k, "K")?;
        check("means", msg.means.len(), k * d, "K·D")?;
        check(
            "covariances",
            msg.covariances.len(),
            k * packed_len(d),
            "K·D(D+1)/2",
        )?;
        check("end_probabilities", msg.end_probabilities.len(), k, "K")?;
        check("duration_counts", msg.duration_counts.len(), k, "K")?;
        check("duration_means", msg.duration_means.len(), k, "K")?;
        check("duration_variances", msg.duration_variances.len(), k, "K")?;
        if !msg.goal_names.is_empty() {
            check("goal_names", msg.goal_names.len(), k, "0 or K")?;
        }
        check_transitions(msg, k)?;
        let mut transitions = DMatrix::zeros(k, k);
        for ((&i, &j), &p) in msg
            .transition_from
            .iter()
            .zip(&msg.transition_to)
            .zip(&msg.transition_probabilities)
        {
            transitions[(i as usize, j as usize)] = p;
        }

        let model = Model {
            model_id: msg.model_id.clone(),
            revision: msg.revision,
            dimension_names: msg.dimension_names.clone(),
            dt: msg.dt,
            lambda: msg.distance_threshold,
            gamma: msg.covariance_regularizer,
            priors: msg.priors.clone(),
            initial: msg.initial.clone(),
            means: if d == 0 {
                vec![DVector::zeros(0); k]
            } else {
                msg.means
                    .chunks(d)
                    .map(DVector::from_column_slice)
                    .collect()
            },
            covariances: if d == 0 {
                vec![DMatrix::zeros(0, 0); k]
            } else {
                msg.covariances
                    .chunks(packed_len(d))
                    .map(|packed| unpack_lower(packed, d))
                    .collect()
            },
            transitions,
            end_probabilities: msg.end_probabilities.clone(),
            duration_counts: msg.duration_counts.clone(),
            duration_means: msg.duration_means.clone(),
            duration_variances: msg.duration_variances.clone(),
            goal_names: msg.goal_names.clone(),
            statistics: None,
        };
        model.validate()?;
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packing_is_row_by_row() {
        let s = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 3.0, 1.0, 2.0, 4.0, 3.0, 4.0, 5.0]);
        assert_eq!(pack_lower(&s), vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(unpack_lower(&pack_lower(&s), 3), s);
        assert_eq!(packed_len(7), 28);
        assert_eq!(unpack_lower(&[], 0), DMatrix::<f64>::zeros(0, 0));
    }
}
