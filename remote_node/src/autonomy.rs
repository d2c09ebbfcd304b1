//! Finishing the task alone: where the arm is in the task, where it was heading,
//! the rest of the motion, and how far along it is.
//!
//! At the switch to autonomous (notes §3, "from the current situation"):
//! 1. the observation-conditioned forward variable of eq. (1) over a window of the
//!    arm's own samples, resampled at the model's `dt`, gives
//!    `P(state, remaining duration | ξ_1..T)` ([`hsmm::Generator::situation`]);
//! 2. the goal is the explicit one (`/remote/goal`), the operator's intent (sent
//!    with its heartbeat), or inferred: the goal posterior
//!    ([`goal_posterior`]) over the longer `goal_window`, each sample's evidence
//!    tempered by `goal_evidence_weight`, and committed to only if its
//!    probability reaches `goal_confidence` ([`GoalRequest`], [`decide`]). Below
//!    it the plan follows the motion shared by the likely goals to the branch
//!    point ([`branch_point`]) and waits there ([`Wait`]). For a goal the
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
    /// Its probability: inferred, the goal posterior; from the operator's
    /// intent, the probability the operator sent; explicit, the posterior the
    /// arm's motion gives it (for information).
    pub probability: f64,
    /// Not inferred: set explicitly (`/remote/goal`, the `goal` parameter) or
    /// by the operator's intent.
    pub explicit: bool,
    /// Where it comes from.
    pub source: GoalSource,
}

/// Where a goal comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalSource {
    /// `/remote/goal` or the `goal` parameter.
    Request,
    /// The operator's intent, sent with its heartbeat for this model revision.
    Intent {
        /// The model revision the intent was sent for.
        revision: u64,
    },
    /// Inferred from the arm's own motion.
    Inferred,
}

/// What the plan is asked to finish in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GoalRequest {
    /// An end state set on the remote (`/remote/goal`).
    Explicit(usize),
    /// The operator's intent: an end state and the probability it came with.
    Intent {
        /// The end state.
        state: usize,
        /// Its probability, as the operator sent it.
        probability: f64,
        /// The model revision it was sent for.
        revision: u64,
    },
    /// Nothing known: infer it, commit only above `goal_confidence`.
    Infer,
}

/// An autonomous motion that does not commit to a goal: the likely goals are
/// too close in probability, so it goes to where their motions part and waits.
#[derive(Debug, Clone, PartialEq)]
pub struct Wait {
    /// The goals that together make `goal_confidence`, most probable first, with
    /// their probabilities (at most [`MAX_CANDIDATES`]).
    pub candidates: Vec<(usize, f64)>,
    /// The state where their motions part, if any state leads to all of them.
    pub branch: Option<usize>,
    /// The arm is in their shared motion before `branch`: the plan follows the
    /// model to it and stops on entering it. Otherwise (already in it, past
    /// it, or no branch) the arm holds where it is.
    pub ahead: bool,
}

impl Wait {
    /// One line for the status: the candidates and the branch point.
    pub fn reason(&self, settled: bool) -> String {
        let goals: Vec<String> = self
            .candidates
            .iter()
            .map(|(g, p)| format!("{g}: {p:.2}"))
            .collect();
        let place = match (self.branch, self.ahead, settled) {
            (Some(b), true, false) => format!("following the shared motion to branch state {b}"),
            (Some(b), true, true) => format!("waiting at branch state {b}"),
            (Some(b), false, _) => format!("holding where the arm is, at or past branch state {b}"),
            (None, _, _) => "no state leads to all of them: holding where the arm is".into(),
        };
        format!("goal uncertain ({}): {place}", goals.join(", "))
    }
}

/// Most goals a [`Wait`] considers (the work of [`branch_point`] is
/// `O(MAX_CANDIDATES·K²)`).
pub const MAX_CANDIDATES: usize = 8;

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
    GoalNotEndState {
        /// The goal asked for.
        goal: usize,
        /// The model's end states.
        end_states: Vec<usize>,
    },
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
            source: GoalSource::Inferred,
        }),
    ))
}

/// `P(the task ends at place g | ξ_1..T)` for every goal place (end states
/// that are one place, [`crate::model_cache::goal_places`], count as one, named
/// by their most probable end state), most probable first (lowest index on
/// ties), normalised: eq. (1)'s forward variable over the window with each
/// sample's log-likelihood weighed by `weight`
/// ([`hsmm::Generator::situation_tempered`]), then the absorption
/// probabilities of the states it is in ([`PreparedModel::situation_goals`]).
pub fn goal_posterior(
    model: &PreparedModel,
    window: &[Vec<f64>],
    weight: f64,
) -> Result<Vec<(usize, f64)>, PlanError> {
    if window.is_empty() {
        return Err(PlanError::NoSamples);
    }
    let situation = model.generator.situation_tempered(window, weight)?;
    Ok(posterior_of(model, &situation))
}

/// [`goal_posterior`] of a situation already estimated.
pub fn posterior_of(model: &PreparedModel, situation: &hsmm::Situation) -> Vec<(usize, f64)> {
    let ends = model.situation_goals(situation);
    let total: f64 = ends.iter().map(|(_, p)| p.max(0.0)).sum();
    let scale = if total > 0.0 && total.is_finite() {
        1.0 / total
    } else {
        1.0
    };
    // place -> (probability of the place, its most probable end state, that one's)
    let mut places: std::collections::BTreeMap<usize, (f64, usize, f64)> = Default::default();
    for (g, p) in ends {
        let p = p.max(0.0) * scale;
        let place = model.goal_place.get(g).copied().unwrap_or(g);
        let e = places.entry(place).or_insert((0.0, g, f64::NEG_INFINITY));
        e.0 += p;
        if p > e.2 {
            (e.1, e.2) = (g, p);
        }
    }
    let mut goals: Vec<(usize, f64)> = places.into_values().map(|(p, g, _)| (g, p)).collect();
    goals.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    goals
}

/// The most probable goals that together reach `confidence` (at most
/// [`MAX_CANDIDATES`]), from a posterior sorted most probable first.
pub fn credible_goals(posterior: &[(usize, f64)], confidence: f64) -> Vec<(usize, f64)> {
    let mut out = Vec::new();
    let mut sum = 0.0;
    for &(g, p) in posterior.iter().take(MAX_CANDIDATES) {
        if p <= 0.0 {
            break;
        }
        out.push((g, p));
        sum += p;
        if sum >= confidence {
            break;
        }
    }
    out
}

/// What the plan heads for, from a request and the goal posterior: a goal, or
/// a [`Wait`] when an inferred goal is below `confidence`.
pub fn decide(
    request: GoalRequest,
    posterior: &[(usize, f64)],
    confidence: f64,
) -> Result<GoalBelief, Vec<(usize, f64)>> {
    let p_of = |g: usize| posterior.iter().find(|(s, _)| *s == g).map_or(0.0, |x| x.1);
    match request {
        GoalRequest::Explicit(g) => Ok(GoalBelief {
            state: g,
            probability: p_of(g),
            explicit: true,
            source: GoalSource::Request,
        }),
        GoalRequest::Intent {
            state,
            probability,
            revision,
        } => Ok(GoalBelief {
            state,
            probability,
            explicit: true,
            source: GoalSource::Intent { revision },
        }),
        GoalRequest::Infer => match posterior.first() {
            Some(&(g, p)) if p >= confidence => Ok(GoalBelief {
                state: g,
                probability: p,
                explicit: false,
                source: GoalSource::Inferred,
            }),
            _ => Err(credible_goals(posterior, confidence)),
        },
    }
}

/// Where the motions towards `goals` part: with the arm in a state that leads
/// to all of them (the situation's most probable state), the last such state
/// along the most probable transitions from it; with the arm past that point,
/// the state leading to all of them and out of their shared part whose mean is
/// nearest to the arm. With it, whether it is still ahead of the arm (the arm
/// in the shared motion, not yet in that state). `None` if no state leads to
/// all of them.
pub fn branch_point(
    model: &PreparedModel,
    situation: &Situation,
    goals: &[usize],
    arm: &[f64],
) -> Option<(usize, bool)> {
    let chain = model.generator.chain();
    let k = chain.state_count();
    let reach: Vec<Vec<bool>> = goals.iter().map(|&g| chain.reaching(g)).collect();
    let shared = |s: usize| reach.iter().all(|r| r[s]);
    let m = situation.most_likely_state;
    if m < k && shared(m) {
        let mut b = m;
        let mut seen = vec![false; k];
        seen[b] = true;
        loop {
            let next = (0..k)
                .filter(|&j| j != b && shared(j) && chain.transition(b, j) > 0.0)
                .max_by(|&i, &j| {
                    chain
                        .transition(b, i)
                        .total_cmp(&chain.transition(b, j))
                        .then(j.cmp(&i))
                });
            match next {
                Some(j) if !seen[j] => {
                    seen[j] = true;
                    b = j;
                }
                _ => return Some((b, b != m)),
            }
        }
    }
    let distance = |s: usize| {
        let mu = model.tracker.target(s);
        mu.iter()
            .zip(arm)
            .map(|(m, x)| (m - x) * (m - x))
            .sum::<f64>()
    };
    (0..k)
        .filter(|&s| shared(s) && (0..k).any(|j| chain.transition(s, j) > 0.0 && !shared(j)))
        .min_by(|&a, &b| distance(a).total_cmp(&distance(b)).then(a.cmp(&b)))
        .map(|b| (b, false))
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
    wait: Option<Wait>,
    /// The model's `dt`, ns.
    dt: Nanos,
    /// Time tracked so far, ns (control ticks × `T`).
    elapsed: Nanos,
    /// `elapsed` when the last state was reached.
    final_since: Option<Nanos>,
}

impl Plan {
    /// Plans the rest of the task from windows of the arm's own samples (the
    /// situation window, and the longer goal window, oldest first, one every
    /// `dt`): towards the requested goal, or the inferred one if it is certain
    /// enough, or else to the branch point of the likely goals ([`Wait`]).
    pub fn new<R: Rng + ?Sized>(
        model: Arc<PreparedModel>,
        window: &[Vec<f64>],
        goal_window: &[Vec<f64>],
        request: GoalRequest,
        settings: &Settings,
        rng: &mut R,
    ) -> Result<Plan, PlanError> {
        if window.is_empty() {
            return Err(PlanError::NoSamples);
        }
        let requested = match request {
            GoalRequest::Explicit(g) => Some(g),
            GoalRequest::Intent { state, .. } => Some(state),
            GoalRequest::Infer => None,
        };
        if let Some(g) = requested.filter(|&g| !model.is_end_state(g)) {
            return Err(PlanError::GoalNotEndState {
                goal: g,
                end_states: model.model.end_states(),
            });
        }
        let goal_window = if goal_window.is_empty() {
            window
        } else {
            goal_window
        };
        // The operator's intent carries its own probability: no estimate needed.
        let posterior = match request {
            GoalRequest::Intent { .. } => Vec::new(),
            _ => goal_posterior(&model, goal_window, settings.goal_evidence_weight)?,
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
        let generate = |situation: Situation, goal: usize, rng: &mut R| {
            let start = Start::Situation(situation);
            let generator = &model.generator;
            match settings.generation {
                Generation::Deterministic => generator.deterministic(&start, steps, Some(goal)),
                Generation::Stochastic => generator.stochastic(&start, steps, Some(goal), rng),
            }
        };
        let (states, goal, wait) = match decide(request, &posterior, settings.goal_confidence) {
            Ok(goal) => {
                // Where the arm is on the way to the goal: the situation estimated
                // on the chain restricted to the states that can still reach it.
                let situation = situation_toward(&model, window, goal.state)?;
                (generate(situation, goal.state, rng)?, Some(goal), None)
            }
            Err(candidates) => {
                let situation = model.generator.situation(window)?;
                let arm = window.last().expect("not empty");
                let goals: Vec<usize> = candidates.iter().map(|(g, _)| *g).collect();
                let found = branch_point(&model, &situation, &goals, arm);
                let (branch, ahead) = (found.map(|(b, _)| b), found.is_some_and(|(_, a)| a));
                let states = match (branch, goals.first()) {
                    (Some(b), Some(&top)) if ahead => {
                        // The way to the most likely goal, as far as the branch point.
                        let toward = situation_toward(&model, window, top)?;
                        let mut path = generate(toward, top, rng)?;
                        match path.iter().position(|&s| s == b) {
                            Some(i) => {
                                path.truncate(i + 1);
                                path
                            }
                            None => vec![b],
                        }
                    }
                    _ => vec![situation.most_likely_state],
                };
                let wait = Wait {
                    candidates,
                    branch,
                    ahead,
                };
                (states, None, Some(wait))
            }
        };
        let last = *states.last().expect("at least one step");
        let final_from = states.iter().rposition(|&s| s != last).map_or(0, |i| i + 1);
        Ok(Plan {
            dt: secs_to_nanos(dt).max(1),
            model,
            states,
            final_from,
            goal,
            wait,
            elapsed: 0,
            final_since: None,
        })
    }

    /// Not committed to a goal: going to the branch point of the likely goals
    /// and waiting there.
    pub fn wait(&self) -> Option<&Wait> {
        self.wait.as_ref()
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

    /// The states still to be tracked, one per stay, the current one first:
    /// `q_t … q_H` with each run of one state collapsed (an HSMM has no
    /// self-transitions, so a run is one stay). For the plan's markers.
    pub fn stays_ahead(&self) -> Vec<usize> {
        let mut stays: Vec<usize> = Vec::new();
        for &q in &self.states[self.index()..] {
            if stays.last() != Some(&q) {
                stays.push(q);
            }
        }
        stays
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
    /// A [`Wait`] is done on entering its last state (the branch point), or at
    /// once when it holds where the arm is.
    pub fn finished(&self, r: &Reference, arm: &DVector<f64>, settings: &Settings) -> bool {
        if let Some(wait) = &self.wait {
            return !wait.ahead || self.final_since.is_some();
        }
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
