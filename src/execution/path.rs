//! The path the executor follows: the plan's roadmap nodes as a polyline in the `map` frame,
//! parametrised by arc length.

use nalgebra::{Point2, Vector2};

use super::ExecutionError;

/// A polyline through the plan's nodes (`map` frame, metres), with the arc length of each node.
#[derive(Clone, Debug, PartialEq)]
pub struct FollowPath {
    node_ids: Vec<usize>,
    points: Vec<Point2<f64>>,
    /// Arc length from the first point to each point, metres (same length as `points`).
    cum_s: Vec<f64>,
}

impl FollowPath {
    /// A path through `points` (one per roadmap node, `node_ids` in the same order). Needs at
    /// least one point, finite coordinates and equal lengths.
    pub fn new(node_ids: Vec<usize>, points: Vec<Point2<f64>>) -> Result<Self, ExecutionError> {
        if points.is_empty() {
            return Err(ExecutionError::BadPath("the plan has no nodes".into()));
        }
        if node_ids.len() != points.len() {
            return Err(ExecutionError::BadPath(format!(
                "{} node ids for {} points",
                node_ids.len(),
                points.len()
            )));
        }
        if let Some(i) = points
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(ExecutionError::BadPath(format!("point {i} is not finite")));
        }
        let mut cum_s = Vec::with_capacity(points.len());
        let mut s = 0.0;
        let mut prev = points[0];
        for p in &points {
            s += (p - prev).norm();
            cum_s.push(s);
            prev = *p;
        }
        Ok(Self {
            node_ids,
            points,
            cum_s,
        })
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.points.len()
    }
    /// Never true (a path has at least one node); for clippy's sake.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
    /// The nodes' positions, `map` frame.
    pub fn points(&self) -> &[Point2<f64>] {
        &self.points
    }
    /// The roadmap node ids.
    pub fn node_ids(&self) -> &[usize] {
        &self.node_ids
    }
    /// Position of node `i` (clamped to the last).
    pub fn point(&self, i: usize) -> Point2<f64> {
        let i = i.min(self.points.len() - 1);
        self.points[i]
    }
    /// Arc length at node `i` (clamped to the last), metres.
    pub fn node_s(&self, i: usize) -> f64 {
        let i = i.min(self.cum_s.len() - 1);
        self.cum_s[i]
    }
    /// Total length, metres.
    pub fn length(&self) -> f64 {
        self.cum_s[self.cum_s.len() - 1]
    }

    /// The point at arc length `s` (clamped to the path).
    pub fn point_at(&self, s: f64) -> Point2<f64> {
        let s = s.clamp(0.0, self.length());
        for i in 1..self.points.len() {
            if s <= self.cum_s[i] {
                let seg = self.cum_s[i] - self.cum_s[i - 1];
                if seg <= 0.0 {
                    return self.points[i];
                }
                let t = (s - self.cum_s[i - 1]) / seg;
                return self.points[i - 1] + (self.points[i] - self.points[i - 1]) * t;
            }
        }
        self.points[self.points.len() - 1]
    }

    /// Unit direction of the path at arc length `s` (of the segment containing it; zero vector
    /// for a one-point path).
    pub fn direction_at(&self, s: f64) -> Vector2<f64> {
        let s = s.clamp(0.0, self.length());
        for i in 1..self.points.len() {
            let seg = self.points[i] - self.points[i - 1];
            if s <= self.cum_s[i] && seg.norm() > 0.0 {
                return seg / seg.norm();
            }
        }
        Vector2::zeros()
    }

    /// Arc length of the point of the path closest to `p`, searching only the part of the path
    /// between arc lengths `s_min` and `s_max` (so that progress is monotonic and a path that
    /// comes back near itself does not make the robot jump ahead).
    pub fn project(&self, p: &Point2<f64>, s_min: f64, s_max: f64) -> f64 {
        let mut best_s = s_min.clamp(0.0, self.length());
        let mut best_d = f64::INFINITY;
        for i in 1..self.points.len() {
            let (s0, s1) = (self.cum_s[i - 1], self.cum_s[i]);
            if s1 < s_min || s0 > s_max {
                continue;
            }
            let a = self.points[i - 1];
            let seg = self.points[i] - a;
            let len2 = seg.norm_squared();
            let t = if len2 > 0.0 {
                ((p - a).dot(&seg) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let s = (s0 + t * (s1 - s0)).clamp(s_min, s_max);
            let d = (self.point_at(s) - p).norm();
            if d < best_d {
                best_d = d;
                best_s = s;
            }
        }
        best_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l_path() -> FollowPath {
        FollowPath::new(
            vec![7, 8, 9],
            vec![
                Point2::new(0.0, 0.0),
                Point2::new(4.0, 0.0),
                Point2::new(4.0, 3.0),
            ],
        )
        .unwrap()
    }

    #[test]
    fn arc_lengths_and_interpolation() {
        let p = l_path();
        assert_eq!(p.length(), 7.0);
        assert_eq!(p.node_s(1), 4.0);
        assert!((p.point_at(5.5) - Point2::new(4.0, 1.5)).norm() < 1e-12);
        assert_eq!(p.point_at(100.0), Point2::new(4.0, 3.0));
        assert!((p.direction_at(5.0) - Vector2::new(0.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn projection_is_the_nearest_point_within_the_window() {
        let p = l_path();
        // Brute force over a fine sampling of the path.
        let q = Point2::new(3.2, 1.1);
        let brute = (0..=7000)
            .map(|k| k as f64 * 1e-3)
            .min_by(|a, b| {
                let da = (p.point_at(*a) - q).norm();
                let db = (p.point_at(*b) - q).norm();
                da.total_cmp(&db)
            })
            .unwrap();
        assert!((p.project(&q, 0.0, 7.0) - brute).abs() < 2e-3);
        // With the window starting after the corner, the answer stays after it.
        assert!(p.project(&Point2::new(1.0, 0.0), 4.5, 7.0) >= 4.5);
    }

    #[test]
    fn rejects_empty_and_non_finite_paths() {
        assert!(FollowPath::new(vec![], vec![]).is_err());
        assert!(FollowPath::new(vec![0], vec![Point2::new(f64::NAN, 0.0)]).is_err());
        assert!(FollowPath::new(vec![0, 1], vec![Point2::new(0.0, 0.0)]).is_err());
    }
}
