//! Finishing the task alone: where the arm is in the task, where it was heading,
//! the rest of the motion, and how far along it is.
//!
//! At the switch to autonomous (notes §3, "from the current situation"):
//! 1. the observation-conditioned forward variable of eq. (1) over a window of the
//!    arm's own samples, resampled at the model's `dt`, gives
//!    `P(state, remaining duration | ξ_1..T)` ([`hsmm::Generator::situation`]);
//! 2. the goal is the explicit one, or the most probable end state given that
//!    situation ([`hsmm::Generator::situation_goals`]); for an explicit goal the
//!    situation is re-estimated on the chain restricted to the states that can
//!    still reach it ([`situation_toward`]);
//! 3. the rest of the state sequence `q_1 … q_H` is generated from the situation,
//!    conditioned on reaching the goal (stochastic with the node's seeded RNG, or
//!    deterministic; Sec. III-C);
//! 4. each control tick tracks `μ_{q_t}` with that state's gains (eq. 3), `q_t`
//!    advancing one state step every `dt` of the model.
//!
//! The plan keeps the prepared model it was made with: a new revision arriving
//! meanwhile is used from the next plan on.

use std::sync::Arc;

use hsmm::{GenerateError, Situation, Start};
use nalgebra::DVector;
use rand::Rng;
use thiserror::Error;

use crate::config::{Generation, Settings};
use crate::limits::Reference;
use crate::model_cache::PreparedModel;
use crate::time::{secs_to_nanos, Nanos};

/// The goal the remote believes in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalBelief {
    /// An end state of the model.
    pub state: usize,
    /// Its probability given the situation (1 for an explicit goal that is the only
    /// possibility, whatever the estimate says otherwise).
    pub probability: f64,
    /// Set explicitly (`/remote/goal` or the `goal` parameter), not inferred.
    pub explicit: bool,
}

/// Why no plan could be made.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlanError {
    /// No samples of the arm to estimate the situation from.
    #[error("no recent joint states of the arm to estimate the situation from")]
    NoSamples,
    /// The situation estimate or the generation failed.
    #[error(transparent)]
    Generate(#[from] GenerateError),
    /// The explicit goal is not an end state of the model.
    #[error("goal {goal} is not an end state of the model (end states: {end_states:?})")]
    GoalNotEndState { goal: usize, end_states: Vec<usize> },
}

/// The most probable end state given a window of the arm's samples (oldest
/// first, one every `dt`), if any end state has positive probability
/// (`argmax_g P(the task ends in g | ξ_1..T)`).
pub fn infer_goal(
    model: &PreparedModel,
    window: &[Vec<f64>],
) -> Result<(Situation, Option<GoalBelief>), PlanError> {
    if window.is_empty() {
        return Err(PlanError::NoSamples);
    }
    let generator = &model.generator;
    let situation = generator.situation(window)?;
    let best = model
        .situation_goals(&situation)
        .into_iter()
        .filter(|(_, p)| *p > 0.0)
        .fold(None, |best: Option<(usize, f64)>, (g, p)| match best {
            Some((_, bp)) if bp >= p => best,
            _ => Some((g, p)),
        });
    Ok((
        situation,
        best.map(|(state, probability)| GoalBelief {
            state,
            probability,
            explicit: false,
        }),
    ))
}

/// `P(state, remaining | ξ_1..T, the task ends in goal)`: eq. (1)'s
/// observation-conditioned forward variable over the window, on the chain
/// restricted to sequences that can still end in `goal`
/// ([`hsmm::Chain::toward`]), started from the priors of the states that can
/// reach it. Like [`hsmm::Generator::situation`], the estimate restarts at a
/// sample that is impossible given the ones before it.
pub fn situation_toward(
    model: &PreparedModel,
    window: &[Vec<f64>],
    goal: usize,
) -> Result<Situation, PlanError> {
    use hsmm::ForwardFilter;
    if window.is_empty() {
        return Err(PlanError::NoSamples);
    }
    let (chain, reach) = model.generator.chain().toward(goal)?;
    let priors = &model.model.priors;
    let total: f64 = (0..priors.len())
        .filter(|&i| reach[i])
        .map(|i| priors[i])
        .sum();
    if total <= 0.0 {
        return Err(GenerateError::GoalUnreachable { goal }.into());
    }
    let weights: Vec<f64> = (0..priors.len())
        .map(|i| if reach[i] { priors[i] / total } else { 0.0 })
        .collect();
    let emissions = model.generator.emissions();
    let mut log_lik = vec![0.0; priors.len()];
    let mut filter = ForwardFilter::stationary(&chain, &weights)?;
    let mut restarted_at = 0;
    for (index, x) in window.iter().enumerate() {
        if x.len() != emissions.dimension() || x.iter().any(|v| !v.is_finite()) {
            return Err(GenerateError::BadObservation {
                index,
                reason: "wrong length or not finite".into(),
            }
            .into());
        }
        emissions.log_likelihoods(x, &mut log_lik);
        if index > 0 {
            filter.advance();
        }
        if filter.observe(&log_lik).is_err() {
            filter = ForwardFilter::stationary(&chain, &weights)?;
            filter
                .observe(&log_lik)
                .map_err(|_| GenerateError::ImpossibleObservation { index })?;
            restarted_at = index;
        }
    }
    let state_probabilities = filter.occupation();
    let most_likely_state = filter.most_likely_state();
    Ok(Situation {
        table: filter.table(),
        done: filter.done().to_vec(),
        d_max: chain.durations().d_max(),
        state_probabilities,
        most_likely_state,
        restarted_at,
    })
}

/// An autonomous motion: the generated state sequence and the progress along it.
#[derive(Debug, Clone)]
pub struct Plan {
    model: Arc<PreparedModel>,
    states: Vec<usize>,
    /// Index of the first element of the constant tail of `states`.
    final_from: usize,
    goal: Option<GoalBelief>,
    /// The model's `dt`, ns.
    dt: Nanos,
    /// Time tracked so far, ns (control ticks × `T`).
    elapsed: Nanos,
    /// `elapsed` when the last state was reached.
    final_since: Option<Nanos>,
}

impl Plan {
    /// Plans the rest of the task from a window of the arm's own samples.
    pub fn new<R: Rng + ?Sized>(
        model: Arc<PreparedModel>,
        window: &[Vec<f64>],
        explicit_goal: Option<usize>,
        settings: &Settings,
        rng: &mut R,
    ) -> Result<Plan, PlanError> {
        let (mut situation, inferred) = infer_goal(&model, window)?;
        let goal = match explicit_goal {
            Some(g) if !model.is_end_state(g) => {
                return Err(PlanError::GoalNotEndState {
                    goal: g,
                    end_states: model.model.end_states(),
                })
            }
            Some(g) => {
                let p = model
                    .situation_goals(&situation)
                    .into_iter()
                    .find(|(s, _)| *s == g)
                    .map_or(0.0, |(_, p)| p);
                // Where the arm is on the way to g: the situation estimated on the
                // chain restricted to the states that can still reach g.
                situation = situation_toward(&model, window, g)?;
                Some(GoalBelief {
                    state: g,
                    probability: p,
                    explicit: true,
                })
            }
            None => inferred,
        };
        let dt = model.model.dt;
        // Bounded by construction: at most max_plan_steps, and a deterministic
        // plan (a forward-variable step each) at most what fits in max_loop_work.
        let mut steps = settings.plan_steps(dt);
        if settings.generation == Generation::Deterministic {
            let d_max = model.generator.chain().durations().d_max();
            steps = steps
                .min(settings.loop_steps(model.model.state_count(), d_max))
                .max(1);
        }
        let start = Start::Situation(situation);
        let generator = &model.generator;
        let generate = |goal: Option<usize>, rng: &mut R| match settings.generation {
            Generation::Deterministic => generator.deterministic(&start, steps, goal),
            Generation::Stochastic => generator.stochastic(&start, steps, goal, rng),
        };
        let states = match generate(goal.map(|g| g.state), rng) {
            Ok(states) => states,
            // An inferred goal has positive probability, so it is reachable; should
            // rounding say otherwise, generate without it.
            Err(GenerateError::GoalUnreachable { .. }) if goal.is_some_and(|g| !g.explicit) => {
                generate(None, rng)?
            }
            Err(e) => return Err(e.into()),
        };
        let last = *states.last().expect("at least one step");
        let final_from = states.iter().rposition(|&s| s != last).map_or(0, |i| i + 1);
        Ok(Plan {
            dt: secs_to_nanos(dt).max(1),
            model,
            states,
            final_from,
            goal,
            elapsed: 0,
            final_since: None,
        })
    }

    /// The goal the plan heads for.
    pub fn goal(&self) -> Option<GoalBelief> {
        self.goal
    }

    /// The generated sequence `q_1 … q_H`.
    pub fn states(&self) -> &[usize] {
        &self.states
    }

    /// The model the plan was made with.
    pub fn model(&self) -> &Arc<PreparedModel> {
        &self.model
    }

    fn index(&self) -> usize {
        ((self.elapsed / self.dt) as usize).min(self.states.len() - 1)
    }

    /// `q_t`, the state tracked now.
    pub fn current_state(&self) -> usize {
        self.states[self.index()]
    }

    /// Whether the sequence has reached its last state for good.
    pub fn in_final_state(&self) -> bool {
        self.index() >= self.final_from
    }

    /// Eq. (3) for the current state: `u = K^P_q(μ_q − x) − K^V_q ẋ`.
    pub fn control(&self, r: &Reference) -> DVector<f64> {
        self.model
            .tracker
            .control(self.current_state(), &r.x, &r.v)
            .unwrap_or_else(|_| DVector::zeros(r.x.len()))
    }

    /// Moves on by one control period.
    pub fn advance(&mut self, period: Nanos) {
        self.elapsed += period;
        if self.final_since.is_none() && self.in_final_state() {
            self.final_since = Some(self.elapsed);
        }
    }

    /// Done: in the last state, and the reference at rest on its mean with the arm
    /// there too — or `settle_timeout` spent in the last state.
    pub fn finished(&self, r: &Reference, arm: &DVector<f64>, settings: &Settings) -> bool {
        let Some(since) = self.final_since else {
            return false;
        };
        if self.elapsed - since >= settings.settle_timeout {
            return true;
        }
        let mu = self.model.tracker.target(self.current_state());
        let max_abs = |v: DVector<f64>| v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        max_abs(r.v.clone()) < settings.settle_velocity
            && max_abs(&r.x - mu) < settings.settle_position
            && max_abs(&r.x - arm) < settings.settle_position
    }
}
