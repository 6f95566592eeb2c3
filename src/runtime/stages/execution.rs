//! Execution, on the control clock: waits until every watched input is fresh and an estimate
//! exists, asks the planning stage for a plan from that estimate, then ticks the
//! [`Executor`] (followers, goal and progress checks, watchdog on every input) every control
//! period and sends its command to the robot. Ends on a terminal state (goal, abort, cancel),
//! always with a stop command.
//!
//! Nothing here waits on data: every tick reads the latest estimate and input stamps, and the
//! watchdog decides what a missing or late input means.

use nalgebra::Point2;
use tokio::sync::{mpsc, watch};

use super::context::{Held, StageContext};
use super::planning::PlanUpdate;
use super::recorder::Record;
use crate::execution::{
    AbortReason, ExecEvent, ExecState, Executor, ExecutorParams, FollowPath, Watchdog,
    WatchdogEvent,
};
use crate::runtime::RunEventKind;
use crate::sensors::{
    CommandSink, EstimateReport, HealthLevel, HealthReport, PlanReport, Ticker, VelocityCommand,
};
use crate::types::Stamp;

/// The execution stage.
pub struct Execution {
    sink: Box<dyn CommandSink>,
    params: ExecutorParams,
    ticker: Ticker,
    started: Stamp,
    startup_timeout_s: f64,
    progress_interval_s: f64,
}

/// What the execution stage reads.
pub struct ExecutionInputs {
    /// The latest estimate.
    pub estimates: watch::Receiver<Option<EstimateReport>>,
    /// The planning stage's outcomes.
    pub plans: watch::Receiver<Option<PlanUpdate>>,
    /// The operator's stop: true cancels the run.
    pub cancel: watch::Receiver<bool>,
}

/// How execution ended.
#[derive(Clone, Debug)]
pub struct ExecutionReport {
    /// Final executor state (`Aborted` if it never started).
    pub state: ExecState,
    /// The plan followed, if one was made.
    pub plan: Option<PlanReport>,
    /// Plan nodes reached, in order.
    pub nodes_reached: Vec<usize>,
    /// Why it failed, if it did.
    pub failure: Option<String>,
    /// Run clock when it ended (the stop command's stamp).
    pub ended: Stamp,
    /// Commands sent.
    pub commands_sent: u64,
    /// Zero commands sent while the executor was held by the watchdog.
    pub held_commands: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Commands the sink refused.
    pub sink_errors: u64,
}

enum Phase {
    /// Waiting for fresh inputs and a first estimate.
    Starting,
    /// Waiting for the planning stage (zero commands meanwhile).
    Planning { requested_at: Stamp },
    /// Following the plan.
    Following {
        executor: Box<Executor>,
        last_progress: Stamp,
    },
}

impl Execution {
    /// Commands `sink` on `ticker`'s clock (made before any stage is spawned, so that a
    /// simulated clock waits for the first tick). `started` is the run's start.
    pub fn new(
        sink: Box<dyn CommandSink>,
        params: ExecutorParams,
        ticker: Ticker,
        started: Stamp,
        startup_timeout_s: f64,
        progress_interval_s: f64,
    ) -> Self {
        Self {
            sink,
            params,
            ticker,
            started,
            startup_timeout_s,
            progress_interval_s,
        }
    }

    /// Runs until a terminal state; the robot is sent a stop before this returns.
    pub async fn run(
        mut self,
        inputs: ExecutionInputs,
        plan_requests: mpsc::Sender<Held<EstimateReport>>,
        ctx: StageContext,
    ) -> ExecutionReport {
        let ExecutionInputs {
            estimates,
            plans,
            mut cancel,
        } = inputs;
        let mut report = ExecutionReport {
            state: ExecState::Aborted,
            plan: None,
            nodes_reached: Vec::new(),
            failure: None,
            ended: self.started,
            commands_sent: 0,
            held_commands: 0,
            watchdog_trips: 0,
            sink_errors: 0,
        };
        let mut phase = Phase::Starting;
        loop {
            // A cancel must not wait for a tick: a simulated clock that stopped never gives one.
            let now = tokio::select! {
                now = self.ticker.tick() => now,
                () = cancel_requested(&mut cancel) => ctx.now(),
            };
            let cancelled = *cancel.borrow();
            if let Phase::Starting | Phase::Planning { .. } = phase
                && cancelled
            {
                ctx.event(
                    now,
                    RunEventKind::Cancelled,
                    "cancelled before the start".into(),
                    None,
                    Vec::new(),
                );
                report.state = ExecState::Cancelled;
                report.failure = Some("cancelled".into());
                break;
            }
            match &mut phase {
                Phase::Starting => {
                    // Start once every watched input (odometry, each camera, the estimate) is fresh.
                    let faults = Watchdog::new(self.params.watchdog).faults(now, &ctx.stamps());
                    let estimate = estimates.borrow().clone();
                    if faults.is_empty()
                        && let Some(e) = estimate
                    {
                        let request = Held::new(e, &**ctx.clock());
                        if plan_requests.send(request).await.is_err() {
                            report.failure = Some("the planning stage is gone".into());
                            break;
                        }
                        phase = Phase::Planning { requested_at: now };
                        continue;
                    }
                    if now.seconds_since(self.started) > self.startup_timeout_s {
                        let why: Vec<String> = faults.iter().map(|f| f.to_string()).collect();
                        let msg = format!(
                            "no estimate within {:.1} s of the start: {}",
                            self.startup_timeout_s,
                            why.join("; ")
                        );
                        ctx.event(now, RunEventKind::Aborted, msg.clone(), None, Vec::new());
                        report.failure = Some(msg);
                        break;
                    }
                }
                Phase::Planning { requested_at } => {
                    let update = plans.borrow().clone();
                    let Some(update) = update else {
                        // The robot stands still while the planner works.
                        let stop = VelocityCommand::zero(
                            now,
                            now.plus_secs(self.params.command_timeout_s),
                        );
                        self.send(&stop, ExecState::Holding, &mut report, &ctx);
                        continue;
                    };
                    let plan = match update.result {
                        Ok(p) => p,
                        Err(e) => {
                            report.failure = Some(format!("planning failed: {e}"));
                            break;
                        }
                    };
                    let points: Vec<Point2<f64>> = plan
                        .map_from_waypoints
                        .iter()
                        .map(|w| Point2::from(w.translation.vector))
                        .collect();
                    match FollowPath::new(plan.node_ids.clone(), points) {
                        Err(e) => {
                            report.failure = Some(e.to_string());
                            break;
                        }
                        Ok(path) => {
                            report.plan = Some(plan);
                            let requested_at = *requested_at;
                            phase = Phase::Following {
                                executor: Box::new(Executor::new(self.params, path)),
                                last_progress: requested_at,
                            };
                        }
                    }
                }
                Phase::Following { .. } => {}
            }
            if let Phase::Following {
                executor,
                last_progress,
            } = &mut phase
            {
                let done = self.follow(
                    now,
                    cancelled,
                    executor,
                    last_progress,
                    &estimates,
                    &mut report,
                    &ctx,
                );
                if done {
                    break;
                }
            }
        }
        let ended = ctx.now();
        report.ended = ended;
        if let Err(e) = self.sink.stop(ended) {
            tracing::error!("could not stop the robot: {e}");
        }
        // The run log ends with the stop, whatever ended the run (goal, abort, cancel, signal).
        let stop = VelocityCommand::zero(ended, ended);
        ctx.record(Record::Command(stop, report.state));
        self.ticker.release();
        report
    }

    /// One control period of following; true once the executor is in a terminal state.
    #[allow(clippy::too_many_arguments)]
    fn follow(
        &mut self,
        now: Stamp,
        cancelled: bool,
        ex: &mut Executor,
        last_progress: &mut Stamp,
        estimates: &watch::Receiver<Option<EstimateReport>>,
        report: &mut ExecutionReport,
        ctx: &StageContext,
    ) -> bool {
        let est = estimates.borrow().clone();
        let stamps = ctx.stamps();
        let tick = ex.tick(
            now,
            est.as_ref().map(|e| &e.map_from_robot),
            &stamps,
            cancelled,
        );
        self.send(&tick.command, tick.state, report, ctx);
        if tick.state == ExecState::Holding {
            report.held_commands += 1;
        }
        for ev in &tick.events {
            let (kind, msg) = describe(ev, est.as_ref(), ex.path().len());
            match ev {
                ExecEvent::NodeReached { node_id, .. } => report.nodes_reached.push(*node_id),
                ExecEvent::Watchdog(WatchdogEvent::Tripped(_)) => {
                    report.watchdog_trips += 1;
                    health(ctx, now, HealthLevel::Error, &msg);
                }
                ExecEvent::Watchdog(WatchdogEvent::Cleared { .. }) => {
                    health(ctx, now, HealthLevel::Ok, &msg);
                }
                ExecEvent::Aborted(r) => report.failure = Some(r.to_string()),
                ExecEvent::Cancelled => report.failure = Some("cancelled".into()),
                ExecEvent::GoalReached { .. } => {}
            }
            let faults = match ev {
                ExecEvent::Watchdog(WatchdogEvent::Tripped(f)) => f.clone(),
                ExecEvent::Aborted(AbortReason::Watchdog(f)) => f.clone(),
                _ => Vec::new(),
            };
            ctx.event(now, kind, msg, est.clone(), faults);
        }
        if now.seconds_since(*last_progress) >= self.progress_interval_s {
            *last_progress = now;
            if let Some(e) = &est {
                ctx.event(
                    now,
                    RunEventKind::Progress,
                    format!(
                        "t={:.1} s target node {} {}",
                        now.seconds_since(self.started),
                        ex.target(),
                        pose_text(e)
                    ),
                    est.clone(),
                    Vec::new(),
                );
            }
        }
        if tick.state.is_terminal() {
            report.state = tick.state;
            return true;
        }
        false
    }

    fn send(
        &mut self,
        command: &VelocityCommand,
        state: ExecState,
        report: &mut ExecutionReport,
        ctx: &StageContext,
    ) {
        match self.sink.send_velocity(command) {
            Ok(()) => report.commands_sent += 1,
            Err(e) => {
                report.sink_errors += 1;
                tracing::warn!("command sink: {e}");
            }
        }
        ctx.record(Record::Command(*command, state));
    }
}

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

fn health(ctx: &StageContext, stamp: Stamp, level: HealthLevel, msg: &str) {
    let r = HealthReport {
        stamp,
        name: "watchdog".into(),
        level,
        message: msg.to_string(),
    };
    ctx.publish(|t| t.publish_health(&[r]));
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
