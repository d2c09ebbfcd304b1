//! `builtin_interfaces`: `Time` and `Duration`.
//!
//! Definitions (ROS 2 `builtin_interfaces/msg/Time.msg`, `Duration.msg`):
//! ```text
//! int32 sec
//! uint32 nanosec
//! ```
//! `nanosec` is the non-negative part below one second: −1.5 s is `sec = −2`,
//! `nanosec = 500_000_000` (as rclcpp converts).

use serde::{Deserialize, Serialize};

use crate::message::ros_message;

const NANOS_PER_SEC: i64 = 1_000_000_000;

/// Splits nanoseconds into whole seconds (floored) and the non-negative
/// remainder, saturating to the `i32` range of the seconds.
fn split_nanos(nanos: i64) -> (i32, u32) {
    let sec = nanos.div_euclid(NANOS_PER_SEC);
    let nanosec = nanos.rem_euclid(NANOS_PER_SEC) as u32;
    if sec > i32::MAX as i64 {
        (i32::MAX, 999_999_999)
    } else if sec < i32::MIN as i64 {
        (i32::MIN, 0)
    } else {
        (sec as i32, nanosec)
    }
}

/// `builtin_interfaces/Time`: a point in time, seconds and nanoseconds since the
/// Unix epoch (or since the start of simulation).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds within the second, `0 ≤ nanosec < 10⁹` in a well-formed stamp.
    pub nanosec: u32,
}
ros_message!(Time, "builtin_interfaces", "Time");

impl Time {
    /// The zero stamp (ROS 2's "no time").
    pub const ZERO: Time = Time { sec: 0, nanosec: 0 };

    /// From nanoseconds since the epoch. Saturates outside the `i32` seconds range
    /// (years 1901 … 2038).
    pub fn from_nanos(nanos: i64) -> Time {
        let (sec, nanosec) = split_nanos(nanos);
        Time { sec, nanosec }
    }

    /// Nanoseconds since the epoch. Exact for every value of the fields (even a
    /// malformed `nanosec ≥ 10⁹`).
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * NANOS_PER_SEC + self.nanosec as i64
    }

    /// The system clock now, as ROS 2 nodes stamp messages.
    pub fn now() -> Time {
        match std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
            Ok(d) => Time::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)),
            Err(e) => Time::from_nanos(-i64::try_from(e.duration().as_nanos()).unwrap_or(i64::MAX)),
        }
    }
}

/// `builtin_interfaces/Duration`: a signed time span.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Duration {
    /// Whole seconds (floored).
    pub sec: i32,
    /// Nanoseconds added to `sec`, `0 ≤ nanosec < 10⁹` in a well-formed duration.
    pub nanosec: u32,
}
ros_message!(Duration, "builtin_interfaces", "Duration");

impl Duration {
    /// Zero length.
    pub const ZERO: Duration = Duration { sec: 0, nanosec: 0 };

    /// From nanoseconds; saturates outside the `i32` seconds range (±68 years).
    pub fn from_nanos(nanos: i64) -> Duration {
        let (sec, nanosec) = split_nanos(nanos);
        Duration { sec, nanosec }
    }

    /// Length in nanoseconds (exact).
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * NANOS_PER_SEC + self.nanosec as i64
    }

    /// From seconds, rounded to the nearest nanosecond; `None` for NaN or infinity.
    pub fn from_secs_f64(seconds: f64) -> Option<Duration> {
        if !seconds.is_finite() {
            return None;
        }
        // `as` saturates at the i64 range, and from_nanos saturates further.
        Some(Duration::from_nanos((seconds * 1e9).round() as i64))
    }

    /// Length in seconds.
    pub fn to_secs_f64(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nanoseconds_round_trip_with_floored_seconds() {
        for ns in [
            0,
            1,
            -1,
            1_500_000_000,
            -1_500_000_000,
            999_999_999,
            -1_000_000_000,
        ] {
            assert_eq!(Time::from_nanos(ns).to_nanos(), ns);
            assert_eq!(Duration::from_nanos(ns).to_nanos(), ns);
        }
        assert_eq!(
            Time::from_nanos(-1_500_000_000),
            Time {
                sec: -2,
                nanosec: 500_000_000
            }
        );
    }

    #[test]
    fn out_of_range_saturates() {
        assert_eq!(
            Time::from_nanos(i64::MAX),
            Time {
                sec: i32::MAX,
                nanosec: 999_999_999
            }
        );
        assert_eq!(
            Time::from_nanos(i64::MIN),
            Time {
                sec: i32::MIN,
                nanosec: 0
            }
        );
        let t = Time {
            sec: 1,
            nanosec: u32::MAX,
        };
        assert_eq!(t.to_nanos(), 1_000_000_000 + u32::MAX as i64);
    }

    #[test]
    fn seconds() {
        assert_eq!(
            Duration::from_secs_f64(0.25),
            Some(Duration {
                sec: 0,
                nanosec: 250_000_000
            })
        );
        assert_eq!(
            Duration::from_secs_f64(-0.25).map(Duration::to_secs_f64),
            Some(-0.25)
        );
        assert_eq!(Duration::from_secs_f64(f64::NAN), None);
        assert!(Time::now().sec > 1_700_000_000);
    }
}
