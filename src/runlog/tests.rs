//! Run-log tests: full round trip of every topic, truncation at every byte, SIGKILL of a
//! writer in a child process, and clear errors for empty, foreign and truncated files.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use nalgebra::{Matrix2, Matrix3, Vector2};

use super::*;
use crate::geometry::pose;
use crate::sensors::{
    BodyPoseGoal, BodyTwist, DetectionReport, EstimateReport, Frame, HealthLevel, HealthReport,
    OdometryReading, PlanReport, VelocityCommand,
};
use crate::types::{OdometrySample, RangeBearing, Stamp};

fn ms(i: i64) -> Stamp {
    Stamp {
        nanos: i * 1_000_000,
    }
}

fn odo(i: i64) -> OdometryReading {
    OdometryReading {
        sample: OdometrySample {
            stamp: ms(i),
            odom_from_robot: pose(i as f64 * 0.01, -0.5, 0.001 * i as f64),
        },
        covariance_body: Matrix3::from_diagonal(&nalgebra::Vector3::new(0.01, 0.02, 0.003)),
        twist: Some(BodyTwist {
            linear_mps: 0.25,
            angular_radps: -0.1,
        }),
    }
}

fn metadata() -> RunMetadata {
    let mut m = RunMetadata::new("test-run", "brule");
    m.config_yaml = "planner: brule\n".into();
    m.map_yaml = "landmarks: []\n".into();
    m.present_tag_ids = vec![206];
    m.absent_tag_ids = vec![209];
    m.seeds = BTreeMap::from([("world".to_string(), 7u64)]);
    m.landmarks = vec![LandmarkInfo {
        tag_id: 206,
        x_m: 1.0,
        y_m: 2.0,
        present: true,
    }];
    m.goal_xy_m = Some([10.0, 0.0]);
    m.estimator = serde_json::json!({"num_cameras": 5});
    m
}

#[test]
fn every_topic_round_trips_through_a_closed_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let meta = metadata();
    let options = RunLogOptions {
        chunk_size_bytes: 2048,
        log_images: true,
        ..RunLogOptions::default()
    };
    let mut log = RunLog::create_with(&path, &meta, options).unwrap();
    let det = DetectionReport {
        observation: RangeBearing {
            stamp: ms(5),
            camera: 2,
            tag_id: 206,
            range_m: 3.0,
            bearing_rad: 0.2,
            covariance: Matrix2::new(0.01, 0.0, 0.0, 0.0004),
        },
        masked: true,
    };
    let est = EstimateReport {
        stamp: ms(6),
        map_from_robot: pose(1.0, 2.0, 0.3),
        covariance_body: Matrix3::new(0.1, 0.01, 0.0, 0.01, 0.2, 0.0, 0.0, 0.0, 0.05),
        map_from_odom: pose(0.5, -0.5, 0.1),
    };
    let plan = PlanReport {
        replan: None,
        stamp: ms(1),
        node_ids: vec![16, 0, 1, 6],
        map_from_waypoints: vec![
            pose(0.0, 0.0, 0.0),
            pose(1.0, 0.0, 1.5),
            pose(1.0, 2.0, 0.0),
            pose(3.0, 2.0, 0.0),
        ],
    };
    let cmd = VelocityCommand {
        stamp: ms(7),
        expires_at: ms(607),
        linear_mps: 0.25,
        angular_radps: 0.1,
    };
    log.log_plan(&plan, Some(0.3)).unwrap();
    for i in 0..200 {
        log.log_odometry(&odo(i)).unwrap();
    }
    log.log_detection(&det).unwrap();
    log.log_estimate(&est).unwrap();
    log.log_command(&cmd).unwrap();
    log.log_pose_goal(&BodyPoseGoal {
        stamp: ms(8),
        expires_at: ms(9),
        robot_from_goal: pose(1.0, 0.0, 0.0),
        precise: false,
    })
    .unwrap();
    let exec = ExecutorStateRecord {
        stamp: ms(9),
        state: "driving".into(),
        target_index: Some(2),
        plan_node_count: 4,
        distance_to_target_m: Some(1.5),
        heading_error_rad: None,
        detail: "toward node 1".into(),
    };
    log.log_executor_state(&exec).unwrap();
    let wd = WatchdogRecord {
        stamp: ms(10),
        source: "odometry".into(),
        kind: "stale".into(),
        age_s: Some(0.7),
        detail: "zero command".into(),
    };
    log.log_event(&wd).unwrap();
    log.log_health(&[HealthReport {
        stamp: ms(11),
        name: "watchdog".into(),
        level: HealthLevel::Warn,
        message: "odometry stale".into(),
    }])
    .unwrap();
    log.log_landmarks(
        ms(12),
        &[(206, Vector2::new(1.0, 2.0), Matrix2::identity() * 0.01)],
    )
    .unwrap();
    log.log_ground_truth(ms(13), &pose(1.1, 2.1, 0.31)).unwrap();
    let frame = Frame::mono8(ms(14), 1, 8, 4, 8, (0..32).collect()).unwrap();
    assert!(log.log_image(&frame).unwrap());
    let summary = log.close().unwrap();
    // As before, plus one `odom -> base_link` transform on /tf per odometry reading (200)
    // and the map's landmarks once, with the metadata.
    assert_eq!(summary.messages, 1 + 1 + 2 + 200 + 200 + 1 + 2 + 8);
    assert!(summary.bytes > 0);

    let data = read_run_log(&path).unwrap();
    assert_eq!(data.truncated, None);
    assert!(data.chunks > 1, "small chunks: {}", data.chunks);
    assert_eq!(data.metadata, meta);
    assert_eq!(data.odometry.len(), 200);
    for (i, r) in data.odometry.iter().enumerate() {
        let want = odo(i as i64);
        assert_eq!(r.sample.stamp, want.sample.stamp);
        assert!(
            (r.sample.odom_from_robot.translation.vector
                - want.sample.odom_from_robot.translation.vector)
                .norm()
                < 1e-12
        );
        assert!((r.covariance_body - want.covariance_body).norm() < 1e-15);
        assert_eq!(r.twist, want.twist);
    }
    assert_eq!(data.detections, vec![det]);
    assert_eq!(data.estimates.len(), 1);
    let e = &data.estimates[0];
    assert_eq!(e.stamp, est.stamp);
    assert!((e.covariance_body - est.covariance_body).norm() < 1e-15);
    assert!(
        (e.map_from_odom.translation.vector - est.map_from_odom.translation.vector).norm() < 1e-12
    );
    assert!((e.map_from_robot.rotation.angle() - 0.3).abs() < 1e-12);
    assert_eq!(data.plans.len(), 1);
    let p = &data.plans[0];
    assert_eq!(p.planner, "brule");
    assert_eq!(p.report.node_ids, plan.node_ids);
    assert_eq!(p.expected_uncertainty, 0.3);
    for (a, b) in p
        .report
        .map_from_waypoints
        .iter()
        .zip(&plan.map_from_waypoints)
    {
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!((a.rotation.angle() - b.rotation.angle()).abs() < 1e-12);
    }
    assert_eq!(data.commands.len(), 1);
    assert_eq!(data.commands[0].linear_mps, 0.25);
    assert_eq!(data.commands[0].angular_radps, 0.1);
    assert_eq!(data.executor, vec![exec]);
    assert_eq!(data.watchdog, vec![wd]);
    assert_eq!(data.ground_truth.len(), 1);
    assert_eq!(data.other_topics.get("/camera1/image_raw"), Some(&1));
    assert_eq!(data.other_topics.get(topics::DIAGNOSTICS), Some(&1));
    assert_eq!(data.other_topics.get(topics::MAP_LANDMARKS), Some(&1));
    assert!(data.invalid.is_empty());

    // The raw view carries the ROS type names.
    let raw = read_raw(&path).unwrap();
    assert_eq!(raw.profile, "ros2");
    let types: BTreeMap<String, String> = raw
        .messages
        .iter()
        .map(|m| (m.topic.clone(), m.schema_name.clone()))
        .collect();
    for (topic, ty) in topic_types() {
        if let Some(t) = types.get(topic) {
            assert_eq!(t, ty, "{topic}");
        }
    }
    assert!(raw.messages.iter().all(|m| m.message_encoding == "cdr"));
}

#[test]
fn images_are_not_logged_by_default() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut log = RunLog::create(&path, &metadata()).unwrap();
    let frame = Frame::mono8(ms(1), 0, 8, 4, 8, vec![0; 32]).unwrap();
    assert!(!log.log_image(&frame).unwrap());
    let s = log.close().unwrap();
    assert_eq!(s.messages, 2, "only the metadata and the mapped landmarks");
}

#[test]
fn nan_odometry_is_kept_out_of_the_typed_view_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut log = RunLog::create(&path, &metadata()).unwrap();
    log.log_odometry(&odo(1)).unwrap();
    let mut bad = odo(2);
    bad.sample.odom_from_robot.translation.vector.x = f64::NAN;
    log.log_odometry(&bad).unwrap();
    log.log_odometry(&odo(3)).unwrap();
    log.close().unwrap();
    let data = read_run_log(&path).unwrap();
    assert_eq!(data.odometry.len(), 2);
    assert_eq!(data.invalid.len(), 1);
    assert_eq!(data.invalid[0].0, topics::ODOMETRY);
}

#[test]
fn negative_stamps_are_an_error_not_a_wrap() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = RunLog::create(dir.path().join("r.mcap"), &metadata()).unwrap();
    let mut r = odo(0);
    r.sample.stamp = Stamp { nanos: -5 };
    assert!(matches!(
        log.log_odometry(&r),
        Err(RunLogError::NegativeStamp { nanos: -5, .. })
    ));
}

/// Cutting a closed log anywhere never panics and always yields a prefix of the messages, and
/// every complete chunk before the cut. Uncompressed: every byte; zstd: every 11th byte (a
/// zstd chunk costs ~150 us to open, every byte would take seconds).
#[test]
fn a_log_cut_at_any_byte_reads_back_a_prefix() {
    for (compress, step) in [(false, 1), (true, 11)] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("full.mcap");
        let options = RunLogOptions {
            chunk_size_bytes: 1500,
            compress,
            ..RunLogOptions::default()
        };
        let mut log = RunLog::create_with(&path, &metadata(), options).unwrap();
        for i in 0..24 {
            log.log_odometry(&odo(i)).unwrap();
        }
        log.close().unwrap();
        let full = std::fs::read(&path).unwrap();
        let full_raw = read_raw(&path).unwrap();
        let n_full = full_raw.messages.len();
        assert!(full_raw.chunks >= 4, "{} chunks", full_raw.chunks);
        let mut seen_counts = std::collections::BTreeSet::new();
        let cuts = (0..full.len())
            .step_by(step)
            .chain(full.len().saturating_sub(16)..full.len());
        for cut in cuts {
            match parse_raw(&full[..cut], &path) {
                Ok(raw) => {
                    assert!(
                        raw.truncated.is_some() || cut + 8 >= full.len(),
                        "cut {cut}"
                    );
                    assert!(raw.messages.len() <= n_full);
                    assert_eq!(
                        raw.messages[..],
                        full_raw.messages[..raw.messages.len()],
                        "cut {cut}"
                    );
                    seen_counts.insert(raw.messages.len());
                }
                Err(RunLogError::Empty { .. }) => assert_eq!(cut, 0),
                Err(RunLogError::NotMcap { .. }) => assert!(cut < 8, "cut {cut}"),
                Err(RunLogError::Truncated { .. }) => {}
                Err(e) => panic!("cut {cut}: unexpected error {e}"),
            }
        }
        // Counts grow chunk by chunk: at least one distinct count per chunk boundary.
        assert!(seen_counts.len() >= full_raw.chunks, "{seen_counts:?}");
        assert!(seen_counts.contains(&n_full));
    }
}

#[test]
fn empty_foreign_and_header_only_files_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let e = read_run_log(&empty).unwrap_err();
    assert!(matches!(e, RunLogError::Empty { .. }));
    assert!(e.to_string().contains("empty.mcap"), "{e}");

    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, b"this is a text file, not a log\n").unwrap();
    let e = read_run_log(&text).unwrap_err();
    assert!(matches!(e, RunLogError::NotMcap { .. }), "{e}");
    assert!(e.to_string().contains("not an MCAP file"), "{e}");

    let header_cut = dir.path().join("cut.mcap");
    std::fs::write(&header_cut, mcap::MAGIC).unwrap();
    let e = read_run_log(&header_cut).unwrap_err();
    assert!(matches!(e, RunLogError::Truncated { .. }), "{e}");

    let missing = dir.path().join("missing.mcap");
    assert!(matches!(
        read_run_log(&missing).unwrap_err(),
        RunLogError::Io { .. }
    ));
}

#[test]
fn a_valid_mcap_from_elsewhere_is_not_a_run_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("foreign.mcap");
    {
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .create(file)
            .unwrap();
        let sid = w
            .add_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
            .unwrap();
        let cid = w
            .add_channel(sid, "/chatter", "cdr", &BTreeMap::new())
            .unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: cid,
                sequence: 0,
                log_time: 1,
                publish_time: 1,
            },
            &[0, 1, 0, 0, 1, 0, 0, 0, 0],
        )
        .unwrap();
        w.finish().unwrap();
    }
    let raw = read_raw(&path).unwrap();
    assert_eq!(raw.messages.len(), 1);
    let e = read_run_log(&path).unwrap_err();
    assert!(matches!(e, RunLogError::NotRunLog { .. }), "{e}");
    assert!(e.to_string().contains("brule_run"), "{e}");
}

const CHILD_ENV: &str = "BRULE_RUNLOG_SIGKILL_CHILD";

/// Not a test on its own: the body of the child process of
/// [`a_writer_killed_with_sigkill_leaves_every_flushed_message`]. It writes odometry forever,
/// flushing every 50 messages and printing how many are flushed.
#[test]
#[ignore = "child process of a_writer_killed_with_sigkill_leaves_every_flushed_message"]
fn sigkill_child_writer() {
    let Ok(path) = std::env::var(CHILD_ENV) else {
        return;
    };
    let options = RunLogOptions {
        chunk_size_bytes: 4096,
        flush_interval_s: 3600.0,
        ..RunLogOptions::default()
    };
    let mut log = RunLog::create_with(&path, &metadata(), options).unwrap();
    let mut out = std::io::stdout();
    for i in 0..10_000_000i64 {
        log.log_odometry(&odo(i)).unwrap();
        if (i + 1) % 50 == 0 {
            log.flush().unwrap();
            writeln!(out, "flushed {}", i + 1).unwrap();
            out.flush().unwrap();
        }
    }
}

#[test]
fn a_writer_killed_with_sigkill_leaves_every_flushed_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new(exe)
        .args([
            "--exact",
            "runlog::tests::sigkill_child_writer",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut flushed = 0u64;
    let deadline = Instant::now() + Duration::from_secs(20);
    for line in BufReader::new(stdout).lines() {
        let Ok(line) = line else { break };
        if let Some(n) = line.strip_prefix("flushed ") {
            flushed = n.trim().parse().unwrap();
            if flushed >= 2000 || Instant::now() > deadline {
                break;
            }
        }
    }
    child.kill().unwrap(); // SIGKILL on Unix
    let status = child.wait().unwrap();
    assert!(!status.success(), "child was killed, not finished");
    assert!(
        flushed >= 2000,
        "child reported only {flushed} flushed messages"
    );

    let data = read_run_log(&path).unwrap();
    assert!(data.truncated.is_some(), "a killed writer leaves no footer");
    let n = data.odometry.len() as u64;
    assert!(n >= flushed, "read {n} < {flushed} reported flushed");
    for (i, r) in data.odometry.iter().enumerate() {
        let want = odo(i as i64);
        assert_eq!(r.sample.stamp, want.sample.stamp, "message {i}");
        assert_eq!(
            r.sample.odom_from_robot.translation.vector,
            want.sample.odom_from_robot.translation.vector,
            "message {i}"
        );
    }
    assert_eq!(data.metadata, metadata());
}

/// The Python interpreter that has `rosbags`, if any: `$BRULE_ROSBAGS_PYTHON`, the venv
/// `target/pyvenv` (what `.ci/test` makes), `target/rosbags-venv`, or `python3`.
pub(crate) fn python_with_rosbags() -> Result<std::path::PathBuf, crate::ros::peers::NoPython> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    crate::ros::peers::python_with(
        "rosbags.highlevel",
        "BRULE_ROSBAGS_PYTHON",
        &[
            root.join("target/pyvenv/bin/python"),
            root.join("target/rosbags-venv/bin/python"),
            "python3".into(),
        ],
    )
}

/// Python `rosbags` opens a run log as a bare MCAP and decodes every topic (ours included)
/// from the embedded schemas, with the values we wrote.
#[test]
fn rosbags_decodes_every_topic_from_the_embedded_schemas() {
    let python = match python_with_rosbags() {
        Ok(p) => p,
        Err(reason) => {
            crate::ros::peers::skip_test(
                "rosbags_decodes_every_topic_from_the_embedded_schemas",
                &reason.to_string(),
            );
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut log = RunLog::create_with(
        &path,
        &metadata(),
        RunLogOptions {
            log_images: true,
            chunk_size_bytes: 4096,
            ..RunLogOptions::default()
        },
    )
    .unwrap();
    for i in 0..30 {
        log.log_odometry(&odo(i)).unwrap();
    }
    log.log_detection(&DetectionReport {
        observation: RangeBearing {
            stamp: ms(40),
            camera: 4,
            tag_id: 209,
            range_m: 2.75,
            bearing_rad: -0.5,
            covariance: Matrix2::new(0.01, 0.0, 0.0, 0.0004),
        },
        masked: true,
    })
    .unwrap();
    log.log_estimate(&EstimateReport {
        stamp: ms(41),
        map_from_robot: pose(1.0, 2.0, 0.3),
        covariance_body: Matrix3::identity() * 0.5,
        map_from_odom: pose(0.25, 0.0, 0.0),
    })
    .unwrap();
    log.log_plan(
        &PlanReport {
            replan: None,
            stamp: ms(42),
            node_ids: vec![16, 0, 5],
            map_from_waypoints: vec![
                pose(0.0, 0.0, 0.0),
                pose(1.0, 0.0, 0.0),
                pose(2.0, 1.0, 0.5),
            ],
        },
        Some(0.5),
    )
    .unwrap();
    log.log_command(&VelocityCommand {
        stamp: ms(43),
        expires_at: ms(643),
        linear_mps: 0.2,
        angular_radps: -0.3,
    })
    .unwrap();
    log.log_executor_state(&ExecutorStateRecord {
        stamp: ms(44),
        state: "turning".into(),
        target_index: Some(1),
        plan_node_count: 3,
        distance_to_target_m: Some(1.0),
        heading_error_rad: Some(0.2),
        detail: String::new(),
    })
    .unwrap();
    log.log_event(&WatchdogRecord {
        stamp: ms(45),
        source: "camera".into(),
        kind: "stale".into(),
        age_s: Some(1.5),
        detail: "blackout".into(),
    })
    .unwrap();
    log.log_health(&[HealthReport {
        stamp: ms(46),
        name: "executor".into(),
        level: HealthLevel::Error,
        message: "held".into(),
    }])
    .unwrap();
    log.log_landmarks(
        ms(47),
        &[(206, Vector2::new(1.0, 2.0), Matrix2::identity())],
    )
    .unwrap();
    log.log_ground_truth(ms(48), &pose(1.0, 2.0, 0.3)).unwrap();
    log.log_image(&Frame::mono8(ms(49), 0, 4, 2, 4, vec![9, 8, 7, 6, 5, 4, 3, 2]).unwrap())
        .unwrap();
    let summary = log.close().unwrap();

    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scripts/rosbags_dump.py");
    let out = Command::new(&python)
        .arg(&script)
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rosbags failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(
        lines.len() as u64,
        summary.messages,
        "rosbags saw every message"
    );
    let by_topic = |topic: &str| -> Vec<&serde_json::Value> {
        lines
            .iter()
            .filter(|l| l["topic"] == topic)
            .map(|l| &l["msg"])
            .collect()
    };
    let odom = by_topic(topics::ODOMETRY);
    assert_eq!(odom.len(), 30);
    assert_eq!(odom[7]["pose"]["pose"]["position"]["x"], 0.07);
    assert_eq!(odom[7]["pose"]["covariance"][35], 0.003);
    assert_eq!(odom[7]["child_frame_id"], "base_link");
    assert_eq!(odom[7]["header"]["stamp"]["nanosec"], 7_000_000);
    let det = by_topic(topics::DETECTIONS)[0];
    assert_eq!(det["tag_id"], 209);
    assert_eq!(det["camera_index"], 4);
    assert_eq!(det["range_m"], 2.75);
    assert_eq!(det["masked"], true);
    assert_eq!(det["covariance"][3], 0.0004);
    let est = by_topic(topics::ESTIMATE)[0];
    assert_eq!(est["pose"]["covariance"][0], 0.5);
    assert_eq!(est["header"]["frame_id"], "map");
    let map_odom = by_topic(topics::TF)
        .into_iter()
        .find(|m| m["transforms"][0]["header"]["frame_id"] == "map")
        .expect("map -> odom on /tf");
    assert_eq!(map_odom["transforms"][0]["child_frame_id"], "odom");
    assert_eq!(
        map_odom["transforms"][0]["transform"]["translation"]["x"],
        0.25
    );
    assert_eq!(
        by_topic(topics::PLAN_PATH)[0]["poses"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    let info = by_topic(topics::PLAN_INFO)[0];
    assert_eq!(info["node_ids"], serde_json::json!([16, 0, 5]));
    assert_eq!(info["waypoints"][2]["y"], 1.0);
    assert_eq!(info["planner"], "brule");
    assert_eq!(by_topic(topics::COMMAND)[0]["twist"]["angular"]["z"], -0.3);
    assert_eq!(by_topic(topics::EXECUTOR)[0]["state"], "turning");
    assert_eq!(by_topic(topics::EXECUTOR)[0]["target_index"], 1);
    assert_eq!(by_topic(topics::WATCHDOG)[0]["age_s"], 1.5);
    assert_eq!(by_topic(topics::DIAGNOSTICS)[0]["status"][0]["level"], 2);
    assert_eq!(
        by_topic(topics::LANDMARKS)[0]["tag_ids"],
        serde_json::json!([206])
    );
    assert_eq!(
        by_topic(topics::GROUND_TRUTH)[0]["pose"]["position"]["y"],
        2.0
    );
    let img = by_topic("/camera0/image_raw")[0];
    assert_eq!(img["data"], serde_json::json!([9, 8, 7, 6, 5, 4, 3, 2]));
    assert_eq!(img["encoding"], "mono8");
    let meta: RunMetadata =
        serde_json::from_str(by_topic(topics::RUN_METADATA)[0]["data"].as_str().unwrap()).unwrap();
    assert_eq!(meta, metadata());
    let types: std::collections::BTreeSet<&str> =
        lines.iter().map(|l| l["type"].as_str().unwrap()).collect();
    assert!(types.contains("brule_msgs/msg/TagDetection"), "{types:?}");
}

#[test]
fn a_message_of_another_type_on_one_of_our_topics_is_refused() {
    use crate::msgs::std_msgs::StringMsg;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut log = RunLog::create(&path, &metadata()).unwrap();
    let text = StringMsg { data: "x".into() };
    let err = log.write(topics::ODOMETRY, ms(1), &text).unwrap_err();
    assert!(
        matches!(
            err,
            RunLogError::WrongMessageType {
                expected: "nav_msgs/msg/Odometry",
                got: "std_msgs/msg/String",
                ..
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("/odom carries nav_msgs/msg/Odometry"),
        "{err}"
    );
    let err = log.write(&topics::image(3), ms(1), &text).unwrap_err();
    assert!(err.to_string().contains("sensor_msgs/msg/Image"), "{err}");
    // A topic of the user's own takes any type, and the log stays usable.
    log.write("/my/notes", ms(2), &text).unwrap();
    log.write(topics::REPLAN, ms(3), &text).unwrap();
    log.close().unwrap();
    let data = read_run_log(&path).unwrap();
    assert_eq!(data.replan_notes.len(), 1);
    assert_eq!(data.other_topics.get("/my/notes"), Some(&1));
}

#[test]
fn every_topic_of_the_table_is_listed_once_with_a_ros_type_name() {
    let listed = topic_types();
    assert_eq!(listed.len(), topics::TABLE.len());
    let mut names: Vec<&str> = listed.iter().map(|(t, _)| *t).collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), listed.len(), "a topic listed twice");
    for (topic, ty) in listed {
        assert!(topic.starts_with('/'), "{topic}");
        assert_eq!(ty.split('/').nth(1), Some("msg"), "{topic}: {ty}");
        assert_eq!(topics::message_type(topic), Some(ty));
    }
    assert_eq!(
        topics::message_type("/camera0/image_raw"),
        Some("sensor_msgs/msg/Image")
    );
    assert_eq!(topics::message_type("/cameraX/image_raw"), None);
    assert_eq!(topics::message_type("/my/notes"), None);
}
