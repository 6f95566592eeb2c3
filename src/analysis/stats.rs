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

/// A paired difference `d_i = a_i - b_i` summarised: mean with a percentile bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairedDifference {
    /// Pairs.
    pub n: usize,
    /// Mean of the differences.
    pub mean: f64,
    /// Lower end of the two-sided 95 % interval (equivalently the one-sided 97.5 % bound).
    pub lower95: f64,
    /// Upper end of the two-sided 95 % interval.
    pub upper95: f64,
    /// One-sided 95 % upper bound.
    pub upper_one_sided95: f64,
    /// Share of the resampled means at or below 0: the one-sided bootstrap p-value of "the
    /// mean is above 0".
    pub p_not_above_zero: f64,
}

/// Resamples of [`paired_bootstrap`]: enough that the interval's ends move by well under 1 % of
/// its width between seeds.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// The mean of `diffs` with percentile bootstrap intervals ([`BOOTSTRAP_RESAMPLES`] resamples
/// of the pairs with replacement, a fixed seed, so a report repeats exactly). `None` with
/// fewer than 2 finite differences.
pub fn paired_bootstrap(diffs: &[f64]) -> Option<PairedDifference> {
    use rand::{RngExt, SeedableRng};
    let d: Vec<f64> = diffs.iter().copied().filter(|v| v.is_finite()).collect();
    let n = d.len();
    if n < 2 {
        return None;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
    let mut means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| (0..n).map(|_| d[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    Some(PairedDifference {
        n,
        mean: d.iter().sum::<f64>() / n as f64,
        lower95: percentile_sorted(&means, 0.025),
        upper95: percentile_sorted(&means, 0.975),
        upper_one_sided95: percentile_sorted(&means, 0.95),
        p_not_above_zero: means.iter().filter(|m| **m <= 0.0).count() as f64
            / BOOTSTRAP_RESAMPLES as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paired_bootstrap_brackets_the_mean_and_shrinks_with_n() {
        let d: Vec<f64> = (0..40).map(|i| (i % 7) as f64 - 3.0 + 0.5).collect();
        let p = paired_bootstrap(&d).unwrap();
        assert!((p.mean - 0.5).abs() < 0.2, "{p:?}");
        assert!(
            p.lower95 < p.mean && p.mean < p.upper_one_sided95 && p.upper_one_sided95 < p.upper95
        );
        let many: Vec<f64> = d.iter().cycle().take(400).copied().collect();
        let q = paired_bootstrap(&many).unwrap();
        assert!(
            q.upper95 - q.lower95 < 0.5 * (p.upper95 - p.lower95),
            "{p:?} {q:?}"
        );
        assert_eq!(
            paired_bootstrap(&d),
            paired_bootstrap(&d),
            "seeded: repeats"
        );
        assert!(paired_bootstrap(&[1.0]).is_none());
    }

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
