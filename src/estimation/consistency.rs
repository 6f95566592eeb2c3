//! Is the noise model right for this robot? On a real robot there is no truth to compute the
//! NEES against, but every range/bearing update has an innovation `nu` and its predicted
//! covariance `S`: for a filter whose model fits, the normalised innovation squared
//! `NIS = nu^T S^-1 nu` is chi-square with 2 degrees of freedom (mean 2). The mean of a window
//! of `n` such values is `chi2(2n) / n`; outside its two-sided 95 % interval the model does not
//! fit (above: the filter is overconfident, its noise too small; below: too cautious).
//!
//! Windows are disjoint (each update counts once), and the verdict turns to "does not fit" only
//! when [`CONSECUTIVE_WINDOWS`] windows in a row lie outside on the same side: one window in 20
//! lies outside by chance, so a per-window alarm would cry wolf every few minutes on a robot
//! whose model is right (measured: 3 to 19 flips per 140 s simulated run with a sliding window);
//! two in a row happen by chance about once in 1,600 windows. One window inside clears it.
//!
//! In: each update's NIS. Out: the last window's mean, its interval and the verdict, for the
//! `/diagnostics` entry `estimator/consistency` and an event when the verdict changes.

use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Updates per window by default: an interval about +-25 % wide around 2 (a 5x odometry drift
/// lies far outside it), filled in about 30 s by the simulated Spot on the Killian route.
pub const DEFAULT_NIS_WINDOW: usize = 50;

/// Fewest updates per window accepted (a smaller window says nothing).
pub const MIN_NIS_SAMPLES: usize = 30;

/// Windows in a row outside the interval, on the same side, before the model is judged not to
/// fit.
pub const CONSECUTIVE_WINDOWS: usize = 2;

/// The words every "does not fit" verdict carries (for a log's `/diagnostics` level).
pub const MISFIT_WORDS: &str = "the noise model does not fit this robot";

/// What the window says about the noise model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NisVerdict {
    /// No window completed yet.
    Unknown,
    /// The last window lies outside its interval, the one before did not: judged on the next.
    Suspect,
    /// The window's mean lies in its 95 % interval.
    Consistent,
    /// Above it: innovations larger than the filter predicts (noise model too small).
    Overconfident,
    /// Below it: innovations smaller than predicted (noise model too large).
    Underconfident,
}

/// The window's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NisStatus {
    /// Updates in the window.
    pub samples: usize,
    /// Their mean NIS (2 when consistent).
    pub mean: f64,
    /// The two-sided 95 % interval of that mean for a consistent filter.
    pub lower: f64,
    /// Upper end of the interval.
    pub upper: f64,
    /// What it says.
    pub verdict: NisVerdict,
}

impl std::fmt::Display for NisStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self.verdict {
            NisVerdict::Unknown => "too few updates to judge",
            NisVerdict::Suspect => "this window lies outside its interval; judged on the next",
            NisVerdict::Consistent => "the noise model fits",
            NisVerdict::Overconfident => {
                "the noise model does not fit this robot: innovations larger than predicted \
                 (model noise too small)"
            }
            NisVerdict::Underconfident => {
                "the noise model does not fit this robot: innovations smaller than predicted \
                 (model noise too large)"
            }
        };
        write!(
            f,
            "NIS mean {:.2} over the last {} updates, 95 % interval [{:.2}, {:.2}]: {what}",
            self.mean, self.samples, self.lower, self.upper
        )
    }
}

/// The two-sided `1 - alpha` interval of the mean of `n` chi-square(`dof`) values.
pub fn mean_chi_square_interval(dof: f64, n: usize, alpha: f64) -> Option<(f64, f64)> {
    if n == 0 || !(alpha > 0.0 && alpha < 1.0) {
        return None;
    }
    let k = dof * n as f64;
    let chi = ChiSquared::new(k).ok()?;
    Some((
        chi.inverse_cdf(alpha / 2.0) / n as f64,
        chi.inverse_cdf(1.0 - alpha / 2.0) / n as f64,
    ))
}

/// Disjoint windows of `window` NIS values and the verdict on them (see the module doc).
#[derive(Clone, Debug)]
pub struct NisMonitor {
    window: usize,
    bounds: (f64, f64),
    sum: f64,
    count: usize,
    last: Option<NisStatus>,
    /// The side of the interval the recent windows fell on, and how many in a row.
    streak: (NisVerdict, usize),
    verdict: NisVerdict,
}

impl NisMonitor {
    /// A monitor over windows of `window` updates (at least [`MIN_NIS_SAMPLES`]).
    pub fn new(window: usize) -> Self {
        let window = window.max(MIN_NIS_SAMPLES);
        Self {
            window,
            bounds: mean_chi_square_interval(2.0, window, 0.05).unwrap_or((f64::NAN, f64::NAN)),
            sum: 0.0,
            count: 0,
            last: None,
            streak: (NisVerdict::Unknown, 0),
            verdict: NisVerdict::Unknown,
        }
    }

    /// Adds one update's NIS (non-finite or negative values are skipped). Returns true when a
    /// window completed and the verdict changed.
    pub fn push(&mut self, nis: f64) -> bool {
        if !nis.is_finite() || nis < 0.0 {
            return false;
        }
        self.sum += nis;
        self.count += 1;
        if self.count < self.window {
            return false;
        }
        let mean = self.sum / self.count as f64;
        let (lower, upper) = self.bounds;
        let side = if mean > upper {
            NisVerdict::Overconfident
        } else if mean < lower {
            NisVerdict::Underconfident
        } else {
            NisVerdict::Consistent
        };
        self.streak = if side == self.streak.0 {
            (side, self.streak.1 + 1)
        } else {
            (side, 1)
        };
        let before = self.verdict;
        if side == NisVerdict::Consistent {
            self.verdict = NisVerdict::Consistent;
        } else if self.streak.1 >= CONSECUTIVE_WINDOWS {
            self.verdict = side;
        } else if !matches!(
            self.verdict,
            NisVerdict::Overconfident | NisVerdict::Underconfident
        ) {
            self.verdict = NisVerdict::Suspect;
        }
        self.last = Some(NisStatus {
            samples: self.count,
            mean,
            lower,
            upper,
            verdict: self.verdict,
        });
        self.sum = 0.0;
        self.count = 0;
        self.verdict != before
    }

    /// The last completed window with the verdict; before one completes, the updates so far
    /// (verdict unknown).
    pub fn status(&self) -> NisStatus {
        if let Some(s) = self.last {
            return s;
        }
        let (lower, upper) =
            mean_chi_square_interval(2.0, self.count.max(1), 0.05).unwrap_or((f64::NAN, f64::NAN));
        NisStatus {
            samples: self.count,
            mean: if self.count == 0 {
                f64::NAN
            } else {
                self.sum / self.count as f64
            },
            lower,
            upper,
            verdict: NisVerdict::Unknown,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{ChiSquared as ChiSq, Distribution};

    #[test]
    fn the_interval_is_the_chi_square_quantile_of_the_sum() {
        let (lo, hi) = mean_chi_square_interval(2.0, 1, 0.05).unwrap();
        // chi2(2) quantiles: -2 ln(1 - p).
        assert!((lo - (-2.0 * (1.0f64 - 0.025).ln())).abs() < 1e-9);
        assert!((hi - (-2.0 * 0.025f64.ln())).abs() < 1e-9);
        let (lo, hi) = mean_chi_square_interval(2.0, 100, 0.05).unwrap();
        assert!(lo > 1.5 && lo < 2.0 && hi > 2.0 && hi < 2.6, "{lo} {hi}");
    }

    #[test]
    fn a_consistent_stream_stays_inside_and_an_inflated_one_warns() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let chi = ChiSq::new(2.0).unwrap();
        let w = DEFAULT_NIS_WINDOW;
        let mut m = NisMonitor::new(w);
        assert_eq!(m.status().verdict, NisVerdict::Unknown);
        let mut alarms = 0;
        for _ in 0..200 * w {
            m.push(chi.sample(&mut rng));
            alarms += usize::from(matches!(
                m.status().verdict,
                NisVerdict::Overconfident | NisVerdict::Underconfident
            ));
        }
        assert_eq!(m.status().verdict, NisVerdict::Consistent);
        // 200 windows: two in a row outside by chance about once in 1,600.
        assert!(alarms <= w, "{alarms} updates under an alarm");
        // Innovations 1.3x larger than predicted (variance 1.69x): one window is not enough,
        // two are.
        let changed: Vec<bool> = (0..2 * w)
            .map(|_| m.push(1.69 * chi.sample(&mut rng)))
            .collect();
        assert_ne!(m.status().verdict, NisVerdict::Consistent);
        assert!(changed[w - 1], "one window outside: suspect");
        assert!(changed[2 * w - 1], "two: does not fit");
        let s = m.status();
        assert_eq!(s.verdict, NisVerdict::Overconfident, "{s}");
        assert!(s.to_string().contains(MISFIT_WORDS), "{s}");
        // A window inside clears it; too small an innovation twice is the other side.
        for _ in 0..w {
            m.push(chi.sample(&mut rng));
        }
        assert_eq!(m.status().verdict, NisVerdict::Consistent);
        for _ in 0..2 * w {
            m.push(0.3 * chi.sample(&mut rng));
        }
        assert_eq!(m.status().verdict, NisVerdict::Underconfident);
        assert!(!m.push(f64::NAN));
    }
}
