//! Reading run logs back: a raw pass that tolerates truncation and damage ([`read_raw`]) and a
//! typed pass that decodes our topics ([`read_run_log`]).
//!
//! Truncation and damage: the raw scan ([`super::scan`]) keeps a chunk's messages only when
//! the whole chunk decoded and its CRC matched, skips a damaged chunk, and after a damaged
//! record resumes at the next record that checks out ([`super::resync`]). A file cut anywhere
//! yields the messages of its complete chunks, with [`RawLog::truncated`] saying why the scan
//! stopped; a chunk the writer never closed (it streams chunks to the file and writes their
//! sizes at the end) gives its complete records too ([`RawLog::salvaged`]); a file damaged in
//! the middle (a flipped bit) yields every intact chunk, with [`RawLog::damaged`] saying which
//! bytes were lost, why, when their messages were logged and how many per topic.
//!
//! Bounded memory: every length in the file is checked against the bytes that are there
//! before anything is allocated, and a chunk's declared uncompressed size against
//! [`MAX_CHUNK_UNCOMPRESSED_BYTES`] ([`super::chunk`]).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

pub use super::raw::{DamagedRegion, LoggedMessage, RawLog, SalvagedTail};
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

/// Scans `path` and returns every message of every intact chunk (and the complete records of
/// an unfinished last chunk), with an account of what was lost. Errors only when the file
/// cannot be read, is empty, is not MCAP, or nothing could be recovered from it.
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
    super::scan::scan(buf).map_err(|why| RunLogError::Truncated {
        path: path.to_path_buf(),
        len: buf.len() as u64,
        reason: why.to_string(),
    })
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
    /// What could not be read in the middle of the file ([`RawLog::damaged`]).
    pub damaged: Vec<DamagedRegion>,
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
        damaged: raw.damaged.clone(),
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

/// The message type of each of our topics ([`topics::TABLE`]), for tools that list a log's
/// contents.
pub fn topic_types() -> Vec<(&'static str, &'static str)> {
    topics::TABLE
        .iter()
        .map(|(topic, type_name)| (*topic, type_name()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runlog::chunk::MIN_CHUNK_HEADER_BYTES;
    use crate::runlog::wire::{RECORD_PREFIX_BYTES, body_at};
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
        while let Some((opcode, body)) = body_at(buf, pos) {
            if opcode == mcap::records::op::CHUNK {
                return pos + RECORD_PREFIX_BYTES;
            }
            pos += RECORD_PREFIX_BYTES + body.len();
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
        assert_eq!(raw.damaged.len(), 1, "{:?}", raw.damaged);
        let why = &raw.damaged[0].reason;
        assert!(why.contains("chunk at byte"), "{why}");
        assert_eq!(raw.chunks, 0);
        assert_eq!(raw.truncated, None, "the file is whole, one chunk damaged");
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
        let why = &raw.damaged[0].reason;
        assert!(why.contains("over the limit"), "{why}");
        // Declared and stored sizes of an uncompressed chunk must agree.
        let (_, mut bytes) = plain_log(dir.path());
        bytes[body + 16..body + 24].copy_from_slice(&7u64.to_le_bytes());
        let raw = parse_raw(&bytes, &path).unwrap();
        assert!(raw.damaged[0].reason.contains("uncompressed chunk"));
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
        // Reported: the short record, and the footer (the inserted bytes moved the summary
        // section away from where the footer says it starts).
        assert_eq!(
            raw.damaged[0].start,
            (17 + header_len) as u64,
            "{:?}",
            raw.damaged
        );
        assert_eq!(raw.damaged.len(), 2, "{:?}", raw.damaged);
        assert!(raw.damaged[1].reason.contains("CRC"), "{:?}", raw.damaged);
        assert_eq!(
            raw.messages.len(),
            parse_raw(&bytes, &path).unwrap().messages.len()
        );
    }

    #[test]
    fn bogus_top_level_lengths_are_checked_against_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let (path, mut bytes) = plain_log(dir.path());
        let intact = parse_raw(&bytes, &path).unwrap();
        let header_end = 17 + u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
        let mut garbage = bytes[..header_end].to_vec();
        // The header record's length: the scan resumes at the next record.
        bytes[9..17].copy_from_slice(&u64::MAX.to_le_bytes());
        let raw = parse_raw(&bytes, &path).unwrap();
        assert!(
            raw.damaged[0].reason.contains("declares"),
            "{:?}",
            raw.damaged
        );
        assert_eq!(raw.messages, intact.messages);
        // Garbage after a valid header: nothing to recover is an error naming the file.
        garbage.extend((0..4000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8));
        let e = parse_raw(&garbage, &path).unwrap_err().to_string();
        assert!(e.contains("plain.mcap"), "{e}");
    }
}
