//! One-step transfer functions as 6x6 scattering matrices of 3x3 blocks, composed with the
//! Redheffer star product (Prentice & Roy's BRM; docs/REFERENCE.md, Edges, covariance form).
//!
//! In: process Jacobians/noises and measurement informations. Out: one [`Scattering`] per
//! edge, applied to any start covariance in constant time.

use nalgebra::Matrix3;

type M3 = Matrix3<f64>;

/// A scattering matrix `[[a, b], [c, d]]` of 3x3 blocks (stack only, `Copy`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scattering {
    /// Top-left block.
    pub a: M3,
    /// Top-right block.
    pub b: M3,
    /// Bottom-left block.
    pub c: M3,
    /// Bottom-right block.
    pub d: M3,
}

/// `(I - x)^-1`, or NaN everywhere if singular (detected by [`Scattering::is_finite`]).
fn inv_i_minus(x: &M3) -> M3 {
    (M3::identity() - x)
        .try_inverse()
        .unwrap_or_else(|| M3::from_element(f64::NAN))
}

impl Scattering {
    /// The neutral element of the star product.
    pub fn identity() -> Self {
        Self {
            a: M3::identity(),
            b: M3::zeros(),
            c: M3::zeros(),
            d: M3::identity(),
        }
    }

    /// A process step `[[F, Q], [0, F^T]]`: maps `Sigma` to `F Sigma F^T + Q`.
    pub fn process(f: &M3, q: &M3) -> Self {
        Self {
            a: *f,
            b: *q,
            c: M3::zeros(),
            d: f.transpose(),
        }
    }

    /// A measurement step `[[I, 0], [-M, I]]` with information `M = H^T R^-1 H`: maps
    /// `Sigma` to `(Sigma^-1 + M)^-1`.
    pub fn measurement(information: &M3) -> Self {
        Self {
            a: M3::identity(),
            b: M3::zeros(),
            c: -information,
            d: M3::identity(),
        }
    }

    /// The Redheffer star product `self ⋆ next`: apply `self`, then `next`.
    ///
    /// With `self = [[A, B], [C, D]]` and `next = [[W, X], [Y, Z]]`:
    /// `[[W (I - B Y)^-1 A, X + W (I - B Y)^-1 B Z], [C + D (I - Y B)^-1 Y A, D (I - Y B)^-1 Z]]`.
    /// For covariance-form blocks (`B`, `-Y` positive semidefinite) the inverses always exist;
    /// otherwise a singular coupling gives NaN blocks.
    pub fn star(&self, next: &Self) -> Self {
        let by = inv_i_minus(&(self.b * next.c));
        let yb = inv_i_minus(&(next.c * self.b));
        let w_by = next.a * by;
        let d_yb = self.d * yb;
        Self {
            a: w_by * self.a,
            b: next.b + w_by * self.b * next.d,
            c: self.c + d_yb * next.c * self.a,
            d: d_yb * next.d,
        }
    }

    /// `self ⋆ process(f, q)` without the general inverses (the process block's lower-left is
    /// zero): `[[F A, Q + F B F^T], [C, D F^T]]`. Equal to `self.star(&Scattering::process(f, q))`.
    pub fn then_process(&self, f: &M3, q: &M3) -> Self {
        Self {
            a: f * self.a,
            b: q + f * self.b * f.transpose(),
            c: self.c,
            d: self.d * f.transpose(),
        }
    }

    /// `self ⋆ measurement(m)` with one 3x3 inverse: with `G = (I + B M)^-1`,
    /// `[[G A, G B], [C - D G^T M A, D G^T]]` (using `(I + M B)^-1 = G^T` for symmetric `B`
    /// and `M`, which holds for every covariance-form transform built from process and
    /// measurement steps). Equal to `self.star(&Scattering::measurement(m))` for those.
    pub fn then_measurement(&self, information: &M3) -> Self {
        let g = (M3::identity() + self.b * information)
            .try_inverse()
            .unwrap_or_else(|| M3::from_element(f64::NAN));
        let gt = g.transpose();
        let d_gt = self.d * gt;
        let gb = g * self.b;
        Self {
            a: g * self.a,
            b: (gb + gb.transpose()) * 0.5,
            c: self.c - d_gt * information * self.a,
            d: d_gt,
        }
    }

    /// The covariance after this transform from `sigma`: the top-right block of
    /// `[[I, Sigma], [0, I]] ⋆ self`, i.e. `X + W (I - Sigma Y)^-1 Sigma Z`. Symmetrised.
    pub fn apply(&self, sigma: &M3) -> M3 {
        let s = self.b + self.a * inv_i_minus(&(sigma * self.c)) * sigma * self.d;
        (s + s.transpose()) * 0.5
    }

    /// Whether every entry is finite.
    pub fn is_finite(&self) -> bool {
        [self.a, self.b, self.c, self.d]
            .iter()
            .all(|m| m.iter().all(|v| v.is_finite()))
    }

    /// The largest absolute entry difference to `other` (for tests).
    pub fn max_abs_diff(&self, other: &Self) -> f64 {
        [
            self.a - other.a,
            self.b - other.b,
            self.c - other.c,
            self.d - other.d,
        ]
        .iter()
        .map(|m| m.amax())
        .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn spd(v: [f64; 6], eps: f64) -> M3 {
        let l = M3::new(v[0], 0.0, 0.0, v[1], v[2], 0.0, v[3], v[4], v[5]);
        l * l.transpose() + M3::identity() * eps
    }

    fn rot(th: f64, tx: f64, ty: f64) -> M3 {
        let (s, c) = th.sin_cos();
        M3::new(c, -s, ty, s, c, -tx, 0.0, 0.0, 1.0)
    }

    fn arb_step() -> impl Strategy<Value = Scattering> {
        (
            prop::array::uniform6(-1.0..1.0f64),
            prop::array::uniform6(-3.0..3.0f64),
            (-3.0..3.0f64, -2.0..2.0f64, -2.0..2.0f64),
            any::<bool>(),
        )
            .prop_map(|(q, m, (th, x, y), is_process)| {
                if is_process {
                    Scattering::process(&rot(th, x, y), &spd(q, 1e-6))
                } else {
                    Scattering::measurement(&spd(m, 0.0))
                }
            })
    }

    proptest! {
        #[test]
        fn specialised_steps_equal_the_general_star(
            steps in prop::collection::vec(arb_step(), 0..6),
            q in prop::array::uniform6(-1.0..1.0f64),
            m in prop::array::uniform6(-3.0..3.0f64),
            (th, x, y) in (-3.0..3.0f64, -2.0..2.0f64, -2.0..2.0f64),
        ) {
            let acc = steps.iter().fold(Scattering::identity(), |a, s| a.star(s));
            let (f, q, m) = (rot(th, x, y), spd(q, 1e-6), spd(m, 0.0));
            let p1 = acc.then_process(&f, &q);
            let p2 = acc.star(&Scattering::process(&f, &q));
            let scale = 1.0 + p2.a.amax().max(p2.b.amax()).max(p2.c.amax()).max(p2.d.amax());
            prop_assert!(p1.max_abs_diff(&p2) < 1e-12 * scale);
            let m1 = acc.then_measurement(&m);
            let m2 = acc.star(&Scattering::measurement(&m));
            let scale = 1.0 + m2.a.amax().max(m2.b.amax()).max(m2.c.amax()).max(m2.d.amax());
            prop_assert!(m1.max_abs_diff(&m2) < 1e-9 * scale, "{}", m1.max_abs_diff(&m2));
        }

        #[test]
        fn star_is_associative(a in arb_step(), b in arb_step(), c in arb_step()) {
            let left = a.star(&b).star(&c);
            let right = a.star(&b.star(&c));
            let scale = 1.0 + left.a.amax().max(left.b.amax()).max(left.c.amax()).max(left.d.amax());
            prop_assert!(left.max_abs_diff(&right) < 1e-9 * scale);
        }

        #[test]
        fn identity_is_neutral(a in arb_step()) {
            let i = Scattering::identity();
            prop_assert!(i.star(&a).max_abs_diff(&a) < 1e-12);
            prop_assert!(a.star(&i).max_abs_diff(&a) < 1e-12);
        }

        #[test]
        fn process_block_gives_f_sigma_ft_plus_q(
            s in prop::array::uniform6(-1.0..1.0f64),
            q in prop::array::uniform6(-1.0..1.0f64),
            (th, x, y) in (-3.0..3.0f64, -2.0..2.0f64, -2.0..2.0f64),
        ) {
            let sigma = spd(s, 1e-3);
            let q = spd(q, 1e-6);
            let f = rot(th, x, y);
            let out = Scattering::process(&f, &q).apply(&sigma);
            let expect = f * sigma * f.transpose() + q;
            prop_assert!((out - expect).amax() < 1e-12 * (1.0 + expect.amax()));
        }

        #[test]
        fn measurement_block_gives_information_update(
            s in prop::array::uniform6(-1.0..1.0f64),
            m in prop::array::uniform6(-3.0..3.0f64),
        ) {
            let sigma = spd(s, 1e-2);
            let m = spd(m, 0.0);
            let out = Scattering::measurement(&m).apply(&sigma);
            let expect = (sigma.try_inverse().unwrap() + m).try_inverse().unwrap();
            prop_assert!((out - expect).amax() < 1e-9 * (1.0 + expect.amax()));
        }

        #[test]
        fn composed_transform_equals_stepwise_application(
            steps in prop::collection::vec(arb_step(), 1..12),
            s in prop::array::uniform6(-1.0..1.0f64),
        ) {
            let sigma0 = spd(s, 1e-2);
            let mut sigma = sigma0;
            let mut acc = Scattering::identity();
            for st in &steps {
                sigma = st.apply(&sigma);
                acc = acc.star(st);
            }
            let once = acc.apply(&sigma0);
            prop_assert!((once - sigma).amax() < 1e-8 * (1.0 + sigma.amax()));
        }
    }
}
