//! Tests of every LEPD against closed forms and brute-force enumeration.

use std::sync::Arc;

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::*;

fn set(ix: &[usize]) -> LandmarkSet {
    ix.iter().copied().collect()
}

fn assign(pairs: &[(usize, bool)]) -> Assignment {
    let mut a = Assignment::new();
    for &(i, p) in pairs {
        a.set(i, p);
    }
    a
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// All full assignments over `members` with their exact probability under `lepd`.
fn joint(lepd: &dyn Lepd) -> Vec<(Assignment, f64)> {
    let members: Vec<_> = lepd.members().iter().collect();
    let mut out = Vec::new();
    for_each_pattern(&members, &mut |a| {
        out.push((a.clone(), lepd.log_prob(a).exp()))
    });
    out
}

/// P(partial) by summing the joint over its completions (non-members: absent impossible).
fn brute_prob(joint: &[(Assignment, f64)], members: &LandmarkSet, q: &Assignment) -> f64 {
    if q.has_absent_outside(members) {
        return 0.0;
    }
    joint
        .iter()
        .filter(|(x, _)| x.is_consistent_with(q))
        .map(|(_, p)| p)
        .sum()
}

// ---------------------------------------------------------------- closed forms

#[test]
fn latent_matches_closed_forms() {
    // The reference test's numbers: p_present (reference sense) = 0.25, so p_no = 0.75.
    let (p_no, p) = (0.75, 0.1);
    let lat = Latent::new(set(&[0, 1, 2]), p_no, p).expect("valid");
    let lp = |pairs: &[(usize, bool)]| lat.log_prob(&assign(pairs)).exp();
    let p000 = lp(&[(0, false), (1, false), (2, false)]);
    assert!(close(p000, p_no + (1.0 - p_no) * 0.9f64.powi(3), 1e-15));
    let p111 = lp(&[(0, true), (1, true), (2, true)]);
    assert!(close(p111, (1.0 - p_no) * p.powi(3), 1e-15));
    for i in 0..3 {
        assert!(close(lp(&[(i, true)]), (1.0 - p_no) * p, 1e-15));
        assert!(close(lp(&[(i, false)]), p_no + (1.0 - p_no) * 0.9, 1e-15));
    }
    // Symmetry: any permutation of a pattern has the same probability.
    let a = lp(&[(0, true), (1, false), (2, false)]);
    let b = lp(&[(0, false), (1, false), (2, true)]);
    assert!(close(a, b, 1e-16));
    // Two of three decided.
    assert!(close(
        lp(&[(0, false), (2, false)]),
        p_no + (1.0 - p_no) * 0.81,
        1e-15
    ));
    assert!(close(
        lp(&[(0, true), (2, false)]),
        (1.0 - p_no) * p * 0.9,
        1e-15
    ));
    let total: f64 = joint(&lat).iter().map(|(_, p)| p).sum();
    assert!(close(total, 1.0, 1e-14));
}

#[test]
fn latent_with_no_chance_of_loss_is_independent() {
    let lat = Latent::new(set(&[3, 4]), 0.0, 0.3).expect("valid");
    let ind = Independent::new(vec![(3, 0.3), (4, 0.3)]).expect("valid");
    for (a, p) in joint(&ind) {
        assert!(close(lat.log_prob(&a).exp(), p, 1e-15));
    }
}

#[test]
fn mutex_matches_closed_forms() {
    let n: f64 = 4.0;
    let m = Mutex::new(set(&[1, 2, 5, 7])).expect("valid");
    let lp = |pairs: &[(usize, bool)]| m.log_prob(&assign(pairs));
    assert_eq!(
        lp(&[(1, false), (2, false), (5, false), (7, false)]),
        f64::NEG_INFINITY
    );
    assert_eq!(lp(&[(1, true), (2, true)]), f64::NEG_INFINITY);
    assert!(close(lp(&[(5, true)]), (1.0 / n).ln(), 1e-15));
    assert!(close(
        lp(&[(1, false), (5, true), (7, false)]),
        (1.0 / n).ln(),
        1e-15
    ));
    assert!(close(lp(&[(2, false)]), ((n - 1.0) / n).ln(), 1e-15));
    assert!(close(lp(&[(2, false), (7, false)]), 0.5f64.ln(), 1e-15));
    let marg = m.log_marginals(&set(&[1, 7, 9]));
    assert_eq!(marg.len(), 3);
    let none = marg
        .iter()
        .find(|(a, _)| a.present().is_empty())
        .expect("all-absent pattern");
    assert!(close(none.1.exp(), 0.5, 1e-15));
    assert!(Mutex::new(LandmarkSet::new()).is_err());
}

#[test]
fn independent_and_table_match_closed_forms() {
    let ind = Independent::new(vec![(0, 0.2), (3, 0.9), (4, 1.0)]).expect("valid");
    let lp = |pairs: &[(usize, bool)]| ind.log_prob(&assign(pairs)).exp();
    assert!(close(lp(&[(0, true), (3, false)]), 0.2 * 0.1, 1e-15));
    assert_eq!(lp(&[(4, false)]), 0.0);
    assert!(Independent::new(vec![(0, 1.5)]).is_err());
    assert!(Independent::new(vec![(0, f64::NAN)]).is_err());
    assert_eq!(
        Independent::new(vec![(2, 0.5), (2, 0.5)]).err(),
        Some(LepdError::DuplicateMember(2))
    );

    let t = Table::new(
        set(&[2, 6, 9]),
        vec![(set(&[2, 6]), 0.5), (set(&[]), 0.2), (set(&[9]), 0.3)],
    )
    .expect("valid");
    let lp = |pairs: &[(usize, bool)]| t.log_prob(&assign(pairs)).exp();
    assert!(close(lp(&[(2, true)]), 0.5, 1e-15));
    assert!(close(lp(&[(6, false)]), 0.5, 1e-15));
    assert!(close(lp(&[(9, false), (2, false)]), 0.2, 1e-15));
    assert_eq!(lp(&[(2, true), (9, true)]), 0.0);
    assert!(matches!(
        Table::new(set(&[1]), vec![(set(&[1]), 0.5)]),
        Err(LepdError::BadTable(_))
    ));
    assert!(matches!(
        Table::new(set(&[1]), vec![(set(&[2]), 1.0)]),
        Err(LepdError::BadTable(_))
    ));
    assert!(Table::new(LandmarkSet::full(21), vec![(LandmarkSet::new(), 1.0)]).is_err());
}

#[test]
fn non_members_are_always_present() {
    let parts: Vec<Arc<dyn Lepd>> = vec![
        Arc::new(Independent::new(vec![(0, 0.5)]).expect("valid")),
        Arc::new(Latent::new(set(&[1]), 0.5, 0.5).expect("valid")),
        Arc::new(Mutex::new(set(&[2, 3])).expect("valid")),
        Arc::new(Table::new(set(&[4]), vec![(set(&[4]), 1.0)]).expect("valid")),
    ];
    for part in &parts {
        let outside = 50;
        let base = part.log_prob(&Assignment::new());
        assert!(close(base, 0.0, 1e-15));
        assert_eq!(
            part.log_prob(&assign(&[(outside, false)])),
            f64::NEG_INFINITY
        );
        assert!(close(
            part.log_prob(&assign(&[(outside, true)])),
            0.0,
            1e-15
        ));
    }
    let empty = Product::new(vec![]).expect("empty product");
    assert!(empty.members().is_empty());
    assert_eq!(empty.log_prob(&assign(&[(3, true)])), 0.0);
    assert_eq!(empty.log_prob(&assign(&[(3, false)])), f64::NEG_INFINITY);
    assert_eq!(
        empty.log_marginals(&set(&[1, 2])),
        vec![(Assignment::new(), 0.0)]
    );
}

#[test]
fn product_rejects_overlapping_groups() {
    let a: Arc<dyn Lepd> = Arc::new(Mutex::new(set(&[1, 2, 3])).expect("valid"));
    let b: Arc<dyn Lepd> = Arc::new(Latent::new(set(&[3, 4]), 0.1, 0.9).expect("valid"));
    assert_eq!(
        Product::new(vec![a, b]).err(),
        Some(LepdError::OverlappingGroups(3))
    );
}

#[test]
fn more_than_64_members_work() {
    let big = LandmarkSet::full(130);
    let lat = Latent::new(big.clone(), 0.2, 0.7).expect("valid");
    let a = assign(&[(0, true), (70, true), (129, false)]);
    let want = 0.8 * 0.7 * 0.7 * 0.3;
    assert!(close(lat.log_prob(&a).exp(), want, 1e-15));
    let none = assign(&[(64, false), (65, false), (100, false)]);
    assert!(close(
        lat.log_prob(&none).exp(),
        0.2 + 0.8 * 0.3f64.powi(3),
        1e-15
    ));
    let m = Mutex::new(big.clone()).expect("valid");
    assert!(close(
        m.log_prob(&assign(&[(128, true)])).exp(),
        1.0 / 130.0,
        1e-15
    ));
    let marg = m.log_marginals(&set(&[3, 99, 129]));
    let sum: f64 = marg.iter().map(|(_, lp)| lp.exp()).sum();
    assert!(close(sum, 1.0, 1e-14));
    let ind = Independent::new((60..200).map(|i| (i, 0.5)).collect()).expect("valid");
    assert!(close(
        ind.log_prob(&assign(&[(199, true), (61, false)])).exp(),
        0.25,
        1e-15
    ));
    // Conditioning a 130-member latent group on an absence far beyond 64.
    let c = lat.conditioned(&assign(&[(120, false)])).expect("possible");
    let post = c.log_prob(&assign(&[(5, true)])).exp();
    let p_none = 0.2 / (0.2 + 0.8 * 0.3);
    assert!(close(post, (1.0 - p_none) * 0.7, 1e-14), "{post}");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let s = c.sample(&mut rng);
    assert!(!s.contains(120) && s.max().is_none_or(|x| x < 130));
}

// ---------------------------------------------------------------- random LEPDs

/// A random LEPD over landmarks 0..n (some left out = always present), with every kind in it.
fn random_lepd(seed: u64, n: usize) -> Arc<dyn Lepd> {
    use rand::RngExt;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut parts: Vec<Arc<dyn Lepd>> = Vec::new();
    let mut next = 0;
    while next < n {
        let size = rng.random_range(1..=3usize).min(n - next);
        let group: Vec<usize> = (next..next + size).collect();
        next += size;
        let prob = |rng: &mut ChaCha8Rng| -> f64 {
            match rng.random_range(0..6u8) {
                0 => 0.0,
                1 => 1.0,
                _ => rng.random::<f64>(),
            }
        };
        let part: Arc<dyn Lepd> = match rng.random_range(0..6u8) {
            0 => continue, // always present
            1 => Arc::new(
                Independent::new(group.iter().map(|&i| (i, prob(&mut rng))).collect())
                    .expect("valid"),
            ),
            2 => Arc::new(Latent::new(set(&group), prob(&mut rng), prob(&mut rng)).expect("valid")),
            3 => Arc::new(Mutex::new(set(&group)).expect("valid")),
            4 => {
                let mut rows = Vec::new();
                for_each_pattern(&group, &mut |a| {
                    if rng.random_bool(0.6) {
                        rows.push((a.present().clone(), rng.random::<f64>() + 0.01));
                    }
                });
                if rows.is_empty() {
                    rows.push((LandmarkSet::new(), 1.0));
                }
                let total: f64 = rows.iter().map(|(_, p)| p).sum();
                let rows = rows.into_iter().map(|(s, p)| (s, p / total)).collect();
                Arc::new(Table::new(set(&group), rows).expect("valid"))
            }
            _ => {
                // A generic conditioned wrapper around a latent group, on a possible event.
                let base: Arc<dyn Lepd> = Arc::new(
                    Latent::new(set(&group), rng.random::<f64>(), rng.random::<f64>())
                        .expect("valid"),
                );
                let mut on = Assignment::new();
                if let Some(&first) = group.first() {
                    on.set(first, rng.random_bool(0.5));
                }
                Arc::new(Conditioned::new(base, on).expect("positive probability"))
            }
        };
        parts.push(part);
    }
    Arc::new(Product::new(parts).expect("disjoint"))
}

/// A random partial assignment over 0..n+1 (one beyond the landmarks, a non-member).
fn random_assignment(seed: u64, n: usize) -> Assignment {
    use rand::RngExt;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9);
    let mut a = Assignment::new();
    for i in 0..=n {
        match rng.random_range(0..3u8) {
            0 => a.set(i, true),
            1 => a.set(i, false),
            _ => {}
        }
    }
    a
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn full_assignments_sum_to_one(seed in any::<u64>(), n in 1usize..8) {
        let lepd = random_lepd(seed, n);
        let total: f64 = joint(lepd.as_ref()).iter().map(|(_, p)| p).sum();
        prop_assert!(close(total, 1.0, 1e-12), "total {}", total);
    }

    #[test]
    fn partial_probability_is_sum_over_completions(seed in any::<u64>(), n in 1usize..8) {
        let lepd = random_lepd(seed, n);
        let j = joint(lepd.as_ref());
        for k in 0..6 {
            let q = random_assignment(seed.wrapping_add(k), n);
            let want = brute_prob(&j, lepd.members(), &q);
            let got = lepd.log_prob(&q).exp();
            prop_assert!(close(got, want, 1e-12), "{:?}: {} vs {}", q, got, want);
        }
    }

    #[test]
    fn marginals_match_enumeration(seed in any::<u64>(), n in 1usize..8, mask in any::<u16>()) {
        let lepd = random_lepd(seed, n);
        let j = joint(lepd.as_ref());
        let subset: LandmarkSet = (0..=n).filter(|i| mask & (1 << i) != 0).collect();
        let marg = lepd.log_marginals(&subset);
        let within = subset.intersection(lepd.members());
        let mut total = 0.0;
        for (a, lp) in &marg {
            prop_assert_eq!(a.decided(), &within);
            let want = brute_prob(&j, lepd.members(), a);
            prop_assert!(close(lp.exp(), want, 1e-12), "{:?}: {} vs {}", a, lp.exp(), want);
            total += lp.exp();
        }
        prop_assert!(close(total, 1.0, 1e-12), "marginals sum to {}", total);
        // No possible pattern is missing: distinct patterns, total mass 1 (checked above).
        let distinct: std::collections::HashSet<_> = marg.iter().map(|(a, _)| a.clone()).collect();
        prop_assert_eq!(distinct.len(), marg.len());
    }

    #[test]
    fn conditioning_is_exact_bayes(seed in any::<u64>(), n in 1usize..8) {
        let lepd = random_lepd(seed, n);
        let j = joint(lepd.as_ref());
        let on = random_assignment(seed.wrapping_mul(31), n);
        let p_on = brute_prob(&j, lepd.members(), &on);
        match lepd.conditioned(&on) {
            Err(LepdError::ImpossibleCondition) => prop_assert!(p_on < 1e-300),
            Err(e) => prop_assert!(false, "unexpected error {:?}", e),
            Ok(c) => {
                prop_assert!(p_on > 0.0);
                prop_assert_eq!(c.members(), lepd.members());
                let generic = Conditioned::new(Arc::clone(&lepd), on.clone()).expect("possible");
                for k in 0..6 {
                    let q = random_assignment(seed.wrapping_add(100 + k), n);
                    let want = match q.merged(&on) {
                        Some(both) => brute_prob(&j, lepd.members(), &both) / p_on,
                        None => 0.0,
                    };
                    let want = if q.has_absent_outside(lepd.members()) { 0.0 } else { want };
                    let got = c.log_prob(&q).exp();
                    prop_assert!(close(got, want, 1e-11), "specialised {:?}: {} vs {}", q, got, want);
                    let got = generic.log_prob(&q).exp();
                    prop_assert!(close(got, want, 1e-11), "generic {:?}: {} vs {}", q, got, want);
                }
                // Conditioning twice equals conditioning once on the union.
                let more = random_assignment(seed.wrapping_add(7), n);
                if let (Some(both), Ok(twice)) = (more.merged(&on), c.conditioned(&more)) {
                    let once = lepd.conditioned(&both).expect("possible when twice is");
                    for (x, _) in joint(lepd.as_ref()) {
                        prop_assert!(close(twice.log_prob(&x).exp(), once.log_prob(&x).exp(), 1e-11));
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------- sampling

/// Sample frequencies of each member and of one pair match the exact marginals within
/// 4.5 binomial standard deviations.
fn check_sample_frequencies(lepd: &dyn Lepd, seed: u64) {
    let n_samples = 20_000;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let members: Vec<_> = lepd.members().iter().collect();
    let mut counts = vec![0usize; members.len()];
    let mut pair = 0usize;
    for _ in 0..n_samples {
        let s = lepd.sample(&mut rng);
        assert!(s.is_subset(lepd.members()));
        for (c, &i) in counts.iter_mut().zip(&members) {
            if s.contains(i) {
                *c += 1;
            }
        }
        if let [a, b, ..] = members[..]
            && s.contains(a)
            && s.contains(b)
        {
            pair += 1;
        }
    }
    let check = |count: usize, p: f64, what: &str| {
        let freq = count as f64 / n_samples as f64;
        let sd = (p * (1.0 - p) / n_samples as f64).sqrt();
        assert!(
            (freq - p).abs() <= 4.5 * sd + 1e-12,
            "{what}: frequency {freq} vs exact {p} (sd {sd}) in {lepd:?}"
        );
    };
    for (c, &i) in counts.iter().zip(&members) {
        check(*c, lepd.log_prob(&assign(&[(i, true)])).exp(), "marginal");
    }
    if let [a, b, ..] = members[..] {
        check(
            pair,
            lepd.log_prob(&assign(&[(a, true), (b, true)])).exp(),
            "pair",
        );
    }
}

#[test]
fn sample_frequencies_match_exact_marginals() {
    let latent: Arc<dyn Lepd> = Arc::new(Latent::new(set(&[0, 1, 2]), 0.75, 0.6).expect("valid"));
    let kinds: Vec<Arc<dyn Lepd>> = vec![
        Arc::new(Independent::new(vec![(0, 0.3), (1, 0.8), (2, 1.0)]).expect("valid")),
        Arc::clone(&latent),
        Arc::new(Mutex::new(set(&[4, 5, 6])).expect("valid")),
        Arc::new(
            Table::new(
                set(&[0, 1]),
                vec![(set(&[0, 1]), 0.4), (set(&[1]), 0.25), (set(&[]), 0.35)],
            )
            .expect("valid"),
        ),
        // Exact Bayes under absent-only conditioning (the reference keeps P(z) unchanged).
        latent
            .conditioned(&assign(&[(2, false)]))
            .expect("possible"),
        Arc::new(Conditioned::new(Arc::clone(&latent), assign(&[(2, false)])).expect("possible")),
        Arc::new(Conditioned::new(Arc::clone(&latent), assign(&[(0, true)])).expect("possible")),
        random_lepd(42, 6),
    ];
    for (k, lepd) in kinds.iter().enumerate() {
        check_sample_frequencies(lepd.as_ref(), 1000 + k as u64);
    }
}

#[test]
fn latent_conditioned_on_absence_is_exact_bayes() {
    let (p_no, p) = (0.75, 0.1);
    let lat = Latent::new(set(&[0, 1, 2]), p_no, p).expect("valid");
    let c = lat.conditioned(&assign(&[(0, false)])).expect("possible");
    let p_none_post = p_no / (p_no + (1.0 - p_no) * (1.0 - p));
    let got = c.log_prob(&assign(&[(1, true)])).exp();
    assert!(close(got, (1.0 - p_none_post) * p, 1e-15));
    // The reference's conditioned-absent sampling would give (1 - p_no) * p instead.
    assert!((got - (1.0 - p_no) * p).abs() > 1e-4);
    let present = lat.conditioned(&assign(&[(0, true)])).expect("possible");
    assert_eq!(present.log_prob(&assign(&[(0, false)])), f64::NEG_INFINITY);
    assert!(close(
        present.log_prob(&assign(&[(1, true), (2, true)])).exp(),
        p * p,
        1e-15
    ));
}
