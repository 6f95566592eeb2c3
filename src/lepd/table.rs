//! An explicit joint distribution over a small group.

use std::collections::HashMap;
use std::sync::Arc;

use super::{Assignment, LandmarkIndex, LandmarkSet, Lepd, LepdError, uniform01};

/// Largest group a [`Table`] accepts (patterns are u32 bitmasks over the members).
pub const MAX_TABLE_MEMBERS: usize = 20;

/// Tolerance on the sum of a table's probabilities.
const SUM_TOLERANCE: f64 = 1e-9;

/// An explicit joint over at most [`MAX_TABLE_MEMBERS`] members: listed present-sets with their
/// probabilities; unlisted patterns have probability 0. Partial assignments sum the consistent
/// rows (cost linear in the number of listed rows).
#[derive(Debug, Clone)]
pub struct Table {
    members: LandmarkSet,
    /// Members in increasing order; bit b of a pattern is `locals[b]`.
    locals: Vec<LandmarkIndex>,
    /// (pattern, probability), probabilities positive and summing to 1.
    rows: Vec<(u32, f64)>,
}

impl Table {
    /// Builds the table. Errors (`BadTable` with the reason): more than 20 members, a row
    /// naming a non-member, a row listed twice, a probability NaN or outside [0, 1], or
    /// probabilities not summing to 1 within 1e-9. The sum is then normalised exactly.
    pub fn new(members: LandmarkSet, rows: Vec<(LandmarkSet, f64)>) -> Result<Self, LepdError> {
        let locals: Vec<_> = members.iter().collect();
        if locals.len() > MAX_TABLE_MEMBERS {
            return Err(LepdError::BadTable(format!(
                "{} members; at most {MAX_TABLE_MEMBERS} are supported",
                locals.len()
            )));
        }
        let mut seen = HashMap::new();
        let mut listed = Vec::with_capacity(rows.len());
        for (r, (present, p)) in rows.iter().enumerate() {
            if !p.is_finite() || !(0.0..=1.0).contains(p) {
                return Err(LepdError::BadTable(format!(
                    "row {r}: probability {p} is not in [0, 1]"
                )));
            }
            if let Some(outsider) = present.difference(&members).iter().next() {
                return Err(LepdError::BadTable(format!(
                    "row {r}: landmark {outsider} is not a member of the table"
                )));
            }
            let mask = mask_of(&locals, |i| present.contains(i));
            if let Some(first) = seen.insert(mask, r) {
                return Err(LepdError::BadTable(format!(
                    "rows {first} and {r} list the same present set"
                )));
            }
            listed.push((mask, *p));
        }
        let sum: f64 = listed.iter().map(|(_, p)| p).sum();
        if (sum - 1.0).abs() > SUM_TOLERANCE {
            return Err(LepdError::BadTable(format!(
                "probabilities sum to {sum}, not 1"
            )));
        }
        Ok(Self::from_rows(members, locals, listed))
    }

    fn from_rows(members: LandmarkSet, locals: Vec<LandmarkIndex>, rows: Vec<(u32, f64)>) -> Self {
        let sum: f64 = rows.iter().map(|(_, p)| p).sum();
        let rows = rows
            .into_iter()
            .filter(|(_, p)| *p > 0.0)
            .map(|(m, p)| (m, p / sum))
            .collect();
        Self {
            members,
            locals,
            rows,
        }
    }

    /// (decided mask, present mask) of an assignment over the members.
    fn masks(&self, assignment: &Assignment) -> (u32, u32) {
        let decided = mask_of(&self.locals, |i| assignment.decided().contains(i));
        let present = mask_of(&self.locals, |i| assignment.present().contains(i));
        (decided, present)
    }

    fn set_of(&self, mask: u32) -> LandmarkSet {
        self.locals
            .iter()
            .enumerate()
            .filter(|(b, _)| mask & (1 << b) != 0)
            .map(|(_, &i)| i)
            .collect()
    }
}

/// Bitmask over `locals` of the members satisfying `pred`.
fn mask_of(locals: &[LandmarkIndex], pred: impl Fn(LandmarkIndex) -> bool) -> u32 {
    locals
        .iter()
        .enumerate()
        .filter(|&(_, &i)| pred(i))
        .fold(0, |m, (b, _)| m | (1 << b))
}

impl Lepd for Table {
    fn members(&self) -> &LandmarkSet {
        &self.members
    }

    fn log_prob(&self, assignment: &Assignment) -> f64 {
        if assignment.has_absent_outside(&self.members) {
            return f64::NEG_INFINITY;
        }
        self.log_prob_of_members(assignment)
    }

    fn log_prob_of_members(&self, assignment: &Assignment) -> f64 {
        let (decided, present) = self.masks(assignment);
        self.rows
            .iter()
            .filter(|(m, _)| m & decided == present)
            .map(|(_, p)| p)
            .sum::<f64>()
            .ln()
    }

    fn log_marginals(&self, subset: &LandmarkSet) -> Vec<(Assignment, f64)> {
        let within = subset.intersection(&self.members);
        let smask = mask_of(&self.locals, |i| within.contains(i));
        let mut sums: Vec<(u32, f64)> = Vec::new();
        for &(m, p) in &self.rows {
            let key = m & smask;
            match sums.iter_mut().find(|(k, _)| *k == key) {
                Some((_, s)) => *s += p,
                None => sums.push((key, p)),
            }
        }
        sums.sort_unstable_by_key(|(k, _)| *k);
        sums.into_iter()
            .map(|(k, s)| {
                (
                    Assignment::from_sets(within.clone(), &self.set_of(k)),
                    s.ln(),
                )
            })
            .collect()
    }

    fn sample(&self, rng: &mut dyn rand::Rng) -> LandmarkSet {
        let mut u = uniform01(rng);
        for &(m, p) in &self.rows {
            if u < p {
                return self.set_of(m);
            }
            u -= p;
        }
        // Rounding left u at or above the total: take the last row.
        self.rows
            .last()
            .map(|&(m, _)| self.set_of(m))
            .unwrap_or_default()
    }

    fn conditioned(&self, assignment: &Assignment) -> Result<Arc<dyn Lepd>, LepdError> {
        if assignment.has_absent_outside(&self.members) {
            return Err(LepdError::ImpossibleCondition);
        }
        let (decided, present) = self.masks(assignment);
        let rows: Vec<_> = self
            .rows
            .iter()
            .copied()
            .filter(|(m, _)| m & decided == present)
            .collect();
        if rows.is_empty() {
            return Err(LepdError::ImpossibleCondition);
        }
        Ok(Arc::new(Self::from_rows(
            self.members.clone(),
            self.locals.clone(),
            rows,
        )))
    }
}
