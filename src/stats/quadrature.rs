//! Gauss-Legendre quadrature: node tables computed once at first use (Newton iteration on the
//! Legendre recurrence, accurate to a few ulps) and an adaptive 10/20-point integrator used by
//! the trivariate normal routines.

use std::sync::OnceLock;

/// Nodes and weights of an n-point Gauss-Legendre rule on [-1, 1].
#[derive(Debug, Clone)]
pub(crate) struct GaussLegendre {
    pub nodes: Vec<f64>,
    pub weights: Vec<f64>,
}

impl GaussLegendre {
    /// Computes the n-point rule by Newton's method on P_n (n >= 1).
    fn compute(n: usize) -> Self {
        let mut nodes = Vec::with_capacity(n);
        let mut weights = Vec::with_capacity(n);
        let nf = n as f64;
        for i in 0..n {
            // Chebyshev-like initial guess for the i-th root, from the right end.
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre_and_derivative(n, x);
                dp = d;
                let dx = p / d;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            let (_, d) = legendre_and_derivative(n, x);
            if d.is_finite() {
                dp = d;
            }
            nodes.push(x);
            weights.push(2.0 / ((1.0 - x * x) * dp * dp));
        }
        Self { nodes, weights }
    }

    /// Integral of `f` over [a, b] with this rule.
    pub fn integrate(&self, a: f64, b: f64, f: &mut impl FnMut(f64) -> f64) -> f64 {
        let half = 0.5 * (b - a);
        let mid = 0.5 * (a + b);
        self.nodes
            .iter()
            .zip(&self.weights)
            .map(|(x, w)| w * f(mid + half * x))
            .sum::<f64>()
            * half
    }
}

/// P_n(x) and P_n'(x) by the three-term recurrence.
fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    if n == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    let nf = n as f64;
    (p1, nf * (x * p1 - p0) / (x * x - 1.0))
}

/// The n-point rule for the few sizes this crate uses (6, 10, 12, 20, 40; any other n gets
/// the 20-point rule), computed once.
pub(crate) fn gauss_legendre(n: usize) -> &'static GaussLegendre {
    static G6: OnceLock<GaussLegendre> = OnceLock::new();
    static G10: OnceLock<GaussLegendre> = OnceLock::new();
    static G12: OnceLock<GaussLegendre> = OnceLock::new();
    static G20: OnceLock<GaussLegendre> = OnceLock::new();
    static G40: OnceLock<GaussLegendre> = OnceLock::new();
    let (cell, size) = match n {
        6 => (&G6, 6),
        10 => (&G10, 10),
        12 => (&G12, 12),
        40 => (&G40, 40),
        _ => (&G20, 20),
    };
    cell.get_or_init(|| GaussLegendre::compute(size))
}

/// Adaptive integral of a smooth `f` over [a, b] to absolute tolerance `tol` (globally
/// adaptive, as in QUADPACK and Genz's ADONET): each interval carries a 20-point
/// Gauss-Legendre estimate and the error estimate |G20 - G10|; the interval with the largest
/// error is bisected until the summed error is below `tol` or `max_intervals` intervals exist.
/// The interval cap bounds the cost even when rounding keeps the error above `tol`.
pub(crate) fn adaptive(
    f: &mut impl FnMut(f64) -> f64,
    a: f64,
    b: f64,
    tol: f64,
    max_intervals: usize,
) -> f64 {
    let g10 = gauss_legendre(10);
    let g20 = gauss_legendre(20);
    let estimate = |lo: f64, hi: f64, f: &mut dyn FnMut(f64) -> f64| {
        let mut f = f;
        let coarse = g10.integrate(lo, hi, &mut f);
        let fine = g20.integrate(lo, hi, &mut f);
        (lo, hi, fine, (fine - coarse).abs())
    };
    let mut intervals = Vec::with_capacity(8);
    intervals.push(estimate(a, b, f));
    loop {
        let total_err: f64 = intervals.iter().map(|iv| iv.3).sum();
        let total: f64 = intervals.iter().map(|iv| iv.2).sum();
        if total_err <= tol || intervals.len() >= max_intervals.max(1) || !total.is_finite() {
            return total;
        }
        let worst = intervals
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.3.total_cmp(&y.1.3))
            .map(|(i, _)| i)
            .unwrap_or(0);
        let (lo, hi, _, _) = intervals.swap_remove(worst);
        let mid = 0.5 * (lo + hi);
        intervals.push(estimate(lo, mid, f));
        intervals.push(estimate(mid, hi, f));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_integrate_polynomials_exactly() {
        for n in [6, 10, 12, 20, 40] {
            let g = gauss_legendre(n);
            assert_eq!(g.nodes.len(), n);
            let wsum: f64 = g.weights.iter().sum();
            assert!((wsum - 2.0).abs() < 1e-14, "n={n} weight sum {wsum}");
            // x^(2n-2) integrates to 2/(2n-1) on [-1,1]: exact for an n-point rule.
            let deg = 2 * n as i32 - 2;
            let got = g.integrate(-1.0, 1.0, &mut |x: f64| x.powi(deg));
            let want = 2.0 / (deg as f64 + 1.0);
            assert!((got - want).abs() < 1e-13, "n={n}: {got} vs {want}");
        }
    }

    #[test]
    fn adaptive_handles_a_near_singular_endpoint() {
        // 1/sqrt(1 - x + d) on [0, 1]: integral 2 (sqrt(1 + d) - sqrt(d)), sharp near x = 1,
        // like the Plackett integrands of near-singular covariances.
        let d: f64 = 1e-6;
        let mut f = |x: f64| 1.0 / (1.0 - x + d).sqrt();
        let got = adaptive(&mut f, 0.0, 1.0, 1e-13, 200);
        let want = 2.0 * ((1.0 + d).sqrt() - d.sqrt());
        assert!((got - want).abs() < 1e-11, "{got} vs {want}");
    }
}
