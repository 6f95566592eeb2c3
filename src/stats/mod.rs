//! Probability routines the planner needs: normal CDFs in one to three dimensions, the
//! box-probability uncertainty metric, and weighted sampling without replacement.
//!
//! What flows in: covariances (3x3, robot-frame tangent coordinates) and box half-widths, or
//! log-weights of candidates. What flows out: probabilities and chosen indices. Pure functions;
//! the only state is the Gauss-Legendre node tables, computed once.

mod normal;
mod quadrature;
mod sampling;

pub use normal::{
    StatsError, bivariate_normal_cdf, box_outside_probability, box_probability, normal_cdf,
    trivariate_normal_cdf, try_box_outside_probability, try_box_probability,
    try_trivariate_normal_cdf,
};
pub use sampling::sample_without_replacement;
