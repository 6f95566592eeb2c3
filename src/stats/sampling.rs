//! Weighted sampling without replacement (Efraimidis-Spirakis), used by BRULE to keep K of the
//! mixture components an edge creates.

use rand::Rng;

/// Draws `k` distinct indices of `log_weights` with probability proportional to the weights,
/// without replacement (Efraimidis & Spirakis 2006, "Weighted random sampling with a
/// reservoir").
///
/// Keys are computed in log space: the classic key `u^(1/w)`, equivalently `ln(u)/w` with
/// `w = exp(logw - max)`, is replaced by the monotone transform
/// `(logw - max) - ln(-ln u)` (a Gumbel perturbation), which orders the candidates identically
/// but never underflows, so even weights e^-1000 below the largest keep their correct,
/// tiny chance.
///
/// Returns the chosen indices in decreasing key order (the order a sequential weighted draw
/// would pick them). If `k` is at least the number of candidates with a positive weight, every
/// such index is returned in increasing order, without using the generator (so `k >= n`
/// returns `0..n` when no weight is zero). Indices whose log-weight is `-inf` or NaN are never
/// chosen. A log-weight of `+inf` beats every finite one (ties between several `+inf` are broken
/// uniformly).
pub fn sample_without_replacement(log_weights: &[f64], k: usize, rng: &mut dyn Rng) -> Vec<usize> {
    let candidates = log_weights
        .iter()
        .filter(|w| !w.is_nan() && **w != f64::NEG_INFINITY)
        .count();
    if k >= candidates {
        return (0..log_weights.len())
            .filter(|&i| {
                log_weights
                    .get(i)
                    .is_some_and(|w| !w.is_nan() && *w != f64::NEG_INFINITY)
            })
            .collect();
    }
    if k == 0 {
        return Vec::new();
    }
    let max = log_weights
        .iter()
        .copied()
        .filter(|w| w.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    // Key = (tier, value): +inf weights form the top tier; within a tier, larger value wins.
    // The value is kept as the integer that `f64::total_cmp` compares (its bits with the
    // magnitude flipped for negatives), so each comparison is one integer compare with the
    // same outcome as `total_cmp` on the float: the sorts below do exactly what they would
    // do on the floats, ties included.
    let total_order = |x: f64| {
        let bits = x.to_bits() as i64;
        bits ^ (((bits >> 63) as u64) >> 1) as i64
    };
    let mut keyed: Vec<(bool, i64, usize)> = Vec::with_capacity(candidates);
    keyed.extend(
        log_weights
            .iter()
            .enumerate()
            .filter(|(_, w)| !w.is_nan() && **w != f64::NEG_INFINITY)
            .map(|(i, &w)| {
                // u uniform on the open interval (0, 1); -ln(-ln u) is a standard Gumbel variate.
                let u = ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64);
                let gumbel = -(-u.ln()).ln();
                if w == f64::INFINITY {
                    (true, total_order(gumbel), i)
                } else {
                    (false, total_order((w - max) + gumbel), i)
                }
            }),
    );
    let by_key_desc =
        |a: &(bool, i64, usize), b: &(bool, i64, usize)| b.0.cmp(&a.0).then(b.1.cmp(&a.1));
    keyed.select_nth_unstable_by(k - 1, by_key_desc);
    keyed.truncate(k);
    keyed.sort_unstable_by(by_key_desc);
    keyed.into_iter().map(|(_, _, i)| i).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Exact inclusion probability of each index in a k = 2 weighted draw without replacement.
    fn inclusion_k2(w: &[f64]) -> Vec<f64> {
        let total: f64 = w.iter().sum();
        (0..w.len())
            .map(|i| {
                let first = w[i] / total;
                let second: f64 = (0..w.len())
                    .filter(|&j| j != i)
                    .map(|j| w[j] / total * w[i] / (total - w[j]))
                    .sum();
                first + second
            })
            .collect()
    }

    fn inclusion_counts(log_w: &[f64], k: usize, draws: usize, seed: u64) -> Vec<usize> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut counts = vec![0; log_w.len()];
        for _ in 0..draws {
            let chosen = sample_without_replacement(log_w, k, &mut rng);
            assert_eq!(chosen.len(), k);
            let mut sorted = chosen.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), k, "indices must be distinct");
            for i in chosen {
                counts[i] += 1;
            }
        }
        counts
    }

    #[test]
    fn heavier_weights_are_included_more_often_and_exactly_as_often_as_they_should() {
        let w = [1.0, 2.0, 3.0, 4.0, 5.0];
        let log_w: Vec<f64> = w.iter().map(|x: &f64| x.ln()).collect();
        let draws = 100_000;
        let counts = inclusion_counts(&log_w, 2, draws, 5);
        assert!(counts.windows(2).all(|c| c[0] < c[1]), "{counts:?}");
        for (c, p) in counts.iter().zip(inclusion_k2(&w)) {
            let sd = (p * (1.0 - p) / draws as f64).sqrt();
            let freq = *c as f64 / draws as f64;
            assert!((freq - p).abs() < 4.5 * sd, "{freq} vs {p}");
        }
        // The reference test's log-weights -2..2 give strictly increasing counts too.
        let counts = inclusion_counts(&[-2.0, -1.0, 0.0, 1.0, 2.0], 2, draws, 6);
        assert!(counts.windows(2).all(|c| c[0] < c[1]), "{counts:?}");
    }

    #[test]
    fn k_at_least_n_returns_everything_in_order() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let log_w = [0.3, -5.0, 2.0];
        assert_eq!(
            sample_without_replacement(&log_w, 3, &mut rng),
            vec![0, 1, 2]
        );
        assert_eq!(
            sample_without_replacement(&log_w, 10, &mut rng),
            vec![0, 1, 2]
        );
        assert!(sample_without_replacement(&log_w, 0, &mut rng).is_empty());
        assert!(sample_without_replacement(&[], 2, &mut rng).is_empty());
    }

    #[test]
    fn impossible_candidates_are_never_chosen() {
        let log_w = [f64::NEG_INFINITY, 0.0, f64::NAN, -1.0, f64::NEG_INFINITY];
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..1000 {
            let c = sample_without_replacement(&log_w, 1, &mut rng);
            assert!(c == vec![1] || c == vec![3]);
        }
        assert_eq!(sample_without_replacement(&log_w, 4, &mut rng), vec![1, 3]);
    }

    #[test]
    fn tiny_weights_keep_their_relative_chances() {
        // e^-750 underflows to 0 as a plain weight; the log keys still rank 1:3 correctly.
        let log_w = [0.0, -750.0, -750.0 + 3f64.ln()];
        let draws = 20_000;
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut third = 0;
        for _ in 0..draws {
            let c = sample_without_replacement(&log_w, 2, &mut rng);
            assert_eq!(c.first(), Some(&0));
            if c.get(1) == Some(&2) {
                third += 1;
            }
        }
        let freq = third as f64 / draws as f64;
        let sd = (0.75f64 * 0.25 / draws as f64).sqrt();
        assert!((freq - 0.75).abs() < 4.5 * sd, "{freq}");
    }
}
