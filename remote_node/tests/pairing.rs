//! Who may speak (issue 13), on virtual time: the remote follows one operator
//! session; heartbeats and models of others change nothing; revisions cannot be
//! pinned by someone else.

mod common;

use baxter::NEUTRAL;
use common::*;
use hsmm::Model;
use msgs::HsmmModel;
use remote_node::{Mode, ModelRejected, ModelUpdate, Nanos, RemoteController, RemoteParams};

fn model(id: &str, revision: u64) -> HsmmModel {
    let mut m: Model = small_model(revision);
    m.model_id = id.into();
    HsmmModel::from(&m)
}

/// Steps 10 ms at a time, feeding the arm; `beats(t)` lists the frame ids
/// heard at `t`. Returns the modes seen at each step.
fn run(
    c: &mut RemoteController,
    t: &mut Nanos,
    ms: u64,
    beats: impl Fn(Nanos) -> Vec<&'static str>,
) -> Vec<(Nanos, Mode)> {
    let mut arm = SimArm::new(baxter::mirror_joints(&NEUTRAL));
    let mut trace = Trace::default();
    let mut modes = vec![];
    let end = *t + ms * MS;
    while *t < end {
        for frame in beats(*t) {
            let _ = c.handle_heartbeat_from(*t, frame);
        }
        arm.step(0.01);
        c.handle_joint_state(*t, &arm.state()).unwrap();
        if let Some(cmd) = poll(c, *t, &mut trace) {
            arm.held = Some(cmd);
        }
        modes.push((*t, c.mode()));
        *t += 10 * MS;
    }
    modes
}

#[test]
fn a_second_operator_cannot_switch_models_or_keep_the_link_alive() {
    let params = RemoteParams::default(); // pairing_timeout 3 s
    let mut t: Nanos = 1_000 * MS;
    let mut c = controller(&params, t);
    assert!(c.handle_heartbeat_from(t, "aaaa;m1").is_ok());
    assert_eq!(c.pairing().paired().unwrap().session, "aaaa");
    assert!(matches!(
        c.handle_model(t, &model("m1", 3)),
        Ok(ModelUpdate::Accepted { .. })
    ));
    // Two operators at once: 40 alternating models, every one of B kept
    // pending (B may be the next session), none used.
    for i in 0..40 {
        let r = c.handle_model(t, &model("m2", 10 + i));
        assert!(matches!(r, Ok(ModelUpdate::Pending { .. })), "{r:?}");
        assert!(c.handle_heartbeat_from(t, "bbbb;m2").is_err());
    }
    assert_eq!(c.model().unwrap().model_id(), "m1");
    // Both beat for 1 s, then A dies and B goes on: autonomous 0.5 s later.
    let a_dies = t + 1_000 * MS;
    let modes = run(&mut c, &mut t, 2_500, |now| {
        let mut v = vec![];
        if now.is_multiple_of(50 * MS) {
            v.push("bbbb;m2");
            if now < a_dies {
                v.push("aaaa;m1");
            }
        }
        v
    });
    let switch = modes
        .iter()
        .find(|(_, m)| *m == Mode::Autonomous)
        .map(|(at, _)| *at)
        .expect("autonomous although B beats on");
    let last_a = a_dies - 50 * MS;
    assert!(switch > last_a + params_timeout() && switch <= last_a + params_timeout() + 20 * MS);
    // And no model switch happened.
    assert_eq!(c.model().unwrap().model_id(), "m1");
}

fn params_timeout() -> Nanos {
    500 * MS
}

#[test]
fn a_foreign_top_revision_pins_nothing() {
    let params = RemoteParams::default();
    let mut t: Nanos = 1_000 * MS;
    let mut c = controller(&params, t);
    c.handle_heartbeat_from(t, "s1;op").unwrap();
    c.handle_model(t, &model("op", 5)).unwrap();
    // Someone else, another id, revision 2^64 - 1: pending, not used.
    assert!(matches!(
        c.handle_model(t, &model("evil", u64::MAX)),
        Ok(ModelUpdate::Pending { .. })
    ));
    // Someone forging the operator's own id and a top revision within the
    // pairing is taken (no authentication without DDS Security) ...
    c.handle_model(t, &model("op", u64::MAX)).unwrap();
    assert!(matches!(
        c.handle_model(t, &model("op", 6)),
        Err(ModelRejected::Stale { .. })
    ));
    // ... but the operator restarting (a new session, after the old one was
    // silent for pairing_timeout) forgets the order: its revision 6 is taken.
    t += 3_100 * MS;
    c.handle_heartbeat_from(t, "s2;op").unwrap();
    assert_eq!(c.pairing().paired().unwrap().session, "s2");
    assert!(matches!(
        c.handle_model(t, &model("op", 6)),
        Ok(ModelUpdate::Accepted { revision: 6, .. })
    ));
    // And from then on the order holds again.
    assert!(matches!(
        c.handle_model(t, &model("op", 4)),
        Err(ModelRejected::Stale { .. })
    ));
}

#[test]
fn a_new_pairing_drops_a_model_of_another_id() {
    let params = RemoteParams {
        pairing_timeout: 1.0,
        ..RemoteParams::default()
    };
    let mut t: Nanos = 1_000 * MS;
    let mut c = controller(&params, t);
    // A model before any heartbeat is taken ...
    c.handle_model(t, &model("early", 1)).unwrap();
    // ... and dropped when the operator that pairs learns another one.
    c.handle_heartbeat_from(t, "s1;op").unwrap();
    assert!(c.model().is_none());
    let mut events = vec![];
    while let Some(e) = c.poll_event() {
        events.push(e);
    }
    assert!(events.iter().any(|e| matches!(
        e,
        remote_node::Event::Paired {
            dropped_model: true,
            ..
        }
    )));
    c.handle_model(t, &model("op", 1)).unwrap();
    // A configured session never changes.
    let fixed = RemoteParams {
        operator_session: "s1".into(),
        pairing_timeout: 0.1,
        ..RemoteParams::default()
    };
    let mut c = controller(&fixed, t);
    assert!(c.handle_heartbeat_from(t, "intruder").is_err());
    assert!(c.pairing().paired().is_none());
    c.handle_heartbeat_from(t, "s1").unwrap();
    t += 10_000 * MS;
    assert!(c.handle_heartbeat_from(t, "intruder").is_err());
    assert_eq!(c.pairing().paired().unwrap().session, "s1");
}
