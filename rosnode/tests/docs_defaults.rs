//! The documented defaults are the defaults: every parameter table in the READMEs
//! and in `docs/` (a Markdown table whose header starts with `parameter` in a
//! node's own README, or with `operator_node parameter` / `remote_node parameter`
//! anywhere) names only parameters of `config/<node>.yaml`, each with the value
//! that file gives it.
//!
//! A row names one parameter or several (`` `rest.enter_speed`, `rest.leave_speed` ``
//! or `` `segmentation.start_speed` / `stop_speed` ``: a name without a dot takes
//! the first one's prefix) with as many values in the `default` column, each in
//! backticks and read as YAML. `topics.*` rows and values with `…` are not
//! compared (they stand for several).

use std::path::{Path, PathBuf};

use serde_yaml_ng::Value;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// `config/<node>.yaml`'s parameters, flattened to dotted names.
fn defaults(node: &str) -> Vec<(String, Value)> {
    let path = repo().join("config").join(format!("{node}.yaml"));
    let text = std::fs::read_to_string(&path).unwrap();
    let doc: Value = serde_yaml_ng::from_str(&text).unwrap();
    let params = &doc[node]["ros__parameters"];
    let mut out = Vec::new();
    flatten("", params, &mut out);
    out
}

fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Mapping(m) => {
            for (k, v) in m {
                let k = k.as_str().unwrap();
                let name = if prefix.is_empty() {
                    k.to_string()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, v, out);
            }
        }
        _ => out.push((prefix.to_string(), v.clone())),
    }
}

/// The Markdown files that may document parameters.
fn documents() -> Vec<PathBuf> {
    let root = repo();
    let mut files = vec![root.join("README.md")];
    for dir in ["operator_node", "remote_node", "rosnode", "hsmm"] {
        files.push(root.join(dir).join("README.md"));
    }
    if let Ok(entries) = std::fs::read_dir(root.join("docs")) {
        for e in entries.flatten() {
            if e.path().extension().is_some_and(|x| x == "md") {
                files.push(e.path());
            }
        }
    }
    files.retain(|f| f.exists());
    files.sort();
    files
}

fn cells(line: &str) -> Vec<String> {
    let t = line.trim().trim_start_matches('|').trim_end_matches('|');
    t.split('|').map(|c| c.trim().to_string()).collect()
}

/// The backticked pieces of a cell, in order.
fn ticked(cell: &str) -> Vec<String> {
    cell.split('`')
        .enumerate()
        .filter(|(i, _)| i % 2 == 1)
        .map(|(_, s)| s.to_string())
        .collect()
}

/// One documented default: file, line, node, parameter, the documented text.
struct Row {
    at: String,
    node: String,
    name: String,
    value: String,
}

fn documented_rows() -> Vec<Row> {
    let mut rows = Vec::new();
    for file in documents() {
        let text = std::fs::read_to_string(&file).unwrap();
        let own = file
            .parent()
            .and_then(|p| p.file_name())
            .and_then(|n| n.to_str())
            .filter(|n| *n == "operator_node" || *n == "remote_node")
            .map(str::to_string);
        let mut node: Option<String> = None;
        let mut default_col = 0;
        for (i, line) in text.lines().enumerate() {
            if !line.trim_start().starts_with('|') {
                node = None;
                continue;
            }
            let c = cells(line);
            if node.is_none() {
                let head = c[0].to_lowercase();
                node = match head.as_str() {
                    "operator_node parameter" => Some("operator_node".into()),
                    "remote_node parameter" => Some("remote_node".into()),
                    "parameter" => own.clone(),
                    _ => None,
                };
                default_col = c.iter().position(|h| h == "default").unwrap_or(1);
                // a table without a node stays skipped until it ends
                if node.is_none() {
                    node = Some(String::new());
                }
                continue;
            }
            let n = node.clone().unwrap();
            if n.is_empty() || c[0].starts_with("---") || c.len() <= default_col {
                continue;
            }
            let names = ticked(&c[0]);
            if names.is_empty() || names.iter().any(|n| n.ends_with(".*")) {
                continue;
            }
            let values = ticked(&c[default_col]);
            let at = format!("{}:{}", file.display(), i + 1);
            assert_eq!(
                names.len(),
                values.len(),
                "{at}: {} names but {} values in `{line}`",
                names.len(),
                values.len()
            );
            let prefix = names[0].rsplit_once('.').map(|(p, _)| p.to_string());
            for (name, value) in names.iter().zip(values) {
                let name = match (&prefix, name.contains('.')) {
                    (Some(p), false) => format!("{p}.{name}"),
                    _ => name.clone(),
                };
                rows.push(Row {
                    at: at.clone(),
                    node: n.clone(),
                    name,
                    value,
                });
            }
        }
    }
    rows
}

#[test]
fn every_documented_default_is_the_config_files() {
    let rows = documented_rows();
    assert!(
        rows.len() > 30,
        "only {} documented defaults found: did the tables move?",
        rows.len()
    );
    let mut wrong = Vec::new();
    for row in &rows {
        if row.value.contains('…') {
            continue;
        }
        let config = defaults(&row.node);
        let Some((_, want)) = config.iter().find(|(n, _)| *n == row.name) else {
            wrong.push(format!(
                "{}: `{}` is not a parameter of config/{}.yaml",
                row.at, row.name, row.node
            ));
            continue;
        };
        let got: Value = match serde_yaml_ng::from_str(&row.value) {
            Ok(v) => v,
            Err(e) => {
                wrong.push(format!("{}: `{}` does not parse: {e}", row.at, row.value));
                continue;
            }
        };
        if !same(&got, want) {
            wrong.push(format!(
                "{}: `{}` documented as `{}`, config/{}.yaml has {}",
                row.at,
                row.name,
                row.value,
                row.node,
                serde_yaml_ng::to_string(want).unwrap().trim()
            ));
        }
    }
    assert!(
        wrong.is_empty(),
        "documented defaults differ:\n{}",
        wrong.join("\n")
    );
}

/// Equal as parameters: numbers by value (`2` documents `2.0`).
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => x.as_f64() == y.as_f64(),
        (Value::Sequence(x), Value::Sequence(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
        }
        _ => a == b,
    }
}

#[test]
fn a_wrong_default_would_be_found() {
    // the comparison itself: a value that differs is not the same
    let want: Value = serde_yaml_ng::from_str("0.2").unwrap();
    let got: Value = serde_yaml_ng::from_str("0.04").unwrap();
    assert!(!same(&got, &want));
    assert!(same(
        &serde_yaml_ng::from_str("2").unwrap(),
        &serde_yaml_ng::from_str("2.0").unwrap()
    ));
}
