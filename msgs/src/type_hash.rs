//! ROS 2 type hashes (REP 2011, `RIHS01`), announced like Jazzy's RMWs do.
//!
//! A Jazzy endpoint carries `typehash=RIHS01_<64 hex>;` in the USER_DATA QoS of
//! its DDS reader or writer (`rmw_dds_common::encode_type_hash_for_user_data_qos`);
//! `ros2 topic info -v` prints it, and an endpoint without one makes every `ros2`
//! call warn `Failed to parse type hash`. The hash is the SHA-256 of the type
//! description (`type_description_interfaces/msg/TypeDescription`) as
//! `rosidl_generator_type_description` writes it for hashing: JSON with `", "` and
//! `": "` separators, keys in message order, default values left out, the type's
//! own description first, then every type it references (transitively) sorted by
//! name. Comments and constants are not part of a type description.
//!
//! The descriptions are computed here from `.msg` text: our own `hsmm_msgs` from
//! the package's files (`include_str!`, so a changed `.msg` changes the hash at
//! the next build), the standard types from their field lists below (checked
//! against Jazzy's generated `share/<pkg>/<msg|srv>/<Type>.json` by the tests,
//! when a Jazzy is installed, and against known hashes always).

use std::collections::{BTreeSet, HashMap};
use std::fmt::Write as _;
use std::sync::OnceLock;

use sha2::{Digest, Sha256};
use thiserror::Error;

/// `.msg` text of every type we create endpoints for, and of every type those
/// reference: `package/msg/Type` (or `package/srv/Service_Request` /
/// `_Response`) → fields. Standard types list their fields only (no comments,
/// constants or defaults: none of those is hashed).
const DEFINITIONS: &[(&str, &str)] = &[
    // Ours: the interface package's own files.
    (
        "hsmm_msgs/msg/HsmmModel",
        include_str!("../hsmm_msgs/msg/HsmmModel.msg"),
    ),
    (
        "hsmm_msgs/msg/RemoteStatus",
        include_str!("../hsmm_msgs/msg/RemoteStatus.msg"),
    ),
    // Baxter SDK (as in baxter_common_ros2 and tests/ros2/baxter_core_msgs).
    (
        "baxter_core_msgs/msg/JointCommand",
        "int32 mode\nfloat64[] command\nstring[] names",
    ),
    // Standard ROS 2 types (Jazzy).
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec"),
    (
        "builtin_interfaces/msg/Duration",
        "int32 sec\nuint32 nanosec",
    ),
    (
        "std_msgs/msg/Header",
        "builtin_interfaces/Time stamp\nstring frame_id",
    ),
    (
        "geometry_msgs/msg/Vector3",
        "float64 x\nfloat64 y\nfloat64 z",
    ),
    (
        "geometry_msgs/msg/Quaternion",
        "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    ),
    (
        "geometry_msgs/msg/Transform",
        "Vector3 translation\nQuaternion rotation",
    ),
    (
        "geometry_msgs/msg/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\nTransform transform",
    ),
    (
        "tf2_msgs/msg/TFMessage",
        "geometry_msgs/TransformStamped[] transforms",
    ),
    ("std_msgs/msg/Bool", "bool data"),
    ("std_msgs/msg/Int32", "int32 data"),
    ("std_msgs/msg/String", "string data"),
    (
        "std_msgs/msg/Float64MultiArray",
        "MultiArrayLayout layout\nfloat64[] data",
    ),
    (
        "std_msgs/msg/MultiArrayLayout",
        "MultiArrayDimension[] dim\nuint32 data_offset",
    ),
    (
        "std_msgs/msg/MultiArrayDimension",
        "string label\nuint32 size\nuint32 stride",
    ),
    (
        "sensor_msgs/msg/JointState",
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n\
         float64[] effort",
    ),
    (
        "trajectory_msgs/msg/JointTrajectory",
        "std_msgs/Header header\nstring[] joint_names\nJointTrajectoryPoint[] points",
    ),
    (
        "trajectory_msgs/msg/JointTrajectoryPoint",
        "float64[] positions\nfloat64[] velocities\nfloat64[] accelerations\n\
         float64[] effort\nbuiltin_interfaces/Duration time_from_start",
    ),
    // Markers (Jazzy's Marker, with the texture and mesh fields of Iron on).
    (
        "visualization_msgs/msg/MarkerArray",
        "visualization_msgs/Marker[] markers",
    ),
    (
        "visualization_msgs/msg/Marker",
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
         geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
         builtin_interfaces/Duration lifetime\nbool frame_locked\n\
         geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n\
         string texture_resource\nsensor_msgs/CompressedImage texture\n\
         UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n\
         MeshFile mesh_file\nbool mesh_use_embedded_materials",
    ),
    (
        "visualization_msgs/msg/UVCoordinate",
        "float32 u\nfloat32 v",
    ),
    (
        "visualization_msgs/msg/MeshFile",
        "string filename\nuint8[] data",
    ),
    ("geometry_msgs/msg/Point", "float64 x\nfloat64 y\nfloat64 z"),
    (
        "geometry_msgs/msg/Vector3",
        "float64 x\nfloat64 y\nfloat64 z",
    ),
    (
        "geometry_msgs/msg/Quaternion",
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    ),
    (
        "geometry_msgs/msg/Pose",
        "Point position\nQuaternion orientation",
    ),
    (
        "std_msgs/msg/ColorRGBA",
        "float32 r\nfloat32 g\nfloat32 b\nfloat32 a",
    ),
    (
        "sensor_msgs/msg/CompressedImage",
        "std_msgs/Header header\nstring format\nuint8[] data",
    ),
    ("std_srvs/srv/Trigger_Request", ""),
    (
        "std_srvs/srv/Trigger_Response",
        "bool success\nstring message",
    ),
    (
        "rcl_interfaces/msg/Log",
        "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\n\
         string function\nuint32 line",
    ),
    (
        "rcl_interfaces/msg/ParameterEvent",
        "builtin_interfaces/Time stamp\nstring node\nParameter[] new_parameters\n\
         Parameter[] changed_parameters\nParameter[] deleted_parameters",
    ),
    (
        "rcl_interfaces/msg/Parameter",
        "string name\nParameterValue value",
    ),
    (
        "rcl_interfaces/msg/ParameterValue",
        "uint8 type\nbool bool_value\nint64 integer_value\nfloat64 double_value\n\
         string string_value\nbyte[] byte_array_value\nbool[] bool_array_value\n\
         int64[] integer_array_value\nfloat64[] double_array_value\n\
         string[] string_array_value",
    ),
    (
        "rcl_interfaces/msg/ParameterDescriptor",
        "string name\nuint8 type\nstring description\nstring additional_constraints\n\
         bool read_only\nbool dynamic_typing\n\
         FloatingPointRange[<=1] floating_point_range\nIntegerRange[<=1] integer_range",
    ),
    (
        "rcl_interfaces/msg/FloatingPointRange",
        "float64 from_value\nfloat64 to_value\nfloat64 step",
    ),
    (
        "rcl_interfaces/msg/IntegerRange",
        "int64 from_value\nint64 to_value\nuint64 step",
    ),
    (
        "rcl_interfaces/msg/ListParametersResult",
        "string[] names\nstring[] prefixes",
    ),
    (
        "rcl_interfaces/msg/SetParametersResult",
        "bool successful\nstring reason",
    ),
    (
        "rcl_interfaces/srv/ListParameters_Request",
        "string[] prefixes\nuint64 depth",
    ),
    (
        "rcl_interfaces/srv/ListParameters_Response",
        "rcl_interfaces/ListParametersResult result",
    ),
    ("rcl_interfaces/srv/GetParameters_Request", "string[] names"),
    (
        "rcl_interfaces/srv/GetParameters_Response",
        "rcl_interfaces/ParameterValue[] values",
    ),
    (
        "rcl_interfaces/srv/GetParameterTypes_Request",
        "string[] names",
    ),
    (
        "rcl_interfaces/srv/GetParameterTypes_Response",
        "uint8[] types",
    ),
    (
        "rcl_interfaces/srv/SetParameters_Request",
        "rcl_interfaces/Parameter[] parameters",
    ),
    (
        "rcl_interfaces/srv/SetParameters_Response",
        "rcl_interfaces/SetParametersResult[] results",
    ),
    (
        "rcl_interfaces/srv/SetParametersAtomically_Request",
        "rcl_interfaces/Parameter[] parameters",
    ),
    (
        "rcl_interfaces/srv/SetParametersAtomically_Response",
        "rcl_interfaces/SetParametersResult result",
    ),
    (
        "rcl_interfaces/srv/DescribeParameters_Request",
        "string[] names",
    ),
    (
        "rcl_interfaces/srv/DescribeParameters_Response",
        "rcl_interfaces/ParameterDescriptor[] descriptors",
    ),
    (
        "rmw_dds_common/msg/ParticipantEntitiesInfo",
        "Gid gid\nNodeEntitiesInfo[] node_entities_info_seq",
    ),
    ("rmw_dds_common/msg/Gid", "uint8[16] data"),
    (
        "rmw_dds_common/msg/NodeEntitiesInfo",
        "string<=256 node_namespace\nstring<=256 node_name\nGid[] reader_gid_seq\n\
         Gid[] writer_gid_seq",
    ),
];

/// A type description that cannot be built.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum TypeHashError {
    /// A type not in `DEFINITIONS` (itself or one it references).
    #[error("no definition of ROS 2 type {0}")]
    Unknown(String),
    /// A line of a `.msg` text that is not a field, constant or comment.
    #[error("{type_name}: cannot parse `{line}`: {reason}")]
    Parse {
        /// The type whose definition it is.
        type_name: String,
        /// The line.
        line: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// `type_description_interfaces/msg/FieldType` of one field.
#[derive(Debug, Clone, PartialEq, Eq)]
struct FieldType {
    type_id: u8,
    capacity: u64,
    string_capacity: u64,
    nested_type_name: String,
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct Field {
    name: String,
    ty: FieldType,
}

/// `FieldType` ids of the primitive (and string) types, by `.msg` spelling.
fn primitive_id(name: &str) -> Option<u8> {
    Some(match name {
        "int8" => 2,
        // `char` is an alias of uint8 in `.msg` (rosidl maps it so).
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        // `byte` is an octet.
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

const NESTED: u8 = 1;
const BOUNDED_STRING: u8 = 21;
const BOUNDED_WSTRING: u8 = 22;
/// Added to the element's id: `T[N]`, `T[<=N]`, `T[]`.
const FIXED_ARRAY: u8 = 48;
const BOUNDED_SEQUENCE: u8 = 96;
const UNBOUNDED_SEQUENCE: u8 = 144;

fn parse_field_type(package: &str, token: &str) -> Result<FieldType, String> {
    let (base, offset, capacity) = match token.find('[') {
        None => (token, 0, 0),
        Some(open) => {
            let inner = token[open + 1..].strip_suffix(']').ok_or("unclosed `[`")?;
            let (offset, digits) = if inner.is_empty() {
                (UNBOUNDED_SEQUENCE, None)
            } else if let Some(n) = inner.strip_prefix("<=") {
                (BOUNDED_SEQUENCE, Some(n))
            } else {
                (FIXED_ARRAY, Some(inner))
            };
            let capacity = match digits {
                None => 0,
                Some(d) => d.parse::<u64>().map_err(|_| "bad array bound")?,
            };
            (&token[..open], offset, capacity)
        }
    };
    let (type_id, string_capacity, nested_type_name) =
        if let Some(n) = base.strip_prefix("string<=") {
            let n = n.parse::<u64>().map_err(|_| "bad string bound")?;
            (BOUNDED_STRING, n, String::new())
        } else if let Some(n) = base.strip_prefix("wstring<=") {
            let n = n.parse::<u64>().map_err(|_| "bad wstring bound")?;
            (BOUNDED_WSTRING, n, String::new())
        } else if let Some(id) = primitive_id(base) {
            (id, 0, String::new())
        } else {
            (NESTED, 0, nested_name(package, base)?)
        };
    Ok(FieldType {
        type_id: type_id + offset,
        capacity,
        string_capacity,
        nested_type_name,
    })
}

/// `pkg/Type`, `pkg/msg/Type` or `Type` (same package; `Header` is std_msgs')
/// as `pkg/msg/Type`.
fn nested_name(package: &str, base: &str) -> Result<String, String> {
    let valid = |s: &str| {
        !s.is_empty()
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && s.starts_with(|c: char| c.is_ascii_alphabetic())
    };
    let parts: Vec<&str> = base.split('/').collect();
    let name = match parts.as_slice() {
        ["Header"] => "std_msgs/msg/Header".to_string(),
        [t] => format!("{package}/msg/{t}"),
        [p, t] => format!("{p}/msg/{t}"),
        [p, "msg", t] => format!("{p}/msg/{t}"),
        _ => return Err(format!("bad type `{base}`")),
    };
    if name.split('/').all(valid) {
        Ok(name)
    } else {
        Err(format!("bad type `{base}`"))
    }
}

/// The fields of a `.msg` text, as rosidl reads them: `#` starts a comment, a
/// line whose rest holds `=` is a constant, a third token is a default value.
/// A message without fields gets rosidl's `uint8 structure_needs_at_least_one_member`.
fn parse_msg(type_name: &str, text: &str) -> Result<Vec<Field>, TypeHashError> {
    let package = type_name.split('/').next().unwrap_or_default();
    let mut fields = Vec::new();
    for raw in text.lines() {
        let line = raw.split('#').next().unwrap_or_default().trim();
        if line.is_empty() {
            continue;
        }
        let err = |reason: String| TypeHashError::Parse {
            type_name: type_name.to_string(),
            line: raw.to_string(),
            reason,
        };
        let (ty, rest) = line
            .split_once(char::is_whitespace)
            .ok_or_else(|| err("a type without a name".to_string()))?;
        if rest.contains('=') {
            continue; // a constant
        }
        let name = rest.split_whitespace().next().unwrap_or_default();
        if name.is_empty() {
            return Err(err("a type without a name".to_string()));
        }
        let ty = parse_field_type(package, ty).map_err(err)?;
        fields.push(Field {
            name: name.to_string(),
            ty,
        });
    }
    if fields.is_empty() {
        fields.push(Field {
            name: "structure_needs_at_least_one_member".to_string(),
            ty: FieldType {
                type_id: 3,
                capacity: 0,
                string_capacity: 0,
                nested_type_name: String::new(),
            },
        });
    }
    Ok(fields)
}

fn parsed() -> &'static Result<HashMap<&'static str, Vec<Field>>, TypeHashError> {
    static PARSED: OnceLock<Result<HashMap<&'static str, Vec<Field>>, TypeHashError>> =
        OnceLock::new();
    PARSED.get_or_init(|| {
        DEFINITIONS
            .iter()
            .map(|&(name, text)| Ok((name, parse_msg(name, text)?)))
            .collect()
    })
}

/// JSON string literal as Python's `json.dumps(ensure_ascii=True)` writes it.
fn json_str(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 || !c.is_ascii() => {
                let mut buf = [0u16; 2];
                for unit in c.encode_utf16(&mut buf) {
                    let _ = write!(out, "\\u{unit:04x}");
                }
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

fn individual_json(out: &mut String, name: &str, fields: &[Field]) {
    out.push_str("{\"type_name\": ");
    json_str(out, name);
    out.push_str(", \"fields\": [");
    for (i, f) in fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"name\": ");
        json_str(out, &f.name);
        let _ = write!(
            out,
            ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \
             \"nested_type_name\": ",
            f.ty.type_id, f.ty.capacity, f.ty.string_capacity
        );
        json_str(out, &f.ty.nested_type_name);
        out.push_str("}}");
    }
    out.push_str("]}");
}

/// The hashed form of the type description of `type_name` (`pkg/msg/Type`,
/// `pkg/srv/Service_Request`, ...): what [`type_hash`] digests.
pub fn hashed_description(type_name: &str) -> Result<String, TypeHashError> {
    let types = parsed().as_ref().map_err(Clone::clone)?;
    let lookup = |name: &str| {
        types
            .get(name)
            .ok_or_else(|| TypeHashError::Unknown(name.to_string()))
    };
    let top = lookup(type_name)?;
    let mut referenced = BTreeSet::new();
    let mut queue: Vec<&str> = top
        .iter()
        .map(|f| f.ty.nested_type_name.as_str())
        .filter(|n| !n.is_empty())
        .collect();
    while let Some(name) = queue.pop() {
        if referenced.insert(name) {
            queue.extend(
                lookup(name)?
                    .iter()
                    .map(|f| f.ty.nested_type_name.as_str())
                    .filter(|n| !n.is_empty()),
            );
        }
    }
    let mut out = String::from("{\"type_description\": ");
    individual_json(&mut out, type_name, top);
    out.push_str(", \"referenced_type_descriptions\": [");
    for (i, name) in referenced.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        individual_json(&mut out, name, lookup(name)?);
    }
    out.push_str("]}");
    Ok(out)
}

/// `RIHS01_<sha256 hex>` of `type_name` (`pkg/msg/Type`, `pkg/srv/Service_Request`).
pub fn type_hash(type_name: &str) -> Result<String, TypeHashError> {
    let digest = Sha256::digest(hashed_description(type_name)?.as_bytes());
    let mut out = String::from("RIHS01_");
    for b in digest {
        let _ = write!(out, "{b:02x}");
    }
    Ok(out)
}

/// The USER_DATA a Jazzy endpoint of `type_name` announces: `typehash=RIHS01_…;`.
pub fn user_data(type_name: &str) -> Result<Vec<u8>, TypeHashError> {
    Ok(format!("typehash={};", type_hash(type_name)?).into_bytes())
}

/// `pkg/msg/Type` → `pkg::msg::dds_::Type_`, the DDS type name of its topics.
pub fn dds_type_name(type_name: &str) -> String {
    match type_name.rsplit_once('/') {
        Some((prefix, name)) => format!("{}::dds_::{name}_", prefix.replace('/', "::")),
        None => type_name.to_string(),
    }
}

/// Every type this crate can hash, as `pkg/msg/Type` (or `pkg/srv/…`).
pub fn known_types() -> impl Iterator<Item = &'static str> {
    DEFINITIONS.iter().map(|&(name, _)| name)
}

/// Makes every reader and writer `participant` creates for one of
/// [`known_types`] announce its type hash, as Jazzy's RMWs do. Call before the
/// `ros2_client::Context` is made from it (its own endpoints too).
pub fn announce_type_hashes(
    participant: &ros2_client::dds::rustdds::DomainParticipant,
) -> Result<(), TypeHashError> {
    for name in known_types() {
        participant.set_endpoint_user_data_for_type(&dds_type_name(name), user_data(name)?);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    // Values from Jazzy's generated `share/<pkg>/<msg|srv>/<Type>.json`.
    #[test]
    fn known_hashes() {
        for (name, hash) in [
            (
                "std_msgs/msg/Header",
                "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
            ),
            (
                "sensor_msgs/msg/JointState",
                "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
            ),
            // tf (issue 21), from Jazzy's tf2_msgs/msg/TFMessage.json.
            (
                "tf2_msgs/msg/TFMessage",
                "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
            ),
            (
                "geometry_msgs/msg/TransformStamped",
                "RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206",
            ),
            (
                "geometry_msgs/msg/Quaternion",
                "RIHS01_8a765f66778c8ff7c8ab94afcc590a2ed5325a1d9a076ffff38fbce36f458684",
            ),
            (
                "trajectory_msgs/msg/JointTrajectory",
                "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e",
            ),
            // ros2_control's forward command controllers; a nested type of the
            // same package.
            (
                "std_msgs/msg/Float64MultiArray",
                "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
            ),
            (
                "std_msgs/msg/MultiArrayLayout",
                "RIHS01_4c66e6f78e740ac103a94cf63259f968e48c617e7699e829b63c21a5cb50dac6",
            ),
            // Jazzy's Marker (texture and mesh fields), nested types of two
            // packages, float32 fields, a default value (Quaternion's w 1).
            (
                "visualization_msgs/msg/Marker",
                "RIHS01_45b13ccf791f225962bf74e746f9644518855d783a6f42ba0cc14fde2b4f3ce0",
            ),
            (
                "visualization_msgs/msg/MarkerArray",
                "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
            ),
            // An empty request: rosidl's placeholder member.
            (
                "std_srvs/srv/Trigger_Request",
                "RIHS01_d010825374ce8918e72bfd826c82603e60f45419e932ea976f807b74a863a199",
            ),
            // Bounded strings and a fixed array.
            (
                "rmw_dds_common/msg/ParticipantEntitiesInfo",
                "RIHS01_91a0593bacdcc50ea9bdcf849a938b128412cc1ea821245c663bcd26f83c295e",
            ),
            // Bounded sequences, a default value (not hashed).
            (
                "rcl_interfaces/srv/DescribeParameters_Response",
                "RIHS01_ad6747319613c6131589e062e095b469a46cc764f7d0f12a001a49e6cd893995",
            ),
        ] {
            assert_eq!(type_hash(name).unwrap(), hash, "{name}");
        }
    }

    // Our own model message with the sparse transitions (issue 9), as rosidl
    // generated it in the real-ROS 2 tier's `colcon build`
    // (`target/ros2_ws/install/hsmm_msgs/share/hsmm_msgs/msg/HsmmModel.json`,
    // 2026-12-15). Changing the fields of `HsmmModel.msg` changes it: then check
    // the new value against colcon's (`tests/ros2/tier.sh -k hash`) and pin it
    // here. (With the dense `float64[] transitions` it was RIHS01_9153c2cd….)
    #[test]
    fn hsmm_model_hash_is_rosidls() {
        assert_eq!(
            type_hash("hsmm_msgs/msg/HsmmModel").unwrap(),
            "RIHS01_6e59a3fba53d68ce09b32961f949468bd14db0c13cca8d88443ffce4ca2ea8a9"
        );
    }

    #[test]
    fn hashed_form_is_rosidl_json() {
        assert_eq!(
            hashed_description("builtin_interfaces/msg/Time").unwrap(),
            "{\"type_description\": {\"type_name\": \"builtin_interfaces/msg/Time\", \"fields\": \
             [{\"name\": \"sec\", \"type\": {\"type_id\": 6, \"capacity\": 0, \
             \"string_capacity\": 0, \"nested_type_name\": \"\"}}, {\"name\": \"nanosec\", \
             \"type\": {\"type_id\": 7, \"capacity\": 0, \"string_capacity\": 0, \
             \"nested_type_name\": \"\"}}]}, \"referenced_type_descriptions\": []}"
        );
        assert_eq!(
            user_data("std_msgs/msg/Header").unwrap(),
            b"typehash=RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01;"
        );
    }

    // Our own types come from the .msg files: comments and constants are not
    // hashed, and every field is (a change to a field changes the hash).
    #[test]
    fn own_types_from_msg_files() {
        let status = hashed_description("hsmm_msgs/msg/RemoteStatus").unwrap();
        assert!(!status.contains("MODE_WAITING"), "{status}");
        assert!(status.contains("\"name\": \"goal_explicit\", \"type\": {\"type_id\": 15"));
        assert!(status.contains("\"type_name\": \"builtin_interfaces/msg/Time\""));
        let model = hashed_description("hsmm_msgs/msg/HsmmModel").unwrap();
        assert!(model.contains(
            "\"name\": \"dimension_names\", \"type\": {\"type_id\": 161, \"capacity\": 0"
        ));
        let with_comment = parse_msg("p/msg/T", "# c\nfloat64[] a  # x\nuint8 K=3\n").unwrap();
        let plain = parse_msg("p/msg/T", "float64[] a").unwrap();
        assert_eq!(with_comment, plain);
        assert_ne!(parse_msg("p/msg/T", "float32[] a").unwrap(), plain);
    }

    #[test]
    fn field_types() {
        let t = |s| parse_field_type("pkg", s).unwrap();
        assert_eq!(t("uint8[16]").type_id, 3 + 48);
        assert_eq!(t("uint8[16]").capacity, 16);
        assert_eq!(t("string<=256").type_id, 21);
        assert_eq!(t("string<=256").string_capacity, 256);
        assert_eq!(t("string<=5[<=3]").type_id, 21 + 96);
        assert_eq!(t("Point[]").type_id, 1 + 144);
        assert_eq!(t("Point[]").nested_type_name, "pkg/msg/Point");
        assert_eq!(t("Header").nested_type_name, "std_msgs/msg/Header");
        assert_eq!(
            t("geometry_msgs/Pose").nested_type_name,
            "geometry_msgs/msg/Pose"
        );
        assert!(parse_field_type("pkg", "uint8[x]").is_err());
        assert!(parse_msg("p/msg/T", "float64").is_err());
    }

    // Every wire type of this crate has a hash (the nodes' endpoints use them).
    #[test]
    fn every_message_type_of_this_crate_is_hashed() {
        use crate::*;
        for name in [
            Time::ros_name(),
            Duration::ros_name(),
            Header::ros_name(),
            Bool::ros_name(),
            Int32::ros_name(),
            StdString::ros_name(),
            Float64MultiArray::ros_name(),
            MultiArrayLayout::ros_name(),
            MultiArrayDimension::ros_name(),
            JointState::ros_name(),
            JointTrajectory::ros_name(),
            JointTrajectoryPoint::ros_name(),
            JointCommand::ros_name(),
            HsmmModel::ros_name(),
            RemoteStatus::ros_name(),
            Point::ros_name(),
            Quaternion::ros_name(),
            Pose::ros_name(),
            Vector3::ros_name(),
            ColorRGBA::ros_name(),
            CompressedImage::ros_name(),
            Marker::ros_name(),
            MarkerArray::ros_name(),
            MeshFile::ros_name(),
            UVCoordinate::ros_name(),
            TFMessage::ros_name(),
            TransformStamped::ros_name(),
            Transform::ros_name(),
        ] {
            assert!(type_hash(&name).is_ok(), "{name}");
        }
        assert!(type_hash("std_msgs/msg/Float32").is_err());
    }

    #[test]
    fn dds_names() {
        assert_eq!(
            dds_type_name("hsmm_msgs/msg/HsmmModel"),
            "hsmm_msgs::msg::dds_::HsmmModel_"
        );
        assert_eq!(
            dds_type_name("std_srvs/srv/Trigger_Request"),
            "std_srvs::srv::dds_::Trigger_Request_"
        );
    }

    /// Where a Jazzy install keeps `<pkg>/<msg|srv>/<Type>.json`.
    fn jazzy_json(type_name: &str) -> Option<std::path::PathBuf> {
        let (pkg, rest) = type_name.split_once('/')?;
        let (kind, ty) = rest.split_once('/')?;
        let file = ty
            .strip_suffix("_Request")
            .or_else(|| ty.strip_suffix("_Response"))
            .unwrap_or(ty);
        let prefixes = std::env::var("AMENT_PREFIX_PATH").unwrap_or_default();
        let mut roots: Vec<std::path::PathBuf> = prefixes
            .split(':')
            .filter(|p| !p.is_empty())
            .map(Into::into)
            .collect();
        roots.push("/opt/ros/jazzy".into());
        roots.push(format!("/opt/ros/jazzy/{pkg}").into());
        roots
            .into_iter()
            .map(|r| r.join(format!("share/{pkg}/{kind}/{file}.json")))
            .find(|p| p.is_file())
    }

    // Every standard type against the hashes Jazzy generated for it (all the
    // `type_hashes` of its file). Skipped, with a note, where no Jazzy is
    // installed; the real-ROS 2 tier checks the hashes on the wire.
    #[test]
    fn standard_types_match_jazzy_json() {
        let mut checked = 0;
        for name in known_types().filter(|n| !n.starts_with("hsmm_msgs/")) {
            let Some(path) = jazzy_json(name) else {
                if name.starts_with("baxter_core_msgs/") {
                    continue;
                }
                eprintln!("no Jazzy JSON for {name}: not checked");
                continue;
            };
            let json: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            let entry = json["type_hashes"]
                .as_array()
                .unwrap()
                .iter()
                .find(|h| h["type_name"] == name)
                .unwrap_or_else(|| panic!("{name} not in {}", path.display()));
            assert_eq!(
                type_hash(name).unwrap(),
                entry["hash_string"].as_str().unwrap(),
                "{name} ({})",
                path.display()
            );
            checked += 1;
        }
        eprintln!("{checked} standard types checked against Jazzy's JSON");
    }
}
