//! The BRULE belief: a Gaussian mixture over robot poses in which every component shares one
//! mean and is keyed by a partial landmark-presence [`Assignment`] (a "consistent set" of
//! evanescence configurations); docs/REFERENCE.md, BRULE.
//!
//! In: the parent belief, the LEPD, the LEPD members and the always-present landmarks near an
//! edge, an edge-transform provider (usually an [`EdgeCache`](super::edge::EdgeCache)), an
//! optional component bound K and an RNG. Out: the child belief at the end of the edge.
//!
//! Splitting: every undecided member near the edge is enumerated present/absent for every
//! parent; each child's weight is the **exact** LEPD probability of its merged partial
//! assignment (not a running product), renormalised over the kept children; the normaliser
//! is the tracked prior mass. Zero-probability children are dropped (the reference keeps them
//! with weight 0). With a bound K, K children are drawn without replacement
//! (Efraimidis-Spirakis, log keys) before any transform is computed (deferred computation);
//! when the enumeration itself would exceed [`MAX_ENUMERATED_CANDIDATES`], the reference's
//! systematic resampling is used instead (K ticks over the parents, one conditioned LEPD
//! sample each; duplicates merge).
//!
//! **Deviation from the authors' code (docs/REFERENCE.md, last section):** the authors'
//! `TransformComputer` sets the end heading of an edge to the target's bearing relative to the
//! robot's current heading instead of the absolute heading. Here the mean after an edge carries the simulated absolute
//! heading, exactly as the plain BRM does, so BRULE and its evaluation use the same geometry.

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::Matrix3;
use rand::RngExt;

use super::edge::EdgeSimulation;
use super::metric::UncertaintyMetric;
use crate::geometry::Pose2;
use crate::lepd::{Assignment, LandmarkIndex, LandmarkSet, Lepd};
use crate::stats::sample_without_replacement;

/// Beyond this many enumerated children (summed over parents) a bounded split switches to
/// systematic resampling, as the reference does (its threshold: K * 2^k >= 1e5).
pub const MAX_ENUMERATED_CANDIDATES: usize = 100_000;
/// Distinct present sets memoised per split before falling back to the provider (whose
/// lookup hashes the set).
const LOCAL_MEMO: usize = 32;
/// An unbounded (exact) split refuses to create more children than this.
pub const MAX_EXACT_COMPONENTS: usize = 1 << 22;

/// Errors splitting a mixture.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MixtureError {
    /// The exact mixture would have too many components; bound K (`max_components`).
    #[error(
        "the exact mixture would need {needed} components (limit {MAX_EXACT_COMPONENTS}); set a component bound K"
    )]
    TooManyComponents {
        /// How many children the split would create.
        needed: usize,
    },
    /// Every child has probability zero (the LEPD contradicts the parent's assignment).
    #[error("every child of the split has probability zero")]
    ZeroProbability,
    /// Conditioning the LEPD for systematic resampling failed.
    #[error("conditioning the LEPD failed: {0}")]
    Lepd(#[from] crate::lepd::LepdError),
    /// A component bound of zero.
    #[error("max_components must be at least 1")]
    ZeroBound,
}

/// One mixture component.
#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    /// The partial presence assignment over LEPD members this component stands for.
    pub assignment: Assignment,
    /// Natural log of the exact prior probability of `assignment` (not normalised).
    pub log_prob: f64,
    /// Covariance in the robot body frame at the shared mean, (x_m, y_m, theta_rad).
    pub cov_in_robot: Matrix3<f64>,
}

/// The size a successor must stay below to be worth building ([`MixtureBelief::propagate_below`]):
/// `bound` in the units of `metric`'s size.
#[derive(Clone, Copy, Debug)]
pub struct SizeBelow<'a> {
    /// The uncertainty metric that sizes the belief.
    pub metric: &'a UncertaintyMetric,
    /// The size the successor must stay below (`f64::INFINITY`: any size).
    pub bound: f64,
}

/// The landmarks near one edge, split by role.
#[derive(Clone, Copy, Debug)]
pub struct EdgeLandmarks<'a> {
    /// LEPD members near the edge, ascending.
    pub near_members: &'a [LandmarkIndex],
    /// Non-members near the edge (always present).
    pub near_always_present: &'a LandmarkSet,
}

/// BRULE's Gaussian-mixture belief with one shared mean.
#[derive(Clone, Debug, PartialEq)]
pub struct MixtureBelief {
    world_from_robot: Pose2,
    components: Vec<Component>,
    log_mass_tracked: f64,
}

struct Candidate {
    parent: usize,
    /// Presence bits over the parent's undecided near members (bit j = `undecided[j]`).
    bits: u64,
    /// Offset into the shared undecided-list buffer, and its length.
    undecided: (usize, usize),
    log_prob: f64,
}

/// A kept child before its assignment is built.
struct Child {
    parent: usize,
    log_prob: f64,
    extension: Extension,
}

/// How a child's assignment extends its parent's.
enum Extension {
    /// Presence bits over the parent's undecided near members (bit j = `undecided[j]`).
    Bits {
        bits: u64,
        /// Offset and length of the parent's undecided list in the split's buffer.
        span: (usize, usize),
    },
    /// The whole assignment (systematic resampling builds it anyway).
    Assigned(Assignment),
}

fn log_sum_exp(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let max = values.clone().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + values.map(|v| (v - max).exp()).sum::<f64>().ln()
}

/// (decided-present, undecided) masks of `assignment` over `near` (bit i = `near[i]`; at most
/// 64 entries).
fn near_masks(assignment: &Assignment, near: &[LandmarkIndex]) -> (u64, u64) {
    let (mut present, mut undecided) = (0u64, 0u64);
    for (i, &l) in near.iter().enumerate() {
        match assignment.get(l) {
            Some(true) => present |= 1 << i,
            Some(false) => {}
            None => undecided |= 1 << i,
        }
    }
    (present, undecided)
}

/// Bit j of `bits` moved to the position of the j-th set bit of `mask` (a software `pdep`):
/// a child's extension bits over its parent's undecided near members, as a near mask.
fn deposit(bits: u64, mask: u64) -> u64 {
    let (mut out, mut rest, mut j) = (0u64, mask, 0);
    while rest != 0 {
        let low = rest & rest.wrapping_neg();
        if bits >> j & 1 == 1 {
            out |= low;
        }
        rest &= rest - 1;
        j += 1;
    }
    out
}

/// Whether near member `near[i]` is present in `child` of parent `p` (the slow path of
/// [`MixtureBelief::child_covariances`], for edges with more than 64 near members).
fn child_has_present(
    child: &Child,
    p: &Component,
    undecided_buf: &[LandmarkIndex],
    near: &[LandmarkIndex],
    i: usize,
) -> bool {
    let Some(&l) = near.get(i) else { return false };
    match &child.extension {
        Extension::Assigned(a) => a.get(l) == Some(true),
        Extension::Bits { bits, span: (s, u) } => match p.assignment.get(l) {
            Some(v) => v,
            None => undecided_buf
                .get(*s..*s + *u)
                .unwrap_or(&[])
                .iter()
                .position(|&x| x == l)
                .is_some_and(|j| bits >> j & 1 == 1),
        },
    }
}

impl MixtureBelief {
    /// The start belief: one component (nothing decided, probability 1).
    pub fn new(world_from_robot: Pose2, cov_in_robot: Matrix3<f64>) -> Self {
        Self {
            world_from_robot,
            components: vec![Component {
                assignment: Assignment::new(),
                log_prob: 0.0,
                cov_in_robot,
            }],
            log_mass_tracked: 0.0,
        }
    }

    /// The shared mean pose (world frame).
    pub fn world_from_robot(&self) -> &Pose2 {
        &self.world_from_robot
    }

    /// The components (never empty).
    pub fn components(&self) -> &[Component] {
        &self.components
    }

    /// Natural log of the prior probability mass of the tracked configurations (0 for an
    /// exact mixture, up to dropped zero-probability children).
    pub fn log_mass_tracked(&self) -> f64 {
        self.log_mass_tracked
    }

    /// Normalised component weights (sum to 1), in component order.
    pub fn weights(&self) -> impl Iterator<Item = f64> + '_ {
        self.components
            .iter()
            .map(|c| (c.log_prob - self.log_mass_tracked).exp())
    }

    /// The metric of the mixture (weighted over the normalised components).
    pub fn size(&self, metric: &UncertaintyMetric) -> f64 {
        metric.mixture_size(
            self.weights()
                .zip(self.components.iter().map(|c| &c.cov_in_robot)),
        )
    }

    /// The size if strictly below `bound` (see [`UncertaintyMetric::mixture_size_below`]).
    pub fn size_below(&self, metric: &UncertaintyMetric, bound: f64) -> Option<f64> {
        let comps: Vec<(f64, &Matrix3<f64>)> = self
            .weights()
            .zip(self.components.iter().map(|c| &c.cov_in_robot))
            .collect();
        metric.mixture_size_below(&comps, bound)
    }

    /// The belief after an edge. `transform(present_near)` must return the edge simulated
    /// from this belief's mean with exactly `present_near` present (only landmarks near the
    /// edge). `max_components = None` keeps the exact mixture.
    pub fn propagate(
        &self,
        lepd: &dyn Lepd,
        edge: EdgeLandmarks<'_>,
        max_components: Option<usize>,
        rng: &mut dyn rand::Rng,
        transform: &mut dyn FnMut(&LandmarkSet) -> EdgeSimulation,
    ) -> Result<Self, MixtureError> {
        let (children, undecided) = self.select_children(lepd, edge, max_components, rng)?;
        let (mean, covs) = self
            .child_covariances(edge, &children, &undecided, transform, &mut |_, _| false)
            .unwrap_or((self.world_from_robot, Vec::new())); // never: `stop` never stops
        let log_mass_tracked = log_sum_exp(children.iter().map(|c| c.log_prob));
        Ok(self.assemble(children, &undecided, mean, covs, log_mass_tracked))
    }

    /// [`propagate`](Self::propagate) followed by [`size_below`](Self::size_below), without
    /// building the children's assignments when the size is not below `bound` (the common
    /// case in the search, where most successors are dominated). Same random draws, same
    /// components in the same order, bit for bit the same size as the two calls.
    pub fn propagate_below(
        &self,
        lepd: &dyn Lepd,
        edge: EdgeLandmarks<'_>,
        max_components: Option<usize>,
        rng: &mut dyn rand::Rng,
        below: SizeBelow<'_>,
        transform: &mut dyn FnMut(&LandmarkSet) -> EdgeSimulation,
    ) -> Result<Option<(Self, f64)>, MixtureError> {
        let SizeBelow { metric, bound } = below;
        let (children, undecided) = self.select_children(lepd, edge, max_components, rng)?;
        let log_mass_tracked = log_sum_exp(children.iter().map(|c| c.log_prob));
        let weights: Vec<f64> = children
            .iter()
            .map(|c| (c.log_prob - log_mass_tracked).exp())
            .collect();
        // The size's lower bound accumulates as the covariances are computed, so a dominated
        // successor (most of them) stops before the rest of its children are transformed.
        let mut lower = metric.lower_bound(bound, children.len());
        let Some((mean, covs)) =
            self.child_covariances(edge, &children, &undecided, transform, &mut |i, cov| {
                lower.add(weights.get(i).copied().unwrap_or(0.0), cov)
            })
        else {
            return Ok(None);
        };
        let comps: Vec<(f64, &Matrix3<f64>)> = weights.iter().copied().zip(covs.iter()).collect();
        let Some(size) = metric.finish_size_below(&comps, bound, lower) else {
            return Ok(None);
        };
        drop(comps);
        Ok(Some((
            self.assemble(children, &undecided, mean, covs, log_mass_tracked),
            size,
        )))
    }

    /// The kept children (before any transform): parent, how the assignment extends the
    /// parent's, exact log-probability; never empty. Also the buffer of the parents'
    /// undecided near members that the children's spans index.
    fn select_children(
        &self,
        lepd: &dyn Lepd,
        edge: EdgeLandmarks<'_>,
        max_components: Option<usize>,
        rng: &mut dyn rand::Rng,
    ) -> Result<(Vec<Child>, Vec<LandmarkIndex>), MixtureError> {
        if max_components == Some(0) {
            return Err(MixtureError::ZeroBound);
        }
        // Count the children first (2^u per parent).
        let mut undecided_buf: Vec<LandmarkIndex> = Vec::new();
        let mut spans = Vec::with_capacity(self.components.len());
        let mut total: usize = 0;
        for c in &self.components {
            let start = undecided_buf.len();
            undecided_buf.extend(
                edge.near_members
                    .iter()
                    .copied()
                    .filter(|&l| c.assignment.get(l).is_none()),
            );
            let u = undecided_buf.len() - start;
            spans.push((start, u));
            total = total.saturating_add(if u >= 63 { usize::MAX } else { 1usize << u });
        }
        let chosen: Vec<Child> = match max_components {
            None if total > MAX_EXACT_COMPONENTS => {
                return Err(MixtureError::TooManyComponents { needed: total });
            }
            Some(k) if total > MAX_ENUMERATED_CANDIDATES => self
                .systematic_children(lepd, &undecided_buf, &spans, k, rng)?
                .into_iter()
                .map(|(parent, a, log_prob)| Child {
                    parent,
                    log_prob,
                    extension: Extension::Assigned(a),
                })
                .collect(),
            _ => {
                let cands = self.enumerate(lepd, &undecided_buf, &spans, total);
                let picked: Vec<usize> = match max_components {
                    Some(k) if cands.len() > k => {
                        let lw: Vec<f64> = cands.iter().map(|c| c.log_prob).collect();
                        sample_without_replacement(&lw, k, rng)
                    }
                    _ => (0..cands.len()).collect(),
                };
                picked
                    .into_iter()
                    .filter_map(|i| cands.get(i))
                    .filter_map(|cand| {
                        self.components.get(cand.parent)?;
                        let (s, u) = cand.undecided;
                        undecided_buf.get(s..s + u)?;
                        Some(Child {
                            parent: cand.parent,
                            log_prob: cand.log_prob,
                            extension: Extension::Bits {
                                bits: cand.bits,
                                span: cand.undecided,
                            },
                        })
                    })
                    .collect()
            }
        };
        if chosen.is_empty() {
            return Err(MixtureError::ZeroProbability);
        }
        Ok((chosen, undecided_buf))
    }

    /// The end mean and each child's covariance (children order).
    ///
    /// Siblings share few distinct present sets, so the transforms are memoised here by a
    /// bitmask over `edge.near_members` (bit i = `near_members[i]` present) before the
    /// (hashing) provider is asked; the present set itself is only built on a miss. Equal
    /// masks are equal sets, so every child gets the transform the provider gives its set.
    ///
    /// `stop(i, cov)` sees each child's covariance as soon as it is computed; when it returns
    /// true the remaining children are skipped and the answer is `None` (the caller has
    /// proved the child belief useless; nothing else depends on the skipped work, since the
    /// provider's transforms are a function of their key).
    fn child_covariances(
        &self,
        edge: EdgeLandmarks<'_>,
        children: &[Child],
        undecided_buf: &[LandmarkIndex],
        transform: &mut dyn FnMut(&LandmarkSet) -> EdgeSimulation,
        stop: &mut dyn FnMut(usize, &Matrix3<f64>) -> bool,
    ) -> Option<(Pose2, Vec<Matrix3<f64>>)> {
        let near = edge.near_members;
        let mut mean = self.world_from_robot;
        let mut covs = Vec::with_capacity(children.len());
        let mut present = LandmarkSet::new();
        if near.len() > 64 {
            // More near members than mask bits (never on the paper's maps): no local memo.
            for child in children {
                let Some(p) = self.components.get(child.parent) else {
                    let cov = Matrix3::from_element(f64::NAN);
                    if stop(covs.len(), &cov) {
                        return None;
                    }
                    covs.push(cov);
                    continue;
                };
                present.clone_from(edge.near_always_present);
                for (i, &l) in near.iter().enumerate() {
                    if child_has_present(child, p, undecided_buf, near, i) {
                        present.insert(l);
                    }
                }
                let sim = transform(&present);
                mean = sim.end_world_from_robot;
                let cov = sim.transform.apply(&p.cov_in_robot);
                if stop(covs.len(), &cov) {
                    return None;
                }
                covs.push(cov);
            }
            return Some((mean, covs));
        }
        // Per parent (computed on first use): the mask of its decided-present near members
        // and the mask of its undecided ones (where a child's extension bits go, in order).
        let mut parent_masks: Vec<Option<(u64, u64)>> = vec![None; self.components.len()];
        let mut local: Vec<(u64, EdgeSimulation)> = Vec::new();
        for child in children {
            let Some(p) = self.components.get(child.parent) else {
                // never: children only name existing parents (keeps covs aligned)
                let cov = Matrix3::from_element(f64::NAN);
                if stop(covs.len(), &cov) {
                    return None;
                }
                covs.push(cov);
                continue;
            };
            let mask = match &child.extension {
                Extension::Assigned(a) => near
                    .iter()
                    .enumerate()
                    .filter(|&(_, &l)| a.get(l) == Some(true))
                    .fold(0u64, |m, (i, _)| m | 1 << i),
                Extension::Bits { bits, .. } => {
                    let slot = parent_masks.get_mut(child.parent);
                    let (present_mask, undecided_mask) = match slot {
                        Some(Some(m)) => *m,
                        Some(slot) => {
                            let m = near_masks(&p.assignment, near);
                            *slot = Some(m);
                            m
                        }
                        None => near_masks(&p.assignment, near),
                    };
                    present_mask | deposit(*bits, undecided_mask)
                }
            };
            let mut fresh = None;
            let at = match local.iter().position(|(m, _)| *m == mask) {
                Some(at) => Some(at),
                None => {
                    present.clone_from(edge.near_always_present);
                    for (i, &l) in near.iter().enumerate() {
                        if mask >> i & 1 == 1 {
                            present.insert(l);
                        }
                    }
                    let sim = transform(&present);
                    if local.len() < LOCAL_MEMO {
                        local.push((mask, sim));
                        Some(local.len() - 1)
                    } else {
                        fresh = Some(sim);
                        None
                    }
                }
            };
            let Some(sim) = at
                .and_then(|i| local.get(i).map(|(_, s)| s))
                .or(fresh.as_ref())
            else {
                // never: one of the two is set
                let cov = Matrix3::from_element(f64::NAN);
                if stop(covs.len(), &cov) {
                    return None;
                }
                covs.push(cov);
                continue;
            };
            mean = sim.end_world_from_robot;
            let cov = sim.transform.apply(&p.cov_in_robot);
            if stop(covs.len(), &cov) {
                return None;
            }
            covs.push(cov);
        }
        Some((mean, covs))
    }

    /// The child belief from the selected children, their covariances (same order) and the
    /// log-sum-exp of their log-probabilities.
    fn assemble(
        &self,
        children: Vec<Child>,
        undecided_buf: &[LandmarkIndex],
        mean: Pose2,
        covs: Vec<Matrix3<f64>>,
        log_mass_tracked: f64,
    ) -> Self {
        let mut components = Vec::with_capacity(children.len());
        for (c, cov_in_robot) in children.into_iter().zip(covs) {
            let Some(parent) = self.components.get(c.parent) else {
                continue;
            };
            let assignment = match c.extension {
                Extension::Assigned(a) => a,
                Extension::Bits { bits, span: (s, u) } => {
                    let mut a = parent.assignment.clone();
                    for (j, &l) in undecided_buf
                        .get(s..s + u)
                        .unwrap_or(&[])
                        .iter()
                        .enumerate()
                    {
                        a.set(l, bits >> j & 1 == 1);
                    }
                    a
                }
            };
            components.push(Component {
                assignment,
                log_prob: c.log_prob,
                cov_in_robot,
            });
        }
        Self {
            world_from_robot: mean,
            components,
            log_mass_tracked,
        }
    }

    /// Every child with a positive probability, parent by parent; `total` (the number of
    /// children before dropping zeros, already bounded by the caller) sizes the buffer.
    fn enumerate(
        &self,
        lepd: &dyn Lepd,
        undecided_buf: &[LandmarkIndex],
        spans: &[(usize, usize)],
        total: usize,
    ) -> Vec<Candidate> {
        let mut out = Vec::with_capacity(total);
        let mut scratch = Assignment::new();
        for (pi, (c, &(s, u))) in self.components.iter().zip(spans).enumerate() {
            if u == 0 {
                out.push(Candidate {
                    parent: pi,
                    bits: 0,
                    undecided: (s, 0),
                    log_prob: c.log_prob,
                });
                continue;
            }
            let und = undecided_buf.get(s..s + u).unwrap_or(&[]);
            scratch.clone_from(&c.assignment);
            for bits in 0..(1u64 << u) {
                for (j, &l) in und.iter().enumerate() {
                    scratch.set(l, bits >> j & 1 == 1);
                }
                let lp = lepd.log_prob(&scratch);
                if lp > f64::NEG_INFINITY {
                    out.push(Candidate {
                        parent: pi,
                        bits,
                        undecided: (s, u),
                        log_prob: lp,
                    });
                }
            }
        }
        out
    }

    /// The reference's low-dispersion path for huge splits: K evenly spaced ticks over the
    /// parents' normalised weights, one sample of the undecided near members from the LEPD
    /// conditioned on the parent's assignment per tick; duplicates merge.
    fn systematic_children(
        &self,
        lepd: &dyn Lepd,
        undecided_buf: &[LandmarkIndex],
        spans: &[(usize, usize)],
        k: usize,
        rng: &mut dyn rand::Rng,
    ) -> Result<Vec<(usize, Assignment, f64)>, MixtureError> {
        let step = 1.0 / k as f64;
        let mut tick = rng.random::<f64>() * step;
        let mut cum = 0.0;
        let mut seen: HashMap<Assignment, usize> = HashMap::new();
        let mut out: Vec<(usize, Assignment, f64)> = Vec::new();
        let mut ticks = 0;
        let n = self.components.len();
        for (pi, (w, c)) in self.weights().zip(&self.components).enumerate() {
            cum += w;
            let last = pi + 1 == n;
            let mut conditioned: Option<Arc<dyn Lepd>> = None;
            while ticks < k && (tick < cum || last) {
                ticks += 1;
                tick += step;
                let cond = match &conditioned {
                    Some(l) => l.clone(),
                    None => {
                        let l = lepd.conditioned(&c.assignment)?;
                        conditioned = Some(l.clone());
                        l
                    }
                };
                let sample = cond.sample(rng);
                let (s, u) = spans.get(pi).copied().unwrap_or((0, 0));
                let mut a = c.assignment.clone();
                for &l in undecided_buf.get(s..s + u).unwrap_or(&[]) {
                    a.set(l, sample.contains(l));
                }
                if seen.contains_key(&a) {
                    continue;
                }
                let lp = lepd.log_prob(&a);
                if lp > f64::NEG_INFINITY {
                    seen.insert(a.clone(), out.len());
                    out.push((pi, a, lp));
                }
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn deposit_moves_the_jth_bit_to_the_jth_set_position_of_the_mask() {
        assert_eq!(deposit(0b101, 0b1011_0000), 0b1001_0000);
        assert_eq!(deposit(0, u64::MAX), 0);
        assert_eq!(deposit(u64::MAX, 0b1010), 0b1010);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..1000 {
            let (bits, mask) = (rng.random::<u64>(), rng.random::<u64>());
            let positions: Vec<u32> = (0..64).filter(|&p| mask >> p & 1 == 1).collect();
            let naive = positions
                .iter()
                .enumerate()
                .filter(|&(j, _)| bits >> j & 1 == 1)
                .fold(0u64, |m, (_, &p)| m | 1 << p);
            assert_eq!(deposit(bits, mask), naive);
        }
    }

    #[test]
    fn near_masks_split_decided_present_and_undecided() {
        let mut a = Assignment::new();
        a.set(4, true);
        a.set(9, false);
        a.set(100, true); // not near
        assert_eq!(near_masks(&a, &[2, 4, 9, 11]), (0b0010, 0b1001));
    }
}
