//! `brule run launch-configs/spot-ros2.yaml`, unchanged, against the simulator playing the
//! public Spot driver (`brule simulate --profile spot-ros2`): `/spot/...` topics, `spot/odom`
//! and `spot/body` frames, the robot's rectified calibration (which no file in `calib/`
//! holds) on CameraInfo, rolled body cameras on `/tf_static`, bgr8 images, reliable and
//! transient-local writers, `claim`/`power_on`/`stand` before `cmd_vel` is obeyed, a 0.125 s
//! command hold. The robot must read its calibration and mounts from the driver, prepare the
//! robot through the services, reach the goal, and hand the robot back (`sit`, `release`).
//! A second run with `ros.spot_setup: none` shows the driver refusing to move.
//!
//! The config says `distro: humble` (the driver runs Humble): the run is a test of the Humble
//! build (`cargo test --no-default-features --features humble --test spot_hil`, as
//! `.ci/test` runs it). In the default (Jazzy) build the test checks instead that the same
//! config is refused before any DDS traffic, naming `ros.distro` and the rebuild.
//!
//! Runs only inside a private network namespace (see `tests/ros_loopback.rs`); the domain
//! comes from `ROS_DOMAIN_ID`, as on the robot (the config leaves `ros.domain_id` null).
// (clippy.toml lets `#[test]` fns unwrap; this covers the helpers too).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{Proc, number_after, slowdown, stderr_files, stderr_of, wait};

/// A short site for the Spot: two nodes in a row, the goal beyond, tags beside the path
/// (seen by the side cameras and the rolled front pair) and one ahead.
const SITE: &str = include_str!("interop/spot-site.yaml");

/// Safety net only: a healthy run takes about 30 s (discovery, calibration, stand, 2.6 m at
/// 0.25 m/s, sit), times [`slowdown`].
fn overall_limit() -> Duration {
    Duration::from_secs_f64(240.0 * slowdown())
}

fn config() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("launch-configs/spot-ros2.yaml")
}

fn spawn(args: &[&str], dir: &Path, name: &str, domain: u16) -> Proc {
    let stderr = std::fs::File::create(dir.join(format!("{name}.stderr"))).expect("stderr file");
    Proc(
        Command::new(env!("CARGO_BIN_EXE_brule"))
            .args(args)
            .current_dir(dir)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("RUST_LOG", "info,rustdds=off,ros2_client=warn")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start brule {args:?}: {e}")),
    )
}

/// One simulator-robot pair at a time: each renders and detects five 640x480 cameras at
/// 5 Hz (about one core together), and three pairs at once on a 2-core machine starve the
/// control path (odometry seconds late), which is not what these tests are about.
static ONE_PAIR_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs the simulated driver (on the shipped config, as the driver is the same whatever the
/// robot side is told) and `brule run ROBOT_CONFIG`; returns (robot ok, robot stdout,
/// simulator stdout) after stopping the simulator.
fn drive(robot_config: &Path, dir: &Path, domain: u16) -> (bool, String, String) {
    let _one = ONE_PAIR_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let deadline = Instant::now() + overall_limit();
    let sim_config = config();
    let mut sim = spawn(
        &[
            "simulate",
            sim_config.to_str().unwrap(),
            "--profile",
            "spot-ros2",
            "--map",
            "site.yaml",
            "--seed",
            "4",
            "--stop-on-stdin-eof",
        ],
        dir,
        "sim",
        domain,
    );
    let robot_cfg = robot_config.to_str().unwrap();
    let mut robot = spawn(
        &["run", robot_cfg, "--map", "site.yaml"],
        dir,
        "robot",
        domain,
    );
    let (robot_ok, robot_out) = wait(&mut robot, deadline, "robot", dir);
    // Closing its stdin stops the simulator, which then reports the true final state.
    drop(sim.0.stdin.take());
    let (sim_ok, sim_out) = wait(&mut sim, deadline, "sim", dir);
    assert!(
        sim_ok,
        "simulator failed:\n{sim_out}\n{}",
        stderr_of(dir, "sim")
    );
    (robot_ok, robot_out, sim_out)
}

#[test]
fn spot_ros2_config_drives_the_simulated_spot_driver_to_the_goal() {
    let test = "spot_ros2_config_drives_the_simulated_spot_driver_to_the_goal";
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    std::fs::write(d.join("site.yaml"), SITE).unwrap();
    if brule::ros::RosDistroFamily::compiled() != brule::ros::RosDistroFamily::Humble {
        // The Jazzy build refuses the Humble driver's config before opening DDS. Checked in
        // this process: which build `target/debug/brule` is depends on which cargo command ran
        // last, not on this test binary's features.
        let launch = brule::runtime::Launch::load_with_map(&config(), Some(&d.join("site.yaml")))
            .unwrap_or_else(|e| panic!("{e}"));
        let ros = launch.config.ros.clone().expect("a ros section");
        let err = ros
            .check_build(&launch.file, "ros")
            .expect_err("the Jazzy build accepted distro: humble")
            .to_string();
        assert!(
            err.contains("ros.distro") && err.contains("--features humble"),
            "{err}"
        );
        println!("{test}: the Jazzy build refuses spot-ros2.yaml as it should: {err}");
        return;
    }
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let (ok, robot, sim) = drive(&config(), d, 221);
    println!("robot:\n{robot}\nsimulator:\n{sim}");
    let robot_err = stderr_of(d, "robot");
    assert!(
        ok && robot.contains("result: goal reached"),
        "robot:\n{robot}\n{robot_err}\nsimulator:\n{}",
        stderr_of(d, "sim")
    );
    // Prepared through the services in order, handed back at the end.
    assert!(
        sim.contains("services claim, power_on, stand, sit, release;"),
        "{sim}"
    );
    // The calibration and mounts came from the driver: the rolled front-left camera.
    assert!(
        robot_err.contains("camera `frontleft` from TF spot/frontleft_fisheye"),
        "{robot_err}"
    );
    // Every frame fitted the live calibration; tags were seen through the rolled cameras.
    assert!(!robot_err.contains("frame refused"), "{robot_err}");
    let detections = number_after(&robot, "detections:");
    assert!(detections >= 1.0, "{detections} detections\n{robot}");
    let true_err = number_after(&sim, "true goal error");
    assert!(true_err < 0.5, "true goal error {true_err} m\n{sim}");
    assert_eq!(number_after(&sim, "ignored"), 0.0, "{sim}");
}

#[test]
fn the_simulated_spot_driver_ignores_commands_until_the_robot_is_prepared() {
    let test = "the_simulated_spot_driver_ignores_commands_until_the_robot_is_prepared";
    if brule::ros::RosDistroFamily::compiled() != brule::ros::RosDistroFamily::Humble {
        println!("{test}: needs the Humble build (spot-ros2.yaml says distro: humble)");
        return;
    }
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    std::fs::write(d.join("site.yaml"), SITE).unwrap();
    // The shipped config with the motion setup switched off (an operator forgot the tablet).
    let text = std::fs::read_to_string(config())
        .unwrap()
        .replace("spot_setup: claim_power_stand", "spot_setup: none")
        .replace("spot_release: sit_release", "spot_release: none")
        .replace(
            "movement_time_allowance_s: 15.0",
            "movement_time_allowance_s: 4.0",
        )
        .replace("map: ../maps/killian.yaml", "map: site.yaml")
        .replace("../maps/", "");
    let unprepared = d.join("unprepared.yaml");
    std::fs::write(&unprepared, text).unwrap();
    let (ok, robot, sim) = drive(&unprepared, d, 222);
    println!("robot:\n{robot}\nsimulator:\n{sim}");
    assert!(
        !ok,
        "the robot reached the goal on an unprepared driver:\n{robot}"
    );
    let ignored = number_after(&sim, "ignored");
    assert!(ignored > 10.0, "{ignored} commands ignored\n{sim}");
    assert!(number_after(&sim, "driven") < 0.05, "{sim}");
    assert!(sim.contains("services none;"), "{sim}");
}

#[test]
fn a_robot_without_the_camera_mounts_is_refused_naming_what_is_missing() {
    let test = "a_robot_without_the_camera_mounts_is_refused_naming_what_is_missing";
    if brule::ros::RosDistroFamily::compiled() != brule::ros::RosDistroFamily::Humble {
        println!("{test}: needs the Humble build (spot-ros2.yaml says distro: humble)");
        return;
    }
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    std::fs::write(d.join("site.yaml"), SITE).unwrap();
    // The robot side listens for the mounts where the driver does not publish them.
    let text = std::fs::read_to_string(config())
        .unwrap()
        .replace(
            "tf_static_topic: /tf_static",
            "tf_static_topic: /elsewhere/tf_static",
        )
        .replace("startup_timeout_s: 20", "startup_timeout_s: 4")
        .replace("map: ../maps/killian.yaml", "map: site.yaml");
    let elsewhere = d.join("elsewhere.yaml");
    std::fs::write(&elsewhere, text).unwrap();
    let started = Instant::now();
    let (ok, robot, sim) = drive(&elsewhere, d, 223);
    let err = stderr_of(d, "robot");
    println!("robot:\n{robot}\n{err}\nsimulator:\n{sim}");
    assert!(!ok);
    for cam in ["frontleft", "frontright", "left", "right", "back"] {
        assert!(
            err.contains(&format!(
                "`{cam}`: no transform spot/body -> spot/{cam}_fisheye on /elsewhere/tf_static"
            )),
            "{cam}: {err}"
        );
    }
    assert!(err.contains("within 4 s"), "{err}");
    // Nothing was asked of the driver and nothing moved.
    assert!(sim.contains("services none;"), "{sim}");
    assert!(started.elapsed() < Duration::from_secs(60));
}

/// `brule trial --hil --profile spot-ros2`: the shipped Spot launch on both sides, the
/// simulator playing the driver, one run per planner; the trial's tables have the true goal
/// error of the run.
#[test]
fn a_hil_trial_plays_the_spot_driver_with_the_shipped_launch_on_both_sides() {
    let test = "a_hil_trial_plays_the_spot_driver_with_the_shipped_launch_on_both_sides";
    if brule::ros::RosDistroFamily::compiled() != brule::ros::RosDistroFamily::Humble {
        println!("{test}: needs the Humble build (spot-ros2.yaml says distro: humble)");
        return;
    }
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let _one = ONE_PAIR_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    std::fs::write(d.join("site.yaml"), SITE).unwrap();
    let cfg = config();
    let cfg = cfg.to_str().unwrap();
    let mut trial = spawn(
        &[
            "trial",
            cfg,
            "--hil",
            cfg,
            "--profile",
            "spot-ros2",
            "--map",
            "site.yaml",
            "--planners",
            "brule",
            "--runs",
            "1",
            "--out",
            "t",
            "--quiet",
        ],
        d,
        "trial",
        223,
    );
    let (ok, out) = wait(&mut trial, Instant::now() + overall_limit(), "trial", d);
    let sim_err = stderr_files(&d.join("t/hil"));
    assert!(
        ok,
        "trial:\n{out}\n{}\nsimulator:\n{sim_err}",
        stderr_of(d, "trial")
    );
    let runs = std::fs::read_to_string(d.join("t/analysis/runs.csv")).expect("runs.csv");
    let mut lines = runs.lines().map(|l| l.split(',').collect::<Vec<_>>());
    let header = lines.next().expect("header");
    let rows: Vec<Vec<&str>> = lines.collect();
    assert_eq!(rows.len(), 1, "{runs}");
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    assert_eq!(rows[0][col("final_state")], "succeeded", "{runs}");
    let true_err: f64 = rows[0][col("goal_error_true_m")]
        .parse()
        .unwrap_or_else(|_| panic!("no true goal error in {runs}"));
    assert!(true_err < 0.5, "true goal error {true_err} m");
    // The simulator was the driver profile: its per-run config says how to repeat it.
    let sim_cfg: String = std::fs::read_dir(d.join("t/hil"))
        .expect("t/hil")
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with("-sim.yaml"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
        .collect();
    assert!(sim_cfg.contains("--profile spot-ros2"), "{sim_cfg}");
}
