//! End-to-end runs of the pipeline on the simulated robot (lock step, faster than real time).

use std::path::Path;

use nalgebra::{Matrix3, Point2};
use tokio::sync::watch;

use super::*;
use crate::execution::ExecState;
use crate::geometry::Pose2;
use crate::sensors::EstimateReport;
use crate::sensors::sim::FaultSpec;
use crate::types::{RangeBearing, Stamp};

fn killian() -> Launch {
    Launch::load(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/launch-configs/sim-killian.yaml"
    )))
    .unwrap()
}

/// The reference's BRULE plan on the Killian replica: [16, 0, 1, 6, 9, 14, 15, 17].
const BRULE_NODES: [usize; 6] = [0, 1, 6, 9, 14, 15];

fn sim_run(mut launch: Launch, faults: Vec<FaultSpec>, nodes: &[usize]) -> RobotRun {
    if let Some(s) = launch.config.sim.as_mut() {
        s.physics.faults = faults;
    }
    let map = Map::load(&launch.config.map).unwrap();
    let start = start_pose(&launch, &map).unwrap();
    let goal = goal_point(&launch, &map).unwrap();
    let plan = fixed_plan(&map, nodes, Point2::from(start.translation.vector), goal).unwrap();
    let estimator = Box::new(DeadReckoning::new(start, start_covariance(&launch)));
    RobotRun {
        robot: RobotSource::Simulated {
            present: map.landmarks().iter().map(|l| l.id).collect(),
            plan: Box::new(move |_| Ok(plan.clone())),
        },
        launch,
        map,
        estimator,
        options: RunOptions {
            realtime: Some(false),
            ..Default::default()
        },
        observer: Box::new(NoObserver),
    }
}

/// A two-worker runtime, as the binary's, for the blocking helpers below.
fn two_worker_runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

fn run_blocking(run: RobotRun) -> RunSummary {
    let (_cancel_tx, cancel_rx) = watch::channel(false);
    two_worker_runtime()
        .block_on(run_robot(run, cancel_rx))
        .unwrap()
}

#[test]
fn fixed_brule_plan_is_followed_to_the_goal_faster_than_real_time() {
    let rt = crate::sensors::clock::paused_clock_runtime();
    let (_cancel_tx, cancel_rx) = watch::channel(false);
    let (s, timer_wait_s) = rt.block_on(async {
        let t0 = tokio::time::Instant::now();
        let s = run_robot(sim_run(killian(), vec![], &BRULE_NODES), cancel_rx).await;
        (s.unwrap(), t0.elapsed().as_secs_f64())
    });
    println!("{s}; waited {timer_wait_s} s on timers");
    assert!(s.reached, "{s}");
    assert_eq!(s.nodes_reached, vec![0, 1, 6, 9, 14, 15, 17]);
    assert!(
        s.run_time_s > 10.0 * timer_wait_s,
        "waited {timer_wait_s} s on timers: {s}"
    );
    assert_eq!(s.counts.watchdog_trips, 0, "{s}");
    // Dead reckoning with 2 cm/sqrt(m) odometry over ~35 m: the true error stays well under a metre.
    assert!(s.final_error_true_m.unwrap() < 1.0, "{s}");
}

/// The first zero command at or after `t_s`, s.
fn first_zero_after(s: &RunSummary, t_s: f64) -> Option<f64> {
    s.commands
        .iter()
        .find(|c| c.stamp.as_secs_f64() >= t_s && c.is_zero())
        .map(|c| c.stamp.as_secs_f64())
}

fn events_of(s: &RunSummary, kind: RunEventKind) -> Vec<&RunEvent> {
    s.events.iter().filter(|e| e.kind == kind).collect()
}

/// Checks a fault run: no zero command between the start and the fault, the first zero
/// command within one control period of the moment an input went stale (from the ages the
/// watchdog logged), the reason logged with it naming the input, a resume, and the goal.
fn check_fault_resumes(s: &RunSummary, fault_s: f64, input: &str) {
    let period = 1.0 / 20.0;
    let z = first_zero_after(s, 1.0).unwrap_or_else(|| panic!("no zero command: {s}"));
    assert!(
        z >= fault_s,
        "zero command at {z} s, before the fault at {fault_s} s: {s}"
    );
    let trips = events_of(s, RunEventKind::WatchdogTripped);
    let first = trips
        .first()
        .unwrap_or_else(|| panic!("no watchdog event: {s}"));
    assert!(first.message.contains(input), "{}", first.message);
    assert!(
        (first.stamp.as_secs_f64() - z).abs() < 1e-9,
        "reason logged at {:?}, zero at {z}",
        first.stamp
    );
    assert!(!first.faults.is_empty());
    for f in &first.faults {
        if let crate::execution::Staleness::TooOld { age_s, max_s } = f.staleness {
            // It went stale (age_s - max_s) seconds before this zero command.
            assert!(
                age_s - max_s <= period + 1e-6,
                "{f} held {} s late",
                age_s - max_s - period
            );
        }
    }
    assert!(
        !events_of(s, RunEventKind::WatchdogCleared).is_empty(),
        "never resumed: {s}"
    );
    assert!(s.reached, "{s}");
}

fn with_faults(faults: Vec<FaultSpec>) -> RunSummary {
    run_blocking(sim_run(killian(), faults, &BRULE_NODES))
}

#[test]
fn camera_blackout_holds_the_robot_then_it_resumes() {
    let s = with_faults(vec![FaultSpec::CameraBlackout {
        camera: Some(2),
        start_s: 20.0,
        duration_s: 3.0,
    }]);
    check_fault_resumes(&s, 20.0, "camera 2");
}

#[test]
fn odometry_freeze_holds_the_robot_then_it_resumes() {
    let s = with_faults(vec![FaultSpec::OdometryFreeze {
        start_s: 20.0,
        duration_s: 2.0,
    }]);
    check_fault_resumes(&s, 20.0, "odometry");
    assert!(s.estimator_counts.odometry_rejected >= 99, "{s}");
    assert!(
        events_of(&s, RunEventKind::InputRejected)
            .iter()
            .any(|e| e.message.contains("not increasing"))
    );
}

#[test]
fn odometry_nan_holds_the_robot_then_it_resumes() {
    let s = with_faults(vec![FaultSpec::OdometryNan {
        start_s: 20.0,
        duration_s: 2.0,
    }]);
    check_fault_resumes(&s, 20.0, "odometry");
    assert_eq!(s.estimator_counts.odometry_rejected, 100, "{s}");
    assert!(
        events_of(&s, RunEventKind::InputRejected)
            .iter()
            .any(|e| e.message.contains("NaN"))
    );
}

#[test]
fn clock_jump_holds_the_robot_within_one_period_then_it_resumes() {
    let s = with_faults(vec![FaultSpec::ClockJump {
        at_s: 20.0,
        jump_s: 5.0,
    }]);
    // After the jump the clock reads 25 s: the odometry and camera 0 publish at once, the
    // other cameras' last frames are 5 s old. The first tick after the jump holds the robot.
    let z = first_zero_after(&s, 1.0).unwrap();
    assert!((25.0..=25.0 + 0.05 + 1e-6).contains(&z), "zero at {z}: {s}");
    let trips = events_of(&s, RunEventKind::WatchdogTripped);
    assert!(
        trips[0].message.contains("stale (5."),
        "{}",
        trips[0].message
    );
    assert!((trips[0].stamp.as_secs_f64() - z).abs() < 1e-9);
    assert!(!events_of(&s, RunEventKind::WatchdogCleared).is_empty());
    assert!(s.reached, "{s}");
}

#[test]
fn a_fault_longer_than_abort_after_aborts_the_run_with_the_reason() {
    let mut launch = killian();
    launch.config.execution.watchdog.abort_after_s = Some(3.0);
    let s = run_blocking(sim_run(
        launch,
        vec![FaultSpec::OdometryFreeze {
            start_s: 20.0,
            duration_s: 10.0,
        }],
        &BRULE_NODES,
    ));
    assert!(!s.reached);
    assert_eq!(s.state, ExecState::Aborted);
    let why = s.failure.clone().unwrap_or_default();
    assert!(why.contains("odometry"), "{why}");
    // Aborted about 3 s after the hold began (20 + 0.5 s).
    let aborted = events_of(&s, RunEventKind::Aborted)[0].stamp.as_secs_f64();
    assert!((aborted - 23.5).abs() < 0.15, "aborted at {aborted}");
    // The robot is stopped at the end.
    assert!(s.commands.last().is_some_and(|c| c.is_zero()));
}

#[test]
fn cancel_stops_the_robot_and_ends_the_run() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (cancel_tx, cancel_rx) = watch::channel(false);
    let _ = cancel_tx.send(true);
    let s = rt
        .block_on(run_robot(
            sim_run(killian(), vec![], &BRULE_NODES),
            cancel_rx,
        ))
        .unwrap();
    assert_eq!(s.state, ExecState::Cancelled);
    assert!(!s.reached);
    assert!(s.commands.iter().all(|c| c.is_zero()));
}

#[test]
fn brule_run_of_sim_killian_reaches_the_goal_passing_both_mutex_landmarks() {
    // What `brule run launch-configs/sim-killian.yaml --realtime false` does.
    let launch = killian();
    let rt = crate::sensors::clock::paused_clock_runtime();
    let (_cancel_tx, cancel_rx) = watch::channel(false);
    let options = RunOptions {
        realtime: Some(false),
        ..Default::default()
    };
    let (s, timer_wait_s) = rt.block_on(async {
        let t0 = tokio::time::Instant::now();
        let s = run_launch(launch, options, cancel_rx, false).await.unwrap();
        (s, t0.elapsed().as_secs_f64())
    });
    println!("{s}; waited {timer_wait_s} s on timers");
    assert!(s.reached, "{s}");
    assert!(
        s.plan_nodes.contains(&6) && s.plan_nodes.contains(&9),
        "BRULE's plan should pass both mutex landmarks: {s}"
    );
    assert_eq!(s.nodes_reached.last(), Some(&17));
    assert!(
        s.run_time_s > 5.0 * timer_wait_s,
        "not faster than real time: waited {timer_wait_s} s on timers: {s}"
    );
    assert!(s.final_error_true_m.unwrap() < 1.0, "{s}");
}

#[test]
fn presence_draws_follow_the_mutex() {
    let launch = killian();
    let map = Map::load(&launch.config.map).unwrap();
    let mut saw = [false; 2];
    for seed in 0..20 {
        let p = presence(&launch, &map, Some(seed)).unwrap();
        // Always-present tags are there; exactly one of the mutex pair.
        assert!([200, 201, 202].iter().all(|id| p.contains(id)));
        let (a, b) = (p.contains(&206), p.contains(&209));
        assert!(a ^ b, "seed {seed}: {p:?}");
        saw[usize::from(b)] = true;
    }
    assert_eq!(saw, [true, true]);
}

/// `brule run --log`: the log holds the metadata the re-estimate needs, the plan, every
/// odometry reading, and the raw frames only when `run.log_images` is on.
#[test]
fn run_logs_hold_the_run_and_raw_frames_only_when_asked() {
    use crate::runlog::{read_raw, read_run_log, topics};
    let dir = tempfile::tempdir().unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    for log_images in [false, true] {
        let mut launch = killian();
        launch.config.run.log_images = log_images;
        if let Some(sim) = launch.config.sim.as_mut() {
            sim.physics.max_duration_s = 4.0;
        }
        let path = dir.path().join(format!("images-{log_images}.mcap"));
        let (_cancel_tx, cancel_rx) = watch::channel(false);
        let options = RunOptions {
            realtime: Some(false),
            log: Some(path.clone()),
            masked_ids: Some(vec![209]),
            ..Default::default()
        };
        let s = rt
            .block_on(run_launch(launch, options, cancel_rx, false))
            .unwrap();
        assert!(s.log_error.is_none(), "{s}");
        let raw = read_raw(&path).unwrap();
        let images = raw
            .messages
            .iter()
            .filter(|m| m.topic == topics::image(0))
            .count();
        if log_images {
            assert!(images > 0, "no frames logged");
        } else {
            assert_eq!(images, 0);
        }
        let data = read_run_log(&path).unwrap();
        assert_eq!(data.metadata.ignored_tag_ids, vec![209]);
        assert!(!data.metadata.estimator.is_null() && !data.metadata.prior.is_null());
        assert_eq!(data.odometry.len() as u64, s.counts.odometry_received);
        assert!(data.final_plan().is_some());
    }
}

/// Spins a thread per core (twice over) until dropped: a loaded machine.
struct BusyLoad {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    threads: Vec<std::thread::JoinHandle<u64>>,
}

impl BusyLoad {
    fn start() -> Self {
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let n = std::thread::available_parallelism().map_or(2, |n| n.get()) * 2;
        let threads = (0..n)
            .map(|i| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = i as u64 + 1;
                    while !stop.load(Ordering::Relaxed) {
                        x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                    }
                    x
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for BusyLoad {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Faster than real time, a seeded run repeats bit for bit, even while every core is busy:
/// simulated time waits for every piece of work, and the estimation stage takes the inputs of
/// each instant in (stamp, source) order rather than in arrival order. Checked on the final
/// true and estimated poses, every command, and the run log's estimates, odometry,
/// detections and ground truth.
#[test]
fn a_seeded_simulated_run_repeats_bit_for_bit_under_load() {
    use crate::runlog::read_run_log;
    let dir = tempfile::tempdir().unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let _load = BusyLoad::start();
    let run = |i: usize| {
        let (_cancel_tx, cancel_rx) = watch::channel(false);
        let log = dir.path().join(format!("run{i}.mcap"));
        let options = RunOptions {
            realtime: Some(false),
            seed: Some(5),
            planner: Some(PlannerKind::BruleE),
            log: Some(log.clone()),
            ..Default::default()
        };
        let s = rt
            .block_on(run_launch(killian(), options, cancel_rx, false))
            .unwrap();
        (s, read_run_log(&log).unwrap())
    };
    let ((a, la), (b, lb)) = (run(0), run(1));
    assert!(a.reached && b.reached, "{a}\n{b}");
    let (ta, tb) = (a.truth.clone().unwrap(), b.truth.clone().unwrap());
    assert_eq!(ta.world_from_robot, tb.world_from_robot, "final true pose");
    assert_eq!(ta.stamp, tb.stamp);
    assert_eq!(a.final_estimate, b.final_estimate, "final estimate");
    assert_eq!(a.commands, b.commands, "every command");
    assert_eq!(a.counts, b.counts);
    assert_eq!(a.estimator_counts, b.estimator_counts);
    assert_eq!(la.estimates, lb.estimates);
    assert_eq!(la.odometry, lb.odometry);
    assert_eq!(la.detections, lb.detections);
    assert_eq!(la.ground_truth, lb.ground_truth);
    assert_eq!(la.commands, lb.commands);
    assert!(!la.estimates.is_empty() && !la.detections.is_empty());
}

/// The estimation stage's order of one instant's inputs: odometry first, then cameras by
/// index, whatever order they arrive in (tokio decides that).
#[test]
fn inputs_of_one_instant_reach_the_estimator_by_stamp_then_source() {
    use crate::sensors::{Clock, SimClock};
    use crate::types::OdometrySample;
    use stages::{EstimationInput, Held, StageContext};
    use std::sync::Arc;

    /// Records the order of the calls it gets.
    struct Order(Arc<parking_lot::Mutex<Vec<String>>>);
    impl StateEstimator for Order {
        fn name(&self) -> &str {
            "order"
        }
        fn push_odometry(
            &mut self,
            r: &crate::sensors::OdometryReading,
        ) -> Result<(), crate::estimation::RejectReason> {
            self.0.lock().push(format!("odom@{}", r.sample.stamp.nanos));
            Ok(())
        }
        fn push_detections(
            &mut self,
            camera: usize,
            stamp: Stamp,
            _d: Vec<RangeBearing>,
        ) -> Vec<crate::sensors::DetectionReport> {
            self.0.lock().push(format!("cam{camera}@{}", stamp.nanos));
            Vec::new()
        }
        fn advance(&mut self, _now: Stamp) -> Vec<f64> {
            Vec::new()
        }
        fn estimate(&self) -> Option<EstimateReport> {
            None
        }
        fn set_masked(&mut self, _ids: &[u32]) {}
        fn counts(&self) -> crate::estimation::EstimatorCounts {
            Default::default()
        }
    }

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let clock = SimClock::new(Stamp { nanos: 100 });
        let dyn_clock: Arc<dyn Clock> = Arc::new(clock.clone());
        let (_shutdown_tx, shutdown_rx) = watch::channel(false);
        let (record_tx, record_rx) = tokio::sync::mpsc::channel(1024);
        // Records hold the clock until recorded: a recorder must take them.
        let recorder = tokio::spawn(stages::Recorder::new(Box::new(NoObserver)).run(record_rx));
        let ctx = StageContext::new(
            dyn_clock.clone(),
            shutdown_rx,
            record_tx,
            Box::new(crate::sensors::NoTelemetry),
            3,
        );
        let calls = Arc::new(parking_lot::Mutex::new(Vec::new()));
        let (tx, rx) = tokio::sync::mpsc::channel(16);
        let (est_tx, _est_rx) = watch::channel(None);
        let stage = tokio::spawn(
            stages::Estimation::new(Box::new(Order(calls.clone()))).run(rx, est_tx, ctx),
        );
        let t = Stamp { nanos: 100 };
        let odometry = EstimationInput::Odometry(crate::sensors::OdometryReading {
            sample: OdometrySample {
                stamp: t,
                odom_from_robot: Pose2::identity(),
            },
            covariance_body: Matrix3::identity(),
            twist: None,
        });
        let frame = |camera| EstimationInput::Detections {
            camera,
            stamp: t,
            observations: Vec::new(),
        };
        // One message is still "on its way" (a detection on the blocking pool): its hold
        // keeps the stage waiting for it although the others are queued first.
        let late = dyn_clock.hold();
        for input in [frame(2), frame(0)] {
            tx.send(Held::new(input, &*dyn_clock)).await.unwrap();
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        assert!(
            calls.lock().is_empty(),
            "fed before the instant was complete"
        );
        tx.send(Held::new(odometry, &*dyn_clock)).await.unwrap();
        tx.send(Held::new(frame(1), &*dyn_clock)).await.unwrap();
        drop(late);
        clock.wait_idle().await;
        assert_eq!(
            *calls.lock(),
            vec!["odom@100", "cam0@100", "cam1@100", "cam2@100"]
        );
        drop(tx);
        stage.await.unwrap();
        recorder.await.unwrap();
    });
}

/// `run_launch` on a runtime of its own (what `brule run` does), to the end.
fn launch_blocking(launch: Launch, options: RunOptions) -> RunSummary {
    let (_cancel_tx, cancel_rx) = watch::channel(false);
    two_worker_runtime()
        .block_on(run_launch(launch, options, cancel_rx, false))
        .unwrap()
}

/// `sim.detection`: a 50 % miss rate loses about half the detections of the same seeded run,
/// and false positives report mapped ids at random places (rejected by the estimator's gate,
/// which the run's counts show); both draw nothing at rate 0 (the run is the perfect one).
#[test]
fn the_simulated_detector_misses_and_invents_at_its_configured_rates() {
    let run = |miss: f64, fp: f64| {
        let mut launch = killian();
        if let Some(s) = launch.config.sim.as_mut() {
            s.detection.miss_rate = miss;
            s.detection.false_positive_rate = fp;
        }
        let options = RunOptions {
            realtime: Some(false),
            seed: Some(3),
            ..Default::default()
        };
        launch_blocking(launch, options)
    };
    let perfect = run(0.0, 0.0);
    let again = run(0.0, 0.0);
    assert_eq!(perfect.counts.detections, again.counts.detections);
    let lossy = run(0.5, 0.0);
    let ratio = lossy.counts.detections as f64 / perfect.counts.detections as f64;
    assert!(
        (0.35..0.65).contains(&ratio),
        "{} of {}",
        lossy.counts.detections,
        perfect.counts.detections
    );
    let noisy = run(0.0, 0.5);
    assert!(
        noisy.counts.detections > perfect.counts.detections,
        "{noisy}"
    );
    assert!(noisy.estimator_counts.detections_rejected > 0, "{noisy}");
    assert!(noisy.reached && lossy.reached, "{noisy}\n{lossy}");
}

/// Replanning on the two-routes map: the declaration is logged with both figures of the
/// adoption gate, and a replan no better than carrying on is declined, not followed.
#[test]
fn a_replan_is_adopted_only_when_better_than_carrying_on_and_both_figures_are_logged() {
    let launch = |fraction: f64| {
        let mut l = Launch::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/launch-configs/sim-two-routes.yaml"
        )))
        .unwrap();
        l.config.planner.replan_adopt_fraction = fraction;
        l
    };
    let run = |l: Launch| {
        let options = RunOptions {
            realtime: Some(false),
            present_ids: Some(vec![302]),
            ..Default::default()
        };
        launch_blocking(l, options)
    };
    let s = run(launch(0.9));
    let replans = events_of(&s, RunEventKind::Replan);
    let adopted: Vec<_> = replans
        .iter()
        .filter(|e| e.message.contains("adopted"))
        .collect();
    assert_eq!(adopted.len(), 1, "{s}");
    assert!(
        adopted[0].message.contains("for the new plan against"),
        "{}",
        adopted[0].message
    );
    assert_eq!(s.counts.replans_declined, 0);
    // Demand a new plan 10^9 times better: the same declaration's replan is declined.
    let s = run(launch(1e-9));
    assert_eq!(s.counts.replans_declined, 1, "{s}");
    assert_eq!(s.counts.replans_adopted, 0, "{s}");
    assert!(
        events_of(&s, RunEventKind::Replan)
            .iter()
            .any(|e| e.message.contains("declined"))
    );
}

/// `run.patrol_until_s`: with patrol time left when the goal is reached the robot plans back
/// to the start and drives there (leg 2), then stops because the time is up; the summary's
/// goal is then the start, and the true error is measured there. The vitals sampler writes
/// its CSV alongside (a header with the pipeline's queues, a baseline and a last row).
#[test]
fn a_patrol_drives_back_to_the_start_when_time_is_left_and_samples_its_vitals() {
    let one_leg = launch_blocking(
        killian(),
        RunOptions {
            realtime: Some(false),
            ..Default::default()
        },
    );
    assert!(one_leg.reached, "{one_leg}");
    assert_eq!(one_leg.patrol_legs, None);
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("vitals.csv");
    let s = launch_blocking(
        killian(),
        RunOptions {
            realtime: Some(false),
            // Time left when the first leg ends, none when the second does.
            patrol_until_s: Some(one_leg.run_time_s + 0.5),
            vitals_csv: Some(csv.clone()),
            ..Default::default()
        },
    );
    println!("{s}");
    assert!(s.reached, "{s}");
    assert_eq!(s.patrol_legs, Some(2), "{s}");
    let map = Map::load(&killian().config.map).unwrap();
    let start = start_pose(&killian(), &map).unwrap();
    assert!((s.goal - Point2::from(start.translation.vector)).norm() < 1e-12);
    assert!(s.final_error_true_m.unwrap() < 1.0, "{s}");
    assert!(s.run_time_s > 1.5 * one_leg.run_time_s, "{s}");
    // Leg 1 is exactly the one-leg run (same seed, same plan).
    assert_eq!(s.plan_nodes, one_leg.plan_nodes);
    let said = |text: &str| s.events.iter().any(|e| e.message.contains(text));
    assert!(
        said("patrol: leg 1 done; planning leg 2 back to the start"),
        "{s}"
    );
    assert!(said("adopted: nodes") && said("starts patrol leg 2"), "{s}");
    assert!(!said("planning leg 3"), "{s}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.starts_with("wall_s,rss_kib,fds,threads,control_ticks,")
            && header.contains(",record_queue,estimation_queue,")
            && header.ends_with(",records_dropped,events_kept"),
        "{header}"
    );
    let table = crate::soak::VitalsTable::parse(&text, &csv).unwrap();
    assert!(table.rows.len() >= 2, "{text}");
    let ticks: f64 = table.column("control_ticks").iter().sum();
    assert!(ticks > 100.0, "{text}");
    assert!(
        table.column("rss_kib").iter().all(|&k| k > 1000.0),
        "{text}"
    );
}

/// A patrol longer than the simulation's time limit is refused before the run, naming both keys;
/// the last leg's end is the start after an even number of legs driven to their end, the goal
/// while an odd-numbered leg is under way.
#[test]
fn a_patrol_outliving_the_simulation_is_refused_and_the_last_leg_says_where_it_went() {
    let (_cancel_tx, cancel_rx) = watch::channel(false);
    let e = two_worker_runtime()
        .block_on(run_launch(
            killian(),
            RunOptions {
                realtime: Some(false),
                patrol_until_s: Some(600.0),
                ..Default::default()
            },
            cancel_rx,
            false,
        ))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("run.patrol_until_s") && e.contains("sim.physics.max_duration_s (600 s)"),
        "{e}"
    );
    // (legs driven to their end, reached) -> the last leg went back to the start?
    for (legs, reached, to_start) in [
        (1, true, false),
        (2, true, true),
        (3, true, false),
        (0, false, false),
        (1, false, true),
        (4, false, false),
    ] {
        assert_eq!(
            last_leg_returns_to_start(legs, reached),
            to_start,
            "{legs} {reached}"
        );
    }
}
