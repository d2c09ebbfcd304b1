//! Rate-limited warnings: bad input can arrive at 100 Hz, a log line per second
//! per kind of problem is enough.

use std::collections::HashMap;

use crate::time::Nanos;

/// Lets `burst` messages per key through every `interval` (one by default),
/// counting the rest.
#[derive(Debug, Clone)]
pub struct RateLimiter {
    interval: Nanos,
    burst: u64,
    /// Per key: start of the current window, messages let through in it, held back.
    last: HashMap<&'static str, (Nanos, u64, u64)>,
}

impl RateLimiter {
    /// One message per key per `interval`.
    pub fn new(interval: Nanos) -> Self {
        Self::with_burst(interval, 1)
    }

    /// Up to `burst` (at least 1) messages per key per `interval`.
    pub fn with_burst(interval: Nanos, burst: u64) -> Self {
        Self {
            interval,
            burst: burst.max(1),
            last: HashMap::new(),
        }
    }

    /// `Some(suppressed)` if a message for `key` may be logged at `now` (with how
    /// many were held back since the last one), `None` to stay quiet.
    pub fn allow(&mut self, key: &'static str, now: Nanos) -> Option<u64> {
        let burst = self.burst;
        match self.last.get_mut(key) {
            Some((at, shown, held)) if now.saturating_sub(*at) < self.interval => {
                if *shown < burst {
                    *shown += 1;
                    Some(std::mem::take(held))
                } else {
                    *held += 1;
                    None
                }
            }
            Some((at, shown, held)) => {
                (*at, *shown) = (now, 1);
                Some(std::mem::take(held))
            }
            None => {
                self.last.insert(key, (now, 1, 0));
                Some(0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_per_interval_per_key() {
        let mut r = RateLimiter::new(1_000);
        assert_eq!(r.allow("a", 0), Some(0));
        assert_eq!(r.allow("a", 10), None);
        assert_eq!(r.allow("b", 10), Some(0));
        assert_eq!(r.allow("a", 20), None);
        assert_eq!(r.allow("a", 1_000), Some(2));
    }

    #[test]
    fn a_burst_then_quiet() {
        let mut r = RateLimiter::with_burst(1_000, 3);
        assert_eq!(r.allow("a", 0), Some(0));
        assert_eq!(r.allow("a", 1), Some(0));
        assert_eq!(r.allow("a", 2), Some(0));
        for t in 3..100 {
            assert_eq!(r.allow("a", t), None);
        }
        assert_eq!(r.allow("a", 1_000), Some(97));
        assert_eq!(r.allow("a", 1_001), Some(0));
    }
}
