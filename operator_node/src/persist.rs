//! The model file: loading it on start, deciding what to do with it, saving it
//! atomically. The only module of the library that touches the file system; the
//! decisions themselves ([`check_compatible`], [`decide`]) are pure.
//!
//! The file is hsmm's JSON model format (`Model::to_json` / `from_json`), which
//! carries the learning statistics and the revision, so learning resumes exactly
//! where it stopped (`OnlineLearner::from_model`).
//!
//! A file that cannot be read, does not parse, or was learned with other joints,
//! `dt`, `λ` or `γ` than configured is never overwritten: the node refuses to start
//! ([`LoadError`], one line naming the file) unless told to start fresh, and then the
//! file is kept aside under `<file>.bad-<unix time>`. A good file is kept aside as
//! `<file>.prev-<unix time>` when starting fresh: nothing learned is ever lost.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use hsmm::{Model, OnlineLearner};
use thiserror::Error;

use crate::settings::Settings;

/// Why the model file cannot be used.
#[derive(Debug, Error)]
pub enum LoadError {
    /// It exists but cannot be read.
    #[error("model file {}: cannot be read: {source}", path.display())]
    Io { path: PathBuf, source: io::Error },
    /// It is not a valid model.
    #[error("model file {} is corrupt: {reason}", path.display())]
    Corrupt { path: PathBuf, reason: String },
    /// A valid model, but not one this configuration can continue learning.
    #[error("model file {} does not fit the parameters: {reason}", path.display())]
    Incompatible { path: PathBuf, reason: String },
}

impl LoadError {
    /// The file concerned.
    pub fn path(&self) -> &Path {
        match self {
            LoadError::Io { path, .. }
            | LoadError::Corrupt { path, .. }
            | LoadError::Incompatible { path, .. } => path,
        }
    }

    /// The error and what to do, on one line.
    pub fn one_line(&self) -> String {
        let text = format!(
            "{self}; the file was left untouched: fix or move it, or start with --fresh \
             (it is then kept as {}.bad-<time>)",
            self.path().display()
        );
        text.replace(['\n', '\r'], " ")
    }
}

/// Whether `model` can be resumed with `settings`: same joints in the same order,
/// same `dt`, `λ` and `γ`, learning statistics present.
pub fn check_compatible(model: &Model, settings: &Settings) -> Result<(), String> {
    if model.dimension_names != settings.joints {
        return Err(format!(
            "it was learned on joints {:?}, the parameter joints is {:?}",
            model.dimension_names, settings.joints
        ));
    }
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
    for (name, file, configured) in [
        ("dt", model.dt, settings.dt),
        ("lambda", model.lambda, settings.learner.lambda()),
        ("gamma", model.gamma, settings.learner.gamma()),
    ] {
        if !same(file, configured) {
            return Err(format!(
                "it was learned with {name} = {file}, the parameter {name} is {configured}"
            ));
        }
    }
    OnlineLearner::from_model(model)
        .map(|_| ())
        .map_err(|e| e.to_string())
}

/// Reads the model file: `Ok(None)` if there is none.
pub fn load(path: &Path, settings: &Settings) -> Result<Option<Model>, LoadError> {
    let text = match fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(LoadError::Io {
                path: path.to_path_buf(),
                source,
            })
        }
    };
    let model = Model::from_json(&text).map_err(|e| LoadError::Corrupt {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    check_compatible(&model, settings).map_err(|reason| LoadError::Incompatible {
        path: path.to_path_buf(),
        reason,
    })?;
    Ok(Some(model))
}

/// What to do with the model file at start.
#[derive(Debug)]
pub enum Decision {
    /// Resume learning from it.
    Resume(Box<Model>),
    /// Start from scratch; there is no file.
    Fresh,
    /// Start from scratch and first rename the file with this suffix kind
    /// (`"bad"` or `"prev"`), see [`set_aside`].
    FreshSetAside(&'static str),
}

/// The start-up decision for a load result and the `fresh` parameter.
pub fn decide(
    loaded: Result<Option<Model>, LoadError>,
    fresh: bool,
) -> Result<Decision, LoadError> {
    match (loaded, fresh) {
        (Ok(None), _) => Ok(Decision::Fresh),
        (Ok(Some(model)), false) => Ok(Decision::Resume(Box::new(model))),
        (Ok(Some(_)), true) => Ok(Decision::FreshSetAside("prev")),
        (Err(_), true) => Ok(Decision::FreshSetAside("bad")),
        (Err(e), false) => Err(e),
    }
}

/// Renames `path` to `<path>.<kind>-<unix_secs>` (with `-1`, `-2`, … if taken);
/// returns the new name.
pub fn set_aside(path: &Path, kind: &str, unix_secs: u64) -> io::Result<PathBuf> {
    let base = format!("{}.{kind}-{unix_secs}", path.display());
    let mut target = PathBuf::from(&base);
    let mut n = 0;
    while target.exists() {
        n += 1;
        target = PathBuf::from(format!("{base}-{n}"));
    }
    fs::rename(path, &target)?;
    sync_dir(path)?;
    Ok(target)
}

/// Writes `text` to `path` atomically: a temporary file in the same directory,
/// fsync, rename over `path`, fsync the directory. A crash at any point leaves
/// either the old file or the new one, never a mix. Creates the directory.
pub fn save_atomic(path: &Path, text: &str) -> io::Result<()> {
    let dir = parent(path);
    fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no file name"))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let written = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written?;
    sync_dir(path)
}

/// Removes what interrupted saves of `path` left behind: `.<name>.tmp-<pid>`
/// files in its directory whose process is gone (a `kill -9` between write and
/// rename leaves one, up to a whole model each). A temporary file of a process
/// still running (`/proc/<pid>` exists; another node saving the same file) is
/// kept, and so is anything not named exactly so. Returns the files removed.
pub fn remove_stale_temps(path: &Path) -> io::Result<Vec<PathBuf>> {
    let Some(name) = path.file_name() else {
        return Ok(Vec::new());
    };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    let dir = parent(path);
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    let mut removed = Vec::new();
    for entry in entries {
        let entry = entry?;
        let file = entry.file_name();
        let Some(pid) = file
            .to_str()
            .and_then(|f| f.strip_prefix(&prefix))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        let alive = pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists();
        if !alive && entry.file_type()?.is_file() {
            fs::remove_file(entry.path())?;
            removed.push(entry.path());
        }
    }
    Ok(removed)
}

fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

fn sync_dir(path: &Path) -> io::Result<()> {
    File::open(parent(path))?.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_temporary_files_are_removed_and_others_kept() {
        let dir = std::env::temp_dir().join(format!("persist-temps-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("model.json");
        fs::write(&path, "{}").unwrap();
        // pid 2^31 - 2 never runs (pid_max is at most 2^22).
        let dead = dir.join(".model.json.tmp-2147483646");
        let mine = dir.join(format!(".model.json.tmp-{}", std::process::id()));
        let other = dir.join(".other.json.tmp-2147483646");
        let odd = dir.join(".model.json.tmp-notapid");
        for f in [&dead, &mine, &other, &odd] {
            fs::write(f, "partial").unwrap();
        }
        let removed = remove_stale_temps(&path).unwrap();
        assert_eq!(removed, vec![dead.clone()]);
        assert!(!dead.exists() && mine.exists() && other.exists() && odd.exists());
        assert!(path.exists());
        // No directory yet: nothing to do.
        assert!(remove_stale_temps(&dir.join("none").join("model.json"))
            .unwrap()
            .is_empty());
        fs::remove_dir_all(&dir).unwrap();
    }
    use hsmm::{LearnerParams, OnlineLearner};

    fn model(settings: &Settings) -> Model {
        let mut l =
            OnlineLearner::new(settings.learner, settings.joints.clone(), settings.dt).unwrap();
        l.begin_demonstration();
        for i in 0..50 {
            l.observe(&vec![i as f64 * 0.01; settings.joints.len()])
                .unwrap();
        }
        l.end_demonstration();
        l.model().unwrap()
    }

    #[test]
    fn saves_loads_and_checks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/model.json");
        let s = Settings::default();
        assert!(load(&path, &s).unwrap().is_none());
        let m = model(&s);
        save_atomic(&path, &m.to_json()).unwrap();
        assert_eq!(load(&path, &s).unwrap().unwrap(), m);
        // No temporary file is left behind.
        let names: Vec<_> = fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(names.len(), 1);

        let mut other = s.clone();
        other.learner = LearnerParams::new(0.2, s.learner.gamma()).unwrap();
        let e = load(&path, &other).unwrap_err();
        assert!(matches!(e, LoadError::Incompatible { .. }), "{e}");
        assert!(e.to_string().contains("lambda"), "{e}");
        let mut other = s.clone();
        other.joints.swap(0, 1);
        assert!(matches!(
            load(&path, &other),
            Err(LoadError::Incompatible { .. })
        ));
        let mut other = s.clone();
        other.dt = 0.02;
        assert!(load(&path, &other).unwrap_err().to_string().contains("dt"));

        let mut stripped = m.clone();
        stripped.statistics = None;
        save_atomic(&path, &stripped.to_json()).unwrap();
        assert!(matches!(
            load(&path, &s),
            Err(LoadError::Incompatible { .. })
        ));
    }

    #[test]
    fn corrupt_files_are_named_and_set_aside_only_when_fresh() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.json");
        fs::write(&path, "{\"format\": \"hsmm-model/1\", \"means\": [").unwrap();
        let s = Settings::default();
        let e = load(&path, &s).unwrap_err();
        let line = e.one_line();
        assert!(!line.contains('\n'));
        assert!(line.contains(&path.display().to_string()), "{line}");
        assert!(matches!(
            decide(Err(e), false),
            Err(LoadError::Corrupt { .. })
        ));
        let again = load(&path, &s);
        assert!(matches!(
            decide(again, true),
            Ok(Decision::FreshSetAside("bad"))
        ));
        let moved = set_aside(&path, "bad", 1234).unwrap();
        assert_eq!(moved, dir.path().join("model.json.bad-1234"));
        fs::write(&path, "x").unwrap();
        let moved = set_aside(&path, "bad", 1234).unwrap();
        assert_eq!(moved, dir.path().join("model.json.bad-1234-1"));
        assert!(!path.exists());
    }

    #[test]
    fn decisions() {
        let s = Settings::default();
        assert!(matches!(decide(Ok(None), false), Ok(Decision::Fresh)));
        assert!(matches!(decide(Ok(None), true), Ok(Decision::Fresh)));
        assert!(matches!(
            decide(Ok(Some(model(&s))), false),
            Ok(Decision::Resume(_))
        ));
        assert!(matches!(
            decide(Ok(Some(model(&s))), true),
            Ok(Decision::FreshSetAside("prev"))
        ));
    }
}
