//! Typed errors of the library. Each names what was wrong and, where it applies,
//! the field and the state.

use thiserror::Error;

/// Why a [`crate::Model`] is not usable.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// The model has no state at all.
    #[error("the model has no states")]
    Empty,
    /// The model has no dimension names.
    #[error("the model has no dimensions (dimension_names is empty)")]
    NoDimensions,
    /// A goal name is not allowed.
    #[error("goal_names[{state}]: {reason}")]
    BadGoalName {
        /// The state whose name is refused.
        state: usize,
        /// Why the name is refused.
        reason: String,
    },
    /// A dimension name is the empty string.
    #[error("dimension_names[{index}] is empty")]
    BadDimensionName {
        /// Position of the empty name in `dimension_names`.
        index: usize,
    },
    /// Two dimensions share a name.
    #[error("dimension name {name:?} appears twice")]
    DuplicateDimensionName {
        /// The repeated name.
        name: String,
    },
    /// A field has more entries than any sane model.
    #[error("{field} has {len} entries, more than the limit of {max}")]
    TooLarge {
        /// The field, as named in the model file.
        field: &'static str,
        /// Its number of entries.
        len: usize,
        /// The largest number allowed.
        max: usize,
    },
    /// A field has the wrong length or shape.
    #[error("{field}{}: expected size {expected}, found {found}", state_suffix(*.state))]
    Shape {
        /// The field, as named in the model file.
        field: &'static str,
        /// The state whose entry is wrong, if the shape is per state.
        state: Option<usize>,
        /// The size the field should have.
        expected: String,
        /// The size it has.
        found: String,
    },
    /// NaN or infinity.
    #[error("{field}{}: {value} is not a finite number", state_suffix(*.state))]
    NotFinite {
        /// The field, as named in the model file.
        field: &'static str,
        /// The state whose entry it is, if per state.
        state: Option<usize>,
        /// The offending value.
        value: f64,
    },
    /// A scalar that must be positive is not.
    #[error("{field} must be positive, found {value}")]
    NotPositive {
        /// The field, as named in the model file.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A weight that may be zero (off) is negative or not finite.
    #[error("{field} must be a finite number >= 0 (0: off), found {value}")]
    NegativeWeight {
        /// The field, as named in the model file.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A value that must not be negative is.
    #[error("{field} of state {state} is negative ({value})")]
    Negative {
        /// The field, as named in the model file.
        field: &'static str,
        /// The state whose entry it is.
        state: usize,
        /// The offending value.
        value: f64,
    },
    /// A probability outside `[0, 1]`.
    #[error("{field} of state {state} is {value}, not a probability")]
    NotProbability {
        /// The field, as named in the model file.
        field: &'static str,
        /// The state whose entry it is.
        state: usize,
        /// The offending value.
        value: f64,
    },
    /// A distribution that does not sum to one.
    #[error("{field} sums to {sum}, not 1")]
    NotNormalized {
        /// The field, as named in the model file.
        field: &'static str,
        /// What it sums to.
        sum: f64,
    },
    /// An HSMM has no self-transitions: durations model the stay.
    #[error("transitions of state {state}: a self-transition a_ii is not allowed in an HSMM")]
    SelfTransition {
        /// The state with `a_ii > 0`.
        state: usize,
    },
    /// A transition row that is neither stochastic nor all zero (terminal).
    #[error("transitions of state {state} sum to {sum}: a row must sum to 1, or be all zero for a terminal state")]
    BadTransitionRow {
        /// The state whose row is wrong.
        state: usize,
        /// What the row sums to.
        sum: f64,
    },
    /// A terminal state (no way out) whose end probability is not 1.
    #[error("end_probabilities of state {state} is {value}, but the state is terminal (no outgoing transition), so it must be 1")]
    TerminalMustEnd {
        /// The terminal state.
        state: usize,
        /// Its end probability.
        value: f64,
    },
    /// A covariance that is not symmetric.
    #[error("covariance of state {state} is not symmetric")]
    NotSymmetric {
        /// The state whose covariance it is.
        state: usize,
    },
    /// A covariance that is not positive definite (Cholesky failed).
    #[error("covariance of state {state} is not positive definite")]
    NotPositiveDefinite {
        /// The state whose covariance it is.
        state: usize,
    },
    /// A field that must be there (or must not be), given another one.
    #[error("{field}: {reason}")]
    Requires {
        /// The field that is missing (or present).
        field: &'static str,
        /// Which other field requires it (or rules it out).
        reason: &'static str,
    },
    /// The learning statistics disagree with the probabilities or are impossible.
    #[error("{field}{} disagrees with the learning statistics", state_suffix(*.state))]
    Inconsistent {
        /// The field that disagrees.
        field: &'static str,
        /// The state whose entry disagrees, if per state.
        state: Option<usize>,
    },
    /// Well formed, but beyond what the consumer's [`crate::Limits`] allow.
    #[error("outside the limit {limit}: {detail}")]
    OutsideLimit {
        /// The limit, as named in [`crate::Limits`].
        limit: &'static str,
        /// What the model has, against the limit.
        detail: String,
    },
}

fn state_suffix(state: Option<usize>) -> String {
    match state {
        Some(i) => format!(" of state {i}"),
        None => String::new(),
    }
}

/// Why the learner refused a parameter or a sample. Nothing was changed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LearnError {
    /// `λ`, `γ` or `dt` is not a finite positive number.
    #[error("{name} must be a finite positive number, found {value}")]
    BadParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A weight that may be zero (off) is negative or not finite.
    #[error("{name} must be a finite number >= 0 (0: off), found {value}")]
    NegativeParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// No dimension names, or an empty or repeated one.
    #[error("bad dimension names: {0}")]
    BadDimensions(String),
    /// A sample of the wrong length.
    #[error("sample has {found} values, the model has {expected} dimensions")]
    WrongDimension {
        /// The model's number of dimensions.
        expected: usize,
        /// The sample's number of values.
        found: usize,
    },
    /// A sample with NaN or infinity.
    #[error("sample value {index} ({name}) is {value}, not a finite number")]
    NotFinite {
        /// Index of the bad value in the sample.
        index: usize,
        /// The name of its dimension.
        name: String,
        /// The value.
        value: f64,
    },
    /// `observe` outside a demonstration.
    #[error("no demonstration is running: call begin_demonstration first")]
    NoDemonstration,
    /// Resuming from a model that has no learning statistics.
    #[error("the model carries no learning statistics (state_counts, start_counts, transition_counts, duration_m2, end_counts), so learning cannot resume from it")]
    NoStatistics,
    /// Two states that cannot be merged ([`crate::OnlineLearner::merge_states`]).
    #[error("cannot merge: {0}")]
    BadMerge(String),
    /// Resuming from an invalid model.
    #[error("cannot resume from an invalid model: {0}")]
    InvalidModel(#[from] ModelError),
}

/// Why sampling or a forward pass could not be done.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GenerateError {
    /// A state index beyond the model.
    #[error("state {state} does not exist (the model has {count} states)")]
    NoSuchState {
        /// The index asked for.
        state: usize,
        /// The number of states of the model.
        count: usize,
    },
    /// The goal is not a state in which the task can end.
    #[error("goal state {state} is not an end state (end states: {end_states:?})")]
    GoalNotEndState {
        /// The goal asked for.
        state: usize,
        /// The model's end states.
        end_states: Vec<usize>,
    },
    /// No sequence from the start can reach the goal.
    #[error("goal state {goal} cannot be reached from the start")]
    GoalUnreachable {
        /// The goal asked for.
        goal: usize,
    },
    /// A start distribution of the wrong size or not a distribution.
    #[error("bad start distribution: {0}")]
    BadStartDistribution(String),
    /// Observations of the wrong size or non-finite.
    #[error("bad observation {index}: {reason}")]
    BadObservation {
        /// Index of the observation in the window.
        index: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// An empty observation window.
    #[error("the observation window is empty")]
    NoObservations,
    /// The observations are impossible under the model (every likelihood zero).
    #[error("observation {index} has zero likelihood under every reachable state")]
    ImpossibleObservation {
        /// Index of the observation in the window.
        index: usize,
    },
    /// A bad setting (`d_max` cap, duration variance floor).
    #[error("bad setting {name}: {value}")]
    BadSetting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

/// Why an LQR controller could not be built or stepped.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LqrError {
    /// `r` must be positive, `q_v` non-negative, both finite.
    #[error("bad LQR weight {name} = {value}: r must be > 0 and q_v >= 0, both finite")]
    BadWeight {
        /// `r` or `q_v`.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The covariance of a state could not be inverted / diagonalised.
    #[error("covariance of state {state} cannot be used as a precision: {reason}")]
    BadCovariance {
        /// The state whose covariance it is.
        state: usize,
        /// Why it cannot be used.
        reason: String,
    },
    /// The Riccati iteration did not converge.
    #[error("Riccati equation of state {state} did not converge")]
    NotConverged {
        /// The state whose equation it is.
        state: usize,
    },
    /// Position or velocity of the wrong length.
    #[error("{what} has {found} values, expected {expected}")]
    WrongDimension {
        /// Which vector (position or velocity).
        what: &'static str,
        /// The model's number of dimensions.
        expected: usize,
        /// The vector's number of values.
        found: usize,
    },
    /// A state index beyond the model.
    #[error("state {state} does not exist (the model has {count} states)")]
    NoSuchState {
        /// The index asked for.
        state: usize,
        /// The number of states of the model.
        count: usize,
    },
}

/// Why a linear map could not be made or applied.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MapError {
    /// The matrix, offset and names disagree in size.
    #[error("linear map shapes disagree: {0}")]
    Shape(String),
    /// NaN or infinity in the map.
    #[error("the linear map has a non-finite entry")]
    NotFinite,
    /// The map's input dimension is not the model's.
    #[error("the map takes {expected} dimensions, the model has {found}")]
    WrongDimension {
        /// The map's input dimension.
        expected: usize,
        /// The model's dimension.
        found: usize,
    },
    /// The mapped model is invalid (e.g. a rank-deficient map makes Σ singular).
    #[error("the mapped model is invalid: {0}")]
    InvalidResult(#[from] ModelError),
}
