//! The operator↔remote session (issue 20): which model the remote may use,
//! checked against the pairing ([`crate::pairing`]) on every model and every
//! heartbeat. Pure: no clock, no DDS, no model maths — generic over what a
//! model is ([`Candidate`]: a model id and a revision), so the state machine is
//! property-tested on virtual time with stand-ins (`tests/session.rs`).
//!
//! # The facts a model is checked against
//! The paired session's heartbeat names its model id and announces the newest
//! revision it has published ([`crate::pairing::Paired`]). A model `(id, r)` is
//! the paired operator's when `id` is the named model id (or none is named) and
//! `r` is at most the announced revision (or none is announced).
//!
//! # States and transitions
//! The state is (pairing, model in use, pending models, order forgotten).
//! *In use* is the model the controller runs on; *pending* are up to
//! [`MAX_PENDING`] models that are not (yet) the paired operator's and may
//! become so. A model is never dropped only because it came too early.
//!
//! | event | condition | effect |
//! |---|---|---|
//! | model `(id, r)` | the revision in use | duplicate: nothing |
//! | model | unpaired, no model in use or newer / another id | in use (provisional); the one it replaces is pending |
//! | model | unpaired, older than the one in use | pending |
//! | model | paired, another model id | pending (the next session's, perhaps) |
//! | model | paired, `r` > announced | pending (announced later, or never: foreign) |
//! | model | paired, the operator's, older than the one in use, order kept | refused: stale |
//! | model | paired, the operator's, otherwise | in use |
//! | heartbeat | another session, the paired one not silent for `pairing_timeout` | ignored (foreign) |
//! | heartbeat | first, or another session after the paired one's silence | new pairing: re-check |
//! | heartbeat | the paired session, another model id | reset: re-check |
//! | heartbeat | the paired session, same model id | announced := max(announced, r); none announced: none |
//! | re-check after a reset | model in use of the old model id | dropped for good (from before the reset) |
//! | re-check after a new pairing | model in use of another model id | pending (the previous session may pair again) |
//! | re-check | model in use ahead of the announcement | pending |
//! | re-check | model in use the operator's | kept; if the pairing announces no revision, the revision order is forgotten until the next install (so a forged top revision pins nothing) |
//! | after every heartbeat | a pending model is the operator's and newer than the one in use | adopted ([`ModelSession::take_adoptable`]: prepared, then installed) |
//!
//! An install re-checks (the pairing may have changed while the model was being
//! prepared): a model that is no longer the operator's goes pending.
//!
//! Invariants (property-tested): while paired, the model in use is of the
//! paired model id and not ahead of the announcement — never a model of
//! another session, from before a reset, or a foreign revision ahead of the
//! operator's; and once the paired operator's newest announced model and a
//! heartbeat announcing it have both arrived, that model is in use (after its
//! preparation).

use std::collections::VecDeque;

use crate::pairing::{Foreign, Heard, NotYet, Pairing};
use crate::time::Nanos;

/// Most models kept pending. Each is a whole model (up to a few MB); the
/// normal case holds one (a model that came before its heartbeat).
pub const MAX_PENDING: usize = 8;

/// Most models of one model id kept pending.
pub const PER_ID: usize = 2;

/// What the session needs to know of a model.
pub trait Candidate {
    /// The model id.
    fn model_id(&self) -> &str;
    /// The revision.
    fn revision(&self) -> u64;
}

/// What to do with a model (id, revision).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// Prepare it and install it.
    Use,
    /// The revision in use again (DDS may redeliver it): nothing to do.
    Duplicate,
    /// Not (yet) the paired operator's: keep it pending.
    Wait(NotYet),
}

/// An older revision of the model in use, under the same pairing.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("model {model_id:?} revision {revision} is older than revision {current} in use")]
pub struct Stale {
    /// The model id.
    pub model_id: String,
    /// Its revision.
    pub revision: u64,
    /// The revision in use.
    pub current: u64,
}

/// What an install did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Installed {
    /// In use now.
    InUse,
    /// The revision in use already.
    Duplicate,
    /// Not the paired operator's (any more): kept pending.
    Pending(NotYet),
}

/// What an accepted heartbeat did to the models.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Beat {
    /// What the pairing said.
    pub heard: Heard,
    /// The model in use was dropped for good (of the model id before a reset).
    pub dropped: bool,
    /// The model in use went back to pending (another session's, or ahead of
    /// the announcement).
    pub demoted: bool,
}

/// The session state machine (module docs). `U`: a model in use; `P`: a
/// pending one (a model in use can go back to pending, `P: From<U>`).
#[derive(Debug, Clone)]
pub struct ModelSession<U, P> {
    pairing: Pairing,
    current: Option<U>,
    /// Set by a new pairing or a reset: the next revision of the model id in
    /// use is taken even if lower (nothing before the pairing pins the order).
    order_forgotten: bool,
    /// Oldest first.
    pending: VecDeque<P>,
    /// Model ids the paired session named before its reset (the last
    /// [`MAX_PENDING`]; named again, one leaves): their pending models are the
    /// first to go when pending is full.
    retired: VecDeque<String>,
}

impl<U: Candidate, P: Candidate + From<U>> ModelSession<U, P> {
    /// No model, not paired.
    pub fn new(pairing: Pairing) -> Self {
        Self {
            pairing,
            current: None,
            order_forgotten: false,
            pending: VecDeque::new(),
            retired: VecDeque::new(),
        }
    }

    /// The pairing.
    pub fn pairing(&self) -> &Pairing {
        &self.pairing
    }

    /// The model in use.
    pub fn current(&self) -> Option<&U> {
        self.current.as_ref()
    }

    /// The pending models, oldest first.
    pub fn pending(&self) -> impl Iterator<Item = &P> {
        self.pending.iter()
    }

    /// What to do with a model `(model_id, revision)` (module docs). O(1).
    pub fn verdict(&self, model_id: &str, revision: u64) -> Result<Verdict, Stale> {
        let current = self.current.as_ref();
        if current.is_some_and(|c| c.model_id() == model_id && c.revision() == revision) {
            return Ok(Verdict::Duplicate);
        }
        let older = current.filter(|c| c.model_id() == model_id && revision < c.revision());
        match self.pairing.model_is_paired(model_id, revision) {
            Err(NotYet::Unpaired) if older.is_some() => Ok(Verdict::Wait(NotYet::Unpaired)),
            Err(NotYet::Unpaired) => Ok(Verdict::Use),
            Err(why) => Ok(Verdict::Wait(why)),
            Ok(()) => match older {
                // With an announcement the order needs no forgetting: a forged
                // top revision is ahead of it (and went pending at the pairing).
                Some(c)
                    if !self.order_forgotten
                        || self.pairing.paired().is_some_and(|p| p.announced.is_some()) =>
                {
                    Err(Stale {
                        model_id: model_id.to_string(),
                        revision,
                        current: c.revision(),
                    })
                }
                _ => Ok(Verdict::Use),
            },
        }
    }

    /// Keeps a model pending. The same id and revision replaces the one kept;
    /// of one model id the [`PER_ID`] highest revisions are kept (the
    /// operator's newest, and room for one forged top revision that will never
    /// be announced); beyond [`MAX_PENDING`] the oldest of another model id than
    /// the paired one goes first, else the oldest.
    pub fn keep_pending(&mut self, model: P) {
        self.pending
            .retain(|p| !(p.model_id() == model.model_id() && p.revision() == model.revision()));
        let id = model.model_id().to_string();
        self.pending.push_back(model);
        let same: Vec<(usize, u64)> = self
            .pending
            .iter()
            .enumerate()
            .filter(|(_, p)| p.model_id() == id)
            .map(|(i, p)| (i, p.revision()))
            .collect();
        if same.len() > PER_ID {
            let lowest = same.iter().min_by_key(|(_, r)| *r).expect("not empty").0;
            self.pending.remove(lowest);
        }
        if self.pending.len() > MAX_PENDING {
            let retired = |p: &P| self.retired.iter().any(|r| r == p.model_id());
            let victim = (self.pending.iter().position(retired))
                .or_else(|| {
                    self.pending
                        .iter()
                        .position(|p| !self.pairing.model_allowed(p.model_id()))
                })
                .unwrap_or(0);
            self.pending.remove(victim);
        }
    }

    /// A model, prepared, to be the one in use: re-checked ([`verdict`](Self::verdict)),
    /// since the pairing may have changed while it was prepared.
    pub fn install(&mut self, model: U) -> Result<Installed, Stale> {
        match self.verdict(model.model_id(), model.revision())? {
            Verdict::Duplicate => Ok(Installed::Duplicate),
            Verdict::Wait(why) => {
                self.keep_pending(P::from(model));
                Ok(Installed::Pending(why))
            }
            Verdict::Use => {
                let (id, revision) = (model.model_id().to_string(), model.revision());
                self.pending
                    .retain(|p| !(p.model_id() == id && p.revision() <= revision));
                if let Some(old) = self.current.replace(model) {
                    // Unpaired, a provisional model replaced by another id or a
                    // newer one: the pairing may yet say the old one is its
                    // (the newer one a forged top revision, say, that the
                    // pairing's announcement puts back to pending).
                    if self.pairing.paired().is_none() {
                        self.keep_pending(P::from(old));
                    }
                }
                if self.pairing.paired().is_some() {
                    self.order_forgotten = false;
                }
                Ok(Installed::InUse)
            }
        }
    }

    /// A heartbeat with `frame_id` at `now`: the pairing ([`Pairing::heartbeat`]);
    /// a new pairing or a reset re-checks the model in use (module docs). Call
    /// [`take_adoptable`](Self::take_adoptable) after it.
    pub fn heartbeat(&mut self, now: Nanos, frame_id: &str) -> Result<Beat, Foreign> {
        let before = self.pairing.paired().and_then(|p| p.model_id.clone());
        let heard = self.pairing.heartbeat(now, frame_id)?;
        let (mut dropped, mut demoted) = (false, false);
        let reset = matches!(heard, Heard::Reset { .. });
        if !matches!(heard, Heard::Paired) {
            let now_named = self.pairing.paired().and_then(|p| p.model_id.clone());
            self.retired.retain(|r| Some(r) != now_named.as_ref());
            // Only a reset retires: the session itself moved on (a session
            // paired before may come back and pair again).
            if let Some(old) = before.filter(|old| reset && Some(old) != now_named.as_ref()) {
                if self.retired.len() >= MAX_PENDING {
                    self.retired.pop_front();
                }
                self.retired.push_back(old);
            }
            self.order_forgotten = true;
            if let Some(c) = &self.current {
                match self.pairing.model_is_paired(c.model_id(), c.revision()) {
                    Ok(()) => {}
                    // From before the paired session's reset: never again.
                    Err(NotYet::OtherModel { .. }) if reset => {
                        self.current = None;
                        dropped = true;
                    }
                    // Another session's, or ahead: that session may pair again,
                    // the announcement catch up.
                    Err(_) => {
                        let c = self.current.take().expect("checked");
                        self.keep_pending(P::from(c));
                        demoted = true;
                    }
                }
            }
        }
        Ok(Beat {
            heard,
            dropped,
            demoted,
        })
    }

    /// The pending model to use now, if one is: the paired operator's
    /// (its model id, not ahead of the announcement), newer than the model in
    /// use (or of another id, or none in use); the highest revision of those. It
    /// leaves pending with every older one of its id. Prepare it and
    /// [`install`](Self::install) it.
    pub fn take_adoptable(&mut self) -> Option<P> {
        self.pairing.paired()?;
        let current = self.current.as_ref();
        let best = self
            .pending
            .iter()
            .enumerate()
            .filter(|(_, p)| {
                self.pairing
                    .model_is_paired(p.model_id(), p.revision())
                    .is_ok()
                    && !current.is_some_and(|c| {
                        c.model_id() == p.model_id() && p.revision() <= c.revision()
                    })
            })
            .max_by_key(|(_, p)| p.revision())
            .map(|(i, _)| i)?;
        let chosen = self.pending.remove(best).expect("an index of pending");
        let (id, revision) = (chosen.model_id().to_string(), chosen.revision());
        self.pending
            .retain(|p| !(p.model_id() == id && p.revision() <= revision));
        Some(chosen)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq)]
    struct M(&'static str, u64);
    impl Candidate for M {
        fn model_id(&self) -> &str {
            self.0
        }
        fn revision(&self) -> u64 {
            self.1
        }
    }

    const S: Nanos = 1_000_000_000;

    fn session() -> ModelSession<M, M> {
        ModelSession::new(Pairing::new(None, 3 * S))
    }

    #[test]
    fn a_model_before_its_heartbeat_waits_and_is_adopted() {
        let mut s = session();
        s.heartbeat(0, "a/1;m").unwrap();
        s.install(M("m", 1)).unwrap();
        // Revision 2 arrives before the heartbeat announcing it.
        assert_eq!(
            s.verdict("m", 2),
            Ok(Verdict::Wait(NotYet::Ahead {
                revision: 2,
                announced: 1
            }))
        );
        s.keep_pending(M("m", 2));
        assert_eq!(s.take_adoptable(), None);
        s.heartbeat(S / 10, "a/2;m").unwrap();
        assert_eq!(s.take_adoptable(), Some(M("m", 2)));
        assert_eq!(s.install(M("m", 2)), Ok(Installed::InUse));
        assert_eq!(s.current(), Some(&M("m", 2)));
    }

    #[test]
    fn a_reset_drops_the_old_model_and_adopts_the_new_one() {
        let mut s = session();
        s.heartbeat(0, "a/3;m").unwrap();
        s.install(M("m", 3)).unwrap();
        // The reset's first model comes before the heartbeat naming its id.
        assert!(matches!(
            s.verdict("n", 1),
            Ok(Verdict::Wait(NotYet::OtherModel { .. }))
        ));
        s.keep_pending(M("n", 1));
        let beat = s.heartbeat(S, "a/1;n").unwrap();
        assert!(beat.dropped && matches!(beat.heard, Heard::Reset { .. }));
        assert_eq!(s.current(), None);
        assert_eq!(s.take_adoptable(), Some(M("n", 1)));
    }

    #[test]
    fn a_foreign_top_revision_waits_forever_and_pins_nothing() {
        let mut s = session();
        s.heartbeat(0, "a/610;m").unwrap();
        s.install(M("m", 610)).unwrap();
        assert!(matches!(s.verdict("m", u64::MAX), Ok(Verdict::Wait(_))));
        s.keep_pending(M("m", u64::MAX));
        s.heartbeat(S, "a/611;m").unwrap();
        assert_eq!(s.take_adoptable(), None);
        assert_eq!(s.verdict("m", 611), Ok(Verdict::Use));
    }

    #[test]
    fn unpaired_models_are_provisional() {
        let mut s = session();
        // A foreign top revision of the operator's id, then the genuine one:
        // neither refused before a pairing.
        s.install(M("m", u64::MAX)).unwrap();
        assert_eq!(s.verdict("m", 5), Ok(Verdict::Wait(NotYet::Unpaired)));
        s.keep_pending(M("m", 5));
        let beat = s.heartbeat(0, "a/5;m").unwrap();
        assert!(beat.demoted);
        assert_eq!(s.take_adoptable(), Some(M("m", 5)));
        s.install(M("m", 5)).unwrap();
        assert_eq!(s.current(), Some(&M("m", 5)));
    }

    #[test]
    fn an_unpaired_model_replaced_by_a_forged_top_revision_comes_back() {
        let mut s = session();
        // The genuine one first, in use; then the forged top revision replaces
        // it (nothing tells them apart before a pairing).
        s.install(M("m", 5)).unwrap();
        s.install(M("m", u64::MAX)).unwrap();
        assert_eq!(s.current(), Some(&M("m", u64::MAX)));
        // The pairing announces 5: the forged one goes pending, 5 is adopted
        // (it was dropped when replaced: no model at all, for good).
        let beat = s.heartbeat(0, "a/5;m").unwrap();
        assert!(beat.demoted);
        assert_eq!(s.take_adoptable(), Some(M("m", 5)));
        s.install(M("m", 5)).unwrap();
        assert_eq!(s.current(), Some(&M("m", 5)));
    }

    #[test]
    fn pending_is_bounded_and_keeps_the_paired_ids_longest() {
        let mut s = session();
        s.heartbeat(0, "a/0;m").unwrap();
        s.keep_pending(M("m", 1));
        // Of one id the highest PER_ID revisions.
        for r in 0..10 {
            s.keep_pending(M("x", r));
        }
        assert_eq!(s.pending().count(), 1 + PER_ID);
        assert!(s.pending().any(|p| *p == M("x", 9)));
        // Of many ids at most MAX_PENDING, the paired id's kept longest.
        const IDS: [&str; 10] = ["a", "b", "c", "d", "e", "f", "g", "h", "i", "j"];
        for id in IDS {
            s.keep_pending(M(id, 1));
        }
        assert_eq!(s.pending().count(), MAX_PENDING);
        assert!(s.pending().any(|p| *p == M("m", 1)));
    }
}
