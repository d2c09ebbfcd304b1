//! CDR bytes of the message types: type names, hand-computed layouts, decoding
//! errors, round trips, and the measured size of a model message.
//! (Byte-for-byte agreement with Cyclone DDS is `tests/test_wire_conformance.py`.)

mod common;

use msgs::wire::CDR_LE_HEADER;
use msgs::{
    from_cdr, to_cdr, Bool, Duration, Float64MultiArray, Header, HsmmModel, Int32, JointCommand,
    JointState, JointTrajectory, JointTrajectoryPoint, RemoteStatus, RosMessage, Time, WireError,
};
use proptest::prelude::*;

#[test]
fn dds_type_names() {
    assert_eq!(
        JointState::dds_type_name(),
        "sensor_msgs::msg::dds_::JointState_"
    );
    assert_eq!(JointState::ros_name(), "sensor_msgs/msg/JointState");
    let all = [
        (
            Time::dds_type_name(),
            "builtin_interfaces::msg::dds_::Time_",
        ),
        (
            Duration::dds_type_name(),
            "builtin_interfaces::msg::dds_::Duration_",
        ),
        (Header::dds_type_name(), "std_msgs::msg::dds_::Header_"),
        (Bool::dds_type_name(), "std_msgs::msg::dds_::Bool_"),
        (Int32::dds_type_name(), "std_msgs::msg::dds_::Int32_"),
        (
            Float64MultiArray::dds_type_name(),
            "std_msgs::msg::dds_::Float64MultiArray_",
        ),
        (
            JointTrajectory::dds_type_name(),
            "trajectory_msgs::msg::dds_::JointTrajectory_",
        ),
        (
            JointTrajectoryPoint::dds_type_name(),
            "trajectory_msgs::msg::dds_::JointTrajectoryPoint_",
        ),
        (
            JointCommand::dds_type_name(),
            "baxter_core_msgs::msg::dds_::JointCommand_",
        ),
        (
            HsmmModel::dds_type_name(),
            "hsmm_msgs::msg::dds_::HsmmModel_",
        ),
        (
            RemoteStatus::dds_type_name(),
            "hsmm_msgs::msg::dds_::RemoteStatus_",
        ),
    ];
    for (got, want) in all {
        assert_eq!(got, want);
    }
}

/// Hex of the CDR body (after the header).
fn body_hex<M: serde::Serialize>(m: &M) -> String {
    let bytes = to_cdr(m).unwrap();
    assert_eq!(bytes[..4], CDR_LE_HEADER);
    bytes[4..].iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn layouts_by_hand() {
    // Header: int32 sec, uint32 nanosec, string (u32 length incl. NUL, bytes, NUL).
    let h = Header {
        stamp: Time { sec: 1, nanosec: 2 },
        frame_id: "ab".into(),
    };
    assert_eq!(
        body_hex(&h),
        "01000000".to_owned() + "02000000" + "03000000" + "616200"
    );
    assert_eq!(body_hex(&Bool { data: true }), "01");
    assert_eq!(body_hex(&Int32 { data: -2 }), "feffffff");
    // JointState: after the header with frame_id "" (8 + 4 + 1 = 13 bytes) the name
    // sequence count is aligned to 4 (offset 16); the position count is at 28, and
    // its double is aligned to 8 relative to the start of the body (offset 32).
    let js = JointState {
        header: Header::default(),
        name: vec!["a".into()],
        position: vec![1.0],
        ..Default::default()
    };
    let expected = [
        "00000000",
        "00000000",
        "01000000",
        "00",
        "000000", // stamp, "" + pad
        "01000000",
        "02000000",
        "6100",
        "0000", // name: ["a"] + pad to 4
        "01000000",
        "000000000000f03f", // position: [1.0], already aligned at 32
        "00000000",
        "00000000", // velocity, effort: []
    ]
    .concat();
    assert_eq!(body_hex(&js), expected);
    // Float64MultiArray (a forward command controller's command): the layout's
    // empty dim sequence and data_offset, the data count at 8, its doubles
    // aligned to 8 (offset 16).
    let f = Float64MultiArray {
        data: vec![1.0, -2.0],
        ..Default::default()
    };
    assert_eq!(
        body_hex(&f),
        [
            "00000000",
            "00000000",
            "02000000",
            "00000000",
            "000000000000f03f",
            "00000000000000c0",
        ]
        .concat()
    );
    // RemoteStatus: uint8 mode right after the stamp, then the string count at 12.
    let rs = RemoteStatus {
        mode: RemoteStatus::MODE_HOLD,
        ..Default::default()
    };
    assert!(body_hex(&rs)
        .starts_with(&["00000000", "00000000", "03", "000000", "01000000", "00"].concat()));
}

#[test]
fn decoding_errors() {
    assert!(matches!(
        from_cdr::<Bool>(&[0, 1, 0]),
        Err(WireError::TooShort(3))
    ));
    // XCDR2 little-endian (00 07): RustDDS cannot read it.
    assert!(matches!(
        from_cdr::<Bool>(&[0, 7, 0, 0, 1]),
        Err(WireError::UnsupportedEncapsulation([0, 7]))
    ));
    // Trailing bytes beyond the declared padding.
    assert!(matches!(
        from_cdr::<Bool>(&[0, 1, 0, 0, 1, 0, 0]),
        Err(WireError::TrailingBytes(2))
    ));
    // ... but declared padding (options 00 03) is fine.
    assert_eq!(
        from_cdr::<Bool>(&[0, 1, 0, 3, 1, 0, 0, 0]).unwrap(),
        Bool { data: true }
    );
    // A truncated message.
    let mut bytes = to_cdr(&Header {
        frame_id: "frame".into(),
        ..Default::default()
    })
    .unwrap();
    bytes.truncate(bytes.len() - 2);
    assert!(matches!(from_cdr::<Header>(&bytes), Err(WireError::Cdr(_))));
    // Big-endian CDR (00 00) is read too.
    assert_eq!(
        from_cdr::<Int32>(&[0, 0, 0, 0, 0, 0, 1, 0]).unwrap(),
        Int32 { data: 256 }
    );
}

#[test]
fn wire_size_of_the_hot_stab_model() {
    // K = 14 (the paper's hot-stab model), D = 7 (Baxter's left arm), a UUID model id;
    // a chain: 13 non-zero transitions (6 416 bytes when they were sent dense).
    let model = common::chain_model(14, &common::LEFT);
    assert_eq!(model.model_id.len(), 36);
    let msg = HsmmModel::from(&model);
    let bytes = to_cdr(&msg).unwrap();
    println!("HsmmModel K=14 D=7: {} bytes", bytes.len());
    assert_eq!(bytes.len(), 5_064);
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(5e-324),
        Just(-0.0),
    ]
}

proptest! {
    #[test]
    fn joint_state_round_trips(
        names in prop::collection::vec(".{0,20}", 0..10),
        position in prop::collection::vec(finite(), 0..10),
        velocity in prop::collection::vec(finite(), 0..10),
        sec: i32, nanosec: u32, frame in ".{0,40}",
    ) {
        let js = JointState {
            header: Header { stamp: Time { sec, nanosec }, frame_id: frame },
            name: names,
            position,
            velocity,
            effort: vec![],
        };
        let bytes = to_cdr(&js).unwrap();
        let back: JointState = from_cdr(&bytes).unwrap();
        // Compare bytes too: -0.0 == 0.0 would hide a lost sign.
        prop_assert_eq!(to_cdr(&back).unwrap(), bytes);
        prop_assert_eq!(back, js);
    }

    #[test]
    fn trajectory_round_trips(points in prop::collection::vec(
        (prop::collection::vec(finite(), 0..8), any::<i32>(), 0u32..1_000_000_000), 0..20)
    ) {
        let t = JointTrajectory {
            header: Header::default(),
            joint_names: vec!["left_s0".into(); 3],
            points: points.into_iter().map(|(p, sec, nanosec)| JointTrajectoryPoint {
                positions: p.clone(),
                velocities: p,
                time_from_start: Duration { sec, nanosec },
                ..Default::default()
            }).collect(),
        };
        prop_assert_eq!(from_cdr::<JointTrajectory>(&to_cdr(&t).unwrap()).unwrap(), t);
    }
}
