//! Hardware-in-the-loop end to end: the built `brule` binary twice, as the simulator
//! (`brule simulate`, the simulated robot as a ROS 2 node) and as the robot (`brule run` with
//! `robot.kind: ros`), talking over DDS on loopback inside one private network namespace. A
//! tiny map (goal 1.2 m ahead), one rendered camera with a tag ahead. The run must reach the
//! goal: the robot's process says so (exit status and summary) and the simulator's true final
//! position (printed when it stops on SIGTERM) is within the goal tolerance, having obeyed the
//! robot's commands and published its rendered frames, which the robot's detector used.
//!
//! Bounded by the run itself (the robot's run ends when the goal is reached or its watchdog
//! and progress checks abort it; the simulator stops at its `max_duration_s`) and by a finite
//! overall limit only as a safety net; nothing is decided by a fixed sleep. Measured on the
//! shared 2-core machine: 4.8 s for the whole test, 3.4 s of run.
//!
//! Outside a private network namespace the test prints why and returns. Run it for real with
//! `unshare -n bash -c 'ip link set lo up; cargo test --test hil'` (as `.ci/test` does).

// Test harness: a failed unwrap/expect here is a failed test, not a panic on input
// (clippy.toml lets `#[test]` fns unwrap; this covers the helpers too).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Read as _;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const DOMAIN: u16 = 219;

const MAP: &str = r#"
name: hil-test
description: "two nodes in a row, the goal beyond them, a tag ahead"
landmarks:
  - {id: 1, x_m: 0.5, y_m: 1.0}
  - {id: 2, x_m: 1.0, y_m: -1.0}
  - {id: 3, x_m: 2.3, y_m: 0.0}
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
  max_sensor_range_m: 2.5
  connection_radius_m: 1.0
"#;

const CALIBRATION: &str = r#"
image_width: 160
image_height: 120
camera_name: cam
camera_matrix: {rows: 3, cols: 3, data: [120.0, 0.0, 80.0, 0.0, 120.0, 60.0, 0.0, 0.0, 1.0]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
rectification_matrix: {rows: 3, cols: 3, data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}
projection_matrix: {rows: 3, cols: 4, data: [120.0, 0.0, 80.0, 0.0, 0.0, 120.0, 60.0, 0.0, 0.0, 0.0, 1.0, 0.0]}
"#;

/// The camera, detection and topics both sides share.
const SHARED: &str = r#"
map: map.yaml
cameras:
  - {name: cam, calibration: cam.yaml, rate_hz: 5, mount: {x_m: 0.2, y_m: 0.0, yaw_rad: 0.0},
     hfov_rad: 1.2, image_topic: /hil/cam/image}
detection: {kind: apriltag, family: tag36h11, tag_size_m: 0.3, max_range_m: 2.5, max_frame_age_s: 1.0}
"#;

const SIM: &str = r#"
name: hil-test-sim
robot: {kind: sim}
execution:
  command_timeout_s: 0.6
  limits: {max_linear_mps: 1.0, max_angular_radps: 1.5, max_linear_accel_mps2: 2.0, max_angular_accel_radps2: 4.0}
sim:
  presence: {kind: all_present}
  physics: {max_duration_s: 300}
ros: {domain_id: DOMAIN, node_name: brule_sim, odom_topic: /hil/odom, cmd_vel_topic: /hil/cmd_vel}
run: {seed: 3}
"#;

const ROBOT: &str = r#"
name: hil-test-robot
robot: {kind: ros}
execution:
  node_tolerance_m: 0.15
  turn_then_drive: {drive_speed_mps: 0.4}
  goal: {goal_tolerance_m: 0.15, goal_exit_tolerance_m: 0.25, settle_time_s: 0.2}
  limits: {max_linear_mps: 0.4, max_linear_accel_mps2: 1.0}
  watchdog: {max_odometry_age_s: 0.5, max_camera_age_s: 2.0, abort_after_s: 20.0}
ros: {domain_id: DOMAIN, startup_timeout_s: 30, odom_topic: /hil/odom, cmd_vel_topic: /hil/cmd_vel}
"#;

/// Safety net only: a healthy run takes ~10 s (start-up, 1.2 m at 0.4 m/s, settling).
const OVERALL_LIMIT: Duration = Duration::from_secs(180);

/// A child process that is killed (by its own id) if the test ends early.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(args: &[&str], dir: &Path, name: &str) -> Proc {
    let stderr = std::fs::File::create(dir.join(format!("{name}.stderr"))).expect("stderr file");
    Proc(
        Command::new(env!("CARGO_BIN_EXE_brule"))
            .args(args)
            .current_dir(dir)
            .env("RUST_LOG", "info,rustdds=off,ros2_client=warn")
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start brule {args:?}: {e}")),
    )
}

/// Waits for the process to exit until `deadline`; its status and stdout.
fn wait(p: &mut Proc, deadline: Instant, what: &str, dir: &Path) -> (bool, String) {
    loop {
        if let Some(status) = p.0.try_wait().expect("try_wait") {
            let mut out = String::new();
            if let Some(mut s) = p.0.stdout.take() {
                s.read_to_string(&mut out).expect("stdout");
            }
            return (status.success(), out);
        }
        if Instant::now() > deadline {
            let err =
                std::fs::read_to_string(dir.join(format!("{what}.stderr"))).unwrap_or_default();
            panic!("{what} did not finish within {OVERALL_LIMIT:?}; stderr:\n{err}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The number after `key` in `text` (`key 0.123 m`).
fn number_after(text: &str, key: &str) -> f64 {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("no `{key}` in:\n{text}"));
    text[at + key.len()..]
        .split_whitespace()
        .next()
        .and_then(|w| w.trim_end_matches([',', ';']).parse().ok())
        .unwrap_or_else(|| panic!("no number after `{key}` in:\n{text}"))
}

#[test]
fn simulator_and_robot_processes_reach_the_goal_over_dds() {
    if !brule::ros::peers::in_private_netns("simulator_and_robot_processes_reach_the_goal_over_dds")
    {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let domain = DOMAIN.to_string();
    for (name, text) in [
        ("map.yaml", MAP.to_string()),
        ("cam.yaml", CALIBRATION.to_string()),
        (
            "sim.yaml",
            format!("{}{SHARED}", SIM.replace("DOMAIN", &domain)),
        ),
        (
            "robot.yaml",
            format!("{}{SHARED}", ROBOT.replace("DOMAIN", &domain)),
        ),
    ] {
        std::fs::write(d.join(name), text).expect("write test file");
    }
    let deadline = Instant::now() + OVERALL_LIMIT;
    let mut sim = spawn(
        &["simulate", "sim.yaml", "--actuation-lag-s", "0.05"],
        d,
        "sim",
    );
    let mut robot = spawn(&["run", "robot.yaml", "--log", "run.mcap"], d, "robot");
    let (robot_ok, robot_out) = wait(&mut robot, deadline, "robot", d);
    println!("robot:\n{robot_out}");
    // The robot is done: stop the simulator, which then reports the true final state.
    let pid = sim.0.id().to_string();
    let killed = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill");
    assert!(killed.success());
    let (sim_ok, sim_out) = wait(&mut sim, deadline, "sim", d);
    println!("simulator:\n{sim_out}");
    let sim_err = std::fs::read_to_string(d.join("sim.stderr")).unwrap_or_default();
    let robot_err = std::fs::read_to_string(d.join("robot.stderr")).unwrap_or_default();
    assert!(
        robot_ok && robot_out.contains("result: goal reached"),
        "robot:\n{robot_out}\n{robot_err}\nsimulator:\n{sim_err}"
    );
    assert!(sim_ok, "simulator failed:\n{sim_out}\n{sim_err}");
    // The true position: the goal tolerance (0.15 m) plus what the estimate may be off.
    let true_err = number_after(&sim_out, "true goal error");
    assert!(true_err < 0.3, "true goal error {true_err} m\n{sim_out}");
    let driven = number_after(&sim_out, "driven");
    assert!(driven > 1.0, "driven {driven} m");
    let commands = number_after(&sim_out, "commands received");
    assert!(commands > 20.0, "{commands} commands");
    // Rendered frames reached the robot's detector and the tag ahead was detected.
    let frames = number_after(&robot_out, "frames:");
    assert!(frames >= 5.0, "{frames} frames\n{robot_out}");
    let detections = number_after(&robot_out, "detections:");
    assert!(detections >= 1.0, "{detections} detections\n{robot_out}");
    // The robot's run log was written (a rosbag2 directory next to `--log`).
    assert!(robot_out.contains("run log:"), "{robot_out}");
}

/// Replanning over ROS 2 (issue 13): a small two-route map (maps/two-routes.yaml, scaled
/// down) with mutex tags 301 (north) and 302 (south); the simulator has only 302 on the wall.
/// The leg from node 1 to node 2 looks straight at 301's face, so the one forward camera
/// should see it on every frame there.
/// The robot knows nothing of presence: it infers from its detector's output on the rendered
/// frames alone that 301 is absent, replans with the conditioned LEPD and turns to the south
/// route, reaching the goal.
const REPLAN_MAP: &str = r#"
name: hil-two-routes
description: "north and south routes, mutex tags 301/302"
landmarks:
  - {id: 301, x_m: 2.9, y_m: 2.0}
  - {id: 302, x_m: 2.9, y_m: -2.05}
roadmap:
  nodes:
    - {x_m: 0.5, y_m: 0.0}
    - {x_m: 1.5, y_m: 1.0}
    - {x_m: 2.5, y_m: 1.6}
    - {x_m: 3.5, y_m: 1.0}
    - {x_m: 1.5, y_m: -1.05}
    - {x_m: 2.5, y_m: -1.65}
    - {x_m: 3.5, y_m: -1.05}
    - {x_m: 4.5, y_m: 0.0}
  edges: [[0, 1], [1, 2], [2, 3], [3, 7], [0, 4], [4, 5], [5, 6], [6, 7], [1, 4]]
lepd:
  groups:
    - {kind: mutex, members: [301, 302]}
scenario:
  start: {x_m: 0.0, y_m: 0.0}
  start_heading_rad: 0.0
  goal: {x_m: 5.0, y_m: 0.0}
  max_sensor_range_m: 2.5
  connection_radius_m: 0.8
"#;

#[test]
fn over_dds_the_robot_finds_the_north_tag_absent_and_replans_south() {
    if !brule::ros::peers::in_private_netns(
        "over_dds_the_robot_finds_the_north_tag_absent_and_replans_south",
    ) {
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let domain = (DOMAIN + 2).to_string();
    let sim = SIM
        .replace("DOMAIN", &domain)
        .replace("{kind: all_present}", "{kind: given, present_ids: [302]}");
    let robot = format!(
        "{}planner: {{replan_on_observation: true}}\n",
        ROBOT.replace("DOMAIN", &domain)
    );
    for (name, text) in [
        ("map.yaml", REPLAN_MAP.to_string()),
        ("cam.yaml", CALIBRATION.to_string()),
        ("sim.yaml", format!("{sim}{SHARED}")),
        ("robot.yaml", format!("{robot}{SHARED}")),
    ] {
        std::fs::write(d.join(name), text).expect("write test file");
    }
    let deadline = Instant::now() + OVERALL_LIMIT;
    let mut sim = spawn(
        &["simulate", "sim.yaml", "--actuation-lag-s", "0.05"],
        d,
        "sim",
    );
    let mut robot = spawn(&["run", "robot.yaml", "--log", "run.mcap"], d, "robot");
    let (robot_ok, robot_out) = wait(&mut robot, deadline, "robot", d);
    println!("robot:\n{robot_out}");
    let pid = sim.0.id().to_string();
    let killed = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill");
    assert!(killed.success());
    let (sim_ok, sim_out) = wait(&mut sim, deadline, "sim", d);
    println!("simulator:\n{sim_out}");
    let robot_err = std::fs::read_to_string(d.join("robot.stderr")).unwrap_or_default();
    assert!(
        robot_ok && robot_out.contains("result: goal reached"),
        "robot:\n{robot_out}\n{robot_err}"
    );
    assert!(sim_ok, "simulator failed:\n{sim_out}");
    // The first plan took the north route (node 2); 301 was declared absent from frames alone
    // and the robot turned to the south route (node 5), which it then followed.
    assert!(
        robot_out.contains("plan: [8, 0, 1, 2, 3, 7, 9]"),
        "{robot_out}"
    );
    assert!(robot_out.contains("tag 301 declared absent"), "{robot_out}");
    assert!(robot_out.contains("adopted"), "{robot_out}");
    assert!(robot_out.contains("presence: 1 declared"), "{robot_out}");
    let reached = robot_out
        .lines()
        .find(|l| l.starts_with("plan: "))
        .and_then(|l| l.split("reached: ").nth(1))
        .unwrap_or_default()
        .to_string();
    assert!(
        reached.contains('5') && !reached.contains('2'),
        "reached {reached}"
    );
    let true_err = number_after(&sim_out, "true goal error");
    assert!(true_err < 0.4, "true goal error {true_err} m\n{sim_out}");
}
