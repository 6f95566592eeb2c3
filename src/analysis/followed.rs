//! The path a run was commanded to follow, for cross-track error.
//!
//! A run that replans (`planner.replan_on_observation`) follows its first plan up to a switch,
//! then the new plan, and so on. The log keeps every plan made on `/brule/plan` (stamped with
//! the estimate it was planned from) and each switch of the executor as an `adopted` note on
//! `/brule/replan` (stamped at the control tick it switched; a plan made but not switched to,
//! because it was the same route or could not be followed, has no such note).
//!
//! The nominal path is the **concatenated followed path**: the first plan up to where the robot
//! left it, then the next plan from its start (the estimate it was planned from), and so on to
//! the last plan's goal. A robotics user asks "how far was the robot from the path it was told
//! to drive, at each metre of that path": this answers it with one arc-length axis for the whole
//! run (the cross-track plot stays one curve per run), weighs each commanded metre once, and
//! leaves out the rest of an abandoned plan, which the robot was never asked to drive (against
//! the first plan alone, a run that switched routes scores the distance between the routes).
//! Each stretch of the trajectory is thereby measured against the plan in force while it was
//! driven, except within a few samples of a switch, where the two-way nearest match may take
//! either side. A run without replans follows one plan, and its nominal path is that plan,
//! unchanged.

use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::runlog::{LoggedPlan, RunLogData, parse_adopted_note};
use crate::types::Stamp;

/// One plan a run followed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FollowedPlan {
    /// Roadmap node ids of the plan (start and goal included).
    pub node_ids: Vec<usize>,
    /// The plan's node positions, map frame, metres.
    pub xy_m: Vec<[f64; 2]>,
    /// When the executor switched to it, seconds after the first plan's stamp (0 for the first
    /// plan).
    pub adopted_s: f64,
}

/// The plans the run followed, in order, each with the stamp it came into force: the first
/// plan at its own stamp, then every plan the executor switched to (an `adopted` note on
/// `/brule/replan`, matched to the first later logged plan with the same node ids that was made
/// by then). A note without such a plan (a log cut short) is skipped with a warning.
pub fn followed_plans(data: &RunLogData) -> Vec<(Stamp, &LoggedPlan)> {
    let Some(first) = data.plans.first() else {
        return Vec::new();
    };
    let mut out = vec![(first.report.stamp, first)];
    let mut used = 0usize;
    for (stamp, note) in &data.replan_notes {
        let Some(nodes) = parse_adopted_note(note) else {
            continue;
        };
        let found = data
            .plans
            .iter()
            .enumerate()
            .skip(used + 1)
            .find(|(_, p)| p.report.node_ids == nodes && p.report.stamp <= *stamp);
        match found {
            Some((i, p)) => {
                used = i;
                out.push((*stamp, p));
            }
            None => tracing::warn!(
                "{}: the switch at {:.3} s to nodes {nodes:?} has no logged plan; ignored",
                data.path.display(),
                stamp.as_secs_f64()
            ),
        }
    }
    out
}

/// The followed path through `plans` (node positions, map frame), see the module doc: each
/// later plan's start is projected onto the legs of the plan before it (at or after where that
/// plan began), that plan is cut there, and the later plan follows from its start.
pub fn followed_path(plans: &[Vec<Point2<f64>>]) -> Vec<Point2<f64>> {
    let mut path: Vec<Point2<f64>> = Vec::new();
    // Index in `path` of the current plan's first point.
    let mut current_from = 0usize;
    for plan in plans {
        let Some(start) = plan.first() else {
            continue;
        };
        if path.len() >= 2 {
            let cut = path
                .windows(2)
                .enumerate()
                .skip(current_from)
                .filter_map(|(leg, w)| match w {
                    [a, b] => {
                        let c = closest_on_segment(a, b, start);
                        Some((leg, c, (c - start).norm_squared()))
                    }
                    _ => None,
                })
                .min_by(|x, y| x.2.total_cmp(&y.2));
            if let Some((leg, c, _)) = cut {
                path.truncate(leg + 1);
                path.push(c);
            }
        }
        current_from = path.len();
        path.extend(plan.iter().copied());
    }
    path
}

/// The point of segment `a`-`b` nearest to `p`.
fn closest_on_segment(a: &Point2<f64>, b: &Point2<f64>, p: &Point2<f64>) -> Point2<f64> {
    let d = b - a;
    let len2 = d.norm_squared();
    if len2 <= 1e-24 {
        return *a;
    }
    let t = ((p - a).dot(&d) / len2).clamp(0.0, 1.0);
    a + d * t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runlog::adopted_note;

    fn pts(v: &[(f64, f64)]) -> Vec<Point2<f64>> {
        v.iter().map(|&(x, y)| Point2::new(x, y)).collect()
    }

    #[test]
    fn adopted_notes_read_back_and_other_notes_do_not() {
        let note = adopted_note(2, &[20, 3, 21], "turns toward node 3");
        assert_eq!(parse_adopted_note(&note), Some(vec![20, 3, 21]));
        for other in [
            "replan 1 (1 declared, last tag 7 absent): nodes [20, 3, 21]",
            "replan 1: the same route on, nothing changes",
            "replan 1 not followed: too short; following the current plan",
            "plan: nodes [1, 2]",
        ] {
            assert_eq!(parse_adopted_note(other), None, "{other}");
        }
    }

    #[test]
    fn one_plan_is_its_own_followed_path() {
        let p = pts(&[(0.0, 0.0), (6.0, 0.0), (6.0, 4.0)]);
        assert_eq!(followed_path(std::slice::from_ref(&p)), p);
    }

    #[test]
    fn a_switch_cuts_the_first_plan_where_the_second_starts() {
        // Driving east along y = 0 to (10, 0) then north; at (4, 0.2) the robot replans south.
        let first = pts(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]);
        let second = pts(&[(4.0, 0.2), (4.0, -6.0), (10.0, -6.0)]);
        let path = followed_path(&[first, second]);
        let want = pts(&[
            (0.0, 0.0),
            (4.0, 0.0),
            (4.0, 0.2),
            (4.0, -6.0),
            (10.0, -6.0),
        ]);
        assert_eq!(path.len(), want.len(), "{path:?}");
        for (p, w) in path.iter().zip(&want) {
            assert!((p - w).norm() < 1e-12, "{path:?}");
        }
    }
}
