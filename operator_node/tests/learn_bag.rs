//! `~/learn_bag`'s core (`operator_node::learn_bag`): a recording learned on top
//! of the live session's model is what `replay::learn` gives from that model, and
//! becomes its next revision (saved, then published); a bad recording, or a live
//! model that changed meanwhile, changes nothing.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use bag::{Event, Payload};
use common::*;
use msgs::RosMessage;
use operator_node::learn_bag::{Job, LearnBagError, Refused};
use operator_node::{replay, Output, Start};

/// A month before [`T0`]: the recording is old, and is not refused for it.
const OLD: i64 = T0 - 30 * 24 * 3600 * SEC as i64;

/// A recorded demonstration (the gate on, the motion backwards at 100 Hz, the
/// gate off), stamped from `t0`, received 1 ms after each stamp.
fn recording(t0: i64) -> Vec<Event> {
    let times = stamps(MOTION_SECONDS, 0.01, 0.2, 3);
    let at = |t: i64| (t0 + t) as u64 + 1_000_000;
    let mut events = vec![Event {
        log_time: at(0) - 500_000,
        publish_time: at(0) - 500_000,
        payload: Payload::Recording(true),
    }];
    for &t in &times {
        let q: Vec<f64> = motion(MOTION_SECONDS - t as f64 * 1e-9)
            .iter()
            .map(|x| x + 0.3)
            .collect();
        events.push(Event {
            log_time: at(t),
            publish_time: at(t),
            payload: Payload::JointState(joint_state(t0 + t, &q)),
        });
    }
    let end = at(*times.last().unwrap()) + 5_000_000;
    events.push(Event {
        log_time: end,
        publish_time: end,
        payload: Payload::Recording(false),
    });
    events
}

/// A live session that learned one demonstration.
fn live() -> Driver {
    let mut d = Driver::new(settings(|_| {}));
    record(&mut d, &stamps(MOTION_SECONDS, 0.01, 0.0, 0), 10 * SEC);
    d.drain();
    d.outputs.clear();
    d
}

/// `events` written as an MCAP file, as rosbag2 writes one.
fn write_mcap(path: &Path, events: &[Event]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let none = BTreeMap::new();
    let channel = |w: &mut mcap::Writer<_>, ty: String, topic: &str| {
        let schema = w.add_schema(&ty, "ros2msg", b"").unwrap();
        w.add_channel(schema, topic, "cdr", &none).unwrap()
    };
    let states = channel(&mut w, msgs::JointState::ros_name(), "/robot/joint_states");
    let gate = channel(&mut w, msgs::Bool::ros_name(), "/operator/recording");
    for (i, e) in events.iter().enumerate() {
        let (channel_id, data) = match &e.payload {
            Payload::JointState(m) => (states, msgs::to_cdr(m).unwrap()),
            Payload::Recording(on) => (gate, msgs::to_cdr(&msgs::Bool { data: *on }).unwrap()),
            Payload::Trajectory(_) => unreachable!(),
        };
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: i as u32,
            log_time: e.log_time,
            publish_time: e.publish_time,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_recording_becomes_the_next_revision_as_replay_learns_it() {
    let mut d = live();
    let before = d.session.model().unwrap();
    let events = recording(OLD);
    let expected = replay::learn(
        d.session.settings().clone(),
        Start::Resume(Box::new(before.clone())),
        &events,
    )
    .unwrap()
    .model
    .unwrap();
    assert!(expected.revision > before.revision);
    assert_ne!(expected, before, "the recording taught nothing");

    let job = Job::new(&d.session).unwrap();
    assert_eq!(job.base().revision, before.revision);
    let learned = job.learn_events(Path::new("x.mcap"), &events).unwrap();
    assert_eq!(learned.stats.demonstrations, 1);
    assert_same_model(&learned.model, &expected, "learned vs replay::learn");
    // Nothing changes until it is adopted.
    assert_eq!(d.session.model().unwrap(), before);

    let demos = d.session.stats().demonstrations;
    let revision = d.session.adopt(learned).unwrap();
    assert_eq!(revision, expected.revision);
    assert_same_model(&d.session.model().unwrap(), &expected, "adopted");
    let s = d.session.stats();
    assert_eq!((s.bags, s.demonstrations), (1, demos + 1));
    // Saved, then published, once.
    d.drain();
    let models: Vec<(bool, u64)> = d
        .outputs
        .iter()
        .filter_map(|(_, o)| match o {
            Output::SaveModel(m) => Some((false, m.revision)),
            Output::PublishModel(m) => Some((true, m.revision)),
            _ => None,
        })
        .collect();
    assert_eq!(models, [(false, revision), (true, revision)]);
    let frame = d.session.heartbeat_frame("s");
    assert!(frame.contains(&format!("/{revision};")), "{frame}");

    // Live learning goes on from it as from the same model resumed.
    record(&mut d, &stamps(2.0, 0.01, 0.0, 1), 40 * SEC);
    let mut resumed = Driver::start(settings(|_| {}), Start::Resume(Box::new(expected)));
    record(&mut resumed, &stamps(2.0, 0.01, 0.0, 1), 40 * SEC);
    assert_same_model(
        &d.session.model().unwrap(),
        &resumed.session.model().unwrap(),
        "after a live demonstration",
    );
}

#[test]
fn a_file_is_learned_and_a_bad_one_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("demo_0.mcap");
    let events = recording(OLD);
    write_mcap(&good, &events);
    let mut d = live();
    let before = d.session.model().unwrap();
    let from_events = Job::new(&d.session)
        .unwrap()
        .learn_events(&good, &events)
        .unwrap();
    let from_file = Job::new(&d.session)
        .unwrap()
        .learn_file(Some(&good))
        .unwrap();
    assert_same_model(&from_file.model, &from_events.model, "file vs events");

    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let not_mcap = dir.path().join("x.db3");
    std::fs::write(&not_mcap, b"SQLite format 3\0").unwrap();
    let cases: [(&Path, &str); 4] = [
        (&cut, "truncated at offset"),
        (&not_mcap, "not an MCAP file"),
        (&dir.path().join("none.mcap"), "No such file"),
        (dir.path(), "is a directory"),
    ];
    for (path, needle) in cases {
        let e = Job::new(&d.session).unwrap().learn_file(Some(path));
        let e = e.expect_err("refused").to_string();
        assert!(
            e.contains(needle) && e.contains(&*path.to_string_lossy()),
            "{e}"
        );
    }
    let e = Job::new(&d.session)
        .unwrap()
        .learn_file(None)
        .err()
        .unwrap();
    assert!(matches!(e, LearnBagError::NoFile), "{e}");
    assert!(e.to_string().contains("learn_bag.file"), "{e}");
    // The bound comes before reading.
    let topics = d.session.settings().learn_bag.topics.clone();
    let e = bag::read::read_file_at_most(&good, &topics, 1000).unwrap_err();
    assert!(e.to_string().contains("more than the 1000"), "{e}");
    // Another topic: named with the topics the file has.
    let mut other = live();
    let mut s = other.session.settings().clone();
    s.learn_bag.topics.joint_states = "/arm/joint_states".into();
    other.session.apply_dynamic(&s);
    let e = Job::new(&other.session).unwrap().learn_file(Some(&good));
    let e = e.err().unwrap().to_string();
    assert!(
        e.contains("no channel of /arm/joint_states") && e.contains("/robot/joint_states"),
        "{e}"
    );

    assert_eq!(d.session.model().unwrap(), before);
    d.drain();
    assert_eq!(d.count(is_save) + d.count(is_publish), 0);
}

#[test]
fn a_recording_of_other_joints_or_without_a_demonstration_teaches_nothing() {
    let d = live();
    let mut events = recording(OLD);
    for e in &mut events {
        if let Payload::JointState(m) = &mut e.payload {
            for n in &mut m.name {
                *n = n.replace("left_", "other_");
            }
        }
    }
    let e = Job::new(&d.session)
        .unwrap()
        .learn_events(Path::new("o.mcap"), &events);
    let e = e.err().unwrap().to_string();
    assert!(
        e.contains("nothing learned") && e.contains("an operator joint is missing"),
        "{e}"
    );
    assert!(e.contains("`joints`"), "{e}");
    // No gate, no segmentation: joint states but no demonstration.
    let events: Vec<Event> = recording(OLD)
        .into_iter()
        .filter(|e| !matches!(e.payload, Payload::Recording(_)))
        .collect();
    let e = Job::new(&d.session)
        .unwrap()
        .learn_events(Path::new("o.mcap"), &events);
    let e = e.err().unwrap().to_string();
    assert!(e.contains("no demonstration"), "{e}");
}

#[test]
fn a_model_that_changed_meanwhile_is_not_replaced() {
    let events = recording(OLD);
    // Live demonstrations while the recording was learned.
    let mut d = live();
    let learned = Job::new(&d.session)
        .unwrap()
        .learn_events(Path::new("a.mcap"), &events)
        .unwrap();
    record(&mut d, &stamps(2.0, 0.01, 0.0, 1), 40 * SEC);
    let now = d.session.model().unwrap();
    let e = d.session.adopt(learned).unwrap_err();
    assert!(matches!(e, Refused::Changed { .. }), "{e}");
    assert_eq!(d.session.model().unwrap(), now);
    assert_eq!(d.session.stats().bags, 0);

    // A demonstration running: neither started nor taken.
    let mut d = live();
    let learned = Job::new(&d.session)
        .unwrap()
        .learn_events(Path::new("a.mcap"), &events)
        .unwrap();
    let t = d.now + SEC;
    d.recording(t, true);
    assert_eq!(Job::new(&d.session).err(), Some(Refused::Demonstration));
    assert_eq!(d.session.adopt(learned).err(), Some(Refused::Demonstration));

    // Reset meanwhile: another model id.
    let d = live();
    let mut learned = Job::new(&d.session)
        .unwrap()
        .learn_events(Path::new("a.mcap"), &events)
        .unwrap();
    learned.base.model_id = "another".into();
    let mut d = d;
    assert!(matches!(
        d.session.adopt(learned),
        Err(Refused::Reset { .. })
    ));
}

#[test]
fn a_fresh_session_learns_a_recording_as_hsmm_learn_does() {
    let mut d = Driver::new(settings(|_| {}));
    let events = recording(OLD);
    let expected = replay::learn(
        d.session.settings().clone(),
        Start::Fresh {
            model_id: "test".into(),
        },
        &events,
    )
    .unwrap()
    .model
    .unwrap();
    let learned = Job::new(&d.session)
        .unwrap()
        .learn_events(Path::new("a.mcap"), &events)
        .unwrap();
    assert_eq!(d.session.adopt(learned), Ok(expected.revision));
    assert_same_model(&d.session.model().unwrap(), &expected, "fresh");
}
