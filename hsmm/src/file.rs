//! The model's JSON file format (`hsmm-model/1`).
//!
//! ```json
//! {
//!   "format": "hsmm-model/1",
//!   "model_id": "…", "revision": 42,
//!   "dimension_names": ["x", "y"], "dt": 0.01, "lambda": 0.05, "gamma": 1e-4,
//!   "priors": [K], "initial": [K],
//!   "means": [K lists of D], "covariances": [K lists of D lists of D],
//!   "transitions": [K lists of K], "end_probabilities": [K],
//!   "duration_counts": [K], "duration_means": [K], "duration_variances": [K],
//!   "state_counts": [K], "start_counts": [K], "transition_counts": [K lists of K],
//!   "duration_m2": [K], "end_counts": [K]
//! }
//! ```
//! The last five keys are the learning statistics; they are written by the learner
//! and needed to resume learning, and may be absent (all five together) in a model
//! meant only for sampling. A model learned with the rest-aware extension
//! ([`crate::rest`]) also has `"rest": {"lambda", "enter_speed", "leave_speed",
//! "time_constant"}` and `"state_kinds": [K of "start" | "motion" | "rest"]`
//! (together, and only with the statistics); with progress-aware assignment
//! (`rest.progress_beta` > 0, absent when 0) also `"progress_means": [K]`, each
//! state's mean progress `p̄_i` in seconds. `"goal_names": [K]` (optional, `""`
//! for an unnamed state) names end states. Reading a file always validates the model: a file that
//! parses but describes an invalid model is an error naming the field and state.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::ModelError;
use crate::model::{LearningStatistics, Model, RestStatistics};
use crate::rest::{RestParams, StateKind};

/// The value of the `format` key.
pub const FORMAT: &str = "hsmm-model/1";

/// Plain-data mirror of [`Model`] as it appears in JSON.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    format: String,
    #[serde(default)]
    model_id: String,
    #[serde(default)]
    revision: u64,
    dimension_names: Vec<String>,
    dt: f64,
    lambda: f64,
    gamma: f64,
    priors: Vec<f64>,
    initial: Vec<f64>,
    means: Vec<Vec<f64>>,
    covariances: Vec<Vec<Vec<f64>>>,
    transitions: Vec<Vec<f64>>,
    end_probabilities: Vec<f64>,
    duration_counts: Vec<u64>,
    duration_means: Vec<f64>,
    duration_variances: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    state_counts: Option<Vec<u64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    start_counts: Option<Vec<u64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    transition_counts: Option<Vec<Vec<u64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    duration_m2: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    end_counts: Option<Vec<u64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rest: Option<RestParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    state_kinds: Option<Vec<StateKind>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    progress_means: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    goal_names: Vec<String>,
}

/// Why a JSON document is not a model.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// Not a JSON document of the model format; `path` says where (e.g. `means[0][1]`).
    #[error("not a valid model file: {}{source}", at(path))]
    Parse {
        /// Where in the document (e.g. `means[0][1]`); empty at the top level.
        path: String,
        /// The JSON error.
        source: serde_json::Error,
    },
}

fn at(path: &str) -> String {
    if path.is_empty() || path == "." {
        String::new()
    } else {
        format!("at {path}: ")
    }
}

impl TryFrom<ModelFile> for Model {
    type Error = String;

    fn try_from(f: ModelFile) -> Result<Self, String> {
        if f.format != FORMAT {
            return Err(format!(
                "format is {:?}, this program reads {FORMAT:?}",
                f.format
            ));
        }
        let k = f.priors.len();
        let d = f.dimension_names.len();
        let matrix = |field: &'static str,
                      state: Option<usize>,
                      rows: &[Vec<f64>],
                      n: usize|
         -> Result<DMatrix<f64>, ModelError> {
            if rows.len() != n || rows.iter().any(|r| r.len() != n) {
                return Err(ModelError::Shape {
                    field,
                    state,
                    expected: format!("{n}x{n}"),
                    found: format!("{}x{}", rows.len(), rows.first().map_or(0, |r| r.len())),
                });
            }
            Ok(DMatrix::from_fn(n, n, |r, c| rows[r][c]))
        };
        let covariances = f
            .covariances
            .iter()
            .enumerate()
            .map(|(i, s)| matrix("covariances", Some(i), s, d))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| e.to_string())?;
        let transitions =
            matrix("transitions", None, &f.transitions, k).map_err(|e| e.to_string())?;
        let progress_given = f.progress_means.is_some();
        let rest = match (f.rest, f.state_kinds) {
            (None, None) => None,
            (Some(params), Some(kinds)) => Some(RestStatistics {
                params,
                kinds,
                progress_means: f.progress_means,
            }),
            _ => return Err("rest and state_kinds must be given together or not at all".into()),
        };
        if rest.is_none() && progress_given {
            return Err("progress_means belongs to rest-aware learning: it needs rest (with progress_beta) and state_kinds".into());
        }
        if rest.is_some() && f.state_counts.is_none() {
            return Err("rest and state_kinds are learning statistics: they need state_counts, start_counts, transition_counts, duration_m2 and end_counts".into());
        }
        let statistics = match (
            f.state_counts,
            f.start_counts,
            f.transition_counts,
            f.duration_m2,
            f.end_counts,
        ) {
            (None, None, None, None, None) => None,
            (
                Some(state_counts),
                Some(start_counts),
                Some(transition_counts),
                Some(duration_m2),
                Some(end_counts),
            ) => Some(LearningStatistics {
                state_counts,
                start_counts,
                transition_counts,
                duration_m2,
                end_counts,
                rest,
            }),
            _ => {
                return Err("state_counts, start_counts, transition_counts, duration_m2 and end_counts must be given all together or not at all".into())
            }
        };
        let model = Model {
            model_id: f.model_id,
            revision: f.revision,
            dimension_names: f.dimension_names,
            dt: f.dt,
            lambda: f.lambda,
            gamma: f.gamma,
            priors: f.priors,
            initial: f.initial,
            means: f.means.into_iter().map(DVector::from_vec).collect(),
            covariances,
            transitions,
            end_probabilities: f.end_probabilities,
            duration_counts: f.duration_counts,
            duration_means: f.duration_means,
            duration_variances: f.duration_variances,
            goal_names: f.goal_names,
            statistics,
        };
        model.validate().map_err(|e| e.to_string())?;
        Ok(model)
    }
}

impl From<Model> for ModelFile {
    fn from(m: Model) -> Self {
        let rows = |a: &DMatrix<f64>| -> Vec<Vec<f64>> {
            (0..a.nrows())
                .map(|r| a.row(r).iter().copied().collect())
                .collect()
        };
        let stats = m.statistics;
        ModelFile {
            format: FORMAT.to_string(),
            model_id: m.model_id,
            revision: m.revision,
            dimension_names: m.dimension_names,
            dt: m.dt,
            lambda: m.lambda,
            gamma: m.gamma,
            priors: m.priors,
            initial: m.initial,
            means: m
                .means
                .iter()
                .map(|v| v.iter().copied().collect())
                .collect(),
            covariances: m.covariances.iter().map(rows).collect(),
            transitions: rows(&m.transitions),
            end_probabilities: m.end_probabilities,
            duration_counts: m.duration_counts,
            duration_means: m.duration_means,
            duration_variances: m.duration_variances,
            state_counts: stats.as_ref().map(|s| s.state_counts.clone()),
            start_counts: stats.as_ref().map(|s| s.start_counts.clone()),
            transition_counts: stats.as_ref().map(|s| s.transition_counts.clone()),
            duration_m2: stats.as_ref().map(|s| s.duration_m2.clone()),
            end_counts: stats.as_ref().map(|s| s.end_counts.clone()),
            rest: stats
                .as_ref()
                .and_then(|s| s.rest.as_ref())
                .map(|r| r.params),
            progress_means: stats
                .as_ref()
                .and_then(|s| s.rest.as_ref())
                .and_then(|r| r.progress_means.clone()),
            state_kinds: stats.and_then(|s| s.rest).map(|r| r.kinds),
            goal_names: m.goal_names,
        }
    }
}

impl Model {
    /// Reads and validates a model from JSON text.
    pub fn from_json(text: &str) -> Result<Model, FileError> {
        let mut de = serde_json::Deserializer::from_str(text);
        let model: Model =
            serde_path_to_error::deserialize(&mut de).map_err(|e| FileError::Parse {
                path: e.path().to_string(),
                source: e.into_inner(),
            })?;
        de.end().map_err(|source| FileError::Parse {
            path: String::new(),
            source,
        })?;
        Ok(model)
    }

    /// Writes the model as pretty JSON text.
    pub fn to_json(&self) -> String {
        // Serialising plain numbers and strings cannot fail; non-finite numbers
        // would be written as null, which validate() rules out.
        serde_json::to_string_pretty(self).expect("a model serialises to JSON")
    }
}
