//! Hostile and careless input on virtual time (issue 13): joint-state stamps
//! far from the node's clock, malformed stamps, and an input that stops — the
//! operator stays responsive and never reports itself alive while blind.

mod common;

use common::*;
use msgs::Time;
use operator_node::{DropReason, Output};

/// The wall clock of the test: the stamps' epoch time at session time `now`.
fn wall(now: u64) -> i64 {
    T0 + now as i64 - 10 * SEC as i64
}

#[test]
fn the_heartbeat_stops_when_the_joint_states_stop() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    // No input yet: no heartbeat.
    d.advance_to(10 * SEC);
    assert_eq!(d.count(is_heartbeat), 0);
    // 100 Hz joint states for 2 s: heartbeats at 20 Hz.
    for i in 0..200u64 {
        let now = 10 * SEC + i * 10_000_000;
        d.advance_to(now);
        d.session
            .handle_joint_state_at(now, wall(now), &joint_state(wall(now), &motion(0.0)));
    }
    let last_input = d.now;
    d.advance_to(last_input + 5 * SEC);
    let beats: Vec<u64> = d
        .outputs
        .iter()
        .filter(|(_, o)| *o == Output::Heartbeat)
        .map(|(t, _)| *t)
        .collect();
    assert!(beats.len() >= 40, "{}", beats.len());
    let after: Vec<&u64> = beats.iter().filter(|&&t| t > last_input).collect();
    // Beats continue for heartbeat_input_timeout (0.5 s) at most, then stop.
    assert!(
        after.iter().all(|&&t| t <= last_input + SEC / 2),
        "{after:?}"
    );
    assert!(after.len() >= 9 && after.len() <= 11, "{}", after.len());
    assert!(d.session.stats().heartbeats_withheld > 80);
    // The input returns: so does the heartbeat.
    let back = d.now;
    d.session
        .handle_joint_state_at(back, wall(back), &joint_state(wall(back), &motion(0.0)));
    d.advance_to(back + SEC);
    assert!(d
        .outputs
        .iter()
        .any(|(t, o)| *t > back && *o == Output::Heartbeat));
}

#[test]
fn a_stamp_an_hour_ahead_is_dropped_and_blinds_nothing() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    d.recording(10 * SEC, true);
    let mut accepted_after = 0;
    for i in 0..300u64 {
        let now = 10 * SEC + 1 + i * 10_000_000;
        d.advance_to(now);
        let stamp = if i == 100 {
            wall(now) + 3600 * SEC as i64
        } else {
            wall(now)
        };
        let before = d.session.stats().joint_states;
        d.session.handle_joint_state_at(
            now,
            wall(now),
            &joint_state(stamp, &motion(i as f64 * 0.01)),
        );
        if i > 100 && d.session.stats().joint_states > before {
            accepted_after += 1;
        }
    }
    let s = d.session.stats();
    assert_eq!(s.dropped(DropReason::BadStamp), 1);
    assert_eq!(
        accepted_after, 199,
        "every joint state after the bad one is used"
    );
    assert_eq!(s.joint_states, 299);
}

#[test]
fn extreme_and_malformed_stamps_are_refused_at_once() {
    let mut d = Driver::new(settings(|c| c.segmentation_enabled = false));
    d.recording(10 * SEC, true);
    let now = 10 * SEC + 1;
    d.advance_to(now);
    d.session
        .handle_joint_state_at(now, wall(now), &joint_state(wall(now), &motion(0.0)));
    // sec = 2^31 − 1 (year 2038): a gap of 12 years that the resampler would fill.
    let mut far = joint_state(0, &motion(0.1));
    far.header.stamp = Time {
        sec: i32::MAX,
        nanosec: 999_999_999,
    };
    d.session
        .handle_joint_state_at(now + 1, wall(now + 1), &far);
    // nanosec ≥ 1e9, on both paths.
    let mut bad = joint_state(wall(now), &motion(0.1));
    bad.header.stamp.nanosec = 1_500_000_000;
    d.session
        .handle_joint_state_at(now + 2, wall(now + 2), &bad);
    d.session.handle_joint_state(now + 3, &bad);
    // A stamp before the epoch, years off.
    let mut past = joint_state(0, &motion(0.1));
    past.header.stamp = Time {
        sec: i32::MIN,
        nanosec: 0,
    };
    d.session
        .handle_joint_state_at(now + 4, wall(now + 4), &past);
    let s = d.session.stats();
    assert_eq!(s.dropped(DropReason::BadStamp), 4);
    assert_eq!(s.joint_states, 1);
    // The grid holds a handful of samples, not billions.
    assert!(s.grid_samples <= 1, "{}", s.grid_samples);
}
