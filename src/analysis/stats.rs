//! Summary statistics of an error sample: mean, standard deviation, RMSE, max |e|, 95th
//! percentile of |e|.

use serde::{Deserialize, Serialize};

/// Statistics of a sample of signed errors (metres).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Number of values.
    pub n: usize,
    /// Mean of the signed values.
    pub mean: f64,
    /// Sample standard deviation (n - 1 in the denominator; 0 for n = 1).
    pub std: f64,
    /// Root mean square.
    pub rmse: f64,
    /// Largest absolute value.
    pub max_abs: f64,
    /// 95th percentile of the absolute values (linear interpolation between order statistics,
    /// numpy's default).
    pub p95_abs: f64,
}

impl ErrorStats {
    /// Statistics of `values`; `None` if empty or if any value is not finite.
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let n = values.len();
        let nf = n as f64;
        let mean = values.iter().sum::<f64>() / nf;
        let var = if n > 1 {
            values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (nf - 1.0)
        } else {
            0.0
        };
        let rmse = (values.iter().map(|v| v * v).sum::<f64>() / nf).sqrt();
        let mut abs: Vec<f64> = values.iter().map(|v| v.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let max_abs = abs.last().copied().unwrap_or(0.0);
        Some(Self {
            n,
            mean,
            std: var.sqrt(),
            rmse,
            max_abs,
            p95_abs: percentile_sorted(&abs, 0.95),
        })
    }
}

/// The `q` quantile (0..=1) of ascending `sorted` values, linear interpolation between order
/// statistics at rank `q (n - 1)`. `NaN` when empty.
pub fn percentile_sorted(sorted: &[f64], q: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let rank = q.clamp(0.0, 1.0) * (n - 1) as f64;
    let lo = rank.floor() as usize;
    let hi = rank.ceil() as usize;
    let (Some(a), Some(b)) = (sorted.get(lo), sorted.get(hi)) else {
        return f64::NAN;
    };
    a + (b - a) * (rank - lo as f64)
}

/// Mean and sample standard deviation of `values` (`(NaN, NaN)` if empty; std 0 for one value).
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    ErrorStats::of(values).map_or((f64::NAN, f64::NAN), |s| (s.mean, s.std))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_match_hand_computed_values() {
        let s = ErrorStats::of(&[1.0, -2.0, 3.0, -4.0]).unwrap();
        assert_eq!(s.n, 4);
        assert!((s.mean - (-0.5)).abs() < 1e-15);
        // sum of squared deviations: 2.25 + 2.25 + 12.25 + 12.25 = 29; / 3
        assert!((s.std - (29.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((s.rmse - (30.0f64 / 4.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.max_abs, 4.0);
        // |e| sorted 1 2 3 4, rank 0.95 * 3 = 2.85 -> 3 + 0.85 = 3.85 (numpy.percentile)
        assert!((s.p95_abs - 3.85).abs() < 1e-12);
    }

    #[test]
    fn a_constant_offset_has_zero_spread_and_rmse_equal_to_it() {
        let s = ErrorStats::of(&[0.3; 11]).unwrap();
        assert!((s.mean - 0.3).abs() < 1e-15);
        assert!(s.std < 1e-15);
        assert!((s.rmse - 0.3).abs() < 1e-15);
        assert!((s.p95_abs - 0.3).abs() < 1e-15);
    }

    #[test]
    fn empty_and_non_finite_samples_have_no_statistics() {
        assert!(ErrorStats::of(&[]).is_none());
        assert!(ErrorStats::of(&[1.0, f64::NAN]).is_none());
        assert_eq!(ErrorStats::of(&[2.0]).unwrap().std, 0.0);
        assert!(percentile_sorted(&[], 0.5).is_nan());
    }

    #[test]
    fn percentile_of_a_uniform_grid_is_linear() {
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        assert!((percentile_sorted(&v, 0.95) - 95.0).abs() < 1e-12);
        assert!((percentile_sorted(&v, 0.0) - 0.0).abs() < 1e-12);
        assert!((percentile_sorted(&v, 1.0) - 100.0).abs() < 1e-12);
    }
}
