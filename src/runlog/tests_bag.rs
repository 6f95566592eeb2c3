//! Tests of the ROS conventions and the rosbag2 layout of run logs: covariance frames, TF,
//! the metadata stamp, the bag directory with `metadata.yaml`, channel QoS, and a third-party
//! reader (`rosbags`) opening a log as a bag.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use nalgebra::{Matrix3, Vector3};

use super::bag::{BagMetadataFile, METADATA_FILE, OfferedQos, offered_qos};
use super::*;
use crate::geometry::{heading, pose};
use crate::msgs::convert::planar_from_covariance36;
use crate::msgs::decode_cdr;
use crate::msgs::geometry_msgs::PoseWithCovarianceStamped;
use crate::msgs::nav_msgs::Odometry;
use crate::msgs::tf2_msgs::TfMessage;
use crate::sensors::{BodyTwist, EstimateReport, OdometryReading, PlanReport};
use crate::types::{OdometrySample, Stamp};

/// A wall-clock stamp (2026), where a stamp-0 message would sit 56 years earlier.
const T0: i64 = 1_781_000_000_000_000_000;

fn at(ms: i64) -> Stamp {
    Stamp {
        nanos: T0 + ms * 1_000_000,
    }
}

fn odometry(ms: i64, yaw: f64) -> OdometryReading {
    OdometryReading {
        sample: OdometrySample {
            stamp: at(ms),
            odom_from_robot: pose(0.01 * ms as f64, 0.5, yaw),
        },
        covariance_body: Matrix3::from_diagonal(&Vector3::new(4.0, 1.0, 0.5)),
        twist: Some(BodyTwist {
            linear_mps: 0.3,
            angular_radps: 0.0,
        }),
    }
}

fn estimate(ms: i64, yaw: f64) -> EstimateReport {
    EstimateReport {
        stamp: at(ms),
        map_from_robot: pose(1.0, 2.0, yaw),
        covariance_body: Matrix3::new(4.0, 0.5, 0.1, 0.5, 1.0, -0.2, 0.1, -0.2, 0.5),
        map_from_odom: pose(0.25, -0.5, 0.1),
    }
}

fn plan(ms: i64) -> PlanReport {
    PlanReport {
        replan: None,
        stamp: at(ms),
        node_ids: vec![3, 1],
        map_from_waypoints: vec![pose(0.0, 0.0, 0.0), pose(1.0, 1.0, 0.0)],
    }
}

fn write_bag(given: &Path) -> LogSummary {
    let mut meta = RunMetadata::new("bag-run", "brule");
    meta.landmarks = vec![crate::runlog::LandmarkInfo {
        tag_id: 7,
        x_m: 1.0,
        y_m: 2.0,
        present: true,
    }];
    let mut log = RunLog::create_with(
        given,
        &meta,
        RunLogOptions {
            rosbag2: true,
            ..RunLogOptions::default()
        },
    )
    .unwrap();
    for i in 0..10 {
        log.log_odometry(&odometry(10 * i, 0.1 * i as f64)).unwrap();
    }
    log.log_estimate(&estimate(35, std::f64::consts::FRAC_PI_2))
        .unwrap();
    log.log_plan(&plan(36), None).unwrap();
    log.close().unwrap()
}

#[test]
fn the_log_path_names_a_bag_directory_that_every_spelling_reads() {
    let dir = tempfile::tempdir().unwrap();
    let given = dir.path().join("run.mcap");
    let summary = write_bag(&given);
    let bag = dir.path().join("run");
    assert_eq!(summary.bag_dir.as_deref(), Some(bag.as_path()));
    assert_eq!(summary.path, bag.join("run_0.mcap"));
    assert!(bag.join(METADATA_FILE).is_file());
    let want = read_run_log(&given).unwrap();
    assert_eq!(want.odometry.len(), 10);
    for spelling in [bag.clone(), bag.join("run_0.mcap"), dir.path().join("run")] {
        let got = read_run_log(&spelling).unwrap();
        assert_eq!(got.odometry, want.odometry, "{}", spelling.display());
        assert_eq!(got.estimates, want.estimates, "{}", spelling.display());
    }
    // A second run into the same path replaces the bag (no stale metadata left behind).
    let again = write_bag(&given);
    assert_eq!(again.messages, summary.messages);
}

#[test]
fn metadata_yaml_lists_every_channel_with_the_same_qos_string() {
    let dir = tempfile::tempdir().unwrap();
    let summary = write_bag(&dir.path().join("q"));
    let bag = summary.bag_dir.clone().unwrap();
    let text = std::fs::read_to_string(bag.join(METADATA_FILE)).unwrap();
    let meta: BagMetadataFile = serde_saphyr::from_str(&text).unwrap();
    let info = meta.rosbag2_bagfile_information;
    assert_eq!(info.storage_identifier, "mcap");
    assert_eq!(info.relative_file_paths, vec!["q_0.mcap".to_string()]);
    assert_eq!(info.message_count, summary.messages);
    assert_eq!(
        info.starting_time.nanoseconds_since_epoch,
        at(0).nanos as u64
    );
    assert_eq!(info.duration.nanoseconds, 90_000_000);
    // The channels of the MCAP, with their metadata, read with the mcap crate.
    let bytes = std::fs::read(&summary.path).unwrap();
    let mut channels: BTreeMap<String, (String, String)> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap();
        let qos = m
            .channel
            .metadata
            .get("offered_qos_profiles")
            .cloned()
            .unwrap();
        channels.insert(m.channel.topic.clone(), (schema, qos));
    }
    assert_eq!(info.topics_with_message_count.len(), channels.len());
    for t in &info.topics_with_message_count {
        let tm = &t.topic_metadata;
        let (schema, qos) = channels.get(&tm.name).unwrap();
        assert_eq!(&tm.type_name, schema, "{}", tm.name);
        assert_eq!(&tm.offered_qos_profiles, qos, "{}", tm.name);
        assert_eq!(tm.serialization_format, "cdr");
        assert_eq!(Some(&t.message_count), summary.per_topic.get(&tm.name));
    }
    for one_shot in [
        topics::PLAN_INFO,
        topics::PLAN_PATH,
        topics::RUN_METADATA,
        topics::MAP_LANDMARKS,
    ] {
        assert_eq!(offered_qos(one_shot), OfferedQos::latched());
        assert!(channels[one_shot].1.contains("durability: 1"), "{one_shot}");
    }
    assert!(channels[topics::ODOMETRY].1.contains("durability: 2"));
}

#[test]
fn covariances_are_written_in_the_header_frame_and_read_back_in_the_body_frame() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.mcap");
    let mut log = RunLog::create(&path, &RunMetadata::new("c", "brule")).unwrap();
    let yaw = std::f64::consts::FRAC_PI_2;
    log.log_odometry(&odometry(0, yaw)).unwrap();
    let e = estimate(1, yaw);
    log.log_estimate(&e).unwrap();
    log.close().unwrap();
    let raw = read_raw(&path).unwrap();
    let decoded = |topic: &str| raw.messages.iter().find(|m| m.topic == topic).unwrap();
    // Facing +y: the body-x variance 4 lies along map/odom y.
    let odom: Odometry = decode_cdr(&decoded(topics::ODOMETRY).data).unwrap();
    let c = planar_from_covariance36(&odom.pose.covariance).unwrap();
    assert!(
        (c[(0, 0)] - 1.0).abs() < 1e-12 && (c[(1, 1)] - 4.0).abs() < 1e-12,
        "{c}"
    );
    let est: PoseWithCovarianceStamped = decode_cdr(&decoded(topics::ESTIMATE).data).unwrap();
    let c = planar_from_covariance36(&est.pose.covariance).unwrap();
    // R(90) [[4, .5], [.5, 1]] R^T = [[1, -.5], [-.5, 4]]; cross terms (0.1, -0.2) -> (0.2, 0.1).
    let want = Matrix3::new(1.0, -0.5, 0.2, -0.5, 4.0, 0.1, 0.2, 0.1, 0.5);
    assert!((c - want).abs().max() < 1e-12, "{c}");
    let data = read_run_log(&path).unwrap();
    assert!(
        (data.estimates[0].covariance_body - e.covariance_body)
            .abs()
            .max()
            < 1e-12
    );
    assert!(
        (data.odometry[0].covariance_body - odometry(0, yaw).covariance_body)
            .abs()
            .max()
            < 1e-12
    );
}

#[test]
fn logs_of_the_earlier_format_keep_their_body_frame_covariances() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.mcap");
    let mut meta = RunMetadata::new("old", "brule");
    meta.format_version = 0;
    let mut log = RunLog::create(&path, &meta).unwrap();
    let e = estimate(0, std::f64::consts::FRAC_PI_2);
    // What an earlier build wrote: the body-frame matrix under a map header.
    let msg = PoseWithCovarianceStamped {
        header: crate::msgs::std_msgs::Header::new(e.stamp, "map"),
        pose: crate::msgs::convert::pose_with_covariance(&e.map_from_robot, &e.covariance_body),
    };
    log.write(topics::ESTIMATE, e.stamp, &msg).unwrap();
    log.close().unwrap();
    let data = read_run_log(&path).unwrap();
    assert_eq!(data.metadata.format_version, 0);
    assert!(
        (data.estimates[0].covariance_body - e.covariance_body)
            .abs()
            .max()
            < 1e-12
    );
    // And metadata JSON without the key (a log older than the key) reads as format 0.
    let old: RunMetadata = serde_json::from_str(r#"{"run_id": "x"}"#).unwrap();
    assert_eq!(old.format_version, 0);
    assert!(old.presence_known);
    assert_eq!(RunMetadata::default().format_version, LOG_FORMAT_VERSION);
}

#[test]
fn tf_places_the_robot_from_the_log_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tf.mcap");
    let mut log = RunLog::create(&path, &RunMetadata::new("tf", "brule")).unwrap();
    let o = odometry(0, 0.4);
    log.log_odometry(&o).unwrap();
    let e = estimate(0, 0.7);
    log.log_estimate(&e).unwrap();
    // A NaN odometry pose (fault injection) is logged but never becomes a transform.
    let mut bad = odometry(5, 0.0);
    bad.sample.odom_from_robot = pose(f64::NAN, 0.0, 0.0);
    log.log_odometry(&bad).unwrap();
    log.close().unwrap();
    let raw = read_raw(&path).unwrap();
    let mut pairs = Vec::new();
    for m in raw.messages.iter().filter(|m| m.topic == topics::TF) {
        let tf: TfMessage = decode_cdr(&m.data).unwrap();
        for t in tf.transforms {
            let p = crate::msgs::convert::pose2_from_transform(&t.transform).unwrap();
            pairs.push((t.header.frame_id, t.child_frame_id, p));
        }
    }
    assert_eq!(pairs.len(), 2, "{pairs:?}");
    let (ref f, ref c, p) = pairs[0];
    assert_eq!((f.as_str(), c.as_str()), ("odom", "base_link"));
    assert!((heading(&p) - 0.4).abs() < 1e-12);
    assert!((p.translation.vector - o.sample.odom_from_robot.translation.vector).norm() < 1e-12);
    let (ref f, ref c, p) = pairs[1];
    assert_eq!((f.as_str(), c.as_str()), ("map", "odom"));
    assert!((heading(&p) - 0.1).abs() < 1e-12);
    // The reader still pairs the estimate with its map -> odom.
    let data = read_run_log(&path).unwrap();
    assert!((heading(&data.estimates[0].map_from_odom) - 0.1).abs() < 1e-12);
}

#[test]
fn the_run_metadata_message_takes_the_earliest_stamp() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.mcap");
    let mut log = RunLog::create(&path, &RunMetadata::new("m", "brule")).unwrap();
    // Written in arrival order: the reading stamped 7 arrived before the one stamped 9, which
    // was in flight when the run started and arrived last.
    log.log_odometry(&odometry(9, 0.0)).unwrap();
    log.log_odometry(&odometry(7, 0.0)).unwrap();
    log.log_odometry(&odometry(8, 0.0)).unwrap();
    log.close().unwrap();
    let raw = read_raw(&path).unwrap();
    let meta = raw
        .messages
        .iter()
        .find(|m| m.topic == topics::RUN_METADATA)
        .unwrap();
    assert_eq!(meta.log_time, at(7).nanos as u64);
    let first = raw.messages.iter().map(|m| m.log_time).min().unwrap();
    assert_eq!(meta.log_time, first, "first in time order");
    // A log with no message at all still carries it (at 0: there is no run stamp).
    let empty = dir.path().join("e.mcap");
    RunLog::create(&empty, &RunMetadata::new("e", "brule"))
        .unwrap()
        .close()
        .unwrap();
    let raw = read_raw(&empty).unwrap();
    assert_eq!(raw.messages.len(), 1);
    assert_eq!(raw.messages[0].log_time, 0);
}

#[test]
fn unknown_presence_is_recorded_as_unknown() {
    let mut m = RunMetadata::new("ros", "brule");
    m.present_tag_ids = vec![];
    m.absent_tag_ids = vec![1, 2, 3];
    m.landmarks = vec![LandmarkInfo {
        tag_id: 1,
        x_m: 0.0,
        y_m: 0.0,
        present: false,
    }];
    let m = m.with_presence_unknown();
    assert!(!m.presence_known);
    assert!(m.absent_tag_ids.is_empty() && m.present_tag_ids.is_empty());
    assert!(m.landmarks[0].present);
}

/// `rosbags` (a rosbag2 reader that is not ours) opens a run's log as a bag directory through
/// its `metadata.yaml`, reads every message, and sees the offered QoS of each topic.
#[test]
fn rosbags_opens_a_run_log_as_a_bag_and_reads_its_qos() {
    let test = "rosbags_opens_a_run_log_as_a_bag_and_reads_its_qos";
    let python = match super::tests::python_with_rosbags() {
        Ok(p) => p,
        Err(why) => {
            crate::ros::peers::skip_test(test, &why.to_string());
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let summary = write_bag(&dir.path().join("run.mcap"));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scripts/rosbags_bag_info.py");
    let out = Command::new(&python)
        .arg(&script)
        .arg(summary.bag_dir.as_ref().unwrap())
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
    assert_eq!(lines.len(), summary.per_topic.len(), "{lines:?}");
    for l in &lines {
        let topic = l["topic"].as_str().unwrap();
        let n = summary.per_topic[topic];
        assert_eq!(l["count"], n, "{topic}");
        assert_eq!(l["read"], n, "{topic}: rosbags read every message");
        let want = offered_qos(topic);
        let q = &l["qos"][0];
        assert_eq!(q["reliability"], 1, "{topic}: reliable");
        assert_eq!(
            q["durability"],
            if want.transient_local { 1 } else { 2 },
            "{topic}"
        );
        assert_eq!(q["depth"], want.depth, "{topic}");
        assert_eq!(q["history"], 1, "{topic}: keep last");
    }
    let plan = lines
        .iter()
        .find(|l| l["topic"] == topics::PLAN_INFO)
        .unwrap();
    assert_eq!(plan["qos"][0]["durability"], 1, "transient local");
}
