//! Rate-limited warnings on the session's clock: a stream of bad input gives one
//! line per kind and interval, with the count of those not shown.

/// One kind of warning.
#[derive(Debug, Clone, Default)]
pub struct RateLimit {
    last: Option<u64>,
    suppressed: u64,
}

impl RateLimit {
    /// `Some(n)` if a warning may be shown at `now` (`n` = how many were held back
    /// since the last one shown), `None` if it must be held back.
    pub fn allow(&mut self, now: u64, interval_ns: u64) -> Option<u64> {
        match self.last {
            Some(t) if now.saturating_sub(t) < interval_ns => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.last = Some(now);
                Some(std::mem::take(&mut self.suppressed))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_per_interval_with_the_count_held_back() {
        let mut r = RateLimit::default();
        assert_eq!(r.allow(0, 10), Some(0));
        assert_eq!(r.allow(3, 10), None);
        assert_eq!(r.allow(9, 10), None);
        assert_eq!(r.allow(10, 10), Some(2));
        assert_eq!(r.allow(25, 10), Some(0));
    }
}
