//! The parameters of a running node as ROS 2 tools see them (`ros2 param
//! list/get/set/describe/dump`): a pure table answering the `rcl_interfaces`
//! parameter services, with the node's own validation of every change.
//!
//! Every parameter of the node is declared at start-up with its value in effect
//! (defaults included), plus `use_sim_time` as every `rcl` node has it. Each is
//! either **dynamic** — a `set` is validated by the node and applied at once — or
//! **read-only** (needs a restart); the node says which. A `set` is refused, with
//! `successful: false` and a reason, and nothing changes, when the parameter is
//! unknown or read-only, when the value's type differs from the declared one (as
//! `rcl` does without dynamic typing), or when the node's validation refuses the
//! resulting parameters. `set_parameters` judges each parameter on its own, in
//! order; `set_parameters_atomically` applies all or none.
//!
//! Names are the dotted names of the parameter files (`segmentation.enabled`).

use std::collections::BTreeMap;

use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::ListParametersResult;
use serde_yaml_ng::{Number, Value};

use crate::params::Parameters;

/// `use_sim_time`, declared on every node as `rcl` does. The nodes run on the
/// system clock; `false` is the only value they take.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// The node's check of a candidate set of parameters (all of them, with the
/// change): `Err(reason)` refuses the change.
pub type Validator<'a> = dyn FnMut(&Parameters) -> Result<(), String> + 'a;

/// One declared parameter.
#[derive(Debug, Clone, PartialEq)]
struct Entry {
    value: Value,
    read_only: bool,
    description: String,
}

/// The declared parameters of one node.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamTable {
    entries: BTreeMap<String, Entry>,
}

/// A change that was applied: the parameter and its new value.
pub type Change = (String, Value);

impl ParamTable {
    /// Declares `values` (dotted name → value), dynamic when named in `dynamic`,
    /// read-only otherwise, with `describe(name)` as the description; and
    /// `use_sim_time` (read-only, false).
    pub fn declare(
        values: &BTreeMap<String, Value>,
        dynamic: &[&str],
        describe: impl Fn(&str) -> String,
    ) -> Self {
        let mut entries: BTreeMap<String, Entry> = values
            .iter()
            .map(|(name, value)| {
                let entry = Entry {
                    value: value.clone(),
                    read_only: !dynamic.contains(&name.as_str()),
                    description: describe(name),
                };
                (name.clone(), entry)
            })
            .collect();
        entries
            .entry(USE_SIM_TIME.to_string())
            .or_insert_with(|| Entry {
                value: Value::Bool(false),
                read_only: true,
                description: "the nodes run on the system clock; only false is accepted".into(),
            });
        Self { entries }
    }

    /// The declared values, `use_sim_time` left out: what the node's settings
    /// are parsed from.
    pub fn parameters(&self) -> Parameters {
        let mut p = Parameters::default();
        for (name, e) in &self.entries {
            if name != USE_SIM_TIME {
                p.set(name, e.value.clone());
            }
        }
        p
    }

    /// Whether `name` is declared and dynamic.
    pub fn is_dynamic(&self, name: &str) -> bool {
        self.entries.get(name).is_some_and(|e| !e.read_only)
    }

    /// `ListParameters`, with `rcl`'s meaning: without prefixes, the names with
    /// fewer than `depth` dots (0: all); with prefixes, the names equal to one or
    /// under `prefix.` within `depth` more levels. `prefixes` of the answer: the
    /// distinct namespaces of the names listed.
    pub fn list(&self, prefixes: &[String], depth: u64) -> ListParametersResult {
        let shallow = |rest: &str| depth == 0 || (rest.matches('.').count() as u64) < depth;
        let mut names = Vec::new();
        let mut spaces: Vec<String> = Vec::new();
        for name in self.entries.keys() {
            let listed = if prefixes.is_empty() {
                shallow(name)
            } else {
                prefixes.iter().any(|p| {
                    name == p
                        || name
                            .strip_prefix(p.as_str())
                            .and_then(|r| r.strip_prefix('.'))
                            .is_some_and(shallow)
                })
            };
            if listed {
                names.push(name.clone());
                if let Some((space, _)) = name.rsplit_once('.') {
                    if !spaces.iter().any(|s| s == space) {
                        spaces.push(space.to_string());
                    }
                }
            }
        }
        ListParametersResult {
            names,
            prefixes: spaces,
        }
    }

    /// `GetParameters`: one value per name, `NOT_SET` for an unknown one.
    pub fn get(&self, names: &[String]) -> Vec<raw::ParameterValue> {
        names
            .iter()
            .map(|n| match self.entries.get(n) {
                Some(e) => to_wire(&e.value),
                None => to_wire(&Value::Null),
            })
            .collect()
    }

    /// `GetParameterTypes`.
    pub fn types(&self, names: &[String]) -> Vec<u8> {
        self.get(names).iter().map(|v| v.ptype).collect()
    }

    /// `DescribeParameters`: unknown names are described as not set.
    pub fn describe(&self, names: &[String]) -> Vec<raw::ParameterDescriptor> {
        names
            .iter()
            .map(|n| {
                let e = self.entries.get(n);
                raw::ParameterDescriptor {
                    name: n.clone(),
                    r#type: e.map_or(raw::ParameterType::NOT_SET, |e| to_wire(&e.value).ptype),
                    description: e.map(|e| e.description.clone()).unwrap_or_default(),
                    additional_constraints: match e {
                        Some(e) if e.read_only => "read-only: set it in the parameter file or \
                                                   with -p and restart the node"
                            .into(),
                        Some(_) => "dynamic: a valid value is applied at once".into(),
                        None => String::new(),
                    },
                    read_only: e.is_some_and(|e| e.read_only),
                    dynamic_typing: false,
                    floating_point_range: vec![],
                    integer_range: vec![],
                }
            })
            .collect()
    }

    /// `SetParameters`: each parameter judged on its own, in order (a later one
    /// sees the earlier ones applied). The changes applied are appended to
    /// `applied`.
    pub fn set_each(
        &mut self,
        params: &[raw::Parameter],
        validate: &mut Validator<'_>,
        applied: &mut Vec<Change>,
    ) -> Vec<raw::SetParametersResult> {
        params
            .iter()
            .map(|p| match self.try_set(std::slice::from_ref(p), validate) {
                Ok(mut changes) => {
                    applied.append(&mut changes);
                    ok()
                }
                Err(reason) => refused(reason),
            })
            .collect()
    }

    /// `SetParametersAtomically`: all or nothing.
    pub fn set_atomically(
        &mut self,
        params: &[raw::Parameter],
        validate: &mut Validator<'_>,
        applied: &mut Vec<Change>,
    ) -> raw::SetParametersResult {
        match self.try_set(params, validate) {
            Ok(mut changes) => {
                applied.append(&mut changes);
                ok()
            }
            Err(reason) => refused(reason),
        }
    }

    /// Checks every parameter, then the node's validation of the result; only then
    /// writes the table.
    fn try_set(
        &mut self,
        params: &[raw::Parameter],
        validate: &mut Validator<'_>,
    ) -> Result<Vec<Change>, String> {
        let mut changes = Vec::new();
        for p in params {
            let entry = self
                .entries
                .get(&p.name)
                .ok_or_else(|| format!("parameter {} is not declared by this node", p.name))?;
            let value = from_wire(&p.value).map_err(|e| format!("parameter {}: {e}", p.name))?;
            if value.is_null() {
                return Err(format!("parameter {} cannot be undeclared", p.name));
            }
            let (have, want) = (type_name(&entry.value), type_name(&value));
            if have != want && !entry.value.is_null() && !is_empty_sequence(&entry.value) {
                return Err(format!(
                    "parameter {} is {have}, not {want} (e.g. write 1.0 for a double)",
                    p.name
                ));
            }
            if entry.value == value {
                continue; // setting the value in effect is no change
            }
            if entry.read_only {
                return Err(format!(
                    "parameter {} is read-only: set it in the parameter file or with -p and \
                     restart the node",
                    p.name
                ));
            }
            changes.push((p.name.clone(), value));
        }
        if p_is_sim_time_true(&changes) {
            return Err("use_sim_time: the nodes run on the system clock".into());
        }
        let mut candidate = self.parameters();
        for (name, value) in &changes {
            candidate.set(name, value.clone());
        }
        validate(&candidate)?;
        for (name, value) in &changes {
            if let Some(e) = self.entries.get_mut(name) {
                e.value = value.clone();
            }
        }
        Ok(changes)
    }
}

fn p_is_sim_time_true(changes: &[Change]) -> bool {
    changes
        .iter()
        .any(|(n, v)| n == USE_SIM_TIME && v != &Value::Bool(false))
}

fn ok() -> raw::SetParametersResult {
    raw::SetParametersResult {
        successful: true,
        reason: String::new(),
    }
}

fn refused(reason: String) -> raw::SetParametersResult {
    raw::SetParametersResult {
        successful: false,
        reason,
    }
}

fn is_empty_sequence(v: &Value) -> bool {
    matches!(v, Value::Sequence(s) if s.is_empty())
}

/// The ROS 2 type name of a YAML value, as the wire would carry it.
fn type_name(v: &Value) -> &'static str {
    match to_wire(v).ptype {
        raw::ParameterType::BOOL => "a bool",
        raw::ParameterType::INTEGER => "an integer",
        raw::ParameterType::DOUBLE => "a double",
        raw::ParameterType::STRING => "a string",
        raw::ParameterType::BOOL_ARRAY => "a bool array",
        raw::ParameterType::INTEGER_ARRAY => "an integer array",
        raw::ParameterType::DOUBLE_ARRAY => "a double array",
        raw::ParameterType::STRING_ARRAY => "a string array",
        raw::ParameterType::BYTE_ARRAY => "a byte array",
        _ => "not set",
    }
}

fn blank(ptype: u8) -> raw::ParameterValue {
    raw::ParameterValue {
        ptype,
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: vec![],
        bool_array: vec![],
        int_array: vec![],
        double_array: vec![],
        string_array: vec![],
    }
}

/// A YAML value as `rcl_interfaces/ParameterValue`: integers stay integers, a
/// sequence of numbers with any non-integer is a double array, an empty sequence
/// a double array (the only empty defaults are numeric), anything else a string.
pub fn to_wire(v: &Value) -> raw::ParameterValue {
    use raw::ParameterType as T;
    match v {
        Value::Null => blank(T::NOT_SET),
        Value::Bool(b) => raw::ParameterValue {
            boolean_value: *b,
            ..blank(T::BOOL)
        },
        Value::Number(n) => match n.as_i64() {
            Some(i) => raw::ParameterValue {
                int_value: i,
                ..blank(T::INTEGER)
            },
            None => raw::ParameterValue {
                double_value: n.as_f64().unwrap_or(f64::NAN),
                ..blank(T::DOUBLE)
            },
        },
        Value::String(s) => raw::ParameterValue {
            string_value: s.clone(),
            ..blank(T::STRING)
        },
        Value::Sequence(items) => {
            if items.iter().all(Value::is_bool) && !items.is_empty() {
                raw::ParameterValue {
                    bool_array: items.iter().filter_map(Value::as_bool).collect(),
                    ..blank(T::BOOL_ARRAY)
                }
            } else if items.iter().all(Value::is_i64) && !items.is_empty() {
                raw::ParameterValue {
                    int_array: items.iter().filter_map(Value::as_i64).collect(),
                    ..blank(T::INTEGER_ARRAY)
                }
            } else if items.iter().all(Value::is_number) {
                raw::ParameterValue {
                    double_array: items.iter().filter_map(Value::as_f64).collect(),
                    ..blank(T::DOUBLE_ARRAY)
                }
            } else {
                raw::ParameterValue {
                    string_array: items.iter().map(scalar_text).collect(),
                    ..blank(T::STRING_ARRAY)
                }
            }
        }
        other => raw::ParameterValue {
            string_value: scalar_text(other),
            ..blank(T::STRING)
        },
    }
}

fn scalar_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => serde_yaml_ng::to_string(other)
            .unwrap_or_default()
            .trim()
            .to_string(),
    }
}

/// `rcl_interfaces/ParameterValue` as a YAML value; a type byte ROS 2 does not
/// define is an error.
pub fn from_wire(v: &raw::ParameterValue) -> Result<Value, String> {
    use raw::ParameterType as T;
    let num = |x: f64| Value::Number(Number::from(x));
    Ok(match v.ptype {
        T::NOT_SET => Value::Null,
        T::BOOL => Value::Bool(v.boolean_value),
        T::INTEGER => Value::Number(v.int_value.into()),
        T::DOUBLE => num(v.double_value),
        T::STRING => Value::String(v.string_value.clone()),
        T::BYTE_ARRAY => Value::Sequence(
            v.byte_array
                .iter()
                .map(|b| Value::Number((*b).into()))
                .collect(),
        ),
        T::BOOL_ARRAY => Value::Sequence(v.bool_array.iter().copied().map(Value::Bool).collect()),
        T::INTEGER_ARRAY => Value::Sequence(
            v.int_array
                .iter()
                .map(|i| Value::Number((*i).into()))
                .collect(),
        ),
        T::DOUBLE_ARRAY => Value::Sequence(v.double_array.iter().copied().map(num).collect()),
        T::STRING_ARRAY => {
            Value::Sequence(v.string_array.iter().cloned().map(Value::String).collect())
        }
        other => return Err(format!("unknown parameter type {other}")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> ParamTable {
        let mut values = BTreeMap::new();
        values.insert("lambda".to_string(), Value::from(0.04));
        values.insert("gamma".to_string(), Value::from(1e-4));
        values.insert(
            "joints".to_string(),
            serde_yaml_ng::from_str("[a, b]").unwrap(),
        );
        values.insert("segmentation.enabled".to_string(), Value::Bool(true));
        values.insert("segmentation.stop_speed".to_string(), Value::from(0.03));
        values.insert("topics.model".to_string(), Value::from("/hsmm/model"));
        values.insert("seed".to_string(), Value::from(-1));
        ParamTable::declare(
            &values,
            &["lambda", "gamma", "segmentation.stop_speed"],
            |n| format!("about {n}"),
        )
    }

    fn param(name: &str, yaml: &str) -> raw::Parameter {
        raw::Parameter {
            name: name.into(),
            value: to_wire(&serde_yaml_ng::from_str(yaml).unwrap()),
        }
    }

    /// lambda must stay below 1; gamma positive.
    fn validator(p: &Parameters) -> Result<(), String> {
        let lambda = p.get("lambda").and_then(Value::as_f64).unwrap();
        let gamma = p.get("gamma").and_then(Value::as_f64).unwrap();
        if lambda >= 1.0 {
            return Err(format!("lambda {lambda} must be below 1"));
        }
        if gamma <= 0.0 {
            return Err("gamma must be positive".into());
        }
        Ok(())
    }

    #[test]
    fn values_round_trip_through_the_wire_types() {
        for yaml in [
            "true",
            "3",
            "-1",
            "0.5",
            "1.0e-300",
            "text",
            "[1, 2]",
            "[1.5, 2]",
            "[a, b]",
            "[true, false]",
            "[]",
        ] {
            let v: Value = serde_yaml_ng::from_str(yaml).unwrap();
            let back = from_wire(&to_wire(&v)).unwrap();
            let again = to_wire(&back);
            assert_eq!(again.ptype, to_wire(&v).ptype, "{yaml}");
            if yaml != "[1.5, 2]" {
                assert_eq!(back, v, "{yaml}");
            }
        }
        assert_eq!(to_wire(&Value::from(0.5)).ptype, raw::ParameterType::DOUBLE);
        assert_eq!(to_wire(&Value::from(3)).ptype, raw::ParameterType::INTEGER);
        let bad = raw::ParameterValue {
            ptype: 77,
            ..blank(0)
        };
        assert!(from_wire(&bad).unwrap_err().contains("77"));
    }

    #[test]
    fn lists_like_rcl() {
        let t = table();
        let all = t.list(&[], 0);
        assert!(all.names.contains(&"segmentation.enabled".to_string()));
        assert!(all.names.contains(&USE_SIM_TIME.to_string()));
        assert_eq!(all.prefixes, ["segmentation", "topics"]);
        let top = t.list(&[], 1);
        assert!(top.names.contains(&"lambda".to_string()));
        assert!(!top.names.iter().any(|n| n.contains('.')));
        let seg = t.list(&["segmentation".into()], 0);
        assert_eq!(
            seg.names,
            ["segmentation.enabled", "segmentation.stop_speed"]
        );
        assert_eq!(t.types(&["lambda".into(), "nope".into()]), [3, 0]);
        let d = t.describe(&["lambda".into(), "topics.model".into()]);
        assert!(!d[0].read_only && d[1].read_only);
        assert_eq!(d[0].description, "about lambda");
    }

    #[test]
    fn dynamic_values_are_validated_then_applied() {
        let mut t = table();
        let mut applied = vec![];
        let r = t.set_each(&[param("lambda", "0.08")], &mut validator, &mut applied);
        assert!(r[0].successful, "{}", r[0].reason);
        assert_eq!(applied, [("lambda".to_string(), Value::from(0.08))]);
        assert_eq!(t.get(&["lambda".into()])[0].double_value, 0.08);
    }

    #[test]
    fn refusals_name_the_reason_and_change_nothing() {
        let mut t = table();
        let before = t.clone();
        let mut applied = vec![];
        let cases = [
            (param("topics.model", "/m"), "read-only"),
            (param("lambda", "2.0"), "must be below 1"),
            (param("lambda", "1"), "is a double, not an integer"),
            (param("lambda", "fast"), "is a double, not a string"),
            (param("nope", "1"), "not declared"),
            (param(USE_SIM_TIME, "true"), "read-only"),
            (param("gamma", "~"), "cannot be undeclared"),
        ];
        for (p, why) in &cases {
            let r = t.set_each(std::slice::from_ref(p), &mut validator, &mut applied);
            assert!(!r[0].successful, "{} accepted", p.name);
            assert!(r[0].reason.contains(why), "{}: {}", p.name, r[0].reason);
        }
        assert_eq!(t, before);
        assert!(applied.is_empty());
        // The value in effect may be "set" even when read-only.
        let r = t.set_each(&[param("seed", "-1")], &mut validator, &mut applied);
        assert!(r[0].successful);
    }

    #[test]
    fn atomic_sets_are_all_or_nothing_and_plain_sets_are_each() {
        let mut t = table();
        let before = t.clone();
        let mut applied = vec![];
        let both = [param("lambda", "0.5"), param("gamma", "-1.0")];
        let r = t.set_atomically(&both, &mut validator, &mut applied);
        assert!(!r.successful && r.reason.contains("gamma"), "{}", r.reason);
        assert_eq!(t, before);
        let r = t.set_each(&both, &mut validator, &mut applied);
        assert!(r[0].successful && !r[1].successful);
        assert_eq!(applied, [("lambda".to_string(), Value::from(0.5))]);
        let r = t.set_atomically(
            &[
                param("lambda", "0.1"),
                param("segmentation.stop_speed", "0.02"),
            ],
            &mut validator,
            &mut applied,
        );
        assert!(r.successful);
        assert_eq!(applied.len(), 3);
    }
}
