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

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{Proc, number_after, slowdown, stderr_files, stderr_of, wait};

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
  watchdog: {max_odometry_age_s: ODOMETRY_AGE, max_estimate_age_s: ODOMETRY_AGE, max_camera_age_s: CAMERA_AGE,
             abort_after_s: ABORT_AFTER}
  progress: {movement_time_allowance_s: PROGRESS}
ros: {domain_id: DOMAIN, startup_timeout_s: STARTUP, odom_topic: /hil/odom, cmd_vel_topic: /hil/cmd_vel}
"#;

/// [`ROBOT`] on DDS domain `domain`, its wall-clock deadlines (input ages, start-up, progress,
/// abort) multiplied by [`slowdown`]: under qemu-user the two emulated processes run 10-30
/// times slower than native, and a deadline of the robot's config would measure the emulator.
fn robot_yaml(domain: &str) -> String {
    let k = slowdown();
    ROBOT
        .replace("DOMAIN", domain)
        .replace("ODOMETRY_AGE", &(0.5 * k).to_string())
        .replace("CAMERA_AGE", &(2.0 * k).to_string())
        .replace("ABORT_AFTER", &(20.0 * k).to_string())
        .replace("PROGRESS", &(10.0 * k).to_string())
        .replace("STARTUP", &(30.0 * k).to_string())
}

/// Safety net only: a healthy run takes ~10 s (start-up, 1.2 m at 0.4 m/s, settling), times
/// [`slowdown`].
fn overall_limit() -> Duration {
    Duration::from_secs_f64(180.0 * slowdown())
}

fn spawn(args: &[&str], dir: &Path, name: &str) -> Proc {
    spawn_command(Command::new(env!("CARGO_BIN_EXE_brule")), args, dir, name)
}

/// The x86_64 system's dynamic loader, to start `brule` through it the way the Xavier bundle
/// starts its binary (`lib/ld-linux-aarch64.so.1 --library-path lib bin/brule-jazzy`); `None`
/// elsewhere (under qemu the test launcher of `.ci/aarch64` is the bundle's way).
fn system_loader() -> Option<&'static Path> {
    let loader = Path::new("/lib64/ld-linux-x86-64.so.2");
    (cfg!(target_arch = "x86_64") && loader.is_file()).then_some(loader)
}

/// `brule` started through `loader`; with `launcher_says`, `BRULE_EXE` names the binary, as
/// the bundle's `brule` script does.
fn through_loader(loader: &Path, launcher_says: bool) -> Command {
    let mut cmd = Command::new(loader);
    cmd.arg(env!("CARGO_BIN_EXE_brule"));
    if launcher_says {
        cmd.env("BRULE_EXE", env!("CARGO_BIN_EXE_brule"));
    } else {
        cmd.env_remove("BRULE_EXE");
    }
    cmd
}

fn spawn_command(mut command: Command, args: &[&str], dir: &Path, name: &str) -> Proc {
    let stderr = std::fs::File::create(dir.join(format!("{name}.stderr"))).expect("stderr file");
    Proc(
        command
            .args(args)
            .current_dir(dir)
            .env("RUST_LOG", "info,rustdds=off,ros2_client=warn")
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start brule {args:?}: {e}")),
    )
}

/// One HIL pair (or trial) at a time: the overload test below keeps every core busy, which
/// another pair beside it would feel, and the pairs would load the overload test further.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Writes the test map, the camera calibration and the simulator's and the robot's configs on
/// DDS domain `domain` into `d` (`sim.yaml`, `robot.yaml`).
fn write_pair(d: &Path, domain: &str) {
    for (name, text) in [
        ("map.yaml", MAP.to_string()),
        ("cam.yaml", CALIBRATION.to_string()),
        (
            "sim.yaml",
            format!("{}{SHARED}", SIM.replace("DOMAIN", domain)),
        ),
        ("robot.yaml", format!("{}{SHARED}", robot_yaml(domain))),
    ] {
        std::fs::write(d.join(name), text).expect("write test file");
    }
}

/// `brule simulate` and `brule run` on the test map over DDS domain `domain`; checks that the
/// robot reached the goal and the simulator agrees, returns (robot stdout, simulator stdout).
fn drive_pair(domain: u16, d: &Path) -> (String, String) {
    let domain = domain.to_string();
    write_pair(d, &domain);
    let deadline = Instant::now() + overall_limit();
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
    let sim_err = stderr_of(d, "sim");
    let robot_err = stderr_of(d, "robot");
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
    (robot_out, sim_out)
}

#[test]
fn simulator_and_robot_processes_reach_the_goal_over_dds() {
    if !brule::ros::peers::in_private_netns("simulator_and_robot_processes_reach_the_goal_over_dds")
    {
        return;
    }
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let (robot_out, sim_out) = drive_pair(DOMAIN, d);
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

/// Issue 24: with every core kept busy (one more spinning thread than there are cores, at
/// normal priority, as another program would), the control path of `brule run` keeps its
/// rates: the robot reaches the goal and the watchdog never trips, while detection may shed
/// frames (counted).
#[test]
fn under_cpu_overload_the_control_path_stays_fresh() {
    if !brule::ros::peers::in_private_netns("under_cpu_overload_the_control_path_stays_fresh") {
        return;
    }
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let spinners: Vec<_> = (0..=cores)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let outcome = std::panic::catch_unwind(|| drive_pair(DOMAIN + 7, d));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for s in spinners {
        s.join().expect("spinner");
    }
    let (robot_out, _) = outcome.unwrap_or_else(|p| std::panic::resume_unwind(p));
    let trips = number_after(&robot_out, "held by the watchdog, ");
    assert_eq!(trips, 0.0, "the watchdog tripped under load:\n{robot_out}");
    // Detection went on, perhaps shedding frames: the tag ahead was still seen.
    let detections = number_after(&robot_out, "detections:");
    assert!(detections >= 1.0, "{detections} detections\n{robot_out}");
}

/// Runs `brule` with `args` in `dir` to the end (bounded by [`overall_limit`]); its status,
/// stdout and stderr.
fn brule(args: &[&str], dir: &Path, name: &str) -> (bool, String, String) {
    finish(spawn(args, dir, name), dir, name)
}

/// Waits for `p` (stdout and stderr as in [`spawn`]) and returns what [`brule`] returns.
fn finish(mut p: Proc, dir: &Path, name: &str) -> (bool, String, String) {
    let (ok, out) = wait(&mut p, Instant::now() + overall_limit(), name, dir);
    let err = stderr_of(dir, name);
    (ok, out, err)
}

/// The rows of a CSV file as (header, rows of cells).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>());
    let header = lines.next().expect("a header");
    (header, lines.collect())
}

/// Every topic the README documents for a run log is there with sensible content: odometry,
/// TF, estimate, plan (both), commands, detections, executor, watchdog (armed at the start),
/// `/diagnostics` (the three statuses, counts that moved), the landmark estimates and the
/// mapped landmarks (the map's three tags), the true pose, the metadata.
fn check_documented_topics(log: &Path) {
    use brule::msgs::brule_msgs::{LandmarkArray, WatchdogEvent};
    use brule::msgs::decode_cdr;
    use brule::msgs::diagnostic_msgs::DiagnosticArray;
    let raw = brule::runlog::read_raw(log).unwrap_or_else(|e| panic!("{}: {e}", log.display()));
    let on = |topic: &str| -> Vec<&brule::runlog::LoggedMessage> {
        raw.messages.iter().filter(|m| m.topic == topic).collect()
    };
    for topic in [
        "/odom",
        "/tf",
        "/estimate",
        "/plan",
        "/brule/plan",
        "/cmd_vel",
        "/brule/detections",
        "/brule/executor",
        "/brule/ground_truth",
        "/brule/run_metadata",
    ] {
        assert!(!on(topic).is_empty(), "{}: no {topic}", log.display());
    }
    let armed: Vec<WatchdogEvent> = on("/brule/watchdog")
        .iter()
        .map(|m| decode_cdr(&m.data).unwrap())
        .collect();
    assert!(
        armed.iter().any(|w| w.kind == "armed"),
        "{}: {armed:?}",
        log.display()
    );
    let diags: Vec<DiagnosticArray> = on("/diagnostics")
        .iter()
        .map(|m| decode_cdr(&m.data).unwrap())
        .collect();
    assert!(
        diags.len() >= 2,
        "{}: {} /diagnostics",
        log.display(),
        diags.len()
    );
    let last = diags.last().unwrap();
    let names: Vec<&str> = last.status.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        ["brule/watchdog", "brule/estimator", "brule/detector"]
    );
    let value = |status: usize, key: &str| -> u64 {
        last.status[status]
            .values
            .iter()
            .find(|v| v.key == key)
            .and_then(|v| v.value.parse().ok())
            .unwrap_or_else(|| panic!("no {key} in {:?}", last.status[status]))
    };
    assert!(value(1, "odometry_received") > 10 && value(1, "estimates") > 10);
    assert!(value(2, "detections") >= 1);
    let mapped: Vec<LandmarkArray> = on("/brule/map_landmarks")
        .iter()
        .map(|m| decode_cdr(&m.data).unwrap())
        .collect();
    assert_eq!(mapped.len(), 1, "{}", log.display());
    assert_eq!(mapped[0].tag_ids, vec![1, 2, 3]);
    assert_eq!(mapped[0].x_m, vec![0.5, 1.0, 2.3]);
    let estimated: Vec<LandmarkArray> = on("/brule/landmarks")
        .iter()
        .map(|m| decode_cdr(&m.data).unwrap())
        .collect();
    let l = estimated
        .last()
        .unwrap_or_else(|| panic!("{}: no landmarks", log.display()));
    assert_eq!(l.header.frame_id, "map");
    let i = l
        .tag_ids
        .iter()
        .position(|&t| t == 3)
        .expect("tag 3 estimated");
    assert!(
        (l.x_m[i] - 2.3).abs() < 0.3 && l.y_m[i].abs() < 0.3,
        "tag 3 at ({}, {})",
        l.x_m[i],
        l.y_m[i]
    );
    assert!(l.covariance[3 * i] > 0.0, "a positive variance");
}

/// `brule trial --hil` on the two-process pair: two runs, each a `brule simulate` process and
/// the robot stack over DDS, logged and analysed as the in-process trial of the same config:
/// runs.csv has the in-process trial's columns and a true goal error per run (the truth came
/// from the simulator through DDS into the robot's log). The logs of both trials carry every
/// topic the README documents. Measured on the shared 2-core machine (other builds running,
/// load average ~8): 10-12 s for both trials, 3.2 s of run per HIL run.
#[test]
fn hil_trial_writes_the_in_process_trials_tables_with_the_true_goal_error() {
    if !brule::ros::peers::in_private_netns(
        "hil_trial_writes_the_in_process_trials_tables_with_the_true_goal_error",
    ) {
        return;
    }
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let domain = (DOMAIN + 1).to_string();
    write_pair(d, &domain);
    let started = Instant::now();
    let (ok, out, err) = brule(
        &[
            "trial",
            "sim.yaml",
            "--planners",
            "brule",
            "--runs",
            "1",
            "--out",
            "inproc",
            "--quiet",
        ],
        d,
        "inproc",
    );
    assert!(ok, "in-process trial:\n{out}\n{err}");
    let hil_args = [
        "trial",
        "sim.yaml",
        "--hil",
        "robot.yaml",
        "--planners",
        "brule",
        "--runs",
        "2",
        "--out",
        "hil",
        "--quiet",
    ];
    // On x86_64 the trial is started the way the Xavier bundle starts brule: through the
    // dynamic loader, so that its own executable is the loader. Without the launcher's word
    // (BRULE_EXE) it cannot start the simulator and says so before any run.
    let (ok, out, err) = match system_loader() {
        Some(loader) => {
            let (ok, _, err) = finish(
                spawn_command(through_loader(loader, false), &hil_args, d, "hil-loader"),
                d,
                "hil-loader",
            );
            assert!(!ok && err.contains("BRULE_EXE"), "{err}");
            assert!(!d.join("hil/logs").exists(), "nothing was run");
            finish(
                spawn_command(through_loader(loader, true), &hil_args, d, "hil"),
                d,
                "hil",
            )
        }
        None => brule(&hil_args, d, "hil"),
    };
    println!(
        "HIL trial ({:.1} s for both trials):\n{out}",
        started.elapsed().as_secs_f64()
    );
    if !ok {
        let sim_err = stderr_files(&d.join("hil/hil"));
        panic!("HIL trial:\n{out}\n{err}\nsimulators:\n{sim_err}");
    }
    let (inproc_header, _) = read_csv(&d.join("inproc/analysis/runs.csv"));
    let (header, rows) = read_csv(&d.join("hil/analysis/runs.csv"));
    assert_eq!(header, inproc_header, "the same columns");
    assert_eq!(rows.len(), 2, "{rows:?}");
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    for row in &rows {
        let true_err: f64 = row[col("goal_error_true_m")]
            .parse()
            .unwrap_or_else(|_| panic!("no true goal error in {row:?}"));
        assert!(true_err < 0.3, "true goal error {true_err} m");
        assert_eq!(row[col("final_state")], "succeeded", "{row:?}");
    }
    for f in ["analysis.json", "summary.md", "planners.csv"] {
        assert!(d.join("hil/analysis").join(f).is_file(), "{f}");
    }
    // The simulator's per-run config is kept, to repeat a run by hand.
    assert!(d.join("hil/hil/brule-draw0-r0-sim.yaml").is_file());
    // The documented topics, in a simulated run's log and in a ROS (HIL) run's log.
    check_documented_topics(&d.join("inproc/logs/brule-draw0-r0"));
    check_documented_topics(&d.join("hil/logs/brule-draw1-r1"));
}

/// `brule soak` on the test map for 20 s: the robot patrols between the start and the goal
/// over DDS (at least two legs, so it turned back at the goal), the vitals CSV has a row per
/// half second with the DDS gauges, and the verdict, the plot and the run log are written.
/// Whether every target is met depends on the machine's load (the control-lateness target on
/// a busy CI machine), so the test holds the exit status to the verdict it wrote, not to a
/// pass. The hour-long soak is in EXPERIMENTS.md.
#[test]
fn a_short_soak_patrols_over_dds_and_writes_its_vitals_verdict_and_plot() {
    if !brule::ros::peers::in_private_netns(
        "a_short_soak_patrols_over_dds_and_writes_its_vitals_verdict_and_plot",
    ) {
        return;
    }
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let domain = (DOMAIN + 3).to_string();
    write_pair(d, &domain);
    let args = [
        "soak",
        "sim.yaml",
        "--robot",
        "robot.yaml",
        "--duration-s",
        "20",
        "--sample-s",
        "0.5",
        "--out",
        "soak",
    ];
    let (ok, out, err) = brule(&args, d, "soak");
    println!("{out}");
    let md = std::fs::read_to_string(d.join("soak/soak.md"))
        .unwrap_or_else(|e| panic!("no soak.md ({e}):\n{out}\n{err}"));
    let legs = number_after(&out, "patrol: ");
    assert!(legs >= 2.0, "it never turned back:\n{out}");
    assert!(out.contains("result: goal reached"), "{out}\n{err}");
    assert_eq!(
        ok,
        md.contains("every target met"),
        "exit status against the verdict:\n{md}\n{err}"
    );
    assert_eq!(
        md.matches("| yes |").count() + md.matches("| **no** |").count(),
        5,
        "{md}"
    );
    let csv = std::fs::read_to_string(d.join("soak/vitals.csv")).expect("vitals.csv");
    let header = csv.lines().next().expect("header");
    for column in [
        "rss_kib",
        "control_max_gap_s",
        "estimation_queue",
        "odometry_dds_lost",
        "camera_dds_lost_0",
    ] {
        assert!(
            header.split(',').any(|c| c == column),
            "{column} in {header}"
        );
    }
    let rows = csv.lines().count() - 1;
    // 20 s of patrol and the last leg at 2 rows a second (a stalled sampler writes fewer).
    assert!(
        (30..=400).contains(&rows),
        "{rows} rows for 20 s or more at 0.5 s:\n{csv}"
    );
    let png = std::fs::read(d.join("soak/soak.png")).expect("soak.png");
    assert_eq!(&png[1..4], b"PNG");
    assert!(out.contains("run log: "), "a run log:\n{out}");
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
fn over_dds_the_robot_finds_the_north_tag_absent_and_replans() {
    if !brule::ros::peers::in_private_netns(
        "over_dds_the_robot_finds_the_north_tag_absent_and_replans",
    ) {
        return;
    }
    let _one = one_at_a_time();
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let domain = (DOMAIN + 2).to_string();
    let sim = SIM
        .replace("DOMAIN", &domain)
        .replace("{kind: all_present}", "{kind: given, present_ids: [302]}");
    let robot = format!(
        "{}planner: {{replan_on_observation: true}}\n",
        robot_yaml(&domain)
    );
    for (name, text) in [
        ("map.yaml", REPLAN_MAP.to_string()),
        ("cam.yaml", CALIBRATION.to_string()),
        ("sim.yaml", format!("{sim}{SHARED}")),
        ("robot.yaml", format!("{robot}{SHARED}")),
    ] {
        std::fs::write(d.join(name), text).expect("write test file");
    }
    let deadline = Instant::now() + overall_limit();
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
    let robot_err = stderr_of(d, "robot");
    assert!(
        robot_ok && robot_out.contains("result: goal reached"),
        "robot:\n{robot_out}\n{robot_err}"
    );
    assert!(sim_ok, "simulator failed:\n{sim_out}");
    // The first plan takes the north route (node 2); 301 is declared absent from what the
    // camera did not see.
    assert!(
        robot_out.contains("plan: [8, 0, 1, 2, 3, 7, 9]"),
        "{robot_out}"
    );
    assert!(robot_out.contains("tag 301 declared absent"), "{robot_out}");
    assert!(
        robot_out.contains("replan 1 adopted") || robot_out.contains("replan 1 declined"),
        "{robot_out}"
    );
    assert!(robot_out.contains("presence: 1 declared"), "{robot_out}");
    // Which route follows depends on where the robot is when the evidence suffices: since
    // evidence is counted once per look (0.5 m or 10 degrees apart, not once per frame), the
    // declaration needs three distinct viewpoints, and over DDS in real time they may come
    // only once the robot is on the north route, and then going back south is no better than
    // carrying on (the replan is declined). Either way it must be judged against carrying on.
    assert!(robot_out.contains("for carrying on"), "{robot_out}");
    assert!(
        robot_out.contains("looks in view without it"),
        "{robot_out}"
    );
    let true_err = number_after(&sim_out, "true goal error");
    assert!(true_err < 0.4, "true goal error {true_err} m\n{sim_out}");
}
