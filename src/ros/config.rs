//! The `ros:` section of a launch config: DDS domain and network, distribution wire format,
//! topic names, frames and size bounds. Typed, `deny_unknown_fields`, validated once at load
//! ([`RosConfig::validate`]) with errors naming the file and the key.
//!
//! What flows in: YAML (through the runtime's launch config) and the environment
//! (`ROS_DOMAIN_ID`). What flows out: a validated [`RosConfig`] and a resolved domain id.

use std::net::Ipv4Addr;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::ConfigError;

/// Highest DDS domain id whose RTPS ports fit in 16 bits with the standard port mapping
/// (7400 + 250 * domain + offsets). ROS 2 documents 0..=101 and 215..=232 as safe on Linux.
pub const MAX_DOMAIN_ID: u16 = 232;

/// Default bound on one received image's pixel buffer: 8 MiB holds a 1920x1080 rgb8 frame
/// (6.2 MB) with margin; anything larger is rejected and counted, never allocated twice.
pub const DEFAULT_MAX_IMAGE_BYTES: usize = 8 * 1024 * 1024;

/// Default of [`RosConfig::startup_timeout_s`]: how long a ROS run waits for its first
/// estimate (odometry, every camera and the estimator fresh) before it gives up, s. Discovery
/// with a Cyclone or Fast DDS peer on the same host takes about 1-2 s; 10 s leaves room for a
/// robot whose drivers start at the same time.
pub const DEFAULT_STARTUP_TIMEOUT_S: f64 = 10.0;

/// Accepted range of [`RosConfig::startup_timeout_s`], s: at least one discovery round trip
/// (SPDP announcements go out every few hundred ms at start), at most ten minutes (a robot that
/// has not produced data by then is not coming up; waiting longer hides the fault).
pub const STARTUP_TIMEOUT_RANGE_S: std::ops::RangeInclusive<f64> = 0.5..=600.0;

/// Default of [`RosConfig::service_timeout_s`]: how long one call of a robot driver's service
/// (`claim`, `power_on`, `stand`, ...) may take, s. Spot stands up in 2-4 s; power-on of the
/// motors takes up to about 10 s on a cold robot, so 20 s leaves room without hiding a fault.
pub const DEFAULT_SERVICE_TIMEOUT_S: f64 = 20.0;

/// Accepted range of [`RosConfig::service_timeout_s`], s.
pub const SERVICE_TIMEOUT_RANGE_S: std::ops::RangeInclusive<f64> = 0.5..=300.0;

/// Default depth of every subscription's DDS history (keep-last): small, so a slow consumer
/// sees the newest data, not a backlog.
pub const DEFAULT_SENSOR_QUEUE_DEPTH: usize = 2;

/// Which ROS 2 distribution family the peers run. It fixes the wire format of GIDs in the
/// graph discovery topic (`ros_discovery_info`), which changed in Iron: Humble peers need
/// the 24-byte pre-Iron format or they do not list our node (`ros2 node list`).
///
/// The format is compiled into ros2-client, so this choice is checked against the build:
/// `jazzy` (the default build, also right for Iron, Kilted, Rolling) or `humble` (build with
/// `cargo build --no-default-features --features humble`; also right for Galactic).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RosDistroFamily {
    /// Iron, Jazzy and newer: 16-byte GIDs.
    Jazzy,
    /// Galactic and Humble: 24-byte GIDs (ros2-client's pre-Iron wire format).
    Humble,
}

impl RosDistroFamily {
    /// The family this binary was compiled for (the ros2-client distribution feature).
    pub fn compiled() -> Self {
        if ros2_client::COMPILED_ROS_DISTRO >= ros2_client::RosDistro::Iron {
            RosDistroFamily::Jazzy
        } else {
            RosDistroFamily::Humble
        }
    }

    /// The cargo feature that selects this family.
    pub fn cargo_feature(self) -> &'static str {
        match self {
            RosDistroFamily::Jazzy => "jazzy",
            RosDistroFamily::Humble => "humble",
        }
    }
}

/// How subscriptions ask for delivery. `best_effort` matches both best-effort (ROS "sensor
/// data" QoS, usual for cameras) and reliable publishers; `reliable` matches only reliable ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorReliability {
    /// Accept samples from any publisher; lost samples are not repaired.
    BestEffort,
    /// Ask for repair of lost samples; only reliable publishers match.
    Reliable,
}

/// Which velocity message the command publisher sends on `cmd_vel_topic`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CmdVelKind {
    /// `geometry_msgs/Twist` (Humble-era Nav2, most robot drivers).
    Twist,
    /// `geometry_msgs/TwistStamped` (Jazzy Nav2 default), stamped in `base_frame`.
    TwistStamped,
}

/// What `brule run` asks a Spot driver (spot_ros2) to do before the first command. The driver
/// ignores `cmd_vel` until its `claim`, `power_on` and `stand` services (std_srvs/Trigger)
/// succeeded, unless it was started with `auto_claim`, `auto_power_on`, `auto_stand`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpotSetup {
    /// Nothing: an operator (or the driver's `auto_*` parameters) prepared the robot.
    None,
    /// Call `claim`, `power_on` and `stand`, in that order, each within
    /// `service_timeout_s`; the run does not start unless all three succeed.
    ClaimPowerStand,
}

/// What `brule run` asks a Spot driver to do after the robot was stopped at the end of a run
/// (goal, abort or signal).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpotRelease {
    /// Nothing: the robot stays standing and claimed (an operator takes over).
    None,
    /// Call `sit`, then `release` (the lease goes back to the tablet or the next client).
    SitRelease,
}

/// How request and reply of a ROS 2 service are matched on the wire; it must be the peer
/// RMW's. rmw_fastrtps (Fast DDS, spot_ros2's default) and rmw_connextdds use the "enhanced"
/// mapping of the DDS-RPC specification (the request's sample identity travels as the reply's
/// related sample identity); rmw_cyclonedds puts a request header in the payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ServiceWireMapping {
    /// DDS-RPC enhanced (Fast DDS, Connext).
    Enhanced,
    /// rmw_cyclonedds's request header.
    Cyclone,
    /// DDS-RPC basic.
    Basic,
}

impl ServiceWireMapping {
    /// ros2-client's name for it.
    pub fn to_ros2_client(self) -> ros2_client::ServiceMapping {
        match self {
            ServiceWireMapping::Enhanced => ros2_client::ServiceMapping::Enhanced,
            ServiceWireMapping::Cyclone => ros2_client::ServiceMapping::Cyclone,
            ServiceWireMapping::Basic => ros2_client::ServiceMapping::Basic,
        }
    }
}

/// The topics of one camera. Image and info must share a stamp (ROS convention).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosCameraTopics {
    /// `sensor_msgs/Image` topic, e.g. `/cam0/image_raw`. Encodings accepted: mono8, rgb8,
    /// bgr8, rgba8, bgra8, yuv422 (UYVY), yuv422_yuy2 (YUYV); all are reduced to mono8.
    pub image_topic: String,
    /// `sensor_msgs/CameraInfo` topic, e.g. `/cam0/camera_info`.
    pub camera_info_topic: String,
}

fn default_networks() -> Vec<Ipv4Addr> {
    vec![Ipv4Addr::LOCALHOST]
}
fn default_namespace() -> String {
    "/".to_string()
}
fn default_node_name() -> String {
    "brule".to_string()
}
fn default_odom_topic() -> String {
    "/odom".to_string()
}
fn default_cmd_vel_topic() -> String {
    "/cmd_vel".to_string()
}
fn default_estimate_topic() -> String {
    "/brule/estimate".to_string()
}
fn default_plan_topic() -> String {
    "/brule/plan".to_string()
}
fn default_detections_topic() -> String {
    "/brule/tag_detections".to_string()
}
fn default_diagnostics_topic() -> String {
    "/diagnostics".to_string()
}
fn default_tf_topic() -> String {
    "/tf".to_string()
}
fn default_tf_static_topic() -> String {
    "/tf_static".to_string()
}
fn default_service_timeout_s() -> f64 {
    DEFAULT_SERVICE_TIMEOUT_S
}
fn default_map_frame() -> String {
    "map".to_string()
}
fn default_odom_frame() -> String {
    "odom".to_string()
}
fn default_base_frame() -> String {
    "base_link".to_string()
}
fn default_max_image_bytes() -> usize {
    DEFAULT_MAX_IMAGE_BYTES
}
fn default_queue_depth() -> usize {
    DEFAULT_SENSOR_QUEUE_DEPTH
}
fn default_startup_timeout_s() -> f64 {
    DEFAULT_STARTUP_TIMEOUT_S
}
fn default_true() -> bool {
    true
}
fn default_distro() -> RosDistroFamily {
    RosDistroFamily::compiled()
}
fn default_reliability() -> SensorReliability {
    SensorReliability::BestEffort
}
fn default_cmd_vel_kind() -> CmdVelKind {
    CmdVelKind::Twist
}
fn default_spot_setup() -> SpotSetup {
    SpotSetup::None
}
fn default_spot_release() -> SpotRelease {
    SpotRelease::None
}
fn default_service_mapping() -> ServiceWireMapping {
    ServiceWireMapping::Enhanced
}

/// The ROS 2 interface of the robot binary. Every key has a default; see
/// `launch-configs/spot-xavier.yaml` for the documented example.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosConfig {
    /// DDS domain. `null`/absent: the `ROS_DOMAIN_ID` environment variable, else 0
    /// (ros2-client reads neither; we do, see [`RosConfig::resolve_domain_id`]).
    #[serde(default)]
    pub domain_id: Option<u16>,
    /// Distribution family of the peers (GID wire format); must match the build.
    #[serde(default = "default_distro")]
    pub distro: RosDistroFamily,
    /// IPv4 addresses of the interfaces DDS may use. Default `[127.0.0.1]`: nothing leaves
    /// the machine. Add the robot's LAN address only on the robot.
    #[serde(default = "default_networks")]
    pub networks: Vec<Ipv4Addr>,
    /// Node namespace, absolute (`/` or `/robot1`).
    #[serde(default = "default_namespace")]
    pub namespace: String,
    /// Node name.
    #[serde(default = "default_node_name")]
    pub node_name: String,
    /// `nav_msgs/Odometry` input (`odom -> base_link`, REP-105). Also accepted as
    /// `odometry_topic` (the launch section's earlier spelling).
    #[serde(default = "default_odom_topic", alias = "odometry_topic")]
    pub odom_topic: String,
    /// Camera inputs, in the order of the robot's camera list (index = camera id).
    #[serde(default)]
    pub cameras: Vec<RosCameraTopics>,
    /// Velocity command output.
    #[serde(default = "default_cmd_vel_topic")]
    pub cmd_vel_topic: String,
    /// Message type on `cmd_vel_topic`.
    #[serde(default = "default_cmd_vel_kind")]
    pub cmd_vel_kind: CmdVelKind,
    /// `geometry_msgs/PoseWithCovarianceStamped` estimate output, in `map_frame`.
    #[serde(default = "default_estimate_topic")]
    pub estimate_topic: String,
    /// `nav_msgs/Path` plan output, in `map_frame`.
    #[serde(default = "default_plan_topic")]
    pub plan_topic: String,
    /// Tag detections output (`brule_msgs/TagDetectionArray`, see `ros::detections`).
    #[serde(default = "default_detections_topic")]
    pub detections_topic: String,
    /// `diagnostic_msgs/DiagnosticArray` output.
    #[serde(default = "default_diagnostics_topic")]
    pub diagnostics_topic: String,
    /// A simulator's true pose (`geometry_msgs/PoseStamped`, map frame; `brule simulate`
    /// publishes it on `/brule/ground_truth`): when set, `brule run` subscribes and writes it
    /// into the run log, so the analysis reports the true goal error of a hardware-in-the-loop
    /// run. Nothing in the stack reads it. Default: none (a real robot has no truth).
    #[serde(default)]
    pub ground_truth_topic: Option<String>,
    /// Publish the `map -> odom` transform on `tf_topic` (REP-105: only one node may).
    #[serde(default = "default_true")]
    pub publish_tf: bool,
    /// Also publish `odom_frame -> base_frame` on `tf_topic` from each odometry message
    /// received. Off by default: the robot's driver usually publishes it, and two publishers
    /// of one transform make TF jump (REP-105).
    #[serde(default)]
    pub publish_odom_tf: bool,
    /// How long `brule run` waits for the first estimate (every input fresh) before it aborts,
    /// s, in [`STARTUP_TIMEOUT_RANGE_S`] (default [`DEFAULT_STARTUP_TIMEOUT_S`]).
    #[serde(default = "default_startup_timeout_s")]
    pub startup_timeout_s: f64,
    /// `tf2_msgs/TFMessage` output.
    #[serde(default = "default_tf_topic")]
    pub tf_topic: String,
    /// `tf2_msgs/TFMessage` input of the static transforms (reliable, transient-local, as
    /// tf2 latches them): the camera mounts of cameras with `extrinsics: tf`.
    #[serde(default = "default_tf_static_topic")]
    pub tf_static_topic: String,
    /// Subscribe `tf_static_topic` (set at load when a camera has `extrinsics: tf`; never
    /// written in a config): nothing is subscribed that nothing reads.
    #[serde(skip)]
    pub read_tf_static: bool,
    /// Prepended to `odom_frame`, `base_frame` and every camera's `tf_frame` at load (the
    /// driver's TF prefix: spot_ros2 names its frames `<spot_name>/odom`, `<spot_name>/body`,
    /// ...). Empty or ending in `/`; the map frame is ours and never prefixed. Default empty.
    #[serde(default)]
    pub frame_prefix: String,
    /// What to ask the driver before the first command ([`SpotSetup`]; default `none`).
    #[serde(default = "default_spot_setup")]
    pub spot_setup: SpotSetup,
    /// What to ask the driver after the final stop ([`SpotRelease`]; default `none`).
    #[serde(default = "default_spot_release")]
    pub spot_release: SpotRelease,
    /// Longest wait for one service call of the driver, s, in [`SERVICE_TIMEOUT_RANGE_S`]
    /// (default [`DEFAULT_SERVICE_TIMEOUT_S`]).
    #[serde(default = "default_service_timeout_s")]
    pub service_timeout_s: f64,
    /// Request/reply wire mapping of the driver's services (default `enhanced`: Fast DDS).
    #[serde(default = "default_service_mapping")]
    pub service_mapping: ServiceWireMapping,
    /// Global frame of the estimate and the plan.
    #[serde(default = "default_map_frame")]
    pub map_frame: String,
    /// Odometry frame (parent of `base_frame` in the odometry messages).
    #[serde(default = "default_odom_frame")]
    pub odom_frame: String,
    /// Robot body frame.
    #[serde(default = "default_base_frame")]
    pub base_frame: String,
    /// Largest accepted image pixel buffer, bytes; larger images are rejected and counted.
    #[serde(default = "default_max_image_bytes")]
    pub max_image_bytes: usize,
    /// Delivery asked for by the odometry and camera subscriptions.
    #[serde(default = "default_reliability")]
    pub sensor_reliability: SensorReliability,
    /// Keep-last depth of every subscription (bounded: the newest samples win).
    #[serde(default = "default_queue_depth")]
    pub sensor_queue_depth: usize,
    /// Earlier launch-file spelling of `distro`: `true` = `humble`, `false` = `jazzy`.
    /// [`RosConfig::resolve_shorthands`] folds it into `distro` (it wins); absent by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub humble_compatible: Option<bool>,
    /// Earlier launch-file spelling of `cmd_vel_kind`: `true` = `twist_stamped`, `false` =
    /// `twist`. Folded into `cmd_vel_kind` by [`RosConfig::resolve_shorthands`] (it wins).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cmd_vel_stamped: Option<bool>,
}

impl Default for RosConfig {
    fn default() -> Self {
        Self {
            domain_id: None,
            distro: default_distro(),
            networks: default_networks(),
            namespace: default_namespace(),
            node_name: default_node_name(),
            odom_topic: default_odom_topic(),
            cameras: Vec::new(),
            cmd_vel_topic: default_cmd_vel_topic(),
            cmd_vel_kind: default_cmd_vel_kind(),
            estimate_topic: default_estimate_topic(),
            plan_topic: default_plan_topic(),
            detections_topic: default_detections_topic(),
            diagnostics_topic: default_diagnostics_topic(),
            ground_truth_topic: None,
            publish_tf: true,
            publish_odom_tf: false,
            startup_timeout_s: DEFAULT_STARTUP_TIMEOUT_S,
            tf_topic: default_tf_topic(),
            tf_static_topic: default_tf_static_topic(),
            read_tf_static: false,
            frame_prefix: String::new(),
            spot_setup: SpotSetup::None,
            spot_release: SpotRelease::None,
            service_timeout_s: DEFAULT_SERVICE_TIMEOUT_S,
            service_mapping: ServiceWireMapping::Enhanced,
            map_frame: default_map_frame(),
            odom_frame: default_odom_frame(),
            base_frame: default_base_frame(),
            max_image_bytes: DEFAULT_MAX_IMAGE_BYTES,
            sensor_reliability: SensorReliability::BestEffort,
            sensor_queue_depth: DEFAULT_SENSOR_QUEUE_DEPTH,
            humble_compatible: None,
            cmd_vel_stamped: None,
        }
    }
}

/// Checks a ROS name: absolute or relative, segments of `[A-Za-z0-9_]` not starting with a
/// digit, no empty segment, no `__`. This is the subset ros2-client accepts and ROS documents.
/// `allow_root`: `/` alone is accepted (a namespace). Errors name `file` and `field`.
pub fn check_ros_name(
    file: &Path,
    field: &str,
    name: &str,
    allow_root: bool,
) -> Result<(), ConfigError> {
    let body = name.strip_prefix('/').unwrap_or(name);
    if body.is_empty() {
        return if allow_root && name == "/" {
            Ok(())
        } else {
            Err(ConfigError::invalid(file, field, "must not be empty"))
        };
    }
    for seg in body.split('/') {
        let ok = !seg.is_empty()
            && !seg.starts_with(|c: char| c.is_ascii_digit())
            && !seg.contains("__")
            && seg.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !ok {
            return Err(ConfigError::invalid(
                file,
                field,
                format!(
                    "`{name}` is not a valid ROS name (segments of letters, digits and `_`, \
                     not starting with a digit, no `__`)"
                ),
            ));
        }
    }
    Ok(())
}

impl RosConfig {
    /// `frame` with the driver's TF prefix ([`RosConfig::frame_prefix`]), unless it already
    /// carries it.
    pub fn prefixed_frame(&self, frame: &str) -> String {
        if frame.starts_with(&self.frame_prefix) {
            frame.to_string()
        } else {
            format!("{}{frame}", self.frame_prefix)
        }
    }

    /// Writes the frame prefix into `odom_frame` and `base_frame` (idempotent: a frame that
    /// already starts with the prefix is kept). Called once at load, after
    /// [`RosConfig::resolve_shorthands`].
    pub fn apply_frame_prefix(&mut self) {
        self.odom_frame = self.prefixed_frame(&self.odom_frame);
        self.base_frame = self.prefixed_frame(&self.base_frame);
    }

    /// Folds the shorthand keys (`humble_compatible`, `cmd_vel_stamped`) into `distro` and
    /// `cmd_vel_kind`, then clears them. Call before [`RosConfig::validate`] on a parsed config.
    pub fn resolve_shorthands(&mut self) {
        if let Some(h) = self.humble_compatible.take() {
            self.distro = if h {
                RosDistroFamily::Humble
            } else {
                RosDistroFamily::Jazzy
            };
        }
        if let Some(s) = self.cmd_vel_stamped.take() {
            self.cmd_vel_kind = if s {
                CmdVelKind::TwistStamped
            } else {
                CmdVelKind::Twist
            };
        }
    }

    /// Validates every key; `file` names the config in errors and `prefix` is the key path of
    /// this section (e.g. `ros`), so errors read `file: field `ros.odom_topic`: ...`.
    pub fn validate(&self, file: &Path, prefix: &str) -> Result<(), ConfigError> {
        let key = |k: &str| {
            if prefix.is_empty() {
                k.to_string()
            } else {
                format!("{prefix}.{k}")
            }
        };
        if let Some(d) = self.domain_id
            && d > MAX_DOMAIN_ID
        {
            return Err(ConfigError::invalid(
                file,
                key("domain_id"),
                format!("must be at most {MAX_DOMAIN_ID}, got {d}"),
            ));
        }
        let shorthands = [
            (
                "humble_compatible",
                self.humble_compatible
                    .is_some_and(|h| h != (self.distro == RosDistroFamily::Humble)),
            ),
            (
                "cmd_vel_stamped",
                self.cmd_vel_stamped
                    .is_some_and(|s| s != (self.cmd_vel_kind == CmdVelKind::TwistStamped)),
            ),
        ];
        for (k, conflict) in shorthands {
            if conflict {
                return Err(ConfigError::invalid(
                    file,
                    key(k),
                    "contradicts `distro`/`cmd_vel_kind` (call resolve_shorthands first)",
                ));
            }
        }
        if self.networks.is_empty() {
            return Err(ConfigError::invalid(
                file,
                key("networks"),
                "must list at least one interface address (127.0.0.1 keeps DDS on this machine)",
            ));
        }
        for (i, a) in self.networks.iter().enumerate() {
            if a.is_unspecified() || a.is_multicast() || a.is_broadcast() {
                return Err(ConfigError::invalid(
                    file,
                    format!("{}[{i}]", key("networks")),
                    format!("`{a}` is not an interface address"),
                ));
            }
        }
        if !self.namespace.starts_with('/') {
            return Err(ConfigError::invalid(
                file,
                key("namespace"),
                format!(
                    "must be absolute (start with `/`), got `{}`",
                    self.namespace
                ),
            ));
        }
        check_ros_name(file, &key("namespace"), &self.namespace, true)?;
        if self.node_name.contains('/') {
            return Err(ConfigError::invalid(
                file,
                key("node_name"),
                "must be a single name without `/`",
            ));
        }
        check_ros_name(file, &key("node_name"), &self.node_name, false)?;
        let topics = [
            ("odom_topic", &self.odom_topic),
            ("cmd_vel_topic", &self.cmd_vel_topic),
            ("estimate_topic", &self.estimate_topic),
            ("plan_topic", &self.plan_topic),
            ("detections_topic", &self.detections_topic),
            ("diagnostics_topic", &self.diagnostics_topic),
            ("tf_topic", &self.tf_topic),
            ("tf_static_topic", &self.tf_static_topic),
        ];
        for (k, t) in topics {
            check_ros_name(file, &key(k), t, false)?;
        }
        if let Some(t) = &self.ground_truth_topic {
            check_ros_name(file, &key("ground_truth_topic"), t, false)?;
        }
        for (i, c) in self.cameras.iter().enumerate() {
            check_ros_name(
                file,
                &format!("{}[{i}].image_topic", key("cameras")),
                &c.image_topic,
                false,
            )?;
            check_ros_name(
                file,
                &format!("{}[{i}].camera_info_topic", key("cameras")),
                &c.camera_info_topic,
                false,
            )?;
        }
        for (k, f) in [
            ("map_frame", &self.map_frame),
            ("odom_frame", &self.odom_frame),
            ("base_frame", &self.base_frame),
        ] {
            if f.is_empty() || f.starts_with('/') || f.chars().any(char::is_whitespace) {
                return Err(ConfigError::invalid(
                    file,
                    key(k),
                    format!("`{f}` is not a TF frame id (non-empty, no leading `/`, no spaces)"),
                ));
            }
        }
        if !(self.frame_prefix.is_empty()
            || (self.frame_prefix.ends_with('/')
                && !self.frame_prefix.starts_with('/')
                && !self.frame_prefix.contains("//")
                && !self.frame_prefix.chars().any(char::is_whitespace)))
        {
            return Err(ConfigError::invalid(
                file,
                key("frame_prefix"),
                format!(
                    "`{}` is not a TF prefix: empty, or a name ending in `/` (`spot/`), no \
                     leading `/`, no spaces",
                    self.frame_prefix
                ),
            ));
        }
        if !SERVICE_TIMEOUT_RANGE_S.contains(&self.service_timeout_s) {
            return Err(ConfigError::invalid(
                file,
                key("service_timeout_s"),
                format!(
                    "must be in {}..={} s, got {}",
                    SERVICE_TIMEOUT_RANGE_S.start(),
                    SERVICE_TIMEOUT_RANGE_S.end(),
                    self.service_timeout_s
                ),
            ));
        }
        if self.max_image_bytes == 0 {
            return Err(ConfigError::invalid(
                file,
                key("max_image_bytes"),
                "must be positive",
            ));
        }
        if !STARTUP_TIMEOUT_RANGE_S.contains(&self.startup_timeout_s) {
            return Err(ConfigError::invalid(
                file,
                key("startup_timeout_s"),
                format!(
                    "must be in {}..={} s, got {}",
                    STARTUP_TIMEOUT_RANGE_S.start(),
                    STARTUP_TIMEOUT_RANGE_S.end(),
                    self.startup_timeout_s
                ),
            ));
        }
        if !(1..=1000).contains(&self.sensor_queue_depth) {
            return Err(ConfigError::invalid(
                file,
                key("sensor_queue_depth"),
                format!("must be in 1..=1000, got {}", self.sensor_queue_depth),
            ));
        }
        Ok(())
    }

    /// Checks that this binary speaks the peers' wire format (`distro`), naming the key and
    /// the rebuild. Checked when a node is about to start (`brule run`, `brule simulate`),
    /// not at load: planning from a robot's launch (`brule plan --launch`) or checking it
    /// needs no DDS, and works with either build.
    pub fn check_build(&self, file: &Path, prefix: &str) -> Result<(), ConfigError> {
        let key = |k: &str| {
            if prefix.is_empty() {
                k.to_string()
            } else {
                format!("{prefix}.{k}")
            }
        };
        let compiled = RosDistroFamily::compiled();
        if self.distro != compiled {
            return Err(ConfigError::invalid(
                file,
                key("distro"),
                format!(
                    "this binary speaks the {:?} wire format; rebuild with \
                     `--no-default-features --features {}` for {:?} peers",
                    compiled,
                    self.distro.cargo_feature(),
                    self.distro
                ),
            ));
        }
        Ok(())
    }

    /// The domain id to use: the config's, else `ROS_DOMAIN_ID` (see [`domain_id_from_env`]),
    /// else 0.
    pub fn resolve_domain_id(&self) -> Result<u16, super::RosError> {
        match self.domain_id {
            Some(d) => Ok(d),
            None => domain_id_from_env(std::env::var("ROS_DOMAIN_ID").ok().as_deref()),
        }
    }
}

/// Parses the value of `ROS_DOMAIN_ID` the way rcl does: unset or empty means 0; otherwise a
/// decimal integer in `0..=232`. Anything else is an error (rcl also refuses it).
pub fn domain_id_from_env(value: Option<&str>) -> Result<u16, super::RosError> {
    let Some(raw) = value else { return Ok(0) };
    let v = raw.trim();
    if v.is_empty() {
        return Ok(0);
    }
    match v.parse::<u16>() {
        Ok(d) if d <= MAX_DOMAIN_ID => Ok(d),
        _ => Err(super::RosError::DomainIdEnv {
            value: raw.to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse_yaml;

    fn parse(text: &str) -> Result<RosConfig, ConfigError> {
        let mut c: RosConfig = parse_yaml(text, Path::new("launch.yaml"))?;
        c.resolve_shorthands();
        c.validate(Path::new("launch.yaml"), "ros")?;
        c.check_build(Path::new("launch.yaml"), "ros")?;
        Ok(c)
    }

    #[test]
    fn empty_section_gives_loopback_defaults() {
        let c = parse("{}").unwrap();
        assert_eq!(c, RosConfig::default());
        assert_eq!(c.networks, vec![Ipv4Addr::LOCALHOST]);
        assert_eq!(c.distro, RosDistroFamily::compiled());
    }

    #[test]
    fn unknown_key_is_named() {
        let msg = parse("odom_topik: /odom\n").unwrap_err().to_string();
        assert!(
            msg.contains("launch.yaml") && msg.contains("odom_topik"),
            "{msg}"
        );
    }

    #[test]
    fn bad_values_name_their_key() {
        let cases = [
            ("domain_id: 233\n", "ros.domain_id"),
            ("networks: []\n", "ros.networks"),
            ("networks: [0.0.0.0]\n", "ros.networks[0]"),
            ("namespace: robot\n", "ros.namespace"),
            ("odom_topic: /odom/2x\n", "ros.odom_topic"),
            ("plan_topic: /a//b\n", "ros.plan_topic"),
            (
                "cameras: [{image_topic: /c/image, camera_info_topic: 'c info'}]\n",
                "ros.cameras[0].camera_info_topic",
            ),
            ("map_frame: /map\n", "ros.map_frame"),
            ("max_image_bytes: 0\n", "ros.max_image_bytes"),
            ("sensor_queue_depth: 0\n", "ros.sensor_queue_depth"),
            ("startup_timeout_s: 0.1\n", "ros.startup_timeout_s"),
            ("startup_timeout_s: 601\n", "ros.startup_timeout_s"),
            ("startup_timeout_s: .nan\n", "ros.startup_timeout_s"),
        ];
        for (text, key) in cases {
            let msg = parse(text).unwrap_err().to_string();
            assert!(msg.contains(&format!("`{key}`")), "{text:?} -> {msg}");
        }
    }

    #[test]
    fn startup_timeout_and_odom_tf_are_configurable() {
        let c = parse("startup_timeout_s: 3.5\npublish_odom_tf: true\n").unwrap();
        assert_eq!(c.startup_timeout_s, 3.5);
        assert!(c.publish_odom_tf);
        let d = parse("{}").unwrap();
        assert_eq!(d.startup_timeout_s, DEFAULT_STARTUP_TIMEOUT_S);
        assert!(!d.publish_odom_tf);
    }

    #[test]
    fn earlier_launch_spellings_still_work() {
        let c = parse("odometry_topic: /spot/odometry\ncmd_vel_stamped: true\n").unwrap();
        assert_eq!(c.odom_topic, "/spot/odometry");
        assert_eq!(c.cmd_vel_kind, CmdVelKind::TwistStamped);
        assert_eq!(c.cmd_vel_stamped, None);
        let c = parse("cmd_vel_kind: twist_stamped\ncmd_vel_stamped: false\n").unwrap();
        assert_eq!(c.cmd_vel_kind, CmdVelKind::Twist);
        let same = RosDistroFamily::compiled() == RosDistroFamily::Humble;
        let c = parse(&format!("humble_compatible: {same}\n")).unwrap();
        assert_eq!(c.distro, RosDistroFamily::compiled());
        let msg = parse(&format!("humble_compatible: {}\n", !same))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("ros.distro"), "{msg}");
        // Unresolved and contradicting: refused, naming the shorthand.
        let c = RosConfig {
            cmd_vel_stamped: Some(true),
            ..RosConfig::default()
        };
        let msg = c
            .validate(Path::new("x.yaml"), "ros")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("ros.cmd_vel_stamped"), "{msg}");
    }

    #[test]
    fn distro_must_match_the_build() {
        let other = match RosDistroFamily::compiled() {
            RosDistroFamily::Jazzy => "humble",
            RosDistroFamily::Humble => "jazzy",
        };
        let msg = parse(&format!("distro: {other}\n"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("ros.distro") && msg.contains(&format!("--features {other}")),
            "{msg}"
        );
        let same = RosDistroFamily::compiled().cargo_feature();
        assert!(parse(&format!("distro: {same}\n")).is_ok());
    }

    #[test]
    fn domain_id_env_is_parsed_like_rcl() {
        assert_eq!(domain_id_from_env(None).unwrap(), 0);
        assert_eq!(domain_id_from_env(Some("")).unwrap(), 0);
        assert_eq!(domain_id_from_env(Some("42")).unwrap(), 42);
        assert_eq!(domain_id_from_env(Some(" 7 ")).unwrap(), 7);
        assert_eq!(domain_id_from_env(Some("232")).unwrap(), 232);
        for bad in ["233", "-1", "x", "1.5", "70000"] {
            assert!(domain_id_from_env(Some(bad)).is_err(), "{bad}");
        }
        let c = RosConfig {
            domain_id: Some(9),
            ..RosConfig::default()
        };
        assert_eq!(c.resolve_domain_id().unwrap(), 9);
    }
}
