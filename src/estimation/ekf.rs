//! EKF-SLAM over an SE(2) robot and 2-D landmarks, following the reference's `ekf_slam.cc`
//! (brule-reference.md section 1) with three deliberate changes: the covariance update is the
//! Joseph form (the reference uses `(I - KH) Sigma`), observations are applied one at a time
//! (as the Spot estimator does) so that each can be gated, and the state grows only when a
//! landmark is added instead of being preallocated.
//!
//! State: the robot pose `map_from_robot` (SE(2)) and landmark positions in the map frame,
//! `[l1x, l1y, l2x, l2y, ...]`. The covariance is over the tangent `(x, y, theta)` of a right
//! perturbation of the robot (`X_true = X_mean * exp(delta)`, body frame) followed by the
//! landmark coordinates: size `3 + 2N`.
//!
//! In: odometry increments `old_from_new` with their duration, and range/bearing detections.
//! Out: the mean and covariance, per landmark and for the robot.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector, Matrix2, Matrix2x3, Matrix3, Point2, SMatrix, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::config::{EkfConfig, UnmappedLandmarks};
use super::validate::{RejectReason, check_covariance, check_covariance2, pose_is_finite};
use crate::geometry::{Pose2, adjoint, arclength, exp, wrap_angle};
use crate::types::RangeBearing;

/// Errors building a filter from a prior map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EkfError {
    /// Ids, positions and covariance disagree in size.
    #[error("prior map: {what}")]
    Dimension { what: String },
    /// A landmark id appears twice.
    #[error("prior map: landmark id {0} appears more than once")]
    DuplicateLandmark(u32),
    /// A value in the prior is NaN or infinite, or a covariance is not symmetric PSD.
    #[error("prior map: {what}: {reason}")]
    BadValue { what: String, reason: RejectReason },
    /// More landmarks than `max_num_landmarks`.
    #[error("prior map has {count} landmarks, more than max_num_landmarks = {max}")]
    TooManyLandmarks { count: usize, max: usize },
}

/// A prior: landmark ids with their means and joint covariance (map frame), and the robot's
/// starting pose and body-frame covariance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PriorMap {
    /// Tag ids, in state order.
    pub landmark_ids: Vec<u32>,
    /// Landmark positions in the map frame, metres, one per id.
    pub positions_m: Vec<Vector2<f64>>,
    /// Joint covariance of the positions, `2N x 2N`, ordered `[l1x, l1y, l2x, ...]`, m^2.
    pub covariance_m2: DMatrix<f64>,
    /// The robot's starting pose.
    pub map_from_robot: Pose2,
    /// The robot's starting covariance (body frame, `(x, y, theta)`); `None` uses the
    /// config's `on_map_load_*` values, as the reference's `load_map` does.
    pub robot_covariance: Option<Matrix3<f64>>,
}

impl PriorMap {
    /// A prior with independent landmarks of standard deviation `std_m` each (the simulation
    /// maps use `std_m^2 = 1e-9`), robot covariance from the config.
    pub fn independent(
        landmarks: &[(u32, Point2<f64>)],
        std_m: f64,
        map_from_robot: Pose2,
    ) -> Self {
        let n = landmarks.len();
        Self {
            landmark_ids: landmarks.iter().map(|(id, _)| *id).collect(),
            positions_m: landmarks.iter().map(|(_, p)| p.coords).collect(),
            covariance_m2: DMatrix::identity(2 * n, 2 * n) * (std_m * std_m),
            map_from_robot,
            robot_covariance: None,
        }
    }
}

/// One landmark's estimate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LandmarkEstimate {
    /// Tag id.
    pub tag_id: u32,
    /// Position in the map frame, metres.
    pub position_m: Vector2<f64>,
    /// Its 2x2 marginal covariance, m^2.
    pub covariance_m2: Matrix2<f64>,
    /// True if it came from the prior map, false if added from observations.
    pub mapped: bool,
}

/// What one accepted observation did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateInfo {
    /// Observed minus predicted (range m, bearing rad), the bearing wrapped to (-pi, pi].
    pub innovation: Vector2<f64>,
    /// Squared Mahalanobis distance of the innovation (`nu^T S^-1 nu`).
    pub mahalanobis_sq: f64,
    /// `ln det S`, the log-determinant of the innovation covariance (with `mahalanobis_sq`,
    /// the update's Gaussian log-likelihood).
    pub innovation_log_det: f64,
    /// True if the observation added its landmark to the state.
    pub added: bool,
}

/// Mean and covariance of the full state, as recorded for smoothing.
#[derive(Clone, Debug, PartialEq)]
pub struct StateSnapshot {
    /// Robot pose.
    pub map_from_robot: Pose2,
    /// Landmark coordinates `[l1x, l1y, ...]`, metres.
    pub landmarks_m: DVector<f64>,
    /// Full covariance, `(3 + 2N)^2`.
    pub covariance: DMatrix<f64>,
}

/// The diagonal process noise of one odometry increment, in the new body frame
/// (docs/REFERENCE.md, "Models"): `diag(a^2 s + p^2 dt, c^2 s + p^2 dt, h^2 s + hs^2 dt)`.
pub fn process_noise(config: &EkfConfig, old_from_new: &Pose2, dt_s: f64) -> Matrix3<f64> {
    let s = arclength(old_from_new);
    let sq = |x: f64| x * x;
    Matrix3::from_diagonal(&Vector3::new(
        sq(config.along_track_noise_m_per_sqrt_m) * s + sq(config.pos_noise_m_per_sqrt_s) * dt_s,
        sq(config.cross_track_noise_m_per_sqrt_m) * s + sq(config.pos_noise_m_per_sqrt_s) * dt_s,
        sq(config.heading_noise_rad_per_sqrt_m) * s
            + sq(config.heading_noise_rad_per_sqrt_s) * dt_s,
    ))
}

/// The predicted (range m, bearing rad) of a landmark at `landmark_m` (map frame) from
/// `map_from_robot`, with its Jacobians: with respect to the robot's right perturbation
/// `(x, y, theta)` and with respect to the landmark's map coordinates. `None` if the landmark
/// is at the robot (range 0).
pub fn measurement_model(
    map_from_robot: &Pose2,
    landmark_m: &Vector2<f64>,
) -> Option<(Vector2<f64>, Matrix2x3<f64>, Matrix2<f64>)> {
    let rot_t = map_from_robot
        .rotation
        .to_rotation_matrix()
        .matrix()
        .transpose();
    let p = rot_t * (landmark_m - map_from_robot.translation.vector);
    let r2 = p.norm_squared();
    if r2 <= f64::MIN_POSITIVE || !r2.is_finite() {
        return None;
    }
    let r = r2.sqrt();
    let z = Vector2::new(r, p.y.atan2(p.x));
    let h_robot = Matrix2x3::new(-p.x / r, -p.y / r, 0.0, p.y / r2, -p.x / r2, -1.0);
    let dz_dp = Matrix2::new(p.x / r, p.y / r, -p.y / r2, p.x / r2);
    let h_landmark = dz_dp * rot_t;
    Some((z, h_robot, h_landmark))
}

/// EKF-SLAM state and its predict/update steps. See the module doc for the state layout.
#[derive(Clone, Debug)]
pub struct EkfSlam {
    config: EkfConfig,
    map_from_robot: Pose2,
    landmark_ids: Vec<u32>,
    landmark_mapped: Vec<bool>,
    index_of: HashMap<u32, usize>,
    landmarks_m: DVector<f64>,
    covariance: DMatrix<f64>,
}

impl EkfSlam {
    /// A filter with no landmarks, the robot at `map_from_robot` with body-frame covariance
    /// `robot_covariance`. The config is assumed validated.
    pub fn new(
        config: EkfConfig,
        map_from_robot: Pose2,
        robot_covariance: Matrix3<f64>,
    ) -> Result<Self, EkfError> {
        Self::from_prior(
            config,
            &PriorMap {
                landmark_ids: Vec::new(),
                positions_m: Vec::new(),
                covariance_m2: DMatrix::zeros(0, 0),
                map_from_robot,
                robot_covariance: Some(robot_covariance),
            },
        )
    }

    /// A filter initialised from a prior map (landmark means, joint covariance with its
    /// off-diagonal blocks, robot pose and covariance). Everything is validated.
    pub fn from_prior(config: EkfConfig, prior: &PriorMap) -> Result<Self, EkfError> {
        let n = prior.landmark_ids.len();
        if prior.positions_m.len() != n {
            return Err(EkfError::Dimension {
                what: format!("{n} ids but {} positions", prior.positions_m.len()),
            });
        }
        if prior.covariance_m2.shape() != (2 * n, 2 * n) {
            return Err(EkfError::Dimension {
                what: format!(
                    "covariance is {}x{}, expected {}x{} for {n} landmarks",
                    prior.covariance_m2.nrows(),
                    prior.covariance_m2.ncols(),
                    2 * n,
                    2 * n
                ),
            });
        }
        if n > config.max_num_landmarks {
            return Err(EkfError::TooManyLandmarks {
                count: n,
                max: config.max_num_landmarks,
            });
        }
        let mut index_of = HashMap::with_capacity(n);
        for (i, id) in prior.landmark_ids.iter().enumerate() {
            if index_of.insert(*id, i).is_some() {
                return Err(EkfError::DuplicateLandmark(*id));
            }
        }
        let bad = |what: &str, reason| EkfError::BadValue {
            what: what.to_string(),
            reason,
        };
        for (id, p) in prior.landmark_ids.iter().zip(&prior.positions_m) {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(bad(
                    &format!("position of landmark {id}"),
                    RejectReason::NonFinite,
                ));
            }
        }
        check_covariance(&prior.covariance_m2, 1e-9).map_err(|r| bad("landmark covariance", r))?;
        if !pose_is_finite(&prior.map_from_robot) {
            return Err(bad("robot pose", RejectReason::NonFinite));
        }
        let robot_cov = match prior.robot_covariance {
            Some(c) => c,
            None => {
                let p = config.on_map_load_position_uncertainty_m;
                let h = config.on_map_load_heading_uncertainty_rad;
                Matrix3::from_diagonal(&Vector3::new(p * p, p * p, h * h))
            }
        };
        check_covariance(
            &DMatrix::from_column_slice(3, 3, robot_cov.as_slice()),
            1e-9,
        )
        .map_err(|r| bad("robot covariance", r))?;

        let dim = 3 + 2 * n;
        let mut covariance = DMatrix::zeros(dim, dim);
        covariance.view_mut((0, 0), (3, 3)).copy_from(&robot_cov);
        covariance
            .view_mut((3, 3), (2 * n, 2 * n))
            .copy_from(&prior.covariance_m2);
        let mut landmarks_m = DVector::zeros(2 * n);
        for (i, p) in prior.positions_m.iter().enumerate() {
            landmarks_m[2 * i] = p.x;
            landmarks_m[2 * i + 1] = p.y;
        }
        Ok(Self {
            config,
            map_from_robot: prior.map_from_robot,
            landmark_ids: prior.landmark_ids.clone(),
            landmark_mapped: vec![true; n],
            index_of,
            landmarks_m,
            covariance,
        })
    }

    /// The filter's configuration.
    pub fn config(&self) -> &EkfConfig {
        &self.config
    }

    /// Size of the state vector, `3 + 2N`.
    pub fn dim(&self) -> usize {
        3 + 2 * self.landmark_ids.len()
    }

    /// Number of landmarks in the state.
    pub fn num_landmarks(&self) -> usize {
        self.landmark_ids.len()
    }

    /// Tag ids in state order.
    pub fn landmark_ids(&self) -> &[u32] {
        &self.landmark_ids
    }

    /// The robot pose mean, `map_from_robot`.
    pub fn map_from_robot(&self) -> Pose2 {
        self.map_from_robot
    }

    /// The robot's 3x3 covariance (body frame, `(x, y, theta)`).
    pub fn robot_covariance(&self) -> Matrix3<f64> {
        self.covariance.fixed_view::<3, 3>(0, 0).into_owned()
    }

    /// The full covariance, `(3 + 2N)^2`.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.covariance
    }

    /// The mean of landmark `tag_id` (map frame), if in the state.
    pub fn landmark(&self, tag_id: u32) -> Option<LandmarkEstimate> {
        let i = *self.index_of.get(&tag_id)?;
        Some(self.landmark_at(i))
    }

    fn landmark_at(&self, i: usize) -> LandmarkEstimate {
        let j = 3 + 2 * i;
        LandmarkEstimate {
            tag_id: self.landmark_ids[i],
            position_m: Vector2::new(self.landmarks_m[2 * i], self.landmarks_m[2 * i + 1]),
            covariance_m2: self.covariance.fixed_view::<2, 2>(j, j).into_owned(),
            mapped: self.landmark_mapped[i],
        }
    }

    /// Every landmark's estimate, in state order.
    pub fn landmarks(&self) -> Vec<LandmarkEstimate> {
        (0..self.landmark_ids.len())
            .map(|i| self.landmark_at(i))
            .collect()
    }

    /// A copy of the full mean and covariance.
    pub fn snapshot(&self) -> StateSnapshot {
        StateSnapshot {
            map_from_robot: self.map_from_robot,
            landmarks_m: self.landmarks_m.clone(),
            covariance: self.covariance.clone(),
        }
    }

    /// Odometry prediction: the robot moves by `old_from_new` over `dt_s` seconds. The mean
    /// becomes `X * T`; with `F = Adj(T^-1)` the robot block becomes `F P F^T + Q` (Q from
    /// [`process_noise`], in the new body frame), the robot-landmark cross-covariance `F P_rl`,
    /// and each landmark gets `b^2 dt` per axis. Returns `F` (3x3; the landmark block of the
    /// full Jacobian is the identity).
    pub fn predict(
        &mut self,
        old_from_new: &Pose2,
        dt_s: f64,
    ) -> Result<Matrix3<f64>, RejectReason> {
        if !pose_is_finite(old_from_new) || !dt_s.is_finite() {
            return Err(RejectReason::NonFinite);
        }
        if dt_s < 0.0 {
            return Err(RejectReason::TimeWentBackwards);
        }
        let f = adjoint(&old_from_new.inverse());
        let q = process_noise(&self.config, old_from_new, dt_s);
        let dim = self.dim();
        let p_rr = self.covariance.fixed_view::<3, 3>(0, 0).into_owned();
        let new_rr = f * p_rr * f.transpose() + q;
        self.covariance
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&new_rr);
        if dim > 3 {
            let p_rl = self.covariance.view((0, 3), (3, dim - 3)).into_owned();
            let new_rl = f * p_rl;
            self.covariance
                .view_mut((0, 3), (3, dim - 3))
                .copy_from(&new_rl);
            self.covariance
                .view_mut((3, 0), (dim - 3, 3))
                .copy_from(&new_rl.transpose());
            let b2dt = self.config.landmark_noise_m_per_sqrt_s.powi(2) * dt_s;
            for k in 3..dim {
                self.covariance[(k, k)] += b2dt;
            }
        }
        self.map_from_robot *= old_from_new;
        renormalize(&mut self.map_from_robot);
        Ok(f)
    }

    /// The measurement covariance used for `obs`.
    fn measurement_covariance(&self, obs: &RangeBearing) -> Matrix2<f64> {
        if self.config.use_observation_covariance {
            obs.covariance
        } else {
            Matrix2::new(
                self.config.range_noise_std_m.powi(2),
                0.0,
                0.0,
                self.config.bearing_noise_std_rad.powi(2),
            )
        }
    }

    /// Range/bearing update with one detection. Validates it, looks its tag up (adding it
    /// when configured), gates it, then applies the Joseph-form update and keeps the
    /// covariance exactly symmetric. On rejection the state is unchanged.
    pub fn update(&mut self, obs: &RangeBearing) -> Result<UpdateInfo, RejectReason> {
        if !(obs.range_m.is_finite() && obs.bearing_rad.is_finite()) {
            return Err(RejectReason::NonFinite);
        }
        if self.config.use_observation_covariance {
            check_covariance2(&obs.covariance)?;
        }
        if obs.range_m < self.config.min_range_m || obs.range_m <= 0.0 {
            return Err(RejectReason::BadRange);
        }
        let r_meas = self.measurement_covariance(obs);
        let mut added = false;
        let i = match self.index_of.get(&obs.tag_id) {
            Some(i) => *i,
            None => {
                if self.config.unmapped_landmarks == UnmappedLandmarks::Ignore
                    || self.landmark_ids.len() >= self.config.max_num_landmarks
                {
                    return Err(RejectReason::UnknownLandmark);
                }
                added = true;
                self.add_landmark(obs)
            }
        };
        match self.update_landmark(i, obs, &r_meas, !added) {
            Ok(mut info) => {
                info.added = added;
                Ok(info)
            }
            Err(e) => {
                if added {
                    self.remove_last_landmark();
                }
                Err(e)
            }
        }
    }

    /// Appends a landmark initialised at `X * (r cos b, r sin b)` with covariance
    /// `initial_landmark_uncertainty_m^2 I` and no correlation; returns its index.
    fn add_landmark(&mut self, obs: &RangeBearing) -> usize {
        let local = Point2::new(
            obs.range_m * obs.bearing_rad.cos(),
            obs.range_m * obs.bearing_rad.sin(),
        );
        let world = self.map_from_robot * local;
        let n = self.landmark_ids.len();
        let dim = self.dim();
        let mut cov = DMatrix::zeros(dim + 2, dim + 2);
        cov.view_mut((0, 0), (dim, dim)).copy_from(&self.covariance);
        let v = self.config.initial_landmark_uncertainty_m.powi(2);
        cov[(dim, dim)] = v;
        cov[(dim + 1, dim + 1)] = v;
        self.covariance = cov;
        self.landmarks_m = self.landmarks_m.clone().insert_rows(2 * n, 2, 0.0);
        self.landmarks_m[2 * n] = world.x;
        self.landmarks_m[2 * n + 1] = world.y;
        self.landmark_ids.push(obs.tag_id);
        self.landmark_mapped.push(false);
        self.index_of.insert(obs.tag_id, n);
        n
    }

    fn remove_last_landmark(&mut self) {
        if let Some(id) = self.landmark_ids.pop() {
            self.landmark_mapped.pop();
            self.index_of.remove(&id);
            let dim = self.dim();
            self.covariance = self.covariance.view((0, 0), (dim, dim)).into_owned();
            self.landmarks_m = self.landmarks_m.rows(0, dim - 3).into_owned();
        }
    }

    fn update_landmark(
        &mut self,
        i: usize,
        obs: &RangeBearing,
        r_meas: &Matrix2<f64>,
        gate: bool,
    ) -> Result<UpdateInfo, RejectReason> {
        let j = 3 + 2 * i;
        let landmark = Vector2::new(self.landmarks_m[2 * i], self.landmarks_m[2 * i + 1]);
        let (z_hat, h_r, h_l) =
            measurement_model(&self.map_from_robot, &landmark).ok_or(RejectReason::BadRange)?;
        if z_hat.x < self.config.min_range_m {
            return Err(RejectReason::BadRange);
        }
        let innovation = Vector2::new(obs.range_m - z_hat.x, wrap_angle(obs.bearing_rad - z_hat.y));
        // The 2x5 non-zero part of H, on state columns idx.
        let idx = [0, 1, 2, j, j + 1];
        let mut hs = SMatrix::<f64, 2, 5>::zeros();
        hs.fixed_view_mut::<2, 3>(0, 0).copy_from(&h_r);
        hs.fixed_view_mut::<2, 2>(0, 3).copy_from(&h_l);
        let dim = self.dim();
        // P H^T (dim x 2), using only the 5 columns H touches.
        let pht = sparse_times_ht(&self.covariance, &idx, &hs);
        let mut s = r_meas.clone_owned();
        for (k, &c) in idx.iter().enumerate() {
            for a in 0..2 {
                for b in 0..2 {
                    s[(a, b)] += hs[(a, k)] * pht[(c, b)];
                }
            }
        }
        let s = (s + s.transpose()) * 0.5;
        let s_inv = s.try_inverse().ok_or(RejectReason::BadCovariance)?;
        let mahalanobis_sq = (innovation.transpose() * s_inv * innovation).x;
        if !mahalanobis_sq.is_finite() || mahalanobis_sq < 0.0 {
            return Err(RejectReason::BadCovariance);
        }
        if gate
            && let Some(g) = self.config.gate_chi2_2dof
            && mahalanobis_sq > g
        {
            return Err(RejectReason::Gated);
        }
        let k = &pht * s_inv; // dim x 2
        // Joseph form (I - KH) P (I - KH)^T + K R K^T in two rank-2 steps:
        // M = P - K (H P) = P - K (P H^T)^T, then P' = M - (M H^T) K^T + K R K^T.
        self.covariance.gemm(-1.0, &k, &pht.transpose(), 1.0);
        let mht = sparse_times_ht(&self.covariance, &idx, &hs);
        let g = &k * r_meas - mht; // dim x 2
        self.covariance.gemm(1.0, &g, &k.transpose(), 1.0);
        symmetrize(&mut self.covariance);

        let dx = &k * innovation;
        let dr = Vector3::new(dx[0], dx[1], dx[2]);
        self.map_from_robot *= exp(&dr);
        renormalize(&mut self.map_from_robot);
        for a in 3..dim {
            self.landmarks_m[a - 3] += dx[a];
        }
        Ok(UpdateInfo {
            innovation,
            mahalanobis_sq,
            innovation_log_det: s.determinant().ln(),
            added: false,
        })
    }
}

/// `P[:, idx] * hs^T` for a state covariance `P` and the non-zero columns `hs` of `H`.
fn sparse_times_ht(p: &DMatrix<f64>, idx: &[usize; 5], hs: &SMatrix<f64, 2, 5>) -> DMatrix<f64> {
    let dim = p.nrows();
    let mut out = DMatrix::zeros(dim, 2);
    for (k, &c) in idx.iter().enumerate() {
        let col = p.column(c);
        let (h0, h1) = (hs[(0, k)], hs[(1, k)]);
        for r in 0..dim {
            out[(r, 0)] += col[r] * h0;
            out[(r, 1)] += col[r] * h1;
        }
    }
    out
}

/// Makes `m` exactly symmetric: `(m + m^T) / 2`.
fn symmetrize(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    for i in 0..n {
        for j in (i + 1)..n {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

fn renormalize(p: &mut Pose2) {
    p.rotation.renormalize();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{log, pose};
    use crate::types::Stamp;

    fn obs(tag_id: u32, range_m: f64, bearing_rad: f64) -> RangeBearing {
        RangeBearing {
            stamp: Stamp::default(),
            camera: 0,
            tag_id,
            range_m,
            bearing_rad,
            covariance: Matrix2::new(0.01, 0.0, 0.0, 1e-4),
        }
    }

    fn two_landmark_filter(cfg: EkfConfig) -> EkfSlam {
        let prior = PriorMap::independent(
            &[(7, Point2::new(3.0, 1.0)), (9, Point2::new(-1.0, 4.0))],
            1e-3,
            pose(0.5, -0.2, 0.3),
        );
        EkfSlam::from_prior(cfg, &prior).unwrap()
    }

    #[test]
    fn dimensions_follow_the_map_and_added_landmarks() {
        let cfg = EkfConfig {
            unmapped_landmarks: UnmappedLandmarks::Add,
            ..EkfConfig::default()
        };
        let mut ekf = two_landmark_filter(cfg);
        assert_eq!(ekf.dim(), 7);
        assert_eq!(ekf.covariance().shape(), (7, 7));
        // Map load sets diag(1, 1, 1) from on_map_load_* and copies the landmark block.
        assert_eq!(ekf.robot_covariance(), Matrix3::identity());
        assert!((ekf.covariance()[(3, 3)] - 1e-6).abs() < 1e-18);
        let info = ekf.update(&obs(42, 2.0, 0.5)).unwrap();
        assert!(info.added);
        assert_eq!(ekf.dim(), 9);
        assert_eq!(ekf.landmark_ids(), &[7, 9, 42]);
        // The new landmark sits where the observation puts it.
        let l = ekf.landmark(42).unwrap();
        let expected = pose(0.5, -0.2, 0.3) * Point2::new(2.0 * 0.5f64.cos(), 2.0 * 0.5f64.sin());
        assert!((l.position_m - expected.coords).norm() < 1e-6, "{l:?}");
        assert!(!l.mapped);
    }

    #[test]
    fn unmapped_landmark_is_ignored_by_default() {
        let mut ekf = two_landmark_filter(EkfConfig::default());
        let before = ekf.snapshot();
        assert_eq!(
            ekf.update(&obs(42, 2.0, 0.5)),
            Err(RejectReason::UnknownLandmark)
        );
        assert_eq!(ekf.snapshot(), before);
    }

    #[test]
    fn prior_map_errors_are_specific() {
        let mut prior = PriorMap::independent(
            &[(1, Point2::new(0.0, 1.0)), (1, Point2::new(2.0, 1.0))],
            0.1,
            Pose2::identity(),
        );
        assert_eq!(
            EkfSlam::from_prior(EkfConfig::default(), &prior).unwrap_err(),
            EkfError::DuplicateLandmark(1)
        );
        prior.landmark_ids[1] = 2;
        prior.covariance_m2[(0, 1)] = 0.5;
        assert!(matches!(
            EkfSlam::from_prior(EkfConfig::default(), &prior),
            Err(EkfError::BadValue {
                reason: RejectReason::BadCovariance,
                ..
            })
        ));
        prior.covariance_m2[(0, 1)] = 0.0;
        prior.positions_m[0].x = f64::NAN;
        assert!(matches!(
            EkfSlam::from_prior(EkfConfig::default(), &prior),
            Err(EkfError::BadValue {
                reason: RejectReason::NonFinite,
                ..
            })
        ));
        prior.positions_m.pop();
        assert!(matches!(
            EkfSlam::from_prior(EkfConfig::default(), &prior),
            Err(EkfError::Dimension { .. })
        ));
    }

    #[test]
    fn prediction_matches_hand_computation() {
        let cfg = EkfConfig::default();
        let p0 = Matrix3::from_diagonal(&Vector3::new(0.04, 0.09, 0.01));
        let mut ekf = EkfSlam::new(cfg.clone(), Pose2::identity(), p0).unwrap();
        // Drive 1 m forward in 0.5 s.
        let f = ekf.predict(&pose(1.0, 0.0, 0.0), 0.5).unwrap();
        // T^-1 = (-1, 0, 0), so Adj(T^-1) = [[1,0,0],[0,1,1],[0,0,1]].
        assert_eq!(f, Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0));
        let qxx = 0.05f64.powi(2) + 1e-6 * 0.5;
        let qyy = 1e-18 + 1e-6 * 0.5;
        let qtt = 1e-6 + 1e-20 * 0.5;
        let p = ekf.robot_covariance();
        // Heading uncertainty feeds the lateral error in the new frame: P'yy = 0.09 + 0.01.
        let expected = Matrix3::new(
            0.04 + qxx,
            0.0,
            0.0,
            0.0,
            0.09 + 0.01 + qyy,
            0.01,
            0.0,
            0.01,
            0.01 + qtt,
        );
        assert!((p - expected).norm() < 1e-15, "{p} vs {expected}");
        assert!((ekf.map_from_robot().translation.vector - Vector2::new(1.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn identity_prediction_changes_nothing() {
        let mut ekf = two_landmark_filter(EkfConfig::default());
        let before = ekf.snapshot();
        ekf.predict(&Pose2::identity(), 0.0).unwrap();
        assert_eq!(ekf.snapshot(), before);
    }

    #[test]
    fn prediction_propagates_cross_covariance_and_landmark_noise() {
        let mut ekf = two_landmark_filter(EkfConfig::default());
        // Give the state some robot-landmark correlation first.
        ekf.update(&obs(7, 2.5, 0.1)).unwrap();
        let before = ekf.covariance().clone();
        let t = pose(0.4, 0.1, 0.2);
        let f = ekf.predict(&t, 2.0).unwrap();
        let after = ekf.covariance();
        // Dense ground truth: F_full P F_full^T + blockdiag(Q, b^2 dt I).
        let mut f_full = DMatrix::<f64>::identity(7, 7);
        f_full.view_mut((0, 0), (3, 3)).copy_from(&f);
        let mut q_full = DMatrix::<f64>::zeros(7, 7);
        q_full
            .view_mut((0, 0), (3, 3))
            .copy_from(&process_noise(ekf.config(), &t, 2.0));
        for k in 3..7 {
            q_full[(k, k)] = 1e-6 * 2.0;
        }
        let expected = &f_full * before * f_full.transpose() + q_full;
        assert!((after - &expected).amax() < 1e-14);
    }

    #[test]
    fn rotating_in_place_keeps_world_position_covariance() {
        let p0 = Matrix3::new(0.3, 0.1, 0.02, 0.1, 0.2, -0.01, 0.02, -0.01, 0.05);
        let mut ekf = EkfSlam::new(EkfConfig::default(), pose(2.0, 1.0, 0.4), p0).unwrap();
        let world_pos_cov = |e: &EkfSlam| {
            let r = e
                .map_from_robot()
                .rotation
                .to_rotation_matrix()
                .into_inner();
            let c = e.robot_covariance().fixed_view::<2, 2>(0, 0).into_owned();
            r * c * r.transpose()
        };
        let before = world_pos_cov(&ekf);
        ekf.predict(&pose(0.0, 0.0, 1.1), 0.0).unwrap();
        let after = world_pos_cov(&ekf);
        assert!((before - after).norm() < 1e-14, "{before} vs {after}");
        // ...while the body-frame block did change.
        assert!(
            (ekf.robot_covariance().fixed_view::<2, 2>(0, 0) - p0.fixed_view::<2, 2>(0, 0)).norm()
                > 1e-3
        );
    }

    #[test]
    fn measurement_matches_hand_computation() {
        // Robot at (1, 2) facing +y; landmark at (1, 5) is 3 m straight ahead.
        let (z, _, _) = measurement_model(
            &pose(1.0, 2.0, std::f64::consts::FRAC_PI_2),
            &Vector2::new(1.0, 5.0),
        )
        .unwrap();
        assert!((z - Vector2::new(3.0, 0.0)).norm() < 1e-12);
        // Landmark at (-1, 2) is 2 m to the left: bearing +pi/2.
        let (z, _, _) = measurement_model(
            &pose(1.0, 2.0, std::f64::consts::FRAC_PI_2),
            &Vector2::new(-1.0, 2.0),
        )
        .unwrap();
        assert!(
            (z - Vector2::new(2.0, std::f64::consts::FRAC_PI_2)).norm() < 1e-12,
            "{z}"
        );
        let (z, _, _) = measurement_model(&pose(1.0, 2.0, 0.0), &Vector2::new(1.0, 4.0)).unwrap();
        assert!((z - Vector2::new(2.0, std::f64::consts::FRAC_PI_2)).norm() < 1e-12);
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let x = pose(0.7, -1.2, 2.4);
        let l = Vector2::new(-2.0, 0.5);
        let (z0, h_r, h_l) = measurement_model(&x, &l).unwrap();
        let eps = 1e-6;
        let diff = |z: Vector2<f64>| Vector2::new(z.x - z0.x, wrap_angle(z.y - z0.y)) / eps;
        for k in 0..3 {
            let mut d = Vector3::zeros();
            d[k] = eps;
            let (z, _, _) = measurement_model(&(x * exp(&d)), &l).unwrap();
            assert!((diff(z) - h_r.column(k)).norm() < 1e-5, "robot column {k}");
        }
        for k in 0..2 {
            let mut d = Vector2::zeros();
            d[k] = eps;
            let (z, _, _) = measurement_model(&x, &(l + d)).unwrap();
            assert!(
                (diff(z) - h_l.column(k)).norm() < 1e-5,
                "landmark column {k}"
            );
        }
        // And at the identity pose, the reference's closed form rows.
        let (_, h_r, _) = measurement_model(&Pose2::identity(), &Vector2::new(3.0, 4.0)).unwrap();
        let expected = Matrix2x3::new(-0.6, -0.8, 0.0, 4.0 / 25.0, -3.0 / 25.0, -1.0);
        assert!((h_r - expected).norm() < 1e-12);
    }

    #[test]
    fn prediction_jacobian_matches_finite_differences() {
        // F = Adj(T^-1): the error in the new frame for a perturbation d in the old frame is
        // log((X T)^-1 X exp(d) T) = Adj(T^-1) d.
        let t = pose(0.8, 0.3, -0.6);
        let f = adjoint(&t.inverse());
        let eps = 1e-6;
        for k in 0..3 {
            let mut d = Vector3::zeros();
            d[k] = eps;
            let col = log(&(t.inverse() * exp(&d) * t)) / eps;
            assert!((col - f.column(k)).norm() < 1e-5);
        }
    }

    #[test]
    fn bearing_innovation_wraps_around() {
        // Landmark almost behind the robot, slightly to its right: predicted bearing -3.0.
        let l = Point2::new(5.0 * (-3.0f64).cos(), 5.0 * (-3.0f64).sin());
        let prior = PriorMap::independent(&[(1, l)], 1e-3, Pose2::identity());
        let mut ekf = EkfSlam::from_prior(
            EkfConfig {
                gate_chi2_2dof: None,
                ..EkfConfig::default()
            },
            &prior,
        )
        .unwrap();
        let info = ekf.update(&obs(1, 5.0, 3.0)).unwrap();
        let expected = 6.0 - std::f64::consts::TAU; // 3.0 - (-3.0) wrapped: -0.283
        assert!(
            (info.innovation.y - expected).abs() < 1e-9,
            "{}",
            info.innovation
        );
        assert!(info.innovation.x.abs() < 1e-9);
    }

    #[test]
    fn joseph_update_matches_dense_formula() {
        let mut ekf = two_landmark_filter(EkfConfig::default());
        ekf.predict(&pose(0.5, 0.1, 0.2), 1.0).unwrap();
        let before = ekf.snapshot();
        let o = obs(9, 3.9, 1.2);
        let info = ekf.update(&o).unwrap();
        // Dense reference: full H, K, Joseph form.
        let l = Vector2::new(before.landmarks_m[2], before.landmarks_m[3]);
        let (_, h_r, h_l) = measurement_model(&before.map_from_robot, &l).unwrap();
        let mut h = DMatrix::<f64>::zeros(2, 7);
        h.view_mut((0, 0), (2, 3)).copy_from(&h_r);
        h.view_mut((0, 5), (2, 2)).copy_from(&h_l);
        let r = DMatrix::from_row_slice(2, 2, &[0.01, 0.0, 0.0, 1e-4]);
        let p = &before.covariance;
        let s = &h * p * h.transpose() + &r;
        let k = p * h.transpose() * s.clone().try_inverse().unwrap();
        let ikh = DMatrix::<f64>::identity(7, 7) - &k * &h;
        let expected = &ikh * p * ikh.transpose() + &k * &r * k.transpose();
        assert!((ekf.covariance() - &expected).amax() < 1e-12);
        let nu = DVector::from_column_slice(info.innovation.as_slice());
        let d2 = (nu.transpose() * s.try_inverse().unwrap() * &nu)[(0, 0)];
        assert!((d2 - info.mahalanobis_sq).abs() < 1e-9);
        let dx = &k * nu;
        let expected_pose = before.map_from_robot * exp(&Vector3::new(dx[0], dx[1], dx[2]));
        assert!((log(&(ekf.map_from_robot().inverse() * expected_pose))).norm() < 1e-12);
        assert!((ekf.landmarks()[0].position_m.x - (3.0 + dx[3])).abs() < 1e-12);
    }

    #[test]
    fn joseph_form_keeps_covariance_symmetric_and_psd_over_many_updates() {
        use rand::{RngExt, SeedableRng};
        let cfg = EkfConfig {
            unmapped_landmarks: UnmappedLandmarks::Add,
            gate_chi2_2dof: None,
            ..EkfConfig::default()
        };
        // Landmarks pinned to 1e-9 m^2 next to new ones at 1e4 m^2: badly conditioned.
        let prior = PriorMap::independent(
            &[(1, Point2::new(2.0, 0.0)), (2, Point2::new(0.0, 2.0))],
            3e-5,
            Pose2::identity(),
        );
        let mut ekf = EkfSlam::from_prior(cfg, &prior).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for step in 0..400 {
            ekf.predict(&pose(0.0, 0.0, 0.05), 0.05).unwrap();
            let tag = [1u32, 2, 3, 4][step % 4];
            let bearing = rng.random_range(-3.1..3.1);
            let _ = ekf.update(&obs(tag, rng.random_range(1.0..3.0), bearing));
            let c = ekf.covariance();
            assert_eq!(c, &c.transpose(), "step {step}: not exactly symmetric");
        }
        let eig = ekf.covariance().clone().symmetric_eigen();
        assert!(
            eig.eigenvalues.min() > -1e-12 * eig.eigenvalues.max(),
            "{}",
            eig.eigenvalues
        );
    }

    #[test]
    fn gate_rejects_an_outlier_and_leaves_the_state_alone() {
        let mut ekf = two_landmark_filter(EkfConfig {
            on_map_load_position_uncertainty_m: 0.05,
            on_map_load_heading_uncertainty_rad: 0.01,
            ..EkfConfig::default()
        });
        let x = ekf.map_from_robot();
        let (z, _, _) = measurement_model(&x, &Vector2::new(3.0, 1.0)).unwrap();
        let before = ekf.snapshot();
        assert_eq!(
            ekf.update(&obs(7, z.x + 3.0, z.y)),
            Err(RejectReason::Gated)
        );
        assert_eq!(ekf.snapshot(), before);
        // A consistent observation passes.
        let info = ekf.update(&obs(7, z.x + 0.05, z.y - 0.01)).unwrap();
        assert!(info.mahalanobis_sq < 13.8);
    }

    #[test]
    fn bad_observations_are_rejected() {
        let mut ekf = two_landmark_filter(EkfConfig {
            use_observation_covariance: true,
            ..EkfConfig::default()
        });
        assert_eq!(
            ekf.update(&obs(7, f64::NAN, 0.0)),
            Err(RejectReason::NonFinite)
        );
        assert_eq!(ekf.update(&obs(7, 0.05, 0.0)), Err(RejectReason::BadRange));
        let mut o = obs(7, 2.5, 0.0);
        o.covariance = Matrix2::new(0.01, 0.0, 0.0, -1e-4);
        assert_eq!(ekf.update(&o), Err(RejectReason::BadCovariance));
        assert_eq!(
            ekf.predict(&pose(f64::INFINITY, 0.0, 0.0), 0.1),
            Err(RejectReason::NonFinite)
        );
        assert_eq!(
            ekf.predict(&pose(0.1, 0.0, 0.0), -0.1),
            Err(RejectReason::TimeWentBackwards)
        );
    }

    #[test]
    fn position_converges_with_two_known_landmarks() {
        // Reference test idea: two beacons, 10 iterations, within 1 m and 0.02 rad.
        let truth = pose(1.0, 0.5, 0.2);
        let landmarks = [
            (1u32, Point2::new(4.0, 2.0)),
            (2u32, Point2::new(-1.0, 3.0)),
        ];
        let prior = PriorMap::independent(&landmarks, 3e-5, Pose2::identity());
        let cfg = EkfConfig {
            gate_chi2_2dof: None,
            ..EkfConfig::default()
        };
        let mut ekf = EkfSlam::from_prior(cfg, &prior).unwrap();
        for _ in 0..10 {
            ekf.predict(&Pose2::identity(), 0.1).unwrap();
            for (id, l) in &landmarks {
                let (z, _, _) = measurement_model(&truth, &l.coords).unwrap();
                ekf.update(&obs(*id, z.x, z.y)).unwrap();
            }
        }
        let err = log(&(truth.inverse() * ekf.map_from_robot()));
        assert!(err.xy().norm() < 1.0 && err.z.abs() < 0.02, "{err}");
    }
}
