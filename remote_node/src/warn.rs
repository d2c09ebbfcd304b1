//! Rate-limited warnings: bad input can arrive at 100 Hz, a log line per second
//! per kind of problem is enough.

use std::collections::HashMap;

use crate::time::Nanos;

/// Lets one message per key through every `interval`, counting the rest.
#[derive(Debug, Clone)]
pub struct RateLimiter {
    interval: Nanos,
    last: HashMap<&'static str, (Nanos, u64)>,
}

impl RateLimiter {
    /// One message per key per `interval`.
    pub fn new(interval: Nanos) -> Self {
        Self {
            interval,
            last: HashMap::new(),
        }
    }

    /// `Some(suppressed)` if a message for `key` may be logged at `now` (with how
    /// many were held back since the last one), `None` to stay quiet.
    pub fn allow(&mut self, key: &'static str, now: Nanos) -> Option<u64> {
        match self.last.get_mut(key) {
            Some((at, held)) if now.saturating_sub(*at) < self.interval => {
                *held += 1;
                None
            }
            Some((at, held)) => {
                let n = *held;
                (*at, *held) = (now, 0);
                Some(n)
            }
            None => {
                self.last.insert(key, (now, 0));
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
}
