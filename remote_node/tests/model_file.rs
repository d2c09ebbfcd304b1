//! The model file (`model_file`, `remote_node::model_store`): what is written
//! is the paired operator's model as received, and read back it is screened
//! like a received model — in use before the pairing only provisionally, kept
//! if the pairing says it is the operator's, pending if not.

mod common;

use std::fs;
use std::path::PathBuf;

use common::{controller, small_model};
use msgs::HsmmModel;
use remote_node::model_store::{max_file_bytes, LoadError, ModelFile};
use remote_node::RemoteParams;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("model-file-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn what_is_written_reads_back_as_the_message_received() {
    let d = dir("roundtrip");
    let file = ModelFile::new(d.join("kept").join("model.json"));
    assert!(
        file.load(max_file_bytes(512)).unwrap().is_none(),
        "no file yet"
    );
    let model = small_model(3);
    file.save(&model).unwrap();
    let back = file.load(max_file_bytes(512)).unwrap().expect("the file");
    assert_eq!(back, HsmmModel::from(&model));
    fs::remove_dir_all(&d).unwrap();
}

#[test]
fn the_received_model_is_kept_unmapped() {
    let mut c = controller(&RemoteParams::default(), 0);
    let msg = HsmmModel::from(&small_model(3));
    c.handle_heartbeat_from(0, "s1/3;small").unwrap();
    c.handle_model(0, &msg).unwrap();
    let in_use = c.paired_model().expect("the paired operator's");
    assert_eq!(
        *in_use.received,
        small_model(3),
        "the operator arm's model, as received"
    );
    assert_ne!(
        in_use.model.dimension_names, in_use.received.dimension_names,
        "mapped: right arm"
    );
}

#[test]
fn only_the_paired_operators_model_counts_as_paired() {
    let mut c = controller(&RemoteParams::default(), 0);
    // Before any heartbeat: in use, provisionally.
    c.handle_model(0, &HsmmModel::from(&small_model(3)))
        .unwrap();
    assert!(c.model().is_some());
    assert!(c.paired_model().is_none(), "provisional");
    // The pairing names another model id: the kept model goes pending.
    c.handle_heartbeat_from(1, "s1/0;other").unwrap();
    assert!(c.model().is_none() && c.paired_model().is_none());

    let mut c = controller(&RemoteParams::default(), 0);
    c.handle_model(0, &HsmmModel::from(&small_model(3)))
        .unwrap();
    // The pairing names its model id and a newer revision: the kept one is the
    // operator's (older revisions are until the newer one arrives).
    c.handle_heartbeat_from(1, "s1/4;small").unwrap();
    assert_eq!(c.paired_model().map(|m| m.revision()), Some(3));
}

#[test]
fn an_unusable_file_is_refused_naming_why_before_it_is_read_whole() {
    let d = dir("bad");
    let path = d.join("model.json");
    let file = ModelFile::new(path.clone());
    fs::write(
        &path,
        r#"{"model_id": "op", "revision": 3, "means": [[0.1, "#,
    )
    .unwrap();
    let e = file.load(max_file_bytes(512)).unwrap_err();
    assert!(matches!(e, LoadError::Corrupt { .. }), "{e}");
    assert!(
        e.to_string()
            .starts_with(&format!("model file {}: not a valid model", path.display())),
        "{e}"
    );
    // NaN is not a model either (validate).
    let mut m = serde_json::to_value(small_model(1)).unwrap();
    m["means"][0][0] = serde_json::json!("NaN");
    fs::write(&path, m.to_string()).unwrap();
    assert!(matches!(
        file.load(max_file_bytes(512)),
        Err(LoadError::Corrupt { .. })
    ));
    // Larger than any model of max_states states: refused by its size.
    fs::write(&path, vec![b' '; 2000]).unwrap();
    let e = file.load(1000).unwrap_err();
    assert!(
        matches!(
            e,
            LoadError::TooLarge {
                bytes: 2000,
                max: 1000,
                ..
            }
        ),
        "{e}"
    );
    // Set aside, not overwritten.
    let aside = file.set_aside(42).unwrap();
    assert!(aside.ends_with("model.json.bad-42") && aside.exists() && !path.exists());
    fs::remove_dir_all(&d).unwrap();
}
