//! The run-log writer: typed `log_*` calls in, CDR messages in zstd chunks out.
//!
//! Conventions of what is written (REP-103/105 and the message definitions): pose covariances
//! are in the header's frame (`map` for the estimate, `odom` for odometry; rotated from the
//! crate's body-frame matrices), `/tf` carries `map -> odom` (from each estimate) and
//! `odom -> base_link` (from each odometry reading) so a viewer can place the robot from the
//! log alone, and the run metadata message is stamped with the run's first stamp (not 0). With
//! [`RunLogOptions::rosbag2`] the log is a rosbag2 bag directory (see [`super::bag`]).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nalgebra::{Matrix2, Vector2};

use super::bag::{self, TopicRecord};
use super::{METADATA_NAME, RunLogError, RunMetadata, topics};
use crate::geometry::Pose2;
use crate::msgs::brule_msgs::{
    ExecutorState, LandmarkArray, PlanInfo, TagDetection, WatchdogEvent,
};
use crate::msgs::convert::{
    odometry_from_sample, pose_from_pose2, pose_with_body_covariance,
    tag_detection_from_range_bearing, transform_from_pose2,
};
use crate::msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus};
use crate::msgs::geometry_msgs::{
    Point, PoseStamped, PoseWithCovarianceStamped, TransformStamped, Twist, TwistStamped, Vector3,
};
use crate::msgs::nav_msgs::Path as PathMsg;
use crate::msgs::sensor_msgs::Image;
use crate::msgs::std_msgs::{Header, StringMsg};
use crate::msgs::tf2_msgs::TfMessage;
use crate::msgs::{RosMessage, encode_cdr};
use crate::sensors::{
    BodyPoseGoal, DetectionReport, EstimateReport, Frame, HealthLevel, HealthReport,
    OdometryReading, PlanReport, SensorError, Telemetry, VelocityCommand,
};
use crate::types::Stamp;

/// Writer options. Defaults: 256 KiB chunks, flushed at least every second, zstd, no images.
#[derive(Clone, Debug, PartialEq)]
pub struct RunLogOptions {
    /// Close a chunk once its uncompressed size exceeds this many bytes.
    pub chunk_size_bytes: u64,
    /// Close the open chunk and write it through at least this often (wall time), seconds:
    /// the most data a SIGKILL can lose. 0 flushes after every message (slow, for tests).
    pub flush_interval_s: f64,
    /// Compress chunks with zstd (false: uncompressed).
    pub compress: bool,
    /// Record raw camera frames (`sensor_msgs/Image`, mono8). Off by default: they dominate
    /// the file size and the analysis does not need them.
    pub log_images: bool,
    /// Write a rosbag2 bag directory (`<bag>/<bag>_0.mcap` + `metadata.yaml`, see
    /// [`super::bag`]) instead of a bare MCAP at the given path. Off by default (the bare file
    /// is what the low-level tests and tools want); `brule run --log` turns it on.
    pub rosbag2: bool,
}

impl Default for RunLogOptions {
    fn default() -> Self {
        Self {
            chunk_size_bytes: 256 * 1024,
            flush_interval_s: 1.0,
            compress: true,
            log_images: false,
            rosbag2: false,
        }
    }
}

/// What the executor is doing, for [`RunLog::log_executor_state`].
#[derive(Clone, Debug, PartialEq)]
pub struct ExecutorStateRecord {
    /// Time of validity.
    pub stamp: Stamp,
    /// A short state name: `turning`, `driving`, `reached`, `aborted`, ...
    pub state: String,
    /// Index into the plan's nodes of the current target.
    pub target_index: Option<usize>,
    /// Number of nodes in the plan.
    pub plan_node_count: usize,
    /// Distance to the target node, metres.
    pub distance_to_target_m: Option<f64>,
    /// Heading error toward the target node, radians.
    pub heading_error_rad: Option<f64>,
    /// Why the state changed (free text).
    pub detail: String,
}

/// A watchdog event, for [`RunLog::log_event`].
#[derive(Clone, Debug, PartialEq)]
pub struct WatchdogRecord {
    /// When the watchdog fired.
    pub stamp: Stamp,
    /// The input concerned: `odometry`, `camera`, `estimate`, `clock`.
    pub source: String,
    /// What happened: `stale`, `invalid`, `resumed`, `abort`.
    pub kind: String,
    /// Age of the newest sample of `source`, seconds.
    pub age_s: Option<f64>,
    /// The reason and the action taken.
    pub detail: String,
}

/// What [`RunLog::close`] reports.
#[derive(Clone, Debug, PartialEq)]
pub struct LogSummary {
    /// The file written (the MCAP; inside the bag directory when there is one).
    pub path: PathBuf,
    /// The rosbag2 bag directory holding `path` and `metadata.yaml`, when written as a bag.
    pub bag_dir: Option<PathBuf>,
    /// Messages written, all topics.
    pub messages: u64,
    /// Messages per topic.
    pub per_topic: BTreeMap<String, u64>,
    /// File size, bytes.
    pub bytes: u64,
}

/// An open run log. Create it with [`RunLog::create`], call the `log_*` methods as things
/// happen, and [`RunLog::close`] it at the end (dropping it also finishes the file, but
/// swallows errors). Every call is a few microseconds plus, once per chunk, a compression.
pub struct RunLog {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    options: RunLogOptions,
    planner: String,
    run_id: String,
    channels: HashMap<String, u16>,
    /// Message type of each topic, for `metadata.yaml`.
    topic_types: BTreeMap<String, String>,
    sequences: HashMap<u16, u32>,
    per_topic: BTreeMap<String, u64>,
    messages: u64,
    /// Earliest and latest log time written, ns.
    span_ns: Option<(u64, u64)>,
    /// The run metadata JSON, written on [`topics::RUN_METADATA`] when the log is closed,
    /// stamped with the earliest stamp of the run (a wall-clock run starts decades after time
    /// 0). Not at the first message written: a wall-clock run writes in arrival order, and data
    /// in flight when the run starts (an image still in the detector, odometry queued while the
    /// plan was made) carries stamps earlier than whatever happened to be written first. The
    /// same JSON is in the Metadata record at the head of the file from the start, so a run
    /// killed before closing keeps it ([`super::recover_log`] writes the message from it).
    pending_metadata: Option<String>,
    /// The map's landmarks ([`topics::MAP_LANDMARKS`]), written with the metadata (none when
    /// the metadata lists no landmark).
    pending_map_landmarks: Option<LandmarkArray>,
    bag_dir: Option<PathBuf>,
    last_flush: Instant,
}

impl std::fmt::Debug for RunLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunLog")
            .field("path", &self.path)
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

fn nan_if_none(x: Option<f64>) -> f64 {
    x.unwrap_or(f64::NAN)
}

impl RunLog {
    /// Creates (truncating) `path` and writes the header and `metadata`, with default options.
    pub fn create(path: impl AsRef<Path>, metadata: &RunMetadata) -> Result<Self, RunLogError> {
        Self::create_with(path, metadata, RunLogOptions::default())
    }

    /// Like [`RunLog::create`] with explicit options.
    pub fn create_with(
        path: impl AsRef<Path>,
        metadata: &RunMetadata,
        options: RunLogOptions,
    ) -> Result<Self, RunLogError> {
        let given = path.as_ref().to_path_buf();
        let (path, bag_dir) = if options.rosbag2 {
            let (dir, file) = bag::bag_paths(&given);
            std::fs::create_dir_all(&dir).map_err(|source| RunLogError::Io {
                path: dir.clone(),
                what: "cannot create the bag directory",
                source,
            })?;
            // A metadata.yaml of an earlier run would describe a file about to be replaced.
            let stale = dir.join(bag::METADATA_FILE);
            if stale.exists() {
                std::fs::remove_file(&stale).map_err(|source| RunLogError::Io {
                    path: stale.clone(),
                    what: "cannot remove the earlier bag metadata",
                    source,
                })?;
            }
            (file, Some(dir))
        } else {
            (given, None)
        };
        let file = File::create(&path).map_err(|source| RunLogError::Io {
            path: path.clone(),
            what: "cannot create run log",
            source,
        })?;
        let write_err = |e: mcap::McapError| RunLogError::Write {
            path: path.clone(),
            message: e.to_string(),
        };
        let compression = if options.compress {
            Some(mcap::Compression::Zstd)
        } else {
            None
        };
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("brule {}", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size_bytes.max(1)))
            .create(BufWriter::new(file))
            .map_err(write_err)?;
        let mut log = Self {
            path,
            writer,
            options,
            planner: metadata.planner.clone(),
            run_id: metadata.run_id.clone(),
            channels: HashMap::new(),
            topic_types: BTreeMap::new(),
            sequences: HashMap::new(),
            per_topic: BTreeMap::new(),
            messages: 0,
            span_ns: None,
            pending_metadata: None,
            pending_map_landmarks: None,
            bag_dir,
            last_flush: Instant::now(),
        };
        log.write_metadata(metadata)?;
        Ok(log)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The options in force.
    pub fn options(&self) -> &RunLogOptions {
        &self.options
    }

    fn write_metadata(&mut self, metadata: &RunMetadata) -> Result<(), RunLogError> {
        let json = serde_json::to_string(metadata).map_err(|e| RunLogError::BadMetadata {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        let mut map = BTreeMap::new();
        map.insert("json".to_string(), json.clone());
        map.insert("crate_version".to_string(), metadata.crate_version.clone());
        map.insert("run_id".to_string(), metadata.run_id.clone());
        map.insert("planner".to_string(), metadata.planner.clone());
        map.insert("config_path".to_string(), metadata.config_path.clone());
        map.insert("config_yaml".to_string(), metadata.config_yaml.clone());
        map.insert("map_path".to_string(), metadata.map_path.clone());
        map.insert("map_yaml".to_string(), metadata.map_yaml.clone());
        map.insert("lepd".to_string(), metadata.lepd.clone());
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: METADATA_NAME.to_string(),
                metadata: map,
            })
            .map_err(|e| self.write_err(e))?;
        self.pending_metadata = Some(json);
        let l = &metadata.landmarks;
        self.pending_map_landmarks = (!l.is_empty()).then(|| LandmarkArray {
            header: Header::new(Stamp::default(), "map"),
            tag_ids: l.iter().map(|l| l.tag_id).collect(),
            x_m: l.iter().map(|l| l.x_m).collect(),
            y_m: l.iter().map(|l| l.y_m).collect(),
            covariance: vec![0.0; 3 * l.len()],
        });
        self.flush()
    }

    fn write_err(&self, e: mcap::McapError) -> RunLogError {
        RunLogError::Write {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    fn channel<T: RosMessage>(&mut self, topic: &str) -> Result<u16, RunLogError> {
        if let Some(id) = self.channels.get(topic) {
            return Ok(*id);
        }
        if let Some(expected) = topics::message_type(topic)
            && expected != T::type_name()
        {
            return Err(RunLogError::WrongMessageType {
                path: self.path.clone(),
                topic: topic.to_string(),
                expected,
                got: T::type_name(),
            });
        }
        let schema = T::schema();
        let schema_id = self
            .writer
            .add_schema(T::type_name(), "ros2msg", schema.as_bytes())
            .map_err(|e| self.write_err(e))?;
        let id = self
            .writer
            .add_channel(schema_id, topic, "cdr", &bag::channel_metadata(topic))
            .map_err(|e| self.write_err(e))?;
        self.channels.insert(topic.to_string(), id);
        self.topic_types
            .insert(topic.to_string(), T::type_name().to_string());
        Ok(id)
    }

    /// Writes one message on `topic` with log and publish time `stamp`. The generic entry point
    /// under every `log_*` method; use it for topics of your own.
    pub fn write<T: RosMessage>(
        &mut self,
        topic: &str,
        stamp: Stamp,
        msg: &T,
    ) -> Result<(), RunLogError> {
        self.write_message(topic, stamp, msg)
    }

    /// The one-message topics (metadata, the map's landmarks), stamped with the run's earliest
    /// stamp.
    fn write_pending(&mut self, stamp: Stamp) -> Result<(), RunLogError> {
        if let Some(json) = self.pending_metadata.take() {
            self.write_message(topics::RUN_METADATA, stamp, &StringMsg { data: json })?;
        }
        if let Some(mut landmarks) = self.pending_map_landmarks.take() {
            landmarks.header.stamp = stamp.into();
            self.write_message(topics::MAP_LANDMARKS, stamp, &landmarks)?;
        }
        Ok(())
    }

    fn write_message<T: RosMessage>(
        &mut self,
        topic: &str,
        stamp: Stamp,
        msg: &T,
    ) -> Result<(), RunLogError> {
        let log_time = u64::try_from(stamp.nanos).map_err(|_| RunLogError::NegativeStamp {
            path: self.path.clone(),
            topic: topic.to_string(),
            nanos: stamp.nanos,
        })?;
        let data = encode_cdr(msg).map_err(|source| RunLogError::Encode {
            path: self.path.clone(),
            topic: topic.to_string(),
            source,
        })?;
        let channel_id = self.channel::<T>(topic)?;
        let seq = self.sequences.entry(channel_id).or_insert(0);
        let sequence = *seq;
        *seq = seq.wrapping_add(1);
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence,
                    log_time,
                    publish_time: log_time,
                },
                &data,
            )
            .map_err(|e| self.write_err(e))?;
        self.messages += 1;
        *self.per_topic.entry(topic.to_string()).or_insert(0) += 1;
        self.span_ns = Some(match self.span_ns {
            None => (log_time, log_time),
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
        });
        if self.last_flush.elapsed()
            >= Duration::from_secs_f64(self.options.flush_interval_s.max(0.0))
        {
            self.flush()?;
        }
        Ok(())
    }

    /// Closes the open chunk and writes everything through to the OS, so it survives a crash.
    pub fn flush(&mut self) -> Result<(), RunLogError> {
        self.writer.flush().map_err(|e| self.write_err(e))?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Odometry (`/odom`, `nav_msgs/Odometry`, frames `odom` -> `base_link`, pose covariance
    /// rotated into `odom`) and its `odom -> base_link` transform on `/tf`. A reading with a
    /// non-finite pose (fault injection) is logged on `/odom` only: TF must not carry NaN.
    pub fn log_odometry(&mut self, reading: &OdometryReading) -> Result<(), RunLogError> {
        let (v, w) = reading
            .twist
            .map_or((0.0, 0.0), |t| (t.linear_mps, t.angular_radps));
        let stamp = reading.sample.stamp;
        let msg = odometry_from_sample(&reading.sample, &reading.covariance_body, v, w);
        self.write(topics::ODOMETRY, stamp, &msg)?;
        let p = &reading.sample.odom_from_robot;
        if p.translation.vector.iter().all(|x| x.is_finite()) && p.rotation.angle().is_finite() {
            let tf = TfMessage {
                transforms: vec![TransformStamped {
                    header: Header::new(stamp, "odom"),
                    child_frame_id: "base_link".into(),
                    transform: transform_from_pose2(p),
                }],
            };
            self.write(topics::TF, stamp, &tf)?;
        }
        Ok(())
    }

    /// One detection with its masked flag (`/brule/detections`).
    pub fn log_detection(&mut self, detection: &DetectionReport) -> Result<(), RunLogError> {
        let msg: TagDetection =
            tag_detection_from_range_bearing(&detection.observation, detection.masked);
        self.write(topics::DETECTIONS, detection.observation.stamp, &msg)
    }

    /// Several detections (one frame's worth).
    pub fn log_detections(&mut self, detections: &[DetectionReport]) -> Result<(), RunLogError> {
        detections.iter().try_for_each(|d| self.log_detection(d))
    }

    /// The online estimate (`/estimate`, covariance rotated into `map`) and the `map -> odom`
    /// transform (`/tf`).
    pub fn log_estimate(&mut self, estimate: &EstimateReport) -> Result<(), RunLogError> {
        let msg = PoseWithCovarianceStamped {
            header: Header::new(estimate.stamp, "map"),
            pose: pose_with_body_covariance(&estimate.map_from_robot, &estimate.covariance_body),
        };
        self.write(topics::ESTIMATE, estimate.stamp, &msg)?;
        let tf = TfMessage {
            transforms: vec![TransformStamped {
                header: Header::new(estimate.stamp, "map"),
                child_frame_id: "odom".into(),
                transform: transform_from_pose2(&estimate.map_from_odom),
            }],
        };
        self.write(topics::TF, estimate.stamp, &tf)
    }

    /// The plan: `/plan` (`nav_msgs/Path`) and `/brule/plan` (node ids, planner name from the
    /// metadata). `expected_uncertainty` is the planner's metric at the goal, if known.
    pub fn log_plan(
        &mut self,
        plan: &PlanReport,
        expected_uncertainty: Option<f64>,
    ) -> Result<(), RunLogError> {
        let header = Header::new(plan.stamp, "map");
        let path = PathMsg {
            header: header.clone(),
            poses: plan
                .map_from_waypoints
                .iter()
                .map(|p| PoseStamped {
                    header: header.clone(),
                    pose: pose_from_pose2(p),
                })
                .collect(),
        };
        self.write(topics::PLAN_PATH, plan.stamp, &path)?;
        let info = PlanInfo {
            header,
            planner: self.planner.clone(),
            node_ids: plan
                .node_ids
                .iter()
                .map(|&n| i64::try_from(n).unwrap_or(i64::MAX))
                .collect(),
            waypoints: plan
                .map_from_waypoints
                .iter()
                .map(|p| Point {
                    x: p.translation.vector.x,
                    y: p.translation.vector.y,
                    z: 0.0,
                })
                .collect(),
            expected_uncertainty: nan_if_none(expected_uncertainty),
        };
        self.write(topics::PLAN_INFO, plan.stamp, &info)
    }

    /// A velocity command (`/cmd_vel`, `TwistStamped`, frame `base_link`).
    pub fn log_command(&mut self, cmd: &VelocityCommand) -> Result<(), RunLogError> {
        let msg = TwistStamped {
            header: Header::new(cmd.stamp, "base_link"),
            twist: Twist {
                linear: Vector3 {
                    x: cmd.linear_mps,
                    y: 0.0,
                    z: 0.0,
                },
                angular: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: cmd.angular_radps,
                },
            },
        };
        self.write(topics::COMMAND, cmd.stamp, &msg)
    }

    /// A body-relative pose goal (`/brule/pose_goal`, `PoseStamped` in `base_link`).
    pub fn log_pose_goal(&mut self, goal: &BodyPoseGoal) -> Result<(), RunLogError> {
        let msg = PoseStamped {
            header: Header::new(goal.stamp, "base_link"),
            pose: pose_from_pose2(&goal.robot_from_goal),
        };
        self.write(topics::POSE_GOAL, goal.stamp, &msg)
    }

    /// The executor's state (`/brule/executor`).
    pub fn log_executor_state(&mut self, s: &ExecutorStateRecord) -> Result<(), RunLogError> {
        let msg = ExecutorState {
            header: Header::new(s.stamp, "map"),
            state: s.state.clone(),
            target_index: s
                .target_index
                .and_then(|i| i32::try_from(i).ok())
                .unwrap_or(-1),
            plan_node_count: u32::try_from(s.plan_node_count).unwrap_or(u32::MAX),
            distance_to_target_m: nan_if_none(s.distance_to_target_m),
            heading_error_rad: nan_if_none(s.heading_error_rad),
            detail: s.detail.clone(),
        };
        self.write(topics::EXECUTOR, s.stamp, &msg)
    }

    /// A watchdog event (`/brule/watchdog`).
    pub fn log_event(&mut self, e: &WatchdogRecord) -> Result<(), RunLogError> {
        let msg = WatchdogEvent {
            header: Header::new(e.stamp, "base_link"),
            source: e.source.clone(),
            kind: e.kind.clone(),
            age_s: nan_if_none(e.age_s),
            detail: e.detail.clone(),
        };
        self.write(topics::WATCHDOG, e.stamp, &msg)
    }

    /// Health lines (`/diagnostics`), all stamped with the first line's stamp.
    pub fn log_health(&mut self, health: &[HealthReport]) -> Result<(), RunLogError> {
        let Some(first) = health.first() else {
            return Ok(());
        };
        let msg = DiagnosticArray {
            header: Header::new(first.stamp, ""),
            status: health
                .iter()
                .map(|h| DiagnosticStatus {
                    level: match h.level {
                        HealthLevel::Ok => DiagnosticStatus::OK,
                        HealthLevel::Warn => DiagnosticStatus::WARN,
                        HealthLevel::Error => DiagnosticStatus::ERROR,
                        HealthLevel::Stale => DiagnosticStatus::STALE,
                    },
                    name: h.name.clone(),
                    message: h.message.clone(),
                    hardware_id: String::new(),
                    values: Vec::new(),
                })
                .collect(),
        };
        self.write(topics::DIAGNOSTICS, first.stamp, &msg)
    }

    /// A `/diagnostics` message (see [`super::diagnostics`]).
    pub fn log_diagnostics(&mut self, d: &DiagnosticArray) -> Result<(), RunLogError> {
        self.write(topics::DIAGNOSTICS, d.header.stamp.into(), d)
    }

    /// The online landmark estimates (`/brule/landmarks`): (tag id, map position m,
    /// 2x2 covariance m^2).
    pub fn log_landmarks(
        &mut self,
        stamp: Stamp,
        landmarks: &[(u32, Vector2<f64>, Matrix2<f64>)],
    ) -> Result<(), RunLogError> {
        let msg = LandmarkArray {
            header: Header::new(stamp, "map"),
            tag_ids: landmarks.iter().map(|l| l.0).collect(),
            x_m: landmarks.iter().map(|l| l.1.x).collect(),
            y_m: landmarks.iter().map(|l| l.1.y).collect(),
            covariance: landmarks
                .iter()
                .flat_map(|l| [l.2[(0, 0)], l.2[(0, 1)], l.2[(1, 1)]])
                .collect(),
        };
        self.write(topics::LANDMARKS, stamp, &msg)
    }

    /// The simulator's true robot pose (`/brule/ground_truth`, map frame). Sim only.
    pub fn log_ground_truth(
        &mut self,
        stamp: Stamp,
        map_from_robot: &Pose2,
    ) -> Result<(), RunLogError> {
        let msg = PoseStamped {
            header: Header::new(stamp, "map"),
            pose: pose_from_pose2(map_from_robot),
        };
        self.write(topics::GROUND_TRUTH, stamp, &msg)
    }

    /// A raw camera frame (`/camera<i>/image_raw`, mono8), only if `log_images` is on;
    /// otherwise a no-op. Returns whether it was written.
    pub fn log_image(&mut self, frame: &Frame) -> Result<bool, RunLogError> {
        if !self.options.log_images {
            return Ok(false);
        }
        let msg = Image {
            header: Header::new(frame.stamp(), format!("camera{}_optical", frame.camera())),
            height: frame.height(),
            width: frame.width(),
            encoding: "mono8".into(),
            is_bigendian: 0,
            step: frame.stride(),
            data: frame.data().to_vec(),
        };
        self.write(&topics::image(frame.camera()), frame.stamp(), &msg)?;
        Ok(true)
    }

    /// Finishes the file (last chunk, indexes, summary, footer) and reports what was written.
    pub fn close(mut self) -> Result<LogSummary, RunLogError> {
        // The earliest stamp of the run (0 when nothing else was written: there is no run
        // stamp to take).
        let earliest = self.span_ns.map_or(0, |(first, _)| first);
        self.write_pending(Stamp {
            nanos: i64::try_from(earliest).unwrap_or(i64::MAX),
        })?;
        self.writer.finish().map_err(|e| self.write_err(e))?;
        let path = self.path.clone();
        let messages = self.messages;
        let per_topic = std::mem::take(&mut self.per_topic);
        let mut inner = self.writer.into_inner();
        std::io::Write::flush(&mut inner).map_err(|source| RunLogError::Io {
            path: path.clone(),
            what: "flushing run log",
            source,
        })?;
        let bytes = inner
            .get_ref()
            .metadata()
            .map(|m| m.len())
            .map_err(|source| RunLogError::Io {
                path: path.clone(),
                what: "reading run log size",
                source,
            })?;
        if let Some(dir) = &self.bag_dir {
            write_bag_metadata(
                dir,
                &path,
                &self.run_id,
                &self.topic_types,
                self.span_ns,
                &per_topic,
            )?;
        }
        Ok(LogSummary {
            path,
            bag_dir: self.bag_dir.clone(),
            messages,
            per_topic,
            bytes,
        })
    }
}

/// Writes `metadata.yaml` of the bag directory `dir` for the MCAP file `mcap` (written last, as
/// rosbag2 does).
fn write_bag_metadata(
    dir: &Path,
    mcap: &Path,
    run_id: &str,
    topic_types: &BTreeMap<String, String>,
    span_ns: Option<(u64, u64)>,
    per_topic: &BTreeMap<String, u64>,
) -> Result<(), RunLogError> {
    let records: Vec<TopicRecord> = topic_types
        .iter()
        .map(|(topic, type_name)| TopicRecord {
            topic: topic.clone(),
            type_name: type_name.clone(),
            count: per_topic.get(topic).copied().unwrap_or(0),
        })
        .collect();
    let file_name = mcap
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let custom = BTreeMap::from([
        ("brule_run_id".to_string(), run_id.to_string()),
        (
            "brule_log_format".to_string(),
            super::LOG_FORMAT_VERSION.to_string(),
        ),
    ]);
    let meta = bag::bag_metadata(&file_name, &records, span_ns, custom);
    let path = dir.join(bag::METADATA_FILE);
    let text = serde_saphyr::to_string(&meta).map_err(|e| RunLogError::Write {
        path: path.clone(),
        message: format!("bag metadata: {e}"),
    })?;
    std::fs::write(&path, text).map_err(|source| RunLogError::Io {
        path,
        what: "cannot write the bag metadata",
        source,
    })
}

fn telemetry_err(e: RunLogError) -> SensorError {
    SensorError::Transport {
        name: "runlog".into(),
        message: e.to_string(),
    }
}

/// A run log is a telemetry sink: the runtime can hand it everything it publishes.
impl Telemetry for RunLog {
    fn publish_estimate(&mut self, estimate: &EstimateReport) -> Result<(), SensorError> {
        self.log_estimate(estimate).map_err(telemetry_err)
    }
    fn publish_plan(&mut self, plan: &PlanReport) -> Result<(), SensorError> {
        self.log_plan(plan, None).map_err(telemetry_err)
    }
    fn publish_detections(&mut self, detections: &[DetectionReport]) -> Result<(), SensorError> {
        self.log_detections(detections).map_err(telemetry_err)
    }
    fn publish_health(&mut self, health: &[HealthReport]) -> Result<(), SensorError> {
        self.log_health(health).map_err(telemetry_err)
    }
}
