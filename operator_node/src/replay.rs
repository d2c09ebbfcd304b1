//! Learning from a recording: the messages of a bag ([`bag::Event`]) given to an
//! [`OperatorSession`] as the node gives it live messages, so the model is the
//! one the node would have learned from them — the same checks, the same
//! resampling on the header stamps, the same demonstrations, bit for bit.
//!
//! The recorder's receive time (`log_time`) stands in for both of the node's
//! clocks: the monotonic `now` (heartbeat, publication and repeat windows) and
//! the wall clock the stamps are checked against (`max_stamp_skew`,
//! `max_stamp_age`). The node drops a trajectory written before it started (a
//! stored copy, [`crate::trajectory::is_history`]); a recording has no such
//! copies, so none is dropped here. Goals and goal names are not read from
//! recordings (yet): a model learned from one has no goal names.

use bag::{Event, Payload};
use hsmm::Model;

use crate::session::{OperatorSession, Start, Stats};
use crate::settings::Settings;

/// What a replay learned.
#[derive(Debug, Clone)]
pub struct Replay {
    /// The model after the last message and the session's shutdown; `None` when
    /// no sample was learned.
    pub model: Option<Model>,
    /// The session's counters.
    pub stats: Stats,
}

/// Feeds `events` (in order) to a session started with `settings` and `start`.
///
/// # Errors
/// The learner's, when `settings` or the resumed model cannot start a session.
pub fn learn(
    settings: Settings,
    start: Start,
    events: &[Event],
) -> Result<Replay, hsmm::LearnError> {
    let first = events.first().map_or(0, |e| e.log_time);
    let mut session = OperatorSession::new(settings, start, first)?;
    let mut last = first;
    for e in events {
        let now = e.log_time;
        last = last.max(now);
        let wall = i64::try_from(now).unwrap_or(i64::MAX);
        match &e.payload {
            Payload::JointState(msg) => session.handle_joint_state_at(now, wall, msg),
            Payload::Recording(on) => session.handle_recording(now, *on),
            Payload::Trajectory(msg) => {
                // The session counts and logs a rejected one, as live.
                let _ = session.handle_trajectory(now, msg);
            }
        }
        while session.poll_output(now).is_some() {}
    }
    session.handle_shutdown(last);
    while session.poll_output(last).is_some() {}
    Ok(Replay {
        model: session.model(),
        stats: session.stats(),
    })
}
