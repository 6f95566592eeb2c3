//! Run logs: one MCAP file per run, readable by ROS 2 tools and by [`read_run_log`].
//!
//! What flows in: everything the runtime sees and decides (odometry, every tag detection with
//! its masked flag, the estimate, the plan, commands, executor state, watchdog events, health,
//! optionally raw images) plus the run's metadata (config, map, LEPD, presence configuration,
//! seeds, crate version). What flows out: a chunked MCAP file, and on reading, typed
//! [`RunLogData`] for the offline analysis.
//!
//! File layout (the `ros2` MCAP profile, as `rosbag2_storage_mcap` writes it):
//! - every message is CDR (`cdr` message encoding, `CDR_LE` header) with a `ros2msg` schema
//!   carrying its dependency sections, standard types where one exists and `brule_msgs/*`
//!   otherwise (see [`crate::msgs`]), so Foxglove, `ros2 bag`, rerun and Python `rosbags` decode
//!   every topic from the schemas embedded in the file;
//! - the run metadata is an MCAP Metadata record named [`METADATA_NAME`] (string map: the whole
//!   [`RunMetadata`] as JSON under `json`, plus the raw config and map texts under their own
//!   keys so `mcap info`-style tools show them), and the same JSON once on
//!   [`topics::RUN_METADATA`] as `std_msgs/String` for readers that ignore metadata records,
//!   stamped with the run's earliest stamp so that a reader in time order meets it first
//!   (written when the log is closed; [`recover_log`] writes it for a log never closed);
//! - chunks are zstd-compressed, closed when they exceed `chunk_size_bytes` or when
//!   `flush_interval_s` of wall time has passed since the last flush, and written through to the
//!   OS at each close: a run killed with SIGKILL leaves a file that [`read_run_log`] reads back
//!   up to its last complete chunk (at most ~`flush_interval_s` of data lost).
//!
//! Damage: chunks are independent and each carries a CRC of its records, so a log damaged in
//! the middle (a flipped bit) loses only what the damage touched. [`read_raw`] skips a chunk
//! that does not check out, resumes after damaged records at the next record that does
//! (`resync`), takes the schemas and channels of a lost chunk from the summary section's
//! repeats, and reports every damaged stretch ([`DamagedRegion`]: bytes, reason, log-time
//! range, messages lost per topic when the file's indexes tell); [`read_run_log`] (so
//! `brule analyze`) and [`recover_log`] (`brule log recover`) read logs through it. Modules:
//! `wire` (record layout checks), `chunk` (decoding one chunk), `resync`, `summary`, `scan`
//! (the raw scan), `reader` (types and the typed pass).
//!
//! - pose covariances are in the header's frame (format version 2; version 0/1 logs carried the
//!   body-frame matrix and are read as such, see [`RunMetadata::format_version`]), `/tf` holds
//!   `map -> odom` and `odom -> base_link`;
//! - with [`RunLogOptions::rosbag2`] (what `brule run --log` uses) the log is a rosbag2 bag
//!   directory with `metadata.yaml`, every channel carrying its `offered_qos_profiles`
//!   ([`bag`]).
//!
//! Topics and types are listed in [`topics`].

pub mod bag;
mod chunk;
pub mod diagnostics;
mod raw;
mod reader;
mod recover;
mod replan_note;
mod resync;
mod scan;
mod summary;
mod wire;
mod writer;

pub use chunk::MAX_CHUNK_UNCOMPRESSED_BYTES;
pub use reader::{
    DamagedRegion, LoggedMessage, LoggedPlan, RawLog, RunLogData, SalvagedTail, parse_raw,
    parse_run_log, read_raw, read_run_log, topic_types,
};
pub use recover::{RecoverReport, recover_log};
pub use replan_note::{adopted_note, parse_adopted_note};
pub use writer::{ExecutorStateRecord, LogSummary, RunLog, RunLogOptions, WatchdogRecord};

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::msgs::MsgError;

/// Name of the MCAP Metadata record holding the [`RunMetadata`].
pub const METADATA_NAME: &str = "brule_run";

/// The run-log format this build writes ([`RunMetadata::format_version`]): 2 = pose
/// covariances in the header frame, `odom -> base_link` on `/tf`, the metadata message at the
/// run's earliest stamp.
pub const LOG_FORMAT_VERSION: u32 = 2;

/// Topic names and the message type each carries.
pub mod topics {
    /// `nav_msgs/msg/Odometry`: `odom -> base_link`, pose covariance in `odom`, body twist.
    pub const ODOMETRY: &str = "/odom";
    /// `brule_msgs/msg/TagDetection`: every detection, with its masked flag.
    pub const DETECTIONS: &str = "/brule/detections";
    /// `geometry_msgs/msg/PoseWithCovarianceStamped`: the online estimate, map frame, its
    /// (x, y, yaw) covariance in the map frame.
    pub const ESTIMATE: &str = "/estimate";
    /// `tf2_msgs/msg/TFMessage`: `map -> odom` from the estimate and `odom -> base_link` from
    /// the odometry (REP-105).
    pub const TF: &str = "/tf";
    /// `nav_msgs/msg/Path`: the plan's node poses in the map frame.
    pub const PLAN_PATH: &str = "/plan";
    /// `brule_msgs/msg/PlanInfo`: the plan's node ids, positions and planner.
    pub const PLAN_INFO: &str = "/brule/plan";
    /// `geometry_msgs/msg/TwistStamped`: velocity commands sent to the base.
    pub const COMMAND: &str = "/cmd_vel";
    /// `geometry_msgs/msg/PoseStamped`: body-relative pose goals (frame `base_link`).
    pub const POSE_GOAL: &str = "/brule/pose_goal";
    /// `brule_msgs/msg/ExecutorState`.
    pub const EXECUTOR: &str = "/brule/executor";
    /// `brule_msgs/msg/WatchdogEvent`.
    pub const WATCHDOG: &str = "/brule/watchdog";
    /// `diagnostic_msgs/msg/DiagnosticArray`: once a second, the watchdog's state, the
    /// estimator's counts and the detector's (see [`super::diagnostics`]).
    pub const DIAGNOSTICS: &str = "/diagnostics";
    /// `brule_msgs/msg/LandmarkArray`: the online landmark estimates (map frame, marginal
    /// covariances), about once a second.
    pub const LANDMARKS: &str = "/brule/landmarks";
    /// `brule_msgs/msg/LandmarkArray`: the map's landmarks as mapped (map frame, covariance
    /// 0: the positions as given), once, with the run metadata (transient-local).
    pub const MAP_LANDMARKS: &str = "/brule/map_landmarks";
    /// `geometry_msgs/msg/PoseStamped`: the simulator's true robot pose, map frame (sim only).
    pub const GROUND_TRUTH: &str = "/brule/ground_truth";
    /// `std_msgs/msg/String`: the [`super::RunMetadata`] as JSON, once at the start.
    pub const RUN_METADATA: &str = "/brule/run_metadata";
    /// `std_msgs/msg/String`: each presence declaration in words (replanning on observed
    /// presence), stamped when it was made.
    pub const PRESENCE: &str = "/brule/presence";
    /// `std_msgs/msg/String`: each replan in words (asked, made or failed, switched to).
    pub const REPLAN: &str = "/brule/replan";

    /// `sensor_msgs/msg/Image` topic of camera `index` (mono8), logged only when enabled.
    pub fn image(index: usize) -> String {
        format!("/camera{index}/image_raw")
    }

    /// A message type's ROS name (`RosMessage::type_name` of the type).
    pub type TypeName = fn() -> &'static str;

    /// The one table of this project's topics and the message type each carries, read by
    /// both sides: the writer refuses a message of another type on one of these topics
    /// ([`super::RunLogError::WrongMessageType`]) and [`super::topic_types`] lists it.
    pub const TABLE: &[(&str, TypeName)] = &[
        (ODOMETRY, <Odometry as RosMessage>::type_name),
        (DETECTIONS, <TagDetection as RosMessage>::type_name),
        (
            ESTIMATE,
            <PoseWithCovarianceStamped as RosMessage>::type_name,
        ),
        (TF, <TfMessage as RosMessage>::type_name),
        (PLAN_PATH, <PathMsg as RosMessage>::type_name),
        (PLAN_INFO, <PlanInfo as RosMessage>::type_name),
        (COMMAND, <TwistStamped as RosMessage>::type_name),
        (POSE_GOAL, <PoseStamped as RosMessage>::type_name),
        (EXECUTOR, <ExecutorState as RosMessage>::type_name),
        (WATCHDOG, <WatchdogEvent as RosMessage>::type_name),
        (DIAGNOSTICS, <DiagnosticArray as RosMessage>::type_name),
        (LANDMARKS, <LandmarkArray as RosMessage>::type_name),
        (MAP_LANDMARKS, <LandmarkArray as RosMessage>::type_name),
        (GROUND_TRUTH, <PoseStamped as RosMessage>::type_name),
        (RUN_METADATA, <StringMsg as RosMessage>::type_name),
        (PRESENCE, <StringMsg as RosMessage>::type_name),
        (REPLAN, <StringMsg as RosMessage>::type_name),
    ];

    /// The message type `topic` carries in a run log: from [`TABLE`], or `sensor_msgs/msg/Image`
    /// for a camera's image topic; `None` for a topic of the user's own.
    pub fn message_type(topic: &str) -> Option<&'static str> {
        if let Some((_, type_name)) = TABLE.iter().find(|(t, _)| *t == topic) {
            return Some(type_name());
        }
        let index = topic.strip_prefix("/camera")?.strip_suffix("/image_raw")?;
        index
            .parse::<usize>()
            .is_ok()
            .then(<Image as RosMessage>::type_name)
    }

    use crate::msgs::RosMessage;
    use crate::msgs::brule_msgs::{
        ExecutorState, LandmarkArray, PlanInfo, TagDetection, WatchdogEvent,
    };
    use crate::msgs::diagnostic_msgs::DiagnosticArray;
    use crate::msgs::geometry_msgs::{PoseStamped, PoseWithCovarianceStamped, TwistStamped};
    use crate::msgs::nav_msgs::{Odometry, Path as PathMsg};
    use crate::msgs::sensor_msgs::Image;
    use crate::msgs::std_msgs::StringMsg;
    use crate::msgs::tf2_msgs::TfMessage;
}

/// A landmark of the run's map and whether it was physically present in this run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LandmarkInfo {
    /// The tag id.
    pub tag_id: u32,
    /// Mapped position, map frame, metres.
    pub x_m: f64,
    /// Mapped position, map frame, metres.
    pub y_m: f64,
    /// True when the landmark existed in the (simulated) world of this run. When the run's
    /// [`RunMetadata::presence_known`] is false this is only what the run assumed.
    pub present: bool,
}

/// Everything needed to interpret and reproduce a run, stored once per log.
///
/// `estimator` and `prior` hold the estimator's configuration and prior map as JSON (the
/// serde form of `crate::estimation`'s types), so the offline re-estimate runs the same filter
/// from the same prior; `Value::Null` when the runtime did not provide them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RunMetadata {
    /// The log format ([`LOG_FORMAT_VERSION`] for logs written by this build). Absent in logs of
    /// earlier builds, which read as 0: their pose covariances are body-frame.
    #[serde(default)]
    pub format_version: u32,
    /// `CARGO_PKG_VERSION` of the binary that wrote the log.
    pub crate_version: String,
    /// A name for the run (unique within a trial), e.g. `brule-present206-r0`.
    pub run_id: String,
    /// Planner that made the plan: `brule`, `brule-e`, `brm`, ...
    pub planner: String,
    /// Path of the launch config as given, and its full text.
    pub config_path: String,
    /// Full text of the launch config.
    pub config_yaml: String,
    /// Path of the map file, and its full text.
    pub map_path: String,
    /// Full text of the map file.
    pub map_yaml: String,
    /// The LEPD over landmark presence (its description or YAML).
    pub lepd: String,
    /// Whether the world's landmark presence is known (simulation: yes; a real robot: no, and
    /// then `present_tag_ids`/`absent_tag_ids` are empty and say nothing). Absent in earlier
    /// logs: read as known.
    #[serde(default = "known")]
    pub presence_known: bool,
    /// Tag ids physically present in this run's world.
    pub present_tag_ids: Vec<u32>,
    /// Tag ids physically absent in this run's world.
    pub absent_tag_ids: Vec<u32>,
    /// Tag ids the online estimator ignored (masked), e.g. the planner's sampled absent set.
    pub ignored_tag_ids: Vec<u32>,
    /// Every seed used, by role (`world`, `planner`, `odometry_noise`, ...).
    pub seeds: BTreeMap<String, u64>,
    /// The map's landmarks with their presence in this run.
    pub landmarks: Vec<LandmarkInfo>,
    /// The goal position, map frame, metres, when known.
    pub goal_xy_m: Option<[f64; 2]>,
    /// Estimator configuration (serde JSON of `estimation::EstimatorConfig`).
    pub estimator: serde_json::Value,
    /// The estimator's prior map (serde JSON of `estimation::PriorMap`).
    pub prior: serde_json::Value,
    /// Anything else worth keeping (free-form key/value).
    pub extra: BTreeMap<String, String>,
}

fn known() -> bool {
    true
}

impl Default for RunMetadata {
    /// Empty metadata of the current format, presence known.
    fn default() -> Self {
        Self {
            format_version: LOG_FORMAT_VERSION,
            crate_version: String::new(),
            run_id: String::new(),
            planner: String::new(),
            config_path: String::new(),
            config_yaml: String::new(),
            map_path: String::new(),
            map_yaml: String::new(),
            lepd: String::new(),
            presence_known: true,
            present_tag_ids: Vec::new(),
            absent_tag_ids: Vec::new(),
            ignored_tag_ids: Vec::new(),
            seeds: BTreeMap::new(),
            landmarks: Vec::new(),
            goal_xy_m: None,
            estimator: serde_json::Value::Null,
            prior: serde_json::Value::Null,
            extra: BTreeMap::new(),
        }
    }
}

impl RunMetadata {
    /// The same metadata for a run whose world's presence is unknown (a real robot): no present
    /// or absent ids, `presence_known` false, every landmark marked present as mapped (what the
    /// run assumed, not what was observed).
    pub fn with_presence_unknown(mut self) -> Self {
        self.presence_known = false;
        self.present_tag_ids.clear();
        self.absent_tag_ids.clear();
        for l in &mut self.landmarks {
            l.present = true;
        }
        self
    }

    /// Metadata with this crate's version filled in and everything else empty.
    pub fn new(run_id: impl Into<String>, planner: impl Into<String>) -> Self {
        Self {
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            run_id: run_id.into(),
            planner: planner.into(),
            ..Self::default()
        }
    }
}

/// Errors writing or reading a run log. Each names the file.
#[derive(Debug, thiserror::Error)]
pub enum RunLogError {
    /// The file could not be created, read or written.
    #[error("{}: {what}: {source}", path.display())]
    Io {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// The MCAP layer failed while writing.
    #[error("{}: writing MCAP: {message}", path.display())]
    Write { path: PathBuf, message: String },
    /// The file is empty.
    #[error("{}: empty file (0 bytes): not an MCAP run log", path.display())]
    Empty { path: PathBuf },
    /// The file does not start with the MCAP magic bytes.
    #[error("{}: not an MCAP file (the first bytes are not the MCAP magic)", path.display())]
    NotMcap { path: PathBuf },
    /// The file is cut off before any message could be recovered.
    #[error(
        "{}: truncated MCAP ({len} bytes): nothing recoverable before the cut ({reason})",
        path.display()
    )]
    Truncated {
        path: PathBuf,
        len: u64,
        reason: String,
    },
    /// A log from which not one message could be recovered (`brule log recover` refuses to
    /// write an empty log).
    #[error("{}: nothing recovered: not one complete message in the file ({reason})", path.display())]
    NothingRecovered { path: PathBuf, reason: String },
    /// A valid MCAP file that this project did not write (no `brule_run` metadata).
    #[error("{}: an MCAP file but not a brule run log: {reason}", path.display())]
    NotRunLog { path: PathBuf, reason: String },
    /// A message on a known topic failed to decode.
    #[error("{}: message {sequence} on {topic}: {source}", path.display())]
    Decode {
        path: PathBuf,
        topic: String,
        sequence: u32,
        #[source]
        source: MsgError,
    },
    /// The metadata record is present but not valid.
    #[error("{}: run metadata: {message}", path.display())]
    BadMetadata { path: PathBuf, message: String },
    /// A stamp before the epoch cannot be an MCAP log time.
    #[error("{}: negative stamp {nanos} ns on {topic}", path.display())]
    NegativeStamp {
        path: PathBuf,
        topic: String,
        nanos: i64,
    },
    /// A message of another type than [`topics::TABLE`] gives for its topic.
    #[error("{}: {topic} carries {expected}, not {got}", path.display())]
    WrongMessageType {
        path: PathBuf,
        topic: String,
        expected: &'static str,
        got: &'static str,
    },
    /// A message could not be encoded.
    #[error("{}: encoding a message for {topic}: {source}", path.display())]
    Encode {
        path: PathBuf,
        topic: String,
        #[source]
        source: MsgError,
    },
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_bag;
#[cfg(test)]
mod tests_damage;
