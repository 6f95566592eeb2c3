//! The node type of a plan, from the search to the executor and the log: the start, a roadmap
//! node by its index, or the goal.

use serde::Serialize;

/// A node of a plan: the start, a roadmap node (its index), or the goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum PlanNode {
    /// The start position.
    Start,
    /// Roadmap node `i`.
    Node(usize),
    /// The goal position.
    Goal,
}
