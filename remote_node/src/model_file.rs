//! The model file on the node's side (`model_file`; the library's
//! [`remote_node::model_store`] decides what and when): read on start, written
//! on a thread of the blocking pool whenever the paired operator's model goes
//! into use, one save at a time, a failure warned about once a minute.

use std::time::{SystemTime, UNIX_EPOCH};

use msgs::HsmmModel;
use remote_node::model_store::{max_file_bytes, ModelFile, SavePolicy};
use remote_node::{Nanos, RateLimiter, RemoteController};
use rosnode::escape;
use tracing::{info, warn};

/// The model file and its save in progress.
pub struct Keeper {
    file: ModelFile,
    policy: SavePolicy,
    saving: Option<tokio::task::JoinHandle<std::io::Result<()>>>,
    warnings: RateLimiter,
}

/// The node's model file (none when `model_file` is empty) and the model it
/// holds, to be screened like one received. A file that cannot be used is
/// set aside (`<file>.bad-<time>`) and the node goes on without it.
pub fn open(model_file: &str, max_states: usize) -> (Option<Keeper>, Option<HsmmModel>) {
    if model_file.is_empty() {
        return (None, None);
    }
    let path = rosnode::files::expand_home(model_file, rosnode::files::home_dir().as_deref());
    match rosnode::files::remove_stale_temps(&path) {
        Ok(removed) if !removed.is_empty() => {
            info!(
                removed = removed.len(),
                "removed the leftovers of interrupted saves of the model file"
            )
        }
        Ok(_) => {}
        Err(e) => {
            warn!(file = %path.display(), "cannot look for leftovers of interrupted saves: {e}")
        }
    }
    let file = ModelFile::new(path);
    let mut policy = SavePolicy::default();
    let kept = match file.load(max_file_bytes(max_states)) {
        Ok(Some(msg)) => {
            info!(
                file = %file.path().display(),
                model_id = %escape(&msg.model_id),
                revision = msg.revision,
                "model file read: used as if just received (provisional until a heartbeat pairs)"
            );
            policy = SavePolicy::with_written(&msg.model_id, msg.revision);
            Some(msg)
        }
        Ok(None) => None,
        Err(e) => {
            let secs = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            match file.set_aside(secs) {
                Ok(to) => warn!("{e}; starting without it (kept as {})", to.display()),
                Err(re) => warn!("{e}; starting without it (and it cannot be set aside: {re})"),
            }
            None
        }
    };
    let keeper = Keeper {
        file,
        policy,
        saving: None,
        warnings: RateLimiter::new(SavePolicy::RETRY),
    };
    (Some(keeper), kept)
}

impl Keeper {
    /// Starts writing the paired operator's model in use if it is not on disk.
    pub fn poll(&mut self, controller: &RemoteController, now: Nanos) {
        let paired = controller.paired_model();
        let key = paired.map(|m| (m.model_id(), m.revision()));
        if self.policy.start(key, now) {
            let (Some(model), file) = (paired, self.file.clone()) else {
                return;
            };
            let received = model.received.clone();
            self.saving = Some(tokio::task::spawn_blocking(move || file.save(&received)));
        }
    }

    /// The save in progress, awaited (pending forever when there is none).
    pub async fn saved(&mut self) -> Result<std::io::Result<()>, tokio::task::JoinError> {
        match &mut self.saving {
            Some(handle) => handle.await,
            None => std::future::pending().await,
        }
    }

    /// The save awaited by [`saved`](Self::saved) has finished.
    pub fn done(
        &mut self,
        result: Result<std::io::Result<()>, tokio::task::JoinError>,
        now: Nanos,
    ) {
        self.saving = None;
        let error = match result {
            Ok(Ok(())) => None,
            Ok(Err(e)) => Some(e.to_string()),
            Err(e) => Some(e.to_string()),
        };
        self.policy.done(error.is_none(), now);
        if let Some(e) = error {
            if let Some(n) = self.warnings.allow("model_file", now) {
                warn!(
                    held_back = n,
                    file = %self.file.path().display(),
                    "cannot write the model file (tried again in a minute; the model in use is unaffected): {e}"
                );
            }
        }
    }
}
