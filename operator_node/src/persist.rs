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
//!
//! Saving runs off the node's loop ([`Saver`], a thread of its own; issue 13: a
//! save of a large model took 0.4–0.9 s and paused the heartbeat): the newest model
//! wins, and every request is answered by a [`SaveDone`] so the binary can publish
//! a revision only once it, or a newer one, is on disk.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hsmm::{Model, OnlineLearner};
use thiserror::Error;

pub use rosnode::files::{remove_stale_temps, save_atomic, set_aside};

use crate::settings::Settings;

/// Why the model file cannot be used.
#[derive(Debug, Error)]
pub enum LoadError {
    /// It exists but cannot be read.
    #[error("model file {}: cannot be read: {source}", path.display())]
    Io {
        /// The model file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// It is not a valid model.
    #[error("model file {} is corrupt: {reason}", path.display())]
    Corrupt {
        /// The model file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A valid model, but not one this configuration can continue learning.
    #[error("model file {} does not fit the parameters: {reason}", path.display())]
    Incompatible {
        /// The model file.
        path: PathBuf,
        /// Which parameter it does not fit, and how.
        reason: String,
    },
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
    let learned = model
        .statistics
        .as_ref()
        .and_then(|s| s.rest.as_ref())
        .map(|r| r.params);
    // Merging can be switched on or off on a resumed model (the session applies the
    // parameter); the rest of rest-aware learning must be the same.
    let without_merge =
        |r: Option<hsmm::RestParams>| r.map(|r| hsmm::RestParams { merge: false, ..r });
    if without_merge(learned) != without_merge(settings.learner.rest()) {
        let show = |r: Option<hsmm::RestParams>| {
            match r {
            None => "off".to_string(),
            Some(r) => format!(
                "lambda {}, enter_speed {}, leave_speed {}, time_constant {}, merge {}, progress_beta {}, window {}, noise_multiple {}, distinct_visits {}",
                r.lambda, r.enter_speed, r.leave_speed, r.time_constant, r.merge, r.progress_beta,
                r.window, r.noise_multiple, r.distinct_visits
            ),
        }
        };
        return Err(format!(
            "it was learned with rest-aware learning {}, the parameters rest.* say {}",
            show(learned),
            show(settings.learner.rest())
        ));
    }
    OnlineLearner::from_model_capped(model, settings.learner.max_states())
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

/// The model as the file holds it: hsmm's JSON format, compact (the pretty form
/// of `Model::to_json` is several times larger and slower to write; both load).
pub fn model_file_text(model: &Model) -> String {
    // Plain numbers and strings cannot fail to serialise; validate() rules out
    // non-finite ones.
    serde_json::to_string(model).unwrap_or_else(|_| model.to_json())
}

/// The answer to one [`Saver::request`] (or to a newer one that superseded it).
#[derive(Debug)]
pub struct SaveDone {
    /// The request answered; every request with a smaller ticket is answered too
    /// (saved before, or superseded by this one before it started).
    pub ticket: u64,
    /// The revision written (or that failed to be written).
    pub revision: u64,
    /// How long serialising and writing took, or why it failed.
    pub result: Result<Duration, String>,
}

#[derive(Default)]
struct Queue {
    /// The newest request not yet started; a newer one replaces it.
    next: Option<(u64, Box<Model>)>,
    /// Tickets given so far.
    issued: u64,
    /// No more requests: finish what is queued, then stop.
    closing: bool,
}

/// A thread that writes models to the model file, newest first: a request
/// replaces one that has not started yet; the one being written finishes. Each
/// finished write is reported through the `done` callback (from the saver's
/// thread), so the caller never waits for the disk.
pub struct Saver {
    queue: Arc<(Mutex<Queue>, Condvar)>,
    thread: Option<JoinHandle<()>>,
}

impl Saver {
    /// A saver writing `path` atomically ([`save_atomic`], compact JSON).
    pub fn spawn(path: PathBuf, done: impl FnMut(SaveDone) + Send + 'static) -> io::Result<Self> {
        Self::spawn_with(
            move |model: &Model| save_atomic(&path, &model_file_text(model)),
            done,
        )
    }

    /// A saver with its own `write` (tests inject slow or failing ones).
    pub fn spawn_with(
        mut write: impl FnMut(&Model) -> io::Result<()> + Send + 'static,
        mut done: impl FnMut(SaveDone) + Send + 'static,
    ) -> io::Result<Self> {
        let queue = Arc::new((Mutex::new(Queue::default()), Condvar::new()));
        let shared = Arc::clone(&queue);
        let thread = std::thread::Builder::new()
            .name("model-saver".into())
            .spawn(move || loop {
                let (ticket, model) = {
                    let (lock, wake) = &*shared;
                    let mut q = lock.lock().unwrap_or_else(|p| p.into_inner());
                    loop {
                        if let Some(job) = q.next.take() {
                            break job;
                        }
                        if q.closing {
                            return;
                        }
                        q = wake.wait(q).unwrap_or_else(|p| p.into_inner());
                    }
                };
                let started = Instant::now();
                let result = write(&model)
                    .map(|()| started.elapsed())
                    .map_err(|e| e.to_string());
                done(SaveDone {
                    ticket,
                    revision: model.revision,
                    result,
                });
            })?;
        Ok(Self {
            queue,
            thread: Some(thread),
        })
    }

    /// Queue `model` for saving (replacing a queued older one); its ticket.
    pub fn request(&self, model: Box<Model>) -> u64 {
        let (lock, wake) = &*self.queue;
        let mut q = lock.lock().unwrap_or_else(|p| p.into_inner());
        q.issued += 1;
        let ticket = q.issued;
        q.next = Some((ticket, model));
        wake.notify_one();
        ticket
    }

    /// Write what is queued, then stop the thread (blocks until it has).
    pub fn finish(mut self) {
        self.close();
    }

    fn close(&mut self) {
        {
            let (lock, wake) = &*self.queue;
            let mut q = lock.lock().unwrap_or_else(|p| p.into_inner());
            q.closing = true;
            wake.notify_one();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Saver {
    fn drop(&mut self) {
        self.close();
    }
}

/// Which published revision may go out: a model waits for its save ticket.
///
/// The binary asks the [`Saver`] to save a revision and the session then asks to
/// publish it; the message is held here until a save with that ticket or a later
/// one has finished (durable before seen: a restarted operator resumes from a
/// revision at least as new as any a remote holds). A newer model to publish
/// replaces a held one. A failed save releases it too: the session then publishes
/// the revision all the same, as before.
#[derive(Debug)]
pub struct PublishGate<M> {
    requested: u64,
    done: u64,
    held: Option<(u64, M)>,
    /// The ticket of the last save that failed: a message waiting for it is
    /// dropped, never published (disk full, read-only: issue 20).
    failed: Option<u64>,
}

impl<M> Default for PublishGate<M> {
    fn default() -> Self {
        Self {
            requested: 0,
            done: 0,
            held: None,
            failed: None,
        }
    }
}

impl<M> PublishGate<M> {
    /// A save was requested with this ticket.
    pub fn save_requested(&mut self, ticket: u64) {
        self.requested = self.requested.max(ticket);
    }

    /// A save with this ticket finished (all earlier tickets are finished too).
    pub fn save_done(&mut self, ticket: u64) {
        self.done = self.done.max(ticket);
    }

    /// A save with this ticket failed (after [`save_done`](Self::save_done)):
    /// the message waiting for it will not be published.
    pub fn save_failed(&mut self, ticket: u64) {
        self.failed = Some(self.failed.map_or(ticket, |f| f.max(ticket)));
        // Every request up to `ticket` is answered by this failure (superseded).
        if self.held.as_ref().is_some_and(|(t, _)| *t <= ticket) {
            self.held = None;
        }
    }

    /// `message` is to be published once the newest save requested so far is
    /// done — unless that save failed: then it is dropped (what could not be
    /// saved is not published).
    pub fn publish(&mut self, message: M) {
        if self.requested > 0 && self.failed == Some(self.requested) {
            self.held = None;
            return;
        }
        self.held = Some((self.requested, message));
    }

    /// The held message, if its save is done (and succeeded).
    pub fn release(&mut self) -> Option<M> {
        match &self.held {
            Some((ticket, _)) if *ticket <= self.done => self.held.take().map(|(_, m)| m),
            _ => None,
        }
    }

    /// Whether a save requested has not finished yet.
    pub fn saving(&self) -> bool {
        self.done < self.requested
    }

    /// Whether a message waits for its save.
    pub fn holding(&self) -> bool {
        self.held.is_some()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn what_could_not_be_saved_is_not_published() {
        let mut gate = super::PublishGate::default();
        // Revision 1: saved, then published.
        gate.save_requested(1);
        gate.publish("r1");
        gate.save_done(1);
        assert_eq!(gate.release(), Some("r1"));
        // Revision 2: its save fails (disk full): dropped, whenever asked.
        gate.save_requested(2);
        gate.publish("r2");
        gate.save_done(2);
        gate.save_failed(2);
        assert_eq!(gate.release(), None);
        gate.publish("r2 again");
        assert_eq!(gate.release(), None);
        // Revision 3: the disk has room again.
        gate.save_requested(3);
        gate.publish("r3");
        gate.save_done(3);
        assert_eq!(gate.release(), Some("r3"));
    }

    use super::*;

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
    fn a_model_learned_without_merging_resumes_with_it_and_other_rest_values_do_not() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.json");
        let s = Settings::default();
        let rest = s
            .learner
            .rest()
            .expect("rest-aware learning is the default");
        assert!(rest.merge, "merging is the default");
        let mut unmerged = s.clone();
        unmerged.learner = s.learner.with_rest(hsmm::RestParams {
            merge: false,
            ..rest
        });
        save_atomic(&path, &model(&unmerged).to_json()).unwrap();
        assert!(load(&path, &s).unwrap().is_some());
        let mut other = s.clone();
        other.learner = s.learner.with_rest(hsmm::RestParams {
            lambda: rest.lambda * 2.0,
            ..rest
        });
        let e = load(&path, &other).unwrap_err();
        assert!(e.to_string().contains("rest"), "{e}");
        // A model learned without progress-aware assignment (a file of before it
        // existed) has no progress means: refused at the default progress_beta.
        assert!(rest.progress(), "progress-aware assignment is the default");
        let mut before = s.clone();
        before.learner = s.learner.with_rest(hsmm::RestParams {
            progress_beta: 0.0,
            ..rest
        });
        save_atomic(&path, &model(&before).to_json()).unwrap();
        let e = load(&path, &s).unwrap_err();
        assert!(e.to_string().contains("progress_beta 0"), "{e}");
        assert!(load(&path, &before).unwrap().is_some());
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
    fn saver_writes_the_newest_and_answers_every_ticket() {
        use std::sync::mpsc;
        let s = Settings::default();
        let base = model(&s);
        let at = |revision| {
            let mut m = base.clone();
            m.revision = revision;
            Box::new(m)
        };
        // The first write blocks until released, so the next requests queue up.
        let (release, gate) = mpsc::channel::<()>();
        let (written_tx, written) = mpsc::channel::<u64>();
        let (done_tx, done) = mpsc::channel::<SaveDone>();
        let mut first = true;
        let saver = Saver::spawn_with(
            move |m: &Model| {
                if std::mem::take(&mut first) {
                    gate.recv().unwrap();
                }
                written_tx.send(m.revision).unwrap();
                if m.revision == 4 {
                    return Err(io::Error::other("disk full"));
                }
                Ok(())
            },
            move |d| done_tx.send(d).unwrap(),
        )
        .unwrap();
        let mut gate_of = PublishGate::default();
        let t1 = saver.request(at(1));
        gate_of.save_requested(t1);
        gate_of.publish("rev 1");
        // Wait until the first write has started (it took the queued job).
        while saver.queue.0.lock().unwrap().next.is_some() {
            std::thread::yield_now();
        }
        for revision in 2..=3 {
            gate_of.save_requested(saver.request(at(revision)));
        }
        gate_of.publish("rev 3");
        assert!(gate_of.release().is_none(), "published before its save");
        release.send(()).unwrap();
        let d1 = done.recv().unwrap();
        assert_eq!((d1.ticket, d1.revision), (1, 1));
        assert!(d1.result.is_ok());
        gate_of.save_done(d1.ticket);
        // Revision 3 waits for its own save, not the one of revision 1.
        assert!(gate_of.release().is_none());
        let d3 = done.recv().unwrap();
        assert_eq!(
            (d3.ticket, d3.revision),
            (3, 3),
            "revision 2 was superseded"
        );
        gate_of.save_done(d3.ticket);
        assert_eq!(gate_of.release(), Some("rev 3"));
        assert!(!gate_of.saving() && !gate_of.holding());
        // A failed save is answered too, with the reason.
        let t4 = saver.request(at(4));
        let d4 = done.recv().unwrap();
        assert_eq!(d4.ticket, t4);
        assert_eq!(d4.result.unwrap_err(), "disk full");
        saver.finish();
        assert_eq!(written.try_iter().collect::<Vec<_>>(), vec![1, 3, 4]);
    }

    #[test]
    fn saver_writes_a_loadable_compact_file_and_finishes_the_queue() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.json");
        let s = Settings::default();
        let m = model(&s);
        let (done_tx, done) = std::sync::mpsc::channel();
        let saver = Saver::spawn(path.clone(), move |d| done_tx.send(d).unwrap()).unwrap();
        let mut last = m.clone();
        for revision in 1..=20 {
            last.revision = revision;
            saver.request(Box::new(last.clone()));
        }
        saver.finish();
        let answers: Vec<SaveDone> = done.try_iter().collect();
        assert_eq!(answers.last().map(|d| d.ticket), Some(20));
        assert!(answers.iter().all(|d| d.result.is_ok()));
        let text = fs::read_to_string(&path).unwrap();
        assert!(!text.contains('\n'), "compact JSON");
        assert_eq!(load(&path, &s).unwrap().unwrap(), last);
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
