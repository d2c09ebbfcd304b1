//! Baxter's description over JSON lines, to cross-check it against an independent
//! implementation (`tests/test_interop_kinematics.py` against the test world's
//! numpy kinematics).
//!
//! Requests, one per line:
//! - `{"arm": "left", "q": [7 angles]}` → `{"position": [x, y, z], "rotation": [[3], [3], [3]]}`
//!   (the gripper tip in the base frame; rotation rows);
//! - `{"constants": true}` → joint names, limits, velocity limits, neutral pose,
//!   mirror signs.

use std::io::{self, BufRead, Write};

use anyhow::{anyhow, Context};
use baxter::{Arm, Joint, JointVector};
use serde_json::{json, Value};

fn answer(request: &Value) -> anyhow::Result<Value> {
    if request.get("constants").is_some() {
        return Ok(json!({
            "names": { "left": Arm::Left.joint_names(), "right": Arm::Right.joint_names() },
            "lower": Joint::ALL.map(|j| j.limits().lower),
            "upper": Joint::ALL.map(|j| j.limits().upper),
            "velocity": baxter::VELOCITY_LIMITS,
            "neutral": baxter::NEUTRAL,
            "mirror_signs": baxter::MIRROR_SIGNS,
        }));
    }
    let arm: Arm = request["arm"].as_str().context("arm")?.parse()?;
    let q: Vec<f64> = serde_json::from_value(request["q"].clone()).context("q")?;
    let q: JointVector = q.try_into().map_err(|_| anyhow!("q needs 7 angles"))?;
    let pose = baxter::tip_pose(arm, &q);
    let r = pose.rotation.to_rotation_matrix();
    let m = r.matrix();
    let p = pose.translation.vector;
    Ok(json!({
        "position": [p.x, p.y, p.z],
        "rotation": (0..3).map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]).collect::<Vec<_>>(),
    }))
}

fn main() -> anyhow::Result<()> {
    let mut out = io::stdout().lock();
    for line in io::stdin().lock().lines() {
        let line = line?;
        let reply = serde_json::from_str::<Value>(&line)
            .map_err(anyhow::Error::from)
            .and_then(|r| answer(&r))
            .unwrap_or_else(|e| json!({ "error": e.to_string() }));
        writeln!(out, "{reply}")?;
        out.flush()?;
    }
    Ok(())
}
