//! TEMPORARY stand-ins for `crate::stats` (owned by helper `lepd`) until it lands in main;
//! same signatures. Delete after merging.
#![allow(dead_code)]

use nalgebra::{Matrix3, Vector3};

fn normal_cdf(x: f64) -> f64 {
    0.5 * statrs::function::erf::erfc(-x / std::f64::consts::SQRT_2)
}

fn gl_nodes() -> ([f64; 20], [f64; 20]) {
    // Gauss-Legendre on [-1, 1] by Newton iteration on P_20.
    let n = 20;
    let mut x = [0.0; 20];
    let mut w = [0.0; 20];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (mut p1, mut p2) = (1.0, 0.0);
            for j in 0..n {
                let p3 = p2;
                p2 = p1;
                p1 = ((2 * j + 1) as f64 * z * p2 - j as f64 * p3) / (j + 1) as f64;
            }
            let pp = n as f64 * (z * p1 - p2) / (z * z - 1.0);
            let z1 = z;
            z = z1 - p1 / pp;
            if (z - z1).abs() < 1e-15 {
                x[i] = z;
                w[i] = 2.0 / ((1.0 - z * z) * pp * pp);
                break;
            }
        }
    }
    (x, w)
}

/// P(|x_i| < h_i) for x ~ N(0, cov), by nested composite Gauss-Legendre (slow, accurate
/// enough for a stand-in).
pub fn box_probability(cov: &Matrix3<f64>, half_widths: &Vector3<f64>) -> f64 {
    let Some(l) = cov.cholesky().map(|c| c.l()) else {
        return f64::NAN;
    };
    let (gx, gw) = gl_nodes();
    let panels = 4;
    // x0 = l00 u0; x1 = l10 u0 + l11 u1; x2 = l20 u0 + l21 u1 + l22 u2
    let integrate = |lo: f64, hi: f64, f: &dyn Fn(f64) -> f64| -> f64 {
        let mut s = 0.0;
        let h = (hi - lo) / panels as f64;
        for p in 0..panels {
            let a = lo + h * p as f64;
            for k in 0..20 {
                let t = a + 0.5 * h * (gx[k] + 1.0);
                s += 0.5 * h * gw[k] * f(t);
            }
        }
        s
    };
    let phi = |u: f64| (-0.5 * u * u).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let h = half_widths;
    let u0max = (h.x / l[(0, 0)]).min(9.0);
    integrate(-u0max, u0max, &|u0| {
        let lo1 = ((-h.y - l[(1, 0)] * u0) / l[(1, 1)]).max(-9.0);
        let hi1 = ((h.y - l[(1, 0)] * u0) / l[(1, 1)]).min(9.0);
        if hi1 <= lo1 {
            return 0.0;
        }
        phi(u0)
            * integrate(lo1, hi1, &|u1| {
                let c = l[(2, 0)] * u0 + l[(2, 1)] * u1;
                phi(u1) * (normal_cdf((h.z - c) / l[(2, 2)]) - normal_cdf((-h.z - c) / l[(2, 2)]))
            })
    })
}

/// Efraimidis-Spirakis with log keys.
pub fn sample_without_replacement(
    log_weights: &[f64],
    k: usize,
    rng: &mut dyn rand::Rng,
) -> Vec<usize> {
    use rand::RngExt;
    if k >= log_weights.len() {
        return (0..log_weights.len()).collect();
    }
    let max = log_weights
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let mut keys: Vec<(f64, usize)> = log_weights
        .iter()
        .enumerate()
        .map(|(i, &lw)| {
            let w = (lw - max).exp();
            let u: f64 = rng.random::<f64>();
            (
                if w > 0.0 {
                    u.ln() / w
                } else {
                    f64::NEG_INFINITY
                },
                i,
            )
        })
        .collect();
    keys.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<usize> = keys.into_iter().take(k).map(|x| x.1).collect();
    out.sort_unstable();
    out
}

/// Test-only LEPD: an explicit joint table over a few members (stands in for
/// `crate::lepd::Table` until it lands).
#[cfg(test)]
#[derive(Debug, Clone)]
pub(crate) struct TableLepd {
    pub members: crate::lepd::LandmarkSet,
    pub rows: Vec<(crate::lepd::LandmarkSet, f64)>,
}

#[cfg(test)]
impl TableLepd {
    /// Independent members with the given presence probabilities.
    pub fn independent(ps: &[(usize, f64)]) -> Self {
        let members: crate::lepd::LandmarkSet = ps.iter().map(|x| x.0).collect();
        let n = ps.len();
        let rows = (0..1u64 << n)
            .map(|bits| {
                let mut set = crate::lepd::LandmarkSet::new();
                let mut p = 1.0;
                for (j, &(l, pl)) in ps.iter().enumerate() {
                    if bits >> j & 1 == 1 {
                        set.insert(l);
                        p *= pl;
                    } else {
                        p *= 1.0 - pl;
                    }
                }
                (set, p)
            })
            .collect();
        Self { members, rows }
    }

    /// Exactly one member present.
    pub fn mutex(members: &[usize]) -> Self {
        let n = members.len() as f64;
        Self {
            members: members.iter().copied().collect(),
            rows: members
                .iter()
                .map(|&m| ([m].into_iter().collect(), 1.0 / n))
                .collect(),
        }
    }
}

#[cfg(test)]
impl crate::lepd::Lepd for TableLepd {
    fn members(&self) -> &crate::lepd::LandmarkSet {
        &self.members
    }
    fn log_prob(&self, a: &crate::lepd::Assignment) -> f64 {
        if !a.absent().is_subset(&self.members) {
            return f64::NEG_INFINITY;
        }
        let dec = a.decided().intersection(&self.members);
        let want = a.present().intersection(&dec);
        self.rows
            .iter()
            .filter(|(s, _)| s.intersection(&dec) == want)
            .map(|r| r.1)
            .sum::<f64>()
            .ln()
    }
    fn log_marginals(
        &self,
        subset: &crate::lepd::LandmarkSet,
    ) -> Vec<(crate::lepd::Assignment, f64)> {
        let s = subset.intersection(&self.members);
        let mut out: Vec<(crate::lepd::Assignment, f64)> = Vec::new();
        for (set, _) in &self.rows {
            let a = crate::lepd::Assignment::from_sets(s.clone(), set);
            if !out.iter().any(|x| x.0 == a) {
                let lp = self.log_prob(&a);
                out.push((a, lp));
            }
        }
        out
    }
    fn sample(&self, rng: &mut dyn rand::Rng) -> crate::lepd::LandmarkSet {
        use rand::RngExt;
        let mut u: f64 = rng.random();
        for (s, p) in &self.rows {
            u -= p;
            if u < 0.0 {
                return s.clone();
            }
        }
        self.rows.last().map(|r| r.0.clone()).unwrap_or_default()
    }
    fn conditioned(
        &self,
        a: &crate::lepd::Assignment,
    ) -> Result<std::sync::Arc<dyn crate::lepd::Lepd>, crate::lepd::LepdError> {
        let dec = a.decided().intersection(&self.members);
        let want = a.present().intersection(&dec);
        let rows: Vec<_> = self
            .rows
            .iter()
            .filter(|(s, _)| s.intersection(&dec) == want)
            .cloned()
            .collect();
        let z: f64 = rows.iter().map(|r| r.1).sum();
        if z <= 0.0 {
            return Err(crate::lepd::LepdError::ImpossibleCondition);
        }
        Ok(std::sync::Arc::new(Self {
            members: self.members.clone(),
            rows: rows.into_iter().map(|(s, p)| (s, p / z)).collect(),
        }))
    }
}
