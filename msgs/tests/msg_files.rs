//! The Rust types of `hsmm_msgs` follow the `.msg` files: the same fields in the
//! same order (CDR has no field names, so order is the format), and the same
//! constants.

use msgs::{HsmmModel, RemoteStatus};
use serde::Serialize;

/// A field `(type, name)` of a `.msg` file.
type Field = (String, String);
/// A constant `(type, name, value)` of a `.msg` file.
type Constant = (String, String, String);

/// A `.msg` file's fields and constants.
fn parse_msg(file: &str) -> (Vec<Field>, Vec<Constant>) {
    let path = format!("{}/hsmm_msgs/msg/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let (mut fields, mut constants) = (vec![], vec![]);
    for line in text.lines() {
        let line = line.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line.split_once(char::is_whitespace).expect("type and name");
        let rest = rest.trim();
        match rest.split_once('=') {
            Some((name, value)) => {
                constants.push((ty.into(), name.trim().into(), value.trim().into()))
            }
            None => fields.push((ty.into(), rest.into())),
        }
    }
    (fields, constants)
}

/// Top-level keys of a struct serialised to JSON, in serialisation order.
fn field_order<T: Serialize>(value: &T) -> Vec<String> {
    let json = serde_json::to_string(value).unwrap();
    let (mut keys, mut depth, mut in_string, mut escaped) = (vec![], 0, false, false);
    let mut current = String::new();
    let mut chars = json.chars().peekable();
    while let Some(c) = chars.next() {
        if in_string {
            match c {
                _ if escaped => escaped = false,
                '\\' => escaped = true,
                '"' => {
                    in_string = false;
                    if depth == 1 && chars.peek() == Some(&':') {
                        keys.push(std::mem::take(&mut current));
                    }
                    current.clear();
                    continue;
                }
                _ => {}
            }
            current.push(c);
            continue;
        }
        match c {
            '"' => in_string = true,
            '{' | '[' => depth += 1,
            '}' | ']' => depth -= 1,
            _ => {}
        }
    }
    keys
}

fn names(fields: &[Field]) -> Vec<String> {
    fields.iter().map(|(_, n)| n.clone()).collect()
}

#[test]
fn hsmm_model_follows_its_msg_file() {
    let (fields, constants) = parse_msg("HsmmModel.msg");
    assert_eq!(field_order(&HsmmModel::default()), names(&fields));
    assert!(constants.is_empty());
    assert_eq!(fields[0].0, "builtin_interfaces/Time");
}

#[test]
fn remote_status_follows_its_msg_file() {
    let (fields, constants) = parse_msg("RemoteStatus.msg");
    assert_eq!(field_order(&RemoteStatus::default()), names(&fields));
    let ours = [
        ("MODE_WAITING", RemoteStatus::MODE_WAITING),
        ("MODE_TELEOP", RemoteStatus::MODE_TELEOP),
        ("MODE_AUTONOMOUS", RemoteStatus::MODE_AUTONOMOUS),
        ("MODE_HOLD", RemoteStatus::MODE_HOLD),
    ];
    assert_eq!(constants.len(), ours.len());
    for ((ty, name, value), (our_name, our_value)) in constants.iter().zip(ours) {
        assert_eq!((ty.as_str(), name.as_str()), ("uint8", our_name));
        assert_eq!(value.parse::<u8>().unwrap(), our_value);
    }
}
