//! The runtime as stages: one type per stage, each in its own file, owning its state and run
//! as `async fn run(self, inputs, outputs, ctx) -> Report`, connected by bounded channels.
//! [`run_pipeline`] wires them; [`StageContext`] holds what they share (clock, shutdown,
//! watchdog stamps, events, telemetry, the recorder's queue).
//!
//! ```text
//!  camera_intake (per camera) --Frame, queue_depth, drop when full--> detection (per camera,
//!        |                                                             blocking pool)
//!        | marks the camera fresh                                          |
//!        v                                                                 | observations (64)
//!  odometry_intake --OdometryReading (64, never dropped)--> estimation <---+
//!                                                              | estimate (watch)
//!                                  plan request (1) +----------+
//!                         planning <----------------| execution (control clock, watchdog)
//!                 (blocking pool, budget) --plan (watch)--^   |
//!                                                             v commands
//!                                                           CommandSink
//!  every stage --Record (4096; full: dropped and counted)--> recorder --> RunObserver (run log)
//!  ground_truth_intake (a simulator's truth) --Record--> recorder
//!  input_health (the robot's report on its inputs, each period) --> Telemetry
//! ```
//!
//! When the execution stage ends, every stage is stopped and [`run_pipeline`] hands the command
//! sink and the observer back ([`HandedBack`]) with the outcome.
//!
//! Every message carries a clock [`Hold`](crate::sensors::Hold): under a simulated clock time
//! does not move on until the work it triggered is done, and the estimation stage feeds the
//! inputs of one instant in a fixed order, so a seeded simulated run repeats bit for bit.

pub mod camera_intake;
pub mod context;
pub mod detection;
pub mod estimation;
pub mod execution;
pub mod ground_truth_intake;
pub mod input_health;
pub mod messages;
pub mod odometry_intake;
pub mod planning;
pub mod recorder;

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

pub use camera_intake::{CameraIntake, CameraIntakeReport};
pub use context::StageContext;
pub use detection::{DetectError, Detection, DetectionStageReport, DetectorCounts, FrameDetector};
pub use estimation::{Estimation, EstimationInput, EstimationReport, PresenceFacts};
pub use execution::{Execution, ExecutionInputs, ExecutionReport, pose_text};
pub use ground_truth_intake::GroundTruthIntake;
pub use input_health::InputHealth;
pub use messages::{Held, Record};
pub use odometry_intake::{OdometryIntake, OdometryIntakeReport};
pub use planning::{PlanError, PlanFn, PlanRequest, PlanUpdate, Planning, PlanningReport};
pub use recorder::{RECORD_QUEUE_DEPTH, Recorder, RecorderReport};

use crate::estimation::{EstimatorCounts, PresenceTracker, StateEstimator};
use crate::execution::{ExecState, ExecutorParams};
use crate::runtime::vitals::{ControlTiming, Gauge, TimingTotals, VitalsSampler};
use crate::runtime::{NoObserver, RunEvent, RunEventKind, RunObserver};
use crate::sensors::{
    Camera, Clock, CommandSink, EstimateReport, GroundTruthSource, InputHealthSource, Odometry,
    PlanReport, Telemetry, Ticker,
};
use crate::types::Stamp;

/// Inputs queued for the estimation stage (odometry waits when it is full; it never is for
/// long: the estimator takes microseconds per input).
pub const ESTIMATION_QUEUE_DEPTH: usize = 64;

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
    /// Wall time the planner may take before the run fails (`None`: no limit).
    pub plan_budget_s: Option<f64>,
    /// Hand every raw frame to the observer (the run log keeps images only when asked).
    pub record_frames: bool,
    /// Patrol until this much run time has passed since the start, s (`run.patrol_until_s`;
    /// `None`: one leg, start to goal).
    pub patrol_until_s: Option<f64>,
    /// Sample the process's vitals into a CSV file (`run.vitals_csv`).
    pub vitals: Option<VitalsParams>,
}

/// Where and how often the vitals are sampled ([`crate::runtime::vitals`]).
#[derive(Clone, Debug, PartialEq)]
pub struct VitalsParams {
    /// The CSV file.
    pub csv: std::path::PathBuf,
    /// Wall time between rows, s.
    pub interval_s: f64,
}

/// Counters of the pipeline (all inputs that were dropped or failed outside the estimator).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PipelineCounts {
    /// Odometry readings received.
    pub odometry_received: u64,
    /// Frames received, per camera.
    pub frames_received: Vec<u64>,
    /// Frames dropped because the camera's detector queue was full, per camera.
    pub frames_dropped_queue_full: Vec<u64>,
    /// Frames dropped as late (older than max_frame_age_s at the detector), per camera.
    pub frames_dropped_late: Vec<u64>,
    /// Errors reported by the sources (odometry and cameras; other than closing).
    pub source_errors: u64,
    /// Frames the detector failed on.
    pub detector_errors: u64,
    /// Detections produced.
    pub detections: u64,
    /// The detectors' own counters, summed over cameras.
    pub detector: DetectorCounts,
    /// Commands sent.
    pub commands_sent: u64,
    /// Zero commands sent while the executor was held by the watchdog.
    pub held_commands: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Sink errors.
    pub sink_errors: u64,
    /// Telemetry publications (estimate, plan, detections, health) that failed.
    pub telemetry_errors: u64,
    /// Records dropped because the recorder's queue was full (missing from the run log).
    pub records_dropped: u64,
    /// Presence declarations (replanning on observed presence).
    pub presence_declarations: u64,
    /// Replans asked for after a declaration.
    pub replans_requested: u64,
    /// Of those, replans that failed or ran over budget (the current plan stayed).
    pub replans_failed: u64,
    /// Of those, replans declined as no better than carrying on with the current plan.
    pub replans_declined: u64,
    /// Replans that changed the route and were switched to.
    pub replans_adopted: u64,
}

impl PipelineCounts {
    /// The execution stage's counts, with room for `n_cameras` cameras' counts.
    fn of_execution(e: &ExecutionReport, n_cameras: usize) -> Self {
        Self {
            commands_sent: e.commands_sent,
            held_commands: e.held_commands,
            watchdog_trips: e.watchdog_trips,
            sink_errors: e.sink_errors,
            replans_requested: e.replans_requested,
            replans_failed: e.replans_failed,
            replans_declined: e.replans_declined,
            replans_adopted: e.replans.len() as u64,
            frames_received: vec![0; n_cameras],
            frames_dropped_queue_full: vec![0; n_cameras],
            frames_dropped_late: vec![0; n_cameras],
            ..Default::default()
        }
    }

    /// Folds in the odometry intake's report.
    fn add_odometry_intake(&mut self, r: &OdometryIntakeReport) {
        self.odometry_received = r.received;
        self.source_errors += r.source_errors;
    }

    /// Folds in one camera intake's report.
    fn add_camera_intake(&mut self, r: &CameraIntakeReport) {
        if let Some(c) = self.frames_received.get_mut(r.camera) {
            *c += r.received;
        }
        if let Some(c) = self.frames_dropped_queue_full.get_mut(r.camera) {
            *c += r.dropped_queue_full;
        }
        self.source_errors += r.source_errors;
    }

    /// Folds in one detection stage's report.
    fn add_detection(&mut self, r: &DetectionStageReport) {
        if let Some(c) = self.frames_dropped_late.get_mut(r.camera) {
            *c += r.dropped_late;
        }
        self.detector_errors += r.errors + u64::from(r.panicked);
        self.detections += r.detections;
        self.detector += r.detector;
    }
}

/// The robot's sources and sinks.
pub struct RobotIo {
    /// The clock every stage uses.
    pub clock: Arc<dyn Clock>,
    /// Cameras, index = camera id.
    pub cameras: Vec<Box<dyn Camera>>,
    /// Odometry.
    pub odometry: Box<dyn Odometry>,
    /// Command sink.
    pub sink: Box<dyn CommandSink>,
    /// Telemetry sink.
    pub telemetry: Box<dyn Telemetry>,
    /// The transport's own counters (DDS samples lost...), sampled with the vitals.
    pub gauges: Vec<Gauge>,
    /// The robot's report on its own inputs, published once a period (a ROS robot's topics).
    pub input_health: Option<Box<dyn InputHealthSource>>,
    /// A simulator's true pose, recorded in the run log (hardware-in-the-loop runs).
    pub ground_truth: Option<Box<dyn GroundTruthSource>>,
}

/// What the pipeline hands back when it ends, so that its caller can say the last word to the
/// robot: the command sink (a final stop) and the observer (which logs it).
pub struct HandedBack {
    /// The robot's command sink, after the execution stage's stop.
    pub sink: Box<dyn CommandSink>,
    /// The run's observer, after every stage's records.
    pub observer: Box<dyn RunObserver>,
}

/// How the pipeline ended.
#[derive(Clone, Debug)]
pub struct PipelineOutcome {
    /// Final executor state (`Aborted` if it never started).
    pub state: ExecState,
    /// The first plan, if one was made.
    pub plan: Option<PlanReport>,
    /// The replans switched to, in order.
    pub replans: Vec<PlanReport>,
    /// Every event.
    pub events: Vec<RunEvent>,
    /// Pipeline counters.
    pub counts: PipelineCounts,
    /// Estimator counters.
    pub estimator_counts: EstimatorCounts,
    /// The noise-model check (windowed NIS) at the end; `None` without updates.
    pub consistency: Option<crate::estimation::NisStatus>,
    /// Every presence declaration, in order (replanning on observed presence).
    pub declarations: Vec<crate::estimation::Declaration>,
    /// The last estimate.
    pub final_estimate: Option<EstimateReport>,
    /// Run clock at the start.
    pub started: Stamp,
    /// Run clock at the end.
    pub ended: Stamp,
    /// Plan nodes reached, in order.
    pub nodes_reached: Vec<usize>,
    /// Why it failed, if it did.
    pub failure: Option<String>,
    /// Legs driven to their end (1 for a run that reached its goal; more on patrol).
    pub legs_completed: u64,
    /// The control loop's wall-clock timing over the run.
    pub control_timing: TimingTotals,
}

/// Everything one run of the pipeline is made of: the robot's inputs and outputs, one detector
/// per camera (in the cameras' order), the estimator, the planner, and who hears the run.
pub struct Pipeline {
    /// The robot's clock, sensors, command sink and telemetry.
    pub io: RobotIo,
    /// One detector per camera of `io`, in the same order.
    pub detectors: Vec<Box<dyn FrameDetector>>,
    /// The state estimator the estimation stage runs.
    pub estimator: Box<dyn StateEstimator>,
    /// With a tracker the run replans on observed presence (`planner.replan_on_observation`).
    pub presence: Option<PresenceTracker>,
    /// The planner the planning stage calls.
    pub plan: PlanFn,
    /// Rates, queue depths, limits.
    pub params: PipelineParams,
    /// The e-stop: true stops the robot and ends the run.
    pub cancel: watch::Receiver<bool>,
    /// Gets every record through the recorder stage; dropped once the run has ended.
    pub observer: Box<dyn RunObserver>,
}

/// The intake and detection stages of a run: odometry, and per camera its intake and its
/// detection stage.
struct IntakeTasks {
    odometry: JoinHandle<OdometryIntakeReport>,
    cameras: Vec<JoinHandle<CameraIntakeReport>>,
    detections: Vec<JoinHandle<DetectionStageReport>>,
}

impl IntakeTasks {
    /// Spawns the odometry intake and, for each camera with its detector, its intake and
    /// detection stages, all feeding `estimation`; each queue gets a vitals gauge.
    fn spawn(
        odometry: Box<dyn Odometry>,
        cameras: Vec<(Box<dyn Camera>, Box<dyn FrameDetector>)>,
        params: &PipelineParams,
        estimation: &mpsc::Sender<Held<EstimationInput>>,
        ctx: &StageContext,
        gauges: &mut Vec<Gauge>,
    ) -> Self {
        let odometry =
            tokio::spawn(OdometryIntake::new(odometry).run(estimation.clone(), ctx.clone()));
        let mut intakes = Vec::with_capacity(cameras.len());
        let mut detections = Vec::with_capacity(cameras.len());
        for (camera, detector) in cameras {
            let index = camera.index();
            let (frame_tx, frame_rx) = mpsc::channel(params.queue_depth.max(1));
            gauges.push(Gauge::queue(
                format!("frame_queue_{index}"),
                frame_tx.downgrade(),
            ));
            intakes.push(tokio::spawn(
                CameraIntake::new(camera, params.record_frames).run(frame_tx, ctx.clone()),
            ));
            detections.push(tokio::spawn(
                Detection::new(index, detector, params.max_frame_age_s).run(
                    frame_rx,
                    estimation.clone(),
                    ctx.clone(),
                ),
            ));
        }
        Self {
            odometry,
            cameras: intakes,
            detections,
        }
    }

    /// Waits for every stage (they end at shutdown) and folds their reports into the run's
    /// counts, with the execution stage's.
    async fn counts(self, execution: &ExecutionReport, n_cameras: usize) -> PipelineCounts {
        let mut counts = PipelineCounts::of_execution(execution, n_cameras);
        if let Ok(r) = self.odometry.await {
            counts.add_odometry_intake(&r);
        }
        for t in self.cameras {
            if let Ok(r) = t.await {
                counts.add_camera_intake(&r);
            }
        }
        for t in self.detections {
            if let Ok(r) = t.await {
                counts.add_detection(&r);
            }
        }
        counts
    }
}

/// Runs the pipeline until the execution stage reaches a terminal state (goal, abort,
/// cancel); hands back the sink and the observer with the outcome.
pub async fn run_pipeline(pipeline: Pipeline) -> (PipelineOutcome, HandedBack) {
    let Pipeline {
        io,
        detectors,
        mut estimator,
        presence,
        plan,
        params,
        cancel,
        observer,
    } = pipeline;
    let RobotIo {
        clock,
        cameras,
        odometry,
        sink,
        telemetry,
        gauges: transport_gauges,
        input_health,
        ground_truth,
    } = io;
    let n_cam = cameras.len();
    let started = clock.now();
    let (shutdown_tx, shutdown_rx) = watch::channel(false);
    let (record_tx, record_rx) = mpsc::channel(RECORD_QUEUE_DEPTH);
    let mut gauges = vec![Gauge::queue("record_queue", record_tx.downgrade())];
    let timing = Arc::new(ControlTiming::new(1.0 / params.executor.control_rate_hz));
    let vitals_shutdown = shutdown_rx.clone();
    let ctx = StageContext::new(clock.clone(), shutdown_rx, record_tx, telemetry, n_cam);
    let view = ctx.view();
    estimator.set_masked(&params.masked_ids);
    ctx.event(
        started,
        RunEventKind::Started,
        format!(
            "run started: {n_cam} cameras, estimator {}",
            estimator.name()
        ),
        None,
        Vec::new(),
    );
    // The control ticker is made before anything is spawned, so a simulated clock waits for
    // the execution stage's first tick.
    let ticker = Ticker::new(clock.clone(), 1.0 / params.executor.control_rate_hz);
    let input_health = input_health
        .map(|source| tokio::spawn(InputHealth::new(source, clock.clone()).run(ctx.clone())));
    let ground_truth =
        ground_truth.map(|source| tokio::spawn(GroundTruthIntake::new(source).run(ctx.clone())));
    let recorder = tokio::spawn(Recorder::new(observer).run(record_rx));

    let (est_tx, est_rx) = mpsc::channel(ESTIMATION_QUEUE_DEPTH);
    gauges.push(Gauge::queue("estimation_queue", est_tx.downgrade()));
    let intake = IntakeTasks::spawn(
        odometry,
        cameras.into_iter().zip(detectors).collect(),
        &params,
        &est_tx,
        &ctx,
        &mut gauges,
    );
    drop(est_tx);
    let (estimate_tx, estimate_rx) = watch::channel(None);
    let (facts_tx, facts_rx) = watch::channel(None);
    let mut estimation = Estimation::new(estimator);
    if let Some(tracker) = presence {
        estimation = estimation.with_presence(tracker, facts_tx);
    }
    let estimation_task = tokio::spawn(estimation.run(est_rx, estimate_tx, ctx.clone()));
    let (request_tx, request_rx) = mpsc::channel(1);
    let (plan_tx, plan_rx) = watch::channel(None);
    let budget = params
        .plan_budget_s
        .filter(|b| b.is_finite() && *b > 0.0)
        .and_then(|b| Duration::try_from_secs_f64(b).ok());
    let planning_task =
        tokio::spawn(Planning::new(plan, budget).run(request_rx, plan_tx, ctx.clone()));
    let vitals_task = params
        .vitals
        .as_ref()
        .map(|v| spawn_vitals(v, &ctx, &timing, gauges, transport_gauges, vitals_shutdown));

    let (execution, sink) = Execution::new(
        sink,
        params.executor,
        ticker,
        started,
        params.startup_timeout_s,
        params.progress_interval_s,
    )
    .with_patrol(params.patrol_until_s)
    .with_timing(timing.clone())
    .run(
        ExecutionInputs {
            estimates: estimate_rx.clone(),
            plans: plan_rx,
            cancel,
            presence: facts_rx.clone(),
        },
        request_tx,
        ctx.clone(),
    )
    .await;

    Running {
        shutdown: shutdown_tx,
        vitals: vitals_task,
        reporters: [input_health, ground_truth].into_iter().flatten().collect(),
        intake,
        estimation: estimation_task,
        planning: planning_task,
        recorder,
        ctx,
        view,
        estimates: estimate_rx,
        facts: facts_rx,
        started,
        timing,
        n_cameras: n_cam,
    }
    .finish(execution, sink)
    .await
}

/// Spawns the vitals sampler on the queues' `gauges`, the context's own counters and the
/// transport's gauges, in that order (the CSV's columns); it ends at shutdown, returning the
/// rows written.
fn spawn_vitals(
    params: &VitalsParams,
    ctx: &StageContext,
    timing: &Arc<ControlTiming>,
    mut gauges: Vec<Gauge>,
    transport: Vec<Gauge>,
    shutdown: watch::Receiver<bool>,
) -> JoinHandle<Result<u64, crate::runtime::vitals::VitalsError>> {
    let counts = ctx.view();
    gauges.push(Gauge::new("records_dropped", move || {
        counts.records_dropped()
    }));
    let counts = ctx.view();
    gauges.push(Gauge::new("events_kept", move || {
        counts.event_count() as u64
    }));
    gauges.extend(transport);
    let sampler = VitalsSampler::new(&params.csv, params.interval_s, timing.clone(), gauges);
    tokio::spawn(sampler.run(shutdown))
}

/// The stages of a run once spawned, and what is read from them when it ends.
struct Running {
    shutdown: watch::Sender<bool>,
    vitals: Option<JoinHandle<Result<u64, crate::runtime::vitals::VitalsError>>>,
    /// The robot's own reporters (input health, ground truth), when it has them.
    reporters: Vec<JoinHandle<u64>>,
    intake: IntakeTasks,
    estimation: JoinHandle<EstimationReport>,
    planning: JoinHandle<PlanningReport>,
    recorder: JoinHandle<(RecorderReport, Box<dyn RunObserver>)>,
    ctx: StageContext,
    view: context::ContextView,
    estimates: watch::Receiver<Option<EstimateReport>>,
    facts: watch::Receiver<Option<PresenceFacts>>,
    started: Stamp,
    timing: Arc<ControlTiming>,
    n_cameras: usize,
}

impl Running {
    /// Once the execution stage has ended: stops the intake stages (the others end as their
    /// inputs close), folds every report into the outcome, and hands back the sink and the
    /// observer.
    async fn finish(
        self,
        execution: ExecutionReport,
        sink: Box<dyn CommandSink>,
    ) -> (PipelineOutcome, HandedBack) {
        let _ = self.shutdown.send(true);
        if let Some(task) = self.vitals {
            match task.await {
                Ok(Ok(rows)) => tracing::info!("vitals: {rows} rows written"),
                Ok(Err(e)) => tracing::error!("vitals: {e}"),
                Err(e) => tracing::error!("vitals sampler: {e}"),
            }
        }
        for task in self.reporters {
            if let Err(e) = task.await {
                tracing::error!("robot report stage: {e}");
            }
        }
        let mut counts = self.intake.counts(&execution, self.n_cameras).await;
        let estimation = self.estimation.await.unwrap_or_default();
        // A plan still being made when the run ended is not waited for (the blocking job
        // finishes on its own; its outcome is not needed any more).
        self.planning.abort();
        if let Err(e) = self.planning.await
            && e.is_panic()
        {
            tracing::error!("planning stage: {e}");
        }
        let declarations = self
            .facts
            .borrow()
            .as_ref()
            .map(|f| f.declarations.clone())
            .unwrap_or_default();
        counts.presence_declarations = declarations.len() as u64;
        drop(self.ctx);
        let observer: Box<dyn RunObserver> = match self.recorder.await {
            Ok((_, observer)) => observer,
            Err(e) => {
                tracing::error!("recorder stage: {e}");
                Box::new(NoObserver)
            }
        };
        counts.telemetry_errors = self.view.telemetry_errors();
        counts.records_dropped = self.view.records_dropped();
        let final_estimate = self.estimates.borrow().clone();
        let outcome = PipelineOutcome {
            state: execution.state,
            plan: execution.plan,
            replans: execution.replans,
            events: self.view.events(),
            counts,
            estimator_counts: estimation.counts,
            consistency: estimation.consistency,
            declarations,
            final_estimate,
            started: self.started,
            ended: execution.ended,
            nodes_reached: execution.nodes_reached,
            failure: execution.failure,
            legs_completed: execution.legs_completed,
            control_timing: self.timing.totals(),
        };
        (outcome, HandedBack { sink, observer })
    }
}
