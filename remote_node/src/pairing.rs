//! Who the remote follows: one operator session (issue 13, "who may speak").
//!
//! The operator chooses a session id at start and sends it in every heartbeat's
//! `frame_id`, with the model id it learns under (`"<session>;<model_id>"`,
//! [`msgs::HeartbeatFrame`]). The remote pairs with:
//! - the session named by the `operator_session` parameter, if set (an explicit
//!   pairing: no other session is ever followed), or else
//! - the first session it hears.
//!
//! Heartbeats of any other session are ignored (they keep nothing alive). A new
//! session pairs only if the paired one has been silent for `pairing_timeout`
//! (0: never, until the node restarts or `operator_session` names it); every
//! pairing is logged.
//!
//! The paired session's heartbeat also says which model is its (issue 20):
//! - its model id: a heartbeat of the paired session with another model id is
//!   the operator's `~/reset` ([`Heard::Reset`]); a hand-written heartbeat such
//!   as `{frame_id: operator}` names none, and then any model id is the
//!   operator's;
//! - the newest revision it has published ([`Paired::announced`], the highest
//!   announced under this session and model id): a revision ahead of it is not
//!   (yet) the operator's. A heartbeat that announces nothing restricts nothing.
//!
//! What the remote does with models under these facts is
//! [`crate::session::ModelSession`].

use crate::time::Nanos;

/// The session followed now.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Paired {
    /// The operator's session id.
    pub session: String,
    /// The model id its heartbeat names, if it names one.
    pub model_id: Option<String>,
    /// The highest revision its heartbeats announced under this model id, if
    /// any did.
    pub announced: Option<u64>,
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
    /// The paired session named another model id: the operator was reset
    /// (`~/reset`), its models are those of the new id from now on.
    Reset {
        /// The paired session.
        session: String,
        /// The model id it named before.
        from: Option<String>,
        /// The model id it names now.
        to: Option<String>,
    },
}

/// Why a model is not the paired operator's (yet).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NotYet {
    /// No heartbeat has paired yet.
    #[error("no operator session paired yet")]
    Unpaired,
    /// Another model id than the paired session's.
    #[error("model id {model_id:?} is not the paired operator's ({paired:?})")]
    OtherModel {
        /// The model's id.
        model_id: String,
        /// The model id the paired session names.
        paired: String,
    },
    /// A revision the paired session has not announced.
    #[error(
        "revision {revision} is ahead of revision {announced} that the paired operator announced"
    )]
    Ahead {
        /// The model's revision.
        revision: u64,
        /// The highest revision the paired session announced.
        announced: u64,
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
            Some(p) if p.session == frame.session => {
                p.last_heard = p.last_heard.max(now);
                if p.model_id.as_deref() == frame.model_id {
                    p.announced = match (p.announced, frame.revision) {
                        // Published revisions only grow within a model id: a
                        // reordered heartbeat announcing less changes nothing.
                        (Some(a), Some(r)) => Some(a.max(r)),
                        (None, Some(r)) => Some(r),
                        // One that announces nothing restricts nothing, even
                        // after some did (a hand-written `{frame_id: operator}`
                        // after one carrying an intent): else every revision
                        // published since would stay pending for good.
                        (_, None) => None,
                    };
                    return Ok(Heard::Paired);
                }
                let from = p.model_id.take();
                p.model_id = frame.model_id.map(str::to_string);
                p.announced = frame.revision;
                Ok(Heard::Reset {
                    session: p.session.clone(),
                    from,
                    to: p.model_id.clone(),
                })
            }
            Some(p) => {
                let silent = now.saturating_sub(p.last_heard);
                if self.timeout == 0 || silent <= self.timeout {
                    return Err(Foreign {
                        session: frame_id_session(&frame),
                        paired: frame_id_session(&msgs::HeartbeatFrame {
                            session: &p.session,
                            model_id: p.model_id.as_deref(),
                            revision: None,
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
            announced: frame.revision,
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

    /// Whether a model of `model_id` may be used: the paired heartbeat names no
    /// model id, or names this one (no pairing yet: any).
    pub fn model_allowed(&self, model_id: &str) -> bool {
        match &self.paired {
            Some(Paired {
                model_id: Some(m), ..
            }) => m == model_id,
            _ => true,
        }
    }

    /// Whether `revision` of `model_id` is the paired operator's: its model id
    /// ([`model_allowed`](Self::model_allowed)) and not ahead of what it
    /// announced. `Err(NotYet::Unpaired)` before any pairing.
    pub fn model_is_paired(&self, model_id: &str, revision: u64) -> Result<(), NotYet> {
        let Some(p) = &self.paired else {
            return Err(NotYet::Unpaired);
        };
        if !self.model_allowed(model_id) {
            return Err(NotYet::OtherModel {
                model_id: model_id.to_string(),
                paired: p.model_id.clone().unwrap_or_default(),
            });
        }
        match p.announced {
            Some(announced) if revision > announced => Err(NotYet::Ahead {
                revision,
                announced,
            }),
            _ => Ok(()),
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
    fn the_paired_session_resets_its_model_id_and_announces_revisions() {
        let mut p = Pairing::new(None, 5 * S);
        assert_eq!(p.model_is_paired("m1", 0), Err(NotYet::Unpaired));
        p.heartbeat(0, "aa/4;m1").unwrap();
        assert_eq!(p.model_is_paired("m1", 4), Ok(()));
        assert_eq!(
            p.model_is_paired("m1", 5),
            Err(NotYet::Ahead {
                revision: 5,
                announced: 4
            })
        );
        // A reordered heartbeat announcing less lowers nothing.
        p.heartbeat(S, "aa/3;m1").unwrap();
        assert_eq!(p.paired().unwrap().announced, Some(4));
        // Another model id of the paired session: its reset.
        assert_eq!(
            p.heartbeat(2 * S, "aa/0;m2"),
            Ok(Heard::Reset {
                session: "aa".into(),
                from: Some("m1".into()),
                to: Some("m2".into()),
            })
        );
        assert_eq!(p.paired().unwrap().announced, Some(0));
        assert!(matches!(
            p.model_is_paired("m1", 0),
            Err(NotYet::OtherModel { .. })
        ));
        assert_eq!(p.model_is_paired("m2", 0), Ok(()));
        // No announcement: no revision bound.
        let mut q = Pairing::new(None, 5 * S);
        q.heartbeat(0, "aa;m1").unwrap();
        assert_eq!(q.model_is_paired("m1", u64::MAX), Ok(()));
    }

    #[test]
    fn a_heartbeat_announcing_nothing_lifts_an_earlier_announcement() {
        let mut p = Pairing::new(None, 5 * S);
        // An intent for revision 3020 announces it: 3021 is not the operator's yet.
        p.heartbeat(0, "operator/3020,5,1").unwrap();
        assert!(matches!(
            p.model_is_paired("m", 3021),
            Err(NotYet::Ahead {
                announced: 3020,
                ..
            })
        ));
        // The same session without an intent (nor a revision) bounds nothing.
        p.heartbeat(S, "operator").unwrap();
        assert_eq!(p.paired().unwrap().announced, None);
        assert_eq!(p.model_is_paired("m", 3766), Ok(()));
        // An announcement bounds again.
        p.heartbeat(2 * S, "operator/3800").unwrap();
        assert!(p.model_is_paired("m", 3801).is_err());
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
