//! `~/learn_bag` (binary side): the recording named by the `learn_bag.*`
//! parameters read and learned on a worker thread (a 10-minute recording takes
//! seconds), the result taken into the session by the node's loop, which goes
//! on meanwhile (heartbeats, live input, the other services).
//!
//! The call is answered when the work is done — with the new revision, or why
//! nothing was learned — so `ros2 service call` waits for it, as for any
//! Trigger. A second call meanwhile is refused at once.

use std::path::PathBuf;
use std::time::Instant;

use operator_node::learn_bag::{Job, LearnBagError, Learned};
use operator_node::OperatorSession;
use rosnode::services::{TriggerCall, Triggers};
use tokio::sync::oneshot;
use tracing::info;

/// The service's name.
pub const NAME: &str = "learn_bag";

/// A recording being learned.
struct Running {
    call: TriggerCall,
    path: Option<PathBuf>,
    started: Instant,
    result: oneshot::Receiver<Result<Learned, LearnBagError>>,
}

/// What the worker sent back, with its call.
pub struct Finished {
    call: TriggerCall,
    path: Option<PathBuf>,
    started: Instant,
    result: Option<Result<Learned, LearnBagError>>,
}

/// At most one recording learned at a time.
#[derive(Default)]
pub struct BagService {
    running: Option<Running>,
}

impl BagService {
    /// A call of `~/learn_bag`: starts the worker, or answers at once why not.
    pub fn call(&mut self, call: TriggerCall, session: &OperatorSession, triggers: &Triggers) {
        if let Some(r) = &self.running {
            let secs = r.started.elapsed().as_secs_f64();
            let file = r
                .path
                .as_ref()
                .map_or(String::new(), |p| p.display().to_string());
            let text = format!("a bag is being learned already ({file}, for {secs:.1} s)");
            return triggers.answer(call, false, text);
        }
        let job = match Job::new(session) {
            Ok(job) => job,
            Err(e) => return triggers.answer(call, false, e.to_string()),
        };
        let home = rosnode::files::home_dir();
        let path = session.settings().learn_bag.path(home.as_deref());
        let (tx, rx) = oneshot::channel();
        let file = path.clone();
        let spawned = std::thread::Builder::new()
            .name("learn_bag".into())
            .spawn(move || {
                let _ = tx.send(job.learn_file(file.as_deref()));
            });
        if let Err(e) = spawned {
            return triggers.answer(call, false, format!("cannot start a worker thread: {e}"));
        }
        if let Some(p) = &path {
            let revision = session.revision();
            info!(file = %p.display(), revision, "learning a recording on top of the model");
        }
        self.running = Some(Running {
            call,
            path,
            started: Instant::now(),
            result: rx,
        });
    }

    /// The running worker's result; never, when none runs.
    pub async fn done(&mut self) -> Finished {
        let Some(r) = self.running.as_mut() else {
            return std::future::pending().await;
        };
        let result = (&mut r.result).await.ok();
        let r = self.running.take().expect("running");
        Finished {
            call: r.call,
            path: r.path,
            started: r.started,
            result,
        }
    }

    /// Takes a worker's result into `session` and answers its call.
    pub fn finish(&mut self, done: Finished, session: &mut OperatorSession, triggers: &Triggers) {
        let secs = done.started.elapsed().as_secs_f64();
        let file = done
            .path
            .as_ref()
            .map_or(String::new(), |p| p.display().to_string());
        let (ok, text) = match done.result {
            None => (
                false,
                "the worker stopped without an answer (see the log)".to_string(),
            ),
            Some(Err(e)) => (false, e.to_string()),
            Some(Ok(learned)) => {
                let (demos, samples) =
                    (learned.stats.demonstrations, learned.stats.learned_samples);
                match session.adopt(learned) {
                    Ok(revision) => (
                        true,
                        format!(
                            "learned {demos} demonstrations ({samples} samples) from {file} in \
                             {secs:.1} s: revision {revision}, published once saved"
                        ),
                    ),
                    Err(e) => (false, format!("{file}: not taken: {e}")),
                }
            }
        };
        triggers.answer(done.call, ok, text);
    }

    /// Shutdown: a running call is answered (its work is abandoned).
    pub fn shut_down(&mut self, triggers: &Triggers) {
        if let Some(r) = self.running.take() {
            let text = "the node is shutting down: the recording was not learned";
            triggers.answer(r.call, false, text);
        }
    }
}
