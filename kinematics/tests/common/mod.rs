//! A Baxter URDF written from the `baxter` crate's numbers (the
//! `baxter_description` joint origins, axes and limits as `shared/notes/baxter.md`
//! tabulates them), both arms, with the electric gripper's tip as a link.

#![allow(dead_code)]

use baxter::kinematics::{mount_origin, Origin, JOINT_ORIGINS, TOOL_LENGTH};
use baxter::{Arm, JOINT_COUNT, POSITION_LIMITS, VELOCITY_LIMITS};

/// Link names of one arm, mount first: `<side>_arm_mount`, the seven links the
/// joints move, and the tool links.
fn links(arm: Arm) -> Vec<String> {
    let s = arm.side();
    [
        "arm_mount",
        "upper_shoulder",
        "lower_shoulder",
        "upper_elbow",
        "lower_elbow",
        "upper_forearm",
        "lower_forearm",
        "wrist",
        "hand",
        "gripper_base",
        "gripper",
    ]
    .iter()
    .map(|l| format!("{s}_{l}"))
    .collect()
}

fn origin_xml(o: &Origin) -> String {
    let [x, y, z] = o.xyz;
    let [r, p, w] = o.rpy;
    // `{}` prints the shortest decimal that reads back as the same f64.
    format!(r#"<origin xyz="{x} {y} {z}" rpy="{r} {p} {w}"/>"#)
}

fn fixed(name: &str, parent: &str, child: &str, o: &Origin) -> String {
    format!(
        r#"  <joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>{}</joint>
"#,
        origin_xml(o)
    )
}

/// The URDF text: `base` → `torso` (identity) → each arm's mount → s0 … w2 →
/// hand (+0.11355 z) → gripper_base (+0.025 z) → gripper (the tip, +finger + 0.02 z).
pub fn baxter_urdf() -> String {
    let mut out = String::from("<?xml version=\"1.0\"?>\n<robot name=\"baxter\">\n  <link name=\"base\"/>\n  <link name=\"torso\"/>\n");
    let zero = Origin {
        xyz: [0.0; 3],
        rpy: [0.0; 3],
    };
    out += &fixed("torso_t0", "base", "torso", &zero);
    for arm in Arm::BOTH {
        let names = links(arm);
        for l in &names {
            out += &format!("  <link name=\"{l}\"/>\n");
        }
        out += &fixed(
            &format!("{}_torso_arm_mount", arm.side()),
            "torso",
            &names[0],
            &mount_origin(arm),
        );
        for i in 0..JOINT_COUNT {
            let lim = POSITION_LIMITS[i];
            out += &format!(
                r#"  <joint name="{}" type="revolute"><parent link="{}"/><child link="{}"/>{}<axis xyz="0 0 1"/><limit lower="{}" upper="{}" effort="50" velocity="{}"/></joint>
"#,
                arm.joint_names()[i],
                names[i],
                names[i + 1],
                origin_xml(&JOINT_ORIGINS[i]),
                lim.lower,
                lim.upper,
                VELOCITY_LIMITS[i]
            );
        }
        let z = |d: f64| Origin {
            xyz: [0.0, 0.0, d],
            rpy: [0.0; 3],
        };
        out += &fixed(
            &format!("{}_hand", arm.side()),
            &names[7],
            &names[8],
            &z(0.11355),
        );
        out += &fixed(
            &format!("{}_gripper_base", arm.side()),
            &names[8],
            &names[9],
            &z(0.025),
        );
        out += &fixed(
            &format!("{}_endpoint", arm.side()),
            &names[9],
            &names[10],
            &z(TOOL_LENGTH - 0.11355 - 0.025),
        );
    }
    out + "</robot>\n"
}

/// The chain of one arm, `base` → `<side>_gripper`.
pub fn baxter_chain(arm: Arm) -> kinematics::Chain {
    kinematics::Chain::from_urdf_str(&baxter_urdf(), "base", &format!("{}_gripper", arm.side()))
        .expect("the Baxter URDF reads")
}
