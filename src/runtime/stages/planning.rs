//! Planning, off the control task: takes a plan request (the estimate to start from), runs
//! the planner on tokio's blocking pool within a time budget, and publishes the outcome on a
//! `watch` channel that the execution stage reads.
//!
//! The request carries a clock hold that is kept until the outcome is published: a simulated
//! robot does not move on while the planner thinks, so a seeded run does not depend on how
//! fast the machine plans. On a real robot the executor keeps commanding zero velocity while
//! it waits for the first plan. Each outcome carries a sequence number (the request's, counted
//! from 1): with `planner.replan_on_observation` the execution stage asks again whenever a
//! tag's presence is declared ([`PlanRequest::presence`]), keeps following the current plan
//! while the new one is made (a simulated clock is held as for the first), and switches to it
//! when it is published; a failed replan leaves the current plan in force.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{mpsc, watch};

use super::context::StageContext;
use super::messages::Held;
use super::messages::Record;
use crate::estimation::Declaration;
use crate::lepd::{Lepd, LepdError};
use crate::planning::PlanningError;
use crate::runtime::RunEventKind;
use crate::sensors::{EstimateReport, PlanReport};

/// Why no plan came out.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The planner found no plan (or refused the problem).
    #[error(transparent)]
    Planner(#[from] PlanningError),
    /// A fixed plan names a roadmap node that does not exist.
    #[error("roadmap node {node} does not exist (the roadmap has {len})")]
    UnknownNode {
        /// The node id asked for.
        node: usize,
        /// Number of roadmap nodes.
        len: usize,
    },
    /// The planner did not finish within its budget.
    #[error("no plan within the planning budget of {budget_s} s")]
    OverBudget {
        /// The budget, s (wall time).
        budget_s: f64,
    },
    /// The planner panicked.
    #[error("the planner panicked")]
    Panicked,
    /// An earlier request left the planner behind (over budget or panicked).
    #[error("the planner is unavailable after an earlier failure")]
    Unavailable,
    /// The map's LEPD cannot be conditioned on the declared presence.
    #[error("the declared presence is impossible under the map's LEPD: {0}")]
    Presence(#[from] LepdError),
}

/// What a plan is asked for: the start belief and what is known of the landmarks' presence.
#[derive(Clone, Debug)]
pub struct PlanRequest {
    /// The estimate to start from (its pose and covariance are the start belief).
    pub estimate: EstimateReport,
    /// Every presence declared so far, in order (empty for the first plan).
    pub presence: Vec<Declaration>,
    /// The map's LEPD conditioned on `presence` (`None`: the map's own LEPD).
    pub lepd: Option<Arc<dyn Lepd>>,
    /// For a replan: the roadmap node ids the current plan still has to visit (the one being
    /// driven to first, the goal `n + 1` last), to compare the new plan with carrying on.
    pub continuation: Vec<usize>,
    /// The leg it is for: 0 from the start to the goal; on patrol (`run.patrol_until_s`) odd
    /// legs go back to the start and even legs to the goal again.
    pub leg: u64,
    /// True for a leg's first plan, false for a replan within the leg.
    pub new_leg: bool,
}

impl PlanRequest {
    /// A request from `estimate` knowing nothing of presence beyond the map's LEPD.
    pub fn from_estimate(estimate: EstimateReport) -> Self {
        Self {
            estimate,
            presence: Vec::new(),
            lepd: None,
            continuation: Vec::new(),
            leg: 0,
            new_leg: true,
        }
    }

    /// True for a request made after a presence declaration within a leg (a replan).
    pub fn is_replan(&self) -> bool {
        !self.new_leg
    }

    /// True when the robot is driving back to the start (an odd patrol leg).
    pub fn returns_to_start(&self) -> bool {
        self.leg % 2 == 1
    }
}

/// Makes a plan for a request (see [`PlanRequest`]).
pub type PlanFn = Box<dyn FnMut(&PlanRequest) -> Result<PlanReport, PlanError> + Send>;

/// One published planning outcome.
#[derive(Clone, Debug)]
pub struct PlanUpdate {
    /// 1 for the first plan, counting up with every later one.
    pub sequence: u64,
    /// The plan, or why there is none.
    pub result: Result<PlanReport, PlanError>,
}

/// The planning stage.
pub struct Planning {
    planner: PlanFn,
    budget: Option<Duration>,
}

/// What the planning stage did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PlanningReport {
    /// Plans requested.
    pub requests: u64,
    /// Plans made.
    pub plans: u64,
    /// Requests that ended without a plan.
    pub failures: u64,
    /// Of `requests`, those made after a presence declaration (replans).
    pub replan_requests: u64,
    /// Of `failures`, replans.
    pub replan_failures: u64,
}

impl Planning {
    /// Runs `planner` within `budget` of wall time (`None`: no limit beyond the planner's
    /// own `planner.timeout_s`).
    pub fn new(planner: PlanFn, budget: Option<Duration>) -> Self {
        Self { planner, budget }
    }

    /// Runs until the execution stage drops its request sender.
    pub async fn run(
        self,
        mut requests: mpsc::Receiver<Held<PlanRequest>>,
        output: watch::Sender<Option<PlanUpdate>>,
        ctx: StageContext,
    ) -> PlanningReport {
        let Self { planner, budget } = self;
        // Taken by each job and given back when it finishes; lost to a job over budget or
        // one that panicked (later requests then fail with `Unavailable`).
        let mut planner = Some(planner);
        let mut report = PlanningReport::default();
        while let Some(Held {
            value: request,
            hold,
        }) = requests.recv().await
        {
            report.requests += 1;
            let replan = request.is_replan();
            report.replan_requests += u64::from(replan);
            let start = request.estimate.clone();
            let result = match planner.take() {
                None => Err(PlanError::Unavailable),
                Some(mut p) => {
                    let from = request.clone();
                    let job = tokio::task::spawn_blocking(move || {
                        let r = p(&from);
                        (p, r)
                    });
                    let joined = match budget {
                        Some(b) => tokio::time::timeout(b, job).await.ok(),
                        None => Some(job.await),
                    };
                    match joined {
                        None => Err(PlanError::OverBudget {
                            budget_s: budget.map_or(0.0, |b| b.as_secs_f64()),
                        }),
                        Some(Err(_)) => Err(PlanError::Panicked),
                        Some(Ok((p, r))) => {
                            planner = Some(p);
                            r
                        }
                    }
                }
            };
            let now = ctx.now();
            let (kind, what) = if replan {
                let last = request.presence.last().map(|d| {
                    format!(
                        "tag {} {}",
                        d.tag_id,
                        if d.present { "present" } else { "absent" }
                    )
                });
                (
                    RunEventKind::Replan,
                    format!(
                        "replan {} ({} declared, last {})",
                        report.replan_requests,
                        request.presence.len(),
                        last.unwrap_or_default()
                    ),
                )
            } else if request.leg > 0 {
                (
                    RunEventKind::Plan,
                    format!(
                        "patrol leg {} plan ({})",
                        request.leg + 1,
                        if request.returns_to_start() {
                            "back to the start"
                        } else {
                            "to the goal"
                        }
                    ),
                )
            } else {
                (RunEventKind::Plan, "plan".to_string())
            };
            match &result {
                Ok(p) => {
                    report.plans += 1;
                    ctx.event(
                        now,
                        kind,
                        format!("{what}: nodes {:?}", p.node_ids),
                        Some(start),
                        Vec::new(),
                    );
                    ctx.record(Record::Plan(p.clone()));
                    ctx.publish(|t| t.publish_plan(p));
                }
                Err(e) => {
                    report.failures += 1;
                    report.replan_failures += u64::from(replan);
                    let message = if replan {
                        format!("{what}: planning failed: {e}; following the current plan")
                    } else {
                        format!("planning failed: {e}")
                    };
                    ctx.event(now, kind, message, Some(start), Vec::new());
                }
            }
            // Published before the hold goes: a simulated clock moves on only once the
            // executor can see the outcome.
            output.send_replace(Some(PlanUpdate {
                sequence: report.requests,
                result,
            }));
            drop(hold);
        }
        report
    }
}
