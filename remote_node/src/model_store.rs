//! The remote's model file (parameter `model_file`): the paired operator's
//! model in use, kept across a restart of the remote.
//!
//! Over a satellite link a restarted remote would otherwise wait for the model
//! to cross the thin uplink's discovery traffic again (docs/chaos.md: several
//! seconds). With the file, the model read on start is screened and prepared
//! like one just received ([`crate::session`]: provisional until a heartbeat
//! pairs; then kept if it is the paired operator's, pending if not), so it is in
//! use the moment the first heartbeat says it is the operator's. The file is
//! only a cache: the operator's model file is the record, and a newer revision
//! from the operator replaces it as usual.
//!
//! The file is hsmm's JSON model format (the operator's `model_file`, the
//! `hsmm` command line), of the model as received (the operator arm's joints,
//! before the arm map). It is written atomically ([`rosnode::files::save_atomic`]) off
//! the control loop whenever a model of the paired operator goes into use
//! ([`SavePolicy`]). A file that cannot be used on start is set aside as
//! `<file>.bad-<unix time>` (nothing is overwritten) and the node starts without
//! it, saying why.

use std::fs;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use hsmm::Model;
use msgs::HsmmModel;
use thiserror::Error;

use crate::time::Nanos;

/// Why the model file was not used on start.
#[derive(Debug, Error)]
pub enum LoadError {
    /// It exists but cannot be read.
    #[error("model file {}: cannot be read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// Larger than a model within `max_states` can be (checked before reading).
    #[error("model file {}: {bytes} bytes, more than the {max} a model of at most max_states states takes", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size.
        bytes: u64,
        /// The bound.
        max: u64,
    },
    /// Not a valid model.
    #[error("model file {}: not a valid model: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field.
        reason: String,
    },
}

/// Most bytes of a model file of at most `max_states` states of 7 joints: each
/// number at most 32 bytes of JSON (a 17-digit mantissa, sign, exponent,
/// separator); per state its mean, covariance, duration statistics and a row of
/// transitions; 64 KiB for names and the rest. A bound on the reading, not a
/// check of the model (that is [`crate::model_cache`]'s).
pub fn max_file_bytes(max_states: usize) -> u64 {
    const D: u64 = baxter::JOINT_COUNT as u64;
    let k = max_states as u64;
    let per_state = D + D * D + 16;
    k.saturating_mul(k)
        .saturating_add(k.saturating_mul(per_state))
        .saturating_mul(32)
        .saturating_add(64 * 1024)
}

/// The model file.
#[derive(Debug, Clone)]
pub struct ModelFile {
    path: PathBuf,
}

impl ModelFile {
    /// The file at `path`.
    pub fn new(path: PathBuf) -> Self {
        Self { path }
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The model kept in the file as a model message (stamp zero), `Ok(None)` if
    /// there is no file. Reads at most `max_bytes`.
    pub fn load(&self, max_bytes: u64) -> Result<Option<HsmmModel>, LoadError> {
        let io = |source| LoadError::Io {
            path: self.path.clone(),
            source,
        };
        let file = match fs::File::open(&self.path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io(e)),
        };
        let bytes = file.metadata().map_err(io)?.len();
        if bytes > max_bytes {
            return Err(LoadError::TooLarge {
                path: self.path.clone(),
                bytes,
                max: max_bytes,
            });
        }
        let mut text = String::new();
        // `take`: the file may grow between the check and the read.
        file.take(max_bytes + 1)
            .read_to_string(&mut text)
            .map_err(|e| LoadError::Corrupt {
                path: self.path.clone(),
                reason: e.to_string(),
            })?;
        if text.len() as u64 > max_bytes {
            return Err(LoadError::TooLarge {
                path: self.path.clone(),
                bytes: text.len() as u64,
                max: max_bytes,
            });
        }
        let model = Model::from_json(&text).map_err(|e| LoadError::Corrupt {
            path: self.path.clone(),
            reason: e.to_string(),
        })?;
        Ok(Some(HsmmModel::from(&model)))
    }

    /// Writes `model` atomically (compact JSON).
    pub fn save(&self, model: &Model) -> io::Result<()> {
        let text = serde_json::to_string(model).map_err(io::Error::other)?;
        rosnode::files::save_atomic(&self.path, &text)
    }

    /// Renames an unusable file to `<file>.bad-<unix_secs>`; returns the new name.
    pub fn set_aside(&self, unix_secs: u64) -> io::Result<PathBuf> {
        rosnode::files::set_aside(&self.path, "bad", unix_secs)
    }
}

/// When to write the model file (pure): the paired operator's model in use,
/// once per revision, one save at a time, a failed one tried again after
/// [`SavePolicy::RETRY`] (a full disk says so once, not every tick).
#[derive(Debug, Default, Clone)]
pub struct SavePolicy {
    /// The (model id, revision) on disk, or being written.
    written: Option<(String, u64)>,
    saving: bool,
    /// A failed save: not before this again.
    retry_at: Option<Nanos>,
}

impl SavePolicy {
    /// Seconds before a failed save is tried again.
    pub const RETRY: Nanos = 60_000_000_000;

    /// A policy knowing that `(model_id, revision)` is on disk already (the
    /// file read on start).
    pub fn with_written(model_id: &str, revision: u64) -> Self {
        Self {
            written: Some((model_id.to_string(), revision)),
            ..Self::default()
        }
    }

    /// Whether to start writing `paired` (the paired operator's model in use:
    /// its model id and revision) now; if so, the save counts as started.
    pub fn start(&mut self, paired: Option<(&str, u64)>, now: Nanos) -> bool {
        let Some((id, revision)) = paired else {
            return false;
        };
        if self.saving || self.retry_at.is_some_and(|t| now < t) {
            return false;
        }
        if self
            .written
            .as_ref()
            .is_some_and(|(w, r)| w == id && *r == revision)
        {
            return false;
        }
        self.written = Some((id.to_string(), revision));
        self.saving = true;
        self.retry_at = None;
        true
    }

    /// The save started last has finished (`ok`: written).
    pub fn done(&mut self, ok: bool, now: Nanos) {
        self.saving = false;
        if !ok {
            self.written = None;
            self.retry_at = Some(now.saturating_add(Self::RETRY));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_revision_is_written_once_and_a_failure_waits_a_minute() {
        let mut p = SavePolicy::default();
        assert!(!p.start(None, 0), "nothing paired: nothing to write");
        assert!(p.start(Some(("m", 1)), 0));
        assert!(!p.start(Some(("m", 2)), 1), "one save at a time");
        p.done(true, 2);
        assert!(!p.start(Some(("m", 1)), 3), "on disk already");
        assert!(p.start(Some(("m", 2)), 4));
        p.done(false, 5);
        assert!(!p.start(Some(("m", 2)), 6), "failed: not at once again");
        assert!(
            !p.start(Some(("m", 3)), SavePolicy::RETRY),
            "nor another revision"
        );
        assert!(p.start(Some(("m", 3)), 5 + SavePolicy::RETRY));
        p.done(true, 5 + SavePolicy::RETRY);
        assert!(
            p.start(Some(("other", 3)), 6 + SavePolicy::RETRY),
            "another model id"
        );
    }

    #[test]
    fn the_file_read_on_start_is_not_written_again() {
        let mut p = SavePolicy::with_written("m", 7);
        assert!(!p.start(Some(("m", 7)), 0));
        assert!(p.start(Some(("m", 8)), 0));
    }

    #[test]
    fn the_bound_grows_with_max_states() {
        assert!(max_file_bytes(512) > max_file_bytes(64));
        assert!(max_file_bytes(512) < 64 << 20, "{}", max_file_bytes(512));
        assert_eq!(max_file_bytes(usize::MAX), u64::MAX);
    }
}
