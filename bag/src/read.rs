//! [`read`]: an MCAP file into [`Event`]s.
//!
//! The file is walked record by record from its start, so every error can name
//! the offset of the record (and, inside a chunk, the chunk's offset) that is
//! bad: a file that ends early (a recorder killed, a copy cut short), a length
//! that runs past the end, a CRC that does not match, a channel without its
//! schema or with another encoding, a message that does not decode as its type.

use std::collections::HashMap;
use std::path::Path;

use mcap::records::{op, Record};
use mcap::McapError;
use msgs::{Bool, JointState, JointTrajectory, RosMessage};
use thiserror::Error;

/// The topics to read (ROS 2 names, as in `ros2 bag info`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// `sensor_msgs/msg/JointState` of the operator arm. Required: a bag without
    /// it is refused.
    pub joint_states: String,
    /// `std_msgs/msg/Bool` recording gate; `None`: not read.
    pub recording: Option<String>,
    /// `trajectory_msgs/msg/JointTrajectory` demonstrations; `None`: not read.
    pub demonstration: Option<String>,
}

/// A message of the recording.
#[derive(Debug, Clone, PartialEq)]
pub enum Payload {
    /// On [`Topics::joint_states`].
    JointState(JointState),
    /// On [`Topics::recording`].
    Recording(bool),
    /// On [`Topics::demonstration`].
    Trajectory(JointTrajectory),
}

/// A message with the recorder's times.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// When the recorder received it, ns since the epoch (MCAP `log_time`).
    pub log_time: u64,
    /// When it was published, ns (MCAP `publish_time`; rosbag2 writes the
    /// receive time again when the middleware gives none).
    pub publish_time: u64,
    /// The message.
    pub payload: Payload,
}

/// Why a recording was refused. Nothing of it is learned.
#[derive(Debug, Error)]
pub enum BagError {
    /// The file does not start with MCAP's magic bytes.
    #[error("not an MCAP file (no MCAP magic at offset 0); record with `ros2 bag record -s mcap`")]
    NotMcap,
    /// The file ends inside a record, or before its footer and closing magic.
    #[error("truncated at offset {offset}: {what}")]
    Truncated {
        /// Byte offset of the record that is cut (or of the end).
        offset: u64,
        /// What is missing.
        what: String,
    },
    /// A record that does not parse.
    #[error("corrupt record (opcode {opcode:#04x}) at offset {offset}: {source}")]
    Corrupt {
        /// Byte offset of the record (of its chunk, for a record in one).
        offset: u64,
        /// Its opcode.
        opcode: u8,
        /// The parser's error.
        source: McapError,
    },
    /// A CRC that does not match: the bytes were damaged.
    #[error(
        "CRC error in the {what} at offset {offset}: stored {saved:08x}, computed {calculated:08x}"
    )]
    Crc {
        /// `chunk` or `data section`.
        what: &'static str,
        /// Byte offset of the chunk (0 for the data section).
        offset: u64,
        /// The CRC in the file.
        saved: u32,
        /// The CRC of the bytes.
        calculated: u32,
    },
    /// A channel of a topic to read that has no schema.
    #[error("channel {channel} ({topic}) has no schema (schema id {schema_id}); expected {expected} in ros2msg")]
    MissingSchema {
        /// MCAP channel id.
        channel: u16,
        /// Its topic.
        topic: String,
        /// The schema id it names (0: none).
        schema_id: u16,
        /// The type the topic should have.
        expected: String,
    },
    /// A channel of a topic to read with another message or schema encoding.
    #[error("channel {channel} ({topic}): {field} is {found:?}, expected {expected:?}")]
    WrongEncoding {
        /// MCAP channel id.
        channel: u16,
        /// Its topic.
        topic: String,
        /// `message encoding` or `schema encoding`.
        field: &'static str,
        /// What the file says.
        found: String,
        /// What is read (`cdr`, `ros2msg`).
        expected: &'static str,
    },
    /// A channel of a topic to read with another type.
    #[error("channel {channel} ({topic}) has type {found}, expected {expected}")]
    WrongType {
        /// MCAP channel id.
        channel: u16,
        /// Its topic.
        topic: String,
        /// The schema's name.
        found: String,
        /// The type the topic should have.
        expected: String,
    },
    /// A message that names a channel the file never defined.
    #[error("message at offset {offset} names channel {channel}, which no channel record defines")]
    UnknownChannel {
        /// Byte offset of the message (of its chunk, inside one).
        offset: u64,
        /// The channel id.
        channel: u16,
    },
    /// A message that does not decode as its type.
    #[error("message {sequence} of channel {channel} ({topic}) at offset {offset} does not decode: {source}")]
    Decode {
        /// MCAP channel id.
        channel: u16,
        /// Its topic.
        topic: String,
        /// Byte offset of the message (of its chunk, inside one).
        offset: u64,
        /// Its sequence number.
        sequence: u32,
        /// The CDR decoder's error.
        source: msgs::WireError,
    },
    /// The file could not be opened or read (the I/O error in the message, not
    /// as a source: said once).
    #[error("cannot read the file: {0}")]
    Io(std::io::Error),
    /// The file is larger than [`MAX_FILE_BYTES`]: it is read into memory whole.
    #[error(
        "the file has {size} bytes, more than the {max} read at most; split the recording \
         (`ros2 bag record --max-bag-size`) or cut it (`ros2 bag convert`)"
    )]
    TooLarge {
        /// The file's size.
        size: u64,
        /// The bound.
        max: u64,
    },
    /// No channel of the joint-state topic.
    #[error("no channel of {topic} in the recording (its topics: {available})")]
    NoJointStates {
        /// The topic looked for.
        topic: String,
        /// The topics the file has.
        available: String,
    },
}

/// Which of the topics a channel is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    JointStates,
    Recording,
    Demonstration,
}

struct Channel {
    topic: String,
    role: Option<Role>,
}

struct Walker<'t> {
    topics: &'t Topics,
    /// Schema id → (name, encoding).
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, Channel>,
    events: Vec<Event>,
}

fn crc_error(e: &McapError, offset: u64) -> Option<BagError> {
    match *e {
        McapError::BadChunkCrc { saved, calculated } => Some(BagError::Crc {
            what: "chunk",
            offset,
            saved,
            calculated,
        }),
        _ => None,
    }
}

impl Walker<'_> {
    fn role(&self, topic: &str) -> Option<Role> {
        if topic == self.topics.joint_states {
            Some(Role::JointStates)
        } else if self.topics.recording.as_deref() == Some(topic) {
            Some(Role::Recording)
        } else if self.topics.demonstration.as_deref() == Some(topic) {
            Some(Role::Demonstration)
        } else {
            None
        }
    }

    fn record(&mut self, record: Record<'_>, offset: u64) -> Result<(), BagError> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                let role = self.role(&c.topic);
                if let Some(role) = role {
                    let expected = match role {
                        Role::JointStates => JointState::ros_name(),
                        Role::Recording => Bool::ros_name(),
                        Role::Demonstration => JointTrajectory::ros_name(),
                    };
                    let Some((name, encoding)) = self.schemas.get(&c.schema_id) else {
                        return Err(BagError::MissingSchema {
                            channel: c.id,
                            topic: c.topic,
                            schema_id: c.schema_id,
                            expected,
                        });
                    };
                    if c.message_encoding != "cdr" {
                        return Err(BagError::WrongEncoding {
                            channel: c.id,
                            topic: c.topic,
                            field: "message encoding",
                            found: c.message_encoding,
                            expected: "cdr",
                        });
                    }
                    if encoding != "ros2msg" {
                        return Err(BagError::WrongEncoding {
                            channel: c.id,
                            topic: c.topic,
                            field: "schema encoding",
                            found: encoding.clone(),
                            expected: "ros2msg",
                        });
                    }
                    if *name != expected {
                        return Err(BagError::WrongType {
                            channel: c.id,
                            topic: c.topic,
                            found: name.clone(),
                            expected,
                        });
                    }
                }
                self.channels.insert(
                    c.id,
                    Channel {
                        topic: c.topic,
                        role,
                    },
                );
            }
            Record::Message { header, data } => {
                let Some(channel) = self.channels.get(&header.channel_id) else {
                    return Err(BagError::UnknownChannel {
                        offset,
                        channel: header.channel_id,
                    });
                };
                let Some(role) = channel.role else {
                    return Ok(());
                };
                let decode_error = |source| BagError::Decode {
                    channel: header.channel_id,
                    topic: channel.topic.clone(),
                    offset,
                    sequence: header.sequence,
                    source,
                };
                let payload = match role {
                    Role::JointStates => {
                        Payload::JointState(msgs::from_cdr(&data).map_err(decode_error)?)
                    }
                    Role::Recording => Payload::Recording(
                        msgs::from_cdr::<Bool>(&data).map_err(decode_error)?.data,
                    ),
                    Role::Demonstration => {
                        Payload::Trajectory(msgs::from_cdr(&data).map_err(decode_error)?)
                    }
                };
                self.events.push(Event {
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    payload,
                });
            }
            _ => {}
        }
        Ok(())
    }
}

/// The largest file [`read_file`] reads: 1 GiB. The file is read into memory
/// whole and its messages decoded beside it; a 10-minute 100 Hz recording of
/// Baxter's joint states is about 30 MB.
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// Reads the messages of `topics` out of the MCAP file at `path`, refusing a
/// file larger than [`MAX_FILE_BYTES`] before reading it.
///
/// # Errors
/// [`BagError::Io`] (no such file, a directory, no permission),
/// [`BagError::TooLarge`], then those of [`read`].
pub fn read_file(path: &Path, topics: &Topics) -> Result<Vec<Event>, BagError> {
    read_file_at_most(path, topics, MAX_FILE_BYTES)
}

/// [`read_file`] with another bound (for tests).
pub fn read_file_at_most(path: &Path, topics: &Topics, max: u64) -> Result<Vec<Event>, BagError> {
    use std::io::Read as _;
    let file = std::fs::File::open(path).map_err(BagError::Io)?;
    let meta = file.metadata().map_err(BagError::Io)?;
    if meta.is_dir() {
        return Err(BagError::Io(std::io::Error::other(
            "it is a directory: name the .mcap file inside the bag's directory",
        )));
    }
    if meta.len() > max {
        return Err(BagError::TooLarge {
            size: meta.len(),
            max,
        });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // `take`: a file that grows while it is read stays bounded.
    file.take(max + 1)
        .read_to_end(&mut bytes)
        .map_err(BagError::Io)?;
    if bytes.len() as u64 > max {
        return Err(BagError::TooLarge {
            size: bytes.len() as u64,
            max,
        });
    }
    read(&bytes, topics)
}

/// Reads the messages of `topics` out of the MCAP file `bytes`.
///
/// # Errors
/// [`BagError`]: the first problem found, walking from the start; no events
/// are returned then.
pub fn read(bytes: &[u8], topics: &Topics) -> Result<Vec<Event>, BagError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(BagError::NotMcap);
    }
    let mut w = Walker {
        topics,
        schemas: HashMap::new(),
        channels: HashMap::new(),
        events: Vec::new(),
    };
    let mut offset = mcap::MAGIC.len();
    loop {
        let at = offset as u64;
        let Some(head) = bytes.get(offset..offset + 9) else {
            return Err(BagError::Truncated {
                offset: at,
                what: "the file ends before its footer (was the recorder stopped cleanly?)".into(),
            });
        };
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| (offset + 9).checked_add(l))
            .filter(|&e| e <= bytes.len());
        let Some(end) = end else {
            return Err(BagError::Truncated {
                offset: at,
                what: format!(
                    "record (opcode {opcode:#04x}) of {len} bytes runs past the end of the file \
                     ({} bytes)",
                    bytes.len()
                ),
            });
        };
        let body = &bytes[offset + 9..end];
        let corrupt = |source| BagError::Corrupt {
            offset: at,
            opcode,
            source,
        };
        match opcode {
            op::FOOTER => {
                if bytes.get(end..) != Some(mcap::MAGIC) {
                    return Err(BagError::Truncated {
                        offset: end as u64,
                        what: "no closing MCAP magic after the footer".into(),
                    });
                }
                break;
            }
            op::DATA_END => {
                if let Record::DataEnd(d) = mcap::parse_record(opcode, body).map_err(corrupt)? {
                    if d.data_section_crc != 0 {
                        let calculated = crc32fast::hash(&bytes[..offset]);
                        if calculated != d.data_section_crc {
                            return Err(BagError::Crc {
                                what: "data section",
                                offset: 0,
                                saved: d.data_section_crc,
                                calculated,
                            });
                        }
                    }
                }
            }
            op::CHUNK => {
                let Record::Chunk { header, data } =
                    mcap::parse_record(opcode, body).map_err(corrupt)?
                else {
                    unreachable!("a chunk opcode parses as a chunk");
                };
                let reader = mcap::read::ChunkReader::new(header, &data).map_err(corrupt)?;
                for record in reader {
                    let record =
                        record.map_err(|e| crc_error(&e, at).unwrap_or_else(|| corrupt(e)))?;
                    w.record(record, at)?;
                }
            }
            op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                let record = mcap::parse_record(opcode, body).map_err(corrupt)?;
                w.record(record, at)?;
            }
            // Header, indexes, statistics, attachments, metadata: not needed.
            _ => {}
        }
        offset = end;
    }
    if !w
        .channels
        .values()
        .any(|c| c.role == Some(Role::JointStates))
    {
        let mut available: Vec<&str> = w.channels.values().map(|c| c.topic.as_str()).collect();
        available.sort_unstable();
        available.dedup();
        return Err(BagError::NoJointStates {
            topic: topics.joint_states.clone(),
            available: if available.is_empty() {
                "none".into()
            } else {
                available.join(", ")
            },
        });
    }
    // Stable: equal log times keep their order in the file.
    w.events.sort_by_key(|e| e.log_time);
    Ok(w.events)
}
