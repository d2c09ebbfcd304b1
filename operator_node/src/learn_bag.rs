//! `~/learn_bag`: a recording (`ros2 bag record -s mcap`) learned on top of the
//! running node's model, as if its messages had arrived live.
//!
//! Three steps, the middle one long and off the node's loop:
//! 1. [`Job::new`] takes the session's settings and model at the call (refused
//!    while a demonstration is being learned);
//! 2. [`Job::learn_file`] (on a worker thread) reads the file, bounded by
//!    [`bag::MAX_FILE_BYTES`], and feeds its messages to a session *resumed
//!    from that model*, exactly as [`crate::replay::learn`] does — the same
//!    checks, resampling and demonstrations; the recorder's `log_time` is both
//!    of that session's clocks, so a recording of last month is not refused for
//!    its old stamps;
//! 3. [`OperatorSession::adopt`](crate::OperatorSession::adopt) makes the result
//!    the live model's next revision (saved, then published, as any), unless the
//!    live model changed meanwhile ([`Refused`]): the bag's demonstrations were
//!    learned on top of a revision that is no longer the newest, and learning
//!    them again on top of the new one is the caller's choice.

use std::path::{Path, PathBuf};

use hsmm::Model;
use thiserror::Error;

use crate::select::DropReason;
use crate::session::{OperatorSession, Start, Stats};
use crate::settings::Settings;

/// The live model a job learns on top of.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Base {
    /// Its id (`~/reset` changes it).
    pub model_id: String,
    /// Its revision at the call.
    pub revision: u64,
}

/// What a recording is learned with: the session's settings and model at the
/// call.
#[derive(Debug, Clone)]
pub struct Job {
    settings: Settings,
    start: Start,
    base: Base,
}

/// A recording learned on top of [`Learned::base`].
#[derive(Debug, Clone)]
pub struct Learned {
    /// The live model it was learned on top of.
    pub base: Base,
    /// The model after the recording: `base`'s revision and more.
    pub model: Model,
    /// The replay's counters (demonstrations, samples, drops of the recording).
    pub stats: Stats,
}

/// Why a recording was not learned. The live model is unchanged.
#[derive(Debug, Error)]
pub enum LearnBagError {
    /// No file is named.
    #[error(
        "no recording named: set it first, `ros2 param set <node> learn_bag.file /path/to/bag_0.mcap`"
    )]
    NoFile,
    /// The file could not be read, or is not a recording the node can learn
    /// from (the bag crate's error names the channel or the byte offset).
    #[error("{path}: {source}")]
    Bag {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: bag::BagError,
    },
    /// The learner refused the model or the settings (should not happen: the
    /// live session runs with both).
    #[error("cannot resume learning from the live model: {0}")]
    Learner(#[from] hsmm::LearnError),
    /// The recording holds no demonstration the node learns.
    #[error("{path}: nothing learned: {summary}")]
    NothingLearned {
        /// The file.
        path: PathBuf,
        /// What was read and dropped, and what to check.
        summary: String,
    },
}

/// Why the node does not learn a recording now, or does not take what was
/// learned from one.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum Refused {
    /// A live demonstration is being learned.
    #[error("a demonstration is being recorded: stop it first")]
    Demonstration,
    /// `~/reset` gave the live model a new id meanwhile.
    #[error("the model was reset while the recording was learned (model {from} is now {to}): call again")]
    Reset {
        /// The id the recording was learned on.
        from: String,
        /// The id now.
        to: String,
    },
    /// Live demonstrations changed the model meanwhile.
    #[error(
        "live demonstrations changed the model while the recording was learned (revision {from} \
         is now {to}): the recording was learned on top of an old revision and is not taken; call again"
    )]
    Changed {
        /// The revision the recording was learned on.
        from: u64,
        /// The revision now.
        to: u64,
    },
    /// The learned model could not be taken (should not happen).
    #[error("the learned model cannot be taken: {0}")]
    Learner(String),
}

impl Job {
    /// A job on top of `session`'s model now.
    ///
    /// # Errors
    /// [`Refused::Demonstration`] while a demonstration is being learned.
    pub fn new(session: &OperatorSession) -> Result<Job, Refused> {
        if session.in_demonstration() {
            return Err(Refused::Demonstration);
        }
        let base = Base {
            model_id: session.model_id().to_string(),
            revision: session.revision(),
        };
        let start = match session.model() {
            Some(model) => Start::Resume(Box::new(model)),
            None => Start::Fresh {
                model_id: base.model_id.clone(),
            },
        };
        Ok(Job {
            settings: session.settings().clone(),
            start,
            base,
        })
    }

    /// The live model it learns on top of.
    pub fn base(&self) -> &Base {
        &self.base
    }

    /// Learns the recording at `path` (the topics of
    /// [`Settings::learn_bag`](crate::Settings)); `None`: no file named.
    ///
    /// # Errors
    /// [`LearnBagError`]: the first problem, nothing learned.
    pub fn learn_file(self, path: Option<&Path>) -> Result<Learned, LearnBagError> {
        let path = path.ok_or(LearnBagError::NoFile)?;
        let events = bag::read_file(path, &self.settings.learn_bag.topics).map_err(|source| {
            LearnBagError::Bag {
                path: path.to_path_buf(),
                source,
            }
        })?;
        self.learn_events(path, &events)
    }

    /// Learns `events` (read from `path`, named in errors).
    ///
    /// # Errors
    /// [`LearnBagError::Learner`], [`LearnBagError::NothingLearned`].
    pub fn learn_events(
        self,
        path: &Path,
        events: &[bag::Event],
    ) -> Result<Learned, LearnBagError> {
        let replayed = crate::replay::learn(self.settings, self.start, events)?;
        let s = replayed.stats;
        match replayed.model {
            Some(model) if s.demonstrations > 0 && model.revision > self.base.revision => {
                Ok(Learned {
                    base: self.base,
                    model,
                    stats: s,
                })
            }
            _ => Err(LearnBagError::NothingLearned {
                path: path.to_path_buf(),
                summary: nothing_learned(&s, events.len()),
            }),
        }
    }
}

/// What a recording that taught nothing held, and what to check.
fn nothing_learned(s: &Stats, messages: usize) -> String {
    let dropped: u64 = s.dropped.iter().sum();
    let mut text = format!(
        "{messages} messages read: {} joint states accepted, {dropped} dropped",
        s.joint_states
    );
    let reasons: Vec<String> = DropReason::ALL
        .iter()
        .filter(|r| s.dropped(**r) > 0)
        .map(|r| format!("{}: {r}", s.dropped(*r)))
        .collect();
    if !reasons.is_empty() {
        text.push_str(&format!(" ({})", reasons.join("; ")));
    }
    text.push_str(&format!(
        ", {} recording messages, {} trajectories ({} rejected)",
        s.recording_messages, s.trajectories, s.trajectories_rejected
    ));
    text.push_str(if s.dropped(DropReason::MissingJoint) > 0 {
        ": are the recorded joints the node's `joints`?"
    } else if s.joint_states == 0 {
        ": is learn_bag.joint_states_topic the recording's joint-state topic?"
    } else {
        ": no demonstration (is learn_bag.recording_topic the recording's gate, or \
         segmentation.enabled?)"
    });
    text
}
