//! Camera models: intrinsics and lens distortion (pinhole with plumb_bob or rational_polynomial,
//! equidistant fisheye), projection and unprojection in our own code (used by the renderer),
//! and corner undistortion through OpenCV (used by pose estimation).
//!
//! Frames: points are in the camera **optical** frame (REP-103: z forward, x right, y down).
//! Pixels use OpenCV's convention: the centre of pixel (u, v) is at (u, v), u to the right,
//! v down. Formulas are OpenCV's (`calib3d` and `cv::fisheye`), so a calibration from
//! OpenCV or ROS `camera_calibration` means the same here.

use nalgebra::{Matrix2, Matrix3, Point2, Vector2, Vector3};
use opencv::core::{Mat, Point2d, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;

/// Lens distortion, with coefficients in OpenCV's order.
#[derive(Clone, Debug, PartialEq)]
pub enum Distortion {
    /// No distortion (a rectified image).
    None,
    /// ROS `plumb_bob`: Brown-Conrady radial-tangential (k1, k2, p1, p2, k3).
    PlumbBob([f64; 5]),
    /// ROS `rational_polynomial`: (k1, k2, p1, p2, k3, k4, k5, k6), radial term
    /// (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6).
    RationalPolynomial([f64; 8]),
    /// ROS `equidistant` / OpenCV fisheye (Kannala-Brandt): (k1, k2, k3, k4) with
    /// theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8).
    Equidistant([f64; 4]),
}

impl Distortion {
    /// The ROS `distortion_model` name.
    pub fn model_name(&self) -> &'static str {
        match self {
            Distortion::None | Distortion::PlumbBob(_) => "plumb_bob",
            Distortion::RationalPolynomial(_) => "rational_polynomial",
            Distortion::Equidistant(_) => "equidistant",
        }
    }

    /// The coefficients as OpenCV expects them (plumb_bob zeros for `None`).
    pub fn coefficients(&self) -> Vec<f64> {
        match self {
            Distortion::None => vec![0.0; 5],
            Distortion::PlumbBob(k) => k.to_vec(),
            Distortion::RationalPolynomial(k) => k.to_vec(),
            Distortion::Equidistant(k) => k.to_vec(),
        }
    }

    /// True for the fisheye model.
    pub fn is_fisheye(&self) -> bool {
        matches!(self, Distortion::Equidistant(_))
    }
}

/// Errors computing with a camera model (calibration file errors are [`super::CalibError`]).
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// OpenCV refused the input.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    /// A point could not be undistorted (outside the model's valid region).
    #[error("point ({u:.1}, {v:.1}) px cannot be undistorted with this camera model")]
    Undistort { u: f64, v: f64 },
}

/// A calibrated camera: image size, intrinsic matrix and distortion.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraModel {
    /// Camera name (from the calibration file's `camera_name`).
    pub name: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels (OpenCV convention).
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// Skew K[0][1] (almost always 0).
    pub skew: f64,
    /// Lens distortion.
    pub distortion: Distortion,
    /// Largest normalized radius (pinhole: |(x/z, y/z)|; fisheye: angle from the axis in
    /// radians) at which the model is trusted: 1.25 x the value at the farthest image corner.
    /// Beyond it polynomial distortion models can fold back into the image.
    max_radius: f64,
}

/// Why camera parameters do not make a usable model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is NaN or infinite.
    #[error("intrinsics and distortion coefficients must be finite")]
    NonFinite,
    /// fx or fy is zero or negative.
    #[error("focal lengths must be positive (fx = {fx}, fy = {fy})")]
    NonPositiveFocal { fx: f64, fy: f64 },
    /// Width or height is zero.
    #[error("image size must be positive ({width}x{height})")]
    ZeroSize { width: u32, height: u32 },
    /// An image corner cannot be unprojected.
    #[error(
        "the distortion cannot be inverted at pixel ({u:.1}, {v:.1}): it is too strong for this image size"
    )]
    NotInvertible { u: f64, v: f64 },
    /// The radial distortion stops increasing inside the image: rays at different angles
    /// land on the same pixel radius (the lens model folds back into the image).
    #[error(
        "the radial distortion folds back inside the image: the distorted radius stops increasing at normalized radius {fold_radius:.4} ({fold_deg:.1} deg off axis), but the image reaches {image_radius:.4}; the coefficients do not describe a real lens over this image"
    )]
    FoldsBack {
        /// Undistorted radius (pinhole: |(x/z, y/z)|; fisheye: theta in radians) of the fold.
        fold_radius: f64,
        /// The same as an angle off the optical axis, degrees.
        fold_deg: f64,
        /// The largest undistorted radius the image corners and edges reach.
        image_radius: f64,
    },
}

/// Samples of the radial profile checked for monotonicity over the model's trusted region.
const MONOTONIC_SAMPLES: usize = 4096;

/// The pinhole part of a camera matrix K = [fx s cx; 0 fy cy; 0 0 1], pixels (OpenCV
/// convention: the centre of the top-left pixel is (0, 0)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinhole {
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
}

impl CameraModel {
    /// Builds a model and computes its valid region. `None` if the parameters are not usable;
    /// [`Self::try_new`] says why.
    pub fn new(
        name: impl Into<String>,
        width: u32,
        height: u32,
        pinhole: Pinhole,
        distortion: Distortion,
    ) -> Option<Self> {
        Self::try_new(name, width, height, pinhole, distortion).ok()
    }

    /// Builds a model and computes its valid region: refused if the parameters are not finite,
    /// a focal length is not positive, the size is zero, an image corner cannot be unprojected
    /// (a distortion so strong that the model is not invertible over the image), or the
    /// radial distortion is not strictly increasing out to the image corners (it folds back
    /// inside the image). The trusted region ends 25 % beyond the farthest corner, or earlier
    /// where the profile stops increasing. Tangential terms are small and not part of the
    /// monotonicity check.
    pub fn try_new(
        name: impl Into<String>,
        width: u32,
        height: u32,
        pinhole: Pinhole,
        distortion: Distortion,
    ) -> Result<Self, ModelError> {
        let Pinhole { fx, fy, cx, cy } = pinhole;
        let finite = [fx, fy, cx, cy].iter().all(|v| v.is_finite())
            && distortion.coefficients().iter().all(|v| v.is_finite());
        if !finite {
            return Err(ModelError::NonFinite);
        }
        if fx <= 0.0 || fy <= 0.0 {
            return Err(ModelError::NonPositiveFocal { fx, fy });
        }
        if width == 0 || height == 0 {
            return Err(ModelError::ZeroSize { width, height });
        }
        let mut model = CameraModel {
            name: name.into(),
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            skew: 0.0,
            distortion,
            max_radius: f64::INFINITY,
        };
        let (w, h) = (f64::from(width) - 0.5, f64::from(height) - 0.5);
        let mut r_max: f64 = 0.0;
        for (u, v) in [
            (-0.5, -0.5),
            (w, -0.5),
            (-0.5, h),
            (w, h),
            (w / 2.0, -0.5),
            (-0.5, h / 2.0),
        ] {
            let d = model.normalized_distorted(Point2::new(u, v));
            let r = model
                .undistort_radius(d)
                .ok_or(ModelError::NotInvertible { u, v })?;
            r_max = r_max.max(r);
        }
        let trusted = if model.distortion.is_fisheye() {
            (1.25 * r_max).min(std::f64::consts::PI * 0.95)
        } else {
            1.25 * r_max
        };
        model.max_radius = match model.first_fold(trusted) {
            Some(fold) if fold <= r_max => {
                let fold_deg = if model.distortion.is_fisheye() {
                    fold.to_degrees()
                } else {
                    fold.atan().to_degrees()
                };
                return Err(ModelError::FoldsBack {
                    fold_radius: fold,
                    fold_deg,
                    image_radius: r_max,
                });
            }
            Some(fold) => fold,
            None => trusted,
        };
        Ok(model)
    }

    /// The radial profile: the distorted radius as a function of the undistorted one
    /// (pinhole: normalized radius times the radial term; fisheye: theta_d(theta)).
    fn radial_profile(&self, r: f64) -> f64 {
        match &self.distortion {
            Distortion::None => r,
            Distortion::PlumbBob(k) => {
                let r2 = r * r;
                r * (1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4])))
            }
            Distortion::RationalPolynomial(k) => {
                let r2 = r * r;
                r * (1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4])))
                    / (1.0 + r2 * (k[5] + r2 * (k[6] + r2 * k[7])))
            }
            Distortion::Equidistant(k) => {
                let t2 = r * r;
                r * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))
            }
        }
    }

    /// The smallest sampled radius in `(0, up_to]` after which the radial profile stops
    /// strictly increasing (a maximum, a pole or NaN), or `None` if it increases throughout.
    fn first_fold(&self, up_to: f64) -> Option<f64> {
        let mut prev = self.radial_profile(0.0);
        for i in 1..=MONOTONIC_SAMPLES {
            let r = up_to * i as f64 / MONOTONIC_SAMPLES as f64;
            let f = self.radial_profile(r);
            // A NaN profile counts as a fold too.
            if f.is_nan() || f <= prev {
                return Some(up_to * (i - 1) as f64 / MONOTONIC_SAMPLES as f64);
            }
            prev = f;
        }
        None
    }

    /// A distortion-free pinhole camera.
    pub fn pinhole(
        name: &str,
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Option<Self> {
        CameraModel::new(
            name,
            width,
            height,
            Pinhole { fx, fy, cx, cy },
            Distortion::None,
        )
    }

    /// The intrinsic matrix K.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0,
        )
    }

    /// Mean focal length in pixels (used by the noise model).
    pub fn focal_px(&self) -> f64 {
        0.5 * (self.fx + self.fy)
    }

    /// Projects a point in the optical frame to pixels, with distortion. `None` behind the
    /// camera (pinhole: z <= 0) or outside the model's valid region.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        let d = match &self.distortion {
            Distortion::Equidistant(k) => {
                let rho = (p.x * p.x + p.y * p.y).sqrt();
                let theta = rho.atan2(p.z);
                if theta > self.max_radius {
                    return None;
                }
                if rho < 1e-15 {
                    Vector2::zeros()
                } else {
                    let t2 = theta * theta;
                    let theta_d =
                        theta * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))));
                    Vector2::new(p.x, p.y) * (theta_d / rho)
                }
            }
            _ => {
                if p.z <= 1e-12 {
                    return None;
                }
                let n = Vector2::new(p.x / p.z, p.y / p.z);
                if n.norm() > self.max_radius {
                    return None;
                }
                self.distort_pinhole(n)
            }
        };
        Some(Point2::new(
            self.fx * d.x + self.skew * d.y + self.cx,
            self.fy * d.y + self.cy,
        ))
    }

    /// The unit ray (optical frame) through pixel `px`. `None` if the pixel is outside the
    /// model's invertible region.
    pub fn unproject(&self, px: Point2<f64>) -> Option<Vector3<f64>> {
        let d = self.normalized_distorted(px);
        match &self.distortion {
            Distortion::Equidistant(_) => {
                let theta_d = d.norm();
                let theta = self.undistort_radius(d)?;
                if theta > self.max_radius {
                    return None;
                }
                if theta_d < 1e-15 {
                    return Some(Vector3::z());
                }
                let s = theta.sin() / theta_d;
                Some(Vector3::new(d.x * s, d.y * s, theta.cos()))
            }
            _ => {
                let n = self.undistort_pinhole(d)?;
                if n.norm() > self.max_radius {
                    return None;
                }
                Some(Vector3::new(n.x, n.y, 1.0).normalize())
            }
        }
    }

    /// Pixel -> distorted normalized coordinates (K^-1, skew included).
    fn normalized_distorted(&self, px: Point2<f64>) -> Vector2<f64> {
        let y = (px.y - self.cy) / self.fy;
        let x = (px.x - self.cx - self.skew * y) / self.fx;
        Vector2::new(x, y)
    }

    /// OpenCV's pinhole distortion of normalized coordinates.
    fn distort_pinhole(&self, n: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let (k1, k2, p1, p2, k3, k4, k5, k6) = match &self.distortion {
            Distortion::PlumbBob(k) => (k[0], k[1], k[2], k[3], k[4], 0.0, 0.0, 0.0),
            Distortion::RationalPolynomial(k) => (k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]),
            _ => return n,
        };
        let radial =
            (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6)));
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Inverts [`Self::distort_pinhole`] by Newton's method (numeric Jacobian).
    fn undistort_pinhole(&self, d: Vector2<f64>) -> Option<Vector2<f64>> {
        if matches!(self.distortion, Distortion::None) {
            return Some(d);
        }
        let mut n = d;
        for _ in 0..50 {
            let f = self.distort_pinhole(n) - d;
            if f.norm() < 1e-13 {
                return Some(n);
            }
            let h = 1e-7;
            let jx = (self.distort_pinhole(n + Vector2::new(h, 0.0)) - self.distort_pinhole(n)) / h;
            let jy = (self.distort_pinhole(n + Vector2::new(0.0, h)) - self.distort_pinhole(n)) / h;
            let j = Matrix2::from_columns(&[jx, jy]);
            let step = j.try_inverse()? * f;
            n -= step;
            if !n.x.is_finite() || !n.y.is_finite() {
                return None;
            }
        }
        let f = self.distort_pinhole(n) - d;
        (f.norm() < 1e-9).then_some(n)
    }

    /// The undistorted radius for distorted normalized coordinates `d`: |n| for pinhole,
    /// the angle theta for fisheye. `None` if Newton's method does not converge.
    fn undistort_radius(&self, d: Vector2<f64>) -> Option<f64> {
        match &self.distortion {
            Distortion::Equidistant(k) => {
                let theta_d = d.norm();
                let g = |t: f64| {
                    let t2 = t * t;
                    t * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))
                };
                let dg = |t: f64| {
                    let t2 = t * t;
                    1.0 + t2
                        * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])))
                };
                let mut t = theta_d.min(std::f64::consts::PI * 0.95);
                for _ in 0..50 {
                    let f = g(t) - theta_d;
                    if f.abs() < 1e-14 {
                        break;
                    }
                    let slope = dg(t);
                    if slope <= 0.0 {
                        return None;
                    }
                    t -= f / slope;
                    if !t.is_finite() || t < 0.0 {
                        return None;
                    }
                }
                ((g(t) - theta_d).abs() < 1e-9 && dg(t) > 0.0).then_some(t)
            }
            _ => self.undistort_pinhole(d).map(|n| n.norm()),
        }
    }

    /// K as an OpenCV matrix.
    pub fn k_mat(&self) -> Result<Mat, CameraError> {
        let k = self.k();
        let rows: [[f64; 3]; 3] = [
            [k[(0, 0)], k[(0, 1)], k[(0, 2)]],
            [k[(1, 0)], k[(1, 1)], k[(1, 2)]],
            [k[(2, 0)], k[(2, 1)], k[(2, 2)]],
        ];
        Ok(Mat::from_slice_2d(&rows)?)
    }

    /// The distortion coefficients as an OpenCV row vector.
    pub fn dist_mat(&self) -> Result<Mat, CameraError> {
        let c = self.distortion.coefficients();
        Ok(Mat::from_slice(&c)?.try_clone()?)
    }

    /// Undistorts pixel points to normalized image coordinates (x/z, y/z) with OpenCV
    /// (`undistortPoints` with 100 iterations, or `fisheye::undistortPoints`).
    pub fn undistort_to_normalized(
        &self,
        pixels: &[Point2<f64>],
    ) -> Result<Vec<Point2<f64>>, CameraError> {
        let src: Vector<Point2d> = pixels.iter().map(|p| Point2d::new(p.x, p.y)).collect();
        let mut dst: Vector<Point2d> = Vector::new();
        let k = self.k_mat()?;
        let d = self.dist_mat()?;
        let criteria = TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            100,
            1e-14,
        )?;
        let none = opencv::core::no_array();
        if self.distortion.is_fisheye() {
            opencv::calib3d::fisheye_undistort_points(
                &src, &mut dst, &k, &d, &none, &none, criteria,
            )?;
        } else {
            opencv::calib3d::undistort_points_iter(&src, &mut dst, &k, &d, &none, &none, criteria)?;
        }
        let out: Vec<Point2<f64>> = dst.iter().map(|p| Point2::new(p.x, p.y)).collect();
        for (o, p) in out.iter().zip(pixels) {
            if !(o.x.is_finite() && o.y.is_finite()) {
                return Err(CameraError::Undistort { u: p.x, v: p.y });
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plumb() -> CameraModel {
        CameraModel::new(
            "p",
            640,
            480,
            Pinhole {
                fx: 500.0,
                fy: 505.0,
                cx: 319.5,
                cy: 239.5,
            },
            Distortion::PlumbBob([-0.28, 0.09, 0.001, -0.0005, 0.0]),
        )
        .unwrap()
    }

    fn rational() -> CameraModel {
        CameraModel::new(
            "r",
            1280,
            720,
            Pinhole {
                fx: 900.0,
                fy: 900.0,
                cx: 640.0,
                cy: 360.0,
            },
            Distortion::RationalPolynomial([0.3, -0.05, 0.0005, 0.0002, 0.01, 0.6, -0.02, 0.02]),
        )
        .unwrap()
    }

    fn fisheye() -> CameraModel {
        CameraModel::new(
            "f",
            640,
            480,
            Pinhole {
                fx: 230.0,
                fy: 230.0,
                cx: 320.0,
                cy: 240.0,
            },
            Distortion::Equidistant([-0.02, 0.004, -0.001, 0.0002]),
        )
        .unwrap()
    }

    /// Points spread over the field of view, in the optical frame.
    fn grid_points(cam: &CameraModel) -> Vec<Vector3<f64>> {
        let mut pts = Vec::new();
        for i in 0..9 {
            for j in 0..7 {
                let u = (i as f64 + 0.5) / 9.0 * cam.width as f64;
                let v = (j as f64 + 0.5) / 7.0 * cam.height as f64;
                let ray = cam.unproject(Point2::new(u, v)).unwrap();
                pts.push(ray * (1.0 + (i + j) as f64 * 0.3));
            }
        }
        pts
    }

    #[test]
    fn unproject_inverts_project_for_every_model() {
        for cam in [plumb(), rational(), fisheye()] {
            for i in 0..16 {
                for j in 0..12 {
                    let px = Point2::new(
                        i as f64 * 40.0 * cam.width as f64 / 640.0,
                        j as f64 * 40.0 * cam.height as f64 / 480.0,
                    );
                    let ray = cam.unproject(px).unwrap();
                    let back = cam.project(&(ray * 3.0)).unwrap();
                    assert!((back - px).norm() < 1e-6, "{}: {px} -> {back}", cam.name);
                }
            }
        }
    }

    #[test]
    fn projection_matches_opencv_project_points() {
        for cam in [plumb(), rational(), fisheye()] {
            // OpenCV's fisheye model works with x/z, so it cannot represent rays at 90 degrees
            // or more from the axis; ours (atan2) can. Compare where both are defined.
            let pts: Vec<_> = grid_points(&cam)
                .into_iter()
                .filter(|p| p.z > 0.05)
                .collect();
            assert!(pts.len() > 30);
            let obj: Vector<opencv::core::Point3d> = pts
                .iter()
                .map(|p| opencv::core::Point3d::new(p.x, p.y, p.z))
                .collect();
            let mut img: Vector<Point2d> = Vector::new();
            let zero = Mat::from_slice(&[0.0f64, 0.0, 0.0])
                .unwrap()
                .try_clone()
                .unwrap();
            if cam.distortion.is_fisheye() {
                opencv::calib3d::fisheye_project_points_vec_def(
                    &obj,
                    &mut img,
                    &zero,
                    &zero,
                    &cam.k_mat().unwrap(),
                    &cam.dist_mat().unwrap(),
                )
                .unwrap();
            } else {
                opencv::calib3d::project_points_def(
                    &obj,
                    &zero,
                    &zero,
                    &cam.k_mat().unwrap(),
                    &cam.dist_mat().unwrap(),
                    &mut img,
                )
                .unwrap();
            }
            for (p, q) in pts.iter().zip(img.iter()) {
                let ours = cam.project(p).unwrap();
                assert!(
                    (ours - Point2::new(q.x, q.y)).norm() < 1e-6,
                    "{}: {ours} vs {q:?}",
                    cam.name
                );
            }
        }
    }

    #[test]
    fn opencv_undistortion_agrees_with_our_unprojection() {
        for cam in [plumb(), rational(), fisheye()] {
            let pts = grid_points(&cam);
            let pixels: Vec<_> = pts.iter().map(|p| cam.project(p).unwrap()).collect();
            let norm = cam.undistort_to_normalized(&pixels).unwrap();
            for (p, n) in pts.iter().zip(&norm) {
                let expected = Point2::new(p.x / p.z, p.y / p.z);
                // 1e-6 in normalized units is ~5e-4 px.
                assert!(
                    (expected - n).norm() < 1e-6,
                    "{}: {expected} vs {n}",
                    cam.name
                );
            }
        }
    }

    #[test]
    fn points_behind_or_far_outside_the_view_do_not_project() {
        let cam = plumb();
        assert!(cam.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
        assert!(cam.project(&Vector3::new(10.0, 0.0, 1.0)).is_none());
        let f = fisheye();
        assert!(f.project(&Vector3::new(1.0, 0.0, 0.2)).is_some());
        assert!(f.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn a_distortion_that_folds_back_inside_the_image_is_refused() {
        // theta_d = t - 0.35 t^3 + 0.05 t^5 rises to 0.717 at t = 1.21 rad, dips to 0.688 at
        // 1.66 rad and rises again: the image corner (theta_d = 1.0 at f = 400 px) is reached
        // only on the outer branch (t = 2.17 rad), so Newton inverts every corner (the model
        // was accepted before the monotonicity check), and rays 1.21..1.66 rad off axis land
        // at the same radii as rays nearer the axis.
        let fish = Distortion::Equidistant([-0.35, 0.05, 0.0, 0.0]);
        let e = CameraModel::try_new(
            "f",
            640,
            480,
            Pinhole {
                fx: 400.0,
                fy: 400.0,
                cx: 319.5,
                cy: 239.5,
            },
            fish,
        )
        .unwrap_err();
        match e {
            ModelError::FoldsBack {
                fold_radius,
                image_radius,
                ..
            } => {
                assert!((fold_radius - 1.208).abs() < 0.01, "{fold_radius}");
                assert!((image_radius - 2.17).abs() < 0.01, "{image_radius}");
            }
            other => panic!("{other}"),
        }
        // A fold just beyond the image is not refused, but the trusted region ends there:
        // r_d = r - 0.22 r^3 peaks at r = 1.231, the corner (r_d = 0.8) is at r = 1.068, so
        // the region (1.25 x 1.068 = 1.335) is cut to the fold.
        let edge = CameraModel::try_new(
            "e",
            640,
            480,
            Pinhole {
                fx: 500.0,
                fy: 500.0,
                cx: 319.5,
                cy: 239.5,
            },
            Distortion::PlumbBob([-0.22, 0.0, 0.0, 0.0, 0.0]),
        )
        .unwrap();
        assert!(
            (edge.max_radius - 1.231).abs() < 0.002,
            "{}",
            edge.max_radius
        );
        assert!(edge.project(&Vector3::new(1.3, 0.0, 1.0)).is_none());
        // The shipped models are monotonic over their images.
        for cam in [plumb(), rational(), fisheye()] {
            assert!(
                cam.first_fold(cam.max_radius * 0.999).is_none(),
                "{}",
                cam.name
            );
        }
    }

    #[test]
    fn invalid_parameters_are_refused() {
        assert!(CameraModel::pinhole("x", 640, 480, 0.0, 500.0, 320.0, 240.0).is_none());
        assert!(CameraModel::pinhole("x", 640, 480, f64::NAN, 500.0, 320.0, 240.0).is_none());
        assert!(CameraModel::pinhole("x", 0, 480, 500.0, 500.0, 320.0, 240.0).is_none());
    }
}
