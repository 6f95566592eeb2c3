//! The tokio pipeline: camera tasks -> detection on the blocking pool -> estimator task ->
//! executor task (planner called once at the start) -> command sink, every hop a bounded
//! channel, every message carrying its time of validity and a clock [`Hold`].
//!
//! Backpressure: odometry is never dropped (it waits for the estimator); frames are dropped
//! and counted when the detector queue of their camera is full or when they are older than
//! `max_frame_age_s` by the time a detector is free. "No data" is never a hang: the executor
//! ticks on its own clock and the watchdog decides.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use nalgebra::Point2;
use tokio::sync::{mpsc, watch};

use super::estimator::{EstimatorCounts, StateEstimator};
use crate::execution::{
    ExecEvent, ExecState, Executor, ExecutorParams, Fault, FollowPath, InputStamps, WatchdogEvent,
};
use crate::sensors::{
    Camera, Clock, CommandSink, DetectionReport, EstimateReport, Frame, HealthLevel, HealthReport,
    Hold, Odometry, OdometryReading, PlanReport, SensorError, Telemetry, Ticker, VelocityCommand,
};
use crate::types::{RangeBearing, Stamp};

/// Turns a frame into range/bearing observations (libapriltag + camera model, or the
/// simulation's oracle). Runs on the blocking pool, one detector per camera.
pub trait FrameDetector: Send + 'static {
    /// The detections in `frame` (body-frame range and bearing, stamped with the frame).
    fn detect(&mut self, frame: &Frame) -> Result<Vec<RangeBearing>, String>;
}

/// Makes the plan once the first estimate is there.
pub type PlanFn = Box<dyn FnOnce(&EstimateReport) -> Result<PlanReport, String> + Send>;

/// Receives everything worth recording (the run log, progress printing). Called from several
/// tasks, one call at a time; must not block.
pub trait RunObserver: Send {
    /// A logged event.
    fn on_event(&mut self, _event: &RunEvent) {}
    /// An odometry reading as received (valid or not).
    fn on_odometry(&mut self, _reading: &OdometryReading, _accepted: bool) {}
    /// The detections of one frame, with masked flags.
    fn on_detections(&mut self, _detections: &[DetectionReport]) {}
    /// A new estimate.
    fn on_estimate(&mut self, _estimate: &EstimateReport) {}
    /// The plan.
    fn on_plan(&mut self, _plan: &PlanReport) {}
    /// A command sent to the robot, with the executor state it came from.
    fn on_command(&mut self, _command: &VelocityCommand, _state: ExecState) {}
    /// A camera frame as received, before detection (the run log keeps it if asked to).
    fn on_frame(&mut self, _frame: &Frame) {}
    /// The true robot pose, map frame (simulation only; see `logging::TruthTap`).
    fn on_ground_truth(&mut self, _stamp: Stamp, _map_from_robot: &crate::geometry::Pose2) {}
}

/// An observer that records nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;
impl RunObserver for NoObserver {}

/// What kind of event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RunEventKind {
    /// Run started.
    Started,
    /// Plan made (or planning failed).
    Plan,
    /// A plan node reached.
    NodeReached,
    /// The watchdog held the robot.
    WatchdogTripped,
    /// The watchdog released the robot.
    WatchdogCleared,
    /// An input was rejected (first of a burst; the rest are counted).
    InputRejected,
    /// Goal reached.
    GoalReached,
    /// Aborted.
    Aborted,
    /// Cancelled by the operator.
    Cancelled,
    /// A periodic progress line.
    Progress,
}

/// One line of the run's story.
#[derive(Clone, Debug, PartialEq)]
pub struct RunEvent {
    /// When (run clock).
    pub stamp: Stamp,
    /// What kind.
    pub kind: RunEventKind,
    /// In words.
    pub message: String,
    /// The estimate at the time, if any.
    pub estimate: Option<EstimateReport>,
    /// The stale inputs, for watchdog trips.
    pub faults: Vec<Fault>,
}

/// Pipeline knobs (from the launch config).
#[derive(Clone, Debug, PartialEq)]
pub struct PipelineParams {
    /// Executor, followers, watchdog.
    pub executor: ExecutorParams,
    /// Frames older than this when a detector is free are dropped, s.
    pub max_frame_age_s: f64,
    /// Frames queued per camera.
    pub queue_depth: usize,
    /// Abort if no estimate arrives within this long of the start, s.
    pub startup_timeout_s: f64,
    /// Progress line interval, s.
    pub progress_interval_s: f64,
    /// Tag ids the estimator ignores.
    pub masked_ids: Vec<u32>,
}

/// Counters of the pipeline (all inputs that were dropped, rejected or masked).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PipelineCounts {
    /// Odometry readings received.
    pub odometry_received: u64,
    /// Odometry readings rejected before the estimator (NaN/Inf, stamp not increasing).
    pub odometry_rejected: u64,
    /// Frames received, per camera.
    pub frames_received: Vec<u64>,
    /// Frames dropped because the camera's detector queue was full, per camera.
    pub frames_dropped_queue_full: Vec<u64>,
    /// Frames dropped as late (older than max_frame_age_s at the detector), per camera.
    pub frames_dropped_late: Vec<u64>,
    /// Frames the detector failed on.
    pub detector_errors: u64,
    /// Detections produced.
    pub detections: u64,
    /// Commands sent.
    pub commands_sent: u64,
    /// Zero commands sent while the executor was held by the watchdog.
    pub held_commands: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Sink errors.
    pub sink_errors: u64,
}

#[derive(Default)]
struct Shared {
    stamps: InputStamps,
    counts: PipelineCounts,
    last_odom_stamp: Option<Stamp>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The robot's sources and sinks.
pub struct RobotIo {
    /// The clock every task uses.
    pub clock: Arc<dyn Clock>,
    /// Cameras, index = camera id.
    pub cameras: Vec<Box<dyn Camera>>,
    /// Odometry.
    pub odometry: Box<dyn Odometry>,
    /// Command sink.
    pub sink: Box<dyn CommandSink>,
    /// Telemetry sink.
    pub telemetry: Box<dyn Telemetry>,
}

/// How the pipeline ended.
#[derive(Clone, Debug)]
pub struct PipelineOutcome {
    /// Final executor state (`Aborted` if it never started).
    pub state: ExecState,
    /// The plan, if one was made.
    pub plan: Option<PlanReport>,
    /// Every event.
    pub events: Vec<RunEvent>,
    /// Pipeline counters.
    pub counts: PipelineCounts,
    /// Estimator counters.
    pub estimator_counts: EstimatorCounts,
    /// The last estimate.
    pub final_estimate: Option<EstimateReport>,
    /// Run clock at the start and at the end.
    pub started: Stamp,
    /// Run clock at the end.
    pub ended: Stamp,
    /// Plan nodes reached, in order.
    pub nodes_reached: Vec<usize>,
    /// Why it failed, if it did.
    pub failure: Option<String>,
}

enum EstIn {
    Odometry(OdometryReading),
    Detections {
        camera: usize,
        stamp: Stamp,
        obs: Vec<RangeBearing>,
    },
}

type Observer = Arc<Mutex<Box<dyn RunObserver>>>;

/// Resolves once `cancel` is true; never if its sender is gone without cancelling.
async fn cancel_requested(cancel: &mut watch::Receiver<bool>) {
    loop {
        if *cancel.borrow_and_update() {
            return;
        }
        if cancel.changed().await.is_err() {
            if *cancel.borrow() {
                return;
            }
            std::future::pending::<()>().await;
        }
    }
}

/// Runs the pipeline until the executor reaches a terminal state (goal, abort, cancel) or a
/// source closes. `cancel` is the e-stop: true stops the robot and ends the run.
#[allow(clippy::too_many_arguments)]
pub async fn run_pipeline(
    io: RobotIo,
    detectors: Vec<Box<dyn FrameDetector>>,
    mut estimator: Box<dyn StateEstimator>,
    plan: PlanFn,
    params: PipelineParams,
    cancel: watch::Receiver<bool>,
    observer: Box<dyn RunObserver>,
) -> PipelineOutcome {
    let RobotIo {
        clock,
        cameras,
        mut odometry,
        mut sink,
        telemetry,
    } = io;
    let n_cam = cameras.len();
    let observer: Observer = Arc::new(Mutex::new(observer));
    let telemetry = Arc::new(Mutex::new(telemetry));
    let shared = Arc::new(Mutex::new(Shared {
        stamps: InputStamps {
            cameras: vec![None; n_cam],
            ..Default::default()
        },
        counts: PipelineCounts {
            frames_received: vec![0; n_cam],
            frames_dropped_queue_full: vec![0; n_cam],
            frames_dropped_late: vec![0; n_cam],
            ..Default::default()
        },
        ..Default::default()
    }));
    let events: Arc<Mutex<Vec<RunEvent>>> = Arc::default();
    let started = clock.now();
    let (shutdown_tx, shutdown_rx) = watch::channel(false);
    let (est_tx, mut est_rx) = mpsc::channel::<(EstIn, Hold)>(64);
    let (estimate_tx, estimate_rx) = watch::channel::<Option<EstimateReport>>(None);
    estimator.set_masked(&params.masked_ids);
    let log_event = {
        let events = events.clone();
        let observer = observer.clone();
        move |stamp: Stamp,
              kind: RunEventKind,
              message: String,
              estimate: Option<EstimateReport>,
              faults: Vec<Fault>| {
            match kind {
                RunEventKind::WatchdogTripped
                | RunEventKind::Aborted
                | RunEventKind::InputRejected => {
                    tracing::warn!("{message}")
                }
                _ => tracing::info!("{message}"),
            }
            let e = RunEvent {
                stamp,
                kind,
                message,
                estimate,
                faults,
            };
            lock(&observer).on_event(&e);
            lock(&events).push(e);
        }
    };
    let log_event = Arc::new(log_event);
    log_event(
        started,
        RunEventKind::Started,
        format!(
            "run started: {n_cam} cameras, estimator {}",
            estimator.name()
        ),
        None,
        Vec::new(),
    );

    // The executor's ticker is made before anything is spawned, so a simulated clock waits
    // for the executor's first tick.
    let mut ticker = Ticker::new(clock.clone(), 1.0 / params.executor.control_rate_hz);
    let rejected_burst = Arc::new(AtomicU64::new(0));

    let mut tasks = Vec::new();

    // Odometry task.
    {
        let shared = shared.clone();
        let est_tx = est_tx.clone();
        let clock = clock.clone();
        let mut shutdown = shutdown_rx.clone();
        let observer = observer.clone();
        let log_event = log_event.clone();
        let burst = rejected_burst.clone();
        tasks.push(tokio::spawn(async move {
            loop {
                let r = tokio::select! {
                    r = odometry.next_reading() => r,
                    _ = shutdown.changed() => break,
                };
                let reading = match r {
                    Ok(Some(r)) => r,
                    Ok(None) => continue,
                    Err(SensorError::Closed { .. }) => break,
                    Err(e) => {
                        tracing::warn!("odometry: {e}");
                        continue;
                    }
                };
                let accepted = {
                    let mut s = lock(&shared);
                    s.counts.odometry_received += 1;
                    let increasing = s.last_odom_stamp.is_none_or(|t| reading.sample.stamp > t);
                    let ok = reading.is_finite() && increasing;
                    if ok {
                        s.last_odom_stamp = Some(reading.sample.stamp);
                        s.stamps.odometry = Some(reading.sample.stamp);
                    } else {
                        s.counts.odometry_rejected += 1;
                    }
                    ok
                };
                lock(&observer).on_odometry(&reading, accepted);
                if !accepted {
                    // Log the first of a burst; the rest are counted.
                    if burst.fetch_add(1, Ordering::SeqCst) == 0 {
                        let why = if reading.is_finite() {
                            "stamp not increasing (frozen or reordered)"
                        } else {
                            "NaN/Inf"
                        };
                        log_event(
                            clock.now(),
                            RunEventKind::InputRejected,
                            format!("odometry rejected: {why}"),
                            None,
                            Vec::new(),
                        );
                    }
                    continue;
                }
                burst.store(0, Ordering::SeqCst);
                let hold = clock.hold();
                if est_tx.send((EstIn::Odometry(reading), hold)).await.is_err() {
                    break;
                }
            }
        }));
    }

    // Camera tasks and their detection workers.
    for (cam, mut detector) in cameras.into_iter().zip(detectors) {
        let index = cam.index();
        let (det_tx, mut det_rx) = mpsc::channel::<(Frame, Hold)>(params.queue_depth.max(1));
        {
            let shared = shared.clone();
            let clock = clock.clone();
            let mut shutdown = shutdown_rx.clone();
            let observer = observer.clone();
            let mut cam = cam;
            tasks.push(tokio::spawn(async move {
                loop {
                    let r = tokio::select! {
                        r = cam.next_frame() => r,
                        _ = shutdown.changed() => break,
                    };
                    let frame = match r {
                        Ok(Some(f)) => f,
                        Ok(None) => continue,
                        Err(SensorError::Closed { .. }) => break,
                        Err(e) => {
                            tracing::warn!("camera {}: {e}", cam.name());
                            continue;
                        }
                    };
                    let i = frame.camera();
                    {
                        let mut s = lock(&shared);
                        if let Some(c) = s.counts.frames_received.get_mut(i) {
                            *c += 1;
                        }
                        if let Some(st) = s.stamps.cameras.get_mut(i) {
                            *st = Some(st.map_or(frame.stamp(), |old| old.max(frame.stamp())));
                        }
                    }
                    lock(&observer).on_frame(&frame);
                    match det_tx.try_send((frame, clock.hold())) {
                        Ok(()) => {}
                        Err(mpsc::error::TrySendError::Full(_)) => {
                            let mut s = lock(&shared);
                            if let Some(c) = s.counts.frames_dropped_queue_full.get_mut(i) {
                                *c += 1;
                            }
                        }
                        Err(mpsc::error::TrySendError::Closed(_)) => break,
                    }
                }
            }));
        }
        {
            let shared = shared.clone();
            let clock = clock.clone();
            let est_tx = est_tx.clone();
            let max_age = params.max_frame_age_s;
            tasks.push(tokio::spawn(async move {
                while let Some((frame, hold)) = det_rx.recv().await {
                    let i = frame.camera();
                    let age = clock.now().seconds_since(frame.stamp());
                    if age > max_age {
                        let mut s = lock(&shared);
                        if let Some(c) = s.counts.frames_dropped_late.get_mut(i) {
                            *c += 1;
                        }
                        continue;
                    }
                    let stamp = frame.stamp();
                    let joined = tokio::task::spawn_blocking(move || {
                        let r = detector.detect(&frame);
                        (detector, r)
                    })
                    .await;
                    let Ok((d, result)) = joined else {
                        tracing::error!("camera {index}: the detector panicked; camera disabled");
                        break;
                    };
                    detector = d;
                    match result {
                        Ok(obs) => {
                            lock(&shared).counts.detections += obs.len() as u64;
                            if est_tx
                                .send((
                                    EstIn::Detections {
                                        camera: i,
                                        stamp,
                                        obs,
                                    },
                                    hold,
                                ))
                                .await
                                .is_err()
                            {
                                break;
                            }
                        }
                        Err(e) => {
                            lock(&shared).counts.detector_errors += 1;
                            tracing::warn!("camera {i}: detection failed: {e}");
                        }
                    }
                }
            }));
        }
    }
    drop(est_tx);

    // Estimator task.
    let estimator_task = {
        let telemetry = telemetry.clone();
        let observer = observer.clone();
        let shared = shared.clone();
        let clock = clock.clone();
        tokio::spawn(async move {
            while let Some((msg, hold)) = est_rx.recv().await {
                match msg {
                    EstIn::Odometry(r) => estimator.push_odometry(&r),
                    EstIn::Detections { camera, stamp, obs } => {
                        let reports = estimator.push_detections(camera, stamp, obs);
                        if !reports.is_empty() {
                            lock(&observer).on_detections(&reports);
                            if let Err(e) = lock(&telemetry).publish_detections(&reports) {
                                tracing::debug!("telemetry: {e}");
                            }
                        }
                    }
                }
                estimator.advance(clock.now());
                if let Some(e) = estimator.estimate() {
                    let newer = estimate_tx
                        .borrow()
                        .as_ref()
                        .is_none_or(|old| e.stamp > old.stamp);
                    if newer {
                        lock(&shared).stamps.estimate = Some(e.stamp);
                        lock(&observer).on_estimate(&e);
                        if let Err(err) = lock(&telemetry).publish_estimate(&e) {
                            tracing::debug!("telemetry: {err}");
                        }
                        let _ = estimate_tx.send(Some(e));
                    }
                }
                drop(hold);
            }
            estimator.counts()
        })
    };

    // Executor (this task).
    let mut failure = None;
    let mut plan_report = None;
    let mut nodes_reached = Vec::new();
    let mut state = ExecState::Aborted;
    let mut cancel = cancel;
    let first = loop {
        // A cancel must not wait for a tick: a simulated clock that stopped never gives one.
        let now = tokio::select! {
            now = ticker.tick() => now,
            () = cancel_requested(&mut cancel) => clock.now(),
        };
        if *cancel.borrow() {
            log_event(
                now,
                RunEventKind::Cancelled,
                "cancelled before the start".into(),
                None,
                Vec::new(),
            );
            state = ExecState::Cancelled;
            failure = Some("cancelled".to_string());
            break None;
        }
        // Start once every watched input (odometry, each camera, the estimate) is fresh.
        let s = lock(&shared).stamps.clone();
        let faults = crate::execution::Watchdog::new(params.executor.watchdog).faults(now, &s);
        if faults.is_empty()
            && let Some(e) = estimate_rx.borrow().clone()
        {
            break Some(e);
        }
        if now.seconds_since(started) > params.startup_timeout_s {
            let why: Vec<String> = faults.iter().map(|f| f.to_string()).collect();
            let msg = format!(
                "no estimate within {:.1} s of the start: {}",
                params.startup_timeout_s,
                why.join("; ")
            );
            log_event(now, RunEventKind::Aborted, msg.clone(), None, Vec::new());
            failure = Some(msg);
            break None;
        }
    };
    if let Some(first) = first {
        let now = clock.now();
        match plan(&first) {
            Err(e) => {
                let msg = format!("planning failed: {e}");
                log_event(
                    now,
                    RunEventKind::Plan,
                    msg.clone(),
                    Some(first.clone()),
                    Vec::new(),
                );
                failure = Some(msg);
            }
            Ok(p) => {
                log_event(
                    now,
                    RunEventKind::Plan,
                    format!("plan: nodes {:?}", p.node_ids),
                    Some(first.clone()),
                    Vec::new(),
                );
                lock(&observer).on_plan(&p);
                if let Err(e) = lock(&telemetry).publish_plan(&p) {
                    tracing::debug!("telemetry: {e}");
                }
                let points: Vec<Point2<f64>> = p
                    .map_from_waypoints
                    .iter()
                    .map(|w| Point2::from(w.translation.vector))
                    .collect();
                match FollowPath::new(p.node_ids.clone(), points) {
                    Err(e) => failure = Some(e.to_string()),
                    Ok(path) => {
                        plan_report = Some(p);
                        let mut ex = Executor::new(params.executor, path);
                        let mut last_progress = now;
                        loop {
                            // A cancel must not wait for a tick: a simulated clock that stopped never gives one.
                            let now = tokio::select! {
                                now = ticker.tick() => now,
                                () = cancel_requested(&mut cancel) => clock.now(),
                            };
                            let est = estimate_rx.borrow().clone();
                            let stamps = lock(&shared).stamps.clone();
                            let cancelled = *cancel.borrow();
                            let tick = ex.tick(
                                now,
                                est.as_ref().map(|e| &e.map_from_robot),
                                &stamps,
                                cancelled,
                            );
                            match sink.send_velocity(&tick.command) {
                                Ok(()) => lock(&shared).counts.commands_sent += 1,
                                Err(e) => {
                                    lock(&shared).counts.sink_errors += 1;
                                    tracing::warn!("command sink: {e}");
                                }
                            }
                            if tick.state == ExecState::Holding {
                                lock(&shared).counts.held_commands += 1;
                            }
                            lock(&observer).on_command(&tick.command, tick.state);
                            for ev in &tick.events {
                                let (kind, msg) = describe(ev, est.as_ref(), ex.path().len());
                                match ev {
                                    ExecEvent::NodeReached { node_id, .. } => {
                                        nodes_reached.push(*node_id)
                                    }
                                    ExecEvent::Watchdog(WatchdogEvent::Tripped(_)) => {
                                        lock(&shared).counts.watchdog_trips += 1;
                                        health(&telemetry, now, HealthLevel::Error, &msg);
                                    }
                                    ExecEvent::Watchdog(WatchdogEvent::Cleared { .. }) => {
                                        health(&telemetry, now, HealthLevel::Ok, &msg);
                                    }
                                    ExecEvent::Aborted(r) => failure = Some(r.to_string()),
                                    ExecEvent::Cancelled => failure = Some("cancelled".into()),
                                    ExecEvent::GoalReached { .. } => {}
                                }
                                let faults = match ev {
                                    ExecEvent::Watchdog(WatchdogEvent::Tripped(f)) => f.clone(),
                                    ExecEvent::Aborted(
                                        crate::execution::AbortReason::Watchdog(f),
                                    ) => f.clone(),
                                    _ => Vec::new(),
                                };
                                log_event(now, kind, msg, est.clone(), faults);
                            }
                            if now.seconds_since(last_progress) >= params.progress_interval_s {
                                last_progress = now;
                                if let Some(e) = &est {
                                    log_event(
                                        now,
                                        RunEventKind::Progress,
                                        format!(
                                            "t={:.1} s target node {} {}",
                                            now.seconds_since(started),
                                            ex.target(),
                                            pose_text(e)
                                        ),
                                        est.clone(),
                                        Vec::new(),
                                    );
                                }
                            }
                            if tick.state.is_terminal() {
                                state = tick.state;
                                break;
                            }
                        }
                    }
                }
            }
        }
    }
    let ended = clock.now();
    if let Err(e) = sink.stop(ended) {
        tracing::error!("could not stop the robot: {e}");
    }
    ticker.release();
    drop(ticker);
    let _ = shutdown_tx.send(true);
    for t in tasks {
        let _ = t.await;
    }
    let estimator_counts = estimator_task.await.unwrap_or_default();
    let counts = lock(&shared).counts.clone();
    let final_estimate = estimate_rx.borrow().clone();
    let events = lock(&events).clone();
    PipelineOutcome {
        state,
        plan: plan_report,
        events,
        counts,
        estimator_counts,
        final_estimate,
        started,
        ended,
        nodes_reached,
        failure,
    }
}

fn health(t: &Arc<Mutex<Box<dyn Telemetry>>>, stamp: Stamp, level: HealthLevel, msg: &str) {
    let r = HealthReport {
        stamp,
        name: "watchdog".into(),
        level,
        message: msg.to_string(),
    };
    if let Err(e) = lock(t).publish_health(&[r]) {
        tracing::debug!("telemetry: {e}");
    }
}

/// "pose (x, y, heading) sigma_xy" for progress lines.
pub fn pose_text(e: &EstimateReport) -> String {
    let p = e.map_from_robot.translation.vector;
    let c = e.covariance_body;
    let pos = c
        .fixed_view::<2, 2>(0, 0)
        .symmetric_eigenvalues()
        .max()
        .max(0.0)
        .sqrt();
    format!(
        "pose ({:.2}, {:.2}, {:.2} rad) sigma_xy {:.3} m sigma_theta {:.3} rad",
        p.x,
        p.y,
        e.map_from_robot.rotation.angle(),
        pos,
        c[(2, 2)].max(0.0).sqrt()
    )
}

fn describe(ev: &ExecEvent, est: Option<&EstimateReport>, n: usize) -> (RunEventKind, String) {
    let at = est.map(pose_text).unwrap_or_default();
    match ev {
        ExecEvent::NodeReached {
            path_index,
            node_id,
            ..
        } => (
            RunEventKind::NodeReached,
            format!("node {node_id} reached ({}/{}) {at}", path_index + 1, n),
        ),
        ExecEvent::Watchdog(WatchdogEvent::Tripped(f)) => {
            let why: Vec<String> = f.iter().map(|x| x.to_string()).collect();
            (
                RunEventKind::WatchdogTripped,
                format!("watchdog: holding still: {}", why.join("; ")),
            )
        }
        ExecEvent::Watchdog(WatchdogEvent::Cleared { held_s }) => (
            RunEventKind::WatchdogCleared,
            format!("watchdog: inputs fresh again after {held_s:.2} s; resuming"),
        ),
        ExecEvent::GoalReached { error_m } => (
            RunEventKind::GoalReached,
            format!("goal reached, estimated error {error_m:.3} m {at}"),
        ),
        ExecEvent::Aborted(r) => (RunEventKind::Aborted, format!("aborted: {r}")),
        ExecEvent::Cancelled => (RunEventKind::Cancelled, "cancelled by the operator".into()),
    }
}
