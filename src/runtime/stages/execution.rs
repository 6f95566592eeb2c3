//! Execution, on the control clock: waits until every watched input is fresh and an estimate
//! exists, asks the planning stage for a plan from that estimate, then ticks the
//! [`Executor`] (followers, goal and progress checks, watchdog on every input) every control
//! period and sends its command to the robot. Ends on a terminal state (goal, abort, cancel),
//! always with a stop command.
//!
//! Nothing here waits on data: every tick reads the latest estimate and input stamps, and the
//! watchdog decides what a missing or late input means.
//!
//! Replanning (`planner.replan_on_observation`): while following, a tick that finds more
//! presence declarations than the last request knew sends a new request (the current estimate,
//! the declarations, the conditioned LEPD), one at a time, and goes on following the current
//! plan. When the planning stage publishes the outcome, the next tick switches to the new plan
//! ([`Executor::replace_path`]): without a stop when its first leg goes to the node the robot
//! is driving to, otherwise turning toward it at once; a route equal to the rest of the current
//! one changes nothing, and a failed replan leaves the current plan in force.
//!
//! Patrol (`run.patrol_until_s`): a leg that reaches its end is not the end of the run while
//! patrol time is left: the stage asks for the next leg's plan (back to the start, then to the
//! goal again; [`PlanRequest::leg`]) from the current estimate and what is known of presence,
//! holds still until it comes, and follows it; the leg under way when the time is up is
//! finished. Each leg's plan is logged as an adopted switch (`/brule/replan`), so the analysis
//! follows the whole patrol.

use std::sync::Arc;

use nalgebra::Point2;
use tokio::sync::{mpsc, watch};

use super::context::StageContext;
use super::estimation::PresenceFacts;
use super::messages::Held;
use super::messages::Record;
use super::planning::{PlanRequest, PlanUpdate};
use crate::execution::{
    AbortReason, ExecEvent, ExecState, Executor, ExecutorParams, FollowPath, Watchdog,
    WatchdogEvent,
};
use crate::runlog::adopted_note;
use crate::runtime::RunEventKind;
use crate::runtime::vitals::ControlTiming;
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
    patrol_until_s: Option<f64>,
    timing: Option<Arc<ControlTiming>>,
}

/// What the execution stage reads.
pub struct ExecutionInputs {
    /// The latest estimate.
    pub estimates: watch::Receiver<Option<EstimateReport>>,
    /// The planning stage's outcomes.
    pub plans: watch::Receiver<Option<PlanUpdate>>,
    /// The operator's stop: true cancels the run.
    pub cancel: watch::Receiver<bool>,
    /// Presence declarations (always `None` without replanning).
    pub presence: watch::Receiver<Option<PresenceFacts>>,
}

/// How execution ended.
#[derive(Clone, Debug)]
pub struct ExecutionReport {
    /// Final executor state (`Aborted` if it never started).
    pub state: ExecState,
    /// The first plan followed, if one was made.
    pub plan: Option<PlanReport>,
    /// The plans switched to after it (replans that changed the route), in order.
    pub replans: Vec<PlanReport>,
    /// Replans asked for (one per request after a presence declaration).
    pub replans_requested: u64,
    /// Replans that came back without a plan (failed or over budget).
    pub replans_failed: u64,
    /// Replans declined: not better than carrying on with the current plan.
    pub replans_declined: u64,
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
    /// Legs driven to their end: 1 for a run that reached its goal, more on patrol.
    pub legs_completed: u64,
}

/// The execution stage's side of replanning.
#[derive(Default)]
struct Replanning {
    /// Plan requests sent (the first plan's included): the k-th is answered by sequence k.
    sent: u64,
    /// The sequence of the replan being made, if one is.
    in_flight: Option<u64>,
    /// Declarations the last request knew of.
    declared: usize,
    /// The leg being driven (0: start to goal; see [`PlanRequest::leg`]).
    leg: u64,
}

enum Phase {
    /// Waiting for fresh inputs and a first estimate.
    Starting,
    /// Waiting for the planning stage (zero commands meanwhile).
    Planning { requested_at: Stamp },
    /// Following the plan.
    Following(Following),
}

/// A plan being followed: its executor, and when the last progress line was written.
struct Following {
    executor: Box<Executor>,
    last_progress: Stamp,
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
            patrol_until_s: None,
            timing: None,
        }
    }

    /// Patrols until `until_s` of run time have passed since the start (see the module doc).
    pub fn with_patrol(mut self, until_s: Option<f64>) -> Self {
        self.patrol_until_s = until_s;
        self
    }

    /// Tells `timing` of every control tick (wall time).
    pub fn with_timing(mut self, timing: Arc<ControlTiming>) -> Self {
        self.timing = Some(timing);
        self
    }

    /// Runs until a terminal state; the robot is sent a stop before this returns, and the
    /// sink is handed back (for the caller's last word to the robot).
    pub async fn run(
        mut self,
        inputs: ExecutionInputs,
        plan_requests: mpsc::Sender<Held<PlanRequest>>,
        ctx: StageContext,
    ) -> (ExecutionReport, Box<dyn CommandSink>) {
        let ExecutionInputs {
            estimates,
            plans,
            mut cancel,
            presence,
        } = inputs;
        let mut replanning = Replanning::default();
        let mut report = ExecutionReport {
            state: ExecState::Aborted,
            plan: None,
            replans: Vec::new(),
            replans_requested: 0,
            replans_failed: 0,
            replans_declined: 0,
            nodes_reached: Vec::new(),
            failure: None,
            ended: self.started,
            commands_sent: 0,
            held_commands: 0,
            watchdog_trips: 0,
            sink_errors: 0,
            legs_completed: 0,
        };
        let mut phase = Phase::Starting;
        loop {
            // A cancel must not wait for a tick: a simulated clock that stopped never gives one.
            let now = tokio::select! {
                now = self.ticker.tick() => now,
                () = cancel_requested(&mut cancel) => ctx.now(),
            };
            if let Some(t) = &self.timing {
                t.tick();
            }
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
                        let request = Held::new(PlanRequest::from_estimate(e), &**ctx.clock());
                        if plan_requests.send(request).await.is_err() {
                            report.failure = Some("the planning stage is gone".into());
                            break;
                        }
                        replanning.sent = 1;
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
                    // The answer to the last request (an earlier leg's plan is still on the
                    // channel until it comes).
                    let update = plans
                        .borrow()
                        .clone()
                        .filter(|u| u.sequence >= replanning.sent);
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
                    match path_of(&plan) {
                        Err(e) => {
                            report.failure = Some(e.to_string());
                            break;
                        }
                        Ok(path) => {
                            if replanning.leg == 0 {
                                report.plan = Some(plan);
                            } else {
                                // Logged as a switch, so the analysis follows the patrol.
                                ctx.event(
                                    now,
                                    RunEventKind::Replan,
                                    adopted_note(
                                        replanning.sent.saturating_sub(1),
                                        &plan.node_ids,
                                        &format!("starts patrol leg {}", replanning.leg + 1),
                                    ),
                                    None,
                                    Vec::new(),
                                );
                            }
                            let requested_at = *requested_at;
                            phase = Phase::Following(Following {
                                executor: Box::new(Executor::new(self.params, path)),
                                last_progress: requested_at,
                            });
                        }
                    }
                }
                Phase::Following(_) => {}
            }
            if let Phase::Following(following) = &mut phase {
                replan_tick(
                    now,
                    &mut following.executor,
                    &mut replanning,
                    ReplanInputs {
                        plans: &plans,
                        presence: &presence,
                        estimates: &estimates,
                        requests: &plan_requests,
                    },
                    &mut report,
                    &ctx,
                );
                let done = self.follow(now, cancelled, following, &estimates, &mut report, &ctx);
                if done {
                    if report.state == ExecState::Succeeded {
                        report.legs_completed += 1;
                    }
                    match self.next_leg(
                        now,
                        cancelled,
                        &report,
                        &mut replanning,
                        &estimates,
                        &presence,
                    ) {
                        None => break,
                        Some(request) => {
                            let to = if request.returns_to_start() {
                                "back to the start"
                            } else {
                                "to the goal"
                            };
                            ctx.event(
                                now,
                                RunEventKind::Plan,
                                format!(
                                    "patrol: leg {} done; planning leg {} {to}",
                                    request.leg,
                                    request.leg + 1
                                ),
                                None,
                                Vec::new(),
                            );
                            // The planning stage has taken every earlier request, or is about to.
                            if plan_requests
                                .send(Held::new(request, &**ctx.clock()))
                                .await
                                .is_err()
                            {
                                report.failure = Some("the planning stage is gone".into());
                                break;
                            }
                            replanning.sent += 1;
                            phase = Phase::Planning { requested_at: now };
                        }
                    }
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
        (report, self.sink)
    }

    /// After a leg ended: the next leg's plan request, if the run patrols, the leg reached
    /// its end, the operator did not stop the run, and patrol time is left.
    fn next_leg(
        &self,
        now: Stamp,
        cancelled: bool,
        report: &ExecutionReport,
        r: &mut Replanning,
        estimates: &watch::Receiver<Option<EstimateReport>>,
        presence: &watch::Receiver<Option<PresenceFacts>>,
    ) -> Option<PlanRequest> {
        let until = self.patrol_until_s?;
        if cancelled
            || report.state != ExecState::Succeeded
            || now.seconds_since(self.started) >= until
        {
            return None;
        }
        let estimate = estimates.borrow().clone()?;
        let facts = presence.borrow().clone();
        r.leg += 1;
        // A replan still being made belongs to the leg just ended: its answer is not waited for.
        r.in_flight = None;
        r.declared = facts.as_ref().map_or(0, |f| f.declarations.len());
        Some(PlanRequest {
            estimate,
            presence: facts
                .as_ref()
                .map(|f| f.declarations.clone())
                .unwrap_or_default(),
            lepd: facts.map(|f| f.lepd),
            continuation: Vec::new(),
            leg: r.leg,
            new_leg: true,
        })
    }

    /// One control period of following; true once the executor is in a terminal state.
    fn follow(
        &mut self,
        now: Stamp,
        cancelled: bool,
        following: &mut Following,
        estimates: &watch::Receiver<Option<EstimateReport>>,
        report: &mut ExecutionReport,
        ctx: &StageContext,
    ) -> bool {
        let Following {
            executor: ex,
            last_progress,
        } = following;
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

/// What [`replan_tick`] reads.
struct ReplanInputs<'a> {
    plans: &'a watch::Receiver<Option<PlanUpdate>>,
    presence: &'a watch::Receiver<Option<PresenceFacts>>,
    estimates: &'a watch::Receiver<Option<EstimateReport>>,
    requests: &'a mpsc::Sender<Held<PlanRequest>>,
}

/// The replanning part of one control period (see the module doc): adopts a replan that has
/// come out, then asks for one if presence was declared since the last request.
fn replan_tick(
    now: Stamp,
    executor: &mut Executor,
    r: &mut Replanning,
    inputs: ReplanInputs<'_>,
    report: &mut ExecutionReport,
    ctx: &StageContext,
) {
    if let Some(seq) = r.in_flight {
        let update = inputs.plans.borrow().clone();
        if let Some(update) = update.filter(|u| u.sequence >= seq) {
            r.in_flight = None;
            // A failure was told by the planning stage; the current plan stays.
            match update.result {
                Ok(plan) => adopt(now, executor, plan, seq, report, ctx),
                Err(_) => report.replans_failed += 1,
            }
        }
    }
    if r.in_flight.is_some() || !matches!(executor.state(), ExecState::Following { .. }) {
        return;
    }
    let facts = inputs.presence.borrow().clone();
    let Some(facts) = facts.filter(|f| f.declarations.len() > r.declared) else {
        return;
    };
    let Some(estimate) = inputs.estimates.borrow().clone() else {
        return;
    };
    let declared = facts.declarations.len();
    let continuation = executor
        .path()
        .node_ids()
        .get(executor.target()..)
        .unwrap_or(&[])
        .to_vec();
    let request = PlanRequest {
        estimate,
        presence: facts.declarations,
        lepd: Some(facts.lepd),
        continuation,
        leg: r.leg,
        new_leg: false,
    };
    // The planning stage has taken every earlier request (one at a time), so there is room;
    // if not, the next tick tries again.
    if inputs
        .requests
        .try_send(Held::new(request, &**ctx.clock()))
        .is_ok()
    {
        r.sent += 1;
        r.in_flight = Some(r.sent);
        r.declared = declared;
        report.replans_requested += 1;
    }
}

/// Switches `executor` to the replan `plan` (sequence `seq`), unless it is the rest of the
/// current route.
fn adopt(
    now: Stamp,
    executor: &mut Executor,
    plan: PlanReport,
    seq: u64,
    report: &mut ExecutionReport,
    ctx: &StageContext,
) {
    let current = executor.path().node_ids();
    let rest = current.get(executor.target()..).unwrap_or(&[]);
    let new_rest = plan.node_ids.get(1..).unwrap_or(&[]);
    let compared = plan.replan.map(|c| format!(" ({c})")).unwrap_or_default();
    if let Some(c) = plan.replan.filter(|c| !c.adopt) {
        report.replans_declined += 1;
        ctx.event(
            now,
            RunEventKind::Replan,
            format!(
                "replan {} declined: {c}; not better by the required fraction and margin, \
                 following the current plan",
                seq.saturating_sub(1)
            ),
            None,
            Vec::new(),
        );
        return;
    }
    if rest == new_rest {
        ctx.event(
            now,
            RunEventKind::Replan,
            format!(
                "replan {}: the same route on, nothing changes{compared}",
                seq.saturating_sub(1)
            ),
            None,
            Vec::new(),
        );
        return;
    }
    match path_of(&plan) {
        Err(e) => ctx.event(
            now,
            RunEventKind::Replan,
            format!(
                "replan {} not followed: {e}; following the current plan",
                seq.saturating_sub(1)
            ),
            None,
            Vec::new(),
        ),
        Ok(path) => {
            let continues = !rest.is_empty() && rest.first() == new_rest.first();
            let how = match (continues, new_rest.first()) {
                (true, Some(n)) => format!("continues toward node {n} without a stop"),
                (false, Some(n)) => format!("turns toward node {n}"),
                _ => "stops".to_string(),
            };
            ctx.event(
                now,
                RunEventKind::Replan,
                format!(
                    "{}{compared}",
                    adopted_note(seq.saturating_sub(1), &plan.node_ids, &how)
                ),
                None,
                Vec::new(),
            );
            executor.replace_path(path, continues);
            report.replans.push(plan);
        }
    }
}

/// The path a plan tells the executor to follow: its waypoints' positions (map frame, m).
fn path_of(plan: &PlanReport) -> Result<FollowPath, crate::execution::ExecutionError> {
    let points: Vec<Point2<f64>> = plan
        .map_from_waypoints
        .iter()
        .map(|w| Point2::from(w.translation.vector))
        .collect();
    FollowPath::new(plan.node_ids.clone(), points)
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
