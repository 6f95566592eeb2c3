//! A run log as the scan finds it, before any topic is decoded: messages with their channel,
//! the schemas and channels, the metadata records, and an account of what was lost (damaged
//! regions, a truncated or unfinished tail). The scanner (`scan`) produces it, the typed reader
//! (`reader`) and `brule log` consume it.

use std::collections::BTreeMap;

/// One message as stored: its channel's topic and schema, and its CDR payload.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedMessage {
    /// Channel topic.
    pub topic: String,
    /// Schema name (`package/msg/Type`), empty if the channel has none.
    pub schema_name: String,
    /// Message encoding (`cdr` for ours).
    pub message_encoding: String,
    /// Per-channel sequence number.
    pub sequence: u32,
    /// Log time, nanoseconds (our stamps).
    pub log_time: u64,
    /// Publish time, nanoseconds.
    pub publish_time: u64,
    /// The channel id in the file (a key of [`RawLog::channels`]).
    pub channel_id: u16,
    /// The payload.
    pub data: Vec<u8>,
}

/// A schema record as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedSchema {
    /// Type name (`package/msg/Type`).
    pub name: String,
    /// Schema encoding (`ros2msg` for ours).
    pub encoding: String,
    /// The schema text.
    pub data: Vec<u8>,
}

/// A channel record as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedChannel {
    /// Topic.
    pub topic: String,
    /// Schema id (0: none; else a key of [`RawLog::schemas`]).
    pub schema_id: u16,
    /// Message encoding (`cdr`).
    pub message_encoding: String,
    /// Channel metadata (rosbag2 keeps QoS profiles here).
    pub metadata: BTreeMap<String, String>,
}

/// The result of a raw scan.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawLog {
    /// MCAP profile from the header (`ros2` for ours).
    pub profile: String,
    /// Every message of every complete chunk (and unchunked messages), in file order.
    pub messages: Vec<LoggedMessage>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Schema records seen, by id.
    pub schemas: BTreeMap<u16, LoggedSchema>,
    /// Channel records seen, by id.
    pub channels: BTreeMap<u16, LoggedChannel>,
    /// Complete chunks read.
    pub chunks: usize,
    /// `Some(reason)` when the file ends early (cut off, or the writer never finished it).
    pub truncated: Option<String>,
    /// Set when the file ends inside a chunk the writer never closed (kill -9): how many of
    /// its messages were complete and are included in `messages`.
    pub salvaged: Option<SalvagedTail>,
    /// Stretches of the file that could not be read (a damaged chunk, damaged records, a
    /// damaged summary or footer), in file order; empty for an undamaged file. The scan went
    /// on after each: `messages` holds everything intact around them.
    pub damaged: Vec<DamagedRegion>,
    /// Messages in intact chunks whose channel record was lost (in a damaged chunk, and no
    /// intact summary repeats it), by channel id: not in `messages` (their topic and type are
    /// unknown).
    pub unknown_channel_messages: BTreeMap<u16, u64>,
}

/// A stretch of a run log that could not be read, and what it held as far as the file tells.
#[derive(Clone, Debug, PartialEq)]
pub struct DamagedRegion {
    /// Byte offset of its first byte.
    pub start: u64,
    /// Byte offset one past its last byte.
    pub end: u64,
    /// What was wrong (a CRC mismatch, a record that does not parse, ...) and where the scan
    /// resumed.
    pub reason: String,
    /// Log times (ns) of the first and last message it held, from the chunk's header or the
    /// summary's chunk index; `None` when not known (or it held no chunk).
    pub time_range: Option<(u64, u64)>,
    /// Messages lost, per topic, from the message index records of the lost chunk or the
    /// summary's chunk indexes (an empty map: nothing was lost, e.g. a damaged index or
    /// summary record); `None` when not knowable.
    pub lost: Option<BTreeMap<String, u64>>,
}

impl DamagedRegion {
    /// Total messages lost, when known.
    pub fn lost_messages(&self) -> Option<u64> {
        self.lost.as_ref().map(|m| m.values().sum())
    }
}

impl std::fmt::Display for DamagedRegion {
    /// `bytes 1200..5400 (4200 bytes): <reason>; log time 1.000..2.500 s; lost 80 messages
    /// (/odom 40, /tf 40)`; `lost: unknown` when not knowable.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "bytes {}..{} ({} bytes): {}",
            self.start,
            self.end,
            self.end.saturating_sub(self.start),
            self.reason
        )?;
        if let Some((a, b)) = self.time_range {
            write!(
                f,
                "; log time {:.3}..{:.3} s",
                a as f64 * 1e-9,
                b as f64 * 1e-9
            )?;
        }
        match &self.lost {
            None => write!(f, "; messages lost: unknown"),
            Some(m) if m.is_empty() => write!(f, "; no messages lost"),
            Some(m) => {
                let topics: Vec<String> = m.iter().map(|(t, n)| format!("{t} {n}")).collect();
                write!(
                    f,
                    "; lost {} messages ({})",
                    self.lost_messages().unwrap_or(0),
                    topics.join(", ")
                )
            }
        }
    }
}

/// What became of the last chunk when the writer was killed while it was open.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SalvagedTail {
    /// Messages decoded from the complete records of the unfinished chunk (no CRC to check
    /// them against: the writer never wrote it).
    pub messages: usize,
}
