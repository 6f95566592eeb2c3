//! Planning, off the control task: takes a plan request (the estimate to start from), runs
//! the planner on tokio's blocking pool within a time budget, and publishes the outcome on a
//! `watch` channel that the execution stage reads.
//!
//! The request carries a clock hold that is kept until the outcome is published: a simulated
//! robot does not move on while the planner thinks, so a seeded run does not depend on how
//! fast the machine plans. On a real robot the executor keeps commanding zero velocity while
//! it waits. Each outcome carries a sequence number, so a later replanning feature can publish
//! a new plan on the same channel (the execution stage follows the first plan only, today).

use std::time::Duration;

use tokio::sync::{mpsc, watch};

use super::context::{Held, StageContext};
use super::recorder::Record;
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
}

/// Makes a plan from an estimate (its pose and covariance are the start belief).
pub type PlanFn = Box<dyn FnMut(&EstimateReport) -> Result<PlanReport, PlanError> + Send>;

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
        mut requests: mpsc::Receiver<Held<EstimateReport>>,
        output: watch::Sender<Option<PlanUpdate>>,
        ctx: StageContext,
    ) -> PlanningReport {
        let Self { planner, budget } = self;
        // Taken by each job and given back when it finishes; lost to a job over budget or
        // one that panicked (later requests then fail with `Unavailable`).
        let mut planner = Some(planner);
        let mut report = PlanningReport::default();
        while let Some(Held { value: start, hold }) = requests.recv().await {
            report.requests += 1;
            let result = match planner.take() {
                None => Err(PlanError::Unavailable),
                Some(mut p) => {
                    let from = start.clone();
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
            match &result {
                Ok(p) => {
                    report.plans += 1;
                    ctx.event(
                        now,
                        RunEventKind::Plan,
                        format!("plan: nodes {:?}", p.node_ids),
                        Some(start),
                        Vec::new(),
                    );
                    ctx.record(Record::Plan(p.clone()));
                    ctx.publish(|t| t.publish_plan(p));
                }
                Err(e) => {
                    report.failures += 1;
                    ctx.event(
                        now,
                        RunEventKind::Plan,
                        format!("planning failed: {e}"),
                        Some(start),
                        Vec::new(),
                    );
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
