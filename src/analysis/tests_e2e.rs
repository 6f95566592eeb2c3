//! End to end: a simulated drive is logged with drifting odometry and one landmark masked
//! online; `analyze_log` re-runs the estimator over the log with every detection and must
//! recover the true trajectory (known 0.3 m left of the plan) far better than dead reckoning.

use nalgebra::{Matrix2, Matrix3, Point2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::AnalysisOptions;
use super::crosstrack::{densify, offset_polyline};
use super::pipeline::analyze_log;
use crate::estimation::{EstimatorConfig, PriorMap};
use crate::geometry::{Pose2, pose, wrap_angle};
use crate::runlog::{LandmarkInfo, RunLog, RunMetadata};
use crate::sensors::{DetectionReport, EstimateReport, OdometryReading, PlanReport};
use crate::types::{OdometrySample, RangeBearing, Stamp};

const LANDMARKS: [(u32, f64, f64); 4] =
    [(1, 3.0, 1.5), (2, 7.0, -1.5), (3, 11.5, 2.0), (4, 8.5, 5.0)];
const MASKED: u32 = 2;

fn true_poses() -> (Vec<Point2<f64>>, Vec<Pose2>) {
    let plan = vec![
        Point2::new(0.0, 0.0),
        Point2::new(10.0, 0.0),
        Point2::new(10.0, 6.0),
    ];
    let pts = densify(&offset_polyline(&plan, 0.3), 0.05);
    let mut poses = Vec::with_capacity(pts.len());
    for (i, p) in pts.iter().enumerate() {
        let next = pts.get(i + 1).copied().unwrap_or(*p);
        let prev = if i > 0 { pts[i - 1] } else { *p };
        let d = if i + 1 < pts.len() {
            next - p
        } else {
            p - prev
        };
        poses.push(pose(p.x, p.y, d.y.atan2(d.x)));
    }
    (plan, poses)
}

fn write_log(path: &std::path::Path) -> (Pose2, usize) {
    let (plan, truth) = true_poses();
    let start = truth[0];
    // The noise model admits the drift simulated below (4 % scale, 1 mrad per 5 cm step).
    let mut config = EstimatorConfig {
        num_cameras: 1,
        ..EstimatorConfig::default()
    };
    config.ekf.along_track_noise_m_per_sqrt_m = 0.1;
    config.ekf.cross_track_noise_m_per_sqrt_m = 0.02;
    config.ekf.heading_noise_rad_per_sqrt_m = 0.02;
    let landmarks: Vec<(u32, Point2<f64>)> = LANDMARKS
        .iter()
        .map(|&(id, x, y)| (id, Point2::new(x, y)))
        .collect();
    let mut prior = PriorMap::independent(&landmarks, 1e-3, start);
    prior.robot_covariance = Some(Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 1e-5)));
    let mut meta = RunMetadata::new("e2e", "brule");
    meta.estimator = serde_json::to_value(&config).unwrap();
    meta.prior = serde_json::to_value(&prior).unwrap();
    meta.ignored_tag_ids = vec![MASKED];
    meta.landmarks = LANDMARKS
        .iter()
        .map(|&(tag_id, x_m, y_m)| LandmarkInfo {
            tag_id,
            x_m,
            y_m,
            present: true,
        })
        .collect();
    let mut log = RunLog::create(path, &meta).unwrap();
    log.log_plan(
        &PlanReport {
            replan: None,
            stamp: Stamp { nanos: 0 },
            node_ids: vec![0, 1, 2],
            map_from_waypoints: plan.iter().map(|p| pose(p.x, p.y, 0.0)).collect(),
        },
        None,
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let range_noise = Normal::new(0.0, 0.03).unwrap();
    let bearing_noise = Normal::new(0.0, 0.005).unwrap();
    // Odometry drifts: 4 % too long and 1 mrad of heading per step.
    let mut odom = Pose2::identity();
    let mut detections = 0;
    for (k, t) in truth.iter().enumerate() {
        let stamp = Stamp {
            nanos: k as i64 * 100_000_000,
        };
        if k > 0 {
            let inc = truth[k - 1].inverse() * t;
            let v = inc.translation.vector * 1.04;
            odom *= pose(v.x, v.y, inc.rotation.angle() + 0.001);
        }
        let reading = OdometryReading {
            sample: OdometrySample {
                stamp,
                odom_from_robot: odom,
            },
            covariance_body: Matrix3::identity() * 1e-4,
            twist: None,
        };
        log.log_odometry(&reading).unwrap();
        // The online estimate here is dead reckoning from the known start.
        log.log_estimate(&EstimateReport {
            stamp,
            map_from_robot: start * odom,
            covariance_body: Matrix3::identity() * (0.01 + 0.01 * k as f64),
            map_from_odom: start,
        })
        .unwrap();
        log.log_ground_truth(stamp, t).unwrap();
        for &(id, x, y) in &LANDMARKS {
            let local = t.inverse_transform_point(&Point2::new(x, y));
            let range = local.coords.norm();
            if range > 5.0 {
                continue;
            }
            log.log_detection(&DetectionReport {
                observation: RangeBearing {
                    stamp,
                    camera: 0,
                    tag_id: id,
                    range_m: range + range_noise.sample(&mut rng),
                    bearing_rad: wrap_angle(
                        local.y.atan2(local.x) + bearing_noise.sample(&mut rng),
                    ),
                    covariance: Matrix2::new(0.01, 0.0, 0.0, 1e-4),
                },
                masked: id == MASKED,
            })
            .unwrap();
            detections += 1;
        }
    }
    log.close().unwrap();
    (truth[truth.len() - 1], detections)
}

#[test]
fn the_offline_reestimate_recovers_the_true_offset_that_dead_reckoning_loses() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e2e.mcap");
    let (_, detections) = write_log(&path);
    let (run, landmarks) = analyze_log(&path, &AnalysisOptions::default()).unwrap();
    assert_eq!(landmarks.len(), 4);
    assert_eq!(run.detections, detections);
    assert!(run.detections_masked > 0);
    // Every detection is offered to the offline filter, masked ones included.
    assert!(
        run.detections_used_offline as f64 > 0.9 * detections as f64,
        "{} of {detections} used",
        run.detections_used_offline
    );
    // The truth is 0.3 m left of the plan everywhere but at the corner.
    let truth = run.cross_track_true.unwrap();
    assert!((truth.mean - 0.3).abs() < 0.02, "{truth:?}");
    let r = &run.cross_track;
    assert!(
        (r.mean - truth.mean).abs() < 0.02,
        "reference {r:?} vs truth {truth:?}"
    );
    let true_goal = run.goal_error_true_m.unwrap();
    assert!(
        (run.goal_error_m - true_goal).abs() < 0.05,
        "{} vs {true_goal}",
        run.goal_error_m
    );
    let online = run.goal_error_online_m.unwrap();
    assert!(
        online > run.goal_error_m + 0.3,
        "dead reckoning {online} should be far worse than the re-estimate {}",
        run.goal_error_m
    );
}

#[test]
fn smoothing_keeps_the_reestimate_on_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e2e.mcap");
    write_log(&path);
    let options = AnalysisOptions {
        smooth: true,
        ..AnalysisOptions::default()
    };
    let (run, _) = analyze_log(&path, &options).unwrap();
    assert_eq!(run.reference, super::ReferenceKind::Smoothed);
    let truth = run.cross_track_true.unwrap();
    assert!((run.cross_track.mean - truth.mean).abs() < 0.08);
    assert!((run.goal_error_m - run.goal_error_true_m.unwrap()).abs() < 0.1);
}

#[test]
fn a_log_without_estimator_metadata_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bare.mcap");
    let log = RunLog::create(&path, &RunMetadata::new("bare", "brule")).unwrap();
    log.close().unwrap();
    let e = analyze_log(&path, &AnalysisOptions::default()).unwrap_err();
    assert!(e.to_string().contains("estimator"), "{e}");
}

#[test]
fn an_unfinished_log_is_analysed_and_marked_in_the_json_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    write_log(&path);
    // Cut off the summary and footer (as kill -9 leaves it): everything before stays.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 9 / 10]).unwrap();
    let analysis = super::pipeline::analyze_logs(
        std::slice::from_ref(&cut),
        &AnalysisOptions::default(),
        &mut |_| {},
    );
    assert!(analysis.failures.is_empty(), "{:?}", analysis.failures);
    let run = &analysis.runs[0];
    assert!(run.truncated.is_some());
    let out = dir.path().join("out");
    analysis.write(&out).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis.json")).unwrap()).unwrap();
    let text = json.to_string();
    assert!(text.contains("\"truncated\":\""), "{text:.400}");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("log truncated"), "{md}");
}

#[test]
fn a_damaged_log_is_analysed_and_its_gaps_are_in_the_json_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    write_log(&path);
    // Flip a byte of the summary section (between the summary start and the footer).
    let mut bytes = std::fs::read(&path).unwrap();
    let footer = bytes.len() - 8 - 20 - 9;
    let start = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap()) as usize;
    bytes[(start + footer) / 2] ^= 0xff;
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    let analysis = super::pipeline::analyze_logs(
        std::slice::from_ref(&damaged),
        &AnalysisOptions::default(),
        &mut |_| {},
    );
    assert!(analysis.failures.is_empty(), "{:?}", analysis.failures);
    let run = &analysis.runs[0];
    assert_eq!(run.truncated, None);
    assert_eq!(run.damaged.len(), 1, "{:?}", run.damaged);
    assert!(
        run.damaged[0].contains("no messages lost"),
        "{:?}",
        run.damaged
    );
    let out = dir.path().join("out");
    analysis.write(&out).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis.json")).unwrap()).unwrap();
    let text = json.to_string();
    assert!(text.contains("\"damaged\":[\"bytes "), "{text:.400}");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("log damaged: 1 gap)") && md.contains("## Damaged logs"),
        "{md}"
    );
}

#[test]
fn a_spacing_that_would_resample_into_billions_of_samples_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e2e.mcap");
    write_log(&path);
    let options = AnalysisOptions {
        spacing_m: 1e-300,
        ..AnalysisOptions::default()
    };
    let e = analyze_log(&path, &options).unwrap_err().to_string();
    assert!(e.contains("samples") && e.contains("e2e.mcap"), "{e}");
}

#[test]
#[ignore = "prints the numbers of the end-to-end run"]
fn print_e2e_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e2e.mcap");
    write_log(&path);
    for smooth in [false, true] {
        let (run, _) = analyze_log(
            &path,
            &AnalysisOptions {
                smooth,
                ..AnalysisOptions::default()
            },
        )
        .unwrap();
        eprintln!(
            "smooth {smooth}: ref {:?}\n truth {:?}\n goal ref {} true {:?} online {:?} used {}/{} nees {:?} {:?}",
            run.cross_track,
            run.cross_track_true,
            run.goal_error_m,
            run.goal_error_true_m,
            run.goal_error_online_m,
            run.detections_used_offline,
            run.detections,
            run.nees_online_vs_reference,
            run.nees_online_vs_truth
        );
        if !smooth {
            let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/e2e-report");
            let planners = super::summarize(std::slice::from_ref(&run), 1.0);
            super::report::write_report(&out, std::slice::from_ref(&run), &planners, &[], None)
                .unwrap();
        }
    }
}
