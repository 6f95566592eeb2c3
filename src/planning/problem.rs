//! What every planner reads and returns: the [`PlanProblem`] (map, LEPD, start belief, goal,
//! models, metric), the [`PlannerConfig`] that names a planner, the [`Plan`] out, and the
//! validated [`Context`] (search graph and the landmarks near each edge) that the planners and
//! the evaluator share. The planners are in `brm`, `brule` and `brule_e`; [`plan`](super::plan)
//! (in `dispatch`) chooses one.

use std::sync::Arc;
use std::time::Duration;

use nalgebra::{Matrix3, Point2};
use serde::{Deserialize, Serialize};

use super::error::{PlanningError, invalid};
use super::search::{PlanNode, SearchGraph, SearchStats};
use crate::belief::edge::{MAX_EDGE_STEPS, edge_step_count};
use crate::belief::{
    EdgeCache, EdgeQuery, GaussianBelief, PlanningModels, UncertaintyMetric, landmarks_near_segment,
};
use crate::geometry::{Pose2, position};
use crate::lepd::{LandmarkIndex, LandmarkSet, Lepd};
use crate::map::Roadmap;

/// Everything a planner needs. Borrowed map data so that many problems share one map.
#[derive(Clone, Debug)]
pub struct PlanProblem<'a> {
    /// Landmark positions, world frame, m; the index is the [`LandmarkIndex`].
    pub landmarks: &'a [Point2<f64>],
    /// The roadmap.
    pub roadmap: &'a Roadmap,
    /// Which landmarks may be absent. Landmarks outside its members are always present.
    pub lepd: Arc<dyn Lepd>,
    /// Start mean pose, world frame (the paper starts with heading 0).
    pub start_world_from_robot: Pose2,
    /// Start covariance in the robot body frame, (x_m, y_m, theta_rad).
    pub start_cov_in_robot: Matrix3<f64>,
    /// Goal position, world frame, m.
    pub goal: Point2<f64>,
    /// Start and goal join every roadmap node strictly closer than this, m (paper: 20).
    pub connection_radius_m: f64,
    /// Motion and sensing models.
    pub models: PlanningModels,
    /// The size to minimise.
    pub metric: UncertaintyMetric,
    /// Wall-clock limit of the search (`None`: no limit).
    pub timeout: Option<Duration>,
}

impl<'a> PlanProblem<'a> {
    /// The one way every caller (`brule plan`, `brule run`, the experiments) builds a problem:
    /// on `map`'s landmarks, roadmap and LEPD, from a start belief (`start`, map frame;
    /// `start_cov_in_robot`, body frame) to `goal`, with the shared defaults: the map's
    /// `scenario.max_sensor_range_m` else [`PlanningModels::default`]'s, its
    /// `scenario.connection_radius_m` else [`DEFAULT_CONNECTION_RADIUS_M`], the default metric
    /// and no timeout. Override them with the `with_*` methods.
    pub fn on_map(
        map: &'a crate::map::Map,
        start: Pose2,
        start_cov_in_robot: Matrix3<f64>,
        goal: Point2<f64>,
    ) -> Self {
        let sc = map.scenario();
        let mut models = PlanningModels::default();
        if let Some(r) = sc.max_sensor_range_m {
            models.max_sensor_range_m = r;
        }
        Self {
            landmarks: map.landmark_positions(),
            roadmap: map.roadmap(),
            lepd: map.lepd(),
            start_world_from_robot: start,
            start_cov_in_robot,
            goal,
            connection_radius_m: sc
                .connection_radius_m
                .unwrap_or(DEFAULT_CONNECTION_RADIUS_M),
            models,
            metric: UncertaintyMetric::default(),
            timeout: None,
        }
    }

    /// The robot's motion and sensing models (a launch's, see
    /// `runtime::Launch::planning_models`), replacing the defaults and the map's sensor range.
    pub fn with_models(mut self, models: PlanningModels) -> Self {
        self.models = models;
        self
    }

    /// The landmark detection range, m, when given (it overrides the map's scenario).
    pub fn with_sensor_range_m(mut self, range_m: Option<f64>) -> Self {
        if let Some(r) = range_m {
            self.models.max_sensor_range_m = r;
        }
        self
    }

    /// The start/goal connection radius, m, when given (it overrides the map's scenario).
    pub fn with_connection_radius_m(mut self, radius_m: Option<f64>) -> Self {
        if let Some(r) = radius_m {
            self.connection_radius_m = r;
        }
        self
    }

    /// The probability that the planner's sensor model detects a present, visible landmark
    /// in one step, in (0, 1], when given (default 1, as in the paper; see
    /// [`PlanningModels::detection_probability`]). Checked when planning.
    pub fn with_detection_probability(mut self, p: Option<f64>) -> Self {
        if let Some(p) = p {
            self.models.detection_probability = p;
        }
        self
    }

    /// The wall-clock limit of the search (`None`: no limit).
    pub fn with_timeout(mut self, timeout: Option<Duration>) -> Self {
        self.timeout = timeout;
        self
    }
}

/// Default start/goal connection radius, m, when the map's `scenario.connection_radius_m`
/// does not give one: the paper's simulation value, used by `brule plan`, `brule run` and the
/// experiments alike (the start and the goal join every roadmap node strictly closer).
pub const DEFAULT_CONNECTION_RADIUS_M: f64 = 20.0;
/// Default BRULE-E sample count N when none is given.
pub const DEFAULT_BRULE_E_SAMPLES: usize = 100;
/// Most BRULE components K or BRULE-E samples N a planner call accepts: the paper's largest is
/// 1000; BRULE-E allocates N configurations up front, so an unbounded N is an allocation bomb.
pub const MAX_PLANNER_SIZE: usize = 100_000;

/// Which planner: the one type used by the launch config (`planner.kind`), `brule plan
/// --planner`, `brule run --planner`, `brule trial --planners` and, through
/// [`PlannerKind::config`], by every caller of [`plan`]. Written `brule`, `brule-e` or
/// `brm-optimistic` in configs, on the command line and in logs.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
pub enum PlannerKind {
    /// BRULE: the Gaussian mixture over landmark presence configurations.
    #[serde(rename = "brule")]
    Brule,
    /// BRULE-E: one BRM per sampled configuration, best in expectation.
    #[serde(rename = "brule-e")]
    BruleE,
    /// The BRM assuming every mapped landmark is present.
    #[serde(rename = "brm-optimistic")]
    BrmOptimistic,
}

impl PlannerKind {
    /// The name used in configs, on the command line and in logs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Brule => "brule",
            Self::BruleE => "brule-e",
            Self::BrmOptimistic => "brm-optimistic",
        }
    }

    /// The planner call: `size` is BRULE's component bound K (`None`: exact) or BRULE-E's
    /// sample count N (`None`: [`DEFAULT_BRULE_E_SAMPLES`]); the optimistic BRM ignores it.
    pub fn config(self, size: Option<usize>, seed: u64) -> PlannerConfig {
        match self {
            Self::Brule => PlannerConfig::Brule {
                max_components: size,
                seed,
            },
            Self::BruleE => PlannerConfig::BruleE {
                samples: size.unwrap_or(DEFAULT_BRULE_E_SAMPLES),
                seed,
            },
            Self::BrmOptimistic => PlannerConfig::OptimisticBrm,
        }
    }
}

impl std::fmt::Display for PlannerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A planner name that is none of [`PlannerKind`]'s.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown planner `{0}` (expected brule, brule-e or brm-optimistic)")]
pub struct UnknownPlanner(pub String);

impl std::str::FromStr for PlannerKind {
    type Err = UnknownPlanner;
    fn from_str(s: &str) -> Result<Self, UnknownPlanner> {
        <Self as clap::ValueEnum>::from_str(s, false).map_err(|_| UnknownPlanner(s.to_string()))
    }
}

/// One planner call with its parameters (what [`plan`] runs): a [`PlannerKind`] with its size
/// and seed, plus the variants only the experiments use (the privileged BRM, BRULE-E with
/// fresh caches).
#[derive(Clone, Debug, PartialEq)]
pub enum PlannerConfig {
    /// BRM assuming every landmark is present.
    OptimisticBrm,
    /// BRULE: mixture over landmark configurations, at most `max_components` components
    /// (`None`: exact), sampling seeded by `seed`.
    Brule {
        /// Component bound K (`None` = unbounded, exact).
        max_components: Option<usize>,
        /// Seed of the ChaCha8 generator.
        seed: u64,
    },
    /// BRULE-E: a BRM per sampled configuration, the candidate with the best mean size over
    /// the same samples wins.
    BruleE {
        /// Number of sampled configurations N (>= 1).
        samples: usize,
        /// Seed of the ChaCha8 generator.
        seed: u64,
    },
    /// BRULE-E as the reference runs it: every inner BRM search and every evaluation
    /// sample builds its own edge cache (the reference builds a fresh updater per planner
    /// call), instead of [`PlannerConfig::BruleE`]'s one cache shared by all of them. Same plan
    /// and sizes as `BruleE` (transforms are deterministic), more edge simulations; for
    /// measuring the planning-time ratio like for like.
    BruleEFreshCaches {
        /// Number of sampled configurations N (>= 1).
        samples: usize,
        /// Seed of the ChaCha8 generator.
        seed: u64,
    },
    /// BRM knowing which LEPD members are present (the privileged/oracle baseline).
    /// Non-members are always present whatever this set says.
    PrivilegedBrm {
        /// The present LEPD members.
        present: LandmarkSet,
    },
}

/// The belief at one plan node: the mixture's normalised weights and covariances (one
/// component for the BRM; BRULE-E reports its N sampled rollouts with weight 1/N).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BeliefSummary {
    /// Mean pose, world frame.
    pub world_from_robot: Pose2,
    /// Normalised component weights.
    pub weights: Vec<f64>,
    /// Component covariances, robot body frame.
    pub covariances: Vec<Matrix3<f64>>,
    /// The metric value at this node.
    pub size: f64,
    /// Natural log of the prior mass the components track (0 when exact).
    pub log_mass_tracked: f64,
}

impl BeliefSummary {
    /// Number of mixture components.
    pub fn component_count(&self) -> usize {
        self.weights.len()
    }
}

/// A plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plan {
    /// Node sequence, `Start` first, `Goal` last.
    pub nodes: Vec<PlanNode>,
    /// World positions of `nodes`, m.
    pub waypoints: Vec<Point2<f64>>,
    /// The belief at every node.
    pub beliefs: Vec<BeliefSummary>,
    /// The planner's objective at the goal (BRULE-E: the mean size over its samples).
    pub final_size: f64,
    /// Wall time of the planner call, s.
    pub planning_time_s: f64,
    /// Search counters (BRULE-E: summed over its inner searches).
    pub stats: SearchStats,
}

/// Landmarks near one search-graph edge.
#[derive(Clone, Debug)]
pub(crate) struct EdgeNear {
    /// All landmarks near the edge, ascending.
    pub all: Vec<LandmarkIndex>,
    /// Those that are LEPD members.
    pub members: Vec<LandmarkIndex>,
    /// Those that are not (always present).
    pub always: LandmarkSet,
}

/// The validated problem with its search graph and per-edge landmark lists.
pub(crate) struct Context<'p, 'a> {
    pub problem: &'p PlanProblem<'a>,
    pub graph: SearchGraph,
    pub edges: Vec<EdgeNear>,
    /// Every landmark that is not an LEPD member.
    pub non_members: LandmarkSet,
}

impl<'p, 'a> Context<'p, 'a> {
    pub fn new(problem: &'p PlanProblem<'a>) -> Result<Self, PlanningError> {
        problem
            .models
            .validate()
            .map_err(|e| invalid(format!("models.{}", e.field), e.message))?;
        problem
            .metric
            .validate()
            .map_err(|e| invalid(format!("metric.{}", e.field), e.message))?;
        let s = &problem.start_world_from_robot;
        if !(s.translation.vector.iter().all(|v| v.is_finite()) && s.rotation.angle().is_finite()) {
            return Err(invalid("start_world_from_robot", "must be finite"));
        }
        let c = &problem.start_cov_in_robot;
        if !c.iter().all(|v| v.is_finite()) || (c - c.transpose()).amax() > 1e-9 * c.amax() {
            return Err(invalid(
                "start_cov_in_robot",
                "must be finite and symmetric",
            ));
        }
        if c.cholesky().is_none() {
            return Err(invalid("start_cov_in_robot", "must be positive definite"));
        }
        if !(problem.goal.x.is_finite() && problem.goal.y.is_finite()) {
            return Err(invalid("goal", "must be finite"));
        }
        if !(problem.connection_radius_m.is_finite() && problem.connection_radius_m > 0.0) {
            return Err(invalid(
                "connection_radius_m",
                format!(
                    "must be a positive finite number, got {}",
                    problem.connection_radius_m
                ),
            ));
        }
        if let Some(i) = problem
            .landmarks
            .iter()
            .position(|l| !(l.x.is_finite() && l.y.is_finite()))
        {
            return Err(invalid(format!("landmarks[{i}]"), "must be finite"));
        }
        let members = problem.lepd.members();
        if let Some(m) = members.iter().find(|&m| m >= problem.landmarks.len()) {
            return Err(invalid(
                "lepd",
                format!(
                    "member {m} is not a landmark index (there are {} landmarks)",
                    problem.landmarks.len()
                ),
            ));
        }
        let graph = SearchGraph::new(
            problem.roadmap,
            position(&problem.start_world_from_robot),
            problem.goal,
            problem.connection_radius_m,
        )?;
        // An edge longer than the walk's step limit would be cut short without a word.
        for &(a, b) in graph.edges() {
            let length = (graph.position(b) - graph.position(a)).norm();
            if edge_step_count(&problem.models, length) > MAX_EDGE_STEPS as f64 {
                return Err(invalid(
                    "roadmap",
                    format!(
                        "the edge {:?} - {:?} ({length} m) needs more than {MAX_EDGE_STEPS} steps \
                         of models.max_step_m = {} m",
                        graph.plan_node(a),
                        graph.plan_node(b),
                        problem.models.max_step_m
                    ),
                ));
            }
        }
        let range = problem.models.max_sensor_range_m;
        let edges = graph
            .edges()
            .iter()
            .map(|&(a, b)| {
                let all = landmarks_near_segment(
                    problem.landmarks,
                    &graph.position(a),
                    &graph.position(b),
                    range,
                );
                let members_near = all
                    .iter()
                    .copied()
                    .filter(|&l| members.contains(l))
                    .collect();
                let always = all
                    .iter()
                    .copied()
                    .filter(|&l| !members.contains(l))
                    .collect();
                EdgeNear {
                    all,
                    members: members_near,
                    always,
                }
            })
            .collect();
        let non_members = (0..problem.landmarks.len())
            .filter(|&l| !members.contains(l))
            .collect();
        Ok(Self {
            problem,
            graph,
            edges,
            non_members,
        })
    }

    /// The Gaussian belief after edge `edge` from `from` to `to`, with the landmarks in
    /// `present` (a full present set: non-members must be included) present.
    pub fn gaussian_step(
        &self,
        cache: &mut EdgeCache,
        belief: &GaussianBelief,
        from: usize,
        to: usize,
        edge: usize,
        present: &LandmarkSet,
    ) -> GaussianBelief {
        let near: LandmarkSet = self
            .edges
            .get(edge)
            .map(|e| {
                e.all
                    .iter()
                    .copied()
                    .filter(|&l| present.contains(l))
                    .collect()
            })
            .unwrap_or_default();
        let edge = EdgeQuery {
            from,
            to,
            start: &belief.world_from_robot,
            target: &self.graph.position(to),
        };
        let sim = cache.get(&self.problem.models, self.problem.landmarks, edge, &near);
        GaussianBelief {
            world_from_robot: sim.end_world_from_robot,
            cov_in_robot: sim.transform.apply(&belief.cov_in_robot),
        }
    }

    /// The start belief.
    pub fn start_belief(&self) -> GaussianBelief {
        GaussianBelief {
            world_from_robot: self.problem.start_world_from_robot,
            cov_in_robot: self.problem.start_cov_in_robot,
        }
    }

    /// The full present set for a set of present members: members ∩ given, plus non-members.
    pub fn full_present(&self, present_members: &LandmarkSet) -> LandmarkSet {
        present_members
            .intersection(self.problem.lepd.members())
            .union(&self.non_members)
    }

    /// Graph indices of a plan's nodes, checking it is a start-to-goal path of adjacent
    /// nodes; with the edge ids.
    pub fn indices(&self, nodes: &[PlanNode]) -> Result<Vec<(usize, usize)>, PlanningError> {
        if nodes.first() != Some(&PlanNode::Start) || nodes.last() != Some(&PlanNode::Goal) {
            return Err(PlanningError::InvalidPlan(
                "must begin with Start and end with Goal".into(),
            ));
        }
        let idx: Vec<usize> = nodes
            .iter()
            .map(|&p| {
                self.graph
                    .index_of(p)
                    .ok_or_else(|| PlanningError::InvalidPlan(format!("unknown node {p:?}")))
            })
            .collect::<Result<_, _>>()?;
        idx.windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                self.graph
                    .edge_between(a, b)
                    .map(|e| (b, e))
                    .ok_or_else(|| {
                        PlanningError::InvalidPlan(format!(
                            "{:?} and {:?} are not adjacent",
                            self.graph.plan_node(a),
                            self.graph.plan_node(b)
                        ))
                    })
            })
            .collect()
    }

    /// The covariance rollout of a validated path (from [`indices`](Self::indices)) in one
    /// configuration: the Gaussian belief at every node, start included.
    pub fn rollout(
        &self,
        cache: &mut EdgeCache,
        steps: &[(usize, usize)],
        present: &LandmarkSet,
    ) -> Vec<GaussianBelief> {
        let mut out = Vec::with_capacity(steps.len() + 1);
        let mut b = self.start_belief();
        let mut at = self.graph.start();
        out.push(b);
        for &(to, edge) in steps {
            b = self.gaussian_step(cache, &b, at, to, edge, present);
            at = to;
            out.push(b);
        }
        out
    }

    /// Positions of the graph indices.
    pub fn waypoints(&self, path: &[usize]) -> Vec<Point2<f64>> {
        path.iter().map(|&i| self.graph.position(i)).collect()
    }
}
