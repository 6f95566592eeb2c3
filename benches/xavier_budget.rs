//! Per-stage cost of the robot's loop with `launch-configs/spot-xavier.yaml`, for the Xavier NX
//! budget (EXPERIMENTS.md, "Budget on the Xavier NX"). Each stage is repeated `N` times after
//! its set-up, so that instruction counts are comparable across machines:
//!
//!   valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!       target/release/deps/xavier_budget-HASH STAGE N
//!
//! and the per-call cost is (Ir(N) - Ir(1)) / (N - 1), set-up cancelled out. Stages:
//!   detect   one camera frame (640x480 mono, a tagStandard41h12 0.072 m tag 1.2 m ahead)
//!            through the launch's detector settings: detection + pose + range/bearing
//!   empty    the same frame without a tag (the image-wide part of the detector)
//!   update   one EKF range/bearing update on the map's landmarks (the launch's noise preset)
//!   predict  one EKF odometry prediction
//!   plan     the launch's planner at the start pose (the planning at start of `brule run`)
//!   tick     one executor control period (turn_then_drive, watchdog, goal and progress checks)
//! Without arguments (`cargo bench --bench xavier_budget`) it runs every stage a few times
//! and prints wall times per call.

// Benchmark harness: a failed unwrap/expect aborts the measurement, it is not library code
// handling input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use brule::estimation::{EkfSlam, measurement_model};
use brule::execution::Executor;
use brule::execution::path::FollowPath;
use brule::execution::watchdog::InputStamps;
use brule::map::Map;
use brule::perception::{
    FamilyLayout, GrayImage, RenderOptions, TagObserver, TagSizes, WorldTag, load_rig, render,
};
use brule::planning::PlannerKind;
use brule::runtime::{self, Launch, estimator_setup};
use brule::sensors::EstimateReport;
use brule::types::{RangeBearing, Stamp};
use nalgebra::{Matrix2, Point3};

const CONFIG: &str = "launch-configs/spot-xavier.yaml";

fn launch() -> (Launch, Map) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(CONFIG);
    let launch = Launch::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let map = Map::load(&launch.config.map).unwrap_or_else(|e| panic!("{e}"));
    (launch, map)
}

/// The first camera's frame with (or without) one tag 1.2 m along its optical axis.
fn frame(launch: &Launch, with_tag: bool) -> (TagObserver, GrayImage) {
    let calib = launch.config.cameras[0]
        .calibration
        .as_ref()
        .expect("spot-xavier's cameras have calibrations");
    let mut rig = load_rig(calib).unwrap_or_else(|e| panic!("{e}"));
    let size_m = launch.config.detection.tag_size_m;
    rig.tag_sizes = TagSizes::uniform(size_m);
    let config = runtime::detectors::detector_config(launch).unwrap_or_else(|e| panic!("{e}"));
    let cam = rig.cameras[0].clone();
    let centre = cam.base_from_optical * Point3::new(0.0, 0.0, 1.2);
    let axis = cam.base_from_optical * nalgebra::Vector3::z();
    let tags = if with_tag {
        vec![WorldTag {
            id: 200,
            centre_world_m: centre,
            facing_rad: axis.y.atan2(axis.x) + std::f64::consts::PI,
            size_m,
        }]
    } else {
        Vec::new()
    };
    let family = FamilyLayout::load(config.family).unwrap_or_else(|e| panic!("{e}"));
    let options = RenderOptions {
        noise_std: 2.0,
        seed: 1,
        ..Default::default()
    };
    let image = render(
        &cam,
        &brule::geometry::pose(0.0, 0.0, 0.0),
        &family,
        &tags,
        &options,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let observer = TagObserver::new(config, rig).unwrap_or_else(|e| panic!("{e}"));
    (observer, image)
}

fn run_detect(launch: &Launch, with_tag: bool, n: usize) -> usize {
    let (mut observer, image) = frame(launch, with_tag);
    let view = image.view().unwrap_or_else(|e| panic!("{e}"));
    let mut seen = 0;
    for i in 0..n {
        let f = observer
            .observe(0, Stamp { nanos: i as i64 }, black_box(&view))
            .unwrap_or_else(|e| panic!("{e}"));
        seen = f.observations.len();
    }
    seen
}

fn filter(launch: &Launch, map: &Map) -> (EkfSlam, Vec<RangeBearing>) {
    let start = runtime::start_pose(launch, map).unwrap_or_else(|e| panic!("{e}"));
    let prior = estimator_setup::prior_map(launch, map, start);
    let cfg = estimator_setup::estimator_config(launch).ekf;
    let ekf = EkfSlam::from_prior(cfg, &prior).unwrap_or_else(|e| panic!("{e}"));
    let obs = map
        .landmarks()
        .iter()
        .filter_map(|l| {
            let (z, _, _) = measurement_model(&start, &l.position.coords)?;
            Some(RangeBearing {
                stamp: Stamp::default(),
                camera: 0,
                tag_id: l.id,
                range_m: z.x,
                bearing_rad: z.y,
                covariance: Matrix2::new(0.01, 0.0, 0.0, 1e-3),
            })
        })
        .collect();
    (ekf, obs)
}

fn run_update(launch: &Launch, map: &Map, n: usize) {
    let (mut ekf, obs) = filter(launch, map);
    for i in 0..n {
        black_box(ekf.update(black_box(&obs[i % obs.len()]))).ok();
    }
}

fn run_predict(launch: &Launch, map: &Map, n: usize) {
    let (mut ekf, _) = filter(launch, map);
    let step = brule::geometry::pose(0.0125, 0.0, 0.001);
    for _ in 0..n {
        black_box(ekf.predict(black_box(&step), 0.05)).ok();
    }
}

fn estimate(launch: &Launch, map: &Map) -> EstimateReport {
    EstimateReport {
        stamp: Stamp::default(),
        map_from_robot: runtime::start_pose(launch, map).unwrap_or_else(|e| panic!("{e}")),
        covariance_body: runtime::start_covariance(launch),
        map_from_odom: brule::geometry::pose(0.0, 0.0, 0.0),
    }
}

fn run_plan(launch: &Launch, map: &Map, n: usize) -> usize {
    let est = estimate(launch, map);
    let mut nodes = 0;
    for _ in 0..n {
        // A fresh PlanFn per call, as each run makes one (no state carried between calls).
        let mut plan =
            runtime::planner_fn(launch, map, PlannerKind::Brule).unwrap_or_else(|e| panic!("{e}"));
        nodes = plan(black_box(&runtime::PlanRequest::from_estimate(est.clone())))
            .unwrap_or_else(|e| panic!("{e}"))
            .node_ids
            .len();
    }
    nodes
}

fn run_tick(launch: &Launch, map: &Map, n: usize) {
    let mut plan =
        runtime::planner_fn(launch, map, PlannerKind::Brule).unwrap_or_else(|e| panic!("{e}"));
    let report = plan(&runtime::PlanRequest::from_estimate(estimate(launch, map)))
        .unwrap_or_else(|e| panic!("{e}"));
    let points = report
        .map_from_waypoints
        .iter()
        .map(|p| nalgebra::Point2::from(p.translation.vector))
        .collect();
    let path = FollowPath::new(report.node_ids, points).unwrap_or_else(|e| panic!("{e}"));
    let mut ex = Executor::new(launch.config.execution, path);
    let start = estimate(launch, map).map_from_robot;
    let period_ns = (1e9 / launch.config.execution.control_rate_hz) as i64;
    for i in 0..n {
        let now = Stamp {
            nanos: 1_000_000_000 + i as i64 * period_ns,
        };
        let stamps = InputStamps {
            odometry: Some(now),
            cameras: vec![Some(now); launch.config.cameras.len()],
            estimate: Some(now),
        };
        black_box(ex.tick(now, Some(black_box(&start)), &stamps, false));
    }
}

fn stage(name: &str, n: usize, launch: &Launch, map: &Map) {
    match name {
        "detect" => {
            let seen = run_detect(launch, true, n);
            assert_eq!(seen, 1, "the rendered tag must be observed");
        }
        "empty" => {
            run_detect(launch, false, n);
        }
        "update" => run_update(launch, map, n),
        "predict" => run_predict(launch, map, n),
        "plan" => {
            run_plan(launch, map, n);
        }
        "tick" => run_tick(launch, map, n),
        other => panic!("unknown stage {other}: detect|empty|update|predict|plan|tick"),
    }
}

fn main() {
    let (launch, map) = launch();
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    if let [name, n] = args.as_slice() {
        let n: usize = n.parse().unwrap_or_else(|e| panic!("N: {e}"));
        stage(name, n, &launch, &map);
        return;
    }
    // `cargo bench` (--bench) measures; `cargo test --all-targets` makes it a smoke run.
    let reps = if std::env::args().any(|a| a == "--bench") {
        20
    } else {
        1
    };
    println!("{CONFIG}: wall time per call (release, {reps} calls)");
    for (name, n) in [
        ("detect", reps),
        ("empty", reps),
        ("update", 1000 * reps),
        ("predict", 1000 * reps),
        ("plan", 1),
        ("tick", 1000 * reps),
    ] {
        let t = Instant::now();
        stage(name, n, &launch, &map);
        println!(
            "{name:>8}: {:>12.3} us",
            t.elapsed().as_secs_f64() * 1e6 / n as f64
        );
    }
}
