//! Analysis tests on synthetic runs with known offsets and goal errors.

use std::collections::BTreeMap;
use std::path::PathBuf;

use nalgebra::{Matrix3, Point2};

use super::crosstrack::{densify, offset_polyline};
use super::report::{file_stem, tum_text, write_report};
use super::*;
use crate::geometry::pose;
use crate::runlog::{LandmarkInfo, LoggedPlan, RunLogData, RunMetadata};
use crate::sensors::{EstimateReport, PlanReport};

fn plan_points() -> Vec<Point2<f64>> {
    vec![
        Point2::new(0.0, 0.0),
        Point2::new(6.0, 0.0),
        Point2::new(6.0, 4.0),
        Point2::new(12.0, 4.0),
    ]
}

/// A run whose reference trajectory follows the plan `offset_m` to the left, then stops
/// `short_m` before the goal.
fn synthetic(planner: &str, run: &str, offset_m: f64, short_m: f64) -> (RunLogData, Reference) {
    let plan = plan_points();
    let mut traj = densify(&offset_polyline(&plan, offset_m), 0.05);
    // Cut the end so the final position is `short_m` before the (offset) goal.
    let keep = traj.len() - (short_m / 0.05).round() as usize;
    traj.truncate(keep.max(1));
    let points: Vec<TrajectoryPoint> = traj
        .iter()
        .enumerate()
        .map(|(i, p)| TrajectoryPoint {
            stamp: Stamp {
                nanos: i as i64 * 100_000_000,
            },
            map_from_robot: pose(p.x, p.y, 0.0),
            covariance_body: Some(Matrix3::identity() * 0.01),
        })
        .collect();
    let mut metadata = RunMetadata::new(run, planner);
    metadata.present_tag_ids = vec![206];
    metadata.absent_tag_ids = vec![209];
    let data = RunLogData {
        path: PathBuf::from(format!("{run}.mcap")),
        metadata,
        odometry: Vec::new(),
        detections: Vec::new(),
        estimates: points
            .iter()
            .map(|p| EstimateReport {
                stamp: p.stamp,
                map_from_robot: p.map_from_robot,
                covariance_body: Matrix3::identity() * 0.01,
                map_from_odom: pose(0.0, 0.0, 0.0),
            })
            .collect(),
        plans: vec![LoggedPlan {
            report: PlanReport {
                replan: None,
                stamp: Stamp { nanos: 0 },
                node_ids: vec![16, 0, 6, 17],
                map_from_waypoints: plan.iter().map(|p| pose(p.x, p.y, 0.0)).collect(),
            },
            planner: planner.into(),
            expected_uncertainty: f64::NAN,
        }],
        replan_notes: Vec::new(),
        commands: Vec::new(),
        executor: Vec::new(),
        watchdog: Vec::new(),
        ground_truth: Vec::new(),
        invalid: Vec::new(),
        other_topics: BTreeMap::new(),
        truncated: None,
        damaged: Vec::new(),
        chunks: 1,
    };
    let reference = Reference {
        kind: ReferenceKind::Reestimate,
        trajectory: points,
        detections_used: 0,
        nis: Vec::new(),
        innovation_log_likelihood: 0.0,
    };
    (data, reference)
}

#[test]
fn a_run_shifted_left_by_30_cm_has_plus_30_cm_cross_track_error() {
    let (data, reference) = synthetic("brule", "r0", 0.3, 0.0);
    let a = analyze_run(&data, reference, &AnalysisOptions::default()).unwrap();
    // 6 + 4 + 6 m, one sample per metre: 17 samples.
    assert_eq!(a.cross_track_m.len(), 17);
    let interior: Vec<f64> = a
        .cross_track_m
        .iter()
        .zip(&a.sample_xy_m)
        .filter(|(_, p)| {
            plan_points()[1..3]
                .iter()
                .all(|c| (Point2::new(p[0], p[1]) - c).norm() > 1.01)
        })
        .map(|(e, _)| *e)
        .collect();
    assert_eq!(interior.len(), 11);
    for e in &interior {
        assert!((e - 0.3).abs() < 0.01, "{e}");
    }
    assert!(
        a.cross_track.mean > 0.25 && a.cross_track.mean <= 0.31,
        "{:?}",
        a.cross_track_m
    );
    // The final point is the goal shifted 0.3 m left of the last (eastward) edge.
    assert!((a.goal_error_m - 0.3).abs() < 1e-9, "{}", a.goal_error_m);
    assert_eq!(a.planner, "brule");
    assert_eq!(a.presence_label(), "present 206 / absent 209");
    assert!(
        a.nees_online_vs_reference.unwrap() < 1e-9,
        "online == reference"
    );
}

#[test]
fn a_run_shifted_right_has_negative_error_and_stopping_short_adds_to_goal_error() {
    let (data, reference) = synthetic("brule-e", "r1", -0.3, 1.0);
    let a = analyze_run(&data, reference, &AnalysisOptions::default()).unwrap();
    let mid = a.cross_track_m[3];
    assert!((mid + 0.3).abs() < 0.01, "{mid}");
    // Final position: 1 m before the goal along the last edge, 0.3 m right of it.
    let want = (1.0f64 + 0.09).sqrt();
    assert!(
        (a.goal_error_m - want).abs() < 1e-6,
        "{} vs {want}",
        a.goal_error_m
    );
}

#[test]
fn a_log_without_a_plan_is_a_clear_error() {
    let (mut data, reference) = synthetic("brule", "r0", 0.0, 0.0);
    data.plans.clear();
    let e = analyze_run(&data, reference, &AnalysisOptions::default()).unwrap_err();
    assert!(e.to_string().contains("no plan"), "{e}");
    assert!(e.to_string().contains("r0.mcap"), "{e}");
}

#[test]
fn planner_summaries_pool_runs_and_band_by_arc_length() {
    let mut runs = Vec::new();
    for (planner, offset, short) in [
        ("brule", 0.1, 0.0),
        ("brule", 0.3, 0.0),
        ("brule-e", -0.2, 0.5),
        ("brule-e", 0.2, 1.5),
        ("brule-e", 0.0, 0.0),
    ] {
        let (d, r) = synthetic(planner, &format!("{planner}-{offset}"), offset, short);
        runs.push(analyze_run(&d, r, &AnalysisOptions::default()).unwrap());
    }
    let s = summarize(&runs, 1.0);
    assert_eq!(s.len(), 2);
    assert_eq!(s[0].planner, "brule");
    assert_eq!(s[0].runs, 2);
    assert_eq!(s[1].runs, 3);
    // brule goal errors 0.1 and 0.3: mean 0.2, sample std 0.1414.
    assert!((s[0].goal_error_mean_m - 0.2).abs() < 1e-9);
    assert!((s[0].goal_error_std_m - 0.02f64.sqrt()).abs() < 1e-9);
    // Band at 3 m (mid first edge): brule mean 0.2, std 0.1414.
    let k = s[0]
        .band_arc_length_m
        .iter()
        .position(|x| (*x - 3.0).abs() < 1e-9)
        .unwrap();
    assert!((s[0].band_mean_m[k] - 0.2).abs() < 0.01);
    assert!((s[0].band_std_m[k] - 0.02f64.sqrt()).abs() < 0.01);
    assert_eq!(s[1].cross_track.unwrap().n, 3 * 17);
}

#[test]
fn tum_lines_have_eight_columns_and_a_yaw_quaternion() {
    let t = vec![TrajectoryPoint {
        stamp: Stamp {
            nanos: 1_500_000_000,
        },
        map_from_robot: pose(1.0, 2.0, std::f64::consts::FRAC_PI_2),
        covariance_body: None,
    }];
    let text = tum_text(&t);
    let cols: Vec<f64> = text
        .split_whitespace()
        .map(|c| c.parse().unwrap())
        .collect();
    assert_eq!(cols.len(), 8);
    assert_eq!(cols[0], 1.5);
    assert_eq!((cols[1], cols[2], cols[3]), (1.0, 2.0, 0.0));
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert!((cols[6] - h).abs() < 1e-9 && (cols[7] - h).abs() < 1e-9);
    assert_eq!(file_stem("brule/run 1"), "brule_run_1");
}

#[test]
fn box_statistics_follow_tukey() {
    let b = plots::box_stats(&[1.0, 2.0, 3.0, 4.0, 100.0]).unwrap();
    // q1 = 2, median 3, q3 = 4, IQR 2: 100 is beyond 4 + 3, the whisker stops at 4.
    assert_eq!(b, [1.0, 2.0, 3.0, 4.0, 4.0]);
    assert!(plots::box_stats(&[]).is_none());
}

#[test]
fn the_report_writes_tables_json_tum_and_plots() {
    let mut runs = Vec::new();
    for (planner, offset) in [("brule", 0.1), ("brule", 0.2), ("brule-e", -0.3)] {
        let (d, r) = synthetic(planner, &format!("{planner}-{offset}"), offset, 0.0);
        runs.push(analyze_run(&d, r, &AnalysisOptions::default()).unwrap());
    }
    let planners = summarize(&runs, 1.0);
    let dir = tempfile::tempdir().unwrap();
    let landmarks = vec![
        LandmarkInfo {
            tag_id: 206,
            x_m: 6.0,
            y_m: 1.0,
            present: true,
        },
        LandmarkInfo {
            tag_id: 209,
            x_m: 3.0,
            y_m: 3.0,
            present: false,
        },
    ];
    let files = write_report(dir.path(), &runs, &planners, &landmarks, None).unwrap();
    for name in [
        "summary.md",
        "runs.csv",
        "planners.csv",
        "analysis.json",
        "trajectories.svg",
        "cross_track.svg",
        "goal_error.svg",
        "trajectories.png",
        "cross_track.png",
        "goal_error.png",
        "tum/brule-0.1.online.tum",
        "tum/brule-0.1.reference.tum",
    ] {
        let p = dir.path().join(name);
        assert!(files.files.contains(&p), "{name} not reported");
        assert!(std::fs::metadata(&p).unwrap().len() > 0, "{name} empty");
    }
    let md = std::fs::read_to_string(dir.path().join("summary.md")).unwrap();
    assert!(md.contains("| brule | 2 | 15.0 ± 7.1 |"), "{md}");
    let mut csv = csv::Reader::from_path(dir.path().join("runs.csv")).unwrap();
    let rows: Vec<csv::StringRecord> = csv.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 3);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("analysis.json")).unwrap())
            .unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 3);
    assert_eq!(
        json["runs"][0]["cross_track_m"].as_array().unwrap().len(),
        17
    );
    assert_eq!(
        json["runs"][0]["online"]["stamp_s"]
            .as_array()
            .unwrap()
            .len(),
        runs[0].online.len()
    );
    let svg = std::fs::read_to_string(dir.path().join("goal_error.svg")).unwrap();
    assert!(svg.contains("brule-e"), "planner names drawn as text");
    let svg = std::fs::read_to_string(dir.path().join("trajectories.svg")).unwrap();
    assert!(svg.contains("209 (absent)"), "absent landmark labelled");
}
