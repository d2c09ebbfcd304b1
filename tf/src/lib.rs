//! A tf buffer of our own: the transforms ROS 2 publishes on `/tf` (dynamic) and
//! `/tf_static` (static) between named frames, and the pose of any frame in any
//! other at a stamp, through the chain of transforms that joins them.
//!
//! Pure: no DDS, no clock. Stamps are nanoseconds ([`Stamp`], the
//! `builtin_interfaces/Time` of the transform converted at the edge, e.g. by
//! `msgs::tf`); every call that depends on time takes it.
//!
//! # Semantics (tf2's, where tf2 has one)
//! - A transform is *parent → child*: the pose of the child frame in the parent
//!   frame; a point `p_c` of the child is `R p_c + t` in the parent
//!   (`geometry_msgs/TransformStamped`).
//! - Frames form a forest: each frame has at most one parent. A transform that
//!   would give a frame a second parent, or close a loop, is refused (tf2 would
//!   silently re-parent, and a loop would make lookups diverge).
//! - A child is static (`/tf_static`, time-independent, a newer value replaces it)
//!   or dynamic (`/tf`, a stamped history), never both.
//! - [`TfBuffer::lookup`] gives `T_target_source` at a stamp: within a dynamic
//!   link's history it interpolates (translation linearly, rotation by slerp, as
//!   tf2); **never extrapolates**: before the oldest sample is an error; after the
//!   newest, the newest is used only if it is at most `max_age` old at the
//!   stamp (a perception node publishes a panel at a few hertz; a control tick asks
//!   for "now"), else the link is stale.
//! - Bounded memory: at most [`BufferSettings::max_frames`] frames, and per dynamic
//!   frame at most [`BufferSettings::max_history`] samples spanning at most
//!   [`BufferSettings::cache_time`] (tf2's default: 10 s).
//!
//! ```
//! use tf::{BufferSettings, TfBuffer, Transform, SECOND};
//! let mut tf = TfBuffer::new(BufferSettings::default()).unwrap();
//! tf.insert_static(Transform::new("base", "camera", 0, [0.1, 0.0, 0.5], [0.0, 0.0, 0.0, 1.0]))
//!     .unwrap();
//! tf.insert(Transform::new("camera", "panel", 0, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]))
//!     .unwrap();
//! tf.insert(Transform::new("camera", "panel", SECOND, [0.0, 0.2, 1.0], [0.0, 0.0, 0.0, 1.0]))
//!     .unwrap();
//! let pose = tf.lookup("base", "panel", SECOND / 2, 0).unwrap();
//! assert!((pose.translation.vector - nalgebra::Vector3::new(0.1, 0.1, 1.5)).norm() < 1e-12);
//! ```

use std::collections::{HashMap, VecDeque};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

/// Nanoseconds (a ROS `builtin_interfaces/Time` as `sec·10⁹ + nanosec`).
pub type Stamp = i64;

/// One second in [`Stamp`] units.
pub const SECOND: Stamp = 1_000_000_000;

/// tf2's tolerance on a quaternion's norm: `|‖q‖² − 1| ≤ 0.01` is accepted (and
/// normalised), anything farther is refused (`BufferCore::setTransform`).
pub const QUATERNION_TOLERANCE: f64 = 0.01;

/// One `geometry_msgs/TransformStamped`: the pose of `child` in `parent` at `stamp`.
#[derive(Debug, Clone, PartialEq)]
pub struct Transform {
    /// The parent frame (`header.frame_id`).
    pub parent: String,
    /// The child frame (`child_frame_id`).
    pub child: String,
    /// When it holds (`header.stamp`); ignored for a static transform.
    pub stamp: Stamp,
    /// Origin of the child in the parent, metres.
    pub translation: [f64; 3],
    /// Orientation of the child in the parent, `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

impl Transform {
    /// A transform from its parts (not yet checked: [`TfBuffer::insert`] does).
    pub fn new(
        parent: impl Into<String>,
        child: impl Into<String>,
        stamp: Stamp,
        translation: [f64; 3],
        rotation: [f64; 4],
    ) -> Self {
        Transform {
            parent: parent.into(),
            child: child.into(),
            stamp,
            translation,
            rotation,
        }
    }

    /// A transform of the pose `pose` (child in parent).
    pub fn from_isometry(
        parent: impl Into<String>,
        child: impl Into<String>,
        stamp: Stamp,
        pose: &Isometry3<f64>,
    ) -> Self {
        let t = pose.translation.vector;
        let q = pose.rotation.quaternion().coords; // [i, j, k, w]
        Transform::new(parent, child, stamp, [t.x, t.y, t.z], [q.x, q.y, q.z, q.w])
    }
}

/// Limits of a [`TfBuffer`], checked once by [`TfBuffer::new`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BufferSettings {
    /// Span of a dynamic frame's history: samples older than the newest by more
    /// than this are dropped, and an insert older than that is refused. tf2: 10 s.
    pub cache_time: Stamp,
    /// Samples kept per dynamic frame (the oldest go first).
    pub max_history: usize,
    /// Frames the buffer knows at most (a new frame beyond it is refused).
    pub max_frames: usize,
}

impl Default for BufferSettings {
    /// 10 s of history (tf2's default), at most 1 000 samples per frame (100 Hz
    /// for 10 s) and 256 frames.
    fn default() -> Self {
        BufferSettings {
            cache_time: 10 * SECOND,
            max_history: 1000,
            max_frames: 256,
        }
    }
}

/// What is wrong with a transform or a lookup; each names the frame.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TfError {
    /// A setting of [`BufferSettings`] is zero or negative.
    #[error("tf buffer setting {name} must be positive (got {value})")]
    BadSettings {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: i64,
    },
    /// A frame name is empty (or the parent and child are the same frame).
    #[error("transform {parent:?} -> {child:?}: {reason}")]
    BadName {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// A translation or rotation component is NaN or infinite.
    #[error("transform {parent} -> {child}: {what} is not finite ({value})")]
    NotFinite {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
        /// Which component (e.g. `translation.y`).
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// The rotation is not a unit quaternion (`|‖q‖² − 1| > 0.01`, tf2's test).
    #[error(
        "transform {parent} -> {child}: rotation is not a unit quaternion (norm {norm}); \
         publish a normalised [x, y, z, w]"
    )]
    NotUnitQuaternion {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
        /// `‖q‖`.
        norm: f64,
    },
    /// The child already has another parent.
    #[error("frame {child} already has parent {existing}; a transform from {parent} is refused (a frame has one parent)")]
    TwoParents {
        /// The child frame.
        child: String,
        /// Its parent so far.
        existing: String,
        /// The parent the refused transform names.
        parent: String,
    },
    /// The transform would close a loop: the parent is already below the child.
    #[error(
        "transform {parent} -> {child} would close a loop ({child} is an ancestor of {parent})"
    )]
    Loop {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
    },
    /// A child came on `/tf_static` and on `/tf`.
    #[error("frame {child} is {existing}; a {refused} transform of it is refused")]
    StaticAndDynamic {
        /// The child frame.
        child: String,
        /// `"static"` or `"dynamic"`: what it is.
        existing: &'static str,
        /// What the refused transform was.
        refused: &'static str,
    },
    /// A dynamic transform older than the frame's history keeps.
    #[error("transform {parent} -> {child} at {stamp} ns is older than the history kept (newest {newest} ns, cache time {cache_time} ns)")]
    TooOld {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
        /// Its stamp.
        stamp: Stamp,
        /// The newest stamp of the frame.
        newest: Stamp,
        /// [`BufferSettings::cache_time`].
        cache_time: Stamp,
    },
    /// The buffer has [`BufferSettings::max_frames`] frames already.
    #[error("tf buffer full ({max} frames): frame {frame} refused")]
    TooManyFrames {
        /// The new frame.
        frame: String,
        /// The cap.
        max: usize,
    },
    /// A lookup names a frame no transform has mentioned.
    #[error("frame {0} is unknown (no transform names it yet)")]
    UnknownFrame(String),
    /// The two frames are in different trees.
    #[error("frames {target} and {source_frame} are not connected by any chain of transforms")]
    NotConnected {
        /// The target frame.
        target: String,
        /// The source frame.
        source_frame: String,
    },
    /// A dynamic link's newest sample is older than `max_age` at the stamp asked:
    /// using it would extrapolate.
    #[error("transform {parent} -> {child} is stale: newest at {newest} ns, asked at {stamp} ns, more than {max_age} ns later")]
    Stale {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
        /// The newest sample's stamp.
        newest: Stamp,
        /// The stamp asked.
        stamp: Stamp,
        /// The age allowed.
        max_age: Stamp,
    },
    /// The stamp asked is before a dynamic link's oldest sample (extrapolation
    /// into the past).
    #[error("transform {parent} -> {child} asked at {stamp} ns, before its oldest sample ({oldest} ns): extrapolation refused")]
    BeforeHistory {
        /// The parent frame.
        parent: String,
        /// The child frame.
        child: String,
        /// The oldest sample's stamp.
        oldest: Stamp,
        /// The stamp asked.
        stamp: Stamp,
    },
}

/// A checked rigid transform at a stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    stamp: Stamp,
    translation: Vector3<f64>,
    rotation: UnitQuaternion<f64>,
}

impl Sample {
    fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.translation), self.rotation)
    }
}

/// How a child hangs from its parent.
#[derive(Debug, Clone)]
enum Link {
    Static(Sample),
    /// Sorted by stamp, no two equal.
    Dynamic(VecDeque<Sample>),
}

#[derive(Debug, Clone)]
struct Edge {
    parent: String,
    link: Link,
}

/// The buffer: every frame's link to its parent.
#[derive(Debug, Clone)]
pub struct TfBuffer {
    settings: BufferSettings,
    /// child → its link to the parent.
    edges: HashMap<String, Edge>,
    /// Every frame named so far (parents included); `edges` ⊆ this.
    frames: std::collections::HashSet<String>,
}

impl TfBuffer {
    /// An empty buffer.
    ///
    /// # Errors
    /// [`TfError::BadSettings`] when a limit is not positive.
    pub fn new(settings: BufferSettings) -> Result<Self, TfError> {
        for (name, value) in [
            ("cache_time", settings.cache_time),
            ("max_history", settings.max_history as i64),
            ("max_frames", settings.max_frames as i64),
        ] {
            if value <= 0 {
                return Err(TfError::BadSettings { name, value });
            }
        }
        Ok(TfBuffer {
            settings,
            edges: HashMap::new(),
            frames: Default::default(),
        })
    }

    /// The limits.
    pub fn settings(&self) -> BufferSettings {
        self.settings
    }

    /// Whether a transform has named `frame`.
    pub fn has_frame(&self, frame: &str) -> bool {
        self.frames.contains(frame)
    }

    /// How many frames the buffer knows.
    pub fn frame_count(&self) -> usize {
        self.frames.len()
    }

    /// The parent of `frame`, if it has one.
    pub fn parent(&self, frame: &str) -> Option<&str> {
        self.edges.get(frame).map(|e| e.parent.as_str())
    }

    /// Samples held for `frame`'s link to its parent (1 for a static link, 0 for
    /// a root or unknown frame).
    pub fn history_len(&self, frame: &str) -> usize {
        match self.edges.get(frame).map(|e| &e.link) {
            None => 0,
            Some(Link::Static(_)) => 1,
            Some(Link::Dynamic(h)) => h.len(),
        }
    }

    /// Adds a dynamic transform (`/tf`). A sample at a stamp already held
    /// replaces it; samples may come out of order within the cache time.
    ///
    /// # Errors
    /// Every [`TfError`] of a transform (names, NaN, quaternion, second parent,
    /// loop, static frame, too old, buffer full); the buffer is then unchanged.
    pub fn insert(&mut self, t: Transform) -> Result<(), TfError> {
        self.insert_as(t, false)
    }

    /// Adds or replaces a static transform (`/tf_static`); its stamp is ignored.
    ///
    /// # Errors
    /// As [`TfBuffer::insert`].
    pub fn insert_static(&mut self, t: Transform) -> Result<(), TfError> {
        self.insert_as(t, true)
    }

    fn insert_as(&mut self, t: Transform, is_static: bool) -> Result<(), TfError> {
        let sample = check(&t)?;
        let kind = |s: bool| if s { "static" } else { "dynamic" };
        if let Some(edge) = self.edges.get(&t.child) {
            if edge.parent != t.parent {
                return Err(TfError::TwoParents {
                    child: t.child,
                    existing: edge.parent.clone(),
                    parent: t.parent,
                });
            }
            let existing_static = matches!(edge.link, Link::Static(_));
            if existing_static != is_static {
                return Err(TfError::StaticAndDynamic {
                    child: t.child,
                    existing: kind(existing_static),
                    refused: kind(is_static),
                });
            }
        } else {
            // A new edge: no loop (the child must not be an ancestor of the parent).
            let mut frame = t.parent.as_str();
            loop {
                if frame == t.child {
                    return Err(TfError::Loop {
                        parent: t.parent,
                        child: t.child,
                    });
                }
                match self.edges.get(frame) {
                    Some(e) => frame = &e.parent,
                    None => break,
                }
            }
            let new = [&t.parent, &t.child]
                .into_iter()
                .filter(|f| !self.frames.contains(f.as_str()))
                .count();
            if self.frames.len() + new > self.settings.max_frames {
                let frame = if self.frames.contains(&t.parent) {
                    t.child.clone()
                } else {
                    t.parent.clone()
                };
                return Err(TfError::TooManyFrames {
                    frame,
                    max: self.settings.max_frames,
                });
            }
        }
        let settings = self.settings;
        match self.edges.get_mut(&t.child) {
            Some(Edge {
                link: Link::Static(s),
                ..
            }) => *s = sample,
            Some(Edge {
                link: Link::Dynamic(history),
                ..
            }) => {
                let newest = history.back().map_or(sample.stamp, |s| s.stamp);
                if sample.stamp < newest.saturating_sub(settings.cache_time) {
                    return Err(TfError::TooOld {
                        parent: t.parent,
                        child: t.child,
                        stamp: sample.stamp,
                        newest,
                        cache_time: settings.cache_time,
                    });
                }
                let at = history.partition_point(|s| s.stamp < sample.stamp);
                if history.get(at).is_some_and(|s| s.stamp == sample.stamp) {
                    history[at] = sample;
                } else {
                    history.insert(at, sample);
                }
                let newest = history.back().expect("just inserted").stamp;
                while history.len() > settings.max_history
                    || history
                        .front()
                        .is_some_and(|s| s.stamp < newest.saturating_sub(settings.cache_time))
                {
                    history.pop_front();
                }
            }
            None => {
                self.frames.insert(t.parent.clone());
                self.frames.insert(t.child.clone());
                let link = if is_static {
                    Link::Static(sample)
                } else {
                    Link::Dynamic(VecDeque::from([sample]))
                };
                self.edges.insert(
                    t.child,
                    Edge {
                        parent: t.parent,
                        link,
                    },
                );
            }
        }
        Ok(())
    }

    /// `T_target_source` at `stamp`: the pose of `source` in `target`, so that a
    /// point `p` of `source` is `T · p` in `target` (tf2's
    /// `lookupTransform(target, source, time)`). Each dynamic link on the chain
    /// is interpolated at `stamp`, or held at its newest sample if that is at most
    /// `max_age` older than `stamp`.
    ///
    /// # Errors
    /// [`TfError::UnknownFrame`], [`TfError::NotConnected`], [`TfError::Stale`],
    /// [`TfError::BeforeHistory`], naming the frame or link at fault.
    pub fn lookup(
        &self,
        target: &str,
        source: &str,
        stamp: Stamp,
        max_age: Stamp,
    ) -> Result<Isometry3<f64>, TfError> {
        for f in [target, source] {
            if !self.frames.contains(f) {
                return Err(TfError::UnknownFrame(f.to_string()));
            }
        }
        let up_source = self.ancestors(source);
        let up_target = self.ancestors(target);
        // The lowest common ancestor: the first frame of the source's chain that
        // the target's chain contains.
        let common = up_source
            .iter()
            .position(|f| up_target.contains(f))
            .ok_or_else(|| TfError::NotConnected {
                target: target.to_string(),
                source_frame: source.to_string(),
            })?;
        let common_frame = up_source[common];
        let common_in_target = up_target
            .iter()
            .position(|f| *f == common_frame)
            .expect("the common frame is on both chains");
        // T_common_source = T_common_f1 · … · T_parent(source)_source.
        let mut common_source = Isometry3::identity();
        for f in up_source[..common].iter() {
            common_source = self.link_at(f, stamp, max_age)? * common_source;
        }
        let mut common_target = Isometry3::identity();
        for f in up_target[..common_in_target].iter() {
            common_target = self.link_at(f, stamp, max_age)? * common_target;
        }
        Ok(common_target.inverse() * common_source)
    }

    /// `frame`, its parent, its grandparent, … to its root.
    fn ancestors<'a>(&'a self, frame: &'a str) -> Vec<&'a str> {
        let mut out = vec![frame];
        let mut f = frame;
        while let Some(e) = self.edges.get(f) {
            f = &e.parent;
            out.push(f);
        }
        out
    }

    /// The pose of `child` in its parent at `stamp`.
    fn link_at(
        &self,
        child: &str,
        stamp: Stamp,
        max_age: Stamp,
    ) -> Result<Isometry3<f64>, TfError> {
        let edge = &self.edges[child];
        let history = match &edge.link {
            Link::Static(s) => return Ok(s.isometry()),
            Link::Dynamic(h) => h,
        };
        let oldest = history.front().expect("a dynamic link holds a sample");
        let newest = history.back().expect("a dynamic link holds a sample");
        if stamp >= newest.stamp {
            if stamp - newest.stamp > max_age {
                return Err(TfError::Stale {
                    parent: edge.parent.clone(),
                    child: child.to_string(),
                    newest: newest.stamp,
                    stamp,
                    max_age,
                });
            }
            return Ok(newest.isometry());
        }
        if stamp < oldest.stamp {
            return Err(TfError::BeforeHistory {
                parent: edge.parent.clone(),
                child: child.to_string(),
                oldest: oldest.stamp,
                stamp,
            });
        }
        // oldest ≤ stamp < newest: the two samples around it.
        let after = history.partition_point(|s| s.stamp <= stamp);
        let (a, b) = (&history[after - 1], &history[after]);
        if a.stamp == stamp {
            return Ok(a.isometry());
        }
        let s = (stamp - a.stamp) as f64 / (b.stamp - a.stamp) as f64;
        let translation = a.translation.lerp(&b.translation, s);
        // Shortest-path slerp; two equal rotations (no arc to follow) stay put.
        let rotation = a
            .rotation
            .try_slerp(&b.rotation, s, 1e-12)
            .unwrap_or(a.rotation);
        Ok(Isometry3::from_parts(
            Translation3::from(translation),
            rotation,
        ))
    }
}

/// Names, finiteness and the quaternion of one transform; the checked sample.
fn check(t: &Transform) -> Result<Sample, TfError> {
    let bad_name = |reason| TfError::BadName {
        parent: t.parent.clone(),
        child: t.child.clone(),
        reason,
    };
    if t.parent.is_empty() {
        return Err(bad_name("the parent frame (header.frame_id) is empty"));
    }
    if t.child.is_empty() {
        return Err(bad_name("the child frame (child_frame_id) is empty"));
    }
    if t.parent == t.child {
        return Err(bad_name("a frame cannot be its own parent"));
    }
    const WHAT: [&str; 7] = [
        "translation.x",
        "translation.y",
        "translation.z",
        "rotation.x",
        "rotation.y",
        "rotation.z",
        "rotation.w",
    ];
    for (what, &value) in WHAT.iter().zip(t.translation.iter().chain(&t.rotation)) {
        if !value.is_finite() {
            return Err(TfError::NotFinite {
                parent: t.parent.clone(),
                child: t.child.clone(),
                what,
                value,
            });
        }
    }
    let [x, y, z, w] = t.rotation;
    let q = Quaternion::new(w, x, y, z);
    let norm2 = q.norm_squared();
    if (norm2 - 1.0).abs() > QUATERNION_TOLERANCE {
        return Err(TfError::NotUnitQuaternion {
            parent: t.parent.clone(),
            child: t.child.clone(),
            norm: norm2.sqrt(),
        });
    }
    Ok(Sample {
        stamp: t.stamp,
        translation: Vector3::from(t.translation),
        rotation: UnitQuaternion::from_quaternion(q),
    })
}
