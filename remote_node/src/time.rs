//! The one time type of the core: monotonic nanoseconds (the binary reads
//! `Instant` and converts at the edge; message stamps are never used for timing).

/// A point on the node's monotonic clock, or a span, in nanoseconds.
pub type Nanos = u64;

/// Seconds → nanoseconds, rounded; negative or NaN gives 0, huge saturates.
pub fn secs_to_nanos(secs: f64) -> Nanos {
    if secs.is_nan() || secs <= 0.0 {
        0
    } else {
        (secs * 1e9).round().min(u64::MAX as f64) as Nanos
    }
}

/// Nanoseconds → seconds.
pub fn nanos_to_secs(nanos: Nanos) -> f64 {
    nanos as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions() {
        assert_eq!(secs_to_nanos(0.5), 500_000_000);
        assert_eq!(secs_to_nanos(-1.0), 0);
        assert_eq!(secs_to_nanos(f64::NAN), 0);
        assert_eq!(secs_to_nanos(1e30), u64::MAX);
        assert_eq!(nanos_to_secs(250_000_000), 0.25);
    }
}
