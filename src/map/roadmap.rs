//! The roadmap: points in the world frame (metres) joined by straight, undirected edges.
//! Built from a map file (explicit nodes and edges, or a grid generator); the planner adds the
//! start and goal on top of it.

use nalgebra::Point2;

/// Most nodes a roadmap may have (the paper's grids have 121): the planner keeps beliefs per
/// node, and a grid's `nx * ny` is otherwise an allocation of any size.
pub const MAX_ROADMAP_NODES: usize = 100_000;

/// Errors building a roadmap.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoadmapError {
    /// An edge names a node index that does not exist.
    #[error("edge {edge} refers to node {node}, but there are only {num_nodes} nodes")]
    UnknownNode {
        edge: usize,
        node: usize,
        num_nodes: usize,
    },
    /// An edge joins a node to itself.
    #[error("edge {edge} joins node {node} to itself")]
    SelfLoop { edge: usize, node: usize },
    /// A node coordinate is NaN or infinite.
    #[error("node {node} has a non-finite coordinate")]
    NonFinite { node: usize },
    /// Some nodes cannot be reached from node 0.
    #[error("the roadmap is disconnected: node {node} cannot be reached from node 0")]
    Disconnected { node: usize },
    /// More than [`MAX_ROADMAP_NODES`] nodes.
    #[error("{nodes} nodes is more than the {MAX_ROADMAP_NODES} a roadmap may have")]
    TooManyNodes { nodes: usize },
    /// A grid with no nodes, too many nodes or a non-positive spacing.
    #[error("grid: {0}")]
    BadGrid(String),
}

/// Nodes and undirected edges. Node `i` is at `nodes()[i]` (world frame, metres).
#[derive(Clone, Debug, PartialEq)]
pub struct Roadmap {
    nodes: Vec<Point2<f64>>,
    neighbours: Vec<Vec<usize>>,
}

impl Roadmap {
    /// A roadmap from node positions and undirected edges (pairs of node indices). Duplicate
    /// edges are merged. The roadmap must be connected.
    pub fn new(nodes: Vec<Point2<f64>>, edges: &[(usize, usize)]) -> Result<Self, RoadmapError> {
        if nodes.len() > MAX_ROADMAP_NODES {
            return Err(RoadmapError::TooManyNodes { nodes: nodes.len() });
        }
        if let Some(node) = nodes
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(RoadmapError::NonFinite { node });
        }
        let mut neighbours = vec![Vec::new(); nodes.len()];
        for (edge, &(a, b)) in edges.iter().enumerate() {
            for node in [a, b] {
                if node >= nodes.len() {
                    return Err(RoadmapError::UnknownNode {
                        edge,
                        node,
                        num_nodes: nodes.len(),
                    });
                }
            }
            if a == b {
                return Err(RoadmapError::SelfLoop { edge, node: a });
            }
            if !neighbours[a].contains(&b) {
                neighbours[a].push(b);
                neighbours[b].push(a);
            }
        }
        for list in &mut neighbours {
            list.sort_unstable();
        }
        let roadmap = Self { nodes, neighbours };
        roadmap.check_connected()?;
        Ok(roadmap)
    }

    /// An `nx` x `ny` grid with its lower-left node at `origin`, `spacing_m` apart, joined to its
    /// 4 axis neighbours, plus the 2 diagonals when `diagonals` is true (8-connected, as in the
    /// paper's 11x11 environments). Node index = `iy * nx + ix`.
    pub fn grid(
        origin: Point2<f64>,
        spacing_m: f64,
        nx: usize,
        ny: usize,
        diagonals: bool,
    ) -> Result<Self, RoadmapError> {
        if nx == 0 || ny == 0 {
            return Err(RoadmapError::BadGrid(
                "needs at least one node in each direction".into(),
            ));
        }
        if !(spacing_m.is_finite() && spacing_m > 0.0) {
            return Err(RoadmapError::BadGrid(format!(
                "spacing must be positive, got {spacing_m}"
            )));
        }
        if nx.checked_mul(ny).is_none_or(|n| n > MAX_ROADMAP_NODES) {
            return Err(RoadmapError::BadGrid(format!(
                "{nx} x {ny} nodes is more than the {MAX_ROADMAP_NODES} a roadmap may have"
            )));
        }
        let idx = |ix: usize, iy: usize| iy * nx + ix;
        let mut nodes = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                nodes.push(Point2::new(
                    origin.x + spacing_m * ix as f64,
                    origin.y + spacing_m * iy as f64,
                ));
            }
        }
        let mut edges = Vec::new();
        for iy in 0..ny {
            for ix in 0..nx {
                if ix + 1 < nx {
                    edges.push((idx(ix, iy), idx(ix + 1, iy)));
                }
                if iy + 1 < ny {
                    edges.push((idx(ix, iy), idx(ix, iy + 1)));
                }
                if diagonals && ix + 1 < nx && iy + 1 < ny {
                    edges.push((idx(ix, iy), idx(ix + 1, iy + 1)));
                    edges.push((idx(ix + 1, iy), idx(ix, iy + 1)));
                }
            }
        }
        Self::new(nodes, &edges)
    }

    /// Node positions, world frame, metres.
    pub fn nodes(&self) -> &[Point2<f64>] {
        &self.nodes
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the roadmap has no nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Neighbours of node `i`, ascending (empty for an unknown index).
    pub fn neighbours(&self, i: usize) -> &[usize] {
        self.neighbours.get(i).map(Vec::as_slice).unwrap_or(&[])
    }

    /// Every undirected edge once, as (smaller, larger) node indices.
    pub fn edges(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.neighbours
            .iter()
            .enumerate()
            .flat_map(|(a, list)| list.iter().filter(move |&&b| b > a).map(move |&b| (a, b)))
    }

    /// Nodes strictly closer than `radius_m` to `p`.
    pub fn nodes_within(&self, p: &Point2<f64>, radius_m: f64) -> Vec<usize> {
        (0..self.nodes.len())
            .filter(|&i| (self.nodes[i] - p).norm() < radius_m)
            .collect()
    }

    fn check_connected(&self) -> Result<(), RoadmapError> {
        if self.nodes.is_empty() {
            return Ok(());
        }
        let mut seen = vec![false; self.nodes.len()];
        let mut stack = vec![0];
        seen[0] = true;
        while let Some(n) = stack.pop() {
            for &m in &self.neighbours[n] {
                if !seen[m] {
                    seen[m] = true;
                    stack.push(m);
                }
            }
        }
        match seen.iter().position(|s| !s) {
            Some(node) => Err(RoadmapError::Disconnected { node }),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_grid_has_121_nodes_and_8_connectivity() {
        let r = Roadmap::grid(Point2::origin(), 10.0, 11, 11, true).unwrap();
        assert_eq!(r.len(), 121);
        // interior node (5,5) = 60 has 8 neighbours, corner 0 has 3
        assert_eq!(r.neighbours(60).len(), 8);
        assert_eq!(r.neighbours(0), &[1, 11, 12]);
        // 2*11*10 axis edges + 2*10*10 diagonals
        assert_eq!(r.edges().count(), 220 + 200);
    }

    #[test]
    fn disconnected_and_bad_edges_are_errors() {
        let nodes = vec![
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(5.0, 0.0),
        ];
        assert_eq!(
            Roadmap::new(nodes.clone(), &[(0, 1)]).unwrap_err(),
            RoadmapError::Disconnected { node: 2 }
        );
        assert!(matches!(
            Roadmap::new(nodes.clone(), &[(0, 3)]).unwrap_err(),
            RoadmapError::UnknownNode { node: 3, .. }
        ));
        assert!(matches!(
            Roadmap::new(nodes, &[(1, 1)]).unwrap_err(),
            RoadmapError::SelfLoop { node: 1, .. }
        ));
    }
}
