//! The HSMM forward variable, eq. (1), in the fast form (notes §2).
//!
//! The direct form of eq. (1) sums over every predecessor `j` and every duration
//! `d` at every step: `O(K²·d_max)`. The fast form (Yu & Kobayashi 2003) keeps a
//! table `β_t(i, r)`, the probability of being in state `i` at `t` with `r` steps
//! of the stay left (this one included), jointly with the observations so far:
//!
//! - entry: `β_1(i, r) = Π_i p_i(r) N_{1,i}`
//! - step: `E_{t+1}(i) = Σ_j (1 − τ_j) β_t(j, 1) a_ji` (stays that ended at `t` move
//!   on), then `β_{t+1}(i, r) = (β_t(i, r+1) + E_{t+1}(i) p_i(r)) · N_{t+1,i}`
//!
//! which costs `O(K·d_max + K²)` a step. `β_t(i, 1)` is exactly eq. (1)'s
//! `α_{i,t}` (a stay of `i` that ends at `t`). The task ends after a stay of `i`
//! with probability `τ_i` ([`crate::Model::end_probabilities`]; 1 for a terminal
//! state, 0 in the paper's model otherwise): that mass is absorbed, kept in
//! `ω_t(i) = (ω_{t−1}(i) + τ_i β_{t−1}(i, 1)) · N_{t,i}`, and the arm stays in `i`.
//! `h_t(i) = Σ_r β_t(i, r) + ω_t(i)` is the probability of being in `i` at `t`.
//! Every step is normalised, and the scale is accumulated in
//! [`ForwardFilter::log_scale`], so nothing underflows. For the duration-only
//! (generative) variable, pass no observation (`N_{s,i} = 1`).

use nalgebra::{DMatrix, DVector};

use crate::duration::{DurationModel, DurationSettings};
use crate::error::GenerateError;
use crate::model::Model;

/// The semi-Markov chain of a model: transitions, terminal states and durations.
#[derive(Debug, Clone)]
pub struct Chain {
    k: usize,
    /// `a_ij`, row-major.
    transitions: Vec<f64>,
    /// `τ_i`: a stay of `i` ends the task.
    end: Vec<f64>,
    terminal: Vec<bool>,
    durations: DurationModel,
}

impl Chain {
    /// The chain of a (valid) model.
    pub fn new(model: &Model, settings: DurationSettings) -> Result<Self, GenerateError> {
        let k = model.state_count();
        let transitions = (0..k)
            .flat_map(|i| (0..k).map(move |j| (i, j)))
            .map(|(i, j)| model.transitions[(i, j)])
            .collect();
        let terminal: Vec<bool> = (0..k).map(|i| model.is_terminal(i)).collect();
        Ok(Self {
            k,
            transitions,
            end: (0..k)
                .map(|i| {
                    if terminal[i] {
                        1.0
                    } else {
                        model.end_probabilities[i]
                    }
                })
                .collect(),
            terminal,
            durations: DurationModel::new(model, settings)?,
        })
    }

    /// `K`.
    pub fn state_count(&self) -> usize {
        self.k
    }

    /// `a_ij`.
    pub fn transition(&self, i: usize, j: usize) -> f64 {
        self.transitions[i * self.k + j]
    }

    /// Row `a_i·`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.transitions[i * self.k..(i + 1) * self.k]
    }

    /// Whether state `i` has no way out.
    pub fn is_terminal(&self, i: usize) -> bool {
        self.terminal[i]
    }

    /// `τ_i`: the probability that a stay of `i` ends the task.
    pub fn end_probability(&self, i: usize) -> f64 {
        self.end[i]
    }

    /// Whether the task can end in `i` (`τ_i > 0`).
    pub fn is_end_state(&self, i: usize) -> bool {
        self.end[i] > 0.0
    }

    /// Whether the chain can move from `i` to `j` (`(1 − τ_i)·a_ij > 0`).
    fn can_move(&self, i: usize, j: usize) -> bool {
        self.end[i] < 1.0 && self.transition(i, j) > 0.0
    }

    /// The duration pmfs.
    pub fn durations(&self) -> &DurationModel {
        &self.durations
    }

    /// States from which `goal` can be reached (the goal included): a search
    /// backwards from the goal, `O(K²)` whatever the chain (repeating forward
    /// sweeps until nothing changes took `O(K³)` on a cycle: seconds at 512
    /// states, in the control tick that plans).
    pub fn reaching(&self, goal: usize) -> Vec<bool> {
        let mut reach = vec![false; self.k];
        reach[goal] = true;
        let mut stack = vec![goal];
        while let Some(j) = stack.pop() {
            for (i, r) in reach.iter_mut().enumerate() {
                if !*r && self.can_move(i, j) {
                    *r = true;
                    stack.push(i);
                }
            }
        }
        reach
    }

    /// The chain restricted to sequences that can still end in `goal` (notes §3):
    /// from each state the options are the successors from which the goal is
    /// reachable, weighted `(1 − τ_i)·a_ij`, and — in the goal alone — ending, `τ_g`;
    /// they are renormalised. States that cannot reach the goal are never entered.
    /// Returns the restricted chain and the reach set.
    pub fn toward(&self, goal: usize) -> Result<(Chain, Vec<bool>), GenerateError> {
        if goal >= self.k {
            return Err(GenerateError::NoSuchState {
                state: goal,
                count: self.k,
            });
        }
        if !self.is_end_state(goal) {
            return Err(GenerateError::GoalNotEndState {
                state: goal,
                end_states: (0..self.k).filter(|&i| self.is_end_state(i)).collect(),
            });
        }
        let reach = self.reaching(goal);
        let mut out = self.clone();
        for i in 0..self.k {
            let keep_end = if i == goal { self.end[i] } else { 0.0 };
            let moving = 1.0 - self.end[i];
            let row = &mut out.transitions[i * self.k..(i + 1) * self.k];
            for (j, a) in row.iter_mut().enumerate() {
                *a = if reach[i] && reach[j] {
                    *a * moving
                } else {
                    0.0
                };
            }
            let total: f64 = row.iter().sum::<f64>() + keep_end;
            if total > 0.0 {
                row.iter_mut().for_each(|a| *a /= total);
                out.end[i] = keep_end / total;
            } else {
                out.end[i] = 1.0;
            }
            out.terminal[i] = row.iter().all(|&a| a == 0.0);
            if out.terminal[i] {
                out.end[i] = 1.0;
            }
        }
        Ok((out, reach))
    }

    /// `P(the task ends in state g | the current stay is of state i)`, as a
    /// `K × K` matrix (column `g` is zero unless `g` is an end state), the
    /// solution of `h_ig = τ_i [i = g] + (1 − τ_i) Σ_j a_ij h_jg`.
    ///
    /// Solved directly, `O(K³)` whatever the chain: iterating the equation to
    /// convergence takes as many sweeps as the chain takes to mix, which for a
    /// valid but slow-mixing model (long cycles with tiny exits) is unbounded.
    /// States from which no end state can be reached have `h_i· = 0`; on the
    /// others `I − diag(1 − τ) A` is invertible (every such state leaks mass to
    /// an ending), and the system is solved by LU.
    pub fn absorption(&self) -> DMatrix<f64> {
        let k = self.k;
        let mut h = DMatrix::<f64>::zeros(k, k);
        let ends: Vec<usize> = (0..k).filter(|&g| self.is_end_state(g)).collect();
        if ends.is_empty() {
            return h;
        }
        // States that can reach an end state: backwards from the ends.
        let mut live = vec![false; k];
        let mut stack = ends.clone();
        for &g in &ends {
            live[g] = true;
        }
        while let Some(j) = stack.pop() {
            for (i, alive) in live.iter_mut().enumerate() {
                if !*alive && self.transition(i, j) > 0.0 {
                    *alive = true;
                    stack.push(i);
                }
            }
        }
        let index: Vec<usize> = (0..k).filter(|&i| live[i]).collect();
        let n = index.len();
        let m = DMatrix::from_fn(n, n, |r, c| {
            let (i, j) = (index[r], index[c]);
            let own = if r == c { 1.0 } else { 0.0 };
            own - (1.0 - self.end[i]) * self.transition(i, j)
        });
        let b = DMatrix::from_fn(n, ends.len(), |r, c| {
            if index[r] == ends[c] {
                self.end[ends[c]]
            } else {
                0.0
            }
        });
        let Some(x) = m.lu().solve(&b) else {
            return h;
        };
        for (r, &i) in index.iter().enumerate() {
            for (c, &g) in ends.iter().enumerate() {
                h[(i, g)] = x[(r, c)].clamp(0.0, 1.0);
            }
        }
        h
    }
}

/// Gaussian observation log-likelihoods `log N(ξ | μ_i, Σ_i)`.
#[derive(Debug, Clone)]
pub struct Emissions {
    means: Vec<DVector<f64>>,
    /// Lower Cholesky factors `L_i` of `Σ_i`.
    factors: Vec<DMatrix<f64>>,
    /// `−½(D·ln 2π + ln|Σ_i|)`.
    log_norm: Vec<f64>,
}

impl Emissions {
    /// Factorises every covariance of a (valid) model.
    pub fn new(model: &Model) -> Self {
        let d = model.dimension() as f64;
        let mut factors = Vec::with_capacity(model.state_count());
        let mut log_norm = Vec::with_capacity(model.state_count());
        for s in &model.covariances {
            let l = s
                .clone()
                .cholesky()
                .expect("a validated model has positive definite covariances")
                .unpack();
            let log_det: f64 = 2.0 * l.diagonal().iter().map(|x| x.ln()).sum::<f64>();
            log_norm.push(-0.5 * (d * (2.0 * std::f64::consts::PI).ln() + log_det));
            factors.push(l);
        }
        Self {
            means: model.means.clone(),
            factors,
            log_norm,
        }
    }

    /// `D`.
    pub fn dimension(&self) -> usize {
        self.means.first().map_or(0, |m| m.len())
    }

    /// Writes `log N(x | μ_i, Σ_i)` for every state into `out`.
    pub fn log_likelihoods(&self, x: &[f64], out: &mut [f64]) {
        let d = x.len();
        let mut z = vec![0.0; d];
        for (i, o) in out.iter_mut().enumerate() {
            // Solve L z = x − μ by forward substitution; the Mahalanobis distance is ‖z‖².
            let l = &self.factors[i];
            let mu = &self.means[i];
            let mut m2 = 0.0;
            for r in 0..d {
                let mut v = x[r] - mu[r];
                for c in 0..r {
                    v -= l[(r, c)] * z[c];
                }
                z[r] = v / l[(r, r)];
                m2 += z[r] * z[r];
            }
            *o = self.log_norm[i] - 0.5 * m2;
        }
    }
}

/// A [`ForwardFilter`] without the borrow of its chain ([`ForwardFilter::suspend`],
/// [`ForwardFilter::resume`]).
#[derive(Debug, Clone, Default)]
pub struct FilterState {
    k: usize,
    d_max: usize,
    table: Table,
}

/// What a [`ForwardFilter`] holds besides its chain.
#[derive(Debug, Clone, Default)]
struct Table {
    /// `β_t(i, r)` at `[i·d_max + (offset + r − 1) mod d_max]`.
    ring: Vec<f64>,
    offset: usize,
    /// `Σ_r β_t(i, r)`.
    active: Vec<f64>,
    /// `ω_t(i)`: the task has ended in `i`.
    done: Vec<f64>,
    /// `E(i)`, scratch.
    entry: Vec<f64>,
    /// `Σ_t ln c_t`: the log of the product of the normalisers.
    log_scale: f64,
}

/// The forward table `β_t(i, r)`, advanced one step at a time.
///
/// Each state's row is a ring buffer, so that moving every stay one step closer
/// to its end is an offset change rather than a copy; the active mass of each
/// state is kept alongside. A step without observation then costs `O(K²)` for the
/// entries plus `O(d_max)` for each state that is entered.
#[derive(Debug, Clone)]
pub struct ForwardFilter<'c> {
    chain: &'c Chain,
    t: Table,
}

impl<'c> ForwardFilter<'c> {
    /// Starts at `t = 1` with `β_1(i, r) = start_i · p_i(r)` (before any observation).
    /// `start` must be a distribution over the states.
    pub fn new(chain: &'c Chain, start: &[f64]) -> Result<Self, GenerateError> {
        check_distribution(start, chain.k)?;
        let d_max = chain.durations.d_max();
        let mut table = vec![0.0; chain.k * d_max];
        for i in 0..chain.k {
            let p = chain.durations.pmf(i);
            for r in 0..d_max {
                table[i * d_max + r] = start[i] * p[r];
            }
        }
        Ok(Self::from_table(chain, table, vec![0.0; chain.k]))
    }

    /// Starts with a given joint distribution over `(state, remaining)`, laid out
    /// like [`ForwardFilter::table`], and the probabilities that the task has
    /// already ended in each state. Both are normalised together.
    pub fn from_table(chain: &'c Chain, mut table: Vec<f64>, mut done: Vec<f64>) -> Self {
        let d_max = chain.durations.d_max();
        assert_eq!(table.len(), chain.k * d_max);
        assert_eq!(done.len(), chain.k);
        let total: f64 = table.iter().chain(&done).sum();
        if total > 0.0 {
            table.iter_mut().for_each(|x| *x /= total);
            done.iter_mut().for_each(|x| *x /= total);
        }
        let active = table.chunks(d_max).map(|row| row.iter().sum()).collect();
        Self {
            chain,
            t: Table {
                ring: table,
                offset: 0,
                active,
                done,
                entry: vec![0.0; chain.k],
                log_scale: 0.0,
            },
        }
    }

    /// Starts in the middle of a task, with nothing known but the model: the state
    /// with probability `weights_i` (the priors `π_i`, which are occupancy
    /// frequencies) and the remaining duration from the stationary residual of the
    /// stay, `P(r | i) = S_i(r) / Σ_r' S_i(r')`.
    pub fn stationary(chain: &'c Chain, weights: &[f64]) -> Result<Self, GenerateError> {
        check_distribution(weights, chain.k)?;
        let d_max = chain.durations.d_max();
        let mut table = vec![0.0; chain.k * d_max];
        for i in 0..chain.k {
            let s = chain.durations.survival(i);
            let total: f64 = s.iter().sum();
            for r in 0..d_max {
                table[i * d_max + r] = weights[i] * s[r] / total;
            }
        }
        Ok(Self::from_table(chain, table, vec![0.0; chain.k]))
    }

    /// The filter without its chain, to be kept where a borrow cannot be (between
    /// calls that each advance it a little) and [`resume`](Self::resume)d on the
    /// same chain.
    pub fn suspend(self) -> FilterState {
        FilterState {
            k: self.chain.k,
            d_max: self.chain.durations.d_max(),
            table: self.t,
        }
    }

    /// A [`suspend`](Self::suspend)ed filter again, on `chain`: `None` if the
    /// state was not made on a chain of the same `K` and `d_max`.
    pub fn resume(chain: &'c Chain, state: FilterState) -> Option<Self> {
        if state.k != chain.k || state.d_max != chain.durations.d_max() {
            return None;
        }
        Some(Self {
            chain,
            t: state.table,
        })
    }

    /// The chain the filter runs on.
    pub fn chain(&self) -> &'c Chain {
        self.chain
    }

    fn d_max(&self) -> usize {
        self.chain.durations.d_max()
    }

    /// `β_t(i, r)`, normalised with [`ForwardFilter::done`], laid out
    /// `[i·d_max + r − 1]` (a copy).
    pub fn table(&self) -> Vec<f64> {
        let d_max = self.d_max();
        let mut out = Vec::with_capacity(self.t.ring.len());
        for row in self.t.ring.chunks(d_max) {
            out.extend_from_slice(&row[self.t.offset..]);
            out.extend_from_slice(&row[..self.t.offset]);
        }
        out
    }

    /// `ω_t(i)` normalised like the table: the task has ended in `i`.
    pub fn done(&self) -> &[f64] {
        &self.t.done
    }

    /// `Σ_t ln c_t`: with it, the unnormalised `β` is `table · exp(log_scale)`.
    pub fn log_scale(&self) -> f64 {
        self.t.log_scale
    }

    /// `h_t(i) = Σ_r β_t(i, r) + ω_t(i)`, normalised: `P(q_t = i | ξ_1..t)`.
    pub fn occupation(&self) -> Vec<f64> {
        (0..self.chain.k).map(|i| self.occupancy(i)).collect()
    }

    fn occupancy(&self, i: usize) -> f64 {
        // The running sum can drift below zero by rounding.
        (self.t.active[i] + self.t.done[i]).max(0.0)
    }

    /// `β_t(i, 1)`, normalised like the table: eq. (1)'s `α_{i,t}` up to the scale.
    pub fn ending(&self) -> Vec<f64> {
        let d_max = self.d_max();
        (0..self.chain.k)
            .map(|i| self.t.ring[i * d_max + self.t.offset])
            .collect()
    }

    /// The most probable state now (lowest index on ties).
    pub fn most_likely_state(&self) -> usize {
        let mut best = 0;
        for i in 1..self.chain.k {
            if self.occupancy(i) > self.occupancy(best) {
                best = i;
            }
        }
        best
    }

    /// The most probable state now, keeping `current` on a near-tie: `current`
    /// stays unless another state is more probable by more than `NEAR_TIE`
    /// (relative). Two states that are equally probable in exact arithmetic
    /// (end states of equally likely branches, once the mass has settled) then do
    /// not swap back and forth as rounding decides.
    pub fn most_likely_state_from(&self, current: Option<usize>) -> usize {
        let best = self.most_likely_state();
        match current {
            Some(c) if c < self.chain.k && c != best => {
                let (oc, ob) = (self.occupancy(c), self.occupancy(best));
                if oc >= ob * (1.0 - NEAR_TIE) {
                    c
                } else {
                    best
                }
            }
            _ => best,
        }
    }

    /// Weighs the current step by the observation log-likelihoods
    /// `log N(ξ_t | μ_i, Σ_i)` and renormalises. Fails, changing nothing, when the
    /// observation has zero probability under every state the table allows.
    pub fn observe(&mut self, log_likelihoods: &[f64]) -> Result<(), GenerateError> {
        let d_max = self.d_max();
        let top = log_likelihoods
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let weights: Vec<f64> = log_likelihoods.iter().map(|l| (l - top).exp()).collect();
        // Exact row sums, not the running ones: a tiny mass carried by rounding
        // error would be blown up by a strong observation.
        for (a, row) in self.t.active.iter_mut().zip(self.t.ring.chunks(d_max)) {
            *a = row.iter().sum();
        }
        let total: f64 = (0..self.chain.k)
            .map(|i| weights[i] * self.occupancy(i))
            .sum();
        if !(total > 0.0 && total.is_finite()) {
            return Err(GenerateError::ImpossibleObservation { index: 0 });
        }
        for (i, row) in self.t.ring.chunks_mut(d_max).enumerate() {
            let w = weights[i] / total;
            row.iter_mut().for_each(|x| *x *= w);
            self.t.done[i] *= w;
            self.t.active[i] *= w;
        }
        self.t.log_scale += top + total.ln();
        Ok(())
    }

    /// Moves from `t` to `t + 1` without an observation (`N_{t+1,i} = 1`).
    ///
    /// Mass is conserved (every ending stay either ends the task or enters a
    /// successor with a full duration pmf), so no normalisation is needed here.
    pub fn advance(&mut self) {
        let chain = self.chain;
        let (k, d_max) = (chain.k, chain.durations.d_max());
        // Stays of j that end now: τ_j of them end the task (ω), the rest enter
        // successors, E(i) = Σ_j (1 − τ_j) β_t(j, 1) a_ji.
        self.t.entry.iter_mut().for_each(|e| *e = 0.0);
        for j in 0..k {
            let cell = j * d_max + self.t.offset;
            let ending = self.t.ring[cell];
            if ending == 0.0 {
                continue;
            }
            self.t.ring[cell] = 0.0;
            self.t.active[j] -= ending;
            let tau = chain.end[j];
            self.t.done[j] += tau * ending;
            if tau < 1.0 {
                let moving = (1.0 - tau) * ending;
                for (e, a) in self.t.entry.iter_mut().zip(chain.row(j)) {
                    *e += moving * a;
                }
            }
        }
        // The emptied slot of r = 1 becomes the slot of r = d_max.
        self.t.offset = (self.t.offset + 1) % d_max;
        for i in 0..k {
            let e = self.t.entry[i];
            if e == 0.0 {
                continue;
            }
            let p = chain.durations.pmf(i);
            let row = &mut self.t.ring[i * d_max..(i + 1) * d_max];
            // Logical r − 1 = 0.. maps to slots offset.., then wraps to 0..offset.
            let (tail, head) = row.split_at_mut(self.t.offset);
            let split = d_max - self.t.offset;
            for (x, q) in head.iter_mut().zip(&p[..split]) {
                *x += e * q;
            }
            for (x, q) in tail.iter_mut().zip(&p[split..]) {
                *x += e * q;
            }
            self.t.active[i] += e;
        }
    }
}

/// Where in the task the arm is, estimated from a window of its own samples:
/// `P(state, remaining duration | ξ_1..T)` at the last sample (notes §3).
#[derive(Debug, Clone, PartialEq)]
pub struct Situation {
    /// `K × d_max` joint distribution, `[i·d_max + r − 1]`.
    pub table: Vec<f64>,
    /// `P(the task has already ended in i)`; with the table, sums to 1.
    pub done: Vec<f64>,
    /// `d_max` of the table.
    pub d_max: usize,
    /// `P(q_T = i | ξ_1..T)`.
    pub state_probabilities: Vec<f64>,
    /// `argmax_i` of [`Situation::state_probabilities`].
    pub most_likely_state: usize,
    /// Index in the window from which the estimate is drawn: 0, unless a sample
    /// was impossible under the model's dynamics and the filter restarted there.
    pub restarted_at: usize,
}

/// Relative difference of probability below which two states count as tied
/// ([`ForwardFilter::most_likely_state_from`]): far above rounding (~1e-16), far
/// below any difference evidence makes.
pub const NEAR_TIE: f64 = 1e-9;

pub(crate) fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

pub(crate) fn check_distribution(p: &[f64], k: usize) -> Result<(), GenerateError> {
    if p.len() != k {
        return Err(GenerateError::BadStartDistribution(format!(
            "{} entries for {k} states",
            p.len()
        )));
    }
    if p.iter().any(|x| !x.is_finite() || *x < 0.0) {
        return Err(GenerateError::BadStartDistribution(
            "entries must be finite and non-negative".into(),
        ));
    }
    let total: f64 = p.iter().sum();
    if (total - 1.0).abs() > 1e-6 {
        return Err(GenerateError::BadStartDistribution(format!(
            "sums to {total}, not 1"
        )));
    }
    Ok(())
}
