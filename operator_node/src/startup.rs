//! How learning starts: the model file is loaded and either resumed or set
//! aside for a fresh start (the rules are `persist::decide`'s).

use std::path::Path;

use anyhow::{anyhow, Context as _, Result};
use operator_node::persist::{self, Decision};
use operator_node::{Settings, Start};
use rand::SeedableRng;
use tracing::{info, warn};

/// Loads the model file and decides how learning starts (see `persist`).
pub fn start_from_file(path: &Path, settings: &Settings) -> Result<Start> {
    let loaded = persist::load(path, settings);
    let decision =
        persist::decide(loaded, settings.fresh).map_err(|e| anyhow!("{}", e.one_line()))?;
    Ok(match decision {
        Decision::Resume(model) => {
            info!(
                file = %path.display(),
                model_id = %rosnode::escape(&model.model_id),
                revision = model.revision,
                states = model.state_count(),
                "resuming learning from the saved model"
            );
            Start::Resume(model)
        }
        Decision::Fresh | Decision::FreshSetAside(_) => {
            if let Decision::FreshSetAside(kind) = decision {
                let secs = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs());
                let moved = persist::set_aside(path, kind, secs).with_context(|| {
                    format!("cannot move the model file {} aside", path.display())
                })?;
                warn!(file = %path.display(), kept_as = %moved.display(), "starting fresh; the old model file was kept aside");
            }
            let model_id = match settings.seed {
                Some(seed) => {
                    operator_node::new_model_id(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed))
                }
                None => operator_node::new_model_id(&mut rand::rng()),
            };
            info!(file = %path.display(), %model_id, "learning from scratch");
            Start::Fresh { model_id }
        }
    })
}
