//! Uncertainty metrics: the "size" of a belief that the search minimises (lower is better for
//! every metric; docs/REFERENCE.md, Metric).
//!
//! In: a covariance (robot body frame, (x_m, y_m, theta_rad)) or a mixture of weighted
//! covariances. Out: one number.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::stats::box_outside_probability;

/// Which size the planner minimises.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum UncertaintyMetric {
    /// `1 - P(|dx| < hx, |dy| < hy, |dtheta| < hth)` for each component (the probability
    /// outside the box, computed directly so that it keeps its relative precision when the
    /// mass is near 1: never negative, meaningful down to 1e-300), weighted sum over a
    /// mixture. The box is axis-aligned in the robot body frame at the final pose
    /// (along-track, cross-track, heading), not in world x/y. The paper's metric, with
    /// half-widths 0.5 m, 0.5 m, 6 rad (6 rad effectively marginalises heading).
    ProbMassInBox {
        /// Half-width along the body x axis, m.
        along_track_half_width_m: f64,
        /// Half-width along the body y axis, m.
        cross_track_half_width_m: f64,
        /// Half-width of the heading interval, rad (not wrapped).
        heading_half_width_rad: f64,
    },
    /// Weighted sum of the covariance traces (of the 2x2 position block if `position_only`).
    ExpectedTrace {
        /// Use only the position block (m^2) instead of the whole 3x3 (mixed units).
        position_only: bool,
    },
    /// Weighted sum of the covariance determinants (of the 2x2 position block if
    /// `position_only`).
    ExpectedDeterminant {
        /// Use only the position block.
        position_only: bool,
    },
    /// The determinant of the component at which the cumulative weight, components sorted by
    /// ascending determinant, first exceeds `percentile` (the Spot runs used 0.95).
    ValueAtRiskDeterminant {
        /// In (0, 1).
        percentile: f64,
    },
}

impl Default for UncertaintyMetric {
    fn default() -> Self {
        Self::ProbMassInBox {
            along_track_half_width_m: 0.5,
            cross_track_half_width_m: 0.5,
            heading_half_width_rad: 6.0,
        }
    }
}

/// A metric parameter out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("uncertainty metric field `{field}`: {message}")]
pub struct MetricError {
    /// The offending field.
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

/// Relative margin of [`UncertaintyMetric::mixture_size_below`]'s pruning.
const PRUNE_MARGIN: f64 = 1e-9;

/// The running lower bound of a mixture's size under the box metric (see
/// [`UncertaintyMetric::lower_bound`]); inactive (never prunes) for other metrics and an
/// infinite bound.
#[derive(Clone, Debug)]
pub struct SizeLowerBound {
    /// The box half-widths when active.
    half_widths: Option<[f64; 3]>,
    /// Sizes above this are certainly not below the bound.
    prune_at: f64,
    /// Sum of weight x lower bound over the components added so far, in order.
    sum: f64,
    /// Each added component's lower bound.
    lbs: Vec<f64>,
}

impl SizeLowerBound {
    /// Adds the next component (weight `w`, covariance `c`); true when the size is already
    /// certainly not below the bound. The partial sums only grow, so stopping at the first
    /// true decides exactly as summing every component first would.
    pub fn add(&mut self, w: f64, c: &Matrix3<f64>) -> bool {
        let Some(h) = self.half_widths else {
            return false;
        };
        // max over the axes of erfc(h / sqrt(2 v)) = erfc of the smallest argument (erfc is
        // decreasing): one erfc per component instead of three.
        let arg = (0..3)
            .map(|i| {
                let v = c[(i, i)];
                if v > 0.0 {
                    h[i] / (2.0 * v).sqrt()
                } else {
                    f64::INFINITY
                }
            })
            .fold(f64::INFINITY, f64::min);
        let lb = if arg < f64::INFINITY {
            libm::erfc(arg).min(1.0)
        } else {
            0.0
        };
        self.sum += w * lb;
        self.lbs.push(lb);
        self.sum > self.prune_at
    }
}

fn det2(c: &Matrix3<f64>) -> f64 {
    c[(0, 0)] * c[(1, 1)] - c[(0, 1)] * c[(1, 0)]
}

impl UncertaintyMetric {
    /// Checks the parameters (half-widths positive and finite, percentile in (0, 1)).
    pub fn validate(&self) -> Result<(), MetricError> {
        let pos = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(MetricError {
                    field,
                    message: format!("must be a positive finite number, got {v}"),
                })
            }
        };
        match self {
            Self::ProbMassInBox {
                along_track_half_width_m,
                cross_track_half_width_m,
                heading_half_width_rad,
            } => {
                pos("along_track_half_width_m", *along_track_half_width_m)?;
                pos("cross_track_half_width_m", *cross_track_half_width_m)?;
                pos("heading_half_width_rad", *heading_half_width_rad)
            }
            Self::ValueAtRiskDeterminant { percentile } => {
                if *percentile > 0.0 && *percentile < 1.0 {
                    Ok(())
                } else {
                    Err(MetricError {
                        field: "percentile",
                        message: format!("must be in (0, 1), got {percentile}"),
                    })
                }
            }
            _ => Ok(()),
        }
    }

    /// The size of one Gaussian with covariance `cov`.
    pub fn gaussian_size(&self, cov: &Matrix3<f64>) -> f64 {
        match self {
            Self::ProbMassInBox {
                along_track_half_width_m,
                cross_track_half_width_m,
                heading_half_width_rad,
            } => {
                let h = Vector3::new(
                    *along_track_half_width_m,
                    *cross_track_half_width_m,
                    *heading_half_width_rad,
                );
                box_outside_probability(cov, &h)
            }
            Self::ExpectedTrace { position_only } => {
                if *position_only {
                    cov[(0, 0)] + cov[(1, 1)]
                } else {
                    cov.trace()
                }
            }
            Self::ExpectedDeterminant {
                position_only: true,
            } => det2(cov),
            Self::ExpectedDeterminant {
                position_only: false,
            }
            | Self::ValueAtRiskDeterminant { .. } => cov.determinant(),
        }
    }

    /// The mixture size if it is strictly below `bound`, else `None`, computed lazily: for
    /// the box metric each component's outside probability is first bounded below by its
    /// largest 1-D marginal tail (`erfc`, cheap), which bounds the size below; exact sizes
    /// are then computed heaviest component first, stopping as soon as the size provably
    /// reaches `bound`. The search discards such successors anyway, so results are unchanged
    /// (a relative margin of 1e-9, far above the sizes' rounding and quadrature error, keeps
    /// near-ties exact). Other metrics are computed in full.
    pub fn mixture_size_below(
        &self,
        components: &[(f64, &Matrix3<f64>)],
        bound: f64,
    ) -> Option<f64> {
        let mut lower = self.lower_bound(bound, components.len());
        for &(w, c) in components {
            if lower.add(w, c) {
                return None;
            }
        }
        self.finish_size_below(components, bound, lower)
    }

    /// The running lower bound of [`mixture_size_below`](Self::mixture_size_below), for
    /// callers that produce the components one at a time and can stop as soon as
    /// [`SizeLowerBound::add`] says the size is not below `bound` (BRULE then skips the
    /// remaining children's covariances). Add every component in order, then call
    /// [`finish_size_below`](Self::finish_size_below): the same answer, bit for bit.
    pub fn lower_bound(&self, bound: f64, capacity: usize) -> SizeLowerBound {
        let half_widths = match self {
            Self::ProbMassInBox {
                along_track_half_width_m,
                cross_track_half_width_m,
                heading_half_width_rad,
            } if bound.is_finite() => Some([
                *along_track_half_width_m,
                *cross_track_half_width_m,
                *heading_half_width_rad,
            ]),
            _ => None,
        };
        SizeLowerBound {
            half_widths,
            prune_at: bound + bound.abs() * PRUNE_MARGIN,
            sum: 0.0,
            lbs: Vec::with_capacity(if half_widths.is_some() { capacity } else { 0 }),
        }
    }

    /// The exact phase of [`mixture_size_below`](Self::mixture_size_below) after every
    /// component went through `lower` (none of them made it prune).
    pub fn finish_size_below(
        &self,
        components: &[(f64, &Matrix3<f64>)],
        bound: f64,
        lower: SizeLowerBound,
    ) -> Option<f64> {
        let SizeLowerBound {
            half_widths: Some(_),
            prune_at,
            sum: lb_sum,
            lbs,
        } = lower
        else {
            let s = self.mixture_size(components.iter().copied());
            return (s < bound).then_some(s);
        };
        if lb_sum > prune_at || lbs.len() != components.len() {
            return None;
        }
        // Heaviest first (ties by index: the order only decides how soon a pruned mixture
        // stops, never the size, which is summed in component order below).
        let mut order: Vec<usize> = (0..components.len()).collect();
        order
            .sort_unstable_by(|&a, &b| components[b].0.total_cmp(&components[a].0).then(a.cmp(&b)));
        let mut sizes = vec![0.0; components.len()];
        let mut exact = 0.0;
        let mut rest = lb_sum;
        for i in order {
            let (w, c) = components[i];
            let s = self.gaussian_size(c);
            sizes[i] = s;
            exact += w * s;
            rest -= w * lbs[i];
            if exact + rest.max(0.0) > prune_at {
                return None;
            }
        }
        // Summed again in the components' order: bit for bit what `mixture_size` gives.
        let s: f64 = components
            .iter()
            .zip(&sizes)
            .map(|(&(w, _), s)| w * s)
            .sum();
        (s < bound).then_some(s)
    }

    /// The size of a mixture (shared mean) with normalised `weights` (summing to 1) and
    /// per-component covariances: the weighted sum of [`gaussian_size`](Self::gaussian_size)
    /// for the expectation metrics, the determinant at the percentile for value at risk.
    pub fn mixture_size<'a>(
        &self,
        components: impl Iterator<Item = (f64, &'a Matrix3<f64>)>,
    ) -> f64 {
        match self {
            Self::ValueAtRiskDeterminant { percentile } => {
                let mut dets: Vec<(f64, f64)> =
                    components.map(|(w, c)| (c.determinant(), w)).collect();
                dets.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mut cum = 0.0;
                for &(d, w) in &dets {
                    cum += w;
                    if cum > *percentile {
                        return d;
                    }
                }
                dets.last().map_or(f64::NAN, |x| x.0)
            }
            _ => components.map(|(w, c)| w * self.gaussian_size(c)).sum(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prob_mass_of_a_diagonal_gaussian_is_a_product_of_1d_masses() {
        let m = UncertaintyMetric::default();
        let cov = Matrix3::from_diagonal(&Vector3::new(0.04, 0.25, 0.01));
        let phi = |x: f64| 0.5 * statrs::function::erf::erfc(-x / std::f64::consts::SQRT_2);
        let p1 = |h: f64, s: f64| phi(h / s) - phi(-h / s);
        let expect = 1.0 - p1(0.5, 0.2) * p1(0.5, 0.5) * p1(6.0, 0.1);
        assert!((m.gaussian_size(&cov) - expect).abs() < 1e-9);
    }

    #[test]
    fn determinant_trace_and_value_at_risk() {
        let a = Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0));
        let b = Matrix3::from_diagonal(&Vector3::new(2.0, 2.0, 2.0));
        let comps = [(0.3, &a), (0.7, &b)];
        let t = UncertaintyMetric::ExpectedTrace {
            position_only: false,
        };
        assert!((t.mixture_size(comps.iter().copied()) - (0.3 * 6.0 + 0.7 * 6.0)).abs() < 1e-12);
        let d = UncertaintyMetric::ExpectedDeterminant {
            position_only: true,
        };
        assert!((d.mixture_size(comps.iter().copied()) - (0.3 * 2.0 + 0.7 * 4.0)).abs() < 1e-12);
        let v = UncertaintyMetric::ValueAtRiskDeterminant { percentile: 0.2 };
        assert_eq!(v.mixture_size(comps.iter().copied()), 6.0);
        let v = UncertaintyMetric::ValueAtRiskDeterminant { percentile: 0.5 };
        assert_eq!(v.mixture_size(comps.iter().copied()), 8.0);
        assert!(
            UncertaintyMetric::ValueAtRiskDeterminant { percentile: 1.0 }
                .validate()
                .is_err()
        );
    }

    #[test]
    fn bounded_mixture_size_prunes_exactly_when_the_size_reaches_the_bound() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let m = UncertaintyMetric::default();
        for _ in 0..200 {
            let n = rng.random_range(1..6);
            let covs: Vec<Matrix3<f64>> = (0..n)
                .map(|_| {
                    let l = Matrix3::from_fn(|i, j| {
                        if j <= i {
                            rng.random_range(-0.6..0.6)
                        } else {
                            0.0
                        }
                    });
                    l * l.transpose() + Matrix3::identity() * 1e-3
                })
                .collect();
            let w: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
            let z: f64 = w.iter().sum();
            let comps: Vec<(f64, &Matrix3<f64>)> =
                w.iter().map(|x| x / z).zip(covs.iter()).collect();
            let exact = m.mixture_size(comps.iter().copied());
            for bound in [
                exact - 0.1,
                exact - 1e-6,
                exact + 1e-6,
                exact + 0.1,
                f64::INFINITY,
            ] {
                match m.mixture_size_below(&comps, bound) {
                    Some(s) => {
                        assert_eq!(s, exact);
                        assert!(exact < bound);
                    }
                    None => assert!(exact >= bound * (1.0 - 1e-9), "{exact} {bound}"),
                }
                if exact < bound - 1e-9 {
                    assert!(m.mixture_size_below(&comps, bound).is_some());
                }
            }
        }
    }

    #[test]
    fn metric_yaml_round_trip() {
        let m: UncertaintyMetric = crate::config::parse_yaml(
            "kind: expected_trace\nposition_only: true\n",
            std::path::Path::new("m.yaml"),
        )
        .unwrap();
        assert_eq!(
            m,
            UncertaintyMetric::ExpectedTrace {
                position_only: true
            }
        );
    }
}
