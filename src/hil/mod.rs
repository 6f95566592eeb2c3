//! Hardware-in-the-loop: the simulated robot of a launch config as its own ROS 2 node
//! (`brule simulate`), so that the real binary (`brule run` with `robot.kind: ros`, on the
//! robot's computer or next to it) is driven by synthetic sensors over DDS.
//!
//! In: a launch config with a `sim:` section (world, presence, physics, noise, faults), a
//! `ros:` section (topics, frames, domain, interfaces) and per camera a calibration and an
//! `image_topic`; `cmd_vel` from the robot (`Twist` or `TwistStamped`, as `ros.cmd_vel_kind`
//! says). Out: per camera `sensor_msgs/Image` (mono8, rendered through the rig by the tag
//! renderer) and `sensor_msgs/CameraInfo` (the calibration's intrinsics), `nav_msgs/Odometry`
//! (the simulation's drifting odometry, `ros.odom_frame -> ros.base_frame`) and the true pose
//! as `geometry_msgs/PoseStamped` on [`GROUND_TRUTH_TOPIC`] (frame `ros.map_frame`, for the
//! analysis only). Time is the wall clock: stamps are UNIX time, the physics is paced to it.
//!
//! The simulation itself is [`crate::sensors::sim::SimRobot`], unchanged: this module only
//! turns its sources into publishers and `cmd_vel` into its base's commands. A command is
//! clamped on arrival to the launch's `execution.limits` (speed and acceleration, as the
//! robot's own driver would), acts after the actuation lag (`sim.physics.actuation_lag_s`, or
//! [`SimulateOptions::actuation_lag_s`]; the simulated base delays it, as in `brule run`'s
//! in-process simulation) and expires after `execution.command_timeout_s` like every command
//! of the stack: a silent robot side stops the simulated base.

pub mod spot_driver;
pub mod trial;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::Point2;
use tokio::sync::watch;

use crate::config::ConfigError;
use crate::execution::VelocityLimits;
use crate::geometry::{heading, pose};
use crate::map::Map;
use crate::msgs::RosMessage;
use crate::msgs::convert::{odometry_from_sample, pose_from_pose2};
use crate::msgs::geometry_msgs::TransformStamped;
use crate::msgs::geometry_msgs::{PoseStamped, Twist, TwistStamped};
use crate::msgs::nav_msgs::Odometry as OdometryMsg;
use crate::msgs::sensor_msgs::{CameraInfo, Image};
use crate::msgs::std_msgs::Header;
use crate::msgs::tf2_msgs::TfMessage;
use crate::perception::camera::CameraModel;
use crate::perception::rig::RigCamera;
use crate::ros::outputs::publisher_qos;
use crate::ros::robot::subscription_qos;
use crate::ros::services::TriggerServer;
use crate::ros::{CmdVelKind, RosConfig, RosError, RosNode, SensorReliability};
use crate::runtime::config::{MAX_TAG_INCIDENCE_RAD, sibling_camera_info_topic};
use crate::runtime::{Launch, RunOptions, RuntimeError, detectors, ros_run};
use crate::sensors::sim::{SimCameraSpec, SimParts, SimRobot, Truth, ViewCone};
use crate::sensors::{Camera, Clock, CommandSink, Frame, Odometry, VelocityCommand, WallClock};
use crate::types::Stamp;

/// The topic of the simulator's true pose (`geometry_msgs/PoseStamped`, map frame): the
/// run log's name for it, so a robot-side log and the simulator agree.
pub const GROUND_TRUTH_TOPIC: &str = crate::runlog::topics::GROUND_TRUTH;

pub use crate::sensors::sim::MAX_ACTUATION_LAG_S;

/// Why the simulator cannot start.
#[derive(Debug, thiserror::Error)]
pub enum HilError {
    /// The launch config (or a file it names) is wrong for a simulator.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// `--actuation-lag-s` outside 0 ..= [`MAX_ACTUATION_LAG_S`].
    #[error("--actuation-lag-s {value} is outside 0..={MAX_ACTUATION_LAG_S} s")]
    ActuationLag {
        /// The value given, s.
        value: f64,
    },
    /// The simulated world could not be built from the launch and its map (presence, start,
    /// goal, renderer).
    #[error(transparent)]
    World(Box<RuntimeError>),
    /// The ROS 2 node, or one of its publishers or subscriptions, could not be created.
    #[error("ROS 2: {0}")]
    Ros(#[from] RosError),
}

impl From<RuntimeError> for HilError {
    fn from(e: RuntimeError) -> Self {
        match e {
            RuntimeError::Config(e) => HilError::Config(e),
            other => HilError::World(Box::new(other)),
        }
    }
}

/// Settings of `brule simulate` that are not in the launch config.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimulateOptions {
    /// Seed of the noise and of a sampled presence (default: the config's `run.seed`).
    pub seed: Option<u64>,
    /// Delay between a command's arrival and its effect on the base, s (0 ..= 2); overrides
    /// the config's `sim.physics.actuation_lag_s` (default: the config's).
    pub actuation_lag_s: Option<f64>,
    /// Play a robot driver's interface ([`spot_driver`]) instead of the launch's own: its
    /// frames, calibration, camera mounts on `/tf_static`, image encoding, QoS, services and
    /// command hold. A launch without a `sim:` section then gets the default world (presence
    /// drawn from the map's LEPD with the seed).
    pub profile: Option<spot_driver::DriverProfile>,
}

/// What the simulator did, when it stops.
#[derive(Clone, Debug, PartialEq)]
pub struct SimulateSummary {
    /// The simulation's final true state (pose, distance, frames, odometry counts).
    pub truth: Truth,
    /// The goal of the launch (map frame, m), for the true goal error.
    pub goal: Point2<f64>,
    /// Velocity commands received on `cmd_vel`.
    pub commands_received: u64,
    /// Messages that could not be published (each also logged).
    pub publish_errors: u64,
    /// Present tag ids of the simulated world.
    pub present_ids: Vec<u32>,
    /// Commands ignored because the (simulated) driver was not claimed, powered and standing.
    pub commands_ignored: u64,
    /// The driver services called, in order, with their success (driver profiles only).
    pub service_calls: Vec<(String, bool)>,
}

impl SimulateSummary {
    /// Distance of the true final position from the goal, m.
    pub fn true_goal_error_m(&self) -> f64 {
        (Point2::from(self.truth.world_from_robot.translation.vector) - self.goal).norm()
    }
}

impl std::fmt::Display for SimulateSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = &self.truth.world_from_robot;
        write!(
            f,
            "simulate: true pose x {:.3} m, y {:.3} m, heading {:.3} rad (map); \
             true goal error {:.3} m; driven {:.2} m in {:.1} s; frames published {:?}, \
             dropped {:?}; odometry {}; commands received {}, ignored {}; services {}; \
             publish errors {}",
            p.translation.vector.x,
            p.translation.vector.y,
            heading(p),
            self.true_goal_error_m(),
            self.truth.distance_m,
            self.truth.motion_time_s,
            self.truth.frames_published,
            self.truth.frames_dropped_at_source,
            self.truth.odometry_published,
            self.commands_received,
            self.commands_ignored,
            if self.service_calls.is_empty() {
                "none".to_string()
            } else {
                self.service_calls
                    .iter()
                    .map(|(n, ok)| format!("{n}{}", if *ok { "" } else { " (refused)" }))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            self.publish_errors,
        )
    }
}

/// The `sensor_msgs/CameraInfo` of a calibration: intrinsics, distortion, identity
/// rectification, the projection of the unrectified camera.
pub fn camera_info_from_model(model: &CameraModel, stamp: Stamp, frame_id: &str) -> CameraInfo {
    CameraInfo {
        header: Header::new(stamp, frame_id),
        width: model.width,
        height: model.height,
        distortion_model: model.distortion.model_name().into(),
        d: model.distortion.coefficients(),
        k: [
            model.fx, model.skew, model.cx, 0.0, model.fy, model.cy, 0.0, 0.0, 1.0,
        ],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            model.fx, model.skew, model.cx, 0.0, 0.0, model.fy, model.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        ..CameraInfo::default()
    }
}

/// A mono8 frame as `sensor_msgs/Image` in `frame_id`.
pub fn image_from_frame(frame: &Frame, frame_id: &str) -> Image {
    Image {
        header: Header::new(frame.stamp(), frame_id),
        height: frame.height(),
        width: frame.width(),
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: frame.stride(),
        data: frame.data().to_vec(),
    }
}

/// A mono8 frame as a `bgr8` `sensor_msgs/Image` (grey: the three channels equal), as
/// spot_ros2 sends by default.
pub fn bgr8_image_from_frame(frame: &Frame, frame_id: &str) -> Image {
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let stride = frame.stride() as usize;
    let mut data = Vec::with_capacity(w * h * 3);
    for row in frame.data().chunks(stride.max(1)).take(h) {
        for &g in row.iter().take(w) {
            data.extend_from_slice(&[g, g, g]);
        }
    }
    Image {
        header: Header::new(frame.stamp(), frame_id),
        height: frame.height(),
        width: frame.width(),
        encoding: "bgr8".into(),
        is_bigendian: 0,
        step: frame.width() * 3,
        data,
    }
}

/// The (image, camera info) topics of every camera, as the robot side resolves them.
fn camera_topics(launch: &Launch) -> Result<Vec<(String, String)>, ConfigError> {
    launch
        .config
        .cameras
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let image = c.image_topic.clone().ok_or_else(|| {
                ConfigError::invalid(
                    &launch.file,
                    format!("cameras[{i}].image_topic"),
                    "the simulator publishes every camera: each needs an image topic",
                )
            })?;
            let info = c
                .camera_info_topic
                .clone()
                .unwrap_or_else(|| sibling_camera_info_topic(&image));
            Ok((image, info))
        })
        .collect()
}

/// A command as the simulated base executes it: the request clamped to the limits, from the
/// previous executed command (zero once that expired) over the time since it.
struct Actuator {
    limits: VelocityLimits,
    command_timeout_s: f64,
    previous: Option<VelocityCommand>,
}

impl Actuator {
    fn command(&mut self, requested: (f64, f64), now: Stamp) -> VelocityCommand {
        let (prev, dt) = match self.previous {
            Some(p) if !p.is_expired(now) => (
                (p.linear_mps, p.angular_radps),
                now.seconds_since(p.stamp).max(0.0),
            ),
            // From rest: the acceleration limit over one command period.
            _ => ((0.0, 0.0), self.command_timeout_s),
        };
        let (v, w) = self.limits.apply(requested, prev, dt);
        let cmd = VelocityCommand {
            stamp: now,
            expires_at: now.plus_secs(self.command_timeout_s),
            linear_mps: v,
            angular_radps: w,
        };
        self.previous = Some(cmd);
        cmd
    }
}

/// Runs the simulated robot of `launch` as a ROS 2 node until `cancel` turns true or the
/// simulation's `max_duration_s` passes. Must be called inside a multi-threaded tokio
/// runtime.
pub async fn simulate(
    launch: Launch,
    options: SimulateOptions,
    cancel: watch::Receiver<bool>,
) -> Result<SimulateSummary, HilError> {
    if let Some(value) = options.actuation_lag_s
        && !(0.0..=MAX_ACTUATION_LAG_S).contains(&value)
    {
        return Err(HilError::ActuationLag { value });
    }
    let launch = launch.with_overrides(&RunOptions {
        seed: options.seed,
        realtime: Some(true),
        ..RunOptions::default()
    })?;
    let c = &launch.config;
    let profile = options.profile;
    let mut sim = match (c.sim.clone(), profile) {
        (Some(s), _) => s,
        (None, Some(_)) => default_sim_section(&launch)?,
        (None, None) => {
            return Err(ConfigError::invalid(
                &launch.file,
                "sim",
                "the simulator needs a `sim:` section (world and physics), or a driver \
                 profile (--profile)",
            )
            .into());
        }
    };
    let mut ros: RosConfig = c.ros.clone().ok_or_else(|| {
        ConfigError::invalid(
            &launch.file,
            "ros",
            "the simulator needs a `ros:` section (topics and frames)",
        )
    })?;
    if c.detection.kind != crate::runtime::config::DetectorKind::Apriltag {
        return Err(ConfigError::invalid(
            &launch.file,
            "detection.kind",
            "the simulator publishes rendered images: it needs `apriltag` (family, tag size, \
             calibrations)",
        )
        .into());
    }
    ros.check_build(&launch.file, "ros")?;
    if profile.is_some() {
        // The driver's node, not a second `brule` in the graph.
        ros.node_name = "spot_ros2".to_string();
    }
    let topics = camera_topics(&launch)?;
    // The cameras as the simulated robot has them: the launch's calibrations and mounts, or
    // the driver profile's own (which the robot side must read from the robot).
    let profile_rigs: Option<Vec<RigCamera>> = match profile {
        None => None,
        Some(spot_driver::DriverProfile::SpotRos2) => Some(
            c.cameras
                .iter()
                .enumerate()
                .map(|(i, cam)| {
                    let bad = |e: String| {
                        ConfigError::invalid(&launch.file, format!("cameras[{i}].name"), e)
                    };
                    let spot =
                        spot_driver::spot_camera(&cam.name).map_err(|e| bad(e.to_string()))?;
                    let model =
                        spot_driver::spot_model(&cam.name).map_err(|e| bad(e.to_string()))?;
                    let mut rig = RigCamera::new(&cam.name, model, spot_driver::spot_mount(spot));
                    rig.frame_id = ros.prefixed_frame(&format!(
                        "{}{}",
                        cam.name,
                        spot_driver::CAMERA_FRAME_SUFFIX
                    ));
                    Ok(rig)
                })
                .collect::<Result<Vec<_>, ConfigError>>()?,
        ),
    };
    let models: Vec<Option<(std::path::PathBuf, CameraModel)>> = match &profile_rigs {
        Some(rigs) => rigs
            .iter()
            .map(|r| Some((std::path::PathBuf::from("spot-ros2"), r.model.clone())))
            .collect(),
        None => ros_run::camera_models(&launch)?,
    };
    let map = Map::load(&c.map)?;
    if let Some(lag) = options.actuation_lag_s {
        sim.physics.actuation_lag_s = lag;
    }
    let actuation_lag_s = sim.physics.actuation_lag_s;
    let present = crate::runtime::presence(&launch, &map, None)?;
    let start = crate::runtime::start_pose(&launch, &map)?;
    let goal = crate::runtime::goal_point(&launch, &map)?;
    let world = crate::runtime::build_world(&launch, &map, &|id| present.contains(&id));
    let specs: Vec<SimCameraSpec> = c
        .cameras
        .iter()
        .enumerate()
        .map(|(i, cam)| SimCameraSpec {
            name: cam.name.clone(),
            rate_hz: cam.rate_hz,
            cone: match profile_rigs
                .as_ref()
                .and_then(|r| r.get(i))
                .and_then(RigCamera::planar_footprint)
            {
                Some((x, y, yaw, fov)) => ViewCone {
                    robot_from_camera: pose(x, y, yaw),
                    half_fov_rad: 0.5 * fov,
                    max_range_m: c.detection.max_range_m,
                    max_incidence_rad: MAX_TAG_INCIDENCE_RAD,
                },
                None => ViewCone {
                    robot_from_camera: {
                        let m = cam.mount();
                        pose(m.x_m, m.y_m, m.yaw_rad)
                    },
                    half_fov_rad: 0.5 * cam.hfov_rad,
                    max_range_m: c.detection.max_range_m,
                    max_incidence_rad: MAX_TAG_INCIDENCE_RAD,
                },
            },
        })
        .collect();
    let renderer: Box<dyn crate::sensors::sim::FrameRenderer> = match &profile_rigs {
        Some(rigs) => profile_renderer(&launch, rigs)?,
        None => detectors::sim_perception(&launch, &world)?.0,
    };
    let SimParts {
        robot,
        cameras,
        odometry,
        base,
        truth,
        clock,
        ..
    } = SimRobot::build(
        sim.params(map.landmarks().iter().map(|l| l.id).collect()),
        world,
        specs,
        renderer,
        start,
        WallClock.now(),
        c.run.seed,
    );

    let mut node = RosNode::new(&ros)?;
    // spot_ros2's writers are reliable and transient-local; ours otherwise reliable, volatile.
    let sensor_qos = match profile {
        Some(_) => publisher_qos(ros.sensor_queue_depth.max(1))
            .durability(ros2_client::qos::Durability::TransientLocal),
        None => publisher_qos(ros.sensor_queue_depth.max(1)),
    };
    let bgr8 = profile.is_some();
    let driver: spot_driver::SharedDriverState = Arc::default();
    let mut service_tasks = Vec::new();
    let mut tf_static_publisher = None;
    if let Some(rigs) = &profile_rigs {
        tf_static_publisher = Some(publish_tf_static(&mut node, &ros, rigs)?);
        for name in crate::ros::robot::DRIVER_SERVICES {
            let server = TriggerServer::new(&mut node, name, ros.service_mapping)?;
            let state = driver.clone();
            service_tasks.push(tokio::spawn(async move {
                server
                    .serve(|| {
                        let mut s = state.lock();
                        let answer = s.motion.call(name);
                        s.calls.push((name.to_string(), answer.success));
                        tracing::info!("simulate: service {name}: {}", answer.message);
                        answer
                    })
                    .await;
            }));
        }
    }
    let publish_errors = Arc::new(AtomicU64::new(0));
    let mut tasks = Vec::new();
    for ((cam, (image_topic, info_topic)), model) in cameras.into_iter().zip(topics).zip(models) {
        let Some((_, model)) = model else {
            return Err(ConfigError::invalid(
                &launch.file,
                format!("cameras[{}].calibration", cam.index()),
                "the simulator needs a calibration for every camera",
            )
            .into());
        };
        let image_pub = node.publisher::<Image>(&image_topic, Image::type_name(), &sensor_qos)?;
        let info_pub =
            node.publisher::<CameraInfo>(&info_topic, CameraInfo::type_name(), &sensor_qos)?;
        let frame_id = match &profile_rigs {
            Some(rigs) => rigs
                .get(cam.index())
                .map_or_else(|| format!("{}_optical", cam.name()), |r| r.frame_id.clone()),
            None => format!("{}_optical", cam.name()),
        };
        let errors = publish_errors.clone();
        let mut cam = cam;
        tasks.push(tokio::spawn(async move {
            // Each frame is published with its camera info (same stamp), info first, so
            // the robot side has the intrinsics when the image arrives.
            while let Ok(Some(frame)) = cam.next_frame().await {
                let info = camera_info_from_model(&model, frame.stamp(), &frame_id);
                let img = if bgr8 {
                    bgr8_image_from_frame(&frame, &frame_id)
                } else {
                    image_from_frame(&frame, &frame_id)
                };
                for r in [
                    info_pub.publish(info).map_err(|e| e.to_string()),
                    image_pub.publish(img).map_err(|e| e.to_string()),
                ] {
                    if let Err(e) = r {
                        count_error(&errors, &image_topic, &e);
                    }
                }
            }
        }));
    }
    let odom_pub =
        node.publisher::<OdometryMsg>(&ros.odom_topic, OdometryMsg::type_name(), &sensor_qos)?;
    let truth_pub = node.publisher::<PoseStamped>(
        GROUND_TRUTH_TOPIC,
        PoseStamped::type_name(),
        &publisher_qos(10),
    )?;
    {
        let mut odometry = odometry;
        let truth = truth.clone();
        let errors = publish_errors.clone();
        let (odom_frame, base_frame) = (ros.odom_frame.clone(), ros.base_frame.clone());
        let (odom_topic, map_frame) = (ros.odom_topic.clone(), ros.map_frame.clone());
        tasks.push(tokio::spawn(async move {
            while let Ok(Some(r)) = odometry.next_reading().await {
                let (v, w) = r
                    .twist
                    .map_or((0.0, 0.0), |t| (t.linear_mps, t.angular_radps));
                let mut msg = odometry_from_sample(&r.sample, &r.covariance_body, v, w);
                msg.header.frame_id = odom_frame.clone();
                msg.child_frame_id = base_frame.clone();
                if let Err(e) = odom_pub.publish(msg) {
                    count_error(&errors, &odom_topic, &e.to_string());
                }
                // The true pose at the same instant (the truth is updated after each step,
                // before the next step's odometry is published).
                let t = truth.get();
                let gt = PoseStamped {
                    header: Header::new(r.sample.stamp, map_frame.as_str()),
                    pose: pose_from_pose2(&t.world_from_robot),
                };
                if let Err(e) = truth_pub.publish(gt) {
                    count_error(&errors, GROUND_TRUTH_TOPIC, &e.to_string());
                }
            }
        }));
    }

    // cmd_vel: received, clamped and handed to the simulated base at once; the base delays
    // each command by the actuation lag (simulated time, which here is the wall clock).
    let commands_received = Arc::new(AtomicU64::new(0));
    let cmd_qos = subscription_qos(SensorReliability::Reliable, 10);
    let commands_ignored = Arc::new(AtomicU64::new(0));
    let actuator = Arc::new(parking_lot::Mutex::new(Actuator {
        limits: c.execution.limits,
        command_timeout_s: match profile {
            Some(_) => spot_driver::SPOT_COMMAND_HOLD_S,
            None => c.execution.command_timeout_s,
        },
        previous: None,
    }));
    let apply = {
        let base = base.clone();
        let clock = clock.clone();
        let received = commands_received.clone();
        let ignored = commands_ignored.clone();
        let driver = driver.clone();
        move |requested: (f64, f64)| {
            received.fetch_add(1, Ordering::Relaxed);
            if profile.is_some() && !driver.lock().motion.obeys_commands() {
                let n = ignored.fetch_add(1, Ordering::Relaxed) + 1;
                if n.is_power_of_two() {
                    tracing::warn!(
                        "simulate: cmd_vel ignored ({n} so far): the robot is not claimed, \
                         powered on and standing (call claim, power_on, stand)"
                    );
                }
                return;
            }
            let cmd = actuator.lock().command(requested, clock.now());
            // The simulated base's sink cannot fail.
            let _ = base.clone().send_velocity(&cmd);
        }
    };
    let receive = match ros.cmd_vel_kind {
        CmdVelKind::Twist => {
            let sub =
                node.subscription::<Twist>(&ros.cmd_vel_topic, Twist::type_name(), &cmd_qos)?;
            tokio::spawn(async move {
                while let Ok((t, _)) = sub.async_take().await {
                    apply((t.linear.x, t.angular.z));
                }
            })
        }
        CmdVelKind::TwistStamped => {
            let sub = node.subscription::<TwistStamped>(
                &ros.cmd_vel_topic,
                TwistStamped::type_name(),
                &cmd_qos,
            )?;
            tokio::spawn(async move {
                while let Ok((t, _)) = sub.async_take().await {
                    apply((t.twist.linear.x, t.twist.angular.z));
                }
            })
        }
    };
    tracing::info!(
        "{}: simulated robot on ROS 2 domain {}, odometry {}, {} camera(s), commands on {} \
         ({:?}, actuation lag {actuation_lag_s} s), true pose on {GROUND_TRUTH_TOPIC}; present \
         tags {:?}",
        c.name,
        node.domain_id(),
        ros.odom_topic,
        tasks.len() - 1,
        ros.cmd_vel_topic,
        ros.cmd_vel_kind,
        present
    );

    let (stop_tx, stop_rx) = watch::channel(false);
    let forward = tokio::spawn(async move {
        let mut cancel = cancel;
        while !*cancel.borrow() {
            if cancel.changed().await.is_err() {
                return;
            }
        }
        let _ = stop_tx.send(true);
    });
    let final_truth = robot.run(true, stop_rx).await;
    forward.abort();
    receive.abort();
    for t in service_tasks {
        t.abort();
    }
    drop(tf_static_publisher);
    for t in tasks {
        // The sources close when the simulation ends; the publishers finish their last message.
        let _ = t.await;
    }
    drop(node);
    Ok(SimulateSummary {
        truth: final_truth,
        goal,
        commands_received: commands_received.load(Ordering::Relaxed),
        publish_errors: publish_errors.load(Ordering::Relaxed),
        present_ids: present,
        commands_ignored: commands_ignored.load(Ordering::Relaxed),
        service_calls: std::mem::take(&mut driver.lock().calls),
    })
}

/// The world of a launch without a `sim:` section (a robot's launch played by a driver
/// profile): presence drawn from the map's LEPD with `run.seed`, the physics and noise of the
/// launch's robot model.
pub fn default_sim_section(
    launch: &Launch,
) -> Result<crate::runtime::config::SimSection, ConfigError> {
    let mut sim: crate::runtime::config::SimSection = crate::config::parse_yaml(
        &format!(
            "presence: {{kind: sample, seed: {}}}\n",
            launch.config.run.seed
        ),
        &launch.file,
    )?;
    let model = launch.robot_model().model;
    sim.physics.odometry = Some(model.sim_odometry());
    sim.physics.oracle = Some(model.sim_oracle());
    sim.validate(&launch.file, launch.config.cameras.len())?;
    Ok(sim)
}

/// The tag renderer of a driver profile's cameras.
fn profile_renderer(
    launch: &Launch,
    rigs: &[RigCamera],
) -> Result<Box<dyn crate::sensors::sim::FrameRenderer>, ConfigError> {
    let kind = detectors::detector_config(launch)?.family;
    let family = Arc::new(
        crate::perception::FamilyLayout::load(kind)
            .map_err(|e| ConfigError::invalid(&launch.file, "detection.family", format!("{e}")))?,
    );
    Ok(Box::new(detectors::TagSceneRenderer::new(
        rigs.iter()
            .map(|r| {
                detectors::CameraRenderer::new(
                    r.clone(),
                    family.clone(),
                    // One ray per pixel: five 640x480 cameras at 5 Hz are the simulator's
                    // main load, and a robot's rectified JPEG frames are not anti-aliased.
                    crate::perception::RenderOptions {
                        supersampling: 1,
                        ..detectors::sim_render_options()
                    },
                )
            })
            .collect(),
    )))
}

/// Publishes every profile camera's mount on `ros.tf_static_topic` once, latched (reliable,
/// transient-local, as tf2's static broadcaster): `ros.base_frame -> <camera frame>`.
/// The publisher is returned: keep it for the run, so that late joiners still get the
/// transforms.
fn publish_tf_static(
    node: &mut RosNode,
    ros: &RosConfig,
    rigs: &[RigCamera],
) -> Result<ros2_client::Publisher<TfMessage>, HilError> {
    let publisher = node.publisher::<TfMessage>(
        &ros.tf_static_topic,
        TfMessage::type_name(),
        &crate::ros::outputs::latched_qos(),
    )?;
    let now = WallClock.now();
    let msg = TfMessage {
        transforms: rigs
            .iter()
            .map(|r| TransformStamped {
                header: Header::new(now, ros.base_frame.as_str()),
                child_frame_id: r.frame_id.clone(),
                transform: crate::ros::tf::transform_from_isometry(&r.base_from_optical),
            })
            .collect(),
    };
    publisher.publish(msg).map_err(|e| {
        HilError::Ros(RosError::Publish {
            topic: ros.tf_static_topic.clone(),
            message: format!("{e:?}"),
        })
    })?;
    Ok(publisher)
}

/// Counts a publishing error and logs the first one of each kind and then every power of two.
fn count_error(errors: &AtomicU64, topic: &str, message: &str) {
    let n = errors.fetch_add(1, Ordering::Relaxed) + 1;
    if n.is_power_of_two() {
        tracing::warn!("simulate: cannot publish on {topic} ({n} errors so far): {message}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::camera::{Distortion, Pinhole};

    fn model() -> CameraModel {
        CameraModel::new(
            "c",
            64,
            48,
            Pinhole {
                fx: 50.0,
                fy: 51.0,
                cx: 32.0,
                cy: 24.0,
            },
            Distortion::PlumbBob([0.1, -0.01, 0.0, 0.0, 0.0]),
        )
        .unwrap()
    }

    /// The camera info we publish is what the robot side checks against its calibration.
    #[test]
    fn camera_info_carries_the_calibration_and_passes_the_robot_side_check() {
        let m = model();
        let info = camera_info_from_model(&m, Stamp::from_secs_f64(1.0), "c_optical");
        assert_eq!((info.width, info.height), (64, 48));
        assert_eq!(info.k[0], 50.0);
        assert_eq!(info.k[4], 51.0);
        assert_eq!(info.distortion_model, "plumb_bob");
        assert_eq!(info.d.len(), 5);
        crate::ros::image::check_camera_info(&info).unwrap();
        let frame = Frame::mono8(Stamp::default(), 0, 64, 48, 64, vec![7; 64 * 48]).unwrap();
        assert_eq!(ros_run::calibration_mismatch(&m, &frame, Some(&info)), None);
        let img = image_from_frame(&frame, "c_optical");
        crate::ros::image::check_size_matches(&img, &info).unwrap();
        let back = crate::ros::image::frame_from_image(&img, 0, 1 << 20).unwrap();
        assert_eq!(back.data(), frame.data());
    }

    #[test]
    fn commands_are_clamped_to_the_limits_and_expire() {
        let mut a = Actuator {
            limits: VelocityLimits::default(),
            command_timeout_s: 0.5,
            previous: None,
        };
        let t0 = Stamp::from_secs_f64(10.0);
        // From rest: at most 0.5 m/s^2 x 0.5 s.
        let c = a.command((3.0, 0.0), t0);
        assert!((c.linear_mps - 0.25).abs() < 1e-12, "{c:?}");
        assert!(c.is_expired(t0.plus_secs(0.51)));
        // 0.1 s later: 0.05 m/s more.
        let c = a.command((3.0, 0.0), t0.plus_secs(0.1));
        assert!((c.linear_mps - 0.30).abs() < 1e-9, "{c:?}");
        // Eventually the speed limit binds, never reverse, NaN stops.
        let mut t = t0.plus_secs(0.1);
        for _ in 0..100 {
            t = t.plus_secs(0.1);
            a.command((3.0, -9.0), t);
        }
        let c = a.command((3.0, -9.0), t.plus_secs(0.1));
        assert_eq!((c.linear_mps, c.angular_radps), (0.5, -1.0));
        let c = a.command((-1.0, 0.0), t.plus_secs(10.0));
        assert_eq!(c.linear_mps, 0.0);
        let c = a.command((f64::NAN, 0.0), t.plus_secs(10.1));
        assert_eq!((c.linear_mps, c.angular_radps), (0.0, 0.0));
    }
}
