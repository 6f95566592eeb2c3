//! Cross-track error of a trajectory against a nominal path (docs/REFERENCE.md, Robot side, the
//! authors' `create_robot_experiment_plots.ipynb`).
//!
//! The nominal path (the plan's node positions, map frame) is sampled along each edge of
//! length `L` with `n = max(1, round(L / spacing))` equal steps (the reference's
//! `int((L + 0.5) / 1)` at 1 m), each sample a pose carrying its edge's heading; the first
//! sample of an edge replaces the last of the previous one, so a node between two edges carries
//! the heading of the edge leaving it, and the goal carries the last edge's heading.
//!
//! Correspondence is two-way nearest neighbour: each trajectory point is assigned to its
//! nearest sample; each sample then takes, among the points assigned to it, the nearest one
//! (if no point chose it, the nearest point overall). The error is that point's y coordinate in
//! the sample's frame: **positive = robot left of the path** (Nav2's `TrackingFeedback`
//! convention, REP-103 y left).

use nalgebra::{Point2, Vector2};

use crate::geometry::{Pose2, pose};

/// One sample of the nominal path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NominalSample {
    /// Distance along the path from its start, metres.
    pub arc_length_m: f64,
    /// The sample's pose: position on the path, heading of its edge (map frame).
    pub map_from_sample: Pose2,
    /// Index of the edge it lies on (0 = first edge).
    pub edge: usize,
}

/// Samples the polyline `waypoints` every `spacing_m` (see the module doc). Zero-length edges
/// (repeated waypoints) are skipped. Fewer than two distinct waypoints give one sample at the
/// first waypoint with heading 0, or none for an empty path.
pub fn sample_path(waypoints: &[Point2<f64>], spacing_m: f64) -> Vec<NominalSample> {
    let spacing = if spacing_m.is_finite() && spacing_m > 0.0 {
        spacing_m
    } else {
        1.0
    };
    let mut out: Vec<NominalSample> = Vec::new();
    let mut s0 = 0.0;
    for (edge, pair) in waypoints.windows(2).enumerate() {
        let (a, b) = match pair {
            [a, b] => (a, b),
            _ => continue,
        };
        let d = b - a;
        let len = d.norm();
        if len <= 1e-12 {
            continue;
        }
        let heading = d.y.atan2(d.x);
        let n = ((len / spacing).round() as usize).max(1);
        if out.last().is_some() {
            out.pop(); // the node: re-added with this edge's heading
        }
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let p = a + d * t;
            out.push(NominalSample {
                arc_length_m: s0 + len * t,
                map_from_sample: pose(p.x, p.y, heading),
                edge,
            });
        }
        s0 += len;
    }
    if out.is_empty()
        && let Some(p) = waypoints.first()
    {
        out.push(NominalSample {
            arc_length_m: 0.0,
            map_from_sample: pose(p.x, p.y, 0.0),
            edge: 0,
        });
    }
    out
}

/// Signed lateral offset of `p` in the frame of `sample`: positive left.
pub fn lateral_offset(sample: &Pose2, p: &Point2<f64>) -> f64 {
    let local = sample.inverse_transform_point(p);
    local.y
}

/// The cross-track error at each sample (see the module doc); `None` for every sample when
/// the trajectory is empty.
pub fn cross_track_errors(
    samples: &[NominalSample],
    trajectory: &[Point2<f64>],
) -> Option<Vec<f64>> {
    if trajectory.is_empty() || samples.is_empty() {
        return None;
    }
    let sample_pos: Vec<Point2<f64>> = samples
        .iter()
        .map(|s| Point2::from(s.map_from_sample.translation.vector))
        .collect();
    // Forward: each trajectory point -> its nearest sample.
    let mut best_for_sample: Vec<Option<(f64, usize)>> = vec![None; samples.len()];
    for (ti, p) in trajectory.iter().enumerate() {
        let Some((si, d2)) = nearest(&sample_pos, p) else {
            continue;
        };
        if let Some(slot) = best_for_sample.get_mut(si)
            && slot.is_none_or(|(bd, _)| d2 < bd)
        {
            *slot = Some((d2, ti));
        }
    }
    let mut out = Vec::with_capacity(samples.len());
    for (si, s) in samples.iter().enumerate() {
        let ti = match best_for_sample.get(si).copied().flatten() {
            Some((_, ti)) => ti,
            None => {
                let sp = sample_pos.get(si)?;
                nearest(trajectory, sp)?.0
            }
        };
        let p = trajectory.get(ti)?;
        out.push(lateral_offset(&s.map_from_sample, p));
    }
    Some(out)
}

/// Index and squared distance of the point of `set` nearest to `p`.
fn nearest(set: &[Point2<f64>], p: &Point2<f64>) -> Option<(usize, f64)> {
    set.iter()
        .enumerate()
        .map(|(i, q)| (i, (q - p).norm_squared()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Positions of a polyline offset to its left by `offset_m` (negative: right), with the
/// corners joined by the intersection of the offset edges (mitre). For tests and plots.
pub fn offset_polyline(waypoints: &[Point2<f64>], offset_m: f64) -> Vec<Point2<f64>> {
    let normals: Vec<Vector2<f64>> = waypoints
        .windows(2)
        .filter_map(|w| match w {
            [a, b] => {
                let d = (b - a).try_normalize(1e-12)?;
                Some(Vector2::new(-d.y, d.x))
            }
            _ => None,
        })
        .collect();
    let mut out = Vec::with_capacity(waypoints.len());
    for (i, p) in waypoints.iter().enumerate() {
        let n_in = if i > 0 { normals.get(i - 1) } else { None };
        let n_out = normals.get(i);
        let n = match (n_in, n_out) {
            (Some(a), Some(b)) => {
                let m = a + b;
                let denom = 1.0 + a.dot(b);
                if denom.abs() < 1e-9 { *a } else { m / denom }
            }
            (Some(a), None) | (None, Some(a)) => *a,
            (None, None) => Vector2::zeros(),
        };
        out.push(p + n * offset_m);
    }
    out
}

/// Points every `step_m` along a polyline (both ends included), e.g. to densify a trajectory.
pub fn densify(waypoints: &[Point2<f64>], step_m: f64) -> Vec<Point2<f64>> {
    let mut out = Vec::new();
    for w in waypoints.windows(2) {
        if let [a, b] = w {
            let len = (b - a).norm();
            let n = ((len / step_m).ceil() as usize).max(1);
            for k in 0..n {
                out.push(a + (b - a) * (k as f64 / n as f64));
            }
        }
    }
    if let Some(last) = waypoints.last() {
        out.push(*last);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[(f64, f64)]) -> Vec<Point2<f64>> {
        v.iter().map(|&(x, y)| Point2::new(x, y)).collect()
    }

    #[test]
    fn samples_every_metre_with_edge_headings() {
        let s = sample_path(&pts(&[(0.0, 0.0), (3.0, 0.0), (3.0, 2.4)]), 1.0);
        // 3 steps on the first edge, round(2.4) = 2 on the second: 4 + 2 samples.
        assert_eq!(s.len(), 6);
        let arc: Vec<f64> = s.iter().map(|x| x.arc_length_m).collect();
        let want = [0.0, 1.0, 2.0, 3.0, 4.2, 5.4];
        for (a, w) in arc.iter().zip(want) {
            assert!((a - w).abs() < 1e-12, "{arc:?}");
        }
        // The corner carries the heading of the edge leaving it.
        assert!(
            (s[3].map_from_sample.rotation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-12
        );
        assert!(s[2].map_from_sample.rotation.angle().abs() < 1e-12);
        assert_eq!(s[5].edge, 1);
        // A short edge still gets one step; an empty path none; one point one sample.
        assert_eq!(sample_path(&pts(&[(0.0, 0.0), (0.3, 0.0)]), 1.0).len(), 2);
        assert!(sample_path(&[], 1.0).is_empty());
        assert_eq!(sample_path(&pts(&[(1.0, 1.0)]), 1.0).len(), 1);
    }

    #[test]
    fn straight_path_shifted_left_gives_plus_and_right_gives_minus() {
        let path = pts(&[(0.0, 0.0), (10.0, 0.0)]);
        let s = sample_path(&path, 1.0);
        for (offset, want) in [(0.3, 0.3), (-0.3, -0.3)] {
            let traj = densify(&offset_polyline(&path, offset), 0.05);
            let e = cross_track_errors(&s, &traj).unwrap();
            assert_eq!(e.len(), 11);
            for v in &e {
                assert!((v - want).abs() < 1e-9, "offset {offset}: {e:?}");
            }
        }
    }

    #[test]
    fn the_sign_follows_the_path_direction_not_the_world_axes() {
        // Driving west (heading pi): "left" is south (-y).
        let path = pts(&[(10.0, 0.0), (0.0, 0.0)]);
        let s = sample_path(&path, 1.0);
        let traj = densify(&pts(&[(10.0, -0.3), (0.0, -0.3)]), 0.05);
        let e = cross_track_errors(&s, &traj).unwrap();
        // One error per sample (an empty list must not pass), each +0.3 m.
        assert_eq!(e.len(), 11);
        for v in &e {
            assert!((v - 0.3).abs() < 1e-9, "{e:?}");
        }
    }

    #[test]
    fn turning_paths_keep_the_offset_on_every_edge() {
        // Left and right turns, an acute zig-zag: every sample but the corners sees exactly the
        // offset; at corners the nearest offset point may sit on either edge.
        let paths = [
            pts(&[(0.0, 0.0), (5.0, 0.0), (5.0, 5.0), (0.0, 5.0)]),
            pts(&[(0.0, 0.0), (5.0, 0.0), (5.0, -5.0), (10.0, -5.0)]),
            pts(&[(0.0, 0.0), (4.0, 3.0), (8.0, 0.0), (12.0, 3.0)]),
        ];
        for path in &paths {
            let s = sample_path(path, 1.0);
            for offset in [0.3, -0.3] {
                let traj = densify(&offset_polyline(path, offset), 0.02);
                let e = cross_track_errors(&s, &traj).unwrap();
                assert_eq!(e.len(), s.len());
                let corner = |i: usize| {
                    let p = Point2::from(s[i].map_from_sample.translation.vector);
                    path[1..path.len() - 1]
                        .iter()
                        .any(|c| (c - p).norm() < 1.01)
                };
                for (i, v) in e.iter().enumerate() {
                    if corner(i) {
                        assert!(v.abs() <= 0.3 / 0.5 + 1e-9, "corner sample {i}: {v}");
                    } else {
                        assert!((v - offset).abs() < 0.02, "sample {i} offset {offset}: {v}");
                    }
                }
            }
        }
    }

    #[test]
    fn a_curved_path_sees_its_radial_offset() {
        // A quarter circle of radius 10 m, counter-clockwise (turning left): a trajectory on the
        // circle of radius 9.7 is 0.3 m to the left, radius 10.3 is 0.3 m to the right.
        let arc = |r: f64, n: usize| -> Vec<Point2<f64>> {
            (0..=n)
                .map(|k| {
                    let a = std::f64::consts::FRAC_PI_2 * k as f64 / n as f64;
                    Point2::new(r * a.sin(), 10.0 - r * a.cos())
                })
                .collect()
        };
        let path = arc(10.0, 16);
        let s = sample_path(&path, 1.0);
        for (r, want) in [(9.7, 0.3), (10.3, -0.3)] {
            let e = cross_track_errors(&s, &arc(r, 2000)).unwrap();
            assert_eq!(e.len(), s.len());
            for v in &e {
                // Chords of the nominal polyline sit inside the circle by < r(1-cos(pi/64)).
                assert!((v - want).abs() < 0.02, "radius {r}: {e:?}");
            }
        }
    }

    #[test]
    fn the_two_way_match_ignores_a_pass_along_another_part_of_the_path() {
        // A U-turn path whose return leg runs 1.2 m from the outgoing leg; the trajectory
        // follows the path 0.3 m left. One-way nearest-point matching can grab the other leg's
        // points; the two-way match must not.
        let path = pts(&[(0.0, 0.0), (6.0, 0.0), (6.0, 1.2), (0.0, 1.2)]);
        let s = sample_path(&path, 1.0);
        let traj = densify(&offset_polyline(&path, 0.3), 0.02);
        let e = cross_track_errors(&s, &traj).unwrap();
        assert_eq!(e.len(), s.len());
        let mut checked = 0;
        for (i, v) in e.iter().enumerate() {
            let p = Point2::from(s[i].map_from_sample.translation.vector);
            if p.x < 5.0 {
                checked += 1;
                assert!((v - 0.3).abs() < 0.02, "sample {i} at {p}: {v}");
            }
        }
        // Both legs have samples with x < 5 m (0..=4 on each).
        assert_eq!(checked, 10);
    }

    #[test]
    fn an_empty_trajectory_has_no_errors() {
        let s = sample_path(&pts(&[(0.0, 0.0), (2.0, 0.0)]), 1.0);
        assert!(cross_track_errors(&s, &[]).is_none());
    }
}
