//! `hsmm_msgs/HsmmModel` ↔ `hsmm::Model`.
//!
//! Field correspondence: `distance_threshold` ↔ `lambda` (`λ`),
//! `covariance_regularizer` ↔ `gamma` (`γ`); `means` is `K·D` state by state;
//! `covariances` packs the lower triangle of each `Σ_i` row by row
//! (`S00, S10, S11, S20, S21, S22, …`, `D(D+1)/2` per state); `transitions` is
//! `K×K` row-major; `end_probabilities` (`τ_i`) is per state. `K` is the length
//! of `priors`, `D` that of `dimension_names`.
//!
//! On the way in every length is checked against `K` and `D` (naming the field),
//! then the whole model goes through `hsmm::Model::validate`; the message is
//! either a valid model or an error, never a partly applied one. The learning
//! statistics are not sent: a model from a message has `statistics: None`.

use hsmm::model::{MAX_DIMENSION, MAX_STATES};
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
        field: &'static str,
        len: usize,
        max: usize,
    },
    /// A packed array whose length does not follow from `K` and `D`.
    #[error("{field} has {found} entries, expected {expected} ({rule}) for K = {k} states of D = {d} dimensions")]
    Length {
        field: &'static str,
        expected: usize,
        found: usize,
        /// How `expected` follows from `K` and `D`, e.g. `"K·D"`.
        rule: &'static str,
        k: usize,
        d: usize,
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

/// The message for `model`, stamped `stamp`. The learning statistics are left
/// out; the covariances' lower triangles are sent (the model's are symmetric).
pub fn model_to_message(model: &Model, stamp: Time) -> HsmmModel {
    let k = model.state_count();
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
        // nalgebra stores column-major: read row by row explicitly.
        transitions: (0..k)
            .flat_map(|i| (0..k).map(move |j| (i, j)))
            .map(|ij| model.transitions[ij])
            .collect(),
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
        check("transitions", msg.transitions.len(), k * k, "K·K")?;
        check("end_probabilities", msg.end_probabilities.len(), k, "K")?;
        check("duration_counts", msg.duration_counts.len(), k, "K")?;
        check("duration_means", msg.duration_means.len(), k, "K")?;
        check("duration_variances", msg.duration_variances.len(), k, "K")?;
        if !msg.goal_names.is_empty() {
            check("goal_names", msg.goal_names.len(), k, "0 or K")?;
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
            transitions: DMatrix::from_row_slice(k, k, &msg.transitions),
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
