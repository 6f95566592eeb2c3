//! Noise calibration from run logs (`brule calibrate`): the maximum-likelihood fit of the robot
//! model's noise parameters, what every field user otherwise tunes by hand.
//!
//! - Odometry: each logged odometry increment against the reference's increment over the same
//!   interval (the simulator's truth, or on a real robot the RTS-smoothed offline re-estimate).
//!   Under the model the error `e = log(reference_inc^-1 odometry_inc)` (body frame, x
//!   forward, y left, theta CCW) is zero-mean Gaussian with variances
//!   `a^2 s + p^2 dt` (x), `c^2 s + p^2 dt` (y), `h^2 s + hs^2 dt` (theta) for arc length `s` (m)
//!   and duration `dt` (s): linear in the squared parameters, so the likelihood is maximised by
//!   iteratively reweighted least squares (weights `1 / v^2`, the fixed point of the score
//!   equations), with the parameters kept non-negative.
//! - Range/bearing: each detection's residual against the measurement predicted from the
//!   reference pose and the mapped tag position; the ML standard deviation of a zero-mean
//!   Gaussian is the residuals' RMS, with the chi-square interval.
//! - Without a reference (a real robot; `--against innovations`): every parameter at once, the
//!   values under which the logged range/bearing innovations are most likely (the prediction
//!   error decomposition of the filter's likelihood), each log replayed through the estimator.
//!   Heading noise is weakly observable this way when tags are seen often (measured: 12 demo
//!   logs pin along/cross-track, range and bearing within 15 %, heading per second within its
//!   interval, heading per metre not at all), and the fit says so.
//!
//! Each parameter gets a 95 % interval from the Fisher information (a fit at zero gets `[0,
//! upper bound]`). A parameter whose interval is wider than the value itself, or whose
//! information is singular (e.g. `p` when the robot
//! only ever drove at one speed, so time and distance are proportional), is reported as not
//! identifiable from these logs: the fit says so instead of inventing a number.
//!
//! In: [`RunLogData`]. Out: [`Calibration`], printable and writable as a `model:` section.

use std::fmt::Write as _;

use nalgebra::{DMatrix, DVector, Vector2};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use super::reestimate::{estimator_from_metadata, reestimate, reestimate_with};
use super::{AnalysisError, TrajectoryPoint};
use crate::geometry::{Pose2, arclength, exp, log, wrap_angle};
use crate::runlog::RunLogData;
use crate::types::Stamp;

/// What the odometry and the detections are compared with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CalibrationReference {
    /// The simulator's true pose (`/ground_truth` in simulated logs).
    Truth,
    /// The RTS-smoothed offline re-estimate, increment by increment. Biased: between tags the
    /// smoothed trajectory follows the odometry, so the odometry noise comes out far too small
    /// (measured: 10-50x on simulated logs); kept for the range/bearing residuals.
    Reference,
    /// No reference: the noise values that make the logged range/bearing innovations most
    /// likely, each log replayed through the estimator (gate off) under candidate values
    /// (Nelder-Mead on their logarithms). The method for a real robot's logs.
    Innovations,
}

/// One fitted standard-deviation parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamFit {
    /// The ML value (a standard deviation in the parameter's unit).
    pub value: f64,
    /// Two-sided 95 % interval.
    pub ci95: (f64, f64),
    /// False when these logs cannot pin it down (see the module doc).
    pub identifiable: bool,
}

impl ParamFit {
    fn text(&self) -> String {
        let core = format!(
            "{:.4e} [95 % CI {:.4e}, {:.4e}]",
            self.value, self.ci95.0, self.ci95.1
        );
        if self.identifiable {
            core
        } else {
            format!("{core} NOT IDENTIFIABLE from these logs")
        }
    }
}

/// The fitted model noise.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Logs used.
    pub logs: usize,
    /// What they were compared with.
    pub against: CalibrationReference,
    /// Odometry increments used.
    pub increments: usize,
    /// Detections used.
    pub detections: usize,
    /// `a`, m/sqrt(m).
    pub along_track_noise_m_per_sqrt_m: ParamFit,
    /// `c`, m/sqrt(m).
    pub cross_track_noise_m_per_sqrt_m: ParamFit,
    /// `p`, m/sqrt(s).
    pub position_noise_m_per_sqrt_s: ParamFit,
    /// `h`, rad/sqrt(m).
    pub heading_noise_rad_per_sqrt_m: ParamFit,
    /// `hs`, rad/sqrt(s).
    pub heading_noise_rad_per_sqrt_s: ParamFit,
    /// Range std, m (`None` without detections).
    pub range_noise_std_m: Option<ParamFit>,
    /// Bearing std, rad.
    pub bearing_noise_std_rad: Option<ParamFit>,
}

impl Calibration {
    /// Every parameter with its name, in `model:` order.
    pub fn params(&self) -> Vec<(&'static str, Option<ParamFit>)> {
        vec![
            (
                "odometry.along_track_noise_m_per_sqrt_m",
                Some(self.along_track_noise_m_per_sqrt_m),
            ),
            (
                "odometry.cross_track_noise_m_per_sqrt_m",
                Some(self.cross_track_noise_m_per_sqrt_m),
            ),
            (
                "odometry.position_noise_m_per_sqrt_s",
                Some(self.position_noise_m_per_sqrt_s),
            ),
            (
                "odometry.heading_noise_rad_per_sqrt_m",
                Some(self.heading_noise_rad_per_sqrt_m),
            ),
            (
                "odometry.heading_noise_rad_per_sqrt_s",
                Some(self.heading_noise_rad_per_sqrt_s),
            ),
            ("range_bearing.range_noise_std_m", self.range_noise_std_m),
            (
                "range_bearing.bearing_noise_std_rad",
                self.bearing_noise_std_rad,
            ),
        ]
    }

    /// The report printed by `brule calibrate`: every parameter with its interval.
    pub fn report(&self) -> String {
        let mut s = format!(
            "noise calibration: {} log(s) against the {}, {} odometry increments, {} \
             detections (maximum likelihood, 95 % intervals from {})\n",
            self.logs,
            match self.against {
                CalibrationReference::Truth => "simulator's truth",
                CalibrationReference::Reference => "smoothed re-estimate",
                CalibrationReference::Innovations => "innovations' likelihood",
            },
            self.increments,
            self.detections,
            match self.against {
                CalibrationReference::Innovations => {
                    "the likelihood's curvature along each parameter"
                }
                _ => "the Fisher information",
            }
        );
        for (name, p) in self.params() {
            let _ = writeln!(
                s,
                "  {name}: {}",
                p.map_or_else(|| "no data".to_string(), |p| p.text())
            );
        }
        s
    }

    /// A `model:` section's keys (the body of a file for a launch's `model.file`, or to paste
    /// under `model:`): every identifiable parameter; the others are left out, so the launch's
    /// preset keeps them, and say so in a comment.
    pub fn model_yaml(&self) -> String {
        let mut s = String::from(
            "# The robot model fitted by `brule calibrate` (keys of a launch config's `model:`\n\
             # section: use it as `model: {file: THIS_FILE}`, or paste it under `model:`).\n",
        );
        let _ = writeln!(
            s,
            "# {} log(s), {} odometry increments, {} detections.",
            self.logs, self.increments, self.detections
        );
        for section in ["odometry", "range_bearing"] {
            let _ = writeln!(s, "{section}:");
            for (name, p) in self.params() {
                let Some(key) = name.strip_prefix(&format!("{section}.")) else {
                    continue;
                };
                match p {
                    Some(p) if p.identifiable => {
                        let _ = writeln!(
                            s,
                            "  {key}: {:.6e}  # 95 % CI [{:.3e}, {:.3e}]",
                            p.value, p.ci95.0, p.ci95.1
                        );
                    }
                    Some(p) => {
                        let _ = writeln!(
                            s,
                            "  # {key}: not identifiable from these logs (fit {:.3e}, 95 % CI \
                             [{:.3e}, {:.3e}]); the preset's value stays",
                            p.value, p.ci95.0, p.ci95.1
                        );
                    }
                    None => {
                        let _ = writeln!(s, "  # {key}: no data; the preset's value stays");
                    }
                }
            }
        }
        s
    }
}

/// One odometry error with its arc length and duration.
#[derive(Clone, Copy, Debug)]
struct Increment {
    error: nalgebra::Vector3<f64>,
    s_m: f64,
    dt_s: f64,
}

/// Longest odometry interval used, s: a longer gap (a dropout) is not one increment.
const MAX_INCREMENT_S: f64 = 0.5;

/// Largest stamp difference at which a reference pose stands for an odometry or detection
/// stamp without interpolation, s.
const EXACT_S: f64 = 1e-3;

/// The reference pose at `stamp`: the sample within [`EXACT_S`], else the SE(2) interpolation
/// between the bracketing samples at most [`MAX_INCREMENT_S`] apart.
fn pose_at(reference: &[(Stamp, Pose2)], stamp: Stamp) -> Option<Pose2> {
    let i = reference.partition_point(|(t, _)| *t < stamp);
    if let Some((t, p)) = reference.get(i)
        && t.seconds_since(stamp).abs() <= EXACT_S
    {
        return Some(*p);
    }
    let (ta, a) = reference.get(i.checked_sub(1)?)?;
    if stamp.seconds_since(*ta).abs() <= EXACT_S {
        return Some(*a);
    }
    let (tb, b) = reference.get(i)?;
    let span = tb.seconds_since(*ta);
    if !(span > 0.0 && span <= MAX_INCREMENT_S) {
        return None;
    }
    let alpha = stamp.seconds_since(*ta) / span;
    Some(a * exp(&(log(&(a.inverse() * b)) * alpha)))
}

fn increments(data: &RunLogData, reference: &[(Stamp, Pose2)]) -> Vec<Increment> {
    let mut out = Vec::new();
    let finite = |p: &Pose2| {
        p.translation.vector.iter().all(|v| v.is_finite()) && p.rotation.angle().is_finite()
    };
    for w in data.odometry.windows(2) {
        let (a, b) = (&w[0].sample, &w[1].sample);
        let dt = b.stamp.seconds_since(a.stamp);
        if !(dt > 0.0
            && dt <= MAX_INCREMENT_S
            && finite(&a.odom_from_robot)
            && finite(&b.odom_from_robot))
        {
            continue;
        }
        let (Some(ra), Some(rb)) = (pose_at(reference, a.stamp), pose_at(reference, b.stamp))
        else {
            continue;
        };
        let odom_inc = a.odom_from_robot.inverse() * b.odom_from_robot;
        let ref_inc = ra.inverse() * rb;
        let error = log(&(ref_inc.inverse() * odom_inc));
        if error.iter().all(|v| v.is_finite()) {
            out.push(Increment {
                error,
                s_m: arclength(&ref_inc),
                dt_s: dt,
            });
        }
    }
    out
}

/// Residuals (range m, bearing rad) of every unmasked detection against the reference.
fn residuals(
    data: &RunLogData,
    reference: &[(Stamp, Pose2)],
) -> Result<Vec<Vector2<f64>>, AnalysisError> {
    let (_, prior) = estimator_from_metadata(data)?;
    let mut out = Vec::new();
    for d in &data.detections {
        let o = &d.observation;
        let Some(i) = prior.landmark_ids.iter().position(|id| *id == o.tag_id) else {
            continue;
        };
        let (Some(pose), Some(landmark)) = (pose_at(reference, o.stamp), prior.positions_m.get(i))
        else {
            continue;
        };
        let Some((z, _, _)) = crate::estimation::measurement_model(&pose, landmark) else {
            continue;
        };
        let r = Vector2::new(o.range_m - z.x, wrap_angle(o.bearing_rad - z.y));
        if r.iter().all(|v| v.is_finite()) {
            out.push(r);
        }
    }
    Ok(out)
}

/// Quantile `p` of chi-square with `k` degrees of freedom.
fn chi2_quantile(k: f64, p: f64) -> f64 {
    ChiSquared::new(k).map_or(f64::NAN, |c| c.inverse_cdf(p))
}

/// The ML standard deviation of zero-mean residuals, with its chi-square interval.
fn rms_fit(values: impl Iterator<Item = f64>) -> Option<ParamFit> {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v * v;
        n += 1;
    }
    if n < 2 {
        return None;
    }
    let var = sum / n as f64;
    let k = n as f64;
    let value = var.sqrt();
    Some(ParamFit {
        value,
        ci95: (
            (sum / chi2_quantile(k, 0.975)).sqrt(),
            (sum / chi2_quantile(k, 0.025)).sqrt(),
        ),
        identifiable: value > 0.0,
    })
}

/// Maximum-likelihood fit of non-negative `theta` for zero-mean Gaussian errors `e_i` with
/// variances `g_i . theta` (see the module doc); returns each `sqrt(theta_j)` with its interval.
fn variance_fit(rows: &[(DVector<f64>, f64)], k: usize) -> Vec<ParamFit> {
    let unknown = ParamFit {
        value: f64::NAN,
        ci95: (f64::NAN, f64::NAN),
        identifiable: false,
    };
    if rows.len() <= k {
        return vec![unknown; k];
    }
    // Floor on a row's variance: a row with s = dt = 0 must not get an infinite weight.
    const FLOOR: f64 = 1e-24;
    let solve = |weights: &dyn Fn(&DVector<f64>) -> f64, fixed: &[bool]| -> Option<DVector<f64>> {
        let mut a = DMatrix::<f64>::zeros(k, k);
        let mut b = DVector::<f64>::zeros(k);
        for (g, e2) in rows {
            let w = weights(g);
            a += w * g * g.transpose();
            b += w * *e2 * g;
        }
        for (j, f) in fixed.iter().enumerate() {
            if *f {
                a.row_mut(j).fill(0.0);
                a.column_mut(j).fill(0.0);
                a[(j, j)] = 1.0;
                b[j] = 0.0;
            }
        }
        a.lu().solve(&b)
    };
    let mut fixed = vec![false; k];
    let Some(mut theta) = solve(&|_| 1.0, &fixed) else {
        return vec![unknown; k];
    };
    for _ in 0..100 {
        for j in 0..k {
            if theta[j] < 0.0 {
                fixed[j] = true;
            }
        }
        let current = theta.map(|t| t.max(0.0));
        let weights = |g: &DVector<f64>| 1.0 / g.dot(&current).max(FLOOR).powi(2);
        let Some(next) = solve(&weights, &fixed) else {
            break;
        };
        let change = (&next - &current).norm() / current.norm().max(FLOOR);
        theta = next;
        if change < 1e-10 {
            break;
        }
    }
    let theta = theta.map(|t| t.max(0.0));
    // Fisher information of theta: sum g g^T / (2 v^2).
    let mut info = DMatrix::<f64>::zeros(k, k);
    for (g, _) in rows {
        let v = g.dot(&theta).max(FLOOR);
        info += g * g.transpose() / (2.0 * v * v);
    }
    let cov = info.clone().try_inverse();
    (0..k)
        .map(|j| {
            let value = theta[j].sqrt();
            let var = cov.as_ref().map_or(f64::INFINITY, |c| c[(j, j)]);
            let se = if var.is_finite() && var >= 0.0 {
                var.sqrt()
            } else {
                f64::INFINITY
            };
            let lo = (theta[j] - 1.96 * se).max(0.0).sqrt();
            let hi = (theta[j] + 1.96 * se).sqrt();
            ParamFit {
                value,
                ci95: (lo, hi),
                // Pinned down: the information is regular and the interval of the variance is
                // narrower than the variance itself, or the fit is at zero with a finite upper
                // bound (the data say "at most this").
                identifiable: se.is_finite() && (theta[j] == 0.0 || 1.96 * se < theta[j]),
            }
        })
        .collect()
}

/// The reference poses of one log.
fn reference_poses(
    data: &RunLogData,
    against: CalibrationReference,
) -> Result<Vec<(Stamp, Pose2)>, AnalysisError> {
    let mut poses: Vec<(Stamp, Pose2)> = match against {
        CalibrationReference::Truth => data.ground_truth.clone(),
        CalibrationReference::Reference | CalibrationReference::Innovations => {
            reestimate(data, true)?
                .trajectory
                .iter()
                .map(|p: &TrajectoryPoint| (p.stamp, p.map_from_robot))
                .collect()
        }
    };
    if poses.is_empty() {
        return Err(AnalysisError::Missing {
            path: data.path.clone(),
            what: match against {
                CalibrationReference::Truth => {
                    "no /ground_truth in this log (a real robot's log: use --against reference)"
                        .into()
                }
                CalibrationReference::Reference | CalibrationReference::Innovations => {
                    "no re-estimate (no odometry?)".into()
                }
            },
        });
    }
    poses.sort_by_key(|(t, _)| *t);
    Ok(poses)
}

/// Fits the noise model to `logs` (see the module doc).
pub fn calibrate(
    logs: &[RunLogData],
    against: CalibrationReference,
) -> Result<Calibration, AnalysisError> {
    if against == CalibrationReference::Innovations {
        return innovation_fit(logs);
    }
    let mut incs = Vec::new();
    let mut res = Vec::new();
    for data in logs {
        let reference = reference_poses(data, against)?;
        incs.extend(increments(data, &reference));
        res.extend(residuals(data, &reference)?);
    }
    // Position: x rows (a^2, c^2, p^2) . (s, 0, dt), y rows (0, s, dt).
    let mut position_rows = Vec::with_capacity(2 * incs.len());
    let mut heading_rows = Vec::with_capacity(incs.len());
    for i in &incs {
        position_rows.push((
            DVector::from_vec(vec![i.s_m, 0.0, i.dt_s]),
            i.error.x * i.error.x,
        ));
        position_rows.push((
            DVector::from_vec(vec![0.0, i.s_m, i.dt_s]),
            i.error.y * i.error.y,
        ));
        heading_rows.push((
            DVector::from_vec(vec![i.s_m, i.dt_s]),
            i.error.z * i.error.z,
        ));
    }
    let pos = variance_fit(&position_rows, 3);
    let head = variance_fit(&heading_rows, 2);
    let at = |v: &[ParamFit], j: usize| {
        v.get(j).copied().unwrap_or(ParamFit {
            value: f64::NAN,
            ci95: (f64::NAN, f64::NAN),
            identifiable: false,
        })
    };
    Ok(Calibration {
        logs: logs.len(),
        against,
        increments: incs.len(),
        detections: res.len(),
        along_track_noise_m_per_sqrt_m: at(&pos, 0),
        cross_track_noise_m_per_sqrt_m: at(&pos, 1),
        position_noise_m_per_sqrt_s: at(&pos, 2),
        heading_noise_rad_per_sqrt_m: at(&head, 0),
        heading_noise_rad_per_sqrt_s: at(&head, 1),
        range_noise_std_m: rms_fit(res.iter().map(|r| r.x)),
        bearing_noise_std_rad: rms_fit(res.iter().map(|r| r.y)),
    })
}

/// The noise parameters the innovation fit varies, in `model:` order (position per sqrt(s)
/// included: a robot that stands still pins it down).
const INNOVATION_PARAMS: usize = 7;

/// `ekf` with the noise `sigma` (a, c, p, h, hs, range, bearing) and no gate.
fn with_noise(
    mut ekf: crate::estimation::EkfConfig,
    sigma: &[f64],
) -> crate::estimation::EkfConfig {
    let at = |j: usize| sigma.get(j).copied().unwrap_or(0.0);
    ekf.along_track_noise_m_per_sqrt_m = at(0);
    ekf.cross_track_noise_m_per_sqrt_m = at(1);
    ekf.pos_noise_m_per_sqrt_s = at(2);
    ekf.heading_noise_rad_per_sqrt_m = at(3);
    ekf.heading_noise_rad_per_sqrt_s = at(4);
    ekf.range_noise_std_m = at(5);
    ekf.bearing_noise_std_rad = at(6);
    ekf.use_observation_covariance = false;
    ekf.gate_chi2_2dof = None;
    ekf
}

/// Range of the logarithms searched: 1e-9 to e^2 (7.4) in the parameter's unit.
const LN_RANGE: (f64, f64) = (-20.7, 2.0);

/// Maximum-likelihood noise from the innovations (see [`CalibrationReference::Innovations`]);
/// intervals from the curvature of the log-likelihood along each parameter's logarithm
/// (correlations between parameters ignored, so they are narrower than a joint interval).
fn innovation_fit(logs: &[RunLogData]) -> Result<Calibration, AnalysisError> {
    let setups = logs
        .iter()
        .map(estimator_from_metadata)
        .collect::<Result<Vec<_>, _>>()?;
    let Some((first, _)) = setups.first() else {
        return Err(AnalysisError::Missing {
            path: std::path::PathBuf::new(),
            what: "no log to calibrate".into(),
        });
    };
    let e = &first.ekf;
    let start: Vec<f64> = [
        e.along_track_noise_m_per_sqrt_m,
        e.cross_track_noise_m_per_sqrt_m,
        e.pos_noise_m_per_sqrt_s,
        e.heading_noise_rad_per_sqrt_m,
        e.heading_noise_rad_per_sqrt_s,
        e.range_noise_std_m,
        e.bearing_noise_std_rad,
    ]
    .iter()
    .map(|v| v.max(1e-6).ln().clamp(LN_RANGE.0, LN_RANGE.1))
    .collect();
    let mut detections = 0usize;
    let mut cost = |theta: &[f64]| -> f64 {
        let sigma: Vec<f64> = theta
            .iter()
            .map(|t| t.clamp(LN_RANGE.0, LN_RANGE.1).exp())
            .collect();
        let mut nll = 0.0;
        detections = 0;
        for (data, (config, prior)) in logs.iter().zip(&setups) {
            let mut config = config.clone();
            config.ekf = with_noise(config.ekf.clone(), &sigma);
            match reestimate_with(data, config, prior, false) {
                Ok(r) => {
                    nll -= r.innovation_log_likelihood;
                    detections += r.detections_used;
                }
                Err(_) => return f64::INFINITY,
            }
        }
        nll
    };
    let theta = nelder_mead(&mut cost, &start, 0.7, 600);
    let f0 = cost(&theta);
    let h = 0.05;
    let fits: Vec<ParamFit> = (0..INNOVATION_PARAMS)
        .map(|j| {
            let mut up = theta.clone();
            up[j] += h;
            let mut down = theta.clone();
            down[j] -= h;
            let curvature = (cost(&up) - 2.0 * f0 + cost(&down)) / (h * h);
            let se = if curvature > 0.0 {
                1.0 / curvature.sqrt()
            } else {
                f64::INFINITY
            };
            let at_floor = theta[j] <= LN_RANGE.0 + 1.0;
            ParamFit {
                value: if at_floor { 0.0 } else { theta[j].exp() },
                ci95: if at_floor {
                    (0.0, (LN_RANGE.0 + 1.0).exp())
                } else {
                    ((theta[j] - 1.96 * se).exp(), (theta[j] + 1.96 * se).exp())
                },
                // Within a factor e either way, or pinned at zero.
                identifiable: at_floor || 1.96 * se < 1.0,
            }
        })
        .collect();
    let increments = logs
        .iter()
        .map(|d| d.odometry.len().saturating_sub(1))
        .sum();
    let _ = cost(&theta);
    let at = |j: usize| {
        fits.get(j).copied().unwrap_or(ParamFit {
            value: f64::NAN,
            ci95: (f64::NAN, f64::NAN),
            identifiable: false,
        })
    };
    Ok(Calibration {
        logs: logs.len(),
        against: CalibrationReference::Innovations,
        increments,
        detections,
        along_track_noise_m_per_sqrt_m: at(0),
        cross_track_noise_m_per_sqrt_m: at(1),
        position_noise_m_per_sqrt_s: at(2),
        heading_noise_rad_per_sqrt_m: at(3),
        heading_noise_rad_per_sqrt_s: at(4),
        range_noise_std_m: Some(at(5)),
        bearing_noise_std_rad: Some(at(6)),
    })
}

/// Nelder-Mead minimisation of `f` from `start` with initial steps `step`, at most `max_evals`
/// evaluations (standard coefficients: reflection 1, expansion 2, contraction 1/2, shrink 1/2).
fn nelder_mead(
    f: &mut dyn FnMut(&[f64]) -> f64,
    start: &[f64],
    step: f64,
    max_evals: usize,
) -> Vec<f64> {
    let n = start.len();
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    let mut evals = 0usize;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        f(x)
    };
    let v0 = eval(start, &mut evals);
    simplex.push((start.to_vec(), v0));
    for j in 0..n {
        let mut x = start.to_vec();
        x[j] += step;
        let v = eval(&x, &mut evals);
        simplex.push((x, v));
    }
    while evals < max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let (best, worst) = (simplex[0].1, simplex[n].1);
        if (worst - best).abs() <= 1e-6 * (1.0 + best.abs()) {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|(x, _)| x[j]).sum::<f64>() / n as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            centroid
                .iter()
                .zip(&simplex[n].0)
                .map(|(c, w)| c + t * (c - w))
                .collect()
        };
        let xr = along(1.0);
        let fr = eval(&xr, &mut evals);
        if fr < simplex[0].1 {
            let xe = along(2.0);
            let fe = eval(&xe, &mut evals);
            simplex[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (xr, fr);
        } else {
            let xc = along(-0.5);
            let fc = eval(&xc, &mut evals);
            if fc < simplex[n].1 {
                simplex[n] = (xc, fc);
            } else {
                let b = simplex[0].0.clone();
                for vertex in simplex.iter_mut().skip(1) {
                    let x: Vec<f64> = b
                        .iter()
                        .zip(&vertex.0)
                        .map(|(bi, xi)| bi + 0.5 * (xi - bi))
                        .collect();
                    let v = eval(&x, &mut evals);
                    *vertex = (x, v);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    simplex.swap_remove(0).0
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Errors drawn from the model itself: the fit recovers the parameters it was drawn with,
    /// and a parameter the data cannot separate is flagged.
    #[test]
    fn the_fit_recovers_the_parameters_errors_were_drawn_with() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let n = Normal::new(0.0, 1.0).unwrap();
        // Both terms matter: h^2 s = 1.25e-7 and hs^2 dt = 8e-8 per driving step.
        let (h, hs) = (5e-3f64, 2e-3f64);
        let mut rows = Vec::new();
        for i in 0..20_000 {
            // Driving at 0.25 m/s for 20 ms, or turning in place.
            let s = if i % 3 == 0 { 0.0 } else { 0.005 };
            let dt = 0.02;
            let sd = (h * h * s + hs * hs * dt).sqrt();
            let e: f64 = sd * n.sample(&mut rng);
            rows.push((DVector::from_vec(vec![s, dt]), e * e));
        }
        let fit = variance_fit(&rows, 2);
        for (f, truth) in fit.iter().zip([h, hs]) {
            assert!(f.identifiable, "{f:?}");
            assert!((f.value / truth - 1.0).abs() < 0.1, "{f:?} vs {truth}");
            assert!(f.ci95.0 <= truth && truth <= f.ci95.1, "{f:?} vs {truth}");
        }
        // Only ever driving at one speed: s and dt are proportional, h and hs confounded.
        let confounded: Vec<_> = rows.iter().filter(|(g, _)| g[0] > 0.0).cloned().collect();
        let fit = variance_fit(&confounded, 2);
        assert!(fit.iter().any(|f| !f.identifiable), "{fit:?}");
    }

    #[test]
    fn the_written_model_is_a_model_section_with_the_identifiable_keys() {
        let p = |v: f64, ok: bool| ParamFit {
            value: v,
            ci95: (0.9 * v, 1.1 * v),
            identifiable: ok,
        };
        let c = Calibration {
            logs: 1,
            against: CalibrationReference::Truth,
            increments: 10,
            detections: 5,
            along_track_noise_m_per_sqrt_m: p(0.02, true),
            cross_track_noise_m_per_sqrt_m: p(0.03, true),
            position_noise_m_per_sqrt_s: p(1e-5, false),
            heading_noise_rad_per_sqrt_m: p(1e-3, true),
            heading_noise_rad_per_sqrt_s: p(2e-3, true),
            range_noise_std_m: Some(p(0.05, true)),
            bearing_noise_std_rad: None,
        };
        let path = std::path::Path::new("fit.yaml");
        let s: crate::model::ModelSection =
            crate::config::parse_yaml(&c.model_yaml(), path).unwrap();
        s.validate(path).unwrap();
        assert_eq!(s.odometry.cross_track_noise_m_per_sqrt_m, Some(0.03));
        assert_eq!(
            s.odometry.position_noise_m_per_sqrt_s, None,
            "not identifiable: left out"
        );
        assert_eq!(s.range_bearing.bearing_noise_std_rad, None);
        assert!(c.report().contains("NOT IDENTIFIABLE"));
    }

    #[test]
    fn nelder_mead_finds_a_quadratics_minimum() {
        let mut f = |x: &[f64]| (x[0] - 1.0).powi(2) + 10.0 * (x[1] + 2.0).powi(2) + 3.0;
        let x = nelder_mead(&mut f, &[0.0, 0.0], 0.5, 2000);
        assert!(
            (x[0] - 1.0).abs() < 1e-2 && (x[1] + 2.0).abs() < 1e-2,
            "{x:?}"
        );
    }

    #[test]
    fn the_rms_fit_has_the_chi_square_interval() {
        let f = rms_fit([1.0, -1.0, 1.0, -1.0].into_iter()).unwrap();
        assert_eq!(f.value, 1.0);
        assert!(f.ci95.0 < 1.0 && f.ci95.1 > 1.0);
        assert!(rms_fit(std::iter::once(1.0)).is_none());
    }
}
