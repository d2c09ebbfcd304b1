//! The session state machine (`remote_node::session`, issue 20) on virtual
//! time: random interleavings of the operator's publications, the delivery of
//! its models (in any order, late, after a reset or a restart), its heartbeats,
//! `~/reset`, restarts with `--fresh` or a resumed file, remote restarts (the
//! latched model delivered again), foreign models (the operator's id with
//! revision 2⁶⁴−1, or another id) and foreign heartbeats, and the end of the
//! off-loop preparations in any order.
//!
//! Invariants, after every event:
//! - while paired, the model in use is of the paired model id and not ahead of
//!   the revision its heartbeats announced: never a model of another session,
//!   from before a reset, or ahead of the operator;
//! - while paired with one of the operator's sessions, the model in use is the
//!   operator's (never a foreign one).
//!
//! And at the end, once every model sent has arrived and the operator's
//! heartbeat has been heard: its newest published model is in use (or none,
//! when it has published none since its last reset).

use proptest::prelude::*;
use remote_node::pairing::Pairing;
use remote_node::session::{Candidate, Installed, ModelSession, Verdict};
use remote_node::Nanos;

const MS: Nanos = 1_000_000;
const PAIRING_TIMEOUT: Nanos = 3_000 * MS;

#[derive(Debug, Clone, PartialEq)]
struct M {
    id: String,
    rev: u64,
    genuine: bool,
}

impl Candidate for M {
    fn model_id(&self) -> &str {
        &self.id
    }
    fn revision(&self) -> u64 {
        self.rev
    }
}

#[derive(Debug, Clone)]
enum Op {
    Publish,
    /// Delivers the oldest model in flight of the writer `n % writers`.
    Deliver(usize),
    Heartbeat,
    /// Finishes the `n % len`-th preparation under way.
    FinishPreparation(usize),
    Advance(u64),
    Reset,
    RestartFresh,
    RestartResumed,
    RestartRemote,
    /// Revision 2⁶⁴−1 of the operator's model id.
    ForeignTop,
    /// Another id, this revision.
    ForeignOther(u64),
    ForeignHeartbeat,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => Just(Op::Publish),
        6 => any::<usize>().prop_map(Op::Deliver),
        6 => Just(Op::Heartbeat),
        4 => any::<usize>().prop_map(Op::FinishPreparation),
        3 => (0u64..5_000).prop_map(Op::Advance),
        1 => Just(Op::Reset),
        1 => Just(Op::RestartFresh),
        1 => Just(Op::RestartResumed),
        1 => Just(Op::RestartRemote),
        1 => Just(Op::ForeignTop),
        1 => (0u64..20).prop_map(Op::ForeignOther),
        1 => Just(Op::ForeignHeartbeat),
    ]
}

type Remote = ModelSession<M, M>;

struct World {
    t: Nanos,
    /// The operator now.
    session: String,
    model_id: String,
    published: u64,
    /// Every session id the operator used.
    sessions: Vec<String>,
    next_id: u64,
    /// Models sent and not yet delivered, per writer (one writer per operator
    /// session, plus the foreigner's); reliable: in order per writer.
    in_flight: Vec<(String, std::collections::VecDeque<M>)>,
    remote: Remote,
    /// Off-loop preparations under way.
    preparing: Vec<M>,
    /// Foreign models sent so far.
    forged: usize,
}

/// Most foreign models a case sends: pending holds `MAX_PENDING` models, and a
/// flood of forged ones can push a genuine one out (nothing tells them apart
/// without DDS Security).
const MAX_FORGED: usize = remote_node::session::MAX_PENDING - 2;

impl World {
    fn new() -> Self {
        let mut w = Self {
            t: 1_000 * MS,
            session: String::new(),
            model_id: String::new(),
            published: 0,
            sessions: vec![],
            next_id: 0,
            in_flight: vec![],
            remote: Remote::new(Pairing::new(None, PAIRING_TIMEOUT)),
            preparing: vec![],
            forged: 0,
        };
        w.new_session();
        w.model_id = w.fresh_id("m");
        w
    }

    fn fresh_id(&mut self, prefix: &str) -> String {
        self.next_id += 1;
        format!("{prefix}{}", self.next_id)
    }

    fn new_session(&mut self) {
        self.session = self.fresh_id("s");
        self.sessions.push(self.session.clone());
    }

    fn send(&mut self, writer: &str, m: M) {
        if !m.genuine {
            if self.forged >= MAX_FORGED {
                return;
            }
            self.forged += 1;
        }
        match self.in_flight.iter_mut().find(|(w, _)| w == writer) {
            Some((_, q)) => q.push_back(m),
            None => self
                .in_flight
                .push((writer.to_string(), std::collections::VecDeque::from([m]))),
        }
    }

    fn latest(&self) -> Option<M> {
        (self.published > 0).then(|| M {
            id: self.model_id.clone(),
            rev: self.published,
            genuine: true,
        })
    }

    /// A model arrives at the remote (what `link.rs` does with a batch of one).
    fn arrive(&mut self, m: M) {
        match self.remote.verdict(&m.id, m.rev) {
            Ok(Verdict::Use) => self.preparing.push(m),
            Ok(Verdict::Duplicate) | Err(_) => {}
            Ok(Verdict::Wait(_)) => self.remote.keep_pending(m),
        }
    }

    /// What the controller does after a heartbeat or an install.
    fn adopt(&mut self) {
        while let Some(m) = self.remote.take_adoptable() {
            self.preparing.push(m);
        }
    }

    fn heartbeat(&mut self, frame: &str) {
        if self.remote.heartbeat(self.t, frame).is_ok() {
            self.adopt();
        }
    }

    fn operator_beat(&mut self) {
        let frame = msgs::HeartbeatFrame::format_announcing(
            &self.session,
            &self.model_id,
            self.published,
            None,
        );
        self.heartbeat(&frame);
    }

    fn finish(&mut self, i: usize) {
        let m = self.preparing.remove(i);
        if let Ok(Installed::InUse) = self.remote.install(m) {
            self.adopt();
        }
    }

    fn apply(&mut self, op: &Op) {
        match op {
            Op::Publish => {
                self.published += 1;
                let m = self.latest().expect("published");
                let writer = self.session.clone();
                self.send(&writer, m);
            }
            Op::Deliver(n) => {
                let live: Vec<usize> = (0..self.in_flight.len())
                    .filter(|&i| !self.in_flight[i].1.is_empty())
                    .collect();
                if !live.is_empty() {
                    let i = live[n % live.len()];
                    let m = self.in_flight[i].1.pop_front().expect("not empty");
                    self.arrive(m);
                }
            }
            Op::Heartbeat => self.operator_beat(),
            Op::FinishPreparation(n) => {
                if !self.preparing.is_empty() {
                    self.finish(n % self.preparing.len());
                }
            }
            Op::Advance(ms) => self.t += ms * MS,
            Op::Reset => {
                self.model_id = self.fresh_id("m");
                self.published = 0;
            }
            Op::RestartFresh => {
                self.new_session();
                self.model_id = self.fresh_id("m");
                self.published = 0;
            }
            Op::RestartResumed => {
                // The file holds the newest published revision (saved before
                // published); the new session publishes it at once.
                self.new_session();
                if let Some(m) = self.latest() {
                    let writer = self.session.clone();
                    self.send(&writer, m);
                }
            }
            Op::RestartRemote => {
                self.remote = Remote::new(Pairing::new(None, PAIRING_TIMEOUT));
                self.preparing.clear();
                // A new reader: only the latched sample of the live writer.
                for (_, q) in &mut self.in_flight {
                    q.clear();
                }
                if let Some(m) = self.latest() {
                    let writer = self.session.clone();
                    self.send(&writer, m);
                }
            }
            Op::ForeignTop => {
                let m = M {
                    id: self.model_id.clone(),
                    rev: u64::MAX,
                    genuine: false,
                };
                self.send("foreigner", m);
            }
            Op::ForeignOther(rev) => {
                let m = M {
                    id: "f".into(),
                    rev: *rev,
                    genuine: false,
                };
                self.send("foreigner", m);
            }
            Op::ForeignHeartbeat => self.heartbeat("evil/7;fx"),
        }
    }

    fn check_safety(&self, step: usize) -> Result<(), TestCaseError> {
        let (Some(p), Some(c)) = (self.remote.pairing().paired(), self.remote.current()) else {
            return Ok(());
        };
        if let Some(id) = &p.model_id {
            prop_assert_eq!(&c.id, id, "step {}: model of another id in use", step);
        }
        if let Some(a) = p.announced {
            prop_assert!(c.rev <= a, "step {}: {:?} ahead of {}", step, c, a);
        }
        if self.sessions.contains(&p.session) {
            prop_assert!(c.genuine, "step {}: foreign {:?} in use", step, c);
        }
        Ok(())
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2_000, ..ProptestConfig::default() })]

    #[test]
    fn never_a_stale_or_foreign_model_and_always_the_newest(ops in prop::collection::vec(op(), 1..60)) {
        let mut w = World::new();
        for (step, op) in ops.iter().enumerate() {
            w.apply(op);
            w.check_safety(step)?;
        }
        // Everything arrives; the operator's heartbeat is heard after every
        // other session's silence; every preparation ends.
        for (_, q) in std::mem::take(&mut w.in_flight) {
            for m in q {
                w.arrive(m);
            }
        }
        w.t += PAIRING_TIMEOUT + MS;
        for _ in 0..3 {
            w.operator_beat();
            while !w.preparing.is_empty() {
                w.finish(0);
            }
            w.check_safety(ops.len())?;
        }
        let paired = w.remote.pairing().paired().map(|p| p.session.clone());
        prop_assert_eq!(paired.as_deref(), Some(w.session.as_str()));
        prop_assert_eq!(w.remote.current().cloned(), w.latest(), "ops {:?}", ops);
    }
}
