//! The planner as the pipeline calls it ([`PlanFn`]): a request's estimate and presence
//! declarations in, a plan (roadmap node ids and map-frame waypoints) out; and fixed plans
//! for tests and replays.

use std::sync::Arc;

use nalgebra::Point2;

use super::config::{self, Launch, PlannerKind};
use super::stages::{PlanError, PlanFn, PlanRequest};
use super::{RuntimeError, goal_point, start_pose};
use crate::config::ConfigError;
use crate::geometry::{Pose2, pose};
use crate::map::Map;
use crate::sensors::PlanReport;
use crate::types::Stamp;

/// A plan through fixed roadmap nodes (start -> nodes -> goal): for tests and for replaying a
/// published plan (`--plan` style). Waypoint headings follow the edges.
pub fn fixed_plan(
    map: &Map,
    nodes: &[usize],
    start: Point2<f64>,
    goal: Point2<f64>,
) -> Result<PlanReport, PlanError> {
    let n = map.roadmap().len();
    let mut pts = vec![start];
    let mut ids = vec![n];
    for &i in nodes {
        let p = map
            .roadmap()
            .nodes()
            .get(i)
            .ok_or(PlanError::UnknownNode { node: i, len: n })?;
        pts.push(*p);
        ids.push(i);
    }
    pts.push(goal);
    ids.push(n + 1);
    Ok(PlanReport {
        replan: None,
        stamp: Stamp::default(),
        node_ids: ids,
        map_from_waypoints: waypoint_poses(&pts),
    })
}

/// Poses through `points`, each heading along the edge leaving it (the last keeps the previous).
pub fn waypoint_poses(points: &[Point2<f64>]) -> Vec<Pose2> {
    let mut out = Vec::with_capacity(points.len());
    let mut heading = 0.0;
    for (i, p) in points.iter().enumerate() {
        if let Some(next) = points.get(i + 1) {
            let d = next - p;
            if d.norm() > 1e-9 {
                heading = d.y.atan2(d.x);
            }
        }
        out.push(pose(p.x, p.y, heading));
    }
    out
}

/// The planner of a launch as a [`PlanFn`]: `crate::planning::plan` on the map, from the
/// request's estimate (its pose and covariance are the start belief) to the goal, with
/// `planner.max_components` as BRULE's K or BRULE-E's N. The sensor range is the map's
/// scenario's, else `detection.max_range_m`. Plan node ids follow the reference: roadmap
/// nodes `0..n`, start `n`, goal `n + 1`.
///
/// A replan (a request with presence declarations) plans on the request's conditioned LEPD.
/// Its start, the robot's current position, joins the roadmap like the map's start (every
/// node strictly closer than the connection radius); when the robot is between nodes farther
/// apart than that, the radius is widened for this plan just enough to reach the nearest node
/// (the goal's connections are then those of the widened radius too). A patrol's later legs
/// ([`PlanRequest::leg`]) start from the robot's position the same way and end at the start
/// position (odd legs) or the goal (even legs).
pub fn planner_fn(
    launch: &Launch,
    map: &Map,
    planner: PlannerKind,
) -> Result<PlanFn, RuntimeError> {
    use crate::planning::{PlanNode, PlanProblem};
    let goal = goal_point(launch, map)?;
    let start = Point2::from(start_pose(launch, map)?.translation.vector);
    let map = map.clone();
    let p = launch.config.planner.clone();
    let kind = planner.config(Some(p.max_components), p.seed);
    // The robot's own model (the estimator's noise, its sensor range and cameras), not the
    // map's or the paper's defaults: the planner predicts the robot that drives.
    let models = launch.planning_models();
    models
        .validate()
        .map_err(|e| ConfigError::invalid(&launch.file, "model", e.to_string()))?;
    Ok(Box::new(
        move |request: &PlanRequest| -> Result<PlanReport, PlanError> {
            let est = &request.estimate;
            let target = if request.returns_to_start() {
                start
            } else {
                goal
            };
            let mut problem =
                PlanProblem::on_map(&map, est.map_from_robot, est.covariance_body, target)
                    .with_models(models.clone())
                    .with_timeout(p.timeout());
            if let Some(lepd) = &request.lepd {
                problem.lepd = Arc::clone(lepd);
            }
            if request.is_replan() || request.leg > 0 {
                let here = Point2::from(est.map_from_robot.translation.vector);
                let nearest = map
                    .roadmap()
                    .nodes()
                    .iter()
                    .map(|n| (n - here).norm())
                    .fold(f64::INFINITY, f64::min);
                if nearest.is_finite() && nearest >= problem.connection_radius_m {
                    problem.connection_radius_m = nearest * (1.0 + 1e-9) + 1e-9;
                }
            }
            let plan = crate::planning::plan(&problem, &kind)?;
            let n = map.roadmap().len();
            let replan = (request.is_replan() && !request.continuation.is_empty())
                .then(|| compare_with_continuation(&problem, &plan, &request.continuation, n, &p))
                .flatten();
            let node_ids = plan
                .nodes
                .iter()
                .map(|x| match x {
                    PlanNode::Start => n,
                    PlanNode::Node(i) => *i,
                    PlanNode::Goal => n + 1,
                })
                .collect();
            Ok(PlanReport {
                replan,
                stamp: est.stamp,
                node_ids,
                map_from_waypoints: waypoint_poses(&plan.waypoints),
            })
        },
    ))
}

/// The new plan against carrying on with the current one (`continuation`: roadmap node ids
/// still to visit, `n + 1` the goal), both from the problem's start belief under its
/// conditioned LEPD, by the unbiased evaluation; adopted when the new size is below
/// `planner.replan_adopt_fraction` of the continuation's and lower by at least
/// `planner.replan_adopt_margin`. `None` (adopt as before, with a warning) when either cannot
/// be evaluated.
fn compare_with_continuation(
    problem: &crate::planning::PlanProblem<'_>,
    plan: &crate::planning::Plan,
    continuation: &[usize],
    n: usize,
    p: &config::PlannerSection,
) -> Option<crate::sensors::ReplanComparison> {
    use crate::planning::{EvaluationOptions, PlanNode, evaluate_plan_unbiased};
    let mut carry_on = vec![PlanNode::Start];
    carry_on.extend(
        continuation
            .iter()
            .filter(|&&id| id < n)
            .map(|&id| PlanNode::Node(id)),
    );
    carry_on.push(PlanNode::Goal);
    // Both from the same belief: the start must reach the node being driven to, however far
    // it is (the robot is on its way there), so the connection radius is widened to it.
    let mut problem = problem.clone();
    let here = Point2::from(problem.start_world_from_robot.translation.vector);
    if let Some(first) = continuation
        .first()
        .and_then(|&id| problem.roadmap.nodes().get(id))
    {
        let d = (first - here).norm();
        if d >= problem.connection_radius_m {
            problem.connection_radius_m = d * (1.0 + 1e-9) + 1e-9;
        }
    }
    let options = EvaluationOptions::default();
    let evaluate = |nodes: &[PlanNode]| evaluate_plan_unbiased(&problem, nodes, &options);
    match (evaluate(&plan.nodes), evaluate(&carry_on)) {
        (Ok(new), Ok(old)) => {
            let (a, b) = (new.expected_size, old.expected_size);
            Some(crate::sensors::ReplanComparison {
                new_size: a,
                continuation_size: b,
                adopt: a < p.replan_adopt_fraction * b && b - a >= p.replan_adopt_margin,
            })
        }
        (Err(e), _) | (_, Err(e)) => {
            tracing::warn!("replan: cannot compare with carrying on ({e}); taking the new plan");
            None
        }
    }
}
