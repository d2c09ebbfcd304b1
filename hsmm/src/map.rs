//! Linear maps of a model: `x ↦ Mx + b`.
//!
//! Under an affine map a Gaussian `N(μ, Σ)` becomes `N(Mμ + b, MΣMᵀ)`; durations,
//! transitions and priors are untouched. This is how a model learned on the
//! operator's arm is mirrored onto the other arm.

use nalgebra::{DMatrix, DVector};

use crate::error::MapError;
use crate::model::Model;

/// `x ↦ Mx + b`, with names for the output dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearMap {
    /// `M`, `D_out × D_in`.
    pub matrix: DMatrix<f64>,
    /// `b`, `D_out`.
    pub offset: DVector<f64>,
    /// Names of the `D_out` output dimensions.
    pub output_names: Vec<String>,
}

impl LinearMap {
    /// Checks that the sizes agree and every entry is finite.
    pub fn new(
        matrix: DMatrix<f64>,
        offset: DVector<f64>,
        output_names: Vec<String>,
    ) -> Result<Self, MapError> {
        if matrix.nrows() != offset.len() || matrix.nrows() != output_names.len() {
            return Err(MapError::Shape(format!(
                "matrix is {}x{}, offset has {}, names {}",
                matrix.nrows(),
                matrix.ncols(),
                offset.len(),
                output_names.len()
            )));
        }
        if matrix.iter().chain(offset.iter()).any(|x| !x.is_finite()) {
            return Err(MapError::NotFinite);
        }
        Ok(Self {
            matrix,
            offset,
            output_names,
        })
    }

    /// A diagonal map `x_i ↦ s_i·x_i` (a reflection when the signs are ±1).
    pub fn diagonal(scale: &[f64], output_names: Vec<String>) -> Result<Self, MapError> {
        let n = scale.len();
        Self::new(
            DMatrix::from_diagonal(&DVector::from_column_slice(scale)),
            DVector::zeros(n),
            output_names,
        )
    }

    /// Input dimension `D_in`.
    pub fn input_dimension(&self) -> usize {
        self.matrix.ncols()
    }

    /// `Mx + b` for one point. Panics if `x` has the wrong length.
    pub fn apply_point(&self, x: &[f64]) -> Vec<f64> {
        assert_eq!(
            x.len(),
            self.input_dimension(),
            "point of the wrong dimension"
        );
        let y = &self.matrix * DVector::from_column_slice(x) + &self.offset;
        y.iter().copied().collect()
    }

    /// `Mv` for a velocity (no offset). Panics if `v` has the wrong length.
    pub fn apply_velocity(&self, v: &[f64]) -> Vec<f64> {
        assert_eq!(
            v.len(),
            self.input_dimension(),
            "vector of the wrong dimension"
        );
        let y = &self.matrix * DVector::from_column_slice(v);
        y.iter().copied().collect()
    }
}

impl Model {
    /// The model seen through `map`: `μ' = Mμ + b`, `Σ' = MΣMᵀ`, dimensions renamed.
    /// The result is validated (a rank-deficient `M` makes `Σ'` singular: an error).
    pub fn map(&self, map: &LinearMap) -> Result<Model, MapError> {
        if map.input_dimension() != self.dimension() {
            return Err(MapError::WrongDimension {
                expected: map.input_dimension(),
                found: self.dimension(),
            });
        }
        let m = &map.matrix;
        let mut out = self.clone();
        out.dimension_names = map.output_names.clone();
        out.means = self.means.iter().map(|mu| m * mu + &map.offset).collect();
        out.covariances = self
            .covariances
            .iter()
            .map(|s| {
                let mapped = m * s * m.transpose();
                // Restore exact symmetry lost to rounding.
                (&mapped + mapped.transpose()) * 0.5
            })
            .collect();
        out.validate()?;
        Ok(out)
    }
}
