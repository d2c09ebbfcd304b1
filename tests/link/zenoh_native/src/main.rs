//! A probe of ros2-client's native Zenoh backend (no DDS) across the link emulator
//! (issue 11, item 3). Two roles, one topic pair shaped like the nodes':
//!
//!   hsmm-zenoh-native operator CONFIG.json5 [--heartbeat-rate HZ] [--model-bytes N]
//!                                           [--model-period S] [--domain D]
//!   hsmm-zenoh-native remote   CONFIG.json5 [--domain D]
//!   hsmm-zenoh-native router   CONFIG.json5
//!
//! `operator` publishes `/teleop/heartbeat` (`std_msgs/Header`, reliable, volatile,
//! like operator_node's writer) at `--heartbeat-rate` (20 Hz) and, every
//! `--model-period` seconds (5 s), a new revision of a model-sized message on
//! `/hsmm/model` (`hsmm_probe/Model`, about `--model-bytes` of CDR, 6 400; asked for
//! as reliable, transient-local, keep-last 1 like `msgs::qos::latched`).
//! `remote` subscribes to both. Each logs one JSON object per line on stdout:
//! every publication / arrival with its wall-clock time (`t_ns`, CLOCK_REALTIME,
//! the same clock in both namespaces of one machine) and, for arrivals, the
//! publisher's timestamp from the rmw_zenoh attachment (`src_ns`); plus the number
//! of matched peers on the heartbeat topic whenever it changes (the backend's graph
//! cache, from liveliness tokens).
//!
//! `router` only opens a zenoh session (CONFIG should say `"mode": "router"`) and
//! keeps it open: the zenoh router of a site, the role `zenohd` / `rmw_zenohd` has
//! in an rmw_zenoh deployment.
//!
//! CONFIG is a zenoh session configuration (JSON5), written by the caller
//! (`tests/link/zenoh_native.py`): mode, endpoints, scouting off.

use std::{
    thread,
    time::{Duration, Instant, SystemTime, UNIX_EPOCH},
};

use ros2_client::{
    qos::{Durability, History, QosProfile, Reliability, WhenFull},
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions,
};
use serde::{Deserialize, Serialize};

const HEARTBEAT: (&str, &str) = ("/teleop", "heartbeat");
const MODEL: (&str, &str) = ("/hsmm", "model");

/// `builtin_interfaces/Time`.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct Time {
    sec: i32,
    nanosec: u32,
}

/// `std_msgs/Header`, what `/teleop/heartbeat` carries; `frame_id` holds a counter.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Header {
    stamp: Time,
    frame_id: String,
}

/// Shaped like `hsmm_msgs/HsmmModel` (`msgs/src/hsmm_msgs.rs`): an identity, a
/// revision and the numbers (K = 14, D = 7 is 6 160 bytes of them).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Model {
    stamp: Time,
    model_id: String,
    revision: u64,
    values: Vec<f64>,
}

fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

fn stamp(ns: i64) -> Time {
    Time {
        sec: (ns / 1_000_000_000) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

fn log(line: serde_json::Value) {
    // One line per event; stdout is a file, flushed by println! on each newline only
    // for a terminal, so flush explicitly.
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}

struct Args {
    role: String,
    config: String,
    heartbeat_rate: f64,
    model_bytes: usize,
    model_period: f64,
    domain: u16,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let role = it.next().ok_or("missing role (operator|remote)")?;
    let config = it.next().ok_or("missing CONFIG.json5")?;
    let mut a = Args {
        role,
        config,
        heartbeat_rate: 20.0,
        model_bytes: 6400,
        model_period: 5.0,
        domain: 0,
    };
    while let Some(flag) = it.next() {
        let v = it.next().ok_or(format!("{flag} needs a value"))?;
        let bad = |e: &dyn std::fmt::Display| format!("{flag} {v}: {e}");
        match flag.as_str() {
            "--heartbeat-rate" => a.heartbeat_rate = v.parse().map_err(|e| bad(&e))?,
            "--model-bytes" => a.model_bytes = v.parse().map_err(|e| bad(&e))?,
            "--model-period" => a.model_period = v.parse().map_err(|e| bad(&e))?,
            "--domain" => a.domain = v.parse().map_err(|e| bad(&e))?,
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    if !matches!(a.role.as_str(), "operator" | "remote" | "router") {
        return Err(format!("unknown role {}", a.role));
    }
    Ok(a)
}

fn latched() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Block,
        })
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!(
                "hsmm-zenoh-native: {e}\nusage: hsmm-zenoh-native operator|remote|router \
                       CONFIG.json5 [--heartbeat-rate HZ] [--model-bytes N] [--model-period S] \
                       [--domain D]"
            );
            std::process::exit(2);
        }
    };
    let config = zenoh::Config::from_file(&args.config).unwrap_or_else(|e| {
        eprintln!("hsmm-zenoh-native: {}: {e}", args.config);
        std::process::exit(2);
    });
    if args.role == "router" {
        use zenoh::Wait;
        let session = zenoh::open(config).wait().expect("open the zenoh router");
        log(
            serde_json::json!({"ev": "start", "role": "router", "t_ns": now_ns(),
                               "zid": session.zid().to_string()}),
        );
        loop {
            thread::sleep(Duration::from_secs(3600));
        }
    }
    let ctx = Context::with_options(
        ContextOptions::new()
            .domain_id(args.domain)
            .zenoh_config(config),
    )
    .expect("open the zenoh session");
    let node = ctx
        .new_node(
            NodeName::new("/", &format!("{}_probe", args.role)).unwrap(),
            NodeOptions::new(),
        )
        .expect("create the node");
    let hb_topic = node.create_topic(
        &Name::new(HEARTBEAT.0, HEARTBEAT.1).unwrap(),
        MessageTypeName::new("std_msgs", "Header"),
        &QosProfile::publisher_default(),
    );
    let model_topic = node.create_topic(
        &Name::new(MODEL.0, MODEL.1).unwrap(),
        MessageTypeName::new("hsmm_probe", "Model"),
        &latched(),
    );
    log(
        serde_json::json!({"ev": "start", "role": args.role, "t_ns": now_ns(),
                           "zid": ctx.session().zid().to_string()}),
    );

    if args.role == "operator" {
        let hb = node
            .create_publisher::<Header>(&hb_topic, None)
            .expect("heartbeat publisher");
        let model = node
            .create_publisher::<Model>(&model_topic, None)
            .expect("model publisher");
        let n_values = args.model_bytes.saturating_sub(64) / 8;
        let period = Duration::from_secs_f64(1.0 / args.heartbeat_rate);
        let model_every = (args.model_period * args.heartbeat_rate).round().max(1.0) as u64;
        let t0 = Instant::now();
        let mut peers = usize::MAX;
        for seq in 0u64.. {
            let due = t0 + period * seq as u32;
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                thread::sleep(wait);
            }
            let t = now_ns();
            let r = hb.publish(Header {
                stamp: stamp(t),
                frame_id: seq.to_string(),
            });
            log(
                serde_json::json!({"ev": "pub", "topic": "heartbeat", "seq": seq, "t_ns": t,
                                   "ok": r.is_ok()}),
            );
            if seq % model_every == model_every / 2 {
                let revision = seq / model_every + 1;
                let m = Model {
                    stamp: stamp(t),
                    model_id: "probe".into(),
                    revision,
                    values: vec![revision as f64; n_values],
                };
                let t = now_ns();
                let r = model.publish(m);
                log(
                    serde_json::json!({"ev": "pub", "topic": "model", "revision": revision,
                                       "values": n_values, "t_ns": t, "ok": r.is_ok(),
                                       "took_ns": now_ns() - t}),
                );
            }
            let n = hb.get_subscription_count(&node);
            if n != peers {
                peers = n;
                log(
                    serde_json::json!({"ev": "matched", "topic": "heartbeat", "count": n,
                                       "t_ns": now_ns()}),
                );
            }
        }
    } else {
        let hb = node
            .create_subscription::<Header>(&hb_topic, None)
            .expect("heartbeat sub");
        let model = node
            .create_subscription::<Model>(&model_topic, None)
            .expect("model sub");
        thread::spawn(move || loop {
            match futures::executor::block_on(hb.async_take()) {
                Ok((h, info)) => log(serde_json::json!({
                    "ev": "recv", "topic": "heartbeat", "t_ns": now_ns(),
                    "seq": h.frame_id.parse::<u64>().ok(),
                    "src_ns": info.source_timestamp().map(|t| t.to_nanos()),
                    "sn": info.sequence_number()})),
                Err(e) => log(serde_json::json!({"ev": "error", "topic": "heartbeat",
                                                 "error": format!("{e:?}"), "t_ns": now_ns()})),
            }
        });
        thread::spawn(move || loop {
            match futures::executor::block_on(model.async_take()) {
                Ok((m, info)) => log(serde_json::json!({
                    "ev": "recv", "topic": "model", "t_ns": now_ns(), "revision": m.revision,
                    "values": m.values.len(),
                    "src_ns": info.source_timestamp().map(|t| t.to_nanos())})),
                Err(e) => log(serde_json::json!({"ev": "error", "topic": "model",
                                                 "error": format!("{e:?}"), "t_ns": now_ns()})),
            }
        });
        let mut peers = usize::MAX;
        loop {
            let n = ctx.publisher_count("/teleop/heartbeat");
            if n != peers {
                peers = n;
                log(
                    serde_json::json!({"ev": "matched", "topic": "heartbeat", "count": n,
                                       "t_ns": now_ns()}),
                );
            }
            thread::sleep(Duration::from_millis(50));
        }
    }
}
