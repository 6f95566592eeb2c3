//! The launch config: one YAML file saying which map, which robot (simulated or ROS 2), which
//! cameras, how to detect, plan, estimate and execute. Typed, `deny_unknown_fields` at every
//! level, validated once at load; every error names the file and the key
//! (`launch-configs/x.yaml: field `execution.limits.max_linear_mps`: ...`). Relative paths are
//! relative to the config file's directory. The shipped files in `launch-configs/` document
//! every key in place.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::{
    ANGLE_RANGE_RAD, COORDINATE_RANGE_M, ConfigError, DURATION_RANGE_S, RATE_RANGE_HZ, ZeroStd,
    check_count, check_known_ids, check_range, check_range_above, check_std_dev, check_unique_ids,
    load_yaml,
};
use crate::estimation::PresenceParams;
use crate::execution::ExecutorParams;
use crate::model::{ModelSection, ResolvedModel};
use crate::perception::FamilyKind;
use crate::ros::RosCameraTopics;
use crate::ros::config::{RosConfig, check_ros_name};
use crate::sensors::sim::SimParams;

/// Most frames queued per camera for a detector (`detection.queue_depth`): more would be the
/// unbounded backlog the pipeline avoids (and a channel size tokio refuses).
pub const MAX_FRAME_QUEUE_DEPTH: usize = 64;

/// Most detector threads per camera (`detection.threads`).
pub const MAX_DETECTOR_THREADS: usize = 64;

pub use crate::planning::PlannerKind;

/// Height of tag centres above the floor, m, when a launch has no `sim.tag_height_m` (the
/// simulated world and the rendered camera frames both use it).
pub const DEFAULT_TAG_HEIGHT_M: f64 = 0.5;

/// A simulated camera sees a tag only while its view ray is within this angle of the tag's
/// face normal, rad (about 74 degrees: past it the tag is too oblique to decode).
pub const MAX_TAG_INCIDENCE_RAD: f64 = 1.3;

/// Default horizontal field of view of a camera (`cameras[i].hfov_rad`), rad.
pub const DEFAULT_HFOV_RAD: f64 = 1.2;

/// How long a run waits at the start for its first odometry and estimate before it gives up,
/// s of run time.
pub const STARTUP_TIMEOUT_S: f64 = 10.0;

/// Most sampled components or samples a launch may ask of the planner
/// (`planner.max_components`).
pub const MAX_PLANNER_COMPONENTS: usize = crate::planning::MAX_PLANNER_SIZE;

/// A planar pose in the map frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// x, m.
    pub x_m: f64,
    /// y, m.
    pub y_m: f64,
    /// Heading, rad.
    #[serde(default)]
    pub heading_rad: f64,
}

/// The `planner:` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSection {
    /// Which planner (the `--planner` flag overrides).
    pub kind: PlannerKind,
    /// Components kept by BRULE (K), or samples drawn by BRULE-E.
    pub max_components: usize,
    /// Planner RNG seed.
    pub seed: u64,
    /// Give up planning after this long, s (null: no limit).
    pub timeout_s: Option<f64>,
    /// Goal, map frame (null: the map's scenario goal).
    pub goal: Option<PoseSpec>,
    /// Replan during the run when a landmark's presence is declared from what the cameras
    /// see (a step beyond the paper; the `presence:` section says how it is inferred): the
    /// LEPD is conditioned on every declaration and BRULE plans again from the current
    /// estimate. Off (default): the first plan is followed to the end, as in the paper.
    pub replan_on_observation: bool,
    /// A replan is adopted only if its expected size is below this fraction of carrying on
    /// with the current plan (both evaluated from the same belief and conditioned LEPD), in
    /// (0, 1]. Default 0.9.
    pub replan_adopt_fraction: f64,
    /// ... and below it by at least this much (the size's unit: probability outside the
    /// goal box), in [0, 1]. Default 0 (the fraction alone decides).
    pub replan_adopt_margin: f64,
}

impl Default for PlannerSection {
    fn default() -> Self {
        Self {
            kind: PlannerKind::Brule,
            max_components: 128,
            seed: 0,
            timeout_s: None,
            goal: None,
            replan_on_observation: false,
            replan_adopt_fraction: 0.9,
            replan_adopt_margin: 0.0,
        }
    }
}

/// Which robot runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotKind {
    /// The simulated robot (built in).
    Sim,
    /// A robot on ROS 2.
    Ros,
}

/// The `robot:` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// `sim` or `ros`.
    pub kind: RobotKind,
    /// Where the robot starts, map frame (sim: the true start; both: the estimator's prior
    /// mean). Null: the map's scenario start.
    #[serde(default)]
    pub start: Option<PoseSpec>,
    /// Prior position std at the start, m.
    #[serde(default = "default_start_pos_std")]
    pub start_position_std_m: f64,
    /// Prior heading std at the start, rad.
    #[serde(default = "default_start_heading_std")]
    pub start_heading_std_rad: f64,
}

fn default_start_pos_std() -> f64 {
    0.1
}
fn default_start_heading_std() -> f64 {
    0.05
}

/// Mount of a camera on the body (planar part; the full extrinsics live in the calibration).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountSpec {
    /// Forward offset from base_link, m.
    pub x_m: f64,
    /// Left offset, m.
    pub y_m: f64,
    /// Yaw of the optical axis from body x, rad.
    pub yaw_rad: f64,
}

/// One camera (an entry of `cameras:`; its index in the list is its camera id).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// Name (`frontleft`), for logs and topics.
    pub name: String,
    /// Calibration file (ROS camera_info YAML with extrinsics); required for the apriltag
    /// detector, optional for the oracle.
    #[serde(default)]
    pub calibration: Option<PathBuf>,
    /// Frame rate, Hz (sim: frames rendered per second; ROS: expected rate).
    #[serde(default = "default_camera_rate")]
    pub rate_hz: f64,
    /// Planar mount (sim and oracle); with a calibration, its extrinsics win. Required unless
    /// `extrinsics: tf` (then filled from TF when a ROS run starts); read it with
    /// [`CameraSection::mount`].
    #[serde(default)]
    pub mount: Option<MountSpec>,
    /// Where the camera's 3-D mount comes from (default `config`: `mount` or the rig file).
    #[serde(default)]
    pub extrinsics: ExtrinsicsSource,
    /// The camera's frame in TF, for `extrinsics: tf` (`frontleft_fisheye`; `ros.frame_prefix`
    /// is prepended at load). Default: the `frame_id` of the camera's `CameraInfo`, which
    /// ROS drivers set to the camera's optical frame.
    #[serde(default)]
    pub tf_frame: Option<String>,
    /// `calibration: camera_info`: the intrinsics are the live `CameraInfo`'s (set at load;
    /// `calibration` is then `None`).
    #[serde(skip)]
    pub live_intrinsics: bool,
    /// Horizontal field of view, rad (oracle visibility).
    #[serde(default = "default_hfov")]
    pub hfov_rad: f64,
    /// ROS `sensor_msgs/Image` topic (ros robots: required).
    #[serde(default)]
    pub image_topic: Option<String>,
    /// ROS `sensor_msgs/CameraInfo` topic (ros robots). Default: `camera_info` next to the
    /// image topic (`/spot/camera/back/image` -> `/spot/camera/back/camera_info`).
    #[serde(default)]
    pub camera_info_topic: Option<String>,
}

/// The `calibration` value that means "the robot's live `sensor_msgs/CameraInfo`".
pub const LIVE_CALIBRATION: &str = "camera_info";

/// Where a camera's mount (its 3-D pose on the body) comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExtrinsicsSource {
    /// `cameras[i].mount` (level, planar) or the rig file's 3-D extrinsics.
    #[default]
    Config,
    /// The robot's static transforms (`ros.tf_static_topic`): `ros.base_frame ->
    /// cameras[i].tf_frame`, read when a ROS run starts (ROS robots only).
    Tf,
}

impl CameraSection {
    /// The planar mount: the configured one, or (for `extrinsics: tf` before a ROS run
    /// filled it in) the body origin looking forward.
    pub fn mount(&self) -> MountSpec {
        self.mount.unwrap_or_default()
    }

    /// Whether a ROS run must read this camera's calibration or mount from the robot.
    pub fn needs_robot_calibration(&self) -> bool {
        self.live_intrinsics || self.extrinsics == ExtrinsicsSource::Tf
    }
}

fn default_camera_rate() -> f64 {
    5.0
}
fn default_hfov() -> f64 {
    DEFAULT_HFOV_RAD
}

/// Which detector turns frames into range/bearing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectorKind {
    /// libapriltag on the pixels.
    Apriltag,
    /// The simulation's geometric detections (no pixels; sim only).
    Oracle,
}

/// The `detection:` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectionSection {
    /// `apriltag` or `oracle`.
    pub kind: DetectorKind,
    /// Tag family (`tag36h11`, `tagStandard41h12`; an unknown name is refused at load).
    pub family: FamilyKind,
    /// Tag size (black border edge), m.
    pub tag_size_m: f64,
    /// Decimation of the detector's quad search.
    pub decimate: f64,
    /// Detector threads.
    pub threads: usize,
    /// Ignore detections farther than this, m.
    pub max_range_m: f64,
    /// A frame older than this when a detector is free is dropped as late, s.
    pub max_frame_age_s: f64,
    /// Frames queued per camera waiting for a detector (more are dropped and counted).
    pub queue_depth: usize,
    /// Detections with a lower decision margin are skipped, not observed (0..=255; see
    /// `perception::detector::DEFAULT_MIN_DECISION_MARGIN`).
    pub min_decision_margin: f64,
    /// Most memory libapriltag may take for the family's decode table, MB (10^6 bytes).
    pub decode_table_budget_mb: u64,
}

impl Default for DetectionSection {
    fn default() -> Self {
        Self {
            kind: DetectorKind::Oracle,
            family: FamilyKind::Tag36h11,
            tag_size_m: 0.2,
            decimate: 1.0,
            threads: 1,
            max_range_m: 2.5,
            max_frame_age_s: 0.5,
            queue_depth: 1,
            min_decision_margin: crate::perception::detector::DEFAULT_MIN_DECISION_MARGIN,
            decode_table_budget_mb: crate::perception::detector::DEFAULT_DECODE_TABLE_BUDGET_BYTES
                / 1_000_000,
        }
    }
}

/// Largest `detection.decode_table_budget_mb`: 64 GB, more memory than the robot's computer has.
pub const MAX_DECODE_TABLE_BUDGET_MB: usize = 64_000;

/// The `estimation:` section (what the runtime needs; the EKF's own noise settings follow the
/// estimation module's defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimationSection {
    /// Tag ids whose detections are ignored (the reference's ignore list: "absent" by fiat).
    pub masked_ids: Vec<u32>,
    /// Removed: the noise model is the launch's `model:` section (`model.preset:
    /// spot_reference` is the former `spot_noise: true`). Kept only to refuse it by name.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spot_noise: Option<bool>,
    /// Mahalanobis gate on each detection's innovation (chi-square, 2 dof); `None` disables
    /// it, as in the authors' estimator. Default: the 0.999 quantile, 13.82.
    pub gate_chi2_2dof: Option<f64>,
}

impl Default for EstimationSection {
    fn default() -> Self {
        Self {
            masked_ids: Vec::new(),
            spot_noise: None,
            gate_chi2_2dof: Some(crate::estimation::config::CHI2_2DOF_0999),
        }
    }
}

/// How the simulated world decides which tags are there.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PresenceSpec {
    /// Every tag present.
    AllPresent,
    /// These tag ids present, every other absent.
    Given {
        /// Present tag ids.
        present_ids: Vec<u32>,
    },
    /// Drawn from the map's LEPD with this seed.
    Sample {
        /// Seed of the draw.
        seed: u64,
    },
}

/// One tag's facing override.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagFacing {
    /// Tag id.
    pub id: u32,
    /// Direction the tag's face looks, map frame, rad.
    pub facing_rad: f64,
}

/// The `sim:` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Which tags are there.
    pub presence: PresenceSpec,
    /// Height of tag centres above the floor, m.
    #[serde(default = "default_tag_height")]
    pub tag_height_m: f64,
    /// Facing overrides (default: each tag faces its nearest roadmap node).
    #[serde(default)]
    pub tag_facings: Vec<TagFacing>,
    /// Physics, noise and faults.
    #[serde(default)]
    pub physics: SimParams,
    /// The simulated detector's misses and false positives (default none).
    #[serde(default)]
    pub detection: crate::sensors::sim::DetectionFaults,
}

impl SimSection {
    /// The physics a simulated robot runs with: `physics` with this section's detector faults,
    /// false positives carrying any of the `map_ids`.
    pub fn params(&self, map_ids: Vec<u32>) -> SimParams {
        let mut p = self.physics.clone();
        p.detection = crate::sensors::sim::DetectionFaults {
            false_positive_ids: map_ids,
            ..self.detection.clone()
        };
        p
    }
}

fn default_tag_height() -> f64 {
    DEFAULT_TAG_HEIGHT_M
}

/// The `run:` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// Pace to the wall clock (`--realtime` overrides). Only the simulated robot can run
    /// faster; a ROS robot is always real time.
    pub realtime: bool,
    /// Seed of the simulation's noise (`--seed` overrides).
    pub seed: u64,
    /// Run log path (null: no log; `--log` overrides).
    pub log: Option<PathBuf>,
    /// Print a progress line at most this often, s of run time.
    pub progress_interval_s: f64,
    /// Also log every raw camera frame (`sensor_msgs/Image`, mono8). Large; the analysis
    /// does not need them.
    pub log_images: bool,
    /// Patrol (`--patrol-until-s`): once the goal is reached, plan back to the start, then to
    /// the goal again, and so on, until this many seconds of run time have passed since the
    /// start; the leg under way then is finished. Null: one leg, start to goal.
    pub patrol_until_s: Option<f64>,
    /// Write the process's vitals (memory, descriptors, threads, control-period jitter, queue
    /// depths; see [`crate::runtime::vitals`]) to this CSV file (`--vitals`). Null: none.
    pub vitals_csv: Option<PathBuf>,
    /// Wall time between two rows of `vitals_csv`, s.
    pub vitals_interval_s: f64,
}

impl Default for RunSection {
    fn default() -> Self {
        Self {
            realtime: true,
            seed: 0,
            log: None,
            progress_interval_s: 5.0,
            log_images: false,
            patrol_until_s: None,
            vitals_csv: None,
            vitals_interval_s: DEFAULT_VITALS_INTERVAL_S,
        }
    }
}

/// A launch config as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaunchConfig {
    /// A name for logs.
    pub name: String,
    /// The map file.
    pub map: PathBuf,
    /// The robot.
    pub robot: RobotSection,
    /// The cameras, in camera-id order.
    pub cameras: Vec<CameraSection>,
    /// Detection.
    #[serde(default)]
    pub detection: DetectionSection,
    /// Planning.
    #[serde(default)]
    pub planner: PlannerSection,
    /// The robot's motion and sensing as the estimator and the planner believe it (and, unless
    /// `sim.physics` says otherwise, as the simulated world makes it).
    #[serde(default)]
    pub model: ModelSection,
    /// Presence inference (used when `planner.replan_on_observation` is true).
    #[serde(default)]
    pub presence: PresenceParams,
    /// Estimation.
    #[serde(default)]
    pub estimation: EstimationSection,
    /// Execution.
    #[serde(default)]
    pub execution: ExecutorParams,
    /// Simulated robot (required when `robot.kind` is `sim`).
    #[serde(default)]
    pub sim: Option<SimSection>,
    /// ROS 2 (used when `robot.kind` is `ros`; absent = every default). Its camera list is
    /// filled from `cameras[i].image_topic` / `camera_info_topic` at load, not written here.
    #[serde(default)]
    pub ros: Option<RosConfig>,
    /// Run options.
    #[serde(default)]
    pub run: RunSection,
}

/// A loaded, validated launch config with paths resolved against its directory.
#[derive(Clone, Debug, PartialEq)]
pub struct Launch {
    /// The file it came from.
    pub file: PathBuf,
    /// The config, paths resolved.
    pub config: LaunchConfig,
}

fn resolve(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

impl Launch {
    /// Loads and validates `path`.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::load_with_map(path, None)
    }

    /// Loads and validates `path` with `map` (relative to the working directory, as a
    /// command-line path) in place of its `map:` key when given: the same robot at another
    /// site (`--map`).
    pub fn load_with_map(path: &Path, map: Option<&Path>) -> Result<Self, ConfigError> {
        let mut config: LaunchConfig = load_yaml(path)?;
        if let Some(m) = map {
            config.map = std::path::absolute(m).unwrap_or_else(|_| m.to_path_buf());
        }
        Self::from_config(config, path)
    }

    /// Validates a parsed config that came from `file` (used for paths and messages): each
    /// section checks its own keys ([`RobotSection::validate`], ...), then the checks that
    /// join sections (a camera the oracle cannot use, a `sim:` section a simulated robot
    /// needs).
    pub fn from_config(mut config: LaunchConfig, file: &Path) -> Result<Self, ConfigError> {
        let base = file.parent().unwrap_or(Path::new("."));
        config.map = resolve(base, &config.map);
        if !config.map.is_file() {
            return Err(ConfigError::invalid(
                file,
                "map",
                format!("map file {} does not exist", config.map.display()),
            ));
        }
        config.robot.validate(file)?;
        if config.cameras.is_empty() {
            return Err(ConfigError::invalid(
                file,
                "cameras",
                "at least one camera is needed",
            ));
        }
        let detector = config.detection.kind;
        for (i, c) in config.cameras.iter_mut().enumerate() {
            c.validate(file, i, detector, base)?;
        }
        check_unique_ids(file, config.cameras.iter().map(|c| c.name.trim()), |i| {
            format!("cameras[{i}].name")
        })?;
        config.detection.validate(file, config.robot.kind)?;
        config.planner.validate(file)?;
        config.model = std::mem::take(&mut config.model).with_file(file, base)?;
        config.model.validate(file)?;
        config.presence.validate(file)?;
        config.estimation.validate(file)?;
        config.execution.validate(file, "execution")?;
        match (config.robot.kind, &config.sim) {
            (RobotKind::Sim, None) => {
                return Err(ConfigError::invalid(
                    file,
                    "sim",
                    "a simulated robot needs a `sim:` section",
                ));
            }
            (_, Some(s)) => s.validate(file, config.cameras.len())?,
            _ => {}
        }
        // The simulated world drifts as the model says unless `sim.physics` says otherwise.
        let model = config.model.resolve().model;
        if let Some(sim) = config.sim.as_mut() {
            sim.physics
                .odometry
                .get_or_insert_with(|| model.sim_odometry());
            sim.physics.oracle.get_or_insert_with(|| model.sim_oracle());
        }
        if config.robot.kind == RobotKind::Ros {
            let mut ros = config.ros.take().unwrap_or_default();
            ros.cameras = ros_camera_topics(&config.cameras, &ros, file)?;
            ros.resolve_shorthands();
            ros.validate(file, "ros")?;
            ros.apply_frame_prefix();
            ros.read_tf_static = config
                .cameras
                .iter()
                .any(|c| c.extrinsics == ExtrinsicsSource::Tf);
            for c in &mut config.cameras {
                if let Some(f) = c.tf_frame.as_mut() {
                    *f = ros.prefixed_frame(f);
                }
            }
            config.ros = Some(ros);
        } else if let Some((i, c)) = config
            .cameras
            .iter()
            .enumerate()
            .find(|(_, c)| c.needs_robot_calibration())
        {
            let (key, what) = if c.live_intrinsics {
                ("calibration", "`camera_info` (the live CameraInfo)")
            } else {
                ("extrinsics", "`tf`")
            };
            return Err(ConfigError::invalid(
                file,
                format!("cameras[{i}].{key}"),
                format!("{what} needs a ROS robot (`robot.kind: ros`); give a file or a mount"),
            ));
        } else if let Some(ros) = config.ros.as_mut() {
            // Checked even when unused, so a typo does not wait for the day it matters.
            if !ros.cameras.is_empty() {
                return Err(camera_list_error(file));
            }
            ros.resolve_shorthands();
            ros.validate(file, "ros")?;
        }
        config.run.validate(file)?;
        if let Some(l) = &config.run.log {
            config.run.log = Some(resolve(base, l));
        }
        check_ids_on_map(&config, file)?;
        Ok(Self {
            file: file.to_path_buf(),
            config,
        })
    }

    /// The launch with the command line's overrides written into it, once, so that everything
    /// downstream reads one value per setting: `--planner` into `planner.kind`, `--seed` into
    /// `run.seed` (and the seed of a sampled `sim.presence`), `--log` into `run.log`,
    /// `--realtime` into `run.realtime`, the trial's present tags into `sim.presence` and its
    /// masked tags into `estimation.masked_ids`. Errors name the option (a ROS robot cannot
    /// run faster than real time).
    pub fn with_overrides(mut self, o: &super::RunOptions) -> Result<Self, ConfigError> {
        let c = &mut self.config;
        if let Some(p) = o.planner {
            c.planner.kind = p;
        }
        if let Some(seed) = o.seed {
            c.run.seed = seed;
            if let Some(SimSection {
                presence: PresenceSpec::Sample { seed: s },
                ..
            }) = c.sim.as_mut()
            {
                *s = seed;
            }
        }
        if let Some(log) = &o.log {
            c.run.log = Some(log.clone());
        }
        if let Some(r) = o.realtime {
            c.run.realtime = r;
        }
        if c.robot.kind == RobotKind::Ros && !c.run.realtime {
            return Err(ConfigError::invalid(
                &self.file,
                if o.realtime.is_some() {
                    "--realtime"
                } else {
                    "run.realtime"
                },
                "a ROS 2 robot runs in real time only",
            ));
        }
        if let (Some(ids), Some(sim)) = (&o.present_ids, c.sim.as_mut()) {
            sim.presence = PresenceSpec::Given {
                present_ids: ids.clone(),
            };
        }
        if let Some(ids) = &o.masked_ids {
            c.estimation.masked_ids = ids.clone();
        }
        if let Some(t) = o.patrol_until_s {
            c.run.patrol_until_s = Some(t);
        }
        if let Some(csv) = &o.vitals_csv {
            c.run.vitals_csv = Some(csv.clone());
        }
        // The command line's values meet the file's rule.
        if o.patrol_until_s.is_some() || o.vitals_csv.is_some() {
            c.run.validate(&self.file)?;
        }
        Ok(self)
    }

    /// The robot model the estimator and the planner read (`model:`), with the keys it took
    /// from its preset.
    pub fn robot_model(&self) -> ResolvedModel {
        self.config.model.resolve()
    }

    /// The planner's motion and sensing models for this robot: the launch's model, its
    /// detection range (`detection.max_range_m`) and its cameras' fields of view
    /// (`cameras[i].mount.yaw_rad`, `hfov_rad`, from `base_link`), over the planner's search
    /// settings (`PlanningModels::default`'s step sizes).
    pub fn planning_models(&self) -> crate::belief::PlanningModels {
        // A camera whose mount comes from TF has none until a ROS run read it from the robot
        // (`brule plan --launch` before a run): the planner then cannot know where it looks
        // and treats the sensor as seeing all around, as the paper's planner does.
        let known = self.config.cameras.iter().all(|c| c.mount.is_some());
        let fields_of_view = known.then(|| {
            self.config
                .cameras
                .iter()
                .map(|c| crate::belief::FieldOfView {
                    mount_yaw_rad: c.mount().yaw_rad,
                    half_fov_rad: (c.hfov_rad / 2.0).min(std::f64::consts::PI),
                })
                .collect()
        });
        self.robot_model().model.planning_models(
            crate::belief::PlanningModels::default(),
            self.config.detection.max_range_m,
            fields_of_view,
        )
    }

    /// How the simulated world differs from the robot model, one phrase per difference
    /// (empty: matched, or not simulated). A mismatch is an experiment and the run summary
    /// says so.
    pub fn sim_mismatch(&self) -> Vec<String> {
        let Some(sim) = &self.config.sim else {
            return Vec::new();
        };
        let model = self.robot_model().model;
        let mut out = Vec::new();
        let (truth, believed) = (sim.physics.odometry_noise(), model.sim_odometry());
        if truth != believed {
            out.push(format!(
                "sim.physics.odometry differs from model.odometry (world: along {} cross {} \
                 position {} heading {} + {}; model: along {} cross {} position {} heading {} \
                 + {})",
                truth.along_track_noise_m_per_sqrt_m,
                truth.cross_track_noise_m_per_sqrt_m,
                truth.position_noise_m_per_sqrt_s,
                truth.heading_noise_rad_per_sqrt_m,
                truth.heading_noise_rad_per_sqrt_s,
                believed.along_track_noise_m_per_sqrt_m,
                believed.cross_track_noise_m_per_sqrt_m,
                believed.position_noise_m_per_sqrt_s,
                believed.heading_noise_rad_per_sqrt_m,
                believed.heading_noise_rad_per_sqrt_s,
            ));
        }
        let (truth, believed) = (sim.physics.oracle_noise(), model.sim_oracle());
        if self.config.detection.kind == DetectorKind::Oracle && truth != believed {
            out.push(format!(
                "sim.physics.oracle differs from model.range_bearing (world: range {} m bearing \
                 {} rad; model: range {} m bearing {} rad)",
                truth.range_noise_std_m,
                truth.bearing_noise_std_rad,
                believed.range_noise_std_m,
                believed.bearing_noise_std_rad,
            ));
        }
        out
    }
}

/// `key` under `prefix` (`robot.start` + `x_m`).
fn key(prefix: &str, name: &str) -> String {
    format!("{prefix}.{name}")
}

impl PoseSpec {
    /// Position in [`COORDINATE_RANGE_M`], heading in [`ANGLE_RANGE_RAD`].
    pub fn validate(&self, file: &Path, prefix: &str) -> Result<(), ConfigError> {
        check_range(file, &key(prefix, "x_m"), self.x_m, COORDINATE_RANGE_M)?;
        check_range(file, &key(prefix, "y_m"), self.y_m, COORDINATE_RANGE_M)?;
        check_range(
            file,
            &key(prefix, "heading_rad"),
            self.heading_rad,
            ANGLE_RANGE_RAD,
        )?;
        Ok(())
    }
}

impl RobotSection {
    /// The start pose and the prior's standard deviations ([`check_std_dev`]: more than 0,
    /// at most 1000 m and pi rad).
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        if let Some(s) = &self.start {
            s.validate(file, "robot.start")?;
        }
        check_std_dev(
            file,
            "robot.start_position_std_m",
            self.start_position_std_m,
            ZeroStd::Refused,
        )?;
        check_std_dev(
            file,
            "robot.start_heading_std_rad",
            self.start_heading_std_rad,
            ZeroStd::Refused,
        )?;
        Ok(())
    }
}

impl CameraSection {
    /// Camera `index` (`cameras[index]`): name, rate, mount and field of view; resolves the
    /// calibration path against `base` and checks the file exists (the apriltag detector
    /// needs one).
    pub fn validate(
        &mut self,
        file: &Path,
        index: usize,
        detector: DetectorKind,
        base: &Path,
    ) -> Result<(), ConfigError> {
        let prefix = format!("cameras[{index}]");
        let k = |f: &str| key(&prefix, f);
        if self.name.trim().is_empty() {
            return Err(ConfigError::invalid(file, k("name"), "must not be empty"));
        }
        check_range_above(file, &k("rate_hz"), self.rate_hz, RATE_RANGE_HZ)?;
        match (&self.mount, self.extrinsics) {
            (Some(m), _) => {
                check_range(file, &k("mount.x_m"), m.x_m, -100.0..=100.0)?;
                check_range(file, &k("mount.y_m"), m.y_m, -100.0..=100.0)?;
                check_range(file, &k("mount.yaw_rad"), m.yaw_rad, ANGLE_RANGE_RAD)?;
            }
            (None, ExtrinsicsSource::Config) => {
                return Err(ConfigError::invalid(
                    file,
                    k("mount"),
                    "required: {x_m, y_m, yaw_rad} on the body, or `extrinsics: tf` to read \
                     the mount from the robot's TF",
                ));
            }
            (None, ExtrinsicsSource::Tf) => {}
        }
        if let Some(f) = &self.tf_frame
            && (f.is_empty() || f.starts_with('/') || f.chars().any(char::is_whitespace))
        {
            return Err(ConfigError::invalid(
                file,
                k("tf_frame"),
                format!("`{f}` is not a TF frame id (non-empty, no leading `/`, no spaces)"),
            ));
        }
        check_range_above(
            file,
            &k("hfov_rad"),
            self.hfov_rad,
            0.0..=2.0 * std::f64::consts::PI,
        )?;
        if self.calibration.as_deref() == Some(Path::new(LIVE_CALIBRATION)) {
            // The robot's own CameraInfo (checked for ROS robots in `Launch::from_config`).
            self.calibration = None;
            self.live_intrinsics = true;
        } else if let Some(cal) = &self.calibration {
            let p = resolve(base, cal);
            if !p.is_file() {
                return Err(ConfigError::invalid(
                    file,
                    k("calibration"),
                    format!("calibration file {} does not exist", p.display()),
                ));
            }
            self.calibration = Some(p);
        } else if detector == DetectorKind::Apriltag {
            return Err(ConfigError::invalid(
                file,
                k("calibration"),
                "the apriltag detector needs a calibration for every camera: a file, or \
                 `camera_info` (the robot's live CameraInfo)",
            ));
        }
        Ok(())
    }
}

impl DetectionSection {
    /// Tag size, decimation, threads, range, frame age and queue depth; the oracle only on a
    /// simulated robot.
    pub fn validate(&self, file: &Path, robot: RobotKind) -> Result<(), ConfigError> {
        check_range_above(file, "detection.tag_size_m", self.tag_size_m, 0.0..=10.0)?;
        check_range(file, "detection.decimate", self.decimate, 1.0..=64.0)?;
        check_count(
            file,
            "detection.threads",
            self.threads,
            1..=MAX_DETECTOR_THREADS,
        )?;
        check_range_above(file, "detection.max_range_m", self.max_range_m, 0.0..=1e3)?;
        check_range_above(
            file,
            "detection.max_frame_age_s",
            self.max_frame_age_s,
            DURATION_RANGE_S,
        )?;
        check_count(
            file,
            "detection.queue_depth",
            self.queue_depth,
            1..=MAX_FRAME_QUEUE_DEPTH,
        )
        .map_err(|e| match e {
            ConfigError::Invalid {
                file,
                field,
                message,
            } => ConfigError::Invalid {
                file,
                field,
                message: format!("{message} (a deeper queue is a backlog)"),
            },
            other => other,
        })?;
        check_range(
            file,
            "detection.min_decision_margin",
            self.min_decision_margin,
            0.0..=255.0,
        )?;
        check_count(
            file,
            "detection.decode_table_budget_mb",
            usize::try_from(self.decode_table_budget_mb).unwrap_or(usize::MAX),
            1..=MAX_DECODE_TABLE_BUDGET_MB,
        )?;
        if self.kind == DetectorKind::Oracle && robot != RobotKind::Sim {
            return Err(ConfigError::invalid(
                file,
                "detection.kind",
                "the oracle detector exists only on the simulated robot",
            ));
        }
        Ok(())
    }
}

impl PlannerSection {
    /// Components in `1..=`[`MAX_PLANNER_COMPONENTS`], a timeout of at most a day, a goal in
    /// range.
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        check_count(
            file,
            "planner.max_components",
            self.max_components,
            1..=MAX_PLANNER_COMPONENTS,
        )?;
        if let Some(t) = self.timeout_s {
            check_range_above(file, "planner.timeout_s", t, DURATION_RANGE_S)?;
        }
        if let Some(g) = &self.goal {
            g.validate(file, "planner.goal")?;
        }
        check_range_above(
            file,
            "planner.replan_adopt_fraction",
            self.replan_adopt_fraction,
            0.0..=1.0,
        )?;
        check_range(
            file,
            "planner.replan_adopt_margin",
            self.replan_adopt_margin,
            0.0..=1.0,
        )?;
        Ok(())
    }

    /// The planner's wall-clock limit (validated to fit a `Duration`).
    pub fn timeout(&self) -> Option<std::time::Duration> {
        self.timeout_s
            .and_then(|t| std::time::Duration::try_from_secs_f64(t).ok())
    }
}

/// Every tag id the launch names (`estimation.masked_ids`, `sim.presence.present_ids`,
/// `sim.tag_facings[i].id`) is a landmark of its map, checked at load so that the error names
/// this file and the key rather than surfacing mid-run.
fn check_ids_on_map(config: &LaunchConfig, file: &Path) -> Result<(), ConfigError> {
    let map = crate::map::Map::load(&config.map)?;
    let known = |id: u32| map.index_of_id(id).is_some();
    check_known_ids(
        file,
        &config.estimation.masked_ids,
        |i| format!("estimation.masked_ids[{i}]"),
        map.file(),
        known,
    )?;
    if let Some(sim) = &config.sim {
        if let PresenceSpec::Given { present_ids } = &sim.presence {
            check_known_ids(
                file,
                present_ids,
                |i| format!("sim.presence.present_ids[{i}]"),
                map.file(),
                known,
            )?;
        }
        let faced: Vec<u32> = sim.tag_facings.iter().map(|f| f.id).collect();
        check_known_ids(
            file,
            &faced,
            |i| format!("sim.tag_facings[{i}].id"),
            map.file(),
            known,
        )?;
    }
    Ok(())
}

impl EstimationSection {
    /// The gate, when set, is a chi-square value in (0, 1e6]; no masked id twice.
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        check_unique_ids(file, self.masked_ids.iter(), |i| {
            format!("estimation.masked_ids[{i}]")
        })?;
        if self.spot_noise.is_some() {
            return Err(ConfigError::invalid(
                file,
                "estimation.spot_noise",
                "was removed: the estimator and the planner read one noise model, the `model:` \
                 section (write `model: {preset: spot_reference}` for the former \
                 `spot_noise: true`, or leave `model:` out for the simulated robot's noise)",
            ));
        }
        if let Some(g) = self.gate_chi2_2dof {
            check_range_above(file, "estimation.gate_chi2_2dof", g, 0.0..=1e6)?;
        }
        Ok(())
    }
}

impl SimSection {
    /// Tag height, presence and facings (each id once), and the physics ([`SimParams::validate`]).
    pub fn validate(&self, file: &Path, n_cameras: usize) -> Result<(), ConfigError> {
        check_range(file, "sim.tag_height_m", self.tag_height_m, 0.0..=100.0)?;
        if let PresenceSpec::Given { present_ids } = &self.presence {
            check_unique_ids(file, present_ids.iter(), |i| {
                format!("sim.presence.present_ids[{i}]")
            })?;
        }
        check_unique_ids(file, self.tag_facings.iter().map(|f| f.id), |i| {
            format!("sim.tag_facings[{i}].id")
        })?;
        for (i, f) in self.tag_facings.iter().enumerate() {
            check_range(
                file,
                &format!("sim.tag_facings[{i}].facing_rad"),
                f.facing_rad,
                ANGLE_RANGE_RAD,
            )?;
        }
        check_range(
            file,
            "sim.detection.miss_rate",
            self.detection.miss_rate,
            0.0..=1.0,
        )?;
        check_range(
            file,
            "sim.detection.false_positive_rate",
            self.detection.false_positive_rate,
            0.0..=1.0,
        )?;
        self.physics.validate(n_cameras, file)
    }
}

/// Default of `run.vitals_interval_s`, s: what the soak samples at.
pub const DEFAULT_VITALS_INTERVAL_S: f64 = 10.0;

impl RunSection {
    /// The progress and vitals intervals and the patrol's duration, each in (0, a day] s.
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        check_range_above(
            file,
            "run.progress_interval_s",
            self.progress_interval_s,
            DURATION_RANGE_S,
        )?;
        check_range_above(
            file,
            "run.vitals_interval_s",
            self.vitals_interval_s,
            DURATION_RANGE_S,
        )?;
        if let Some(t) = self.patrol_until_s {
            check_range_above(file, "run.patrol_until_s", t, DURATION_RANGE_S)?;
        }
        Ok(())
    }
}

fn camera_list_error(file: &Path) -> ConfigError {
    ConfigError::invalid(
        file,
        "ros.cameras",
        "camera topics are given per camera, as `cameras[i].image_topic` and \
         `cameras[i].camera_info_topic`",
    )
}

/// The camera_info topic next to an image topic: its last segment replaced by `camera_info`.
pub fn sibling_camera_info_topic(image_topic: &str) -> String {
    match image_topic.rsplit_once('/') {
        Some((parent, _)) => format!("{parent}/camera_info"),
        None => "camera_info".to_string(),
    }
}

/// The ROS topics of every camera of a ROS robot, checked, in camera-id order.
fn ros_camera_topics(
    cameras: &[CameraSection],
    ros: &RosConfig,
    file: &Path,
) -> Result<Vec<RosCameraTopics>, ConfigError> {
    if !ros.cameras.is_empty() {
        return Err(camera_list_error(file));
    }
    let mut out = Vec::with_capacity(cameras.len());
    for (i, c) in cameras.iter().enumerate() {
        let k = |f: &str| format!("cameras[{i}].{f}");
        let Some(image) = &c.image_topic else {
            return Err(ConfigError::invalid(
                file,
                k("image_topic"),
                "a ROS robot needs an image topic for every camera",
            ));
        };
        check_ros_name(file, &k("image_topic"), image, false)?;
        let info = c
            .camera_info_topic
            .clone()
            .unwrap_or_else(|| sibling_camera_info_topic(image));
        check_ros_name(file, &k("camera_info_topic"), &info, false)?;
        if &info == image {
            return Err(ConfigError::invalid(
                file,
                k("camera_info_topic"),
                format!("`{info}` is also the image topic"),
            ));
        }
        if let Some(j) = out
            .iter()
            .position(|t: &RosCameraTopics| t.image_topic == *image)
        {
            return Err(ConfigError::invalid(
                file,
                k("image_topic"),
                format!("`{image}` is already the image topic of cameras[{j}]"),
            ));
        }
        out.push(RosCameraTopics {
            image_topic: image.clone(),
            camera_info_topic: info,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("launch-configs")
    }

    fn load_text(name: &str, text: &str) -> Result<Launch, ConfigError> {
        let file = dir().join(name);
        let c: LaunchConfig = crate::config::parse_yaml(text, &file)?;
        Launch::from_config(c, &file)
    }

    fn killian_text() -> String {
        std::fs::read_to_string(dir().join("sim-killian.yaml")).unwrap()
    }

    #[test]
    fn the_estimator_the_planner_and_the_simulated_world_read_one_model() {
        let base = load_text("k.yaml", &killian_text()).unwrap();
        let noisier = load_text(
            "k.yaml",
            &killian_text().replace(
                "    heading_noise_rad_per_sqrt_m: 0.001\n",
                "    heading_noise_rad_per_sqrt_m: 0.004\n",
            ),
        )
        .unwrap();
        for l in [&base, &noisier] {
            let m = l.robot_model().model;
            let ekf = crate::runtime::estimator_setup::estimator_config(l).ekf;
            let planning = l.planning_models();
            let sim = l.config.sim.as_ref().unwrap().physics.odometry_noise();
            assert_eq!(
                ekf.heading_noise_rad_per_sqrt_m,
                m.odometry.heading_noise_rad_per_sqrt_m
            );
            assert_eq!(
                planning.heading_noise_rad_per_sqrt_m,
                m.odometry.heading_noise_rad_per_sqrt_m
            );
            assert_eq!(sim, m.sim_odometry(), "the world defaults to the model");
            assert_eq!(planning.max_sensor_range_m, l.config.detection.max_range_m);
            assert_eq!(
                planning.camera_fields_of_view.as_ref().map(Vec::len),
                Some(5)
            );
            assert!(l.sim_mismatch().is_empty());
        }
        assert_eq!(
            noisier
                .robot_model()
                .model
                .odometry
                .heading_noise_rad_per_sqrt_m,
            0.004
        );
        // The planner's edge covariance follows the config's noise value.
        let map = crate::map::Map::load(&base.config.map).unwrap();
        let landmarks = map.landmark_positions();
        let start = crate::geometry::pose(0.0, 0.0, 0.0);
        let target = nalgebra::Point2::new(10.0, 0.0);
        let cov0 = nalgebra::Matrix3::from_diagonal_element(0.01);
        let edge = |l: &Launch| {
            crate::belief::iterative_ekf_edge(
                &l.planning_models(),
                landmarks,
                &[],
                &start,
                &target,
                &cov0,
            )
            .1
        };
        let (a, b) = (edge(&base), edge(&noisier));
        // The heading variance added along the edge: h^2 grows 16x (plus the same hs^2 dt).
        let (da, db) = (a[(2, 2)] - cov0[(2, 2)], b[(2, 2)] - cov0[(2, 2)]);
        assert!(
            db > 5.0 * da && da > 0.0,
            "added heading variance {da} -> {db}"
        );
    }

    #[test]
    fn a_world_that_differs_from_the_model_is_named_a_mismatch() {
        let text = killian_text().replace(
            "    # mismatch, which the run summary names.\n",
            "    # mismatch, which the run summary names.\n    odometry: {heading_noise_rad_per_sqrt_s: 0.01}\n",
        );
        let l = load_text("k.yaml", &text).unwrap();
        let m = l.sim_mismatch();
        assert_eq!(m.len(), 1, "{m:?}");
        assert!(m[0].contains("sim.physics.odometry"), "{m:?}");
    }

    #[test]
    fn every_shipped_launch_config_loads() {
        let mut n = 0;
        for p in shipped_files() {
            let l = Launch::load(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(l.config.map.is_file());
            n += 1;
        }
        assert!(n >= 4, "only {n} launch configs");
    }

    fn shipped_files() -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(dir())
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
            .collect();
        v.sort();
        v
    }

    /// Every numeric key of every shipped launch config (defaults included: the config is
    /// walked in its serde form), set in turn to NaN, infinities or 1e308 (floats) or 1e308,
    /// -1, 1.5 (integers), is refused naming the file, and floats naming their key.
    #[test]
    fn every_numeric_key_of_every_shipped_config_refuses_values_at_the_edges() {
        use crate::config::edge_values::{
            BAD_FLOATS, BAD_INTEGERS, key_name, numeric_leaves, with_leaf,
        };
        let mut checked = 0;
        for file in shipped_files() {
            let text = std::fs::read_to_string(&file).unwrap();
            let raw: LaunchConfig = crate::config::parse_yaml(&text, &file).unwrap();
            let v = serde_json::to_value(&raw).unwrap();
            let load = |text: &str| {
                crate::config::parse_yaml::<LaunchConfig>(text, &file)
                    .and_then(|c| Launch::from_config(c, &file))
            };
            // The serde form itself loads: only the edited value makes a difference.
            load(&serde_json::to_string(&v).unwrap()).unwrap_or_else(|e| panic!("{e}"));
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            let leaves = numeric_leaves(&v);
            assert!(
                leaves.len() > 60,
                "{name}: only {} numeric keys",
                leaves.len()
            );
            for (leaf, is_float) in leaves {
                let key = key_name(&leaf);
                let bad: &[&str] = if is_float { &BAD_FLOATS } else { &BAD_INTEGERS };
                for lit in bad {
                    let e = match load(&with_leaf(&v, &leaf, lit)) {
                        Ok(_) => panic!("{name}: `{key}: {lit}` was accepted"),
                        Err(e) => e.to_string(),
                    };
                    assert!(e.contains(&name), "{key}: {lit}: {e}");
                    if is_float {
                        assert!(e.contains(&format!("`{key}`")), "{key}: {lit}: {e}");
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked > 1000, "only {checked} edge values tried");
    }

    /// The standard deviation class, on every shipped config: each numeric key named as a
    /// deviation (`*_std*`) or a noise density (`*_noise_*`), wherever it sits, refuses -1
    /// and a value past [`crate::config::std_dev_bound`] by name, and refuses 0 unless it is
    /// noise that may be absent (a density per sqrt(m) or sqrt(s), the simulated base's
    /// actuation).
    #[test]
    fn every_standard_deviation_of_every_shipped_config_follows_one_rule() {
        use crate::config::edge_values::{Seg, key_name, numeric_leaves, with_leaf};
        let mut checked = 0;
        for file in shipped_files() {
            let text = std::fs::read_to_string(&file).unwrap();
            let raw: LaunchConfig = crate::config::parse_yaml(&text, &file).unwrap();
            let v = serde_json::to_value(&raw).unwrap();
            let load = |text: &str| {
                crate::config::parse_yaml::<LaunchConfig>(text, &file)
                    .and_then(|c| Launch::from_config(c, &file))
            };
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            for (leaf, _) in numeric_leaves(&v) {
                let Some(Seg::Key(last)) = leaf.last() else {
                    continue;
                };
                if !(last.contains("_std") || last.contains("_noise_")) {
                    continue;
                }
                let key = key_name(&leaf);
                let zero_ok = key.contains("_per_sqrt_") || key.contains(".actuation.");
                let over = format!("{}", crate::config::std_dev_bound(&key) * 1.01);
                let mut bad = vec!["-1", over.as_str()];
                if !zero_ok {
                    bad.push("0");
                }
                for lit in bad {
                    let e = match load(&with_leaf(&v, &leaf, lit)) {
                        Ok(_) => panic!("{name}: `{key}: {lit}` was accepted"),
                        Err(e) => e.to_string(),
                    };
                    assert!(
                        e.contains(&name)
                            && e.contains(&format!("`{key}`"))
                            && e.contains("standard deviation"),
                        "{key}: {lit}: {e}"
                    );
                    checked += 1;
                }
                if zero_ok {
                    load(&with_leaf(&v, &leaf, "0"))
                        .unwrap_or_else(|e| panic!("{name}: `{key}: 0` refused: {e}"));
                }
            }
        }
        assert!(checked > 50, "only {checked} deviations tried");
    }

    /// The id-list class, on every shipped config with a simulated world: camera names,
    /// `estimation.masked_ids`, `sim.presence.present_ids` and `sim.tag_facings[i].id` each
    /// refuse a repeat (naming the second entry) and an id that is not on the map (naming
    /// the entry and the map file).
    #[test]
    fn every_id_list_refuses_repeats_and_ids_off_the_map() {
        use serde_json::json;
        let mut checked = 0;
        for file in shipped_files() {
            let text = std::fs::read_to_string(&file).unwrap();
            let raw: LaunchConfig = crate::config::parse_yaml(&text, &file).unwrap();
            let v = serde_json::to_value(&raw).unwrap();
            let load = |v: &serde_json::Value| {
                crate::config::parse_yaml::<LaunchConfig>(&v.to_string(), &file)
                    .and_then(|c| Launch::from_config(c, &file))
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            };
            let name = file.file_name().unwrap().to_string_lossy().into_owned();
            let map = crate::map::Map::load(&resolve(file.parent().unwrap(), &raw.map)).unwrap();
            let id = map.landmarks()[0].id;
            let map_name = map
                .file()
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            type Set = fn(&mut serde_json::Value, serde_json::Value);
            let mut lists: Vec<(&str, Set)> = vec![("estimation.masked_ids", |v, ids| {
                v["estimation"]["masked_ids"] = ids
            })];
            if raw.sim.is_some() {
                lists.push(("sim.presence.present_ids", |v, ids| {
                    v["sim"]["presence"] = json!({"kind": "given", "present_ids": ids})
                }));
                lists.push(("sim.tag_facings", |v, ids| {
                    let facings: Vec<_> = ids
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|id| json!({"id": id, "facing_rad": 0.0}))
                        .collect();
                    v["sim"]["tag_facings"] = json!(facings)
                }));
            }
            for (list, set) in lists {
                let entry = |i: usize| {
                    if list == "sim.tag_facings" {
                        format!("`{list}[{i}].id`")
                    } else {
                        format!("`{list}[{i}]`")
                    }
                };
                let mut ok = v.clone();
                set(&mut ok, json!([id]));
                load(&ok).unwrap_or_else(|e| panic!("{name}: {list}: [{id}]: {e}"));
                let mut twice = v.clone();
                set(&mut twice, json!([id, id]));
                let e = load(&twice).expect_err(&format!("{name}: {list} twice"));
                assert!(
                    e.contains(&name) && e.contains(&entry(1)) && e.contains("twice"),
                    "{e}"
                );
                let mut off = v.clone();
                set(&mut off, json!([id, 999_999]));
                let e = load(&off).expect_err(&format!("{name}: {list} off the map"));
                assert!(
                    e.contains(&name) && e.contains(&entry(1)) && e.contains(&map_name),
                    "{e}"
                );
                checked += 1;
            }
            if raw.cameras.len() > 1 {
                let mut twice = v.clone();
                twice["cameras"][1]["name"] = v["cameras"][0]["name"].clone();
                let e = load(&twice).expect_err(&format!("{name}: camera name twice"));
                assert!(
                    e.contains(&name) && e.contains("`cameras[1].name`") && e.contains("twice"),
                    "{e}"
                );
                checked += 1;
            }
        }
        assert!(checked > 15, "only {checked} id lists tried");
    }

    #[test]
    fn overrides_are_written_into_the_launch_once() {
        let l = Launch::load(&dir().join("sim-killian.yaml")).unwrap();
        let o = super::super::RunOptions {
            planner: Some(PlannerKind::BruleE),
            seed: Some(7),
            log: Some(PathBuf::from("/tmp/x.mcap")),
            realtime: Some(false),
            present_ids: Some(vec![1, 2]),
            masked_ids: Some(vec![209]),
            run_id: None,
            patrol_until_s: None,
            vitals_csv: None,
        };
        let c = l.clone().with_overrides(&o).unwrap().config;
        assert_eq!(c.planner.kind, PlannerKind::BruleE);
        assert_eq!(c.run.seed, 7);
        assert_eq!(c.run.log.as_deref(), Some(Path::new("/tmp/x.mcap")));
        assert!(!c.run.realtime);
        assert_eq!(
            c.sim.as_ref().unwrap().presence,
            PresenceSpec::Given {
                present_ids: vec![1, 2]
            }
        );
        assert_eq!(c.estimation.masked_ids, vec![209]);
        // No overrides: the launch as loaded. A seed alone also reseeds a sampled presence.
        assert_eq!(
            l.clone()
                .with_overrides(&Default::default())
                .unwrap()
                .config,
            l.config
        );
        let seeded = l
            .with_overrides(&super::super::RunOptions {
                seed: Some(3),
                ..Default::default()
            })
            .unwrap();
        assert_eq!(
            seeded.config.sim.unwrap().presence,
            PresenceSpec::Sample { seed: 3 }
        );
        // A ROS robot cannot run faster than real time.
        let ros = Launch::load(&dir().join("spot-xavier.yaml")).unwrap();
        let e = ros
            .with_overrides(&super::super::RunOptions {
                realtime: Some(false),
                ..Default::default()
            })
            .unwrap_err()
            .to_string();
        assert!(e.contains("--realtime") && e.contains("real time"), "{e}");
    }

    #[test]
    fn an_unknown_tag_family_is_refused_at_load_with_the_key() {
        let text = killian_text().replace("  family: tag36h11\n", "  family: tag99h1\n");
        let e = load_text("fam.yaml", &text).unwrap_err().to_string();
        assert!(
            e.contains("fam.yaml") && e.contains("family") && e.contains("tag99h1"),
            "{e}"
        );
        let text = killian_text().replace("  family: tag36h11\n", "  family: tagStandard41h12\n");
        let l = load_text("fam.yaml", &text).unwrap();
        assert_eq!(l.config.detection.family, FamilyKind::TagStandard41h12);
    }

    #[test]
    fn replanning_on_observed_presence_loads_with_its_presence_model() {
        let text = killian_text().replace(
            "  replan_on_observation: false\n",
            "  replan_on_observation: true\n",
        );
        let l = load_text("replan.yaml", &text).unwrap_or_else(|e| panic!("{e}"));
        assert!(l.config.planner.replan_on_observation);
        // sim-killian.yaml writes the defaults, rounded.
        assert_eq!(
            l.config.presence,
            PresenceParams {
                look_angle_rad: 0.1745,
                detection_gate_chi2: 13.82,
                ..PresenceParams::default()
            }
        );
        // Without a `presence:` section the defaults hold.
        let text = std::fs::read_to_string(dir().join("sim-grid.yaml")).unwrap();
        let l = load_text("grid.yaml", &text).unwrap();
        assert_eq!(l.config.presence, PresenceParams::default());
    }

    #[test]
    fn an_endless_config_file_is_refused() {
        let e = Launch::load(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/dev/zero") && e.contains("limit"), "{e}");
    }

    #[test]
    fn spot_xavier_is_a_ros_robot_with_five_calibrated_cameras() {
        let l = Launch::load(&dir().join("spot-xavier.yaml")).unwrap_or_else(|e| panic!("{e}"));
        let c = &l.config;
        assert_eq!(c.robot.kind, RobotKind::Ros);
        assert_eq!(c.detection.kind, DetectorKind::Apriltag);
        let names: Vec<&str> = c.cameras.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["frontleft", "frontright", "left", "right", "back"]);
        let ros = c.ros.as_ref().expect("ros section");
        assert_eq!(ros.cameras.len(), 5);
        for (cam, topics) in c.cameras.iter().zip(&ros.cameras) {
            let want = format!("/spot/camera/{}/image", cam.name);
            assert_eq!(topics.image_topic, want);
            assert_eq!(
                topics.camera_info_topic,
                sibling_camera_info_topic(&want),
                "{}",
                cam.name
            );
            let cal = cam.calibration.as_ref().expect("calibration");
            assert!(
                cal.is_file() && cal.ends_with("spot-rig.yaml"),
                "{}",
                cal.display()
            );
        }
        // Every camera has its own calibration in the rig, with the image size Spot sends.
        let models = crate::runtime::ros_run::camera_models(&l).unwrap_or_else(|e| panic!("{e}"));
        for ((path, m), cam) in models.iter().flatten().zip(&c.cameras) {
            let own = crate::perception::load_calibration(
                &path.with_file_name(format!("spot/{}.yaml", cam.name)),
            )
            .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(m, &own, "{}", cam.name);
            assert_eq!((m.width, m.height), (640, 480));
        }
        assert_eq!(ros.odom_topic, "/spot/odometry");
        assert_eq!(ros.networks, vec![std::net::Ipv4Addr::LOCALHOST]);
        let lim = &c.execution.limits;
        assert!(lim.max_linear_mps > 0.0 && lim.max_linear_mps <= 1.6);
        assert_eq!(lim.max_reverse_mps, 0.0);
    }

    fn ros_text() -> String {
        std::fs::read_to_string(dir().join("spot-xavier.yaml")).unwrap()
    }

    #[test]
    fn ros_camera_topics_are_filled_checked_and_named() {
        // camera_info_topic defaults to the sibling of the image topic.
        let text = ros_text().replace(", camera_info_topic: /spot/camera/back/camera_info}", "}");
        let l = load_text("ok.yaml", &text).unwrap();
        let ros = l.config.ros.unwrap();
        assert_eq!(
            ros.cameras.last().map(|t| t.camera_info_topic.as_str()),
            Some("/spot/camera/back/camera_info")
        );
        let cases = [
            (
                "image_topic: /spot/camera/left/image,",
                "",
                "cameras[2].image_topic",
            ),
            (
                "image_topic: /spot/camera/left/image,",
                "image_topic: /spot/camera/frontleft/image,",
                "cameras[2].image_topic",
            ),
            (
                "camera_info_topic: /spot/camera/right/camera_info}",
                "camera_info_topic: /spot/camera/right/image}",
                "cameras[3].camera_info_topic",
            ),
            (
                "image_topic: /spot/camera/back/image,",
                "image_topic: /spot/camera/2back,",
                "cameras[4].image_topic",
            ),
            ("  node_name: brule ", "  node_name: a/b ", "ros.node_name"),
            (
                "  sensor_queue_depth: 2 ",
                "  sensor_queue_depth: 2\n  cameras: []\n  bogus_key: 1 ",
                "bogus_key",
            ),
            (
                "  sensor_queue_depth: 2 ",
                "  cameras: [{image_topic: /a, camera_info_topic: /b}]\n  sensor_queue_depth: 2 ",
                "ros.cameras",
            ),
            (
                "  max_image_bytes: 1048576 ",
                "  max_image_bytes: 0 ",
                "ros.max_image_bytes",
            ),
        ];
        for (from, to, key) in cases {
            let text = ros_text();
            assert!(text.contains(from), "{from}");
            let e = load_text("bad.yaml", &text.replacen(from, to, 1))
                .unwrap_err()
                .to_string();
            assert!(e.contains("bad.yaml") && e.contains(key), "{key}: {e}");
        }
        // The earlier spellings of the section still load.
        let text = ros_text()
            .replace(
                "  odom_topic: /spot/odometry ",
                "  odometry_topic: /spot/odometry ",
            )
            .replace("  cmd_vel_kind: twist ", "  cmd_vel_stamped: true ");
        let ros = load_text("old.yaml", &text).unwrap().config.ros.unwrap();
        assert_eq!(ros.odom_topic, "/spot/odometry");
        assert_eq!(ros.cmd_vel_kind, crate::ros::CmdVelKind::TwistStamped);
    }

    #[test]
    fn an_unknown_key_is_named_with_the_file() {
        let text = killian_text().replace(
            "  control_rate_hz: 20\n",
            "  control_rate_hz: 20\n  contrl_gain: 3\n",
        );
        let e = load_text("typo.yaml", &text).unwrap_err().to_string();
        assert!(e.contains("typo.yaml") && e.contains("contrl_gain"), "{e}");
        let text = killian_text().replace("name: sim-killian\n", "name: sim-killian\nspeed: 1\n");
        let e = load_text("typo2.yaml", &text).unwrap_err().to_string();
        assert!(e.contains("typo2.yaml") && e.contains("speed"), "{e}");
    }

    #[test]
    fn a_missing_calibration_file_is_named_with_the_key() {
        let text = killian_text().replacen(
            "{name: frontleft, rate_hz: 4,",
            "{name: frontleft, calibration: ../calib/no-such-camera.yaml, rate_hz: 4,",
            1,
        );
        let e = load_text("cal.yaml", &text).unwrap_err().to_string();
        assert!(
            e.contains("cal.yaml")
                && e.contains("cameras[0].calibration")
                && e.contains("no-such-camera.yaml"),
            "{e}"
        );
    }

    #[test]
    fn a_negative_speed_limit_is_named_with_the_key() {
        let text =
            killian_text().replace("    max_linear_mps: 0.5\n", "    max_linear_mps: -0.5\n");
        let e = load_text("neg.yaml", &text).unwrap_err().to_string();
        assert!(
            e.contains("neg.yaml") && e.contains("execution.limits.max_linear_mps"),
            "{e}"
        );
    }

    #[test]
    fn other_bad_values_are_named() {
        let cases = [
            ("map: ../maps/killian.yaml", "map: ../maps/nope.yaml", "map"),
            (
                "  detection_probability: 1.0\n",
                "  detection_probability: 0\n",
                "model.detection_probability",
            ),
            (
                "  detection_probability: 1.0\n",
                "  detection_probability: 1.01\n",
                "model.detection_probability",
            ),
            (
                "    heading_noise_rad_per_sqrt_s: 0.001\n",
                "    heading_noise_rad_per_sqrt_s: -0.001\n",
                "model.odometry.heading_noise_rad_per_sqrt_s",
            ),
            (
                "    bearing_noise_std_rad: 0.01\n",
                "    bearing_noise_std_rad: 0\n",
                "model.range_bearing.bearing_noise_std_rad",
            ),
            (
                "  masked_ids: []\n",
                "  masked_ids: []\n  spot_noise: true\n",
                "estimation.spot_noise",
            ),
            (
                "rate_hz: 4, mount: {x_m: 0.40, y_m: 0.05",
                "rate_hz: -4, mount: {x_m: 0.40, y_m: 0.05",
                "cameras[0].rate_hz",
            ),
            (
                "  max_range_m: 2.5\n",
                "  max_range_m: .nan\n",
                "detection.max_range_m",
            ),
            (
                "    physics_rate_hz: 100\n",
                "    physics_rate_hz: 0\n",
                "sim.physics.physics_rate_hz",
            ),
            (
                "    max_odometry_age_s: 0.5\n",
                "    max_odometry_age_s: -1\n",
                "execution.watchdog.max_odometry_age_s",
            ),
            (
                "    faults: []\n",
                "    faults: [{kind: odometry_nan, start_s: 1, duration_s: -2}]\n",
                "sim.physics.faults[0].duration_s",
            ),
            (
                "    faults: []\n",
                "    faults: [{kind: camera_blackout, camera: 9, start_s: 1, duration_s: 2}]\n",
                "sim.physics.faults[0].camera",
            ),
            (
                "  kind: oracle\n",
                "  kind: apriltag\n",
                "cameras[0].calibration",
            ),
            (
                "  queue_depth: 1\n",
                "  queue_depth: 18446744073709551615\n",
                "detection.queue_depth",
            ),
            ("  threads: 1\n", "  threads: 0\n", "detection.threads"),
            (
                "  goal: null\n",
                "  goal: {x_m: 1, y_m: 2, heading_rad: .inf}\n",
                "planner.goal.heading_rad",
            ),
            (
                "  false_positive_rate: 0.01\n",
                "  false_positive_rate: 0.95\n",
                "presence.false_positive_rate",
            ),
            (
                "  declare_present_at: 0.99\n",
                "  declare_present_at: 1.0\n",
                "presence.declare_present_at",
            ),
            (
                "  declare_absent_at: 0.01\n",
                "  declare_absent_at: 0.0\n",
                "presence.declare_absent_at",
            ),
            (
                "  detection_probability: 0.9\n",
                "  detection_probability: 1.0\n",
                "presence.detection_probability",
            ),
            (
                "  gate_chi2_2dof: 13.82\n",
                "  gate_chi2_2dof: -1\n",
                "estimation.gate_chi2_2dof",
            ),
        ];
        for (from, to, key) in cases {
            let text = killian_text();
            assert!(text.contains(from), "{from}");
            let e = load_text("bad.yaml", &text.replacen(from, to, 1))
                .unwrap_err()
                .to_string();
            assert!(e.contains("bad.yaml") && e.contains(key), "{key}: {e}");
        }
    }
}
