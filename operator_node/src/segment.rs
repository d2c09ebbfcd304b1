//! Automatic segmentation of demonstrations by arm motion.
//!
//! Works on the resampled grid (so it is independent of the publisher's rate). The
//! joint speed of grid sample `n` is, with a window (`window_steps = W > 0`, the
//! default), the norm of the least-squares slope over the last `W` grid samples
//! (`hsmm::SpeedEstimator`, the speed of rest-aware learning: white joint noise
//! of variance `σ²` moves it by `σ/√(S·dt²)`, `S = W(W²−1)/12`, instead of
//! `√2·σ/dt`), and both thresholds are raised by `max(1, k·v_n/stop_speed)`,
//! `v_n` the speed of the noise floor measured online from the stream's third
//! differences (`k` = `noise_multiple`); until `W` samples of the stream are in,
//! the speed counts as 0. Without a window (`W = 0`) it is one difference,
//! `v_n = ‖q_n − q_{n−1}‖₂ / dt`. With two thresholds (hysteresis,
//! `stop_speed < start_speed`):
//!
//! - **idle → moving** when `v > start_speed` for `start_steps` consecutive steps;
//!   the demonstration then begins `pre_roll_steps` before the first of them (the
//!   motion starts before it is fast enough to be told from noise);
//! - **moving → idle** when `v < stop_speed` for `stop_steps` consecutive steps; those
//!   resting steps belong to the demonstration (the end state's duration counts).
//!
//! A demonstration shorter than `min_steps` is discarded. To decide that without
//! learning and then unlearning, its first `min_steps` samples are held back and
//! handed to the learner only once it is long enough; from then on every sample goes
//! straight through. So at most `max(min_steps, pre_roll_steps + start_steps)`
//! samples are ever held.

use std::collections::VecDeque;

use hsmm::SpeedEstimator;

use crate::settings::Segmentation;

/// Where the segmenter's decisions go (the session's learner).
pub trait Sink {
    /// A demonstration begins.
    fn begin(&mut self);
    /// One grid sample (at grid time `t`) of the running demonstration.
    fn sample(&mut self, t: i64, q: &[f64]);
    /// The demonstration ends.
    fn end(&mut self);
    /// A candidate of `len` samples was too short and is dropped.
    fn discard(&mut self, len: usize);
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Idle,
    /// Moving, but not yet `min_steps` long: samples held in `held`.
    Pending,
    /// Long enough: samples go to the sink as they come.
    Running,
}

/// The segmentation state machine.
#[derive(Debug, Clone)]
pub struct Segmenter {
    cfg: Segmentation,
    dt: f64,
    phase: Phase,
    prev: Vec<f64>,
    has_prev: bool,
    above: usize,
    below: usize,
    /// Idle: the last `pre_roll_steps + start_steps` samples. Pending: the held
    /// samples of the candidate. With their grid times.
    held: VecDeque<(i64, Vec<f64>)>,
    /// Recycled rows.
    spare: Vec<Vec<f64>>,
    /// The speed over a window (`cfg.window_steps > 0`).
    window: Option<SpeedEstimator>,
}

impl Segmenter {
    /// A segmenter for samples of `dimension` values every `dt` seconds.
    pub fn new(cfg: Segmentation, dt: f64, dimension: usize) -> Self {
        Self {
            cfg,
            dt,
            phase: Phase::Idle,
            prev: vec![0.0; dimension],
            has_prev: false,
            above: 0,
            below: 0,
            held: VecDeque::new(),
            spare: Vec::new(),
            window: (cfg.window_steps > 0)
                .then(|| SpeedEstimator::new(cfg.window_steps, dt, dimension)),
        }
    }

    /// The factor both speeds are raised by for the measured noise (1 without a
    /// window or with `noise_multiple` 0).
    pub fn threshold_scale(&self) -> f64 {
        match &self.window {
            Some(w) if self.cfg.noise_multiple > 0.0 => {
                (self.cfg.noise_multiple * w.noise_speed() / self.cfg.stop_speed).max(1.0)
            }
            _ => 1.0,
        }
    }

    /// Whether a demonstration (possibly still too short to be kept) is under way.
    pub fn is_moving(&self) -> bool {
        self.phase != Phase::Idle
    }

    /// Whether a demonstration has been handed to the sink and is running.
    pub fn is_running(&self) -> bool {
        self.phase == Phase::Running
    }

    /// Samples held back right now (bounded, see the module docs).
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// One grid sample, at grid time `t`.
    pub fn push(&mut self, t: i64, q: &[f64], sink: &mut impl Sink) {
        let speed = if let Some(w) = &mut self.window {
            // Compared with thresholds raised by the noise: the same as the
            // speed divided by the factor.
            w.push(q).unwrap_or(0.0) / self.threshold_scale()
        } else if self.has_prev {
            let d2: f64 = q
                .iter()
                .zip(&self.prev)
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            d2.sqrt() / self.dt
        } else {
            0.0
        };
        self.prev.copy_from_slice(q);
        self.has_prev = true;
        match self.phase {
            Phase::Idle => {
                self.above = if speed > self.cfg.start_speed {
                    self.above + 1
                } else {
                    0
                };
                self.hold(t, q);
                let keep = self.cfg.pre_roll_steps + self.cfg.start_steps;
                while self.held.len() > keep {
                    let (_, row) = self.held.pop_front().expect("non-empty");
                    self.spare.push(row);
                }
                if self.above >= self.cfg.start_steps {
                    self.phase = Phase::Pending;
                    self.below = 0;
                    self.confirm_if_long(sink);
                }
            }
            Phase::Pending => {
                self.hold(t, q);
                self.update_below(speed);
                self.confirm_if_long(sink);
                if self.phase == Phase::Pending && self.below >= self.cfg.stop_steps {
                    let len = self.held.len();
                    self.go_idle();
                    sink.discard(len);
                }
            }
            Phase::Running => {
                sink.sample(t, q);
                self.update_below(speed);
                if self.below >= self.cfg.stop_steps {
                    self.go_idle();
                    sink.end();
                }
            }
        }
        if self.phase == Phase::Running && self.below >= self.cfg.stop_steps {
            // Confirmed and stopped on the same sample.
            self.go_idle();
            sink.end();
        }
    }

    /// Ends what is under way (a running demonstration ends, a candidate is
    /// discarded) and forgets the stream: the next sample has no predecessor.
    pub fn finish(&mut self, sink: &mut impl Sink) {
        match self.phase {
            Phase::Idle => {}
            Phase::Pending => {
                let len = self.held.len();
                sink.discard(len);
            }
            Phase::Running => sink.end(),
        }
        self.go_idle();
        self.has_prev = false;
        if let Some(w) = &mut self.window {
            w.begin();
        }
    }

    fn update_below(&mut self, speed: f64) {
        self.below = if speed < self.cfg.stop_speed {
            self.below + 1
        } else {
            0
        };
    }

    fn hold(&mut self, t: i64, q: &[f64]) {
        let mut row = self.spare.pop().unwrap_or_default();
        row.clear();
        row.extend_from_slice(q);
        self.held.push_back((t, row));
    }

    fn confirm_if_long(&mut self, sink: &mut impl Sink) {
        if self.held.len() >= self.cfg.min_steps {
            sink.begin();
            while let Some((t, row)) = self.held.pop_front() {
                sink.sample(t, &row);
                self.spare.push(row);
            }
            self.phase = Phase::Running;
        }
    }

    fn go_idle(&mut self) {
        self.phase = Phase::Idle;
        self.above = 0;
        self.below = 0;
        self.spare.extend(self.held.drain(..).map(|(_, row)| row));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default, Debug)]
    struct Log {
        events: Vec<String>,
        samples: Vec<f64>,
    }

    impl Sink for Log {
        fn begin(&mut self) {
            self.events.push("begin".into());
        }
        fn sample(&mut self, _t: i64, q: &[f64]) {
            self.samples.push(q[0]);
        }
        fn end(&mut self) {
            self.events.push(format!("end {}", self.samples.len()));
        }
        fn discard(&mut self, len: usize) {
            self.events.push(format!("discard {len}"));
        }
    }

    fn cfg() -> Segmentation {
        Segmentation {
            start_speed: 1.0,
            stop_speed: 0.5,
            start_steps: 2,
            stop_steps: 3,
            min_steps: 8,
            pre_roll_steps: 1,
            window_steps: 0,
            noise_multiple: 0.0,
        }
    }

    /// Feeds positions whose successive speeds (dt = 1) are `speeds`, continuing
    /// from the last position.
    struct Feeder {
        seg: Segmenter,
        log: Log,
        x: Option<f64>,
        t: i64,
    }

    impl Feeder {
        fn new() -> Self {
            Self {
                seg: Segmenter::new(cfg(), 1.0, 1),
                log: Log::default(),
                x: None,
                t: 0,
            }
        }

        fn speeds(&mut self, speeds: &[f64]) {
            if self.x.is_none() {
                self.x = Some(0.0);
                self.seg.push(self.t, &[0.0], &mut self.log);
            }
            for v in speeds {
                let x = self.x.unwrap() + v;
                self.x = Some(x);
                self.t += 1;
                self.seg.push(self.t, &[x], &mut self.log);
            }
        }

        fn finish(&mut self) {
            self.seg.finish(&mut self.log);
        }
    }

    #[test]
    fn starts_with_pre_roll_and_ends_after_the_rest() {
        let mut f = Feeder::new();
        // rest, rest, fast ×4, rest ×4
        f.speeds(&[0.0, 0.0, 2.0, 2.0, 2.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
        // Detected at the second fast step; pre-roll 1 → the demo starts at the last
        // rest sample (x = 0) before the first fast one; ends after 3 rest steps.
        assert_eq!(f.log.events, ["begin", "end 8"]);
        assert_eq!(f.log.samples, [0.0, 2.0, 4.0, 6.0, 8.0, 8.0, 8.0, 8.0]);
        assert!(!f.seg.is_moving());
    }

    #[test]
    fn hysteresis_between_the_thresholds() {
        let mut f = Feeder::new();
        // Speeds between stop (0.5) and start (1.0) never start a demonstration…
        f.speeds(&[0.8; 50]);
        assert!(f.log.events.is_empty() && !f.seg.is_moving());
        // …and never stop one.
        f.speeds(&[2.0, 2.0]);
        f.speeds(&[0.8; 50]);
        assert_eq!(f.log.events, ["begin"]);
        assert!(f.seg.is_running());
        // Two slow steps then a fast one: the stop count starts over.
        f.speeds(&[0.1, 0.1, 2.0, 0.1, 0.1]);
        assert_eq!(f.log.events, ["begin"]);
        f.speeds(&[0.1]);
        assert_eq!(f.log.events.len(), 2);
        assert!(!f.seg.is_moving());
    }

    #[test]
    fn a_single_fast_step_is_noise() {
        let mut f = Feeder::new();
        f.speeds(&[0.0, 3.0, 0.0, 3.0, 0.0, 0.0]);
        assert!(f.log.events.is_empty() && !f.seg.is_moving());
    }

    #[test]
    fn too_short_is_discarded_and_holds_little() {
        let mut f = Feeder::new();
        f.speeds(&[2.0, 2.0, 0.0]);
        assert!(f.seg.is_moving() && !f.seg.is_running());
        assert!(f.seg.held() <= 8);
        f.speeds(&[0.0, 0.0]);
        assert!(f.log.samples.is_empty());
        assert_eq!(f.log.events, ["discard 6"]);
        assert!(!f.seg.is_moving());
        f.speeds(&[0.0; 1000]);
        assert!(f.seg.held() <= 3);
    }

    #[test]
    fn finish_ends_or_discards() {
        let mut f = Feeder::new();
        f.speeds(&[2.0; 10]);
        f.finish();
        assert_eq!(f.log.events, ["begin", "end 11"]);
        f.log = Log::default();
        f.speeds(&[2.0; 3]);
        f.finish();
        assert_eq!(f.log.events, ["discard 3"]);
    }

    /// 7 joints with white noise of σ = 1 mrad at 100 Hz, the node's speeds
    /// (0.1, 0.03 rad/s): one difference sees motion everywhere (about 0.2 rad/s
    /// of noise); the window finds exactly the one reach, and the rest at its end.
    #[test]
    fn joint_noise_makes_no_demonstration_with_a_window() {
        use rand::{Rng, SeedableRng};
        let dt = 0.01;
        let cfg = |window_steps, noise_multiple| Segmentation {
            start_speed: 0.1,
            stop_speed: 0.03,
            start_steps: 10,
            stop_steps: 50,
            min_steps: 100,
            pre_roll_steps: 30,
            window_steps,
            noise_multiple,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        // Box–Muller: N(0, σ²) from two uniforms.
        let mut gauss = move || {
            let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
            1e-3 * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let mut stream = Vec::new();
        for n in 0..1300 {
            // 3 s at rest, a 3 s minimum-jerk reach of 1 rad per joint, 7 s at rest.
            let s = ((n as f64 - 300.0) / 300.0).clamp(0.0, 1.0);
            let p = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
            stream.push((0..7).map(|_| p + gauss()).collect::<Vec<f64>>());
        }
        let run = |cfg: Segmentation| {
            let mut seg = Segmenter::new(cfg, dt, 7);
            let mut log = Log::default();
            for (t, q) in stream.iter().enumerate() {
                seg.push(t as i64, q, &mut log);
            }
            seg.finish(&mut log);
            log.events
        };
        let one_difference = run(cfg(0, 0.0));
        assert_eq!(one_difference, ["begin", "end 1300"], "{one_difference:?}");
        let windowed = run(cfg(20, 3.0));
        assert_eq!(windowed.len(), 2, "{windowed:?}");
        let len: usize = windowed[1].strip_prefix("end ").unwrap().parse().unwrap();
        // From the pre-roll before the reach to 0.5 s of rest after it.
        assert!((330..=420).contains(&len), "{windowed:?}");
    }
}
