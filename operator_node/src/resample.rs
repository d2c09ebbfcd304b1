//! Resampling onto the model's fixed period.
//!
//! The learner counts durations in samples (algorithm notes §1: "the learner must
//! see samples at a fixed period `dt`"), so whatever the publisher's rate —
//! 20 Hz, 1 kHz, jittery or bursty — the samples are first put on the grid
//! `t₀ + n·dt`, `t₀` the time of the first sample. Grid point `t` between input
//! samples `(t_a, q_a)` and `(t_b, q_b)` is the linear interpolation
//!
//! `q(t) = (1 − w)·q_a + w·q_b`, `w = (t − t_a) / (t_b − t_a)`,
//!
//! with `t − t_a` and `t_b − t_a` exact integer nanoseconds converted to `f64`
//! before the division (so `w` is exactly 0 at `t_a` and 1 at `t_b`). A grid point is
//! emitted as soon as the input sample at or after it has arrived; the last grid
//! point is at or before the last input sample. Times must increase strictly (the
//! caller drops the others).

/// Linear interpolation of a stream of timed samples onto `t₀ + n·dt`.
#[derive(Debug, Clone)]
pub struct Resampler {
    dt_ns: i64,
    /// The last input sample.
    prev_t: i64,
    prev_q: Vec<f64>,
    started: bool,
    /// The next grid time.
    next_t: i64,
    /// Grid samples emitted since the last reset.
    emitted: u64,
    /// Scratch for one grid sample.
    out: Vec<f64>,
}

impl Resampler {
    /// A resampler for samples of `dimension` values onto steps of `dt_ns` (> 0).
    pub fn new(dt_ns: i64, dimension: usize) -> Self {
        assert!(dt_ns > 0, "dt must be positive");
        Self {
            dt_ns,
            prev_t: 0,
            prev_q: vec![0.0; dimension],
            started: false,
            next_t: 0,
            emitted: 0,
            out: vec![0.0; dimension],
        }
    }

    /// Forgets the stream: the next sample is a new `t₀`.
    pub fn reset(&mut self) {
        self.started = false;
        self.emitted = 0;
    }

    /// Whether a sample has been pushed since the last reset.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Time of the last input sample, if any since the last reset.
    pub fn last_time(&self) -> Option<i64> {
        self.started.then_some(self.prev_t)
    }

    /// Grid samples emitted since the last reset.
    pub fn emitted(&self) -> u64 {
        self.emitted
    }

    /// Whether `t` may come next (later than the last sample).
    pub fn accepts(&self, t: i64) -> bool {
        !self.started || t > self.prev_t
    }

    /// Adds the sample `q` at time `t` (ns) and calls `emit(grid time, sample)` for
    /// every grid sample it completes, oldest first. A `t` that is not later than the
    /// previous one is ignored (check [`Resampler::accepts`] first).
    pub fn push(&mut self, t: i64, q: &[f64], mut emit: impl FnMut(i64, &[f64])) {
        debug_assert_eq!(q.len(), self.prev_q.len());
        if !self.started {
            self.started = true;
            self.prev_t = t;
            self.prev_q.copy_from_slice(q);
            self.next_t = t.saturating_add(self.dt_ns);
            self.emitted = 1;
            emit(t, q);
            return;
        }
        if t <= self.prev_t {
            return;
        }
        let span = (t - self.prev_t) as f64;
        while self.next_t <= t {
            let w = (self.next_t - self.prev_t) as f64 / span;
            for ((o, a), b) in self.out.iter_mut().zip(&self.prev_q).zip(q) {
                *o = (1.0 - w) * a + w * b;
            }
            emit(self.next_t, &self.out);
            self.emitted += 1;
            self.next_t = self.next_t.saturating_add(self.dt_ns);
        }
        self.prev_t = t;
        self.prev_q.copy_from_slice(q);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(r: &mut Resampler, samples: &[(i64, f64)]) -> Vec<f64> {
        let mut out = Vec::new();
        for &(t, x) in samples {
            r.push(t, &[x], |_, q| out.push(q[0]));
        }
        out
    }

    #[test]
    fn interpolates_onto_the_grid() {
        let mut r = Resampler::new(10, 1);
        // 25 ns apart: grid 0, 10, 20 from the first pair, 30, 40, 50 from the second.
        let out = run(&mut r, &[(0, 0.0), (25, 2.5), (50, 0.0)]);
        assert_eq!(out, vec![0.0, 1.0, 2.0, 2.0, 1.0, 0.0]);
        assert_eq!(r.emitted(), 6);
    }

    #[test]
    fn exact_at_input_samples_and_ignores_old_times() {
        let mut r = Resampler::new(10, 1);
        let out = run(
            &mut r,
            &[(100, 0.3), (110, 0.7), (110, 9.0), (105, 9.0), (120, 0.1)],
        );
        assert_eq!(out, vec![0.3, 0.7, 0.1]);
        r.reset();
        let out = run(&mut r, &[(7, 5.0), (9, 5.5)]);
        assert_eq!(out, vec![5.0]);
        assert!(r.accepts(10) && !r.accepts(9));
    }

    #[test]
    fn a_gap_is_bridged_by_a_straight_line() {
        let mut r = Resampler::new(10, 1);
        let out = run(&mut r, &[(0, 0.0), (100, 10.0)]);
        assert_eq!(out.len(), 11);
        for (n, x) in out.iter().enumerate() {
            assert!((x - n as f64).abs() < 1e-12);
        }
    }
}
