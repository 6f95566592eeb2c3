//! Rauch-Tung-Striebel smoothing over the steps an [`Estimator`](super::Estimator) recorded
//! (`record_steps: true`): in, the per-step prior, posterior and prediction Jacobian; out, the
//! smoothed mean and covariance at every step, for offline analysis.
//!
//! The robot part lives on SE(2): differences are `log(a^-1 b)` in the body frame and
//! corrections are applied as `a * exp(d)`, the same right perturbation the filter uses.
//! For a step `k -> k+1` with full Jacobian `F = blockdiag(Adj(T^-1), I)`:
//! `C = P_k F^T (P_{k+1}^-)^-1`, `x_k^s = x_k (+) C (x_{k+1}^s (-) x_{k+1}^-)`,
//! `P_k^s = P_k + C (P_{k+1}^s - P_{k+1}^-) C^T`.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::ekf::StateSnapshot;
use crate::geometry::{exp, log};
use crate::types::Stamp;

/// One recorded step: the state just after predicting to `stamp` (`prior`) and after the
/// updates at that time (`posterior`), with the robot Jacobian of that prediction.
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothingNode {
    /// Time of validity.
    pub stamp: Stamp,
    /// `Adj(T^-1)` of the prediction from the previous node (identity for the first).
    pub f_from_previous: Matrix3<f64>,
    /// State after the prediction, before updates.
    pub prior: StateSnapshot,
    /// State after the updates at this stamp.
    pub posterior: StateSnapshot,
}

/// Why smoothing failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SmoothError {
    /// The state size changed between steps (a landmark was added); not supported.
    #[error(
        "state size changes at step {step} ({from} -> {to}): smoothing needs a fixed landmark set"
    )]
    DimensionChanged { step: usize, from: usize, to: usize },
    /// A predicted covariance could not be factored.
    #[error("predicted covariance at step {step} is not positive definite")]
    NotPositiveDefinite { step: usize },
}

/// Smooths recorded steps; returns one smoothed state per node (the last equals its
/// posterior).
pub fn smooth_rts(nodes: &[SmoothingNode]) -> Result<Vec<StateSnapshot>, SmoothError> {
    let Some(last) = nodes.last() else {
        return Ok(Vec::new());
    };
    let dim = last.posterior.covariance.nrows();
    for (step, node) in nodes.iter().enumerate() {
        for c in [&node.prior.covariance, &node.posterior.covariance] {
            if c.nrows() != dim {
                return Err(SmoothError::DimensionChanged {
                    step,
                    from: c.nrows(),
                    to: dim,
                });
            }
        }
    }
    let mut out = vec![last.posterior.clone(); nodes.len()];
    for k in (0..nodes.len().saturating_sub(1)).rev() {
        let (Some(cur), Some(next), Some(next_smoothed)) =
            (nodes.get(k), nodes.get(k + 1), out.get(k + 1).cloned())
        else {
            break;
        };
        let mut f = DMatrix::<f64>::identity(dim, dim);
        f.view_mut((0, 0), (3, 3)).copy_from(&next.f_from_previous);
        let p_f = &cur.posterior.covariance;
        // C^T = (P^-)^-1 F P_f (P^- symmetric).
        let chol = next
            .prior
            .covariance
            .clone()
            .cholesky()
            .ok_or(SmoothError::NotPositiveDefinite { step: k + 1 })?;
        let c = chol.solve(&(&f * p_f)).transpose();
        let diff = difference(&next.prior, &next_smoothed);
        let correction = &c * diff;
        let mut smoothed = cur.posterior.clone();
        smoothed.map_from_robot *= exp(&Vector3::new(correction[0], correction[1], correction[2]));
        for i in 3..dim {
            smoothed.landmarks_m[i - 3] += correction[i];
        }
        let mut p_s =
            p_f + &c * (&next_smoothed.covariance - &next.prior.covariance) * c.transpose();
        p_s = (&p_s + p_s.transpose()) * 0.5;
        smoothed.covariance = p_s;
        if let Some(slot) = out.get_mut(k) {
            *slot = smoothed;
        }
    }
    Ok(out)
}

/// `b (-) a` in the filter's tangent: `(log(a^-1 b), l_b - l_a)`.
fn difference(a: &StateSnapshot, b: &StateSnapshot) -> DVector<f64> {
    let n = a.landmarks_m.len();
    let mut d = DVector::zeros(3 + n);
    let r = log(&(a.map_from_robot.inverse() * b.map_from_robot));
    d.fixed_rows_mut::<3>(0).copy_from(&r);
    for i in 0..n {
        d[3 + i] = b.landmarks_m[i] - a.landmarks_m[i];
    }
    d
}
