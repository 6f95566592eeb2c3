//! The ROS 2 robot of `brule run` ([`super::robot::RobotSource::Ros`]): one node
//! ([`crate::ros::connect`]) gives the pipeline its odometry, cameras, `cmd_vel` sink and
//! telemetry (estimate, `nav_msgs/Path`, TF `map -> odom`, tag detections, `/diagnostics`);
//! the run clock is the wall clock (ROS time in stamps is Unix time).
//!
//! In: a validated [`Launch`] with `robot.kind: ros` (its `ros:` section carries the camera
//! topics, filled from `cameras[i]` at load), the map, and optionally one [`FrameDetector`]
//! per camera and the plan function. Out: a [`ConnectedRobot`] for
//! [`super::robot::run_robot`], whose [`RosEnding`] tells the base to stop once more.
//!
//! Shutdown: whatever ends the run (goal, abort, Ctrl-C), the pipeline stops the robot; then
//! one more zero command is sent and the node stays up [`FINAL_STOP_LINGER_S`] for DDS to
//! deliver it.
//!
//! Input health: once a second every ROS input (odometry, each camera) is reported on
//! `/diagnostics` as `brule/ros/odometry`, `brule/ros/camera/<name>` ([`input_health`]):
//! stale when nothing arrived in the last period, warn when messages were refused or lost.
//!
//! Cameras and their calibration: a camera's intrinsics come from its calibration file or, with
//! `calibration: camera_info`, from the robot's first valid `CameraInfo`; its mount from the
//! launch or, with `extrinsics: tf`, from the robot's static transforms. Both are read before
//! the run starts ([`super::robot_calibration`]), and the detectors and the planner's fields
//! of view are built from them. Every frame is then checked against the model its detector
//! uses ([`CalibratedCamera`]): a frame of another size, or one whose live `CameraInfo`
//! differs in any entry of K, in the distortion model or in any coefficient (beyond
//! [`MAX_INTRINSICS_MISMATCH`] / [`crate::ros::camera_info::MAX_DISTORTION_MISMATCH`]), is
//! refused and counted, naming what differs, so a detector never turns pixels into ranges
//! with the wrong camera model.
//!
//! Motion setup: with `ros.spot_setup: claim_power_stand` the driver's `claim`, `power_on` and
//! `stand` services are called (in order, each within `ros.service_timeout_s`) after the
//! calibration was read and before the pipeline starts; the run does not start unless all
//! succeed. With `ros.spot_release: sit_release`, `sit` and `release` are called after the
//! final stop, whatever ended the run (goal, abort, signal).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use futures::future::BoxFuture;
use tokio::sync::watch;

use super::config::{DetectorKind, ExtrinsicsSource};
use super::connected::ConnectedRobot;
use super::robot_calibration::{CameraFromRobot, read_from_robot, rig_on_robot, with_robot_mounts};
use super::stages::HandedBack;
use super::summary::RobotFinish;
use super::vitals::Gauge;
use super::{
    FrameDetector, Launch, PipelineOutcome, PlanFn, Record, RobotIo, RunEvent, RunEventKind,
    RunObserver, RuntimeError,
};
use crate::config::ConfigError;
use crate::map::Map;
use crate::msgs::sensor_msgs::CameraInfo;
use crate::perception::{CameraModel, load_rig_or_calibration};
use crate::ros::config::{SpotRelease, SpotSetup};
use crate::ros::{self, DriverServices, InputCounters, InputCounts, RosCamera, RosRobot};
use crate::sensors::{
    Camera, Clock, Frame, GroundTruthSource, HealthLevel, HealthReport, SensorError,
    VelocityCommand, WallClock,
};
use crate::types::Stamp;

pub use crate::ros::camera_info::MAX_INTRINSICS_MISMATCH;

/// Why a frame does not fit the camera model in use, or `None` if it does: its size, and
/// every entry of its camera info ([`crate::ros::camera_info::calibration_differences`]).
pub fn calibration_mismatch(
    model: &CameraModel,
    frame: &Frame,
    info: Option<&CameraInfo>,
) -> Option<String> {
    if (frame.width(), frame.height()) != (model.width, model.height) {
        return Some(format!(
            "image is {}x{} but the calibration in use says {}x{}",
            frame.width(),
            frame.height(),
            model.width,
            model.height
        ));
    }
    let diff = crate::ros::camera_info::calibration_differences(model, info?);
    (!diff.is_empty()).then(|| {
        format!(
            "camera_info differs from the calibration in use: {}",
            diff.join(", ")
        )
    })
}

/// A ROS camera whose frames must fit the calibration its detector uses (see the module doc).
/// Frames that do not are refused (`Ok(None)`), counted and logged (first, then every power
/// of two), naming the camera, the source of the calibration and what differs.
pub struct CalibratedCamera {
    inner: RosCamera,
    model: Option<(PathBuf, CameraModel)>,
    refused: Arc<AtomicU64>,
}

impl CalibratedCamera {
    /// Wraps `inner`; `model` is the calibration in use and where it came from (a file, or
    /// `camera_info` for the robot's own at start; None: frames pass).
    pub fn new(inner: RosCamera, model: Option<(PathBuf, CameraModel)>) -> Self {
        Self {
            inner,
            model,
            refused: Arc::default(),
        }
    }

    /// Frames refused for not fitting the calibration, shared (keeps updating).
    pub fn refused(&self) -> Arc<AtomicU64> {
        self.refused.clone()
    }

    /// The ROS-level counts of the wrapped camera.
    pub fn counters(&self) -> Arc<InputCounters> {
        self.inner.counters()
    }
}

impl Camera for CalibratedCamera {
    fn index(&self) -> usize {
        self.inner.index()
    }

    fn name(&self) -> &str {
        self.inner.name()
    }

    fn next_frame(&mut self) -> BoxFuture<'_, Result<Option<Frame>, SensorError>> {
        Box::pin(async move {
            let Some(frame) = self.inner.next_frame().await? else {
                return Ok(None);
            };
            let Some((file, model)) = &self.model else {
                return Ok(Some(frame));
            };
            match calibration_mismatch(model, &frame, self.inner.camera_info()) {
                None => Ok(Some(frame)),
                Some(why) => {
                    let n = self.refused.fetch_add(1, Ordering::Relaxed) + 1;
                    if n.is_power_of_two() {
                        tracing::warn!(
                            "{}: frame refused ({n} so far): {why} (calibration in use: {})",
                            self.inner.name(),
                            file.display()
                        );
                    }
                    Ok(None)
                }
            }
        })
    }
}

/// Loads the calibration of every camera of a launch (None where none is given). A
/// calibration may be a single camera file or a rig file (`cameras:`), where the camera of
/// the same name is used (or its only camera).
pub fn camera_models(launch: &Launch) -> Result<Vec<Option<(PathBuf, CameraModel)>>, ConfigError> {
    let mut out = Vec::with_capacity(launch.config.cameras.len());
    for (i, c) in launch.config.cameras.iter().enumerate() {
        let Some(path) = &c.calibration else {
            out.push(None);
            continue;
        };
        let mut rig = load_rig_or_calibration(path)?;
        let at = match rig.cameras.iter().position(|r| r.name == c.name) {
            Some(at) => at,
            None if rig.cameras.len() == 1 => 0,
            None => {
                let names: Vec<&str> = rig.cameras.iter().map(|r| r.name.as_str()).collect();
                return Err(ConfigError::invalid(
                    &launch.file,
                    format!("cameras[{i}].calibration"),
                    format!(
                        "the rig file {} has no camera `{}` (cameras: {})",
                        path.display(),
                        c.name,
                        names.join(", ")
                    ),
                ));
            }
        };
        let model = rig.cameras.swap_remove(at).model;
        out.push(Some((path.clone(), model)));
    }
    Ok(out)
}

/// The detectors `brule run` builds for a ROS launch: one libapriltag detector per camera,
/// from its calibration ([`super::detectors::apriltag_detector`]).
pub fn launch_detectors(launch: &Launch) -> Result<Vec<Box<dyn FrameDetector>>, RuntimeError> {
    if launch.config.detection.kind != DetectorKind::Apriltag {
        return Err(ConfigError::invalid(
            &launch.file,
            "detection.kind",
            "a ROS robot needs the apriltag detector",
        )
        .into());
    }
    (0..launch.config.cameras.len())
        .map(|i| {
            super::detectors::apriltag_detector(launch, i)
                .map(|d| Box::new(d) as Box<dyn FrameDetector>)
                .map_err(RuntimeError::from)
        })
        .collect()
}

/// Period of the input health reports on `/diagnostics`, s.
pub const INPUT_HEALTH_PERIOD_S: f64 = 1.0;

/// The health of one ROS input over the last period, from its counts at the start (`before`)
/// and end (`now`) of the period and the frames refused for not fitting the calibration in it
/// (`unfit`): `Stale` if nothing was received, `Warn` if anything was refused, unfit or lost,
/// else `Ok`. The message gives the period's and the run's counts.
pub fn input_health(
    stamp: Stamp,
    name: &str,
    before: InputCounts,
    now: InputCounts,
    unfit: u64,
) -> HealthReport {
    let d = |a: u64, b: u64| a.saturating_sub(b);
    let received = d(now.received, before.received);
    let refused = d(now.rejected, before.rejected);
    let lost = d(now.lost, before.lost);
    let level = if received == 0 {
        HealthLevel::Stale
    } else if refused > 0 || lost > 0 || unfit > 0 {
        HealthLevel::Warn
    } else {
        HealthLevel::Ok
    };
    let mut message = format!(
        "last {INPUT_HEALTH_PERIOD_S} s: {received} received, {refused} refused, {lost} lost"
    );
    if unfit > 0 {
        message.push_str(&format!(", {unfit} not fitting the calibration"));
    }
    message.push_str(&format!(
        "; run: {} received, {} refused, {} lost",
        now.received, now.rejected, now.lost
    ));
    HealthReport {
        stamp,
        name: name.to_string(),
        level,
        message,
    }
}

/// How long the node stays up after the final stop, so DDS can deliver it (and repair it
/// for reliable subscribers) before the participant goes, s.
pub const FINAL_STOP_LINGER_S: f64 = 0.2;

type CameraCounts = (String, Arc<InputCounters>, Arc<AtomicU64>);

/// [`input_health`] of every ROS input (odometry, each camera), once per
/// [`INPUT_HEALTH_PERIOD_S`]: the pipeline publishes it on `/diagnostics`.
struct RosInputHealth {
    odometry: Arc<InputCounters>,
    cameras: Vec<CameraCounts>,
    odometry_before: InputCounts,
    cameras_before: Vec<(InputCounts, u64)>,
}

impl RosInputHealth {
    /// The first period starts now.
    fn new(odometry: Arc<InputCounters>, cameras: Vec<CameraCounts>) -> Self {
        let odometry_before = odometry.snapshot();
        let cameras_before = cameras
            .iter()
            .map(|(_, c, u)| (c.snapshot(), u.load(Ordering::Relaxed)))
            .collect();
        Self {
            odometry,
            cameras,
            odometry_before,
            cameras_before,
        }
    }
}

impl crate::sensors::InputHealthSource for RosInputHealth {
    fn period_s(&self) -> f64 {
        INPUT_HEALTH_PERIOD_S
    }

    fn reports(&mut self, now: Stamp) -> Vec<HealthReport> {
        let odo = self.odometry.snapshot();
        let mut reports = vec![input_health(
            now,
            "ros/odometry",
            self.odometry_before,
            odo,
            0,
        )];
        self.odometry_before = odo;
        for ((name, c, u), before) in self.cameras.iter().zip(self.cameras_before.iter_mut()) {
            let (snap, unfit) = (c.snapshot(), u.load(Ordering::Relaxed));
            reports.push(input_health(
                now,
                &format!("ros/camera/{name}"),
                before.0,
                snap,
                unfit.saturating_sub(before.1),
            ));
            *before = (snap, unfit);
        }
        reports
    }
}

/// The ROS-level counts of a run, as one line.
fn input_counts_line(odometry: &InputCounters, cameras: &[CameraCounts]) -> (String, bool) {
    let o = odometry.snapshot();
    let mut any_refused = o.rejected > 0;
    let mut line = format!(
        "ROS inputs: odometry {} received, {} refused, {} lost",
        o.received, o.rejected, o.lost
    );
    for (name, c, refused) in cameras {
        let c = c.snapshot();
        let r = refused.load(Ordering::Relaxed);
        any_refused |= c.rejected > 0 || r > 0;
        line.push_str(&format!(
            "; {name}: {} images received, {} refused, {} lost, {} not fitting the calibration",
            c.received, c.rejected, c.lost, r
        ));
    }
    (line, any_refused)
}

/// The DDS inputs' counters as vitals gauges: odometry samples received and lost (gaps in the
/// publisher's sequence numbers: overwritten in the reader's bounded history or lost in
/// transport), and each camera's lost images, by camera index.
fn dds_gauges(
    odometry: &Arc<InputCounters>,
    cameras: &[(String, Arc<InputCounters>, Arc<AtomicU64>)],
) -> Vec<Gauge> {
    let c = odometry.clone();
    let mut gauges = vec![Gauge::new("odometry_dds_received", move || {
        c.snapshot().received
    })];
    let c = odometry.clone();
    gauges.push(Gauge::new("odometry_dds_lost", move || c.snapshot().lost));
    for (i, (_, counts, _)) in cameras.iter().enumerate() {
        let c = counts.clone();
        gauges.push(Gauge::new(format!("camera_dds_lost_{i}"), move || {
            c.snapshot().lost
        }));
    }
    gauges
}

/// Connects to the ROS 2 robot of `launch` (already with the run's overrides): joins the DDS
/// domain, reads what the launch takes from the robot (intrinsics, camera mounts, within
/// `startup_timeout_s`), builds the detectors and the planner from them unless given, and
/// claims, powers and stands the robot if `ros.spot_setup` says so. Must be called inside a
/// multi-threaded tokio runtime (the node's spinner and the detectors need it).
pub async fn connect(
    launch: Launch,
    map: &Map,
    detectors: Option<Vec<Box<dyn FrameDetector>>>,
    plan: Option<PlanFn>,
    observer: Box<dyn RunObserver>,
    cancel: watch::Receiver<bool>,
) -> Result<(ConnectedRobot, RosEnding), RuntimeError> {
    let c = &launch.config;
    let Some(ros) = c.ros.clone() else {
        return Err(ConfigError::invalid(&launch.file, "ros", "missing").into());
    };
    ros.check_build(&launch.file, "ros")?;
    if let Some(d) = &detectors
        && d.len() != c.cameras.len()
    {
        return Err(RuntimeError::DetectorCount {
            detectors: d.len(),
            cameras: c.cameras.len(),
            file: launch.file.clone(),
        });
    }
    if detectors.is_none() && c.detection.kind != DetectorKind::Apriltag {
        return Err(ConfigError::invalid(
            &launch.file,
            "detection.kind",
            "a ROS robot needs the apriltag detector",
        )
        .into());
    }
    if ros.cameras.len() != c.cameras.len() {
        return Err(ConfigError::invalid(
            &launch.file,
            "cameras",
            format!(
                "{} camera topic pair(s) for {} camera(s): load the launch with Launch::load",
                ros.cameras.len(),
                c.cameras.len()
            ),
        )
        .into());
    }
    let file_models = camera_models(&launch)?;
    let clock: Arc<dyn Clock> = Arc::new(WallClock);
    let RosRobot {
        odometry,
        mut cameras,
        commands,
        telemetry,
        domain_id,
        ground_truth,
        tf_static,
        services,
    } = ros::connect(&ros, clock.clone()).map_err(RuntimeError::Ros)?;
    // What the launch reads from the robot: intrinsics, mounts (within startup_timeout_s).
    let from_robot = read_from_robot(&launch, &mut cameras, tf_static.as_ref()).await?;
    drop(tf_static);
    let (launch, detectors) = detectors_on_robot(launch, detectors, &from_robot)?;
    let c = &launch.config;
    let plan = match plan {
        Some(p) => p,
        None => super::planner_fn(&launch, map, c.planner.kind)?,
    };
    if ros.spot_setup == SpotSetup::ClaimPowerStand
        && let Some(s) = &services
    {
        tracing::info!("{}: claim, power on and stand the robot", c.name);
        s.prepare().await?;
    }
    tracing::info!(
        "{}: ROS 2 robot on domain {domain_id}, odometry {}, {} camera(s), commands on {}",
        c.name,
        ros.odom_topic,
        cameras.len(),
        ros.cmd_vel_topic
    );
    let odom_counts = odometry.counters();
    let (cams, cam_counts) = calibrated_cameras(&launch, cameras, file_models, &from_robot);
    let io = RobotIo {
        clock: clock.clone(),
        cameras: cams,
        odometry: Box::new(odometry),
        sink: Box::new(commands),
        telemetry: Box::new(telemetry),
        gauges: dds_gauges(&odom_counts, &cam_counts),
        input_health: Some(Box::new(RosInputHealth::new(
            odom_counts.clone(),
            cam_counts.clone(),
        ))),
        ground_truth: ground_truth.map(|t| Box::new(t) as Box<dyn GroundTruthSource>),
    };
    let ending = RosEnding {
        name: c.name.clone(),
        clock,
        services: if ros.spot_release == SpotRelease::SitRelease {
            services
        } else {
            None
        },
        odometry: odom_counts,
        cameras: cam_counts,
    };
    let robot = ConnectedRobot {
        launch,
        io,
        detectors,
        plan,
        observer,
        cancel,
    };
    Ok((robot, ending))
}

/// Each camera, checked frame by frame against the model its detector uses (the robot's
/// `CameraInfo` at start when the launch reads it from the robot, else the calibration file),
/// with its counters for the input health and the run's counts.
fn calibrated_cameras(
    launch: &Launch,
    cameras: Vec<RosCamera>,
    file_models: Vec<Option<(PathBuf, CameraModel)>>,
    from_robot: &[CameraFromRobot],
) -> (Vec<Box<dyn Camera>>, Vec<CameraCounts>) {
    let mut counts = Vec::with_capacity(cameras.len());
    let mut calibrated: Vec<Box<dyn Camera>> = Vec::with_capacity(cameras.len());
    for (((cam, file), robot), section) in cameras
        .into_iter()
        .zip(file_models)
        .zip(from_robot)
        .zip(&launch.config.cameras)
    {
        let model = match &robot.model {
            Some(m) => Some((
                PathBuf::from("camera_info (the robot's, at start)"),
                m.clone(),
            )),
            None => file,
        };
        let cam = CalibratedCamera::new(cam, model);
        counts.push((section.name.clone(), cam.counters(), cam.refused()));
        calibrated.push(Box::new(cam));
    }
    (calibrated, counts)
}

/// The detectors of a ROS run: the given ones, or the launch's apriltag detectors on the rigs
/// the robot gave; and the launch, with the robot's camera mounts when it reads them from TF.
fn detectors_on_robot(
    launch: Launch,
    detectors: Option<Vec<Box<dyn FrameDetector>>>,
    from_robot: &[CameraFromRobot],
) -> Result<(Launch, Vec<Box<dyn FrameDetector>>), RuntimeError> {
    let any_tf = launch
        .config
        .cameras
        .iter()
        .any(|c| c.extrinsics == ExtrinsicsSource::Tf);
    let detectors = match detectors {
        Some(d) if !any_tf => return Ok((launch, d)),
        given => given,
    };
    let rigs = from_robot
        .iter()
        .enumerate()
        .map(|(i, r)| rig_on_robot(&launch, i, r))
        .collect::<Result<Vec<_>, _>>()?;
    let launch = if any_tf {
        with_robot_mounts(launch, &rigs)?
    } else {
        launch
    };
    let detectors = match detectors {
        Some(d) => d,
        None => rigs
            .into_iter()
            .enumerate()
            .map(|(i, rig)| {
                super::detectors::apriltag_detector_for(&launch, i, rig)
                    .map(|d| Box::new(d) as Box<dyn FrameDetector>)
            })
            .collect::<Result<Vec<_>, _>>()?,
    };
    Ok((launch, detectors))
}

/// What ends a ROS run once the pipeline has stopped the robot.
pub struct RosEnding {
    name: String,
    clock: Arc<dyn Clock>,
    /// The driver's services, when `ros.spot_release: sit_release` asks to call them.
    services: Option<DriverServices>,
    odometry: Arc<InputCounters>,
    cameras: Vec<CameraCounts>,
}

impl RosEnding {
    /// Says stop once more (and logs it), gives DDS [`FINAL_STOP_LINGER_S`] to deliver it
    /// before the node is dropped (a base that missed it would keep its last command), sits
    /// and releases the robot if asked, and reports the ROS inputs' counts.
    pub async fn finish(self, outcome: &PipelineOutcome, handed_back: HandedBack) -> RobotFinish {
        let HandedBack {
            mut sink,
            mut observer,
        } = handed_back;
        let now = self.clock.now();
        let final_stop = VelocityCommand::zero(now, now);
        match sink.send_velocity(&final_stop) {
            Ok(()) => observer.record(&Record::Command(final_stop, outcome.state)),
            Err(e) => tracing::error!("could not send the final stop: {e}"),
        }
        tokio::time::sleep(std::time::Duration::from_secs_f64(FINAL_STOP_LINGER_S)).await;
        drop(sink);
        let mut release_errors = Vec::new();
        if let Some(s) = &self.services {
            tracing::info!("{}: sit and release the robot", self.name);
            release_errors = s.release().await;
            for e in &release_errors {
                tracing::error!("robot release (ros.spot_release): {e}");
            }
        }
        let (line, any_refused) = input_counts_line(&self.odometry, &self.cameras);
        tracing::info!("{line}");
        let mut events = vec![RunEvent {
            stamp: self.clock.now(),
            kind: if any_refused {
                RunEventKind::InputRejected
            } else {
                RunEventKind::Progress
            },
            message: line,
            estimate: outcome.final_estimate.clone(),
            faults: Vec::new(),
        }];
        for e in release_errors {
            events.push(RunEvent {
                stamp: self.clock.now(),
                kind: RunEventKind::InputRejected,
                message: format!("robot release (ros.spot_release): {e}"),
                estimate: outcome.final_estimate.clone(),
                faults: Vec::new(),
            });
        }
        RobotFinish {
            truth: None,
            commands: Vec::new(),
            events,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> CameraModel {
        CameraModel::pinhole("cam", 64, 48, 50.0, 51.0, 32.0, 24.0).unwrap()
    }

    fn frame(w: u32, h: u32) -> Frame {
        Frame::mono8(Stamp::default(), 0, w, h, w, vec![0; (w * h) as usize]).unwrap()
    }

    fn info(fx: f64, fy: f64, cx: f64, cy: f64) -> CameraInfo {
        CameraInfo {
            width: 64,
            height: 48,
            k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
            ..CameraInfo::default()
        }
    }

    #[test]
    fn spot_xavier_gets_one_apriltag_detector_per_camera() {
        let file = std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/launch-configs/spot-xavier.yaml"
        ));
        let launch = Launch::load(file).unwrap_or_else(|e| panic!("{e}"));
        let d = launch_detectors(&launch).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(d.len(), 5);
        // A blank frame of Spot's size: the detector runs and finds nothing.
        let mut d = d;
        let blank = Frame::mono8(Stamp::default(), 0, 640, 480, 640, vec![128; 640 * 480]).unwrap();
        let first = d.first_mut().expect("a detector");
        assert_eq!(first.detect(&blank), Ok(Vec::new()));
    }

    #[test]
    fn input_health_levels_follow_the_period_counts() {
        let c = |received, rejected, lost| InputCounts {
            received,
            accepted: received - rejected,
            rejected,
            lost,
        };
        let t = Stamp { nanos: 7 };
        let h = input_health(t, "ros/odometry", c(10, 1, 0), c(60, 1, 0), 0);
        assert_eq!(
            (h.level, h.stamp, h.name.as_str()),
            (HealthLevel::Ok, t, "ros/odometry")
        );
        assert!(
            h.message
                .starts_with("last 1 s: 50 received, 0 refused, 0 lost"),
            "{}",
            h.message
        );
        assert!(
            h.message.ends_with("run: 60 received, 1 refused, 0 lost"),
            "{}",
            h.message
        );
        assert_eq!(
            input_health(t, "x", c(60, 1, 0), c(60, 1, 0), 0).level,
            HealthLevel::Stale
        );
        assert_eq!(
            input_health(t, "x", c(10, 1, 0), c(20, 2, 0), 0).level,
            HealthLevel::Warn
        );
        assert_eq!(
            input_health(t, "x", c(10, 0, 0), c(20, 0, 3), 0).level,
            HealthLevel::Warn
        );
        let h = input_health(t, "x", c(10, 0, 0), c(20, 0, 0), 2);
        assert_eq!(h.level, HealthLevel::Warn);
        assert!(
            h.message.contains("2 not fitting the calibration"),
            "{}",
            h.message
        );
        // Counters never go back, but a reset must not underflow.
        assert_eq!(
            input_health(t, "x", c(20, 0, 0), c(5, 0, 0), 0).level,
            HealthLevel::Stale
        );
    }

    #[test]
    fn frames_must_fit_the_calibration_file() {
        let m = model();
        assert_eq!(calibration_mismatch(&m, &frame(64, 48), None), None);
        let e = calibration_mismatch(&m, &frame(32, 48), None).unwrap();
        assert!(e.contains("32x48") && e.contains("64x48"), "{e}");
        // Within 1 %: fine; beyond, in any of the four intrinsics: refused.
        let ok = info(50.4, 51.4, 32.5, 24.4);
        assert_eq!(calibration_mismatch(&m, &frame(64, 48), Some(&ok)), None);
        for bad in [
            info(50.6, 51.0, 32.0, 24.0),
            info(50.0, 50.4, 32.0, 24.0),
            info(50.0, 51.0, 32.7, 24.0),
            info(50.0, 51.0, 32.0, 23.4),
            info(f64::NAN, 51.0, 32.0, 24.0),
        ] {
            let e = calibration_mismatch(&m, &frame(64, 48), Some(&bad));
            assert!(e.is_some_and(|e| e.contains("camera_info")), "{:?}", bad.k);
        }
    }
}
