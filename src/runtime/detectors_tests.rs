//! Tests of the apriltag perception path: rendered frames -> libapriltag -> range/bearing,
//! against the simulation's geometric truth, and a short lock-step run with it.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use nalgebra::{Matrix2, Point2};
use tokio::sync::watch;

use super::*;
use crate::geometry::{pose, wrap_angle};
use crate::map::Map;
use crate::perception::{CameraModel, write_ros_calibration};
use crate::runtime::config::{CameraSection, MountSpec, PoseSpec};
use crate::runtime::{
    DeadReckoning, Record, RobotRun, RobotSource, RunObserver, RunOptions, fixed_plan, goal_point,
    run_robot, start_covariance, start_pose,
};
use crate::sensors::sim::{ActuationNoise, OdometryNoise, SimTag, ViewCone};
use crate::sensors::{DetectionReport, OdometryReading};

fn apriltag_launch() -> Launch {
    Launch::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/launch-configs/sim-killian-apriltag.yaml"
    )))
    .unwrap()
}

/// A small distortion-free camera (fast to render and detect): 320x240, f = 200 px (1.35 rad
/// wide), written as a ROS calibration into `dir`.
fn small_calibration(dir: &Path) -> PathBuf {
    let model = CameraModel::pinhole("small", 320, 240, 200.0, 200.0, 159.5, 119.5).unwrap();
    let p = dir.join("small-320x240.yaml");
    write_ros_calibration(&model, &p).unwrap();
    p
}

fn camera(name: &str, calibration: &Path, x_m: f64, y_m: f64, yaw_rad: f64) -> CameraSection {
    CameraSection {
        name: name.into(),
        calibration: Some(calibration.to_path_buf()),
        rate_hz: 5.0,
        mount: Some(MountSpec { x_m, y_m, yaw_rad }),
        extrinsics: Default::default(),
        tf_frame: None,
        live_intrinsics: false,
        hfov_rad: 1.3,
        image_topic: None,
        camera_info_topic: None,
    }
}

fn tag(id: u32, x: f64, y: f64, facing_rad: f64) -> SimTag {
    SimTag {
        id,
        position: Point2::new(x, y),
        facing_rad,
        size_m: 0.2,
        height_m: 0.5,
        present: true,
    }
}

/// The truth of a camera: the geometric detections of the simulation.
fn truth(world: &SimWorld, launch: &Launch, i: usize, at: &Pose2) -> Vec<RangeBearing> {
    let c = &launch.config.cameras[i];
    let cone = ViewCone {
        robot_from_camera: {
            let m = c.mount();
            pose(m.x_m, m.y_m, m.yaw_rad)
        },
        half_fov_rad: 0.5 * c.hfov_rad,
        max_range_m: launch.config.detection.max_range_m,
        max_incidence_rad: 1.0,
    };
    world.visible(at, &cone, i, Stamp::default(), Matrix2::identity())
}

#[test]
fn rendered_frames_give_the_true_range_and_bearing_of_every_tag_in_range() {
    let dir = tempfile::tempdir().unwrap();
    let cal = small_calibration(dir.path());
    let mut launch = apriltag_launch();
    launch.config.detection.decimate = 1.0;
    launch.config.cameras = vec![
        camera("front", &cal, 0.3, 0.0, 0.0),
        camera("left", &cal, 0.0, 0.1, std::f64::consts::FRAC_PI_2),
    ];
    let world = SimWorld {
        tags: vec![
            tag(3, 2.0, 0.3, std::f64::consts::PI),
            tag(4, 1.2, -0.4, 2.8),
            tag(5, 0.2, 1.6, -1.4),
            // Beyond max_range_m (2.5 m): drawn, detected, dropped.
            tag(6, 3.4, 0.0, std::f64::consts::PI),
            // Absent: never drawn.
            SimTag {
                present: false,
                ..tag(7, 1.8, -0.2, std::f64::consts::PI)
            },
        ],
    };
    let (mut renderer, dets) = sim_perception(&launch, &world).unwrap();
    let SimDetectors::Apriltag(mut detectors) = dets else {
        panic!("apriltag launch gave oracle detectors");
    };
    assert_eq!(detectors.len(), 2);
    let mut compared = 0;
    let (mut max_range_err, mut max_bearing_err) = (0.0f64, 0.0f64);
    for (k, at) in [
        pose(0.0, 0.0, 0.0),
        pose(0.2, 0.1, 0.15),
        pose(-0.3, -0.1, -0.1),
    ]
    .iter()
    .enumerate()
    {
        let stamp = Stamp::from_secs_f64(k as f64);
        for (i, det) in detectors.iter_mut().enumerate() {
            let frame = renderer.render(i, stamp, at, &world).unwrap();
            assert_eq!((frame.width(), frame.height()), (320, 240));
            let obs = det.detect(&frame).unwrap();
            let want = truth(&world, &launch, i, at);
            let mut ids: Vec<u32> = obs.iter().map(|o| o.tag_id).collect();
            ids.sort_unstable();
            let mut want_ids: Vec<u32> = want.iter().map(|o| o.tag_id).collect();
            want_ids.sort_unstable();
            assert_eq!(ids, want_ids, "camera {i} at {at:?}");
            for o in &obs {
                let t = want.iter().find(|w| w.tag_id == o.tag_id).unwrap();
                assert_eq!((o.camera, o.stamp), (i, stamp));
                max_range_err = max_range_err.max((o.range_m - t.range_m).abs());
                max_bearing_err =
                    max_bearing_err.max(wrap_angle(o.bearing_rad - t.bearing_rad).abs());
                assert!(
                    (o.range_m - t.range_m).abs() < 0.05,
                    "tag {} range {} vs true {}",
                    o.tag_id,
                    o.range_m,
                    t.range_m
                );
                assert!(
                    wrap_angle(o.bearing_rad - t.bearing_rad).abs() < 0.01,
                    "tag {} bearing {} vs true {}",
                    o.tag_id,
                    o.bearing_rad,
                    t.bearing_rad
                );
                assert!(o.covariance[(0, 0)] > 0.0 && o.covariance[(1, 1)] > 0.0);
                compared += 1;
            }
        }
    }
    println!(
        "{compared} detections: max range error {max_range_err:.4} m, max bearing error {max_bearing_err:.4} rad"
    );
    assert!(compared >= 6, "{compared}");
    // Tag 6 was seen and dropped for range each time the front camera saw it.
    assert!(
        detectors[0].counts().beyond_range >= 1,
        "{:?}",
        detectors[0]
    );
    // No pixels, no detections: the same detector on a blank frame of the right size.
    let blank = Frame::mono8(Stamp::default(), 0, 320, 240, 320, vec![128; 320 * 240]).unwrap();
    assert!(detectors[0].detect(&blank).unwrap().is_empty());
}

#[test]
fn bad_frames_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let cal = small_calibration(dir.path());
    let mut launch = apriltag_launch();
    launch.config.cameras = vec![camera("front", &cal, 0.0, 0.0, 0.0)];
    let mut det = apriltag_detector(&launch, 0).unwrap();
    // Wrong size for the calibration, too small for libapriltag, wrong camera.
    for (cam, w, h) in [(0, 64, 48), (0, 4, 4), (0, 1, 100), (1, 320, 240)] {
        let f = Frame::mono8(Stamp::default(), cam, w, h, w, vec![0; (w * h) as usize]).unwrap();
        let e = det.detect(&f).unwrap_err();
        assert!(!e.to_string().is_empty());
    }
    // A frame with a stride larger than its width is fine.
    let f = Frame::mono8(Stamp::default(), 0, 320, 240, 330, vec![90; 330 * 240]).unwrap();
    assert!(det.detect(&f).unwrap().is_empty());
}

#[test]
fn config_errors_name_the_key() {
    let mut launch = apriltag_launch();
    let world = SimWorld::default();
    // No calibration.
    launch.config.cameras[1].calibration = None;
    let e = sim_perception(&launch, &world).err().unwrap().to_string();
    assert!(e.contains("cameras[1].calibration"), "{e}");
    // A rig file without a camera of that name.
    let mut launch = apriltag_launch();
    launch.config.cameras[2].name = "nose".into();
    let e = sim_perception(&launch, &world).err().unwrap().to_string();
    assert!(
        e.contains("cameras[2].calibration") && e.contains("nose"),
        "{e}"
    );
    // Image sizes the detector or the renderer cannot take.
    let dir = tempfile::tempdir().unwrap();
    for (w, h) in [(8, 240), (4096, 4096)] {
        let model = CameraModel::pinhole("c", w, h, 200.0, 200.0, 8.0, 8.0).unwrap();
        let p = dir.path().join(format!("c{w}.yaml"));
        write_ros_calibration(&model, &p).unwrap();
        let mut launch = apriltag_launch();
        launch.config.cameras[0].calibration = Some(p);
        let e = sim_perception(&launch, &world).err().unwrap().to_string();
        assert!(
            e.contains("cameras[0].calibration") && e.contains(&format!("{w}x{h}")),
            "{e}"
        );
    }
    // A map tag the family lacks (an unknown family is refused at load: runtime::config).
    let launch = apriltag_launch();
    let world = SimWorld {
        tags: vec![tag(5000, 1.0, 0.0, 0.0)],
    };
    let e = sim_perception(&launch, &world).err().unwrap().to_string();
    assert!(e.contains("detection.family") && e.contains("5000"), "{e}");
}

#[test]
fn the_shipped_apriltag_launch_takes_each_rig_camera_by_name_with_the_launch_tag_size() {
    let launch = apriltag_launch();
    let rig = crate::perception::load_rig(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/calib/spot-rig.yaml"
    )))
    .unwrap();
    for (i, c) in launch.config.cameras.iter().enumerate() {
        let one = rig_camera(&launch, i).unwrap();
        let want = rig.cameras.iter().find(|r| r.name == c.name).unwrap();
        assert_eq!(one.cameras[0].base_from_optical, want.base_from_optical);
        assert_eq!(one.cameras[0].model.width, 640);
        assert_eq!(
            one.tag_sizes.size_m(206),
            Some(launch.config.detection.tag_size_m)
        );
        // The planar mount written in the launch agrees with the rig's extrinsics.
        let t = want.position_in_base();
        assert!((t.x - c.mount().x_m).abs() < 1e-9 && (t.y - c.mount().y_m).abs() < 1e-9);
    }
}

/// Records what the pipeline saw.
#[derive(Clone, Default)]
struct Recorder {
    odometry: Arc<Mutex<Vec<OdometryReading>>>,
    detections: Arc<Mutex<Vec<DetectionReport>>>,
}

impl RunObserver for Recorder {
    fn record(&mut self, record: &Record) {
        match record {
            Record::Odometry(r, _accepted) => self.odometry.lock().unwrap().push(r.clone()),
            Record::Detections(d) => self.detections.lock().unwrap().extend_from_slice(d),
            _ => {}
        }
    }
}

/// A short lock-step run with the apriltag detector: two small cameras, a route of about
/// 2.4 m past the three start tags of the Killian map, noise-free motion and odometry, so
/// that the odometry (published every physics step) is the true pose at every frame.
#[test]
fn a_short_apriltag_run_detects_the_start_tags_from_pixels_faster_than_real_time() {
    let dir = tempfile::tempdir().unwrap();
    let cal = small_calibration(dir.path());
    let mut launch = apriltag_launch();
    launch.config.detection.decimate = 1.0;
    launch.config.cameras = vec![
        camera("front", &cal, 0.3, 0.0, 0.0),
        camera("left", &cal, 0.0, 0.1, std::f64::consts::FRAC_PI_2),
    ];
    launch.config.planner.goal = Some(PoseSpec {
        x_m: 1.0,
        y_m: 0.0,
        heading_rad: 0.0,
    });
    let sim = launch.config.sim.as_mut().unwrap();
    sim.physics.actuation = ActuationNoise {
        linear_scale_std: 0.0,
        linear_std_mps: 0.0,
        angular_scale_std: 0.0,
        angular_std_radps: 0.0,
    };
    sim.physics.odometry = Some(OdometryNoise {
        along_track_noise_m_per_sqrt_m: 0.0,
        cross_track_noise_m_per_sqrt_m: 0.0,
        heading_noise_rad_per_sqrt_m: 0.0,
        heading_noise_rad_per_sqrt_s: 0.0,
        position_noise_m_per_sqrt_s: 0.0,
    });
    sim.physics.odometry_rate_hz = sim.physics.physics_rate_hz;
    sim.physics.max_duration_s = 60.0;
    let map = Map::load(&launch.config.map).unwrap();
    let start = start_pose(&launch, &map).unwrap();
    let goal = goal_point(&launch, &map).unwrap();
    let plan = fixed_plan(&map, &[0], Point2::from(start.translation.vector), goal).unwrap();
    let recorder = Recorder::default();
    let present: Vec<u32> = map.landmarks().iter().map(|l| l.id).collect();
    let run = RobotRun {
        robot: RobotSource::Simulated {
            present: present.clone(),
            plan: Box::new(move |_| Ok(plan.clone())),
        },
        estimator: Box::new(DeadReckoning::new(start, start_covariance(&launch))),
        launch,
        map: map.clone(),
        options: RunOptions {
            realtime: Some(false),
            ..Default::default()
        },
        observer: Box::new(recorder.clone()),
    };
    // Faster than real time on tokio's paused clock (see `paused_clock_runtime`): a
    // property of the run, not of the machine's speed.
    let rt = crate::sensors::clock::paused_clock_runtime();
    let (_cancel_tx, cancel_rx) = watch::channel(false);
    let (s, timer_wait_s) = rt.block_on(async {
        let t0 = tokio::time::Instant::now();
        let s = run_robot(run, cancel_rx).await.unwrap();
        (s, t0.elapsed().as_secs_f64())
    });
    println!("{s}; waited {timer_wait_s} s on timers");
    assert!(s.reached, "{s}");
    assert_eq!(s.counts.detector_errors, 0, "{s}");
    assert!(
        s.run_time_s > timer_wait_s,
        "not faster than real time: waited {timer_wait_s} s on timers: {s}"
    );
    // Odometry is the truth: it ends where the simulated robot ends.
    let odometry = recorder.odometry.lock().unwrap().clone();
    let last = odometry.last().unwrap();
    let end = start * last.sample.odom_from_robot;
    let true_end = s.truth.as_ref().unwrap().world_from_robot;
    assert!((end.translation.vector - true_end.translation.vector).norm() < 1e-6);
    let detections = recorder.detections.lock().unwrap().clone();
    assert!(
        detections.len() >= 10,
        "{} detections: {s}",
        detections.len()
    );
    assert_eq!(s.counts.detections, detections.len() as u64);
    let mut per_camera = [0usize; 2];
    let (mut max_range_err, mut max_bearing_err) = (0.0f64, 0.0f64);
    for d in &detections {
        let o = &d.observation;
        assert!(
            present.contains(&o.tag_id),
            "tag {} is not in the world",
            o.tag_id
        );
        assert!(o.range_m <= 2.5);
        let r = odometry
            .iter()
            .find(|r| r.sample.stamp == o.stamp)
            .unwrap_or_else(|| panic!("no odometry at the frame stamp {:?}", o.stamp));
        let world_from_robot = start * r.sample.odom_from_robot;
        let landmark = map.landmarks().iter().find(|l| l.id == o.tag_id).unwrap();
        let p = world_from_robot.inverse_transform_point(&landmark.position);
        let (range, bearing) = (p.coords.norm(), p.y.atan2(p.x));
        assert!(
            (o.range_m - range).abs() < 0.05,
            "tag {} camera {}: range {} vs true {range}",
            o.tag_id,
            o.camera,
            o.range_m
        );
        assert!(
            wrap_angle(o.bearing_rad - bearing).abs() < 0.02,
            "tag {} camera {}: bearing {} vs true {bearing}",
            o.tag_id,
            o.camera,
            o.bearing_rad
        );
        max_range_err = max_range_err.max((o.range_m - range).abs());
        max_bearing_err = max_bearing_err.max(wrap_angle(o.bearing_rad - bearing).abs());
        per_camera[o.camera] += 1;
    }
    println!(
        "detections per camera: {per_camera:?}; max range error {max_range_err:.4} m, max bearing error {max_bearing_err:.4} rad"
    );
    assert!(per_camera[0] > 0, "{per_camera:?}");
}

/// The shipped launch end to end (EKF, BRULE, five 640x480 fisheye cameras): what
/// `brule run launch-configs/sim-killian-apriltag.yaml --realtime false` does. About 90 s of
/// wall time for 143 s of run time in the dev profile on the loaded 2-core VM, so ignored.
#[test]
#[ignore = "full Killian run with rendered cameras; about 90 s in the dev profile"]
fn the_shipped_apriltag_launch_reaches_the_goal_localising_on_detections() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (_cancel_tx, cancel_rx) = watch::channel(false);
    let options = RunOptions {
        realtime: Some(false),
        ..Default::default()
    };
    let s = rt
        .block_on(crate::runtime::run_launch(
            apriltag_launch(),
            options,
            cancel_rx,
            false,
        ))
        .unwrap();
    println!("{s}");
    assert!(s.reached, "{s}");
    assert_eq!(s.counts.detector_errors, 0, "{s}");
    assert!(s.counts.detections >= 50, "{s}");
    assert!(s.estimator_counts.used >= 50, "{s}");
    // As the oracle run's bound (runtime::tests): the last leg to the goal has no tag.
    assert!(s.final_error_true_m.unwrap() < 1.0, "{s}");
}
