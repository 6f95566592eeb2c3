//! Univariate, bivariate and trivariate normal probabilities, and the probability of a box
//! centred on the mean of a trivariate normal (BRULE's uncertainty metric).
//!
//! Methods (implemented from the published mathematics, not from any code):
//! - bivariate: the Drezner-Wesolowsky (1990) integral as refined by Genz (2004): Sheppard's
//!   formula in `asin(r)` for |r| < 0.925, and for |r| >= 0.925 the `sqrt(1 - r^2)`
//!   substitution with the leading Taylor terms integrated in closed form; 6/12/20-point
//!   Gauss-Legendre. Absolute error about 1e-15.
//! - trivariate: Plackett's (1954) reduction as used by Genz (2004): start from the
//!   correlation matrix with two of the three correlations set to zero (a product of a 1-D and
//!   a 2-D probability) and integrate the derivative along the path `r(t) = sin(t asin(r))`,
//!   which is a straight line in the angle space of correlation matrices and therefore stays
//!   positive semi-definite. The 1-D integral is adaptive Gauss-Legendre (10/20 points,
//!   absolute tolerance 1e-14).
//! - box: the same Plackett path applied directly to the box probability (each derivative is a
//!   signed sum over the four corners of a face), which avoids the cancellation of an 8-corner
//!   inclusion-exclusion and needs one 1-D integral instead of eight.

use nalgebra::{Matrix3, Vector3};
use std::f64::consts::{FRAC_1_SQRT_2, PI};

use super::quadrature::{adaptive, gauss_legendre};

/// Errors of the normal-probability routines (invalid inputs).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// An input is NaN or infinite where a finite value is needed.
    #[error("`{name}` is not finite")]
    NotFinite {
        /// The offending input.
        name: &'static str,
    },
    /// A half-width is negative (zero and +inf are allowed).
    #[error("half-width {axis} = {value} is negative")]
    NegativeHalfWidth {
        /// Axis index 0, 1 or 2.
        axis: usize,
        /// The value given.
        value: f64,
    },
    /// The covariance is not symmetric positive semi-definite (beyond rounding).
    #[error("covariance is not symmetric positive semi-definite: {why}")]
    NotCovariance {
        /// What failed.
        why: &'static str,
    },
}

/// Standardised half-widths at or beyond this many standard deviations are treated as
/// unbounded: the neglected two-sided tail is 2 Phi(-9.5) = 2.1e-21, far below one ulp of any
/// probability near 1. This makes a 6 rad heading half-width with a heading standard deviation
/// under 0.63 rad give exactly (bit for bit) the 2-D position answer.
const UNBOUNDED_SIGMAS: f64 = 9.5;

/// Absolute tolerance of the 1-D Plackett integrals (before the 1/pi or 1/(2 pi) factor).
/// The error estimate (difference of a rule and one of half the order) is very pessimistic
/// for these analytic integrands, so the achieved error is far smaller (measured ~1e-15).
const PLACKETT_TOL: f64 = 1e-11;

/// A standardised half-width at least this wide is decoupled first in the box integral.
const WIDE_SIGMAS: f64 = 3.0;

/// Integrand terms whose exponent exceeds this are dropped: e^-40 = 4e-18, below one ulp of
/// the probabilities they would add to.
const NEGLIGIBLE_EXPONENT: f64 = 40.0;

/// Maximum number of subintervals of the adaptive quadrature (bounds the worst-case cost at
/// 30 x this many integrand evaluations).
const MAX_INTERVALS: usize = 64;

/// Standard normal CDF Phi(x) = P(Z <= x); relative accuracy ~1e-15 in both tails (via erfc).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x * FRAC_1_SQRT_2)
}

/// P(|Z| < h) for a standard normal Z, accurate for small h too (via erf).
fn central_prob(h: f64) -> f64 {
    if h <= 0.0 {
        return 0.0;
    }
    if h == f64::INFINITY {
        return 1.0;
    }
    libm::erf(h * FRAC_1_SQRT_2)
}

/// Standard bivariate normal CDF P(X <= x, Y <= y) with unit variances and correlation `rho`
/// (clamped to [-1, 1]). Infinite limits are allowed; NaN inputs give NaN.
/// Absolute error about 1e-15; cost about 0.1-0.3 microseconds.
pub fn bivariate_normal_cdf(x: f64, y: f64, rho: f64) -> f64 {
    if x.is_nan() || y.is_nan() || rho.is_nan() {
        return f64::NAN;
    }
    if x == f64::NEG_INFINITY || y == f64::NEG_INFINITY {
        return 0.0;
    }
    if x == f64::INFINITY {
        return normal_cdf(y);
    }
    if y == f64::INFINITY {
        return normal_cdf(x);
    }
    bvn_upper(-x, -y, rho.clamp(-1.0, 1.0), ABSOLUTE_FLOOR_EXPONENT).clamp(0.0, 1.0)
}

/// Terms `exp(e)` with `e < -ABSOLUTE_FLOOR_EXPONENT` are dropped where only absolute
/// accuracy is needed: e^-100 = 4e-44.
const ABSOLUTE_FLOOR_EXPONENT: f64 = 100.0;

/// Upper orthant P(X > h, Y > k) for finite h, k and r in [-1, 1]. Terms `exp(e)` with
/// `e < -floor` are dropped: [`ABSOLUTE_FLOOR_EXPONENT`] for probabilities used on an absolute
/// scale, larger (up to the underflow at 745) where a tail probability must keep its relative
/// precision.
fn bvn_upper(h: f64, k: f64, r: f64, floor: f64) -> f64 {
    let rule = if r.abs() < 0.3 {
        gauss_legendre(6)
    } else if r.abs() < 0.75 {
        gauss_legendre(12)
    } else {
        gauss_legendre(20)
    };
    if r.abs() < 0.925 {
        // Sheppard: L = Phi(-h)Phi(-k) + 1/(2pi) int_0^asin r exp(-(h^2-2hk sin t+k^2)/(2cos^2 t)) dt
        let hk = h * k;
        let hs = 0.5 * (h * h + k * k);
        let asr = r.asin();
        let mut sum = 0.0;
        for (x, w) in rule.nodes.iter().zip(&rule.weights) {
            let (sn, cs) = (asr * 0.5 * (x + 1.0)).sin_cos();
            sum += w * ((sn * hk - hs) / (cs * cs)).exp();
        }
        return sum * asr / (4.0 * PI) + normal_cdf(-h) * normal_cdf(-k);
    }
    // High correlation: fold r < 0 onto r > 0 by negating k.
    let (k, hk) = if r < 0.0 { (-k, -h * k) } else { (k, h * k) };
    // t_part = (1/2pi) int_r'^1 phi2(h, k; rho) d rho with r' = |r|, written in x = sqrt(1-rho^2).
    let mut t_part = 0.0;
    if r.abs() < 1.0 {
        let a2 = (1.0 - r) * (1.0 + r);
        let a = a2.sqrt();
        let b2 = (h - k) * (h - k);
        let b = b2.sqrt();
        let c = (4.0 - hk) / 8.0;
        let d = (12.0 - hk) / 16.0;
        // Closed form of int_0^a exp(-b2/(2x^2) - hk/2) (1 + c x^2 + c d x^4) dx.
        let ex = -0.5 * (b2 / a2 + hk);
        let mut analytic = 0.0;
        if ex > -floor {
            analytic = a
                * ex.exp()
                * (1.0 - c * (b2 - a2) * (1.0 - d * b2 / 5.0) / 3.0 + c * d * a2 * a2 / 5.0);
        }
        if -hk < 100.0 {
            analytic -= (-0.5 * hk).exp()
                * (2.0 * PI).sqrt()
                * normal_cdf(-b / a)
                * b
                * (1.0 - c * b2 * (1.0 - d * b2 / 5.0) / 3.0);
        }
        // Numerical remainder: the exact integrand minus its Taylor part.
        let half = 0.5 * a;
        let mut rem = 0.0;
        for (x, w) in rule.nodes.iter().zip(&rule.weights) {
            let xv = half * (x + 1.0);
            let xs = xv * xv;
            let rs = (1.0 - xs).sqrt();
            let ex = -0.5 * (b2 / xs + hk);
            if ex > -floor {
                let exact = (-hk * (1.0 - rs) / (2.0 * (1.0 + rs))).exp() / rs;
                let taylor = 1.0 + c * xs * (1.0 + d * xs);
                rem += w * ex.exp() * (exact - taylor);
            }
        }
        t_part = (analytic + half * rem) / (2.0 * PI);
    }
    if r > 0.0 {
        // L(h, k, r) = Phi(-max(h, k)) - t_part
        normal_cdf(-h.max(k)) - t_part
    } else {
        // L(h, k, r) = Phi(-h) - L(h, -k, -r) = Phi(-h) - Phi(-max(h, k')) + t_part
        let mut v = t_part;
        if k > h {
            v += if h < 0.0 {
                normal_cdf(k) - normal_cdf(h)
            } else {
                normal_cdf(-h) - normal_cdf(-k)
            };
        }
        v
    }
}

/// Standardised form of a zero-mean covariance: standard deviations and correlations.
struct Standardised {
    sd: [f64; 3],
    corr: Matrix3<f64>,
}

fn standardise(cov: &Matrix3<f64>) -> Result<Standardised, StatsError> {
    if cov.iter().any(|v| !v.is_finite()) {
        return Err(StatsError::NotFinite { name: "covariance" });
    }
    let scale = cov.diagonal().amax().max(f64::MIN_POSITIVE);
    for i in 0..3 {
        for j in 0..i {
            if (cov[(i, j)] - cov[(j, i)]).abs() > 1e-9 * scale {
                return Err(StatsError::NotCovariance {
                    why: "not symmetric",
                });
            }
        }
    }
    let mut sd = [0.0; 3];
    for (i, s) in sd.iter_mut().enumerate() {
        let v = cov[(i, i)];
        if v < -1e-12 * scale {
            return Err(StatsError::NotCovariance {
                why: "negative variance",
            });
        }
        *s = v.max(0.0).sqrt();
    }
    let mut corr = Matrix3::identity();
    for i in 0..3 {
        for j in 0..3 {
            if i == j {
                continue;
            }
            let c = 0.5 * (cov[(i, j)] + cov[(j, i)]);
            let denom = sd[i] * sd[j];
            corr[(i, j)] = if denom > 0.0 { c / denom } else { 0.0 };
            if corr[(i, j)].abs() > 1.0 + 1e-6 {
                return Err(StatsError::NotCovariance {
                    why: "a correlation exceeds 1 in magnitude",
                });
            }
            corr[(i, j)] = corr[(i, j)].clamp(-1.0, 1.0);
        }
    }
    let det = corr.determinant();
    if det < -1e-6 {
        return Err(StatsError::NotCovariance {
            why: "correlation matrix has a negative determinant",
        });
    }
    Ok(Standardised { sd, corr })
}

/// Trivariate normal CDF P(X_1 <= u_1, X_2 <= u_2, X_3 <= u_3) for X ~ N(0, cov).
///
/// `cov` must be symmetric positive semi-definite (singular and zero-variance cases are
/// handled: a zero-variance coordinate is the constant 0). Infinite limits are allowed.
/// Invalid input (NaN, not a covariance) returns NaN; use [`try_trivariate_normal_cdf`] for
/// the reason. Absolute error about 1e-14.
pub fn trivariate_normal_cdf(upper: &Vector3<f64>, cov: &Matrix3<f64>) -> f64 {
    try_trivariate_normal_cdf(upper, cov).unwrap_or(f64::NAN)
}

/// [`trivariate_normal_cdf`] with the reason for rejecting invalid input.
pub fn try_trivariate_normal_cdf(
    upper: &Vector3<f64>,
    cov: &Matrix3<f64>,
) -> Result<f64, StatsError> {
    if upper.iter().any(|v| v.is_nan()) {
        return Err(StatsError::NotFinite { name: "upper" });
    }
    let st = standardise(cov)?;
    // Standardised limits; dimensions that are certain (prob 1) are dropped, impossible ones
    // give 0.
    let mut keep: [usize; 3] = [0; 3];
    let mut h = [0.0; 3];
    let mut n = 0;
    for i in 0..3 {
        let u = upper[i];
        let z = if st.sd[i] > 0.0 {
            u / st.sd[i]
        } else if u >= 0.0 {
            f64::INFINITY
        } else {
            f64::NEG_INFINITY
        };
        if z == f64::NEG_INFINITY || z <= -40.0 {
            return Ok(0.0);
        }
        if z >= 40.0 {
            continue;
        }
        keep[n] = i;
        h[n] = z;
        n += 1;
    }
    let c = |a: usize, b: usize| st.corr[(keep[a], keep[b])];
    Ok(match n {
        0 => 1.0,
        1 => normal_cdf(h[0]),
        2 => bivariate_normal_cdf(h[0], h[1], c(0, 1)),
        _ => orthant3([h[0], h[1], h[2]], [c(0, 1), c(0, 2), c(1, 2)]),
    })
}

/// Orders three variables so that the pair (1, 2) has the largest |correlation|.
/// Input correlations are [r01, r02, r12]; returns the permutation (i, j, k) with j, k the
/// strongest pair.
fn strongest_pair_last(r: [f64; 3]) -> [usize; 3] {
    let (a, b, c) = (r[0].abs(), r[1].abs(), r[2].abs());
    if c >= a && c >= b {
        [0, 1, 2]
    } else if b >= a {
        [1, 0, 2]
    } else {
        [2, 0, 1]
    }
}

fn corr_of(r: [f64; 3], i: usize, j: usize) -> f64 {
    match (i.min(j), i.max(j)) {
        (0, 1) => r[0],
        (0, 2) => r[1],
        _ => r[2],
    }
}

/// The integral over t in [0, 1] of a Plackett integrand, computed in u with t = 1 - u^2.
///
/// When the target correlation matrix is (near) singular, the conditional standard deviation
/// of the third variable vanishes like sqrt(1 - t) at t = 1, which Gauss-Legendre in t
/// resolves only by many bisections; in u it vanishes linearly and the integrand stays smooth.
fn plackett_integral(f: &mut impl FnMut(f64) -> f64, tol: f64) -> f64 {
    let mut g = |u: f64| 2.0 * u * f(1.0 - u * u);
    adaptive(&mut g, 0.0, 1.0, tol, MAX_INTERVALS)
}

/// The correlations of three standardised variables at one point of the Plackett path, seen
/// from the pair (A, B) whose correlation the path moves: corr(A, B) = `r` = sin(theta), with
/// `rr` = cos^2(theta) computed from the path angle (not as 1 - r^2, which loses digits near
/// |r| = 1); corr(A, C) = `ra`, corr(B, C) = `rb`.
#[derive(Clone, Copy)]
struct PairWithThird {
    r: f64,
    rr: f64,
    ra: f64,
    rb: f64,
}

/// Conditional standardised distribution of the third variable C given A = ha, B = hb.
/// Returns (mean, sd); sd may be 0 for a singular matrix.
#[inline]
fn conditional_third(ha: f64, hb: f64, c: PairWithThird) -> (f64, f64) {
    let PairWithThird { r, rr, ra, rb } = c;
    let mean = ((ra - r * rb) * ha + (rb - r * ra) * hb) / rr;
    let det = rr - ra * ra + 2.0 * r * ra * rb - rb * rb;
    (mean, (det.max(0.0) / rr).sqrt())
}

/// P(C <= hc) with C ~ N(mean, sd^2), sd possibly 0.
#[inline]
fn cond_cdf(hc: f64, mean: f64, sd: f64) -> f64 {
    if sd > 0.0 {
        normal_cdf((hc - mean) / sd)
    } else if hc >= mean {
        1.0
    } else {
        0.0
    }
}

/// P(|C| < hc) with C ~ N(mean, sd^2), sd possibly 0.
#[inline]
fn cond_box(hc: f64, mean: f64, sd: f64) -> f64 {
    if sd > 0.0 {
        // Use the smaller tail for accuracy.
        let (lo, hi) = ((-hc - mean) / sd, (hc - mean) / sd);
        if lo > 0.0 {
            normal_cdf(-lo) - normal_cdf(-hi)
        } else {
            normal_cdf(hi) - normal_cdf(lo)
        }
    } else if mean.abs() < hc {
        1.0
    } else {
        0.0
    }
}

/// Trivariate standard orthant probability P(X <= h) for finite h and correlations
/// r = [r01, r02, r12] of a PSD correlation matrix.
fn orthant3(h: [f64; 3], r: [f64; 3]) -> f64 {
    let [i, j, k] = strongest_pair_last(r);
    let (h1, h2, h3) = (h[i], h[j], h[k]);
    let (r12, r13, r23) = (corr_of(r, i, j), corr_of(r, i, k), corr_of(r, j, k));
    let base = normal_cdf(h1) * bivariate_normal_cdf(h2, h3, r23);
    let (a12, a13) = (r12.asin(), r13.asin());
    if a12 == 0.0 && a13 == 0.0 {
        return base;
    }
    let mut f = |t: f64| {
        let (s12, c12) = (t * a12).sin_cos();
        let (s13, c13) = (t * a13).sin_cos();
        let mut v = 0.0;
        if a12 != 0.0 {
            let rr = c12 * c12;
            let q = (h1 * h1 - 2.0 * s12 * h1 * h2 + h2 * h2) / (2.0 * rr);
            if q < NEGLIGIBLE_EXPONENT {
                let c = PairWithThird {
                    r: s12,
                    rr,
                    ra: s13,
                    rb: r23,
                };
                let (m, sd) = conditional_third(h1, h2, c);
                v += a12 * (-q).exp() * cond_cdf(h3, m, sd);
            }
        }
        if a13 != 0.0 {
            let rr = c13 * c13;
            let q = (h1 * h1 - 2.0 * s13 * h1 * h3 + h3 * h3) / (2.0 * rr);
            if q < NEGLIGIBLE_EXPONENT {
                let c = PairWithThird {
                    r: s13,
                    rr,
                    ra: s12,
                    rb: r23,
                };
                let (m, sd) = conditional_third(h1, h3, c);
                v += a13 * (-q).exp() * cond_cdf(h2, m, sd);
            }
        }
        v
    };
    let integral = plackett_integral(&mut f, PLACKETT_TOL);
    (base + integral / (2.0 * PI)).clamp(0.0, 1.0)
}

/// P(|X| < h1, |Y| < h2) for standard X, Y with correlation r (h >= 0 finite).
fn box2(h1: f64, h2: f64, r: f64) -> f64 {
    if r.abs() < 0.925 {
        // Sheppard's formula summed over the four signed corners: the product terms give
        // P(|X|<h1) P(|Y|<h2) and the integrands pair up, so one integral of two exponentials
        // replaces two bivariate CDFs.
        let rule = if r.abs() < 0.3 {
            gauss_legendre(6)
        } else if r.abs() < 0.75 {
            gauss_legendre(12)
        } else {
            gauss_legendre(20)
        };
        let asr = r.asin();
        let (sq, hk) = (0.5 * (h1 * h1 + h2 * h2), h1 * h2);
        let mut sum = 0.0;
        for (x, w) in rule.nodes.iter().zip(&rule.weights) {
            let (sn, cs) = (asr * 0.5 * (x + 1.0)).sin_cos();
            let c2 = cs * cs;
            let (a, b) = (sq / c2, hk * sn / c2);
            sum += w * ((b - a).exp() - (-b - a).exp());
        }
        let v = central_prob(h1) * central_prob(h2) + sum * asr / (2.0 * PI);
        return v.clamp(0.0, 1.0);
    }
    // Sum over the four corners = 2 Phi2(h1,h2) - 2 Phi2(h1,-h2) + Phi(-h2) - Phi(h2).
    let v = 2.0 * bivariate_normal_cdf(h1, h2, r)
        - 2.0 * bivariate_normal_cdf(h1, -h2, r)
        - central_prob(h2);
    v.clamp(0.0, 1.0)
}

/// P(|X_1| < h_1, |X_2| < h_2, |X_3| < h_3) for standard variables with correlations
/// r = [r01, r02, r12] of a PSD correlation matrix and finite h >= 0.
fn box3(h: [f64; 3], r: [f64; 3]) -> f64 {
    // Decouple a wide coordinate if there is one (the 6 rad heading): every derivative term
    // then carries exp(-h_wide^2 / 2), so the integral is a tiny, smooth correction that the
    // first quadrature pass resolves. Otherwise keep the strongest pair fixed.
    let widest = (0..3).max_by(|&a, &b| h[a].total_cmp(&h[b])).unwrap_or(0);
    let [i, j, k] = if h[widest] >= WIDE_SIGMAS {
        match widest {
            0 => [0, 1, 2],
            1 => [1, 0, 2],
            _ => [2, 0, 1],
        }
    } else {
        strongest_pair_last(r)
    };
    let (h1, h2, h3) = (h[i], h[j], h[k]);
    let (r12, r13, r23) = (corr_of(r, i, j), corr_of(r, i, k), corr_of(r, j, k));
    let base = central_prob(h1) * box2(h2, h3, r23);
    let (a12, a13) = (r12.asin(), r13.asin());
    if a12 == 0.0 && a13 == 0.0 {
        return base;
    }
    // d/dr_ab of the box = sum over corners (sa ha, sb hb) of sa sb phi2 * P(|C| < hc | corner);
    // the (-,-) corner mirrors (+,+) and (-,+) mirrors (+,-), so each pair costs two terms.
    let mut f = |t: f64| {
        let (s12, c12) = (t * a12).sin_cos();
        let (s13, c13) = (t * a13).sin_cos();
        let mut v = 0.0;
        if a12 != 0.0 {
            let c = PairWithThird {
                r: s12,
                rr: c12 * c12,
                ra: s13,
                rb: r23,
            };
            v += a12 * face_pair(h1, h2, h3, c, NEGLIGIBLE_EXPONENT);
        }
        if a13 != 0.0 {
            let c = PairWithThird {
                r: s13,
                rr: c13 * c13,
                ra: s12,
                rb: r23,
            };
            v += a13 * face_pair(h1, h3, h2, c, NEGLIGIBLE_EXPONENT);
        }
        v
    };
    let integral = plackett_integral(&mut f, PLACKETT_TOL);
    (base + integral / PI).clamp(0.0, 1.0)
}

/// Half the corner sum for the pair (A, B) with third variable C: exp-part of phi2 (without
/// 1/(2 pi cos theta)) at (+,+) times P(|C|<hc | +,+) minus the same at (+,-). Terms
/// `exp(-q)` with `q >= cut` are dropped.
#[inline]
fn face_pair(ha: f64, hb: f64, hc: f64, c: PairWithThird, cut: f64) -> f64 {
    let base = (ha * ha + hb * hb) / (2.0 * c.rr);
    let cross = c.r * ha * hb / c.rr;
    let mut v = 0.0;
    let q_pp = base - cross;
    if q_pp < cut {
        let (m, sd) = conditional_third(ha, hb, c);
        v += (-q_pp).exp() * cond_box(hc, m, sd);
    }
    let q_pm = base + cross;
    if q_pm < cut {
        let (m, sd) = conditional_third(ha, -hb, c);
        v -= (-q_pm).exp() * cond_box(hc, m, sd);
    }
    v
}

/// BRULE's uncertainty metric: P(|x_i| < h_i for all i) for x ~ N(0, cov), the probability
/// mass of a belief inside the axis-aligned box centred on its mean (robot-frame tangent
/// coordinates: along-track m, cross-track m, heading rad).
///
/// Exact to about 1e-15 absolute: on the test covariances it agrees with an independent
/// 8-corner inclusion-exclusion of [`trivariate_normal_cdf`] to 2e-16 and with a slow nested
/// adaptive integral to 7e-16 (the tests demand 1e-13 and 1e-12), and with Monte Carlo.
/// Singular and near-singular covariances and zero variances are handled (a zero-variance
/// coordinate is the constant 0, inside any box of positive half-width). A half-width of at
/// least 9.5 standard deviations (or +inf) drops that coordinate, so the paper's 6 rad heading
/// half-width with a small heading variance gives bit for bit the 2-D position answer.
///
/// Invalid input (NaN, a negative half-width, a non-PSD matrix) returns NaN so a caller that
/// checks `is_nan` can fail loudly; [`try_box_probability`] gives the reason instead.
///
/// Cost (release, CPU time per call, measured by `benches/stats_box.rs` on this project's
/// 2-core Xeon): 0.35 us when a coordinate drops out (the usual 2-D case: 6 rad heading
/// half-width with heading sd below 0.63 rad); 3-5 us for a general 3-D box (one adaptive
/// 1-D integral of 24 evaluations); about 25 us for strongly correlated (r ~ 0.95) and about
/// 50 us for near-singular covariances, where the integrand sharpens at t = 1 and the
/// quadrature bisects.
pub fn box_probability(cov: &Matrix3<f64>, half_widths: &Vector3<f64>) -> f64 {
    try_box_probability(cov, half_widths).unwrap_or(f64::NAN)
}

/// [`box_probability`] with the reason for rejecting invalid input.
pub fn try_box_probability(
    cov: &Matrix3<f64>,
    half_widths: &Vector3<f64>,
) -> Result<f64, StatsError> {
    for (axis, &w) in half_widths.iter().enumerate() {
        if w.is_nan() {
            return Err(StatsError::NotFinite {
                name: "half_widths",
            });
        }
        if w < 0.0 {
            return Err(StatsError::NegativeHalfWidth { axis, value: w });
        }
    }
    let st = standardise(cov)?;
    let mut keep: [usize; 3] = [0; 3];
    let mut h = [0.0; 3];
    let mut n = 0;
    for i in 0..3 {
        let w = half_widths[i];
        if w == 0.0 {
            return Ok(0.0); // strict inequality |x| < 0 is impossible
        }
        let z = if st.sd[i] > 0.0 {
            w / st.sd[i]
        } else {
            f64::INFINITY
        };
        if z >= UNBOUNDED_SIGMAS {
            continue;
        }
        keep[n] = i;
        h[n] = z;
        n += 1;
    }
    let c = |a: usize, b: usize| st.corr[(keep[a], keep[b])];
    Ok(match n {
        0 => 1.0,
        1 => central_prob(h[0]),
        2 => box2(h[0], h[1], c(0, 1)),
        _ => box3([h[0], h[1], h[2]], [c(0, 1), c(0, 2), c(1, 2)]),
    })
}

/// P(|Z| > z) for a standard normal Z with relative accuracy in the tail (erfc; 0 beyond
/// z = 38.5, where it underflows).
fn two_sided_tail(z: f64) -> f64 {
    if z <= 0.0 {
        return 1.0;
    }
    if z == f64::INFINITY {
        return 0.0;
    }
    libm::erfc(z * FRAC_1_SQRT_2)
}

/// A coordinate whose two-sided tail is below this fraction of the largest tail is dropped
/// from the outside probability: the outside probability is at least the largest tail, so the
/// relative error is below 2^-60 = 8.7e-19, and a 6 rad heading half-width with a small
/// heading variance still gives bit for bit the 2-D position answer.
const TAIL_DROP_RATIO: f64 = 8.673617379884035e-19;

/// The exponent floor for the tail routines when the answer is of order `scale`: terms below
/// `scale * e^-NEGLIGIBLE_EXPONENT` are dropped (never fewer than on the absolute scale).
fn relative_floor(scale: f64) -> f64 {
    let log_scale = if scale > 0.0 { -scale.ln() } else { 745.0 };
    (NEGLIGIBLE_EXPONENT + log_scale.max(0.0)).max(ABSOLUTE_FLOOR_EXPONENT)
}

/// P(|X| >= h1 or |Y| >= h2) for standard X, Y with correlation r (h >= 0 finite; `t1`,
/// `t2` their two-sided tails), computed without forming 1 - P(inside): relative accuracy is
/// kept however small it is.
fn outside2(h1: f64, h2: f64, t1: f64, t2: f64, r: f64) -> f64 {
    if r.abs() < 0.925 {
        // 1 - P(|X|<h1) P(|Y|<h2) = t1 + (1 - t1) t2, minus the same Sheppard correction as
        // in `box2`, (1/pi) int_0^asin(r) g. The correction is at most the smaller tail, so
        // the subtraction loses at most a factor 2; but in the tails g is sharply peaked at
        // the end (its exponent changes by `spread` over the interval), so the rule is chosen
        // by the spread as well as by r (Gauss-Legendre's error bound for exp(spread t):
        // below 1e-16 relative up to spread 0.9 / 7 / 20 for 6 / 12 / 20 points), and the
        // adaptive rule with a tolerance relative to the tails beyond that.
        let asr = r.asin();
        let (sq, hk) = (0.5 * (h1 * h1 + h2 * h2), h1 * h2);
        let g = |theta: f64| {
            let (sn, cs) = theta.sin_cos();
            let c2 = cs * cs;
            let (a, b) = (sq / c2, hk * sn / c2);
            (b - a).exp() - (-b - a).exp()
        };
        let spread = ((hk * r.abs() - sq) / ((1.0 - r) * (1.0 + r)) + sq).abs();
        let by_r = if r.abs() < 0.3 {
            6
        } else if r.abs() < 0.75 {
            12
        } else {
            20
        };
        let by_spread = if spread <= 0.9 {
            6
        } else if spread <= 7.0 {
            12
        } else if spread <= 20.0 {
            20
        } else {
            0
        };
        let integral = if by_spread == 0 {
            let mut g = g;
            let tol = 1e-15 * t1.max(t2);
            adaptive(&mut g, 0.0, asr, tol, MAX_INTERVALS)
        } else {
            let rule = gauss_legendre(by_r.max(by_spread));
            let mut sum = 0.0;
            for (x, w) in rule.nodes.iter().zip(&rule.weights) {
                sum += w * g(asr * 0.5 * (x + 1.0));
            }
            sum * 0.5 * asr
        };
        // (1 - t1) is P(|X| < h1) to absolute 1e-16, enough for a factor of t2.
        let v = t1 + (1.0 - t1) * t2 - integral / PI;
        return v.clamp(0.0, 1.0);
    }
    // Inclusion-exclusion over the tails: P(|X|>h1) + P(|Y|>h2) - P(|X|>h1, |Y|>h2), the last
    // being 2 [U(h1, h2; r) + U(h1, h2; -r)] with U the upper orthant. The subtraction loses
    // at most a factor 2 (the joint tail is at most the smaller single tail).
    let floor = relative_floor(t1.max(t2));
    let joint = 2.0 * (bvn_upper(h1, h2, r, floor) + bvn_upper(h1, h2, -r, floor));
    (t1 + t2 - joint.max(0.0)).clamp(0.0, 1.0)
}

/// P(|X_i| >= h_i for some i) for standard variables with correlations r = [r01, r02, r12]
/// and finite h >= 0: the Plackett path of `box3` applied to the complement. The start
/// (two correlations zero) is `t1 + (1 - t1) outside2`, and the path integral, whose integrand
/// scales like the face densities, is subtracted; its tolerance is relative to the start,
/// which is at most 3 times the answer (a union bound), so relative precision is kept.
fn outside3(h: [f64; 3], tails: [f64; 3], r: [f64; 3]) -> f64 {
    let widest = (0..3).max_by(|&a, &b| h[a].total_cmp(&h[b])).unwrap_or(0);
    let [i, j, k] = if h[widest] >= WIDE_SIGMAS {
        match widest {
            0 => [0, 1, 2],
            1 => [1, 0, 2],
            _ => [2, 0, 1],
        }
    } else {
        strongest_pair_last(r)
    };
    let (h1, h2, h3) = (h[i], h[j], h[k]);
    let (r12, r13, r23) = (corr_of(r, i, j), corr_of(r, i, k), corr_of(r, j, k));
    let t1 = tails[i];
    let base = t1 + (1.0 - t1) * outside2(h2, h3, tails[j], tails[k], r23);
    let (a12, a13) = (r12.asin(), r13.asin());
    if (a12 == 0.0 && a13 == 0.0) || base == 0.0 {
        return base.clamp(0.0, 1.0);
    }
    let cut = NEGLIGIBLE_EXPONENT + (-base.ln()).max(0.0);
    let mut f = |t: f64| {
        let (s12, c12) = (t * a12).sin_cos();
        let (s13, c13) = (t * a13).sin_cos();
        let mut v = 0.0;
        if a12 != 0.0 {
            let c = PairWithThird {
                r: s12,
                rr: c12 * c12,
                ra: s13,
                rb: r23,
            };
            v += a12 * face_pair(h1, h2, h3, c, cut);
        }
        if a13 != 0.0 {
            let c = PairWithThird {
                r: s13,
                rr: c13 * c13,
                ra: s12,
                rb: r23,
            };
            v += a13 * face_pair(h1, h3, h2, c, cut);
        }
        v
    };
    let integral = plackett_integral(&mut f, PLACKETT_TOL * base.min(1.0));
    (base - integral / PI).clamp(0.0, 1.0)
}

/// The probability OUTSIDE the box, `1 - box_probability(cov, half_widths)` = P(|x_i| >= h_i
/// for some i) for x ~ N(0, cov), computed directly (complementary error functions and the
/// complemented Plackett integral), never as a difference from 1: it is non-negative and keeps
/// its relative precision down to about 1e-300 (below that, and when every standardised
/// half-width exceeds 38.5, it underflows to 0). BRULE's size is this number.
///
/// A coordinate is dropped when its tail is below 2^-60 of the largest one. Invalid input
/// returns NaN (see [`try_box_outside_probability`]).
pub fn box_outside_probability(cov: &Matrix3<f64>, half_widths: &Vector3<f64>) -> f64 {
    try_box_outside_probability(cov, half_widths).unwrap_or(f64::NAN)
}

/// [`box_outside_probability`] with the reason for rejecting invalid input.
pub fn try_box_outside_probability(
    cov: &Matrix3<f64>,
    half_widths: &Vector3<f64>,
) -> Result<f64, StatsError> {
    for (axis, &w) in half_widths.iter().enumerate() {
        if w.is_nan() {
            return Err(StatsError::NotFinite {
                name: "half_widths",
            });
        }
        if w < 0.0 {
            return Err(StatsError::NegativeHalfWidth { axis, value: w });
        }
    }
    let st = standardise(cov)?;
    let mut z = [0.0; 3];
    let mut tails = [0.0; 3];
    for i in 0..3 {
        let w = half_widths[i];
        if w == 0.0 {
            return Ok(1.0); // |x| < 0 is impossible: certainly outside
        }
        z[i] = if st.sd[i] > 0.0 {
            w / st.sd[i]
        } else {
            f64::INFINITY
        };
        tails[i] = two_sided_tail(z[i]);
    }
    let largest = tails.iter().copied().fold(0.0, f64::max);
    if largest == 0.0 {
        return Ok(0.0);
    }
    let mut keep: [usize; 3] = [0; 3];
    let mut h = [0.0; 3];
    let mut t = [0.0; 3];
    let mut n = 0;
    for i in 0..3 {
        if tails[i] <= largest * TAIL_DROP_RATIO {
            continue;
        }
        keep[n] = i;
        h[n] = z[i];
        t[n] = tails[i];
        n += 1;
    }
    let c = |a: usize, b: usize| st.corr[(keep[a], keep[b])];
    Ok(match n {
        0 => 0.0,
        1 => t[0],
        2 => outside2(h[0], h[1], t[0], t[1], c(0, 1)),
        _ => outside3(h, t, [c(0, 1), c(0, 2), c(1, 2)]),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// Standard normal density.
    fn pdf(x: f64) -> f64 {
        (-0.5 * x * x).exp() / (2.0 * PI).sqrt()
    }

    /// Slow reference: Phi2(x, y; r) = int_{-inf}^x phi(s) Phi((y - r s)/sqrt(1-r^2)) ds.
    fn bvn_slow(x: f64, y: f64, r: f64) -> f64 {
        let sr = (1.0 - r * r).sqrt();
        let mut f = |s: f64| pdf(s) * normal_cdf((y - r * s) / sr);
        let lo = -40.0;
        // Split at the kink region of the conditional CDF so each piece is smooth.
        let knot = if r.abs() > 1e-12 {
            (y / r).clamp(lo, x)
        } else {
            x
        };
        if knot > lo && knot < x {
            adaptive(&mut f, lo, knot, 1e-15, 400) + adaptive(&mut f, knot, x, 1e-15, 400)
        } else {
            adaptive(&mut f, lo, x, 1e-15, 400)
        }
    }

    /// Slow reference for the box: integrate over x_0 the conditional rectangle probability of
    /// (x_1, x_2), each by four bivariate CDF corners.
    fn box_slow(cov: &Matrix3<f64>, h: &Vector3<f64>) -> f64 {
        let s11 = cov[(0, 0)];
        let s1 = s11.sqrt();
        let b = nalgebra::Vector2::new(cov[(1, 0)], cov[(2, 0)]);
        let s22 = nalgebra::Matrix2::new(cov[(1, 1)], cov[(1, 2)], cov[(2, 1)], cov[(2, 2)]);
        let cond = s22 - b * b.transpose() / s11;
        let (sa, sb) = (cond[(0, 0)].sqrt(), cond[(1, 1)].sqrt());
        let rho = cond[(0, 1)] / (sa * sb);
        let mut f = |x: f64| {
            let m = b * (x / s11);
            let (l1, u1) = ((-h[1] - m[0]) / sa, (h[1] - m[0]) / sa);
            let (l2, u2) = ((-h[2] - m[1]) / sb, (h[2] - m[1]) / sb);
            let rect = bivariate_normal_cdf(u1, u2, rho)
                - bivariate_normal_cdf(l1, u2, rho)
                - bivariate_normal_cdf(u1, l2, rho)
                + bivariate_normal_cdf(l1, l2, rho);
            pdf(x / s1) / s1 * rect
        };
        // Many starting panels: for a near-singular covariance the integrand can be a spike
        // narrower than a few panels, which an adaptive rule started on two halves misses
        // (it sees zeros at its nodes and stops; seed 2018761996682105402 did that).
        let lim = h[0].min(12.0 * s1);
        let panels = 256;
        let w = 2.0 * lim / panels as f64;
        (0..panels)
            .map(|k| {
                let a = -lim + w * k as f64;
                adaptive(&mut f, a, a + w, 1e-16, 60)
            })
            .sum()
    }

    fn box_by_corners(cov: &Matrix3<f64>, h: &Vector3<f64>) -> f64 {
        let mut total = 0.0;
        for mask in 0..8u32 {
            let mut u = *h;
            let mut sign = 1.0;
            for i in 0..3 {
                if mask & (1 << i) != 0 {
                    u[i] = -u[i];
                    sign = -sign;
                }
            }
            total += sign * trivariate_normal_cdf(&u, cov);
        }
        total
    }

    /// A few covariances: well conditioned, strongly correlated, near singular, and typical
    /// EKF shapes (metres and radians).
    fn test_covariances() -> Vec<Matrix3<f64>> {
        let mut out = vec![
            Matrix3::new(1.0, 0.3, -0.2, 0.3, 2.0, 0.5, -0.2, 0.5, 0.7),
            Matrix3::new(0.04, 0.0, 0.0, 0.0, 0.25, 0.09, 0.0, 0.09, 0.04),
            Matrix3::new(1.0, 0.95, 0.9, 0.95, 1.0, 0.97, 0.9, 0.97, 1.0),
            Matrix3::new(1.0, -0.6, 0.6, -0.6, 1.0, -0.5, 0.6, -0.5, 1.0),
        ];
        // Random SPD matrices A A^T + eps I from a seeded generator.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..6 {
            let a = Matrix3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let a: Matrix3<f64> = a;
            out.push(a * a.transpose() * 0.3 + Matrix3::identity() * 0.01);
        }
        out
    }

    #[test]
    fn normal_cdf_matches_known_values() {
        assert_eq!(normal_cdf(0.0), 0.5);
        assert!((normal_cdf(1.959963984540054) - 0.975).abs() < 1e-15);
        let tail = normal_cdf(-10.0);
        assert!((tail / 7.619853024160527e-24 - 1.0).abs() < 1e-12, "{tail}");
    }

    #[test]
    fn bivariate_at_origin_matches_closed_form() {
        for r in [-1.0, -0.9999, -0.95, -0.5, 0.0, 0.2, 0.8, 0.93, 0.99, 1.0] {
            let want = 0.25 + f64::asin(r) / (2.0 * PI);
            let got = bivariate_normal_cdf(0.0, 0.0, r);
            assert!((got - want).abs() < 1e-15, "r={r}: {got} vs {want}");
        }
    }

    #[test]
    fn bivariate_matches_slow_integral() {
        let pts = [-3.0, -1.2, -0.3, 0.0, 0.4, 1.5, 2.7];
        for r in [-0.999, -0.95, -0.8, -0.4, 0.1, 0.5, 0.9, 0.93, 0.97, 0.999] {
            for &x in &pts {
                for &y in &pts {
                    let got = bivariate_normal_cdf(x, y, r);
                    let want = bvn_slow(x, y, r);
                    assert!(
                        (got - want).abs() < 1e-13,
                        "x={x} y={y} r={r}: {got} vs {want} (diff {})",
                        got - want
                    );
                }
            }
        }
    }

    #[test]
    fn bivariate_limits() {
        assert_eq!(bivariate_normal_cdf(f64::NEG_INFINITY, 0.3, 0.5), 0.0);
        assert_eq!(
            bivariate_normal_cdf(f64::INFINITY, 0.3, 0.5),
            normal_cdf(0.3)
        );
        // r = 1: X = Y; r = -1: Y = -X.
        assert!((bivariate_normal_cdf(0.5, -0.2, 1.0) - normal_cdf(-0.2)).abs() < 1e-15);
        let anti = normal_cdf(0.5) - normal_cdf(0.2);
        assert!((bivariate_normal_cdf(0.5, -0.2, -1.0) - anti).abs() < 1e-15);
        assert!(bivariate_normal_cdf(0.5, 0.1, f64::NAN).is_nan());
    }

    #[test]
    fn trivariate_standard_at_mean_is_one_eighth() {
        let p = trivariate_normal_cdf(&Vector3::zeros(), &Matrix3::identity());
        assert!((p - 0.125).abs() < 1e-15, "{p}");
    }

    #[test]
    fn trivariate_orthant_at_origin_matches_closed_form() {
        for cov in test_covariances() {
            let st = standardise(&cov).expect("valid");
            let c = st.corr;
            let want =
                0.125 + (c[(0, 1)].asin() + c[(0, 2)].asin() + c[(1, 2)].asin()) / (4.0 * PI);
            let got = trivariate_normal_cdf(&Vector3::zeros(), &cov);
            assert!((got - want).abs() < 1e-13, "{got} vs {want}");
        }
    }

    #[test]
    fn box_of_standard_normal_is_product_of_1d() {
        let h = Vector3::new(0.5, 1.0, 2.0);
        let want: f64 = h.iter().map(|&x| 2.0 * normal_cdf(x) - 1.0).product();
        let got = box_probability(&Matrix3::identity(), &h);
        assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        let diag: Matrix3<f64> = Matrix3::from_diagonal(&Vector3::new(0.25, 4.0, 0.01));
        let want: f64 = (0..3)
            .map(|i| 2.0 * normal_cdf(h[i] / diag[(i, i)].sqrt()) - 1.0)
            .product();
        let got = box_probability(&diag, &h);
        assert!((got - want).abs() < 1e-15, "{got} vs {want}");
    }

    #[test]
    fn box_matches_corner_inclusion_exclusion_and_slow_integral() {
        for cov in test_covariances() {
            for h in [
                Vector3::new(0.5, 0.5, 6.0),
                Vector3::new(0.5, 0.5, 0.3),
                Vector3::new(1.5, 0.2, 0.8),
                Vector3::new(0.05, 0.05, 0.05),
                Vector3::new(3.0, 2.0, 1.0),
            ] {
                let got = box_probability(&cov, &h);
                let corners = box_by_corners(&cov, &h);
                let slow = box_slow(&cov, &h);
                assert!(
                    (got - corners).abs() < 1e-12,
                    "corners: {got} vs {corners} {cov} {h}"
                );
                assert!(
                    (got - slow).abs() < 1e-11,
                    "slow: {got} vs {slow} {cov} {h}"
                );
            }
        }
    }

    #[test]
    fn box_matches_monte_carlo() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let cov = Matrix3::new(0.3, 0.12, -0.05, 0.12, 0.2, 0.08, -0.05, 0.08, 0.1);
        let h = Vector3::new(0.5, 0.5, 0.4);
        let l = cov.cholesky().expect("spd").l();
        let n = 100_000;
        let mut inside = 0usize;
        for _ in 0..n {
            let z = Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let x: Vector3<f64> = l * z;
            if (0..3).all(|i| x[i].abs() < h[i]) {
                inside += 1;
            }
        }
        let p = box_probability(&cov, &h);
        let mc = inside as f64 / n as f64;
        let sigma = (p * (1.0 - p) / n as f64).sqrt();
        assert!(
            (mc - p).abs() < 4.0 * sigma,
            "mc {mc} vs {p} (sigma {sigma})"
        );
    }

    #[test]
    fn huge_heading_half_width_gives_exactly_the_2d_answer() {
        let cov: Matrix3<f64> = Matrix3::new(0.3, 0.12, 0.05, 0.12, 0.2, 0.08, 0.05, 0.08, 0.1);
        let h = Vector3::new(0.5, 0.5, 6.0);
        let r = cov[(0, 1)] / (cov[(0, 0)] * cov[(1, 1)]).sqrt();
        let want = box2(0.5 / cov[(0, 0)].sqrt(), 0.5 / cov[(1, 1)].sqrt(), r);
        assert_eq!(box_probability(&cov, &h), want);
        let inf = Vector3::new(0.5, 0.5, f64::INFINITY);
        assert_eq!(box_probability(&cov, &inf), want);
    }

    #[test]
    fn singular_and_zero_variance_cases_are_finite_and_right() {
        // x2 = x0 exactly: the box is |x0| < min(h0, h2), |x1| < h1.
        let cov = Matrix3::new(1.0, 0.3, 1.0, 0.3, 1.0, 0.3, 1.0, 0.3, 1.0);
        let h = Vector3::new(0.8, 0.6, 0.5);
        let want = box2(0.5, 0.6, 0.3);
        let got = box_probability(&cov, &h);
        assert!((got - want).abs() < 1e-10, "{got} vs {want}");
        // Zero heading variance: heading is the constant 0, inside any box.
        let cov = Matrix3::new(0.5, 0.1, 0.0, 0.1, 0.4, 0.0, 0.0, 0.0, 0.0);
        let got = box_probability(&cov, &Vector3::new(0.5, 0.5, 0.01));
        let want = box2(
            0.5 / 0.5f64.sqrt(),
            0.5 / 0.4f64.sqrt(),
            0.1 / 0.2f64.sqrt(),
        );
        assert_eq!(got, want);
        // All-zero covariance: certainly inside.
        assert_eq!(
            box_probability(&Matrix3::zeros(), &Vector3::new(0.1, 0.1, 0.1)),
            1.0
        );
        // Near singular (rank deficient up to 1e-12).
        let v = Vector3::new(1.0, 0.5, -0.3);
        let w = Vector3::new(0.2, -1.0, 0.4);
        let cov = v * v.transpose() + w * w.transpose() + Matrix3::identity() * 1e-12;
        let got = box_probability(&cov, &Vector3::new(0.5, 0.5, 0.3));
        let slow = box_slow(&cov, &Vector3::new(0.5, 0.5, 0.3));
        assert!(
            got.is_finite() && (got - slow).abs() < 1e-8,
            "{got} vs {slow}"
        );
    }

    #[test]
    fn invalid_inputs_are_rejected() {
        let h = Vector3::new(0.5, 0.5, 0.5);
        let mut bad = Matrix3::identity();
        bad[(0, 0)] = f64::NAN;
        assert!(box_probability(&bad, &h).is_nan());
        assert!(matches!(
            try_box_probability(&Matrix3::identity(), &Vector3::new(-1.0, 0.5, 0.5)),
            Err(StatsError::NegativeHalfWidth { axis: 0, .. })
        ));
        let not_psd = Matrix3::new(1.0, 0.9, -0.9, 0.9, 1.0, 0.9, -0.9, 0.9, 1.0);
        assert!(matches!(
            try_box_probability(&not_psd, &h),
            Err(StatsError::NotCovariance { .. })
        ));
        assert_eq!(
            box_probability(&Matrix3::identity(), &Vector3::new(0.0, 1.0, 1.0)),
            0.0
        );
    }

    #[test]
    fn bivariate_obeys_reflection_and_symmetry_identities() {
        // Phi2(x, y; r) + Phi2(x, -y; -r) = Phi(x) and Phi2(x, y; r) = Phi2(y, x; r),
        // across both integration branches (|r| below and above 0.925).
        let pts = [-3.0, -1.2, -0.3, 0.0, 0.4, 1.5, 2.7];
        for r in [
            -0.999, -0.95, -0.93, -0.9, -0.5, 0.0, 0.5, 0.9, 0.93, 0.95, 0.999,
        ] {
            for &x in &pts {
                for &y in &pts {
                    let a = bivariate_normal_cdf(x, y, r);
                    let b = normal_cdf(x) - bivariate_normal_cdf(x, -y, -r);
                    assert!((a - b).abs() < 1e-15, "reflection x={x} y={y} r={r}");
                    assert!((a - bivariate_normal_cdf(y, x, r)).abs() < 1e-15, "swap");
                }
            }
        }
    }

    /// Integral of `f` over [a, b] in `panels` equal panels, each adaptive, to a tolerance
    /// relative to a first fixed-rule estimate of the whole: keeps relative precision for
    /// integrands of any magnitude (tail references).
    fn integrate_relative(f: &mut impl FnMut(f64) -> f64, a: f64, b: f64, panels: usize) -> f64 {
        let w = (b - a) / panels as f64;
        let rough: f64 = (0..panels)
            .map(|k| gauss_legendre(16).integrate(a + w * k as f64, a + w * (k + 1) as f64, f))
            .sum();
        let tol = 1e-15 * rough.abs() / panels as f64;
        (0..panels)
            .map(|k| {
                let lo = a + w * k as f64;
                adaptive(f, lo, lo + w, tol, 60)
            })
            .sum()
    }

    /// P(|Y| >= h) for Y ~ N(m, s^2), from the two tails (relative accuracy).
    fn cond_tail(h: f64, m: f64, s: f64) -> f64 {
        if s > 0.0 {
            normal_cdf(-(h - m) / s) + normal_cdf(-(h + m) / s)
        } else if m.abs() >= h {
            1.0
        } else {
            0.0
        }
    }

    /// Slow tail reference for the outside probability, independent of the Plackett path:
    /// P(|X0| >= h0) + P(|X0| < h0, |X1| >= h1) + P(|X0| < h0, |X1| < h1, |X2| >= h2), each
    /// a (nested) integral of conditional tails, which keep relative precision. `dims` = 2
    /// ignores the third coordinate.
    fn outside_slow(cov: &Matrix3<f64>, h: &Vector3<f64>, dims: usize) -> f64 {
        let s0 = cov[(0, 0)].sqrt();
        let first = libm::erfc(h[0] / s0 * FRAC_1_SQRT_2);
        // X1 | X0 = x: mean b1 x, variance v1.
        let b1 = cov[(1, 0)] / cov[(0, 0)];
        let v1 = cov[(1, 1)] - cov[(1, 0)] * b1;
        let f0 = |x: f64| pdf(x / s0) / s0;
        let mut second_f = |x: f64| f0(x) * cond_tail(h[1], b1 * x, v1.max(0.0).sqrt());
        let second = integrate_relative(&mut second_f, -h[0], h[0], 64);
        if dims == 2 {
            return first + second;
        }
        // X2 | X0, X1: regression on both.
        let s01 = nalgebra::Matrix2::new(cov[(0, 0)], cov[(0, 1)], cov[(1, 0)], cov[(1, 1)]);
        let c2 = nalgebra::Vector2::new(cov[(2, 0)], cov[(2, 1)]);
        let inv = s01.try_inverse().expect("invertible position block");
        let beta = inv * c2;
        let v2 = (cov[(2, 2)] - c2.dot(&beta)).max(0.0);
        let mut third_f = |x0: f64| {
            let mut inner = |x1: f64| {
                let m1 = b1 * x0;
                let d1 = pdf((x1 - m1) / v1.sqrt()) / v1.sqrt();
                d1 * cond_tail(h[2], beta[0] * x0 + beta[1] * x1, v2.sqrt())
            };
            f0(x0) * integrate_relative(&mut inner, -h[1], h[1], 24)
        };
        let third = integrate_relative(&mut third_f, -h[0], h[0], 24);
        first + second + third
    }

    #[test]
    fn outside_probability_of_a_diagonal_gaussian_keeps_relative_precision_to_1e_300() {
        for z in [0.05, 0.5, 1.0, 2.0, 4.0, 8.0, 12.0, 20.0, 30.0, 36.0, 37.0] {
            for (a, b) in [(1.0, 1.0), (1.3, 0.8), (1.0, 50.0)] {
                let sd = Vector3::new(1.0, 1.0 / a, 1.0 / b);
                let cov = Matrix3::from_diagonal(&sd.component_mul(&sd));
                let h = Vector3::new(z, z, z);
                let t: Vec<f64> = (0..3)
                    .map(|i| libm::erfc(z / sd[i] * FRAC_1_SQRT_2))
                    .collect();
                // 1 - prod(1 - t_i), expanded so nothing cancels.
                let want = t[0] + (1.0 - t[0]) * (t[1] + (1.0 - t[1]) * t[2]);
                let got = box_outside_probability(&cov, &h);
                assert!(want > 1e-300 || z > 30.0);
                assert!(
                    (got - want).abs() <= 1e-14 * want,
                    "z={z} a={a} b={b}: {got:e} vs {want:e}"
                );
            }
        }
    }

    #[test]
    fn outside_probability_is_one_minus_the_box_probability_where_that_has_digits() {
        for cov in test_covariances() {
            for h in [
                Vector3::new(0.5, 0.5, 6.0),
                Vector3::new(0.5, 0.5, 0.3),
                Vector3::new(1.5, 0.2, 0.8),
                Vector3::new(0.05, 0.05, 0.05),
                Vector3::new(3.0, 2.0, 1.0),
            ] {
                let q = box_outside_probability(&cov, &h);
                let p = box_probability(&cov, &h);
                assert!((0.0..=1.0).contains(&q));
                assert!(
                    (q - (1.0 - p)).abs() < 1e-12,
                    "{q} vs 1 - {p} for {cov} {h}"
                );
            }
        }
    }

    #[test]
    fn outside_probability_matches_the_slow_tail_reference_from_1e_2_to_1e_300() {
        use rand::RngExt;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut worst: f64 = 0.0;
        let mut smallest: f64 = 1.0;
        for case in 0..24 {
            // A random correlation structure and standard deviations from cm to m.
            let a = Matrix3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let a: Matrix3<f64> = a;
            let corr_like = a * a.transpose() + Matrix3::identity() * 0.2;
            let d = Vector3::from_fn(|_, _| 10f64.powf(rng.random_range(-1.5..0.5)));
            let scale = Matrix3::from_diagonal(&d.map(|v| v / 1.0));
            let s = corr_like.diagonal().map(|v| 1.0 / v.sqrt());
            let cov =
                scale * Matrix3::from_diagonal(&s) * corr_like * Matrix3::from_diagonal(&s) * scale;
            let z = [1.0, 3.0, 6.0, 10.0, 15.0, 22.0, 30.0, 36.0][case % 8];
            // 2-D cases (heading dropped: the planner's usual case) and 3-D cases.
            let three = case % 2 == 1 && z <= 15.0;
            // One coordinate at z, the others wider (their tails are smaller).
            let at_z = rng.random_range(0..if three { 3 } else { 2 });
            let zs = Vector3::from_fn(|i, _| {
                if i == at_z {
                    z
                } else {
                    z * rng.random_range(1.0..1.6)
                }
            });
            let mut h = Vector3::from_fn(|i, _| zs[i] * cov[(i, i)].sqrt());
            if !three {
                h[2] = f64::INFINITY;
            }
            let got = box_outside_probability(&cov, &h);
            let want = outside_slow(&cov, &h, if three { 3 } else { 2 });
            assert!(want > 0.0 && got > 0.0, "case {case}: {got:e} vs {want:e}");
            let rel = (got - want).abs() / want;
            worst = worst.max(rel);
            smallest = smallest.min(want);
            assert!(
                rel < 1e-9,
                "case {case} z={z}: {got:e} vs {want:e} (rel {rel:e}) {cov} {h}"
            );
        }
        assert!(
            smallest < 1e-250,
            "the cases reach deep tails: {smallest:e}"
        );
        eprintln!("worst relative error {worst:e}, smallest probability {smallest:e}");
    }

    #[test]
    fn outside_probability_matches_monte_carlo() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let cov = Matrix3::new(0.3, 0.12, -0.05, 0.12, 0.2, 0.08, -0.05, 0.08, 0.1);
        let h = Vector3::new(1.0, 0.9, 0.7);
        let l = cov.cholesky().expect("spd").l();
        let n = 200_000;
        let mut outside = 0usize;
        for _ in 0..n {
            let z = Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let x: Vector3<f64> = l * z;
            if (0..3).any(|i| x[i].abs() >= h[i]) {
                outside += 1;
            }
        }
        let q = box_outside_probability(&cov, &h);
        let mc = outside as f64 / n as f64;
        let sigma = (q * (1.0 - q) / n as f64).sqrt();
        assert!(
            (mc - q).abs() < 4.0 * sigma,
            "mc {mc} vs {q} (sigma {sigma})"
        );
    }

    #[test]
    fn outside_probability_edge_cases() {
        let h = Vector3::new(0.5, 0.5, 6.0);
        assert_eq!(box_outside_probability(&Matrix3::zeros(), &h), 0.0);
        assert_eq!(
            box_outside_probability(&Matrix3::identity(), &Vector3::new(0.0, 1.0, 1.0)),
            1.0
        );
        // Far beyond 1e-300: underflows to 0, never negative.
        let tiny = Matrix3::identity() * 1e-6;
        assert_eq!(box_outside_probability(&tiny, &h), 0.0);
        let mut bad = Matrix3::identity();
        bad[(1, 1)] = f64::NAN;
        assert!(box_outside_probability(&bad, &h).is_nan());
        assert!(matches!(
            try_box_outside_probability(&Matrix3::identity(), &Vector3::new(0.5, -1.0, 0.5)),
            Err(StatsError::NegativeHalfWidth { axis: 1, .. })
        ));
        // A strongly correlated singular 2-D case: x1 = x0, so outside = P(|x0| >= min h).
        let cov = Matrix3::new(1e-3, 1e-3, 0.0, 1e-3, 1e-3, 0.0, 0.0, 0.0, 1e-4);
        let got = box_outside_probability(&cov, &Vector3::new(0.5, 0.6, 6.0));
        let want = libm::erfc(0.5 / 1e-3f64.sqrt() * FRAC_1_SQRT_2);
        assert!((got - want).abs() <= 1e-9 * want, "{got:e} vs {want:e}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

        /// Random covariances (from well conditioned to rank-deficient plus 1e-9 I, scales from
        /// centimetres to metres) and random boxes: the Plackett box integral agrees with the
        /// independent nested integral.
        #[test]
        fn box_matches_slow_integral_on_random_covariances(seed in proptest::prelude::any::<u64>()) {
            use rand::RngExt;
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let a = Matrix3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let a: Matrix3<f64> = a;
            let mut cov = a * a.transpose();
            if rng.random_bool(0.3) {
                // Rank 2 plus a tiny ridge: near singular.
                let v = a.column(0).into_owned();
                let w = a.column(1).into_owned();
                cov = v * v.transpose() + w * w.transpose() + Matrix3::identity() * 1e-9;
            }
            let scale = 10f64.powf(rng.random_range(-1.5..0.5));
            let cov = cov * scale;
            let h = Vector3::from_fn(|_, _| 10f64.powf(rng.random_range(-1.5..0.8)));
            let got = box_probability(&cov, &h);
            let slow = box_slow(&cov, &h);
            proptest::prop_assert!((got - slow).abs() < 1e-10, "{} vs {} for {} {}", got, slow, cov, h);
        }
    }
}
