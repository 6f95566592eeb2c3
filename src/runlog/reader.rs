//! Reading run logs back: a raw pass that tolerates truncation ([`read_raw`]) and a typed pass
//! that decodes our topics ([`read_run_log`]).
//!
//! Truncation: records are scanned front to back; a chunk's messages are kept only when the
//! whole chunk decoded and its CRC matched, so a file cut anywhere yields exactly the messages
//! of its complete chunks, with [`RawLog::truncated`] saying why the scan stopped.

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
    /// The payload.
    pub data: Vec<u8>,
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
    /// Complete chunks read.
    pub chunks: usize,
    /// `Some(reason)` when the file ended early or a damaged record stopped the scan.
    pub truncated: Option<String>,
}

/// Scans `path` and returns every message up to the last complete chunk. Errors only when the
/// file cannot be read, is empty, is not MCAP, or is cut before anything could be recovered.
pub fn read_raw(path: impl AsRef<Path>) -> Result<RawLog, RunLogError> {
    // A rosbag2 bag directory (or the `run.mcap` spelling of one) names its MCAP file.
    let file = super::bag::resolve_log_file(path.as_ref());
    let path = file.as_path();
    let buf = std::fs::read(path).map_err(|source| RunLogError::Io {
        path: path.to_path_buf(),
        what: "cannot read run log",
        source,
    })?;
    parse_raw(&buf, path)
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

struct ChannelInfo {
    topic: String,
    schema_id: u16,
    encoding: String,
}

#[derive(Default)]
struct Scanner {
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, ChannelInfo>,
}

impl Scanner {
    /// Handles a record that may appear inside or outside chunks. Returns a message if it was one.
    fn record(&mut self, record: Record<'_>) -> Result<Option<LoggedMessage>, String> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
                Ok(None)
            }
            Record::Channel(c) => {
                self.channels.insert(
                    c.id,
                    ChannelInfo {
                        topic: c.topic,
                        schema_id: c.schema_id,
                        encoding: c.message_encoding,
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
                    schema_name: self.schemas.get(&ch.schema_id).cloned().unwrap_or_default(),
                    message_encoding: ch.encoding.clone(),
                    sequence: header.sequence,
                    log_time: header.log_time,
                    data: data.into_owned(),
                }))
            }
            _ => Ok(None),
        }
    }
}

/// Scans a buffer that starts with the MCAP magic. `Err` only if nothing was recoverable.
fn scan(buf: &[u8]) -> Result<RawLog, String> {
    let mut out = RawLog::default();
    let mut scanner = Scanner::default();
    let reader =
        mcap::read::LinearReader::new_with_options(buf, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| e.to_string())?;
    let mut footer = false;
    let mut header = false;
    'records: for record in reader {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                out.truncated = Some(format!("scan stopped: {e}"));
                break;
            }
        };
        match record {
            Record::Header(h) => {
                header = true;
                out.profile = h.profile;
            }
            Record::Chunk { header, data } => {
                let inner = match mcap::read::ChunkReader::new(header, &data) {
                    Ok(r) => r,
                    Err(e) => {
                        out.truncated = Some(format!("chunk {}: {e}", out.chunks));
                        break;
                    }
                };
                let mut pending = Vec::new();
                for rec in inner {
                    match rec
                        .map_err(|e| e.to_string())
                        .and_then(|r| scanner.record(r))
                    {
                        Ok(Some(m)) => pending.push(m),
                        Ok(None) => {}
                        Err(e) => {
                            out.truncated = Some(format!("chunk {}: {e}", out.chunks));
                            break 'records;
                        }
                    }
                }
                out.chunks += 1;
                out.messages.append(&mut pending);
            }
            Record::Metadata(m) => {
                out.metadata.insert(m.name, m.metadata);
            }
            Record::Footer(_) => {
                footer = true;
            }
            other => match scanner.record(other) {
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
    let path = path.as_ref();
    let raw = read_raw(path)?;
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
        (topics::GROUND_TRUTH, PoseStamped::type_name()),
        (topics::RUN_METADATA, StringMsg::type_name()),
    ]
}
