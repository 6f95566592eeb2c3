//! The BRM search (docs/REFERENCE.md, Search): breadth-first over (node, belief) states with
//! per-node dominance pruning, generic over the belief type (a single Gaussian for the BRM,
//! a mixture for BRULE).
//!
//! In: a [`SearchGraph`] (roadmap + start + goal), a [`BeliefModel`] that moves beliefs along
//! edges and sizes them, the start belief, an optional timeout. Out: the node path to the
//! best goal arrival with the belief at every node.
//!
//! Rules, as in the reference's `NoBacktracking` option used by every paper planner:
//! - a successor is queued only if its size is strictly below the best size ever queued at
//!   that node; queuing it cancels the node's still-open entry;
//! - a path never revisits a node;
//! - the goal is terminal, and the answer is the best goal arrival (the last one queued);
//! - the timeout is checked at each pop; on timeout the best goal arrival so far is returned.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use nalgebra::Point2;
use serde::Serialize;

use super::error::PlanningError;
pub use super::node::PlanNode;
use crate::map::Roadmap;

/// The roadmap plus start and goal, each joined to every roadmap node strictly closer than
/// the connection radius (never directly to each other). Indices: roadmap nodes `0..n`,
/// start `n`, goal `n + 1`. Each undirected edge has an id.
#[derive(Clone, Debug)]
pub struct SearchGraph {
    positions: Vec<Point2<f64>>,
    /// (neighbour, edge id) per node, neighbours ascending, goal last.
    neighbours: Vec<Vec<(usize, usize)>>,
    /// Edge endpoints by id.
    edges: Vec<(usize, usize)>,
    num_roadmap: usize,
}

impl SearchGraph {
    /// Joins `start` and `goal` (world frame, m) to `roadmap`.
    pub fn new(
        roadmap: &Roadmap,
        start: Point2<f64>,
        goal: Point2<f64>,
        connection_radius_m: f64,
    ) -> Result<Self, PlanningError> {
        let n = roadmap.len();
        let mut positions = roadmap.nodes().to_vec();
        positions.push(start);
        positions.push(goal);
        let mut neighbours = vec![Vec::new(); n + 2];
        let mut edges = Vec::new();
        let mut add = |a: usize, b: usize, neighbours: &mut Vec<Vec<(usize, usize)>>| {
            let id = edges.len();
            edges.push((a, b));
            if let Some(l) = neighbours.get_mut(a) {
                l.push((b, id));
            }
            if let Some(l) = neighbours.get_mut(b) {
                l.push((a, id));
            }
        };
        for (a, b) in roadmap.edges() {
            add(a, b, &mut neighbours);
        }
        let near_start = roadmap.nodes_within(&start, connection_radius_m);
        if near_start.is_empty() {
            return Err(PlanningError::NoNodeNearStart {
                radius_m: connection_radius_m,
            });
        }
        let near_goal = roadmap.nodes_within(&goal, connection_radius_m);
        if near_goal.is_empty() {
            return Err(PlanningError::NoNodeNearGoal {
                radius_m: connection_radius_m,
            });
        }
        for i in near_start {
            add(n, i, &mut neighbours);
        }
        for i in near_goal {
            add(i, n + 1, &mut neighbours);
        }
        for l in &mut neighbours {
            l.sort_unstable();
        }
        Ok(Self {
            positions,
            neighbours,
            edges,
            num_roadmap: n,
        })
    }

    /// Index of the start.
    pub fn start(&self) -> usize {
        self.num_roadmap
    }

    /// Index of the goal.
    pub fn goal(&self) -> usize {
        self.num_roadmap + 1
    }

    /// Number of nodes including start and goal.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Always false (start and goal exist).
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Position of node `i` (world frame, m); the origin for an unknown index.
    pub fn position(&self, i: usize) -> Point2<f64> {
        self.positions
            .get(i)
            .copied()
            .unwrap_or_else(Point2::origin)
    }

    /// (neighbour, edge id) pairs of node `i`.
    pub fn neighbours(&self, i: usize) -> &[(usize, usize)] {
        self.neighbours.get(i).map(Vec::as_slice).unwrap_or(&[])
    }

    /// The endpoints of every edge, by id.
    pub fn edges(&self) -> &[(usize, usize)] {
        &self.edges
    }

    /// The edge id joining `a` and `b`, if they are adjacent.
    pub fn edge_between(&self, a: usize, b: usize) -> Option<usize> {
        self.neighbours(a)
            .iter()
            .find(|&&(m, _)| m == b)
            .map(|&(_, id)| id)
    }

    /// The plan node of index `i`.
    pub fn plan_node(&self, i: usize) -> PlanNode {
        if i == self.start() {
            PlanNode::Start
        } else if i == self.goal() {
            PlanNode::Goal
        } else {
            PlanNode::Node(i)
        }
    }

    /// The index of a plan node (`None` for an unknown roadmap node).
    pub fn index_of(&self, p: PlanNode) -> Option<usize> {
        match p {
            PlanNode::Start => Some(self.start()),
            PlanNode::Goal => Some(self.goal()),
            PlanNode::Node(i) => (i < self.num_roadmap).then_some(i),
        }
    }
}

/// How beliefs move along edges and how big they are.
pub trait BeliefModel {
    /// The belief type.
    type Belief;
    /// The belief after edge `edge` from node `from` to node `to`, with its size, or `None`
    /// if its size is provably not strictly below `bound` (the search would discard it; this
    /// lets a model skip exact work). Returning the size always is also correct.
    fn successor(
        &mut self,
        belief: &Self::Belief,
        from: usize,
        to: usize,
        edge: usize,
        bound: f64,
    ) -> Result<Option<(Self::Belief, f64)>, PlanningError>;
}

/// Counters from one search.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SearchStats {
    /// States popped and expanded.
    pub expansions: usize,
    /// Successor beliefs computed.
    pub successors: usize,
    /// Successors that passed dominance and were queued.
    pub queued: usize,
    /// Whether the timeout stopped the search.
    pub timed_out: bool,
    /// BRULE-E only (0 otherwise): how many distinct landmark configurations its N samples
    /// hold, i.e. how many inner searches it ran (each distinct configuration is planned and
    /// evaluated once; the other counters still add up every sample's search).
    pub distinct_configurations: usize,
}

/// The result of a search: the path (graph indices, start first, goal last), the belief and
/// size at every node of it, and counters.
#[derive(Clone, Debug)]
pub struct SearchOutcome<B> {
    /// Graph indices from start to goal.
    pub path: Vec<usize>,
    /// The belief at each node of `path`.
    pub beliefs: Vec<B>,
    /// The size at each node of `path`.
    pub sizes: Vec<f64>,
    /// Counters.
    pub stats: SearchStats,
}

struct Entry<B> {
    node: usize,
    parent: Option<usize>,
    belief: Option<B>,
    size: f64,
}

/// Runs the search from the start with `start_belief` (of size `start_size`).
pub fn search<M: BeliefModel>(
    graph: &SearchGraph,
    model: &mut M,
    start_belief: M::Belief,
    start_size: f64,
    timeout: Option<Duration>,
) -> Result<SearchOutcome<M::Belief>, PlanningError> {
    let t0 = Instant::now();
    let n = graph.len();
    let mut tree: Vec<Entry<M::Belief>> = vec![Entry {
        node: graph.start(),
        parent: None,
        belief: Some(start_belief),
        size: start_size,
    }];
    let mut best = vec![f64::INFINITY; n];
    if let Some(b) = best.get_mut(graph.start()) {
        *b = start_size;
    }
    let mut open_at: Vec<Option<usize>> = vec![None; n];
    let mut queue = VecDeque::from([0usize]);
    let mut best_goal: Option<usize> = None;
    let mut stats = SearchStats::default();
    let goal = graph.goal();
    while let Some(t) = queue.pop_front() {
        if timeout.is_some_and(|limit| t0.elapsed() > limit) {
            stats.timed_out = true;
            break;
        }
        let Some(entry) = tree.get(t) else { continue };
        let node = entry.node;
        if entry.belief.is_none() {
            continue; // cancelled by a better state at the same node
        }
        if open_at.get(node) == Some(&Some(t)) {
            open_at[node] = None;
        }
        if node == goal {
            continue;
        }
        stats.expansions += 1;
        for &(v, edge) in graph.neighbours(node) {
            // no revisits: walk the ancestors
            let mut a = Some(t);
            let mut on_path = false;
            while let Some(i) = a {
                let Some(e) = tree.get(i) else { break };
                if e.node == v {
                    on_path = true;
                    break;
                }
                a = e.parent;
            }
            if on_path {
                continue;
            }
            let Some(belief) = tree.get(t).and_then(|e| e.belief.as_ref()) else {
                break;
            };
            let bound = best.get(v).copied().unwrap_or(f64::INFINITY);
            let next = model.successor(belief, node, v, edge, bound)?;
            stats.successors += 1;
            let Some((b, s)) = next else { continue };
            if s.is_nan() {
                return Err(PlanningError::NonFiniteSize {
                    node: graph.plan_node(v),
                });
            }
            let Some(best_v) = best.get_mut(v) else {
                continue;
            };
            if s >= *best_v {
                continue;
            }
            *best_v = s;
            if let Some(o) = open_at.get(v).copied().flatten()
                && let Some(e) = tree.get_mut(o)
            {
                e.belief = None;
            }
            let idx = tree.len();
            tree.push(Entry {
                node: v,
                parent: Some(t),
                belief: Some(b),
                size: s,
            });
            stats.queued += 1;
            if v == goal {
                best_goal = Some(idx);
            } else {
                open_at[v] = Some(idx);
                queue.push_back(idx);
            }
        }
    }
    let Some(g) = best_goal else {
        return Err(if stats.timed_out {
            PlanningError::Timeout
        } else {
            PlanningError::Unreachable
        });
    };
    let mut chain = Vec::new();
    let mut a = Some(g);
    while let Some(i) = a {
        chain.push(i);
        a = tree.get(i).and_then(|e| e.parent);
    }
    chain.reverse();
    let mut path = Vec::with_capacity(chain.len());
    let mut beliefs = Vec::with_capacity(chain.len());
    let mut sizes = Vec::with_capacity(chain.len());
    for i in chain {
        if let Some(e) = tree.get_mut(i) {
            path.push(e.node);
            sizes.push(e.size);
            if let Some(b) = e.belief.take() {
                beliefs.push(b);
            }
        }
    }
    Ok(SearchOutcome {
        path,
        beliefs,
        sizes,
        stats,
    })
}
