//! Online HSMM learning: Algorithm 1 of the paper, made exact in section 1 of the
//! algorithm notes.
//!
//! DP-means assigns each sample to the nearest Gaussian or creates a new one; the
//! assigned Gaussian gets the count form of the MAP update; transition counts,
//! start counts and Welford duration statistics are kept alongside. No sample is
//! ever stored: the memory is `O(K·D² + K²)` whatever the number of samples.

use nalgebra::{DMatrix, DVector};

use crate::error::LearnError;
use crate::model::{LearningStatistics, Model, RestStatistics, MAX_STATES};
use crate::rest::{RestDetector, RestParams, StateKind};

/// `⟨λ, γ⟩`, checked once: both finite and positive; optionally the rest-aware
/// extension ([`crate::rest`]) and a cap on `K`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnerParams {
    lambda: f64,
    gamma: f64,
    rest: Option<RestParams>,
    max_states: usize,
}

impl LearnerParams {
    /// `lambda`: distance threshold for a new state (Euclidean, in the units of the
    /// samples); `gamma`: covariance regulariser added to every covariance.
    pub fn new(lambda: f64, gamma: f64) -> Result<Self, LearnError> {
        for (name, value) in [("lambda", lambda), ("gamma", gamma)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(LearnError::BadParameter { name, value });
            }
        }
        Ok(Self {
            lambda,
            gamma,
            rest: None,
            max_states: MAX_STATES,
        })
    }

    /// Learns with the rest-aware extension ([`crate::rest`]); without it the
    /// learner is Algorithm 1 exactly.
    pub fn with_rest(mut self, rest: RestParams) -> Self {
        self.rest = Some(rest);
        self
    }

    /// Caps `K`: once the learner has `max_states` states, a sample that would open
    /// a new one is assigned to the nearest state instead (see
    /// [`Assignment::capped`]). At least 1, at most [`MAX_STATES`].
    pub fn with_max_states(mut self, max_states: usize) -> Result<Self, LearnError> {
        if !(1..=MAX_STATES).contains(&max_states) {
            return Err(LearnError::BadParameter {
                name: "max_states",
                value: max_states as f64,
            });
        }
        self.max_states = max_states;
        Ok(self)
    }

    /// The rest-aware extension's parameters, if it is on.
    pub fn rest(&self) -> Option<RestParams> {
        self.rest
    }

    /// The cap on `K`.
    pub fn max_states(&self) -> usize {
        self.max_states
    }

    /// `λ`.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// `γ`.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }
}

/// One Gaussian and its statistics.
#[derive(Debug, Clone)]
struct State {
    /// `n_i`.
    count: u64,
    /// `μ_i`.
    mean: DVector<f64>,
    /// `Σ_i`; only its lower triangle is updated, then mirrored.
    covariance: DMatrix<f64>,
    /// `s_i`.
    starts: u64,
    /// `m_i`, `μ^D_i`, `M2_i` (Welford).
    runs: u64,
    duration_mean: f64,
    duration_m2: f64,
    /// `e_i`: demonstrations that ended here.
    ends: u64,
    /// What the arm was doing when the state was opened (always `Motion` without
    /// the rest-aware extension).
    kind: StateKind,
    /// `p̄_i`: mean progress of the state's samples (progress-aware assignment,
    /// [`RestParams::progress_beta`]; 0 when it is off).
    progress_mean: f64,
}

/// The run in progress within the current demonstration.
#[derive(Debug, Clone, Copy)]
struct Run {
    state: usize,
    length: u64,
}

/// What [`OnlineLearner::observe`] did with a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Assignment {
    /// `q_t`, the state the sample was assigned to.
    pub state: usize,
    /// Whether that state was created for this sample.
    pub created: bool,
    /// The sample was farther than the threshold from every state, but `K` had
    /// reached its cap, so it went to the nearest state instead.
    pub capped: bool,
    /// The sample's kind ([`crate::rest`]; `Motion` without the extension).
    pub kind: StateKind,
    /// Two states merged after this sample's update ([`RestParams::merge`]);
    /// `state` is already the index after the merge.
    pub merged: Option<Merge>,
}

/// Two states merged into one ([`RestParams::merge`]): the statistics of
/// `removed` are now in `kept` (`kept < removed`), and every state above
/// `removed` moved down by one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Merge {
    /// The state that holds both now.
    pub kept: usize,
    /// The state that is gone (its index as it was before the merge).
    pub removed: usize,
}

impl Merge {
    /// Where state `i` (an index of before the merge) is now.
    pub fn map(&self, i: usize) -> usize {
        match i.cmp(&self.removed) {
            std::cmp::Ordering::Less => i,
            std::cmp::Ordering::Equal => self.kept,
            std::cmp::Ordering::Greater => i - 1,
        }
    }
}

/// The online learner (Algorithm 1).
///
/// ```
/// use hsmm::{LearnerParams, OnlineLearner};
/// let params = LearnerParams::new(0.3, 1e-3).unwrap();
/// let mut learner = OnlineLearner::new(params, vec!["x".into()], 0.01).unwrap();
/// learner.begin_demonstration();
/// for t in 0..100 {
///     learner.observe(&[t as f64 * 0.01]).unwrap();
/// }
/// learner.end_demonstration();
/// let model = learner.model().unwrap();
/// assert_eq!(model.state_count(), 2);
/// ```
#[derive(Debug, Clone)]
pub struct OnlineLearner {
    params: LearnerParams,
    dimension_names: Vec<String>,
    dt: f64,
    model_id: String,
    revision: u64,
    states: Vec<State>,
    /// `c_ij`, grown with the states; diagonal stays zero.
    transition_counts: Vec<Vec<u64>>,
    /// `Some` while a demonstration is running; the inner option is the open run.
    demonstration: Option<Option<Run>>,
    /// The state the last ended demonstration ended in.
    last_end: Option<usize>,
    /// Scratch for `ξ_t − μ`, so that `observe` does not allocate.
    scratch: Vec<f64>,
    /// Labels samples when the rest-aware extension is on.
    rest: Option<RestDetector>,
    /// `p`: seconds since the current motion began (progress-aware assignment).
    progress: f64,
    /// The kind of the previous sample of this demonstration (`None` before its
    /// first sample).
    previous_kind: Option<StateKind>,
    /// States this demonstration has visited (distinct visits).
    visited: Vec<bool>,
    /// Distinct visits: motions completed so far in this demonstration (the
    /// stage of a rest sample), and the kind of the previous sample.
    stage: f64,
    stage_kind: Option<StateKind>,
    /// `P`: the sample is `P` equal blocks (one per task frame, [`crate::task`]),
    /// and the distance of a sample to a state is the smallest of the blocks'
    /// distances; `1`: the plain Euclidean distance of Algorithm 1.
    blocks: usize,
}

/// `‖a − b‖²`, or with `blocks > 1` the smallest over the `blocks` equal parts
/// of `a` and `b` of the part's squared distance ([`crate::task`]).
fn distance2(a: &[f64], b: &[f64], blocks: usize) -> f64 {
    if blocks <= 1 {
        return a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    }
    let d = a.len() / blocks;
    a.chunks(d)
        .zip(b.chunks(d))
        .map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>())
        .fold(f64::INFINITY, f64::min)
}

impl OnlineLearner {
    /// A learner with no states yet, for samples of the given dimensions taken
    /// every `dt` seconds.
    pub fn new(
        params: LearnerParams,
        dimension_names: Vec<String>,
        dt: f64,
    ) -> Result<Self, LearnError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(LearnError::BadParameter {
                name: "dt",
                value: dt,
            });
        }
        check_names(&dimension_names)?;
        let d = dimension_names.len();
        Ok(Self {
            params,
            dimension_names,
            dt,
            model_id: String::new(),
            revision: 0,
            states: Vec::new(),
            transition_counts: Vec::new(),
            demonstration: None,
            last_end: None,
            scratch: vec![0.0; d],
            rest: params.rest.map(|r| RestDetector::new(r, dt, d)),
            progress: 0.0,
            previous_kind: None,
            visited: Vec::new(),
            stage: 0.0,
            stage_kind: None,
            blocks: 1,
        })
    }

    /// Samples are `blocks` equal parts (task frames); a sample's distance to a
    /// state is the smallest part's ([`crate::task`]). The dimension must divide.
    pub(crate) fn with_frame_blocks(mut self, blocks: usize) -> Self {
        debug_assert!(blocks >= 1 && self.dimension_names.len().is_multiple_of(blocks));
        self.blocks = blocks.max(1);
        self
    }

    /// Turns online merging on or off from now on (rest-aware learning only; no
    /// effect without it). Merging keeps the model exactly what the samples so far
    /// give, so a model learned without it can go on with it and vice versa.
    pub fn set_merge(&mut self, merge: bool) {
        if let Some(rest) = self.params.rest.as_mut() {
            rest.merge = merge;
        }
    }

    /// Continues learning from a saved model (its `λ`, `γ`, rest parameters, `dt`,
    /// revision and id). The model must be valid and carry its learning statistics.
    pub fn from_model(model: &Model) -> Result<Self, LearnError> {
        Self::from_model_capped(model, MAX_STATES)
    }

    /// [`OnlineLearner::from_model`] with a cap on `K` (see
    /// [`LearnerParams::with_max_states`]); a model already above the cap is an error.
    pub fn from_model_capped(model: &Model, max_states: usize) -> Result<Self, LearnError> {
        model.validate()?;
        let stats = model.statistics.as_ref().ok_or(LearnError::NoStatistics)?;
        let mut params =
            LearnerParams::new(model.lambda, model.gamma)?.with_max_states(max_states)?;
        if model.state_count() > max_states {
            return Err(LearnError::BadParameter {
                name: "max_states (below the saved model's state count)",
                value: max_states as f64,
            });
        }
        if let Some(rest) = &stats.rest {
            params = params.with_rest(rest.params);
        }
        let progress_means = stats.rest.as_ref().and_then(|r| r.progress_means.as_ref());
        let mut learner = Self::new(params, model.dimension_names.clone(), model.dt)?;
        if let (Some(detector), Some(noise)) = (
            learner.rest.as_mut(),
            stats.rest.as_ref().and_then(|r| r.noise),
        ) {
            detector.set_noise(noise);
        }
        learner.model_id = model.model_id.clone();
        learner.revision = model.revision;
        learner.transition_counts = stats.transition_counts.clone();
        learner.states = (0..model.state_count())
            .map(|i| State {
                count: stats.state_counts[i],
                mean: model.means[i].clone(),
                covariance: model.covariances[i].clone(),
                starts: stats.start_counts[i],
                runs: model.duration_counts[i],
                duration_mean: model.duration_means[i],
                duration_m2: stats.duration_m2[i],
                ends: stats.end_counts[i],
                kind: stats
                    .rest
                    .as_ref()
                    .map_or(StateKind::Motion, |r| r.kinds[i]),
                progress_mean: progress_means.map_or(0.0, |p| p[i]),
            })
            .collect();
        Ok(learner)
    }

    /// The identity written into models (see [`Model::model_id`]).
    pub fn model_id(&self) -> &str {
        &self.model_id
    }

    /// Sets the identity written into models (see [`Model::model_id`]).
    pub fn set_model_id(&mut self, id: impl Into<String>) {
        self.model_id = id.into();
    }

    /// The parameters `⟨λ, γ⟩`.
    pub fn params(&self) -> LearnerParams {
        self.params
    }

    /// The sampling period the learner assumes.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The dimension names.
    pub fn dimension_names(&self) -> &[String] {
        &self.dimension_names
    }

    /// `K`.
    pub fn state_count(&self) -> usize {
        self.states.len()
    }

    /// Grows by at least one whenever any parameter of the model changes.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// Whether a demonstration is running.
    pub fn in_demonstration(&self) -> bool {
        self.demonstration.is_some()
    }

    /// Starts a demonstration (`prev := none`). A demonstration already running
    /// is ended first, so that its last run is counted.
    pub fn begin_demonstration(&mut self) {
        self.end_demonstration();
        self.demonstration = Some(None);
        self.previous_kind = None;
        self.visited.clear();
        self.stage = 0.0;
        self.stage_kind = None;
        self.visited.resize(self.states.len(), false);
        if let Some(rest) = &mut self.rest {
            rest.begin();
        }
    }

    /// Learns from one sample `ξ_t` (steps 1 and 2 of the notes). A sample of the
    /// wrong size or with a non-finite value is refused and changes nothing.
    pub fn observe(&mut self, sample: &[f64]) -> Result<Assignment, LearnError> {
        if self.demonstration.is_none() {
            return Err(LearnError::NoDemonstration);
        }
        self.check_sample(sample)?;
        let assignment = self.assign(sample);
        let q = assignment.state;
        if self.visited.len() < self.states.len() {
            self.visited.resize(self.states.len(), false);
        }
        self.visited[q] = true;
        // A merge in `assign` has already moved the open run to its new index.
        let run = self.demonstration.flatten();
        // Step 2: the sequence statistics.
        let run = match run {
            None => {
                self.states[q].starts += 1;
                Run {
                    state: q,
                    length: 1,
                }
            }
            Some(r) if r.state == q => Run {
                state: q,
                length: r.length + 1,
            },
            Some(r) => {
                self.close_run(r);
                self.transition_counts[r.state][q] += 1;
                Run {
                    state: q,
                    length: 1,
                }
            }
        };
        self.demonstration = Some(Some(run));
        self.revision += 1;
        Ok(assignment)
    }

    /// Ends the demonstration: the last state's run is closed (its duration counts)
    /// and the state is counted as one the task ended in (`e_i += 1`).
    /// Does nothing when no demonstration is running; an empty demonstration
    /// changes nothing.
    pub fn end_demonstration(&mut self) {
        if let Some(Some(run)) = self.demonstration.take() {
            self.close_run(run);
            self.states[run.state].ends += 1;
            self.revision += 1;
            self.last_end = Some(run.state);
        }
    }

    /// The state the last demonstration ended in (since this learner was made).
    pub fn last_end_state(&self) -> Option<usize> {
        self.last_end
    }

    /// Abandons the running demonstration without closing its last run (e.g. when
    /// the input stream broke). Samples already learned stay learned.
    pub fn abort_demonstration(&mut self) {
        self.demonstration = None;
    }

    /// `θ*`: the model as it stands, or `None` before the first sample.
    /// A run still open is not counted in the durations until the demonstration ends.
    pub fn model(&self) -> Option<Model> {
        if self.states.is_empty() {
            return None;
        }
        let k = self.states.len();
        let n_total: u64 = self.states.iter().map(|s| s.count).sum();
        let s_total: u64 = self.states.iter().map(|s| s.starts).sum();
        // Each row total once: O(K²) for the whole matrix, not O(K³).
        let row_totals: Vec<u64> = self
            .transition_counts
            .iter()
            .map(|row| row.iter().sum())
            .collect();
        let transitions = DMatrix::from_fn(k, k, |i, j| {
            if row_totals[i] == 0 {
                0.0
            } else {
                self.transition_counts[i][j] as f64 / row_totals[i] as f64
            }
        });
        let end_probabilities = (0..k)
            .map(|i| {
                let out = row_totals[i];
                if out == 0 {
                    1.0
                } else {
                    let e = self.states[i].ends;
                    e as f64 / (e + out) as f64
                }
            })
            .collect();
        Some(Model {
            model_id: self.model_id.clone(),
            revision: self.revision,
            dimension_names: self.dimension_names.clone(),
            dt: self.dt,
            lambda: self.params.lambda,
            gamma: self.params.gamma,
            priors: self
                .states
                .iter()
                .map(|s| s.count as f64 / n_total as f64)
                .collect(),
            initial: self
                .states
                .iter()
                .map(|s| s.starts as f64 / s_total as f64)
                .collect(),
            means: self.states.iter().map(|s| s.mean.clone()).collect(),
            covariances: self.states.iter().map(|s| s.covariance.clone()).collect(),
            transitions,
            end_probabilities,
            duration_counts: self.states.iter().map(|s| s.runs).collect(),
            duration_means: self.states.iter().map(|s| s.duration_mean).collect(),
            duration_variances: self
                .states
                .iter()
                .map(|s| {
                    if s.runs >= 2 {
                        s.duration_m2 / (s.runs - 1) as f64
                    } else {
                        0.0
                    }
                })
                .collect(),
            goal_names: Vec::new(),
            statistics: Some(LearningStatistics {
                state_counts: self.states.iter().map(|s| s.count).collect(),
                start_counts: self.states.iter().map(|s| s.starts).collect(),
                transition_counts: self.transition_counts.clone(),
                duration_m2: self.states.iter().map(|s| s.duration_m2).collect(),
                end_counts: self.states.iter().map(|s| s.ends).collect(),
                rest: self.params.rest.map(|params| RestStatistics {
                    params,
                    kinds: self.states.iter().map(|s| s.kind).collect(),
                    progress_means: params
                        .progress()
                        .then(|| self.states.iter().map(|s| s.progress_mean).collect()),
                    noise: self.rest.as_ref().and_then(|d| d.noise()),
                }),
            }),
        })
    }

    fn check_sample(&self, sample: &[f64]) -> Result<(), LearnError> {
        if sample.len() != self.dimension_names.len() {
            return Err(LearnError::WrongDimension {
                expected: self.dimension_names.len(),
                found: sample.len(),
            });
        }
        if let Some((index, &value)) = sample.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(LearnError::NotFinite {
                index,
                name: self.dimension_names[index].clone(),
                value,
            });
        }
        Ok(())
    }

    /// Step 1: DP-means assignment and the MAP update of the assigned Gaussian.
    /// With the rest-aware extension, only states of the sample's own kind are
    /// candidates, and rest states use `λ_rest` ([`crate::rest`]); with
    /// progress-aware assignment, motion samples are compared with motion states
    /// on `ξ = [q, β·p]`.
    fn assign(&mut self, x: &[f64]) -> Assignment {
        let (kind, lambda) = match &mut self.rest {
            None => (StateKind::Motion, self.params.lambda),
            Some(detector) => {
                let kind = detector.label(x);
                let lambda = match kind {
                    StateKind::Rest => detector.params().lambda,
                    StateKind::Start | StateKind::Motion => self.params.lambda,
                };
                (kind, lambda)
            }
        };
        let progress = self.advance_progress(kind);
        let stage = self.advance_stage(kind);
        let p = stage.or(progress).unwrap_or(0.0);
        let best = self.nearest_acyclic(x, kind, progress.or(stage));
        if let Some((q, d2)) = best {
            if d2.sqrt() <= lambda {
                self.update_state(q, x, p);
                let merged = self.merge_near(q);
                return Assignment {
                    state: merged.map_or(q, |m| m.map(q)),
                    created: false,
                    capped: false,
                    kind,
                    merged,
                };
            }
        }
        if self.states.len() >= self.params.max_states {
            // At the cap: the nearest state of the same kind, or of any kind.
            let (q, _) = best
                .or_else(|| self.nearest(x, None, progress, &[]))
                .expect("a capped learner has states");
            self.update_state(q, x, p);
            let merged = self.merge_near(q);
            return Assignment {
                state: merged.map_or(q, |m| m.map(q)),
                created: false,
                capped: true,
                kind,
                merged,
            };
        }
        // A new state is farther than λ from every state of its kind: nothing to
        // merge it with.
        self.create_state(x, kind, p);
        Assignment {
            state: self.states.len() - 1,
            created: true,
            capped: false,
            kind,
            merged: None,
        }
    }

    /// With [`RestParams::merge`]: merges state `q` (just updated) with the
    /// nearest state of its kind whose mean lies within the kind's threshold and
    /// that no transition joins to `q` (lowest index on ties). Between motion
    /// states with progress-aware assignment, the distance is over `[μ, β·p̄]`.
    fn merge_near(&mut self, q: usize) -> Option<Merge> {
        let rest = self.params.rest.filter(|r| r.merge)?;
        let kind = self.states[q].kind;
        let lambda = match kind {
            StateKind::Rest => rest.lambda,
            StateKind::Start | StateKind::Motion => self.params.lambda,
        };
        let mut best: Option<(usize, f64)> = None;
        for (j, s) in self.states.iter().enumerate() {
            if j == q
                || s.kind != kind
                || self.transition_counts[q][j] != 0
                || self.transition_counts[j][q] != 0
            {
                continue;
            }
            if rest.distinct_visits
                && ((kind == StateKind::Rest && s.progress_mean != self.states[q].progress_mean)
                    || (self.visited.get(q) == Some(&true) && self.visited.get(j) == Some(&true))
                    || self.reaches(q, j)
                    || self.reaches(j, q))
            {
                // Distinct visits: the merge would close a cycle.
                continue;
            }
            let mut d2 = if self.blocks <= 1 {
                (&s.mean - &self.states[q].mean).norm_squared()
            } else {
                distance2(
                    s.mean.as_slice(),
                    self.states[q].mean.as_slice(),
                    self.blocks,
                )
            };
            if kind == StateKind::Motion && rest.progress() {
                let t = rest.progress_beta * (s.progress_mean - self.states[q].progress_mean);
                d2 += t * t;
            }
            if best.is_none_or(|(_, b)| d2 < b) {
                best = Some((j, d2));
            }
        }
        let (j, d2) = best?;
        if d2.sqrt() > lambda {
            return None;
        }
        Some(
            self.merge_states(q, j)
                .expect("a same-kind, unjoined pair merges"),
        )
    }

    /// [`nearest`](Self::nearest) of `kind`; with distinct visits, a state from
    /// which the transitions lead back to the current run's state is passed
    /// over (joining it would close a cycle), and the next nearest is taken.
    fn nearest_acyclic(
        &self,
        x: &[f64],
        kind: StateKind,
        progress: Option<f64>,
    ) -> Option<(usize, f64)> {
        let distinct = self.params.rest.is_some_and(|r| r.distinct_visits);
        let current = self.demonstration.flatten().map(|r| r.state);
        let mut excluded = Vec::new();
        loop {
            let best = self.nearest(x, Some(kind), progress, &excluded);
            match (best, current) {
                (Some((q, _)), Some(c)) if distinct && q != c && self.reaches(q, c) => {
                    excluded.push(q);
                }
                _ => return best,
            }
        }
    }

    /// Whether the transition counts lead from state `a` to state `b` (one or
    /// more steps; `O(K²)`).
    fn reaches(&self, a: usize, b: usize) -> bool {
        let k = self.states.len();
        let mut seen = vec![false; k];
        let mut stack = vec![a];
        seen[a] = true;
        while let Some(i) = stack.pop() {
            for (j, &c) in self.transition_counts[i].iter().enumerate() {
                if c > 0 && !seen[j] {
                    if j == b {
                        return true;
                    }
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        false
    }

    /// Merges states `a` and `b` into one, as if every sample of both had been
    /// assigned to it: `n = n_a + n_b`, `μ = μ_a + (μ_b − μ_a)·n_b/n`,
    /// `Σ = (n_a Σ_a + n_b Σ_b)/n + n_a n_b/n² (μ_b − μ_a)(μ_b − μ_a)ᵀ` (both
    /// carry the same `γI`, so it stays once), start, end and transition counts
    /// added, the mean progress `p̄ = (n_a p̄_a + n_b p̄_b)/n`, and the duration
    /// statistics pooled (Chan et al.:
    /// `m = m_a + m_b`, `μ^D = μ^D_a + δ m_b/m`, `M2 = M2_a + M2_b + δ² m_a m_b/m`,
    /// `δ = μ^D_b − μ^D_a`). The lower index is kept. The two must differ, be of
    /// one kind, and no transition may join them (their runs would have been one:
    /// not recoverable without the samples); otherwise nothing changes. A run open
    /// in either continues in the merged state.
    pub fn merge_states(&mut self, a: usize, b: usize) -> Result<Merge, LearnError> {
        let k = self.states.len();
        let (kept, removed) = (a.min(b), a.max(b));
        if a == b || removed >= k {
            return Err(LearnError::BadMerge(format!(
                "states {a} and {b} of {k}: need two different existing states"
            )));
        }
        if self.states[a].kind != self.states[b].kind {
            return Err(LearnError::BadMerge(format!(
                "state {a} is {}, state {b} is {}",
                self.states[a].kind.name(),
                self.states[b].kind.name()
            )));
        }
        if self.transition_counts[a][b] != 0 || self.transition_counts[b][a] != 0 {
            return Err(LearnError::BadMerge(format!(
                "a transition joins states {a} and {b}"
            )));
        }
        let gone = self.states.remove(removed);
        if self.visited.len() > removed {
            let v = self.visited.remove(removed);
            self.visited[kept] |= v;
        }
        let s = &mut self.states[kept];
        let (na, nb) = (s.count as f64, gone.count as f64);
        let n = na + nb;
        s.progress_mean = (na * s.progress_mean + nb * gone.progress_mean) / n;
        let delta = &gone.mean - &s.mean;
        let d = delta.len();
        let w_outer = na * nb / (n * n);
        for c in 0..d {
            for r in c..d {
                let value = (na * s.covariance[(r, c)] + nb * gone.covariance[(r, c)]) / n
                    + w_outer * delta[r] * delta[c];
                s.covariance[(r, c)] = value;
                s.covariance[(c, r)] = value;
            }
        }
        s.mean += delta * (nb / n);
        s.count += gone.count;
        s.starts += gone.starts;
        s.ends += gone.ends;
        let runs = s.runs + gone.runs;
        if runs > 0 {
            let (ma, mb, m) = (s.runs as f64, gone.runs as f64, runs as f64);
            let dd = gone.duration_mean - s.duration_mean;
            s.duration_mean += dd * mb / m;
            s.duration_m2 += gone.duration_m2 + dd * dd * ma * mb / m;
        }
        s.runs = runs;
        let row = self.transition_counts.remove(removed);
        for (c, v) in self.transition_counts[kept].iter_mut().zip(&row) {
            *c += v;
        }
        for r in &mut self.transition_counts {
            let v = r.remove(removed);
            r[kept] += v;
        }
        let merge = Merge { kept, removed };
        if let Some(Some(run)) = &mut self.demonstration {
            run.state = merge.map(run.state);
        }
        self.last_end = self.last_end.map(|e| merge.map(e));
        self.revision += 1;
        Ok(merge)
    }

    /// `argmin_i ‖ξ − μ_i‖²` over the states of `kind` (all states for `None`),
    /// lowest index on ties (strict `<`). Squared distances order the same way; λ
    /// is compared against the plain norm. `progress`: the progress `p` of a
    /// motion sample with progress-aware assignment on; then a motion state's
    /// distance also has `(β(p − p̄_i))²`.
    fn nearest(
        &self,
        x: &[f64],
        kind: Option<StateKind>,
        progress: Option<f64>,
        excluded: &[usize],
    ) -> Option<(usize, f64)> {
        let beta = self.params.rest.map_or(0.0, |r| r.progress_beta);
        let distinct = kind.is_some() && self.params.rest.is_some_and(|r| r.distinct_visits);
        let current = self.demonstration.flatten().map(|r| r.state);
        let mut best: Option<(usize, f64)> = None;
        for (i, s) in self.states.iter().enumerate() {
            if kind.is_some_and(|k| k != s.kind) || excluded.contains(&i) {
                continue;
            }
            if distinct && self.visited.get(i) == Some(&true) && current != Some(i) {
                // Distinct visits: a state this demonstration has left.
                continue;
            }
            if distinct && s.kind == StateKind::Rest && progress != Some(s.progress_mean) {
                // Distinct visits: a rest of another stage.
                continue;
            }
            let mut d2 = distance2(x, s.mean.as_slice(), self.blocks);
            if let (Some(p), StateKind::Motion) = (progress, s.kind) {
                let t = beta * (p - s.progress_mean);
                d2 += t * t;
            }
            if best.is_none_or(|(_, b)| d2 < b) {
                best = Some((i, d2));
            }
        }
        best
    }

    /// Progress-aware assignment ([`RestParams::progress_beta`]): advances `p`
    /// by one sample of `kind` (`0` at the first motion sample after a start or a
    /// rest or at the start of the demonstration, `+dt` per further motion
    /// sample) and returns it for a motion sample; `None` for other kinds, or
    /// when it is off.
    fn advance_progress(&mut self, kind: StateKind) -> Option<f64> {
        if !self.params.rest.is_some_and(|r| r.progress()) {
            return None;
        }
        let previous = self.previous_kind.replace(kind);
        if kind != StateKind::Motion {
            return None;
        }
        if previous == Some(StateKind::Motion) {
            self.progress += self.dt;
        } else {
            self.progress = 0.0;
        }
        Some(self.progress)
    }

    /// Distinct visits ([`RestParams::distinct_visits`]): the stage of a rest
    /// sample, the number of motions its demonstration has completed (a rest
    /// state's `p̄` is its stage, exactly: every sample in it has the same);
    /// `None` for other kinds or when it is off.
    fn advance_stage(&mut self, kind: StateKind) -> Option<f64> {
        if !self.params.rest.is_some_and(|r| r.distinct_visits) {
            return None;
        }
        let previous = self.stage_kind.replace(kind);
        if kind != StateKind::Rest {
            return None;
        }
        if previous == Some(StateKind::Motion) {
            self.stage += 1.0;
        }
        Some(self.stage)
    }

    /// `n = 1, μ = ξ, Σ = γI`, `p̄ = p`, and a new row and column of transition
    /// counts.
    fn create_state(&mut self, x: &[f64], kind: StateKind, progress: f64) {
        let d = x.len();
        self.states.push(State {
            count: 1,
            mean: DVector::from_column_slice(x),
            covariance: DMatrix::identity(d, d) * self.params.gamma,
            starts: 0,
            runs: 0,
            duration_mean: 0.0,
            duration_m2: 0.0,
            ends: 0,
            kind,
            progress_mean: progress,
        });
        for row in &mut self.transition_counts {
            row.push(0);
        }
        self.transition_counts.push(vec![0; self.states.len()]);
    }

    /// The count form of the MAP update (notes §1):
    /// `μ' = μ + (ξ − μ)/(n+1)`,
    /// `Σ' = n/(n+1)·(Σ + (μ − μ')(μ − μ')ᵀ) + 1/(n+1)·((ξ − μ')(ξ − μ')ᵀ + γI)`.
    ///
    /// With `v = ξ − μ`: `μ − μ' = −v/(n+1)` and `ξ − μ' = n·v/(n+1)`, so the update
    /// collapses to one rank-one term, `Σ' = n/(n+1)·Σ + n/(n+1)²·vvᵀ + γ/(n+1)·I`,
    /// which is what is computed (same value, fewer operations).
    ///
    /// With progress-aware assignment, also `p̄' = p̄ + (p − p̄)/(n+1)` (`p = 0`
    /// for a start or rest sample).
    fn update_state(&mut self, q: usize, x: &[f64], progress: f64) {
        let gamma = self.params.gamma;
        let track = self.params.rest.is_some_and(|r| r.progress());
        let s = &mut self.states[q];
        let n = s.count as f64;
        if track {
            s.progress_mean += (progress - s.progress_mean) / (n + 1.0);
        }
        let v = &mut self.scratch;
        for (vi, (xi, mi)) in v.iter_mut().zip(x.iter().zip(s.mean.iter())) {
            *vi = xi - mi;
        }
        let w_old = n / (n + 1.0);
        let w_outer = n / ((n + 1.0) * (n + 1.0));
        let w_gamma = gamma / (n + 1.0);
        let d = x.len();
        for c in 0..d {
            for r in c..d {
                let mut value = w_old * s.covariance[(r, c)] + w_outer * v[r] * v[c];
                if r == c {
                    value += w_gamma;
                }
                s.covariance[(r, c)] = value;
                s.covariance[(c, r)] = value;
            }
        }
        for (m, vi) in s.mean.iter_mut().zip(v.iter()) {
            *m += vi / (n + 1.0);
        }
        s.count += 1;
    }

    /// Step 3: close a run of state `i` with length `d` (Welford).
    fn close_run(&mut self, run: Run) {
        let s = &mut self.states[run.state];
        let d = run.length as f64;
        s.runs += 1;
        let delta = d - s.duration_mean;
        s.duration_mean += delta / s.runs as f64;
        s.duration_m2 += delta * (d - s.duration_mean);
    }
}

fn check_names(names: &[String]) -> Result<(), LearnError> {
    if names.is_empty() {
        return Err(LearnError::BadDimensions("no dimension names".into()));
    }
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(LearnError::BadDimensions(format!("name {i} is empty")));
        }
        if names[..i].contains(name) {
            return Err(LearnError::BadDimensions(format!("{name:?} appears twice")));
        }
    }
    Ok(())
}
