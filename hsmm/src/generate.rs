//! State-sequence generation (Sec. III-C, III-D; notes §3).
//!
//! A [`Generator`] is a model prepared for sampling: its chain, its duration
//! tables and its Gaussian factors, built once per model revision. It produces
//! `q_1 … q_T` deterministically (argmax of the duration-only forward variable) or
//! stochastically (states and durations drawn with an RNG passed in), from any
//! [`Start`], optionally conditioned on reaching a chosen terminal state.

use rand::Rng;

use crate::duration::{sample_index, DurationSettings};
use crate::error::GenerateError;
use crate::forward::{
    argmax, check_distribution, Chain, Emissions, FilterState, ForwardFilter, Situation,
};
use crate::model::Model;

/// Where a generated sequence starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// The model's initial distribution `Π`, each stay fresh.
    Initial,
    /// A given state, its stay fresh.
    State(usize),
    /// A given distribution over states, each stay fresh.
    Distribution(Vec<f64>),
    /// A given state in which `elapsed` steps have already been spent: the rest of
    /// the stay is drawn from `p_i(elapsed + r)`, renormalised.
    Elapsed {
        /// The state.
        state: usize,
        /// Steps already spent in it.
        elapsed: usize,
    },
    /// The situation estimated from a window of observations
    /// ([`Generator::situation`]).
    Situation(Situation),
}

/// A model prepared for sampling and state estimation.
#[derive(Debug, Clone)]
pub struct Generator {
    chain: Chain,
    emissions: Emissions,
    initial: Vec<f64>,
    priors: Vec<f64>,
}

/// A situation estimate in progress ([`Generator::situation_start`]): the
/// forward filter over the samples pushed so far, without a borrow of the
/// generator.
#[derive(Debug, Clone)]
pub struct SituationEstimate {
    filter: FilterState,
    /// Scratch: the log-likelihoods of one sample.
    log_lik: Vec<f64>,
    weight: f64,
    samples: usize,
    restarted_at: usize,
}

impl SituationEstimate {
    /// The samples pushed so far.
    pub fn samples(&self) -> usize {
        self.samples
    }
}

impl Generator {
    /// Prepares a (valid) model.
    pub fn new(model: &Model, settings: DurationSettings) -> Result<Self, GenerateError> {
        Ok(Self {
            chain: Chain::new(model, settings)?,
            emissions: Emissions::new(model),
            initial: model.initial.clone(),
            priors: model.priors.clone(),
        })
    }

    /// The semi-Markov chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The Gaussian observation model.
    pub fn emissions(&self) -> &Emissions {
        &self.emissions
    }

    /// `K`.
    pub fn state_count(&self) -> usize {
        self.chain.state_count()
    }

    /// Estimates where in the task a window of samples (oldest first, one every
    /// `dt`) ends: the observation-conditioned forward variable over the window,
    /// started from the stationary distribution (the window starts mid-task).
    /// A single sample gives `P(i | ξ) ∝ π_i N(ξ | μ_i, Σ_i)`. If a sample is
    /// impossible under the model's dynamics given the ones before it, the
    /// estimate restarts at that sample (see [`Situation::restarted_at`]).
    pub fn situation<S: AsRef<[f64]>>(&self, window: &[S]) -> Result<Situation, GenerateError> {
        self.situation_tempered(window, 1.0)
    }

    /// [`situation`](Self::situation) with every observation's log-likelihood
    /// weighed by `weight` in `(0, 1]` (a tempered likelihood, `N(ξ | μ, Σ)^w`):
    /// consecutive samples of one motion are far from independent, so counting
    /// each as a full observation makes the posterior overconfident; `w` is the
    /// evidence one sample carries. `weight = 1` is eq. (1) exactly.
    pub fn situation_tempered<S: AsRef<[f64]>>(
        &self,
        window: &[S],
        weight: f64,
    ) -> Result<Situation, GenerateError> {
        let mut estimate = self.situation_start(weight)?;
        for sample in window {
            self.situation_push(&mut estimate, sample.as_ref())?;
        }
        self.situation_finish(&estimate)
    }

    /// [`situation_tempered`](Self::situation_tempered) one sample at a time, so
    /// that a caller with a time budget can spread a window over several calls:
    /// start here, [`situation_push`](Self::situation_push) each sample (oldest
    /// first, `O(K·d_max + K²)` each), then
    /// [`situation_finish`](Self::situation_finish). The same generator
    /// throughout; the result is the same as `situation_tempered`'s, bit for bit.
    pub fn situation_start(&self, weight: f64) -> Result<SituationEstimate, GenerateError> {
        if !(weight > 0.0 && weight <= 1.0) {
            return Err(GenerateError::BadObservation {
                index: 0,
                reason: format!("evidence weight {weight}: use a number in (0, 1]"),
            });
        }
        Ok(SituationEstimate {
            filter: ForwardFilter::stationary(&self.chain, &self.priors)?.suspend(),
            log_lik: vec![0.0; self.state_count()],
            weight,
            samples: 0,
            restarted_at: 0,
        })
    }

    /// The next sample of the window into `estimate` (see
    /// [`situation_start`](Self::situation_start)). After an error the estimate
    /// is of no further use.
    pub fn situation_push(
        &self,
        estimate: &mut SituationEstimate,
        x: &[f64],
    ) -> Result<(), GenerateError> {
        let index = estimate.samples;
        let d = self.emissions.dimension();
        if x.len() != d {
            return Err(GenerateError::BadObservation {
                index,
                reason: format!("{} values, the model has {d} dimensions", x.len()),
            });
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(GenerateError::BadObservation {
                index,
                reason: "not a finite number".into(),
            });
        }
        let mut filter = self.resume(std::mem::take(&mut estimate.filter))?;
        let log_lik = &mut estimate.log_lik;
        self.emissions.log_likelihoods(x, log_lik);
        if estimate.weight != 1.0 {
            let weight = estimate.weight;
            log_lik.iter_mut().for_each(|l| *l *= weight);
        }
        if index > 0 {
            filter.advance();
        }
        if filter.observe(log_lik).is_err() {
            filter = ForwardFilter::stationary(&self.chain, &self.priors)?;
            filter
                .observe(log_lik)
                .map_err(|_| GenerateError::ImpossibleObservation { index })?;
            estimate.restarted_at = index;
        }
        estimate.filter = filter.suspend();
        estimate.samples += 1;
        Ok(())
    }

    /// A situation estimate's filter again, on this generator's chain.
    fn resume(&self, state: FilterState) -> Result<ForwardFilter<'_>, GenerateError> {
        ForwardFilter::resume(&self.chain, state).ok_or_else(|| {
            GenerateError::BadStartDistribution("an estimate of another model".into())
        })
    }

    /// The situation at the last sample pushed into `estimate`.
    pub fn situation_finish(
        &self,
        estimate: &SituationEstimate,
    ) -> Result<Situation, GenerateError> {
        if estimate.samples == 0 {
            return Err(GenerateError::NoObservations);
        }
        let filter = self.resume(estimate.filter.clone())?;
        let state_probabilities = filter.occupation();
        Ok(Situation {
            table: filter.table(),
            done: filter.done().to_vec(),
            d_max: self.chain.durations().d_max(),
            most_likely_state: argmax(&state_probabilities),
            state_probabilities,
            restarted_at: estimate.restarted_at,
        })
    }

    /// `P(the task ends in g)` for each end state `g`, given the current state
    /// probabilities: `Σ_i P(i)·P(ends in g | i)`. (For a situation, whose mass may
    /// have ended already, see [`Generator::situation_goals`].)
    pub fn goal_probabilities(&self, state_probabilities: &[f64]) -> Vec<(usize, f64)> {
        let h = self.chain.absorption();
        (0..self.state_count())
            .filter(|&g| self.chain.is_end_state(g))
            .map(|g| {
                let p = state_probabilities
                    .iter()
                    .enumerate()
                    .map(|(i, p)| p * h[(i, g)])
                    .sum();
                (g, p)
            })
            .collect()
    }

    /// `P(the task ends in g | situation)` for each end state `g`: mass that has
    /// already ended counts for its state, active stays by [`Generator::goal_probabilities`].
    pub fn situation_goals(&self, situation: &Situation) -> Vec<(usize, f64)> {
        let d_max = situation.d_max;
        let active: Vec<f64> = situation
            .table
            .chunks(d_max)
            .map(|row| row.iter().sum())
            .collect();
        self.goal_probabilities(&active)
            .into_iter()
            .map(|(g, p)| (g, p + situation.done.get(g).copied().unwrap_or(0.0)))
            .collect()
    }

    /// `q_t = argmax_i h_t(i)` of the duration-only forward variable, `t = 1..steps`.
    pub fn deterministic(
        &self,
        start: &Start,
        steps: usize,
        goal: Option<usize>,
    ) -> Result<Vec<usize>, GenerateError> {
        let Prepared { chain, table, done } = self.prepare(start, goal)?;
        let chain = chain.as_ref().unwrap_or(&self.chain);
        let mut filter = ForwardFilter::from_table(chain, table, done);
        let mut states = Vec::with_capacity(steps);
        for t in 0..steps {
            if t > 0 {
                filter.advance();
            }
            states.push(filter.most_likely_state_from(states.last().copied()));
        }
        Ok(states)
    }

    /// Draws `q_1..q_steps`: the first state and its (remaining) duration from the
    /// start; when a stay of `i` ends, the task ends with probability `τ_i`,
    /// otherwise the next state is drawn from row `a_i·` and its duration from
    /// `p_j`, and so on; once the task has ended its last state holds to the end
    /// of the horizon (a terminal state always ends it).
    pub fn stochastic<R: Rng + ?Sized>(
        &self,
        start: &Start,
        steps: usize,
        goal: Option<usize>,
        rng: &mut R,
    ) -> Result<Vec<usize>, GenerateError> {
        let Prepared {
            chain,
            mut table,
            done,
        } = self.prepare(start, goal)?;
        let chain = chain.as_ref().unwrap_or(&self.chain);
        let d_max = chain.durations().d_max();
        let k = self.state_count();
        // Cells 0..K·d_max are (state, remaining); the K after them, "ended in i".
        table.extend_from_slice(&done);
        let cell = sample_index(&table, rng);
        let mut states = Vec::with_capacity(steps);
        if cell >= k * d_max {
            states.resize(steps, cell - k * d_max);
            return Ok(states);
        }
        let (mut state, mut left) = (cell / d_max, cell % d_max + 1);
        while states.len() < steps {
            let n = left.min(steps - states.len());
            states.extend(std::iter::repeat_n(state, n));
            let tau = chain.end_probability(state);
            if tau >= 1.0 || (tau > 0.0 && rng.random::<f64>() < tau) {
                left = usize::MAX;
                continue;
            }
            state = sample_index(chain.row(state), rng);
            left = chain.durations().sample(state, rng);
        }
        Ok(states)
    }

    /// The chain to run (restricted toward the goal, if any), the start table
    /// `P(state, remaining)` and `P(ended in state)`.
    fn prepare(&self, start: &Start, goal: Option<usize>) -> Result<Prepared, GenerateError> {
        let k = self.state_count();
        let durations = self.chain.durations();
        let d_max = durations.d_max();
        let fresh = |w: &[f64]| -> Vec<f64> {
            (0..k)
                .flat_map(|i| durations.pmf(i).iter().map(move |p| w[i] * p))
                .collect()
        };
        let one_hot = |s: usize| -> Result<Vec<f64>, GenerateError> {
            if s >= k {
                return Err(GenerateError::NoSuchState { state: s, count: k });
            }
            let mut w = vec![0.0; k];
            w[s] = 1.0;
            Ok(w)
        };
        let mut done = vec![0.0; k];
        let mut table = match start {
            Start::Initial => fresh(&self.initial),
            Start::State(s) => fresh(&one_hot(*s)?),
            Start::Distribution(w) => {
                check_distribution(w, k)?;
                fresh(w)
            }
            Start::Elapsed { state, elapsed } => {
                one_hot(*state)?;
                let mut table = vec![0.0; k * d_max];
                table[state * d_max..(state + 1) * d_max]
                    .copy_from_slice(&durations.remaining_pmf(*state, *elapsed));
                table
            }
            Start::Situation(s) => {
                if s.d_max != d_max || s.table.len() != k * d_max || s.done.len() != k {
                    return Err(GenerateError::BadStartDistribution(
                        "the situation was estimated with another model or settings".into(),
                    ));
                }
                done.clone_from(&s.done);
                s.table.clone()
            }
        };
        let chain = match goal {
            None => None,
            Some(g) => {
                let (restricted, reach) = self.chain.toward(g)?;
                for (i, row) in table.chunks_mut(d_max).enumerate() {
                    if !reach[i] {
                        row.iter_mut().for_each(|x| *x = 0.0);
                    }
                }
                // Only an ending in the goal itself is compatible with the goal.
                for (i, o) in done.iter_mut().enumerate() {
                    if i != g {
                        *o = 0.0;
                    }
                }
                Some(restricted)
            }
        };
        let total: f64 = table.iter().chain(&done).sum();
        if total <= 0.0 || !total.is_finite() {
            return Err(match goal {
                Some(g) => GenerateError::GoalUnreachable { goal: g },
                None => GenerateError::BadStartDistribution("no probability mass".into()),
            });
        }
        table.iter_mut().for_each(|x| *x /= total);
        done.iter_mut().for_each(|x| *x /= total);
        Ok(Prepared { chain, table, done })
    }
}

/// A start made ready for generation.
struct Prepared {
    /// The goal-restricted chain, if there is a goal.
    chain: Option<Chain>,
    /// `P(state, remaining)`, `[i·d_max + r − 1]`.
    table: Vec<f64>,
    /// `P(the task has ended in i)`.
    done: Vec<f64>,
}
