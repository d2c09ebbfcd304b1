//! ROS 2 recordings read for learning: an MCAP file (rosbag2's default storage
//! since Iron) with CDR messages, turned into the timed, typed messages the
//! operator node would have received live.
//!
//! # Layout
//! - [`mod@read`]: the whole file checked and decoded, or an error naming the
//!   channel or the byte offset of what is wrong; nothing half-read. Files are
//!   bounded ([`MAX_FILE_BYTES`]) before they are read.
//!
//! # What is read
//! Three topics, each optional but the joint states
//! ([`Topics`]): `sensor_msgs/msg/JointState`, the recording gate
//! `std_msgs/msg/Bool`, whole demonstrations `trajectory_msgs/msg/JointTrajectory`.
//! A channel on one of them must declare the schema rosbag2 writes (`ros2msg`
//! encoding, that type name) and `cdr` messages; other topics are skipped
//! unread. Every chunk's CRC and the data section's CRC are checked when the file
//! has them (rosbag2 and the Python writer do). Messages come out in the order of
//! their `log_time` (the recorder's receive time, as `ros2 bag play` replays
//! them), ties in file order.
//!
//! # Source
//! MCAP format: <https://mcap.dev/spec> (records, chunks, CRCs); read with the
//! `mcap` crate of Foxglove (the format's authors).

pub mod read;

pub use read::{read, read_file, BagError, Event, Payload, Topics, MAX_FILE_BYTES};
