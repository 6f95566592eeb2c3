//! Reading run logs back: a raw pass that tolerates truncation ([`read_raw`]) and a typed pass
//! that decodes our topics ([`read_run_log`]).
//!
//! Truncation: records are scanned front to back; a chunk's messages are kept only when the
//! whole chunk decoded and its CRC matched, so a file cut anywhere yields the messages of its
//! complete chunks, with [`RawLog::truncated`] saying why the scan stopped. A chunk the writer
//! never closed (it streams chunks to the file and writes their sizes at the end) gives its
//! complete records too ([`RawLog::salvaged`]).
//!
//! Bounded memory: every length in the file is checked against the bytes that are there
//! before anything is allocated, and a chunk's declared uncompressed size against
//! [`MAX_CHUNK_UNCOMPRESSED_BYTES`]. The mcap crate's own chunk reader
//! (`mcap::read::ChunkReader`) sets no record length limit, so a corrupt record length inside
//! a chunk made it allocate until the process aborted; chunks are decoded here with its sans-io
//! reader and an explicit limit instead.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use mcap::records::Record;

use super::{ExecutorStateRecord, WatchdogRecord};
use super::{METADATA_NAME, RunLogError, RunMetadata, topics};
use crate::geometry::Pose2;
use crate::msgs::brule_msgs::{ExecutorState, PlanInfo, TagDetection, WatchdogEvent};
use crate::msgs::convert::{
    covariance_to_body_frame, planar_from_covariance36, pose2_from_pose, pose2_from_transform,
    range_bearing_from_tag_detection, sample_from_odometry,
};
use crate::msgs::geometry_msgs::{PoseStamped, PoseWithCovarianceStamped, TwistStamped};
use crate::msgs::nav_msgs::{Odometry, Path as PathMsg};
use crate::msgs::tf2_msgs::TfMessage;
use crate::msgs::{MsgError, RosMessage, decode_cdr};
use crate::sensors::{
    BodyTwist, DetectionReport, EstimateReport, OdometryReading, PlanReport, VelocityCommand,
};
use crate::types::Stamp;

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
    /// `Some(reason)` when the file ended early or a damaged record stopped the scan.
    pub truncated: Option<String>,
    /// Set when the file ends inside a chunk the writer never closed (kill -9): how many of
    /// its messages were complete and are included in `messages`.
    pub salvaged: Option<SalvagedTail>,
}

/// Scans `path` and returns every message up to the last complete chunk. Errors only when the
/// file cannot be read, is empty, is not MCAP, or is cut before anything could be recovered.
pub fn read_raw(path: impl AsRef<Path>) -> Result<RawLog, RunLogError> {
    let (file, buf) = read_log_file(path.as_ref())?;
    parse_raw(&buf, &file)
}

/// The bytes of the MCAP file that `path` names: the file itself, or the MCAP file of a
/// rosbag2 bag directory (also when given as the `run.mcap` spelling of one).
fn read_log_file(path: &Path) -> Result<(std::path::PathBuf, Vec<u8>), RunLogError> {
    let file = super::bag::resolve_log_file(path);
    let buf = std::fs::read(&file).map_err(|source| RunLogError::Io {
        path: file.clone(),
        what: "cannot read run log",
        source,
    })?;
    Ok((file, buf))
}

/// [`read_raw`] on bytes already in memory; `path` only names the file in errors.
pub fn parse_raw(buf: &[u8], path: &Path) -> Result<RawLog, RunLogError> {
    if buf.is_empty() {
        return Err(RunLogError::Empty {
            path: path.to_path_buf(),
        });
    }
    if !buf.starts_with(mcap::MAGIC) {
        return Err(RunLogError::NotMcap {
            path: path.to_path_buf(),
        });
    }
    scan(buf).map_err(|reason| RunLogError::Truncated {
        path: path.to_path_buf(),
        len: buf.len() as u64,
        reason,
    })
}

#[derive(Default)]
struct Scanner {
    schemas: BTreeMap<u16, LoggedSchema>,
    channels: BTreeMap<u16, LoggedChannel>,
}

impl Scanner {
    /// Handles a record that may appear inside or outside chunks. Returns a message if it was one.
    fn record(&mut self, record: Record<'_>) -> Result<Option<LoggedMessage>, String> {
        match record {
            Record::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    LoggedSchema {
                        name: header.name,
                        encoding: header.encoding,
                        data: data.into_owned(),
                    },
                );
                Ok(None)
            }
            Record::Channel(c) => {
                self.channels.insert(
                    c.id,
                    LoggedChannel {
                        topic: c.topic,
                        schema_id: c.schema_id,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                    },
                );
                Ok(None)
            }
            Record::Message { header, data } => {
                let ch = self.channels.get(&header.channel_id).ok_or_else(|| {
                    format!(
                        "message {} refers to unknown channel {}",
                        header.sequence, header.channel_id
                    )
                })?;
                Ok(Some(LoggedMessage {
                    topic: ch.topic.clone(),
                    schema_name: self
                        .schemas
                        .get(&ch.schema_id)
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    message_encoding: ch.message_encoding.clone(),
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    channel_id: header.channel_id,
                    data: data.into_owned(),
                }))
            }
            _ => Ok(None),
        }
    }
}

/// Most bytes a chunk may declare uncompressed. The reader allocates a chunk's declared size
/// before decompressing it, so this bounds the memory one (possibly corrupt) chunk can take.
/// brule writes 256 KiB chunks; rosbag2 and Foxglove write a few MiB.
pub const MAX_CHUNK_UNCOMPRESSED_BYTES: u64 = 128 * 1024 * 1024;

/// Opcode and length prefix of every MCAP record.
const RECORD_PREFIX_BYTES: usize = 9;

/// Fixed part of a chunk header: start and end time, uncompressed size, CRC, compression
/// string length (the string follows), compressed size.
const MIN_CHUNK_HEADER_BYTES: usize = 8 + 8 + 8 + 4 + 4 + 8;

/// What became of the last chunk when the writer was killed while it was open.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SalvagedTail {
    /// Messages decoded from the complete records of the unfinished chunk (no CRC to check
    /// them against: the writer never wrote it).
    pub messages: usize,
}

/// One top-level record: opcode and body, borrowed from the file.
struct TopRecord<'a> {
    opcode: u8,
    body: &'a [u8],
}

/// The top-level records of an MCAP file, parsed here rather than by the mcap crate so that
/// every length is checked against the bytes that are actually there before anything is
/// allocated. Ends at the footer, at the end of the data, or with `Err((offset, why))` at the
/// first record that does not fit.
fn top_level_records(buf: &[u8]) -> impl Iterator<Item = Result<TopRecord<'_>, (usize, String)>> {
    let mut pos = mcap::MAGIC.len();
    let mut done = false;
    std::iter::from_fn(move || {
        if done || pos >= buf.len() {
            return None;
        }
        let rest = &buf[pos..];
        if rest.len() < RECORD_PREFIX_BYTES {
            done = true;
            return Some(Err((
                pos,
                format!("record at byte {pos} is cut off in its length prefix"),
            )));
        }
        let opcode = rest[0];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&rest[1..RECORD_PREFIX_BYTES]);
        let len = u64::from_le_bytes(len_bytes);
        let available = (rest.len() - RECORD_PREFIX_BYTES) as u64;
        if len > available {
            done = true;
            return Some(Err((
                pos,
                format!(
                    "record 0x{opcode:02x} at byte {pos} declares {len} bytes but only {available} follow"
                ),
            )));
        }
        // `len <= available < buf.len()`, so it fits in usize.
        let len = len as usize;
        let body = &rest[RECORD_PREFIX_BYTES..RECORD_PREFIX_BYTES + len];
        pos += RECORD_PREFIX_BYTES + len;
        if opcode == mcap::records::op::FOOTER {
            done = true;
        }
        Some(Ok(TopRecord { opcode, body }))
    })
}

/// Parses a record of a kind the reader uses (header, footer, schema, channel, message, chunk,
/// metadata); `None` for the others (attachments, indexes, statistics, data end), which are
/// skipped without being parsed: `mcap::parse_record` panics on an attachment record shorter
/// than its fixed fields (found by fuzzing, mcap 0.26), and nothing here needs them.
fn parse_used(opcode: u8, body: &[u8]) -> Option<mcap::McapResult<Record<'_>>> {
    use mcap::records::op;
    matches!(
        opcode,
        op::HEADER | op::FOOTER | op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK | op::METADATA
    )
    .then(|| mcap::parse_record(opcode, body))
}

/// Feeds `parts` (in order) to a sans-io reader whenever it asks for bytes.
struct Feed<'a> {
    parts: Vec<&'a [u8]>,
}

impl Feed<'_> {
    fn fill(&mut self, dst: &mut [u8]) -> usize {
        let mut written = 0;
        while written < dst.len() {
            let Some(first) = self.parts.first_mut() else {
                break;
            };
            let n = first.len().min(dst.len() - written);
            dst[written..written + n].copy_from_slice(&first[..n]);
            *first = &first[n..];
            written += n;
            if first.is_empty() {
                self.parts.remove(0);
            }
        }
        written
    }
}

/// Decodes the records of one chunk (`body` is the chunk record's body) with the mcap crate's
/// sans-io reader, with its record length limit set to what the chunk can hold: the declared
/// uncompressed size (itself at most [`MAX_CHUNK_UNCOMPRESSED_BYTES`]) or the chunk's own
/// bytes, whichever is larger. (`mcap::read::ChunkReader` sets no limit, so a bogus record
/// length inside a chunk made it allocate without bound.) With `check_crc` the chunk is
/// decompressed whole and its CRC checked before any record is returned.
///
/// Returns the records decoded and, if decoding stopped early, why.
fn chunk_records(body: &[u8], check_crc: bool) -> (Vec<Record<'static>>, Option<String>) {
    let mut records = Vec::new();
    let header = match mcap::parse_record(mcap::records::op::CHUNK, body) {
        Ok(Record::Chunk { header, .. }) => header,
        Ok(_) => return (records, Some("not a chunk".into())),
        Err(e) => return (records, Some(format!("chunk header: {e}"))),
    };
    if header.uncompressed_size > MAX_CHUNK_UNCOMPRESSED_BYTES {
        return (
            records,
            Some(format!(
                "the chunk declares {} bytes uncompressed, over the limit of {MAX_CHUNK_UNCOMPRESSED_BYTES}",
                header.uncompressed_size
            )),
        );
    }
    if header.compression.is_empty() && header.uncompressed_size != header.compressed_size {
        return (
            records,
            Some(format!(
                "an uncompressed chunk declares {} bytes stored but {} bytes uncompressed",
                header.compressed_size, header.uncompressed_size
            )),
        );
    }
    // Both are at most MAX_CHUNK_UNCOMPRESSED_BYTES or the file length, so they fit in usize.
    let limit = (header.uncompressed_size as usize).max(body.len());
    let mut reader = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(check_crc)
            .with_prevalidate_chunk_crcs(check_crc)
            .with_record_length_limit(limit),
    );
    let mut prefix = [0u8; RECORD_PREFIX_BYTES];
    prefix[0] = mcap::records::op::CHUNK;
    prefix[1..].copy_from_slice(&(body.len() as u64).to_le_bytes());
    let mut feed = Feed {
        parts: vec![&prefix, body],
    };
    while let Some(event) = reader.next_event() {
        match event {
            Ok(mcap::sans_io::LinearReadEvent::ReadRequest(need)) => {
                let n = feed.fill(reader.insert(need));
                reader.notify_read(n);
            }
            Ok(mcap::sans_io::LinearReadEvent::Record { data, opcode }) => {
                match parse_used(opcode, data) {
                    Some(Ok(r)) => records.push(r.into_owned()),
                    Some(Err(e)) => return (records, Some(e.to_string())),
                    None => {}
                }
            }
            Err(e) => return (records, Some(e.to_string())),
        }
    }
    (records, None)
}

/// The body of an unfinished chunk (the writer streams a chunk to the file with placeholder
/// sizes and fills them in when it closes the chunk), rewritten with the sizes of the bytes
/// that are there and no CRC, so that its complete records can be decoded. `None` if not even
/// the header is there.
fn unfinished_chunk_body(rest: &[u8]) -> Option<Vec<u8>> {
    let body = rest.get(RECORD_PREFIX_BYTES..)?;
    let fixed = body.get(..MIN_CHUNK_HEADER_BYTES)?;
    let mut len4 = [0u8; 4];
    len4.copy_from_slice(&fixed[28..32]);
    let compression_len = u32::from_le_bytes(len4) as usize;
    let header_len = MIN_CHUNK_HEADER_BYTES.checked_add(compression_len)?;
    let data = body.get(header_len..)?;
    let compression = body.get(32..32 + compression_len)?;
    let mut out = Vec::with_capacity(header_len + data.len());
    out.extend_from_slice(&fixed[..16]); // start and end time
    let uncompressed = if compression.is_empty() {
        data.len() as u64
    } else {
        MAX_CHUNK_UNCOMPRESSED_BYTES
    };
    out.extend_from_slice(&uncompressed.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes()); // no CRC
    out.extend_from_slice(&(compression_len as u32).to_le_bytes());
    out.extend_from_slice(compression);
    out.extend_from_slice(&(data.len() as u64).to_le_bytes());
    out.extend_from_slice(data);
    Some(out)
}

/// Scans a buffer that starts with the MCAP magic. `Err` only if nothing was recoverable.
fn scan(buf: &[u8]) -> Result<RawLog, String> {
    let mut out = RawLog::default();
    let mut scanner = Scanner::default();
    let mut footer = false;
    let mut header = false;
    for record in top_level_records(buf) {
        let TopRecord { opcode, body } = match record {
            Ok(r) => r,
            Err((offset, why)) => {
                out.truncated = Some(why);
                if buf.get(offset) == Some(&mcap::records::op::CHUNK)
                    && let Some(body) = unfinished_chunk_body(&buf[offset..])
                {
                    let (records, _) = chunk_records(&body, false);
                    let before = out.messages.len();
                    for r in records {
                        match scanner.record(r) {
                            Ok(Some(m)) => out.messages.push(m),
                            Ok(None) => {}
                            Err(_) => break,
                        }
                    }
                    let salvaged = out.messages.len() - before;
                    out.salvaged = Some(SalvagedTail { messages: salvaged });
                    if let Some(t) = out.truncated.as_mut() {
                        t.push_str(&format!(
                            "; the unfinished last chunk gave {salvaged} complete messages"
                        ));
                    }
                }
                break;
            }
        };
        if opcode == mcap::records::op::CHUNK {
            let (records, stopped) = chunk_records(body, true);
            if let Some(why) = stopped {
                out.truncated = Some(format!("chunk {}: {why}", out.chunks));
                break;
            }
            let mut pending = Vec::new();
            for r in records {
                match scanner.record(r) {
                    Ok(Some(m)) => pending.push(m),
                    Ok(None) => {}
                    Err(e) => {
                        out.truncated = Some(format!("chunk {}: {e}", out.chunks));
                        break;
                    }
                }
            }
            if out.truncated.is_some() {
                break;
            }
            out.chunks += 1;
            out.messages.append(&mut pending);
            continue;
        }
        let record = match parse_used(opcode, body) {
            Some(Ok(r)) => r,
            Some(Err(e)) => {
                out.truncated = Some(format!("record 0x{opcode:02x}: {e}"));
                break;
            }
            None => continue,
        };
        match record {
            Record::Header(h) => {
                header = true;
                out.profile = h.profile;
            }
            Record::Metadata(m) => {
                out.metadata.insert(m.name, m.metadata);
            }
            Record::Footer(_) => {
                footer = true;
            }
            other => match scanner.record(other.into_owned()) {
                Ok(Some(m)) => out.messages.push(m),
                Ok(None) => {}
                Err(e) => {
                    out.truncated = Some(e);
                    break;
                }
            },
        }
    }
    if out.truncated.is_none() && !footer {
        out.truncated = Some("the file ends without a footer (writer did not finish)".into());
    }
    out.schemas = scanner.schemas;
    out.channels = scanner.channels;
    if !header {
        return Err(out
            .truncated
            .unwrap_or_else(|| "no header record".to_string()));
    }
    if out.messages.is_empty()
        && out.metadata.is_empty()
        && let Some(reason) = out.truncated
    {
        return Err(reason);
    }
    Ok(out)
}

/// A plan as logged.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedPlan {
    /// Node ids and map-frame poses.
    pub report: PlanReport,
    /// The planner's name.
    pub planner: String,
    /// The planner's predicted uncertainty at the goal (NaN if not given).
    pub expected_uncertainty: f64,
}

/// A typed run log.
#[derive(Clone, Debug, PartialEq)]
pub struct RunLogData {
    /// The file read.
    pub path: PathBuf,
    /// The run's metadata.
    pub metadata: RunMetadata,
    /// Odometry, in log order.
    pub odometry: Vec<OdometryReading>,
    /// Every detection with its masked flag.
    pub detections: Vec<DetectionReport>,
    /// The online estimates (`map_from_odom` from the `/tf` message of the same stamp).
    pub estimates: Vec<EstimateReport>,
    /// Plans (one per planning call).
    pub plans: Vec<LoggedPlan>,
    /// `/brule/replan` notes in log order, each with its log stamp (asked, made, failed,
    /// adopted: the executor's switches are the `adopted` ones).
    pub replan_notes: Vec<(Stamp, String)>,
    /// Velocity commands (`expires_at` is not logged: set to the stamp).
    pub commands: Vec<VelocityCommand>,
    /// Executor states.
    pub executor: Vec<ExecutorStateRecord>,
    /// Watchdog events.
    pub watchdog: Vec<WatchdogRecord>,
    /// The simulator's true pose, when logged.
    pub ground_truth: Vec<(Stamp, Pose2)>,
    /// Messages on our topics that decoded but failed validation (NaN odometry from fault
    /// injection, a detection with a bad covariance): (topic, reason).
    pub invalid: Vec<(String, String)>,
    /// Message counts of topics not decoded here (images, diagnostics, others').
    pub other_topics: BTreeMap<String, u64>,
    /// Why the file is incomplete, if it is.
    pub truncated: Option<String>,
    /// Complete chunks read.
    pub chunks: usize,
}

fn decode<T: RosMessage>(path: &Path, m: &LoggedMessage) -> Result<T, RunLogError> {
    decode_cdr::<T>(&m.data).map_err(|source| RunLogError::Decode {
        path: path.to_path_buf(),
        topic: m.topic.clone(),
        sequence: m.sequence,
        source,
    })
}

fn nan_to_none(x: f64) -> Option<f64> {
    if x.is_nan() { None } else { Some(x) }
}

/// Reads a run log written by [`super::RunLog`]: the metadata and every message of our topics,
/// up to the last complete chunk. A foreign MCAP (no `brule_run` metadata) is an error.
pub fn read_run_log(path: impl AsRef<Path>) -> Result<RunLogData, RunLogError> {
    let (file, buf) = read_log_file(path.as_ref())?;
    parse_run_log(&buf, &file)
}

/// [`read_run_log`] on bytes already in memory; `path` only names the file in errors.
pub fn parse_run_log(buf: &[u8], path: &Path) -> Result<RunLogData, RunLogError> {
    let raw = parse_raw(buf, path)?;
    let meta_map = raw
        .metadata
        .get(METADATA_NAME)
        .ok_or_else(|| RunLogError::NotRunLog {
            path: path.to_path_buf(),
            reason: format!(
                "no `{METADATA_NAME}` metadata record (profile `{}`, {} messages, metadata records: [{}])",
                raw.profile,
                raw.messages.len(),
                raw.metadata.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        })?;
    let json = meta_map
        .get("json")
        .ok_or_else(|| RunLogError::BadMetadata {
            path: path.to_path_buf(),
            message: "the metadata record has no `json` entry".into(),
        })?;
    let metadata: RunMetadata =
        serde_json::from_str(json).map_err(|e| RunLogError::BadMetadata {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;

    let mut data = RunLogData {
        path: path.to_path_buf(),
        metadata,
        odometry: Vec::new(),
        detections: Vec::new(),
        estimates: Vec::new(),
        plans: Vec::new(),
        replan_notes: Vec::new(),
        commands: Vec::new(),
        executor: Vec::new(),
        watchdog: Vec::new(),
        ground_truth: Vec::new(),
        invalid: Vec::new(),
        other_topics: BTreeMap::new(),
        truncated: raw.truncated.clone(),
        chunks: raw.chunks,
    };
    let mut map_from_odom: HashMap<Stamp, Pose2> = HashMap::new();
    let mut estimates: Vec<(Stamp, Pose2, nalgebra::Matrix3<f64>)> = Vec::new();
    let mut paths: HashMap<Stamp, Vec<Pose2>> = HashMap::new();
    let mut infos: Vec<PlanInfo> = Vec::new();
    let invalid = |topic: &str, e: MsgError| (topic.to_string(), e.to_string());
    // Format 2 and later write pose covariances in the header frame; earlier, body frame.
    let header_frame_covariance = data.metadata.format_version >= 2;
    let to_body = |p: &Pose2, c: nalgebra::Matrix3<f64>| {
        if header_frame_covariance {
            covariance_to_body_frame(crate::geometry::heading(p), &c)
        } else {
            c
        }
    };

    for m in &raw.messages {
        match m.topic.as_str() {
            topics::ODOMETRY => {
                let msg: Odometry = decode(path, m)?;
                let reading = sample_from_odometry(&msg).and_then(|sample| {
                    let cov = planar_from_covariance36(&msg.pose.covariance)?;
                    let cov = to_body(&sample.odom_from_robot, cov);
                    Ok(OdometryReading {
                        sample,
                        covariance_body: cov,
                        twist: Some(BodyTwist {
                            linear_mps: msg.twist.twist.linear.x,
                            angular_radps: msg.twist.twist.angular.z,
                        }),
                    })
                });
                match reading {
                    Ok(r) => data.odometry.push(r),
                    Err(e) => data.invalid.push(invalid(&m.topic, e)),
                }
            }
            topics::DETECTIONS => {
                let msg: TagDetection = decode(path, m)?;
                match range_bearing_from_tag_detection(&msg) {
                    Ok((observation, masked)) => data.detections.push(DetectionReport {
                        observation,
                        masked,
                    }),
                    Err(e) => data.invalid.push(invalid(&m.topic, e)),
                }
            }
            topics::ESTIMATE => {
                let msg: PoseWithCovarianceStamped = decode(path, m)?;
                let r = pose2_from_pose(&msg.pose.pose).and_then(|p| {
                    Ok((
                        Stamp::from(msg.header.stamp),
                        p,
                        to_body(&p, planar_from_covariance36(&msg.pose.covariance)?),
                    ))
                });
                match r {
                    Ok(e) => estimates.push(e),
                    Err(e) => data.invalid.push(invalid(&m.topic, e)),
                }
            }
            topics::TF => {
                let msg: TfMessage = decode(path, m)?;
                for t in msg.transforms {
                    if t.header.frame_id == "map" && t.child_frame_id == "odom" {
                        match pose2_from_transform(&t.transform) {
                            Ok(p) => {
                                map_from_odom.insert(t.header.stamp.into(), p);
                            }
                            Err(e) => data.invalid.push(invalid(&m.topic, e)),
                        }
                    }
                }
            }
            topics::PLAN_PATH => {
                let msg: PathMsg = decode(path, m)?;
                let poses: Result<Vec<Pose2>, MsgError> =
                    msg.poses.iter().map(|p| pose2_from_pose(&p.pose)).collect();
                match poses {
                    Ok(p) => {
                        paths.insert(msg.header.stamp.into(), p);
                    }
                    Err(e) => data.invalid.push(invalid(&m.topic, e)),
                }
            }
            topics::PLAN_INFO => infos.push(decode(path, m)?),
            topics::COMMAND => {
                let msg: TwistStamped = decode(path, m)?;
                let stamp = Stamp::from(msg.header.stamp);
                data.commands.push(VelocityCommand {
                    stamp,
                    expires_at: stamp,
                    linear_mps: msg.twist.linear.x,
                    angular_radps: msg.twist.angular.z,
                });
            }
            topics::EXECUTOR => {
                let msg: ExecutorState = decode(path, m)?;
                data.executor.push(ExecutorStateRecord {
                    stamp: msg.header.stamp.into(),
                    state: msg.state,
                    target_index: usize::try_from(msg.target_index).ok(),
                    plan_node_count: msg.plan_node_count as usize,
                    distance_to_target_m: nan_to_none(msg.distance_to_target_m),
                    heading_error_rad: nan_to_none(msg.heading_error_rad),
                    detail: msg.detail,
                });
            }
            topics::WATCHDOG => {
                let msg: WatchdogEvent = decode(path, m)?;
                data.watchdog.push(WatchdogRecord {
                    stamp: msg.header.stamp.into(),
                    source: msg.source,
                    kind: msg.kind,
                    age_s: nan_to_none(msg.age_s),
                    detail: msg.detail,
                });
            }
            topics::GROUND_TRUTH => {
                let msg: PoseStamped = decode(path, m)?;
                match pose2_from_pose(&msg.pose) {
                    Ok(p) => data.ground_truth.push((msg.header.stamp.into(), p)),
                    Err(e) => data.invalid.push(invalid(&m.topic, e)),
                }
            }
            topics::RUN_METADATA => {}
            topics::REPLAN => {
                let msg: crate::msgs::std_msgs::StringMsg = decode(path, m)?;
                let stamp = Stamp {
                    nanos: i64::try_from(m.log_time).unwrap_or(i64::MAX),
                };
                data.replan_notes.push((stamp, msg.data));
            }
            other => *data.other_topics.entry(other.to_string()).or_insert(0) += 1,
        }
    }
    data.estimates = estimates
        .into_iter()
        .map(|(stamp, map_from_robot, covariance_body)| EstimateReport {
            stamp,
            map_from_robot,
            covariance_body,
            map_from_odom: map_from_odom
                .get(&stamp)
                .copied()
                .unwrap_or_else(Pose2::identity),
        })
        .collect();
    for info in infos {
        let stamp = Stamp::from(info.header.stamp);
        let poses = paths.remove(&stamp).unwrap_or_else(|| {
            info.waypoints
                .iter()
                .map(|p| crate::geometry::pose(p.x, p.y, 0.0))
                .collect()
        });
        data.plans.push(LoggedPlan {
            report: PlanReport {
                replan: None,
                stamp,
                node_ids: info
                    .node_ids
                    .iter()
                    .map(|&n| usize::try_from(n).unwrap_or(usize::MAX))
                    .collect(),
                map_from_waypoints: poses,
            },
            planner: info.planner,
            expected_uncertainty: info.expected_uncertainty,
        });
    }
    Ok(data)
}

impl RunLogData {
    /// The last plan logged (the one the run ended on), if any.
    pub fn final_plan(&self) -> Option<&LoggedPlan> {
        self.plans.last()
    }
}

/// The message type of each of our topics, for tools that list a log's contents.
pub fn topic_types() -> Vec<(&'static str, &'static str)> {
    use crate::msgs::brule_msgs::LandmarkArray;
    use crate::msgs::diagnostic_msgs::DiagnosticArray;
    use crate::msgs::std_msgs::StringMsg;
    vec![
        (topics::ODOMETRY, Odometry::type_name()),
        (topics::DETECTIONS, TagDetection::type_name()),
        (topics::ESTIMATE, PoseWithCovarianceStamped::type_name()),
        (topics::TF, TfMessage::type_name()),
        (topics::PLAN_PATH, PathMsg::type_name()),
        (topics::PLAN_INFO, PlanInfo::type_name()),
        (topics::COMMAND, TwistStamped::type_name()),
        (topics::POSE_GOAL, PoseStamped::type_name()),
        (topics::EXECUTOR, ExecutorState::type_name()),
        (topics::WATCHDOG, WatchdogEvent::type_name()),
        (topics::DIAGNOSTICS, DiagnosticArray::type_name()),
        (topics::LANDMARKS, LandmarkArray::type_name()),
        (topics::MAP_LANDMARKS, LandmarkArray::type_name()),
        (topics::GROUND_TRUTH, PoseStamped::type_name()),
        (topics::RUN_METADATA, StringMsg::type_name()),
        (topics::PRESENCE, StringMsg::type_name()),
        (topics::REPLAN, StringMsg::type_name()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runlog::{RunLog, RunLogOptions};

    /// A small finished log, uncompressed so its chunk records can be edited in place.
    fn plain_log(dir: &Path) -> (PathBuf, Vec<u8>) {
        let path = dir.join("plain.mcap");
        let options = RunLogOptions {
            compress: false,
            ..RunLogOptions::default()
        };
        let log = RunLog::create_with(&path, &RunMetadata::new("p", "brule"), options).unwrap();
        log.close().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        (path, bytes)
    }

    /// Offset of the first chunk record's body.
    fn first_chunk_body(buf: &[u8]) -> usize {
        let mut pos = mcap::MAGIC.len();
        for r in top_level_records(buf) {
            let r = r.unwrap();
            if r.opcode == mcap::records::op::CHUNK {
                return pos + RECORD_PREFIX_BYTES;
            }
            pos += RECORD_PREFIX_BYTES + r.body.len();
        }
        panic!("no chunk");
    }

    #[test]
    fn a_bogus_record_length_inside_a_chunk_is_an_error_not_an_allocation() {
        let dir = tempfile::tempdir().unwrap();
        let (path, mut bytes) = plain_log(dir.path());
        let body = first_chunk_body(&bytes);
        // Uncompressed chunk: no compression string, records start after the 40-byte header.
        assert_eq!(&bytes[body + 28..body + 32], &[0, 0, 0, 0]);
        // No CRC (0), so nothing stops the reader before it meets the length: 2^40 bytes
        // (mcap's ChunkReader tried to allocate this and aborted the process).
        bytes[body + 24..body + 28].copy_from_slice(&0u32.to_le_bytes());
        let first_record = body + MIN_CHUNK_HEADER_BYTES;
        bytes[first_record + 1..first_record + 9].copy_from_slice(&(1u64 << 40).to_le_bytes());
        let raw = parse_raw(&bytes, &path).unwrap();
        let why = raw.truncated.unwrap();
        assert!(why.contains("chunk 0"), "{why}");
        assert_eq!(raw.chunks, 0);
        // The typed reader gives a clear error or a partial log, never an abort.
        let _ = parse_run_log(&bytes, &path);
    }

    #[test]
    fn a_chunk_declaring_more_than_the_limit_uncompressed_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let (path, mut bytes) = plain_log(dir.path());
        let body = first_chunk_body(&bytes);
        bytes[body + 16..body + 24].copy_from_slice(&(1u64 << 45).to_le_bytes());
        let raw = parse_raw(&bytes, &path).unwrap();
        let why = raw.truncated.unwrap();
        assert!(why.contains("over the limit"), "{why}");
        // Declared and stored sizes of an uncompressed chunk must agree.
        let (_, mut bytes) = plain_log(dir.path());
        bytes[body + 16..body + 24].copy_from_slice(&7u64.to_le_bytes());
        let raw = parse_raw(&bytes, &path).unwrap();
        assert!(raw.truncated.unwrap().contains("uncompressed chunk"));
    }

    /// Fuzzing found (mcap 0.26): an attachment record shorter than its fixed fields made
    /// `mcap::parse_record` panic (slice index starts at 32 but ends at 29).
    #[test]
    fn a_short_attachment_record_is_skipped_not_a_panic() {
        let input: &[u8] = &[
            0x89, 0x4d, 0x43, 0x41, 0x50, 0x30, 0x0d, 0x0a, 0x09, 0x21, 0x00, 0x00, 0x00, 0x00,
            0x00, 0x00, 0x00, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00,
            0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
            0x2b, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x0d, 0x0a, 0x09, 0x36,
            0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x2b, 0x00, 0x00, 0x00, 0x00,
            0x00, 0x4e,
        ];
        let e = parse_raw(input, Path::new("crash.mcap"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("crash.mcap"), "{e}");
        // The same record after a valid header: skipped, the log reads.
        let dir = tempfile::tempdir().unwrap();
        let (path, bytes) = plain_log(dir.path());
        let mut with = bytes[..8].to_vec();
        let header_len = u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
        with.extend_from_slice(&bytes[8..17 + header_len]);
        with.extend_from_slice(&input[8..8 + 9 + 0x21]);
        with.extend_from_slice(&bytes[17 + header_len..]);
        let raw = parse_raw(&with, &path).unwrap();
        assert_eq!(raw.truncated, None);
        assert_eq!(
            raw.messages.len(),
            parse_raw(&bytes, &path).unwrap().messages.len()
        );
    }

    #[test]
    fn bogus_top_level_lengths_are_checked_against_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let (path, mut bytes) = plain_log(dir.path());
        // The header record's length.
        bytes[9..17].copy_from_slice(&u64::MAX.to_le_bytes());
        let e = parse_raw(&bytes, &path).unwrap_err().to_string();
        assert!(e.contains("declares") && e.contains("plain.mcap"), "{e}");
    }
}
