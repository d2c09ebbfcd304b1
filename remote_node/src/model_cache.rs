//! The model in use: received, validated, mapped onto the remote arm and prepared
//! (generator, LQR gains) once per revision.
//!
//! A message becomes the model in use only if all of these hold, else it is
//! refused with the reason and the cached model stays:
//! - it declares at most `max_states` states (checked on the message, before
//!   the conversion allocates the dense `K×K` transitions);
//! - it converts into a valid `hsmm::Model` (`msgs::convert`, which applies
//!   `Model::validate`: NaN, sizes, SPD covariances, stochastic rows, …);
//! - it is the paired operator's: its model id and not ahead of the revision
//!   the operator announced (else it is kept pending: [`crate::session`]);
//! - it is not an older revision of the model in use (same `model_id`); the same
//!   revision again is a harmless duplicate (DDS may redeliver it);
//! - its dimensions are the operator arm's joints, in order;
//! - it is within the work limits (`min_dt`, `max_stay`, `max_states`,
//!   `max_duration_cells`: [`hsmm::Model::validate_within`]), checked before
//!   anything is prepared;
//! - mapped onto the remote arm (`μ' = Mμ + b`, `Σ' = MΣMᵀ`) it is still valid,
//!   and the duration tables and every state's Riccati equation can be built;
//! - one step of its forward variable fits in `max_loop_work`.
//!
//! Every cost of the preparation is bounded by construction: the duration
//! tables by `d_max ≤ min(max_stay/dt, max_duration_cells/K)`, the absorption
//! probabilities by one `O(K³)` solve, the gains by `K` Riccati iterations of
//! at most 200 steps. A [`Cancel`] token stops it between stages (a newer
//! revision came in, the time limit passed, the node is shutting down).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use hsmm::{GenerateError, Generator, LqrError, MapError, Model, Tracker};
use msgs::{ConvertError, HsmmModel};
use thiserror::Error;

use crate::config::Settings;

/// A model prepared for the remote arm.
#[derive(Debug)]
pub struct PreparedModel {
    /// The model mapped onto the remote arm (dimensions renamed to its joints),
    /// with the duration variances floored as the settings say.
    pub model: Model,
    /// The model as it was received (the operator arm's, unmapped): what the
    /// model file keeps ([`crate::model_store`]).
    pub received: Arc<Model>,
    /// Its generator (duration tables, chain, emissions) for state estimation and
    /// sequence generation.
    pub generator: Generator,
    /// Its LQR gains (eq. 3) for the control period `T`.
    pub tracker: Tracker,
    /// `h_ig = P(the task ends in g | the current stay is of i)`, K×K
    /// ([`hsmm::Chain::absorption`]), once per revision: goal inference needs it
    /// at every status.
    pub absorption: nalgebra::DMatrix<f64>,
    /// For every end state, the lowest end state of its place ([`goal_places`]);
    /// `usize::MAX` for the other states.
    pub goal_place: Vec<usize>,
}

impl PreparedModel {
    /// `model_id` of the model.
    pub fn model_id(&self) -> &str {
        &self.model.model_id
    }

    /// Revision of the model.
    pub fn revision(&self) -> u64 {
        self.model.revision
    }

    /// `P(the task ends in g | situation)` for every end state `g`: the mass that
    /// has ended already counts for its state, an active stay of `i` by `h_ig`
    /// ([`hsmm::Generator::situation_goals`], with `h` cached).
    pub fn situation_goals(&self, situation: &hsmm::Situation) -> Vec<(usize, f64)> {
        let k = self.model.state_count();
        let active: Vec<f64> = situation
            .table
            .chunks(situation.d_max)
            .map(|row| row.iter().sum())
            .collect();
        (0..k)
            .filter(|&g| self.model.end_probabilities[g] > 0.0)
            .map(|g| {
                let moving: f64 = (0..k).map(|i| active[i] * self.absorption[(i, g)]).sum();
                (g, moving + situation.done.get(g).copied().unwrap_or(0.0))
            })
            .collect()
    }

    /// Whether the task can end in `state` (a goal).
    pub fn is_end_state(&self, state: usize) -> bool {
        state < self.model.state_count() && self.model.end_probabilities[state] > 0.0
    }
}

/// Why a model message was refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelRejected {
    /// The message does not describe a valid model.
    #[error("invalid model: {0}")]
    Invalid(#[from] ConvertError),
    /// An older revision of the model in use.
    #[error("model {model_id:?} revision {revision} is older than revision {current} in use")]
    Stale {
        /// The model id.
        model_id: String,
        /// The revision received.
        revision: u64,
        /// The revision in use.
        current: u64,
    },
    /// The model is not over the operator arm's joints.
    #[error("model dimensions {found:?} are not the operator arm's joints {expected:?}")]
    WrongJoints {
        /// The operator arm's joints.
        expected: Vec<String>,
        /// The model's dimension names.
        found: Vec<String>,
    },
    /// Beyond the work limits (`min_dt`, `max_stay`, `max_states`,
    /// `max_duration_cells`, `max_loop_work`).
    #[error("model refused: {0}")]
    OutsideLimits(hsmm::ModelError),
    /// The preparation was cancelled (superseded, too slow, shutting down).
    #[error("preparation cancelled: {0}")]
    Cancelled(&'static str),
    /// Mapping onto the remote arm failed.
    #[error("cannot map the model onto the remote arm: {0}")]
    Map(#[from] MapError),
    /// The duration tables could not be built.
    #[error("cannot prepare the model for generation: {0}")]
    Generate(#[from] GenerateError),
    /// A state's LQR could not be solved.
    #[error("cannot compute the LQR gains: {0}")]
    Lqr(#[from] LqrError),
}

/// What an accepted message did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ModelUpdate {
    /// A new model (or revision) is in use.
    Accepted {
        /// The model id.
        model_id: String,
        /// Its revision.
        revision: u64,
        /// Its number of states.
        states: usize,
    },
    /// The revision in use, again: nothing changed.
    Duplicate,
    /// Not (yet) the paired operator's: kept pending, used once a heartbeat
    /// says it is ([`crate::session`]).
    Pending {
        /// The model's id.
        model_id: String,
        /// Its revision.
        revision: u64,
        /// Why it is not the paired operator's yet.
        why: crate::pairing::NotYet,
    },
}

/// A flag that stops a preparation between its stages; clones share it.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// A token not yet cancelled.
    pub fn new() -> Self {
        Self::default()
    }

    /// Stops the preparation at its next stage.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether [`Cancel::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    fn check(&self, stage: &'static str) -> Result<(), ModelRejected> {
        if self.is_cancelled() {
            Err(ModelRejected::Cancelled(stage))
        } else {
            Ok(())
        }
    }
}

/// The checks that cost nothing to speak of: the operator arm's joints, the
/// work limits.
pub fn check_limits(model: &Model, settings: &Settings) -> Result<(), ModelRejected> {
    if model.dimension_names != settings.operator_joint_names {
        return Err(ModelRejected::WrongJoints {
            expected: settings.operator_joint_names.clone(),
            found: model.dimension_names.clone(),
        });
    }
    // `model` is valid (a `Model` from a message or a file always is; one built
    // by hand is validated by `map` below): the limits alone.
    model
        .check_limits(&settings.model_limits, settings.min_duration_variance)
        .map_err(ModelRejected::OutsideLimits)
}

/// `K ≤ max_states` on the message itself, before it is converted: the
/// conversion allocates the dense `K×K` transitions (the message carries only
/// the non-zero entries, so a message of few bytes can declare a large `K`),
/// and validation is `O(K²)`. O(1).
pub fn check_state_count(msg: &HsmmModel, settings: &Settings) -> Result<(), ModelRejected> {
    let k = msg.priors.len();
    let max = settings.model_limits.max_states;
    if k > max {
        return Err(ModelRejected::OutsideLimits(
            hsmm::ModelError::OutsideLimit {
                limit: "max_states",
                detail: format!("{k} states, more than {max}"),
            },
        ));
    }
    Ok(())
}

/// Converts (and so validates) a message, checks it against the limits, maps and
/// prepares it: everything a model costs, for a blocking thread, stopped
/// between stages by `cancel`.
pub fn convert_and_prepare(
    msg: &HsmmModel,
    settings: &Settings,
    cancel: &Cancel,
) -> Result<PreparedModel, ModelRejected> {
    check_state_count(msg, settings)?;
    let model = Model::try_from(msg)?;
    cancel.check("after the conversion")?;
    prepare_cancellable(model, settings, cancel)
}

/// Checks, maps and prepares a valid model (no revision check).
pub fn prepare(model: Model, settings: &Settings) -> Result<PreparedModel, ModelRejected> {
    prepare_cancellable(model, settings, &Cancel::new())
}

/// [`prepare`], stopped between stages when `cancel` is set.
pub fn prepare_cancellable(
    model: Model,
    settings: &Settings,
    cancel: &Cancel,
) -> Result<PreparedModel, ModelRejected> {
    check_limits(&model, settings)?;
    let mut mapped = model.map(&settings.map)?;
    let received = Arc::new(model);
    // Duration floor: σ^D_i ≥ spread·μ^D_i (and σ²^D_i ≥ min_duration_variance in
    // the duration model), so that a state seen once does not pin its duration to
    // the step.
    for (var, mean) in mapped
        .duration_variances
        .iter_mut()
        .zip(&mapped.duration_means)
    {
        *var = var.max((settings.min_duration_spread * mean).powi(2));
    }
    cancel.check("before the duration tables")?;
    let k = mapped.state_count();
    let generator = Generator::new(&mapped, settings.durations(mapped.dt, k))?;
    let d_max = generator.chain().durations().d_max();
    if settings.loop_steps(k, d_max) == 0 {
        return Err(ModelRejected::OutsideLimits(
            hsmm::ModelError::OutsideLimit {
                limit: "max_loop_work",
                detail: format!(
                "one step of the forward variable is {k}·{d_max} + {k}² cell updates, more than {}",
                settings.max_loop_work
            ),
            },
        ));
    }
    cancel.check("before the gains")?;
    // The gains of eq. (3) for the control period, which need not be the model's dt.
    let mut for_control = mapped.clone();
    for_control.dt = settings.period_secs;
    let tracker = Tracker::new(&for_control, settings.lqr)?;
    cancel.check("before the absorption probabilities")?;
    let absorption = generator.chain().absorption();
    cancel.check("before the goal places")?;
    let goal_place = goal_places(&mapped, settings.arm, settings.goal_same_place);
    cancel.check("at the end")?;
    Ok(PreparedModel {
        model: mapped,
        received,
        generator,
        tracker,
        absorption,
        goal_place,
    })
}

/// End states that are one place for the task: two end states whose means put
/// the arm's tip (forward kinematics of the remote arm) within `distance` m of
/// each other are the same goal — two demonstrations to one receptacle that
/// ended in two states (a 7-joint arm reaches one point in many postures, so
/// their joint-space means can be far apart). Transitively closed. For every
/// end state the lowest end state of its place; `usize::MAX` for the others.
/// `O(E²)` for `E` end states, once per revision.
pub fn goal_places(model: &Model, arm: baxter::Arm, distance: f64) -> Vec<usize> {
    let k = model.state_count();
    let ends = model.end_states();
    let mut place: Vec<usize> = (0..k)
        .map(|i| if ends.contains(&i) { i } else { usize::MAX })
        .collect();
    let tip = |i: usize| -> Option<nalgebra::Point3<f64>> {
        let q: [f64; baxter::JOINT_COUNT] = model.means[i].as_slice().try_into().ok()?;
        Some(baxter::tip_position(arm, &q))
    };
    let tips: Vec<Option<nalgebra::Point3<f64>>> = ends.iter().map(|&e| tip(e)).collect();
    fn root(place: &mut [usize], mut i: usize) -> usize {
        while place[i] != i {
            place[i] = place[place[i]];
            i = place[i];
        }
        i
    }
    for (n, &a) in ends.iter().enumerate() {
        for (m, &b) in ends.iter().enumerate().skip(n + 1) {
            let (Some(ta), Some(tb)) = (tips[n], tips[m]) else {
                continue;
            };
            if (ta - tb).norm() <= distance {
                let (ra, rb) = (root(&mut place, a), root(&mut place, b));
                let (lo, hi) = (ra.min(rb), ra.max(rb));
                place[hi] = lo;
            }
        }
    }
    for &e in &ends {
        let r = root(&mut place, e);
        place[e] = r;
    }
    place
}

/// The model in use and the pending ones, as the session
/// ([`crate::session::ModelSession`]) holds them.
pub type ModelSession = crate::session::ModelSession<Arc<PreparedModel>, PendingModel>;

impl crate::session::Candidate for Arc<PreparedModel> {
    fn model_id(&self) -> &str {
        PreparedModel::model_id(self)
    }
    fn revision(&self) -> u64 {
        PreparedModel::revision(self)
    }
}

/// A model kept pending: not (yet) the paired operator's
/// ([`crate::session`]).
#[derive(Debug, Clone)]
pub enum PendingModel {
    /// As it arrived, not yet prepared.
    Message(Arc<HsmmModel>),
    /// Prepared (it was in use, or its preparation finished after the pairing
    /// changed).
    Prepared(Arc<PreparedModel>),
}

impl From<Arc<PreparedModel>> for PendingModel {
    fn from(p: Arc<PreparedModel>) -> Self {
        Self::Prepared(p)
    }
}

impl crate::session::Candidate for PendingModel {
    fn model_id(&self) -> &str {
        match self {
            Self::Message(m) => &m.model_id,
            Self::Prepared(p) => p.model_id(),
        }
    }
    fn revision(&self) -> u64 {
        match self {
            Self::Message(m) => m.revision,
            Self::Prepared(p) => p.revision(),
        }
    }
}

impl From<crate::session::Stale> for ModelRejected {
    fn from(s: crate::session::Stale) -> Self {
        Self::Stale {
            model_id: s.model_id,
            revision: s.revision,
            current: s.current,
        }
    }
}
