//! `brule run` with `robot.kind: ros`, end to end over ROS 2 on loopback inside a private
//! network namespace. A launch file and a tiny map are loaded as `brule run` loads them; the
//! robot is a kinematic base simulated by a test node (its own DDS participant) that
//! integrates the `geometry_msgs/Twist` it receives and publishes `nav_msgs/Odometry` and
//! `sensor_msgs/Image` + `CameraInfo`. Two runs: `run_robot` with injected parts (a fixed plan,
//! a detector that records the frames it is given) and `run_launch` exactly as `brule run`
//! calls it (the planner, libapriltag detectors, dead reckoning). Each checks that the goal is
//! reached, that the Twists drove the simulated base there within the configured limits and
//! ended with a stop, that the `nav_msgs/Path` received is the plan, and that frames flowed.
//!
//! Outside a private network namespace the test prints why and returns. Run it for real with
//! `unshare -n bash -c 'ip link set lo up; cargo test --test ros_run'` (as `.ci/test` does).

// Test harness: a failed unwrap/expect here is a failed test, not a panic on input
// (clippy.toml lets `#[test]` fns unwrap; this covers the helpers too).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path as FsPath;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use brule::geometry::heading;
use brule::map::Map;
use brule::msgs::RosMessage;
use brule::msgs::convert::{covariance36_from_planar, pose2_from_pose, quaternion_from_yaw};
use brule::msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus};
use brule::msgs::geometry_msgs::Twist;
use brule::msgs::nav_msgs::{Odometry as OdometryMsg, Path};
use brule::msgs::sensor_msgs::{CameraInfo, Image};
use brule::msgs::std_msgs::Header;
use brule::ros::outputs::{latched_qos, publisher_qos};
use brule::ros::robot::subscription_qos;
use brule::ros::{RosConfig, RosNode, SensorReliability};
use brule::runtime::{
    DeadReckoning, DetectError, FrameDetector, Launch, NoObserver, PlanError, RobotRun,
    RobotSource, RunOptions, RunSummary, RuntimeError, fixed_plan, goal_point, run_launch,
    run_robot, start_covariance, start_pose,
};
use brule::sensors::{Clock, Frame, WallClock};
use brule::types::{RangeBearing, Stamp};
use nalgebra::{Matrix3, Point2, Vector3};
use tokio::sync::watch;

const DOMAIN: u16 = 217;
const W: u32 = 64;
const H: u32 = 48;

const MAP: &str = r#"
name: ros-run-test
description: "two nodes in a row, the goal beyond them"
landmarks:
  - {id: 1, x_m: 0.5, y_m: 1.0}
  - {id: 2, x_m: 1.0, y_m: -1.0}
roadmap:
  nodes:
    - {x_m: 0.5, y_m: 0.0}
    - {x_m: 1.0, y_m: 0.0}
  edges:
    - [0, 1]
lepd:
  groups: []
scenario:
  start: {x_m: 0.0, y_m: 0.0}
  start_heading_rad: 0.0
  goal: {x_m: 1.2, y_m: 0.0}
  max_sensor_range_m: 2.0
  connection_radius_m: 1.0
"#;

const CALIBRATION: &str = r#"
image_width: 64
image_height: 48
camera_name: test_cam
camera_matrix: {rows: 3, cols: 3, data: [50.0, 0.0, 32.0, 0.0, 50.0, 24.0, 0.0, 0.0, 1.0]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
rectification_matrix: {rows: 3, cols: 3, data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}
projection_matrix: {rows: 3, cols: 4, data: [50.0, 0.0, 32.0, 0.0, 0.0, 50.0, 24.0, 0.0, 0.0, 0.0, 1.0, 0.0]}
"#;

const LAUNCH: &str = r#"
name: ros-run-test
map: map.yaml
robot: {kind: ros}
cameras:
  - {name: cam, calibration: cam.yaml, rate_hz: 10, mount: {x_m: 0.2, y_m: 0.0, yaw_rad: 0.0},
     image_topic: /sim/cam/image}
detection: {kind: apriltag, max_frame_age_s: 1.0}
execution:
  node_tolerance_m: 0.15
  turn_then_drive: {drive_speed_mps: 0.6}
  goal: {goal_tolerance_m: 0.1, goal_exit_tolerance_m: 0.2, settle_time_s: 0.2}
  limits: {max_linear_mps: 0.6, max_linear_accel_mps2: 2.0}
  watchdog: {max_odometry_age_s: 0.5, max_camera_age_s: 1.5, abort_after_s: 8.0}
ros:
  domain_id: 217
  odom_topic: /sim/odom
  cmd_vel_topic: /sim/cmd_vel
"#;

fn in_private_netns(test: &str) -> bool {
    brule::ros::peers::in_private_netns(test)
}

/// Counts frames and checks their size; finds nothing (the test is about the plumbing).
struct CountingDetector {
    frames: Arc<Mutex<Vec<(u32, u32, Stamp)>>>,
}

impl FrameDetector for CountingDetector {
    fn detect(&mut self, frame: &Frame) -> Result<Vec<RangeBearing>, DetectError> {
        let mut f = self.frames.lock().map_err(|e| DetectError::Detector {
            camera: "test".into(),
            reason: e.to_string(),
        })?;
        f.push((frame.width(), frame.height(), frame.stamp()));
        Ok(Vec::new())
    }
}

/// The state of the simulated base: odom-frame pose, every Twist received (with its time).
#[derive(Clone, Debug, Default)]
struct Base {
    x: f64,
    y: f64,
    yaw: f64,
    twists: Vec<(Stamp, f64, f64)>,
}

fn odometry(base: &Base, stamp: Stamp, v: f64, w: f64) -> OdometryMsg {
    let mut m = OdometryMsg {
        header: Header::new(stamp, "odom"),
        child_frame_id: "base_link".into(),
        ..OdometryMsg::default()
    };
    m.pose.pose.position.x = base.x;
    m.pose.pose.position.y = base.y;
    m.pose.pose.orientation = quaternion_from_yaw(base.yaw);
    m.pose.covariance =
        covariance36_from_planar(&Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 1e-4)));
    m.twist.twist.linear.x = v;
    m.twist.twist.angular.z = w;
    m
}

fn image(stamp: Stamp, k: u32) -> (Image, CameraInfo) {
    let info = CameraInfo {
        header: Header::new(stamp, "cam_optical"),
        width: W,
        height: H,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [50.0, 0.0, 32.0, 0.0, 50.0, 24.0, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            50.0, 0.0, 32.0, 0.0, 0.0, 50.0, 24.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        ..CameraInfo::default()
    };
    let img = Image {
        header: Header::new(stamp, "cam_optical"),
        height: H,
        width: W,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: W,
        data: (0..W * H).map(|i| ((i + k) % 251) as u8).collect(),
    };
    (img, info)
}

/// The test node: a unicycle that follows the latest Twist, publishing odometry at 50 Hz and
/// an image + camera info at 10 Hz, until `done`.
async fn simulate_base(
    mut node: RosNode,
    base: Arc<Mutex<Base>>,
    mut done: watch::Receiver<bool>,
) -> RosNode {
    let pq = publisher_qos(10);
    let odom_pub = node
        .publisher::<OdometryMsg>("/sim/odom", OdometryMsg::type_name(), &pq)
        .expect("odometry publisher");
    let image_pub = node
        .publisher::<Image>("/sim/cam/image", Image::type_name(), &pq)
        .expect("image publisher");
    let info_pub = node
        .publisher::<CameraInfo>("/sim/cam/camera_info", CameraInfo::type_name(), &pq)
        .expect("camera info publisher");
    let twist_sub = node
        .subscription::<Twist>(
            "/sim/cmd_vel",
            Twist::type_name(),
            &subscription_qos(SensorReliability::Reliable, 1000),
        )
        .expect("cmd_vel subscription");
    let clock = WallClock;
    let dt = 0.02;
    let (mut v, mut w) = (0.0, 0.0);
    let mut k = 0u32;
    let mut tick = tokio::time::interval(Duration::from_millis(20));
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = done.changed() => break,
        }
        let now = clock.now();
        let msg = {
            let mut b = base.lock().expect("base");
            while let Ok(Some((t, _))) = twist_sub.take() {
                v = t.linear.x;
                w = t.angular.z;
                b.twists.push((now, v, w));
            }
            b.x += v * dt * b.yaw.cos();
            b.y += v * dt * b.yaw.sin();
            b.yaw += w * dt;
            odometry(&b, now, v, w)
        };
        let _ = odom_pub.publish(msg);
        if k.is_multiple_of(5) {
            let (img, info) = image(now, k);
            let _ = info_pub.publish(info);
            let _ = image_pub.publish(img);
        }
        k += 1;
    }
    node
}

fn write_files(dir: &FsPath, domain: u16) {
    let launch = LAUNCH.replace("domain_id: 217", &format!("domain_id: {domain}"));
    for (name, text) in [
        ("map.yaml", MAP),
        ("cam.yaml", CALIBRATION),
        ("launch.yaml", launch.as_str()),
    ] {
        std::fs::write(dir.join(name), text).expect("write test file");
    }
}

/// Runs `run` (a `brule run` of a launch whose `ros:` section is `ros`) against the simulated
/// base; returns the summary, every Path the test node received and the base's end state.
fn drive<F>(ros: &RosConfig, run: F) -> (RunSummary, Vec<Path>, Vec<DiagnosticArray>, Base)
where
    F: std::future::Future<Output = Result<RunSummary, RuntimeError>> + Send + 'static,
{
    drive_base(ros, Arc::default(), run)
}

/// [`drive`] with the simulated base given (a test can watch what it received meanwhile).
fn drive_base<F>(
    ros: &RosConfig,
    base: Arc<Mutex<Base>>,
    run: F,
) -> (RunSummary, Vec<Path>, Vec<DiagnosticArray>, Base)
where
    F: std::future::Future<Output = Result<RunSummary, RuntimeError>> + Send + 'static,
{
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("tokio runtime");
    let (summary, paths, diags) = rt.block_on(async {
        let mut tester = RosNode::new(&RosConfig {
            node_name: "base_sim".into(),
            ..ros.clone()
        })
        .expect("test node");
        let path_sub = tester
            .subscription::<Path>("/brule/plan", Path::type_name(), &latched_qos())
            .expect("path subscription");
        // Collected while the run lasts (samples of a writer that is gone are not kept).
        let paths: Arc<Mutex<Vec<Path>>> = Arc::default();
        let path_task = tokio::spawn({
            let paths = paths.clone();
            async move {
                while let Ok((p, _)) = path_sub.async_take().await {
                    paths.lock().expect("paths").push(p);
                }
            }
        });
        let diag_sub = tester
            .subscription::<DiagnosticArray>(
                "/diagnostics",
                DiagnosticArray::type_name(),
                &subscription_qos(SensorReliability::Reliable, 100),
            )
            .expect("diagnostics subscription");
        let diags: Arc<Mutex<Vec<DiagnosticArray>>> = Arc::default();
        let diag_task = tokio::spawn({
            let diags = diags.clone();
            async move {
                while let Ok((d, _)) = diag_sub.async_take().await {
                    diags.lock().expect("diagnostics").push(d);
                }
            }
        });
        let (done_tx, done_rx) = watch::channel(false);
        let sim = tokio::spawn(simulate_base(tester, base.clone(), done_rx));
        let summary = tokio::time::timeout(Duration::from_secs(30), run)
            .await
            .expect("the run ends within 30 s")
            .unwrap_or_else(|e| panic!("{e}"));
        // Let the final stop arrive before the base stops listening: wait until the last
        // command it took is a stop (bounded; if none comes, `check_run` says so), however
        // slow DDS is here, then 300 ms more for anything sent after it.
        let stopped = async {
            while !base
                .lock()
                .expect("base")
                .twists
                .last()
                .is_some_and(|t| (t.1, t.2) == (0.0, 0.0))
            {
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
        };
        let _ = tokio::time::timeout(Duration::from_secs(30), stopped).await;
        tokio::time::sleep(Duration::from_millis(300)).await;
        let _ = done_tx.send(true);
        let _node = sim.await.expect("base task");
        path_task.abort();
        diag_task.abort();
        let paths = paths.lock().expect("paths").clone();
        let diags = diags.lock().expect("diagnostics").clone();
        (summary, paths, diags)
    });
    println!("{summary}");
    for e in &summary.events {
        println!("  {:?}: {}", e.kind, e.message);
    }
    let base = std::mem::take(&mut *base.lock().expect("base"));
    (summary, paths, diags, base)
}

/// What every run must show: the goal reached by the simulated base, driven only by the
/// Twists it received (within the limits, ending with a stop), the plan received as a
/// `nav_msgs/Path` in the map frame, frames received, the ROS input counts reported.
fn check_run(
    summary: &RunSummary,
    paths: &[Path],
    diags: &[DiagnosticArray],
    b: &Base,
    goal: Point2<f64>,
    plan_waypoints: &[brule::geometry::Pose2],
) {
    assert!(summary.reached, "{summary}");
    let true_err = ((b.x - goal.x).powi(2) + (b.y - goal.y).powi(2)).sqrt();
    assert!(true_err < 0.15, "base at ({}, {}), goal {goal}", b.x, b.y);
    assert!(b.twists.len() > 20, "{} twists", b.twists.len());
    let max_v = b.twists.iter().map(|t| t.1).fold(f64::MIN, f64::max);
    let min_v = b.twists.iter().map(|t| t.1).fold(f64::MAX, f64::min);
    assert!(max_v > 0.3 && max_v <= 0.6 + 1e-9, "max linear {max_v}");
    assert!(
        min_v >= 0.0,
        "reversed at {min_v} m/s (max_reverse_mps is 0)"
    );
    let last = b.twists.last().expect("a twist");
    assert_eq!((last.1, last.2), (0.0, 0.0), "the last command is a stop");

    let path = paths.last().expect("a Path was received");
    assert_eq!(path.header.frame_id, "map");
    assert_eq!(path.poses.len(), plan_waypoints.len());
    for (got, want) in path.poses.iter().zip(plan_waypoints) {
        let got = pose2_from_pose(&got.pose).expect("a valid pose");
        assert!(
            (got.translation.vector - want.translation.vector).norm() < 1e-9
                && (heading(&got) - heading(want)).abs() < 1e-9,
            "{got} vs {want}"
        );
    }
    let received: u64 = summary.counts.frames_received.iter().sum();
    assert!(received >= 5, "{received} frames");
    assert_eq!(summary.counts.detector_errors, 0, "{summary}");

    // Input health on /diagnostics once a second: odometry and the camera, receiving.
    let statuses: Vec<&DiagnosticStatus> = diags.iter().flat_map(|d| &d.status).collect();
    for name in ["brule/ros/odometry", "brule/ros/camera/cam"] {
        assert!(
            statuses
                .iter()
                .any(|s| s.name == name && s.level != DiagnosticStatus::STALE),
            "no live {name} in {statuses:?}"
        );
    }
    assert_eq!(summary.counts.sink_errors, 0, "{summary}");
    assert!(
        summary
            .events
            .iter()
            .any(|e| e.message.starts_with("ROS inputs: odometry")),
        "the ROS input counts are reported"
    );
}

#[test]
fn run_ros_with_injected_parts_reaches_the_goal_over_loopback() {
    if !in_private_netns("run_ros_with_injected_parts_reaches_the_goal_over_loopback") {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    write_files(dir.path(), DOMAIN);
    let launch = Launch::load(&dir.path().join("launch.yaml")).unwrap_or_else(|e| panic!("{e}"));
    let ros = launch.config.ros.clone().expect("ros section");
    assert_eq!(ros.domain_id, Some(DOMAIN));
    let map = Map::load(&launch.config.map).unwrap_or_else(|e| panic!("{e}"));
    let start = start_pose(&launch, &map).expect("start");
    let goal = goal_point(&launch, &map).expect("goal");
    let plan = fixed_plan(&map, &[0, 1], Point2::new(0.0, 0.0), goal).expect("plan");
    let frames: Arc<Mutex<Vec<(u32, u32, Stamp)>>> = Arc::default();
    let run = RobotRun {
        estimator: Box::new(DeadReckoning::new(start, start_covariance(&launch))),
        robot: RobotSource::Ros {
            detectors: Some(vec![Box::new(CountingDetector {
                frames: frames.clone(),
            })]),
            plan: Some({
                let plan = plan.clone();
                Box::new(move |_| Ok(plan.clone()))
            }),
        },
        options: RunOptions::default(),
        observer: Box::new(NoObserver),
        launch,
        map,
    };
    let (_cancel_tx, cancel_rx) = watch::channel(false);
    let (summary, paths, diags, base) = drive(&ros, run_robot(run, cancel_rx));
    check_run(
        &summary,
        &paths,
        &diags,
        &base,
        goal,
        &plan.map_from_waypoints,
    );
    assert_eq!(summary.nodes_reached, vec![0, 1, 3], "{summary}");
    // Every accepted frame went through the detector, at the camera's size.
    let f = frames.lock().expect("frames");
    let received: u64 = summary.counts.frames_received.iter().sum();
    assert!(!f.is_empty() && f.iter().all(|&(w, h, _)| (w, h) == (W, H)));
    assert!(f.len() as u64 <= received);
}

#[test]
fn brule_run_launch_on_a_ros_robot_plans_and_reaches_the_goal_over_loopback() {
    if !in_private_netns("brule_run_launch_on_a_ros_robot_plans_and_reaches_the_goal_over_loopback")
    {
        return;
    }
    // What `brule run launch.yaml` does: the planner, the apriltag detectors, dead reckoning.
    let dir = tempfile::tempdir().expect("tempdir");
    write_files(dir.path(), DOMAIN + 1);
    let launch = Launch::load(&dir.path().join("launch.yaml")).unwrap_or_else(|e| panic!("{e}"));
    let ros = launch.config.ros.clone().expect("ros section");
    let map = Map::load(&launch.config.map).unwrap_or_else(|e| panic!("{e}"));
    let goal = goal_point(&launch, &map).expect("goal");
    let (_cancel_tx, cancel_rx) = watch::channel(false);
    let log = dir.path().join("ros-run.mcap");
    let options = RunOptions {
        log: Some(log.clone()),
        ..RunOptions::default()
    };
    let (summary, paths, diags, base) = drive(&ros, run_launch(launch, options, cancel_rx, false));
    check_ros_log(&log, &summary);
    // The Path is the plan the planner made: start, its roadmap nodes, goal.
    let n = map.roadmap().len();
    let ids = &summary.plan_nodes;
    assert!(ids.len() >= 2 && ids.first() == Some(&n) && ids.last() == Some(&(n + 1)));
    let inner: Vec<usize> = ids.iter().copied().filter(|&i| i < n).collect();
    assert_eq!(inner.len() + 2, ids.len(), "{ids:?}");
    let want = fixed_plan(&map, &inner, Point2::new(0.0, 0.0), goal).expect("plan");
    check_run(
        &summary,
        &paths,
        &diags,
        &base,
        goal,
        &want.map_from_waypoints,
    );
}

/// The log of a ROS run: a rosbag2 bag; presence unknown (not "every tag absent"); the
/// metadata stamped on the wall clock, not at 0; every command the pipeline sent and then the
/// final stop `run_robot` sends after the pipeline ends.
fn check_ros_log(log: &FsPath, summary: &RunSummary) {
    let bag = log.with_extension("");
    assert!(bag.join("metadata.yaml").is_file(), "{}", bag.display());
    let data = brule::runlog::read_run_log(log).unwrap_or_else(|e| panic!("{e}"));
    assert!(!data.metadata.presence_known);
    assert!(data.metadata.absent_tag_ids.is_empty() && data.metadata.present_tag_ids.is_empty());
    let raw = brule::runlog::read_raw(log).unwrap_or_else(|e| panic!("{e}"));
    let meta = raw
        .messages
        .iter()
        .find(|m| m.topic == brule::runlog::topics::RUN_METADATA)
        .expect("run metadata message");
    let first = raw.messages.iter().map(|m| m.log_time).min().unwrap_or(0);
    assert_eq!(meta.log_time, first);
    assert!(
        meta.log_time > 1_600_000_000_000_000_000,
        "wall-clock stamp"
    );
    // The pipeline's commands, its stop when it ends, and the stop `run_robot` sends once more
    // after the pipeline (so a base that missed the first one still stops).
    assert_eq!(
        data.commands.len() as u64,
        summary.counts.commands_sent + 2,
        "every command, the pipeline's stop and the final stop"
    );
    let last = data.commands.last().expect("commands");
    assert_eq!((last.linear_mps, last.angular_radps), (0.0, 0.0));
    assert!(data.commands.windows(2).all(|w| w[0].stamp <= w[1].stamp));
}

#[test]
fn ctrl_c_stops_the_ros_robot_where_it_is() {
    if !in_private_netns("ctrl_c_stops_the_ros_robot_where_it_is") {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    write_files(dir.path(), DOMAIN + 3);
    let launch = Launch::load(&dir.path().join("launch.yaml")).unwrap_or_else(|e| panic!("{e}"));
    let ros = launch.config.ros.clone().expect("ros section");
    let map = Map::load(&launch.config.map).unwrap_or_else(|e| panic!("{e}"));
    let start = start_pose(&launch, &map).expect("start");
    let goal = goal_point(&launch, &map).expect("goal");
    let plan = fixed_plan(&map, &[0, 1], Point2::new(0.0, 0.0), goal).expect("plan");
    let run = RobotRun {
        estimator: Box::new(DeadReckoning::new(start, start_covariance(&launch))),
        robot: RobotSource::Ros {
            detectors: Some(vec![Box::new(CountingDetector {
                frames: Arc::default(),
            })]),
            plan: Some(Box::new(move |_| Ok(plan.clone()))),
        },
        options: RunOptions::default(),
        observer: Box::new(NoObserver),
        launch,
        map,
    };
    // The operator's Ctrl-C once the robot is walking (as `brule run` wires it): once the base
    // has received more than 5 moving commands, however long the start took (discovery and
    // planning take seconds under qemu).
    let (cancel_tx, cancel_rx) = watch::channel(false);
    let base: Arc<Mutex<Base>> = Arc::default();
    let watched = base.clone();
    let run = async move {
        let stop = tokio::spawn(async move {
            let moving = || {
                let b = watched.lock().expect("base");
                b.twists.iter().filter(|t| t.1 > 0.1).count()
            };
            while moving() <= 5 {
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            let _ = cancel_tx.send(true);
        });
        let r = run_robot(run, cancel_rx).await;
        stop.abort();
        r
    };
    let (summary, _, _, b) = drive_base(&ros, base, run);
    assert!(!summary.reached, "{summary}");
    assert_eq!(summary.failure.as_deref(), Some("cancelled"), "{summary}");
    let moving = b.twists.iter().filter(|t| t.1 > 0.1).count();
    assert!(moving > 5, "the robot never walked: {moving} moving twists");
    let last = b.twists.last().expect("a twist");
    assert_eq!((last.1, last.2), (0.0, 0.0), "the last command is a stop");
    assert!(
        b.x < goal.x - 0.2,
        "stopped at x = {} m, short of the goal",
        b.x
    );
}

#[test]
fn brule_run_refuses_faster_than_real_time_on_a_ros_robot() {
    // No DDS participant is opened: the run is refused before connecting.
    let dir = tempfile::tempdir().expect("tempdir");
    write_files(dir.path(), DOMAIN);
    let launch = Launch::load(&dir.path().join("launch.yaml")).unwrap_or_else(|e| panic!("{e}"));
    let map = Map::load(&launch.config.map).unwrap_or_else(|e| panic!("{e}"));
    let start = start_pose(&launch, &map).expect("start");
    let run = RobotRun {
        estimator: Box::new(DeadReckoning::new(start, start_covariance(&launch))),
        robot: RobotSource::Ros {
            detectors: Some(Vec::new()),
            plan: Some(Box::new(|_| Err(PlanError::Unavailable))),
        },
        options: RunOptions {
            realtime: Some(false),
            ..RunOptions::default()
        },
        observer: Box::new(NoObserver),
        launch,
        map,
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("tokio runtime");
    let (_tx, rx) = watch::channel(false);
    let e = rt
        .block_on(run_robot(run, rx))
        .expect_err("refused")
        .to_string();
    assert!(e.contains("real time"), "{e}");
}

#[test]
fn frames_not_fitting_the_calibration_file_are_refused_and_counted() {
    if !in_private_netns("frames_not_fitting_the_calibration_file_are_refused_and_counted") {
        return;
    }
    use brule::runtime::ros_run::{CalibratedCamera, camera_models};
    use brule::sensors::Camera;
    let dir = tempfile::tempdir().expect("tempdir");
    write_files(dir.path(), DOMAIN + 2);
    let launch = Launch::load(&dir.path().join("launch.yaml")).unwrap_or_else(|e| panic!("{e}"));
    let ros = launch.config.ros.clone().expect("ros section");
    let model = camera_models(&launch)
        .unwrap_or_else(|e| panic!("{e}"))
        .into_iter()
        .next()
        .flatten();
    assert!(model.is_some());
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("tokio runtime");
    rt.block_on(async {
        let clock: Arc<dyn Clock> = Arc::new(WallClock);
        let robot = brule::ros::connect(&ros, clock.clone()).expect("robot node");
        let cam = robot.cameras.into_iter().next().expect("one camera");
        let mut cam = CalibratedCamera::new(cam, model);
        let refused = cam.refused();
        let mut tester = RosNode::new(&RosConfig {
            node_name: "camera_sim".into(),
            ..ros.clone()
        })
        .expect("test node");
        let pq = publisher_qos(10);
        let image_pub = tester
            .publisher::<Image>("/sim/cam/image", Image::type_name(), &pq)
            .expect("image publisher");
        let info_pub = tester
            .publisher::<CameraInfo>("/sim/cam/camera_info", CameraInfo::type_name(), &pq)
            .expect("camera info publisher");
        // First a driver whose camera_info says fx = 60 (the file: 50), then the right one.
        let (good_tx, good_rx) = watch::channel(false);
        let publisher = tokio::spawn(async move {
            let mut k = 0u32;
            loop {
                let (img, mut info) = image(clock.now(), k);
                if !*good_rx.borrow() {
                    info.k[0] = 60.0;
                    info.p[0] = 60.0;
                }
                let _ = info_pub.publish(info);
                let _ = image_pub.publish(img);
                k += 1;
                tokio::time::sleep(Duration::from_millis(30)).await;
            }
        });
        let checks = async {
            while refused.load(std::sync::atomic::Ordering::Relaxed) < 3 {
                assert!(
                    cam.next_frame().await.expect("camera").is_none(),
                    "a frame passed with the wrong intrinsics"
                );
            }
            let _ = good_tx.send(true);
            loop {
                if let Some(f) = cam.next_frame().await.expect("camera") {
                    break f;
                }
            }
        };
        let frame = tokio::time::timeout(Duration::from_secs(20), checks)
            .await
            .expect("frames within 20 s");
        publisher.abort();
        assert_eq!((frame.width(), frame.height()), (W, H));
        let c = cam.counters().snapshot();
        let r = refused.load(std::sync::atomic::Ordering::Relaxed);
        assert!(r >= 3 && c.accepted > r, "{c:?}, {r} refused");
    });
}
