//! Who the remote follows: one operator session (issue 13, "who may speak").
//!
//! The operator chooses a session id at start and sends it in every heartbeat's
//! `frame_id`, with the model id it learns under (`"<session>;<model_id>"`,
//! [`msgs::HeartbeatFrame`]). The remote pairs with:
//! - the session named by the `operator_session` parameter, if set (an explicit
//!   pairing: no other session is ever followed), or else
//! - the first session it hears.
//!
//! Heartbeats of any other session are ignored (they keep nothing alive), and so
//! are models whose id is not the paired session's model id (when its heartbeat
//! names one; a hand-written heartbeat such as `{frame_id: operator}` names none,
//! and then any model id is taken). A new session pairs only if the paired one
//! has been silent for `pairing_timeout` (0: never, until the node restarts or
//! `operator_session` names it); every pairing is logged. A new pairing also
//! forgets the revision order, so a revision `2⁶⁴−1` that someone sent under the
//! old pairing pins nothing: the paired operator's own revisions are taken again.

use crate::time::Nanos;

/// The session followed now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Paired {
    /// The operator's session id.
    pub session: String,
    /// The model id its heartbeat names, if it names one.
    pub model_id: Option<String>,
    /// When its last heartbeat arrived.
    pub last_heard: Nanos,
}

/// A heartbeat that was not from the paired session.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("heartbeat from session {session:?} ignored: paired with session {paired:?}")]
pub struct Foreign {
    /// The session the heartbeat named.
    pub session: String,
    /// The paired (or configured) session.
    pub paired: String,
}

/// What an accepted heartbeat did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Heard {
    /// From the paired session.
    Paired,
    /// A new pairing (the first, or after the paired session's silence).
    NewPairing {
        /// The session now paired.
        session: String,
        /// Its model id, if it sent one.
        model_id: Option<String>,
        /// The session paired before, if any.
        previous: Option<String>,
    },
}

/// The pairing state (module docs).
#[derive(Debug, Clone)]
pub struct Pairing {
    configured: Option<String>,
    timeout: Nanos,
    paired: Option<Paired>,
}

impl Pairing {
    /// `configured`: the `operator_session` parameter (`None`: the first heard);
    /// `timeout`: `pairing_timeout` in ns (0: never re-pair).
    pub fn new(configured: Option<String>, timeout: Nanos) -> Self {
        Self {
            configured,
            timeout,
            paired: None,
        }
    }

    /// The session followed, if any.
    pub fn paired(&self) -> Option<&Paired> {
        self.paired.as_ref()
    }

    /// A heartbeat with `frame_id` at `now`.
    pub fn heartbeat(&mut self, now: Nanos, frame_id: &str) -> Result<Heard, Foreign> {
        let frame = msgs::HeartbeatFrame::parse(frame_id);
        if let Some(want) = &self.configured {
            if frame.session != want {
                return Err(Foreign {
                    session: frame.session.to_string(),
                    paired: want.clone(),
                });
            }
        }
        match &mut self.paired {
            Some(p) if p.session == frame.session && p.model_id.as_deref() == frame.model_id => {
                p.last_heard = p.last_heard.max(now);
                Ok(Heard::Paired)
            }
            Some(p) => {
                let silent = now.saturating_sub(p.last_heard);
                if self.timeout == 0 || silent <= self.timeout {
                    return Err(Foreign {
                        session: frame_id_session(&frame),
                        paired: frame_id_session(&msgs::HeartbeatFrame {
                            session: &p.session,
                            model_id: p.model_id.as_deref(),
                            intent: None,
                        }),
                    });
                }
                let previous = Some(p.session.clone());
                Ok(self.pair(now, &frame, previous))
            }
            None => Ok(self.pair(now, &frame, None)),
        }
    }

    fn pair(
        &mut self,
        now: Nanos,
        frame: &msgs::HeartbeatFrame,
        previous: Option<String>,
    ) -> Heard {
        let paired = Paired {
            session: frame.session.to_string(),
            model_id: frame.model_id.map(str::to_string),
            last_heard: now,
        };
        let heard = Heard::NewPairing {
            session: paired.session.clone(),
            model_id: paired.model_id.clone(),
            previous,
        };
        self.paired = Some(paired);
        heard
    }

    /// Whether a model of `model_id` may be used: no pairing yet, or the paired
    /// heartbeat names no model id, or names this one.
    pub fn model_allowed(&self, model_id: &str) -> bool {
        match &self.paired {
            Some(Paired {
                model_id: Some(m), ..
            }) => m == model_id,
            _ => true,
        }
    }
}

/// A session (with its model id, if any) as it shows in a warning.
fn frame_id_session(frame: &msgs::HeartbeatFrame) -> String {
    match frame.model_id {
        Some(m) => format!("{} (model {m})", frame.session),
        None => frame.session.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Nanos = 1_000_000_000;

    #[test]
    fn pairs_with_the_first_and_ignores_others_until_it_is_silent() {
        let mut p = Pairing::new(None, 5 * S);
        assert!(matches!(
            p.heartbeat(0, "aa;m1"),
            Ok(Heard::NewPairing { previous: None, .. })
        ));
        assert_eq!(p.heartbeat(S, "aa;m1"), Ok(Heard::Paired));
        assert!(p.heartbeat(2 * S, "bb;m2").is_err());
        // The same session with another model id is not the paired operator.
        assert!(p.heartbeat(2 * S, "aa;m2").is_err());
        assert!(p.model_allowed("m1") && !p.model_allowed("m2"));
        // aa silent for more than 5 s: bb pairs.
        assert_eq!(
            p.heartbeat(6 * S + 1, "bb;m2"),
            Ok(Heard::NewPairing {
                session: "bb".into(),
                model_id: Some("m2".into()),
                previous: Some("aa".into()),
            })
        );
        assert!(p.model_allowed("m2") && !p.model_allowed("m1"));
        assert!(p.heartbeat(6 * S + 2, "aa;m1").is_err());
    }

    #[test]
    fn a_configured_session_is_the_only_one() {
        let mut p = Pairing::new(Some("op".into()), 5 * S);
        assert!(p.heartbeat(0, "other").is_err());
        assert!(p.paired().is_none());
        assert!(p.heartbeat(S, "op").is_ok());
        assert!(p.heartbeat(100 * S, "other").is_err());
        // No model id in the heartbeat: models are not restricted.
        assert!(p.model_allowed("anything"));
    }

    #[test]
    fn timeout_zero_never_repairs() {
        let mut p = Pairing::new(None, 0);
        p.heartbeat(0, "aa").unwrap();
        assert!(p.heartbeat(1_000_000 * S, "bb").is_err());
    }
}
