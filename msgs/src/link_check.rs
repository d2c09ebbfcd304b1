//! Facts both nodes check on what arrives: who a heartbeat is from (the
//! operator's session, carried in the `std_msgs/Header` heartbeat's
//! `frame_id`), and whether a header stamp is a well-formed time close to the
//! node's own clock.
//!
//! # The heartbeat's `frame_id`
//! `"<session>;<model_id>"`: the session id the operator chose at start (hex, no
//! `;`) and the model id it learns under. Both parts are optional for users who
//! publish a heartbeat by hand (`ros2 topic pub /teleop/heartbeat
//! std_msgs/msg/Header "{frame_id: me}"`): `"me"` is session `me` with no model
//! id (then the remote does not restrict the model id), `""` the anonymous
//! session.
//!
//! The operator's intent rides in the session part (issue 12):
//! `"<session>/<revision>,<state>,<probability>;<model_id>"` — the end state of
//! model revision `<revision>` the operator is heading for, with its
//! probability (1 when the operator's console declared it). So the heartbeat
//! stays one small message at its rate, and the newest intent arrives with
//! every beat. A session id therefore holds no `/` either.

use crate::builtin_interfaces::Time;

/// The operator's identity as its heartbeat carries it.
#[derive(Debug, Clone, PartialEq)]
pub struct HeartbeatFrame<'a> {
    /// The session id, chosen at operator start.
    pub session: &'a str,
    /// The model id the operator learns under, if the heartbeat names one.
    pub model_id: Option<&'a str>,
    /// The operator's intent, if the heartbeat carries one; `Err` with the
    /// reason when it carries one that does not parse.
    pub intent: Option<Result<Intent, String>>,
}

/// The end state the operator is heading for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intent {
    /// The model revision `state` is an end state of.
    pub revision: u64,
    /// The end state.
    pub state: u32,
    /// Its probability, in `[0, 1]` (1: declared by the operator).
    pub probability: f64,
}

impl Intent {
    /// `"<revision>,<state>,<probability>"`.
    pub fn format(&self) -> String {
        format!("{},{},{}", self.revision, self.state, self.probability)
    }

    /// The inverse of [`format`](Self::format), checked.
    pub fn parse(s: &str) -> Result<Self, String> {
        let mut parts = s.split(',');
        let (Some(r), Some(g), Some(p), None) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            return Err("intent is not <revision>,<state>,<probability>".into());
        };
        let revision = r
            .parse()
            .map_err(|_| "intent revision is not a u64".to_string())?;
        let state = g
            .parse()
            .map_err(|_| "intent state is not a u32".to_string())?;
        let probability: f64 = p
            .parse()
            .map_err(|_| "intent probability is not a number".to_string())?;
        if !(0.0..=1.0).contains(&probability) {
            return Err("intent probability is not in [0, 1]".into());
        }
        Ok(Self {
            revision,
            state,
            probability,
        })
    }
}

impl<'a> HeartbeatFrame<'a> {
    /// Splits a `frame_id` at its first `;`, and the session part at its first `/`.
    pub fn parse(frame_id: &'a str) -> Self {
        let (head, model_id) = match frame_id.split_once(';') {
            Some((head, model_id)) => (head, Some(model_id)),
            None => (frame_id, None),
        };
        let (session, intent) = match head.split_once('/') {
            Some((session, intent)) => (session, Some(Intent::parse(intent))),
            None => (head, None),
        };
        Self {
            session,
            model_id,
            intent,
        }
    }

    /// The `frame_id` of an operator heartbeat.
    pub fn format(session: &str, model_id: &str) -> String {
        format!("{session};{model_id}")
    }

    /// The `frame_id` of an operator heartbeat with its intent.
    pub fn format_with(session: &str, model_id: &str, intent: Option<&Intent>) -> String {
        match intent {
            Some(i) => format!("{session}/{};{model_id}", i.format()),
            None => Self::format(session, model_id),
        }
    }
}

/// Why a header stamp was not used.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StampError {
    /// `nanosec` is not below one second.
    #[error("stamp nanosec = {0} is not below 1e9")]
    BadNanosec(u32),
    /// Further from the node's clock than the allowed skew.
    #[error("stamp {stamp_s:.3} s is {skew_ms} ms from the node's clock (allowed: {max_ms} ms; negative: behind)")]
    Skewed {
        /// The stamp, in seconds.
        stamp_s: f64,
        /// The stamp minus the node's clock, ms.
        skew_ms: i64,
        /// The allowed skew, ms.
        max_ms: i64,
    },
}

/// Checks a non-zero stamp against the node's clock `now` (both in ns since the
/// epoch): `nanosec < 10⁹`, at most `max_ahead` ns ahead of `now` (a clock
/// running ahead, or a forged stamp) and at most `max_age` ns behind it (a
/// message that waited in a queue is older than the clock, so this bound is
/// looser). The zero stamp ("no time") is for the caller to treat; it is
/// checked like any other here.
pub fn check_stamp(
    stamp: Time,
    now_ns: i64,
    max_ahead_ns: i64,
    max_age_ns: i64,
) -> Result<i64, StampError> {
    if stamp.nanosec >= 1_000_000_000 {
        return Err(StampError::BadNanosec(stamp.nanosec));
    }
    let t = stamp.to_nanos();
    let skew = t.saturating_sub(now_ns);
    let max_skew_ns = if skew > 0 { max_ahead_ns } else { max_age_ns };
    if skew.saturating_abs() > max_skew_ns {
        return Err(StampError::Skewed {
            stamp_s: t as f64 * 1e-9,
            skew_ms: skew / 1_000_000,
            max_ms: max_skew_ns / 1_000_000,
        });
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intents_round_trip_and_bad_ones_are_named() {
        let i = Intent {
            revision: 7,
            state: 12,
            probability: 0.75,
        };
        let f = HeartbeatFrame::format_with("0a1b", "m;x", Some(&i));
        let p = HeartbeatFrame::parse(&f);
        assert_eq!((p.session, p.model_id), ("0a1b", Some("m;x")));
        assert_eq!(p.intent, Some(Ok(i)));
        assert_eq!(HeartbeatFrame::parse("0a1b;m").intent, None);
        for bad in [
            "0a1b/7,12;m",
            "0a1b/7,12,1.5;m",
            "0a1b/x,1,1;m",
            "0a1b/7,-1,1;m",
        ] {
            let p = HeartbeatFrame::parse(bad);
            assert_eq!(p.session, "0a1b");
            assert!(matches!(p.intent, Some(Err(_))), "{bad}");
        }
    }

    #[test]
    fn frames_round_trip_and_hand_written_ones_parse() {
        let f = HeartbeatFrame::format("0a1b", "model;with;semicolons");
        let p = HeartbeatFrame::parse(&f);
        assert_eq!(p.session, "0a1b");
        assert_eq!(p.model_id, Some("model;with;semicolons"));
        let me = HeartbeatFrame::parse("operator");
        assert_eq!((me.session, me.model_id), ("operator", None));
        assert_eq!(HeartbeatFrame::parse("").session, "");
    }

    #[test]
    fn stamps_are_checked_against_the_clock() {
        let now = 1_765_000_000 * 1_000_000_000i64;
        let skew = 2_000_000_000;
        let age = 60_000_000_000;
        let ok = Time::from_nanos(now + 1_500_000_000);
        assert_eq!(check_stamp(ok, now, skew, age), Ok(ok.to_nanos()));
        let ahead = Time::from_nanos(now + 3600 * 1_000_000_000);
        assert!(matches!(
            check_stamp(ahead, now, skew, age),
            Err(StampError::Skewed { .. })
        ));
        let ahead3 = Time::from_nanos(now + 3 * 1_000_000_000);
        assert!(check_stamp(ahead3, now, skew, age).is_err());
        // Waited in a queue for 3 s: taken; an hour: not.
        let behind = Time::from_nanos(now - 3 * 1_000_000_000);
        assert!(check_stamp(behind, now, skew, age).is_ok());
        let old = Time::from_nanos(now - 3600 * 1_000_000_000);
        assert!(check_stamp(old, now, skew, age).is_err());
        let far = Time {
            sec: i32::MAX,
            nanosec: 999_999_999,
        };
        assert!(check_stamp(far, now, skew, age).is_err());
        let bad = Time {
            sec: 1,
            nanosec: 1_000_000_000,
        };
        assert_eq!(
            check_stamp(bad, now, skew, age),
            Err(StampError::BadNanosec(1_000_000_000))
        );
        // Extreme clocks do not overflow.
        assert!(check_stamp(far, i64::MIN, skew, age).is_err());
        assert!(check_stamp(
            Time {
                sec: i32::MIN,
                nanosec: 0
            },
            i64::MAX,
            skew,
            age
        )
        .is_err());
    }
}
