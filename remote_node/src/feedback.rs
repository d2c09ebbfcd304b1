//! Joint values out of `sensor_msgs/JointState`, and the arm's recent motion.
//!
//! Joints are picked by name (Baxter publishes them in no fixed order, with other
//! joints mixed in). A message that lacks one of the wanted joints, has arrays of
//! different lengths or a non-finite value is refused as a whole.
//!
//! [`History`] keeps the remote arm's recent samples with their arrival times and
//! resamples them at the model's `dt` for the situation estimate (notes §3: the
//! forward variable needs one sample every `dt`).

use std::collections::VecDeque;

use nalgebra::DVector;
use thiserror::Error;

use crate::time::Nanos;

/// Why a joint message was ignored.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum InputError {
    /// `name` and the values differ in length.
    #[error("{names} joint names but {values} {what}")]
    LengthMismatch {
        /// Which array (`position`, `velocity`).
        what: &'static str,
        /// Number of joint names.
        names: usize,
        /// Number of values.
        values: usize,
    },
    /// A wanted joint is not in the message.
    #[error("joint {0} is missing")]
    MissingJoint(String),
    /// NaN or infinity.
    #[error("{what} of joint {name} is {value}, not a finite number")]
    NotFinite {
        /// Which array (`position`, `velocity`).
        what: &'static str,
        /// The joint.
        name: String,
        /// The value.
        value: f64,
    },
}

/// The values of `wanted` joints, by name, from parallel `names` / `values`
/// arrays; `what` names the array in errors (`position`, `velocity`).
pub fn pick(
    wanted: &[String],
    names: &[String],
    values: &[f64],
    what: &'static str,
) -> Result<DVector<f64>, InputError> {
    if names.len() != values.len() {
        return Err(InputError::LengthMismatch {
            what,
            names: names.len(),
            values: values.len(),
        });
    }
    let mut out = DVector::zeros(wanted.len());
    for (slot, name) in out.iter_mut().zip(wanted) {
        let index = names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| InputError::MissingJoint(name.clone()))?;
        let value = values[index];
        if !value.is_finite() {
            return Err(InputError::NotFinite {
                what,
                name: name.clone(),
                value,
            });
        }
        *slot = value;
    }
    Ok(out)
}

/// The arm's recent positions, oldest first, with arrival times.
#[derive(Debug, Clone, Default)]
pub struct History {
    samples: VecDeque<(Nanos, DVector<f64>)>,
}

/// Most samples kept, whatever the rate.
const MAX_SAMPLES: usize = 20_000;

impl History {
    /// Adds a sample received at `t`, and forgets samples older than `keep`
    /// before it. A sample older than the newest is dropped.
    pub fn push(&mut self, t: Nanos, q: DVector<f64>, keep: Nanos) {
        if self.samples.back().is_some_and(|(last, _)| *last > t) {
            return;
        }
        self.samples.push_back((t, q));
        let oldest = t.saturating_sub(keep);
        while self.samples.len() > MAX_SAMPLES
            || self.samples.front().is_some_and(|(s, _)| *s < oldest)
        {
            self.samples.pop_front();
        }
    }

    /// The newest sample.
    pub fn latest(&self) -> Option<&(Nanos, DVector<f64>)> {
        self.samples.back()
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// Positions at `t_last − k·dt` for `k = n−1 … 0` (oldest first), linearly
    /// interpolated, over at most `span` and only back to the last gap between
    /// samples longer than `max_gap`. At least the newest sample, if any.
    pub fn resampled(&self, dt: Nanos, span: Nanos, max_gap: Nanos) -> Vec<Vec<f64>> {
        let Some((t_last, _)) = self.samples.back() else {
            return Vec::new();
        };
        // The start of the contiguous stretch that ends with the newest sample.
        let mut start = self.samples.len() - 1;
        while start > 0 && self.samples[start].0 - self.samples[start - 1].0 <= max_gap {
            start -= 1;
        }
        let t_first = self.samples[start].0.max(t_last.saturating_sub(span));
        let dt = dt.max(1);
        let mut out = Vec::new();
        let mut upper = self.samples.len() - 1; // index of a sample at or after τ
        let mut k: u64 = 0;
        while let Some(tau) = t_last.checked_sub(k * dt) {
            if tau < t_first {
                break;
            }
            while upper > start && self.samples[upper - 1].0 >= tau {
                upper -= 1;
            }
            let (t1, q1) = &self.samples[upper];
            let q = if *t1 == tau || upper == start {
                q1.clone()
            } else {
                let (t0, q0) = &self.samples[upper - 1];
                let w = (tau - t0) as f64 / (t1 - t0) as f64;
                q0 + (q1 - q0) * w
            };
            out.push(q.iter().copied().collect());
            k += 1;
        }
        out.reverse();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn picks_by_name_and_refuses_bad_messages() {
        let wanted = names(&["a", "b"]);
        let got = pick(
            &wanted,
            &names(&["x", "b", "a"]),
            &[9.0, 2.0, 1.0],
            "position",
        )
        .unwrap();
        assert_eq!(got.as_slice(), &[1.0, 2.0]);
        assert_eq!(
            pick(&wanted, &names(&["a"]), &[1.0], "position"),
            Err(InputError::MissingJoint("b".into()))
        );
        assert!(matches!(
            pick(&wanted, &names(&["a", "b"]), &[1.0], "position"),
            Err(InputError::LengthMismatch { .. })
        ));
        assert!(matches!(
            pick(&wanted, &names(&["a", "b"]), &[1.0, f64::NAN], "position"),
            Err(InputError::NotFinite { .. })
        ));
    }

    #[test]
    fn resamples_at_dt_back_to_a_gap() {
        let mut h = History::default();
        let keep = 10_000_000_000;
        // 0..=10 every 7 ms: q = t in ms.
        for i in 0..=10u64 {
            let t = 1_000_000_000 + i * 7_000_000;
            h.push(t, DVector::from_element(1, (i * 7) as f64), keep);
        }
        let w = h.resampled(10_000_000, 1_000_000_000, 50_000_000);
        // t_last = 70 ms: 70, 60, …, 0.
        assert_eq!(w.len(), 8);
        for (k, q) in w.iter().rev().enumerate() {
            assert!((q[0] - (70.0 - 10.0 * k as f64)).abs() < 1e-9, "{w:?}");
        }
        // A gap of 100 ms cuts the window.
        h.push(1_170_000_000, DVector::from_element(1, 170.0), keep);
        h.push(1_180_000_000, DVector::from_element(1, 180.0), keep);
        let w = h.resampled(10_000_000, 1_000_000_000, 50_000_000);
        assert_eq!(w, vec![vec![170.0], vec![180.0]]);
        assert_eq!(h.resampled(10_000_000, 0, 50_000_000), vec![vec![180.0]]);
    }
}
