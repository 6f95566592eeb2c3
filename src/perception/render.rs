//! The synthetic tag renderer: a pure function from (camera, robot pose, tags) to an image.
//!
//! In: a [`RigCamera`] (model with distortion + mounting), the robot pose `world_from_robot`
//! (planar: `base_link` at ground level), tags as vertical squares in the world, and
//! [`RenderOptions`]. Out: a [`GrayImage`] in which each visible tag shows its real bit pattern
//! (from libapriltag's family tables, see [`FamilyLayout::cells`]) on a white paper margin, over
//! a uniform background.
//!
//! Each pixel is ray-cast through the camera model (so pinhole and fisheye distortion are exact,
//! not approximated by warping) with `supersampling`^2 samples, then optionally blurred,
//! exposed and corrupted with Gaussian noise. Only pixels near each tag's projection are
//! ray-cast, so the cost scales with the tags' image area.

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::family::FamilyLayout;
use super::image::GrayImage;
use super::rig::RigCamera;
use crate::geometry::Pose2;

/// A tag in the world: a vertical square facing horizontally.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldTag {
    /// Tag id in the family being rendered.
    pub id: u32,
    /// Tag centre in the world frame, metres (z = height above the ground).
    pub centre_world_m: Point3<f64>,
    /// Direction the printed face points to (its outward normal), world yaw in radians.
    pub facing_rad: f64,
    /// Black border edge, metres.
    pub size_m: f64,
}

impl WorldTag {
    /// The tag's frame in the world: origin at the centre, x to the right and y down as seen
    /// from the front, z into the tag (the frame [`super::pose`] estimates).
    pub fn world_from_tag(&self) -> Isometry3<f64> {
        let n = Vector3::new(self.facing_rad.cos(), self.facing_rad.sin(), 0.0);
        let z = -n;
        let y = -Vector3::z();
        let x = y.cross(&z);
        let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
        let rot =
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m));
        Isometry3::from_parts(Translation3::from(self.centre_world_m.coords), rot)
    }
}

/// Image formation settings.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Samples per pixel along each axis (1..=8).
    pub supersampling: u32,
    /// Radiance of the background (0 = black, 1 = white) before exposure.
    pub background: f64,
    /// Radiance of the tag's black cells.
    pub black: f64,
    /// Radiance of the tag's white cells and paper margin.
    pub white: f64,
    /// White paper around the pattern, in cells (1 is plenty for detection).
    pub paper_margin_cells: f64,
    /// Exposure gain applied to radiance (values above 1 saturate highlights).
    pub exposure: f64,
    /// Gaussian blur sigma in pixels (0 = none), applied before noise.
    pub blur_sigma_px: f64,
    /// Standard deviation of additive Gaussian noise, grey levels (0 = none).
    pub noise_std: f64,
    /// Seed of the noise generator (ChaCha8), so renders are reproducible.
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            supersampling: 3,
            background: 0.5,
            black: 0.08,
            white: 0.92,
            paper_margin_cells: 1.0,
            exposure: 1.0,
            blur_sigma_px: 0.0,
            noise_std: 0.0,
            seed: 0,
        }
    }
}

/// Why a scene could not be rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// An option is out of range.
    #[error("render option `{field}` = {value} is invalid: expected {expected}")]
    Option {
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// A tag has a non-finite pose or non-positive size.
    #[error("tag {id}: {what}")]
    Tag { id: u32, what: &'static str },
    /// A tag id is not in the family.
    #[error("tag {id} is not in {family} ({count} ids)")]
    UnknownId {
        id: u32,
        family: &'static str,
        count: usize,
    },
}

impl RenderOptions {
    fn validate(&self) -> Result<(), RenderError> {
        let bad = |field, value: f64, expected| {
            Err(RenderError::Option {
                field,
                value,
                expected,
            })
        };
        if !(1..=8).contains(&self.supersampling) {
            return bad("supersampling", f64::from(self.supersampling), "1..=8");
        }
        for (field, v) in [
            ("background", self.background),
            ("black", self.black),
            ("white", self.white),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(field, v, "a radiance in [0, 1]");
            }
        }
        if !(self.paper_margin_cells.is_finite() && (0.0..=10.0).contains(&self.paper_margin_cells))
        {
            return bad(
                "paper_margin_cells",
                self.paper_margin_cells,
                "a number in [0, 10]",
            );
        }
        if !(self.exposure.is_finite() && self.exposure > 0.0) {
            return bad("exposure", self.exposure, "a positive finite gain");
        }
        if !(self.blur_sigma_px.is_finite() && (0.0..=20.0).contains(&self.blur_sigma_px)) {
            return bad("blur_sigma_px", self.blur_sigma_px, "a number in [0, 20]");
        }
        if !(self.noise_std.is_finite() && self.noise_std >= 0.0) {
            return bad("noise_std", self.noise_std, "a non-negative finite number");
        }
        Ok(())
    }
}

/// A tag prepared for ray casting, in the camera optical frame.
struct PreparedTag {
    /// Centre, optical frame.
    centre: Vector3<f64>,
    /// Unit normal pointing out of the printed face.
    normal: Vector3<f64>,
    /// Unit vectors of the pattern's columns (right) and rows (down).
    right: Vector3<f64>,
    down: Vector3<f64>,
    /// Half the side of the paper square, metres.
    half_extent: f64,
    /// Cell size, metres.
    cell_m: f64,
    /// Offset (in cells) from the paper edge to the pattern's first cell.
    margin_cells: f64,
    /// Pattern cells, `total_width`^2, radiance.
    cells: Vec<f64>,
    total_width: usize,
    /// Pixel bounding box [x0, x1) x [y0, y1).
    bbox: (usize, usize, usize, usize),
}

impl PreparedTag {
    /// Distance along `ray` (unit, from the optical centre) to the printed face and the
    /// radiance there, or `None` if the ray misses it (or hits its back).
    fn hit(&self, ray: &Vector3<f64>) -> Option<(f64, f64)> {
        let denom = self.normal.dot(ray);
        if denom >= -1e-12 {
            return None; // parallel, or the back of the tag
        }
        let t = self.normal.dot(&self.centre) / denom;
        if t <= 0.0 {
            return None;
        }
        let rel = ray * t - self.centre;
        let a = rel.dot(&self.right);
        let b = rel.dot(&self.down);
        if a.abs() > self.half_extent || b.abs() > self.half_extent {
            return None;
        }
        let col = ((a + self.half_extent) / self.cell_m - self.margin_cells).floor();
        let row = ((b + self.half_extent) / self.cell_m - self.margin_cells).floor();
        let tw = self.total_width as f64;
        let value = if col >= 0.0 && row >= 0.0 && col < tw && row < tw {
            self.cells
                .get(row as usize * self.total_width + col as usize)
                .copied()
                .unwrap_or(0.0)
        } else {
            f64::NAN // paper margin: resolved by the caller to `white`
        };
        Some((t, value))
    }
}

/// Renders what `camera` sees from `world_from_robot`: the `tags` (ids of `family`) as vertical
/// squares, see the module doc. Deterministic for given options (noise is seeded).
pub fn render(
    camera: &RigCamera,
    world_from_robot: &Pose2,
    family: &FamilyLayout,
    tags: &[WorldTag],
    options: &RenderOptions,
) -> Result<GrayImage, RenderError> {
    options.validate()?;
    let model = &camera.model;
    let (w, h) = (model.width as usize, model.height as usize);
    let world_from_base = Isometry3::from_parts(
        Translation3::new(
            world_from_robot.translation.x,
            world_from_robot.translation.y,
            0.0,
        ),
        UnitQuaternion::from_euler_angles(0.0, 0.0, world_from_robot.rotation.angle()),
    );
    let optical_from_world = (world_from_base * camera.base_from_optical).inverse();

    let mut prepared = Vec::new();
    for tag in tags {
        let finite =
            tag.centre_world_m.coords.iter().all(|v| v.is_finite()) && tag.facing_rad.is_finite();
        if !finite {
            return Err(RenderError::Tag {
                id: tag.id,
                what: "pose is not finite",
            });
        }
        if !(tag.size_m.is_finite() && tag.size_m > 0.0) {
            return Err(RenderError::Tag {
                id: tag.id,
                what: "size_m must be positive",
            });
        }
        let cells = family.cells(tag.id).ok_or(RenderError::UnknownId {
            id: tag.id,
            family: family.kind.name(),
            count: family.len(),
        })?;
        let cell_m = tag.size_m / f64::from(family.width_at_border.max(1));
        let total_width = family.total_width.max(1) as usize;
        let half_extent = 0.5 * cell_m * (total_width as f64 + 2.0 * options.paper_margin_cells);
        let optical_from_tag = optical_from_world * tag.world_from_tag();
        let centre = optical_from_tag.translation.vector;
        let right = optical_from_tag.rotation * Vector3::x();
        let down = optical_from_tag.rotation * Vector3::y();
        let normal = -(optical_from_tag.rotation * Vector3::z());
        if normal.dot(&centre) >= 0.0 {
            continue; // seen from behind (or edge-on)
        }
        let Some(bbox) = tag_bbox(
            camera,
            &centre,
            &right,
            &down,
            half_extent,
            options.blur_sigma_px,
        ) else {
            continue;
        };
        let radiance = |c: u8| {
            if c > 127 {
                options.white
            } else {
                options.black
            }
        };
        prepared.push(PreparedTag {
            centre,
            normal,
            right,
            down,
            half_extent,
            cell_m,
            margin_cells: options.paper_margin_cells,
            cells: cells.into_iter().map(radiance).collect(),
            total_width,
            bbox,
        });
    }

    let mut radiance = vec![options.background; w * h];
    let s = options.supersampling as usize;
    let inv_s = 1.0 / s as f64;
    // Rays through pixel corners, unprojected once each (lazily) and interpolated bilinearly for
    // the sub-samples inside a pixel: the camera model is smooth at pixel scale, so this is
    // accurate to far below a pixel and saves (s^2 - 1) of every s^2 unprojections.
    let mut corners = CornerRays::new(w, h);
    let mut active: Vec<&PreparedTag> = Vec::with_capacity(prepared.len());
    let mut here: Vec<&PreparedTag> = Vec::with_capacity(prepared.len());
    for (y, row) in radiance.chunks_exact_mut(w).enumerate() {
        active.clear();
        active.extend(prepared.iter().filter(|t| t.bbox.2 <= y && y < t.bbox.3));
        if active.is_empty() {
            continue;
        }
        let x0 = active.iter().map(|t| t.bbox.0).min().unwrap_or(0);
        let x1 = active.iter().map(|t| t.bbox.1).max().unwrap_or(0);
        for (x, px) in row.iter_mut().enumerate().take(x1).skip(x0) {
            here.clear();
            here.extend(active.iter().filter(|t| t.bbox.0 <= x && x < t.bbox.1));
            if here.is_empty() {
                continue;
            }
            let quad = [
                corners.get(model, x, y),
                corners.get(model, x + 1, y),
                corners.get(model, x, y + 1),
                corners.get(model, x + 1, y + 1),
            ];
            let mut sum = 0.0;
            for sy in 0..s {
                for sx in 0..s {
                    let fx = (sx as f64 + 0.5) * inv_s;
                    let fy = (sy as f64 + 0.5) * inv_s;
                    let ray = match quad {
                        [Some(a), Some(b), Some(c), Some(d)] => Some(
                            a * ((1.0 - fx) * (1.0 - fy))
                                + b * (fx * (1.0 - fy))
                                + c * ((1.0 - fx) * fy)
                                + d * (fx * fy),
                        ),
                        _ => model.unproject(Point2::new(x as f64 - 0.5 + fx, y as f64 - 0.5 + fy)),
                    };
                    let value = ray
                        .and_then(|ray| {
                            here.iter()
                                .filter_map(|t| t.hit(&ray))
                                .min_by(|a, b| a.0.total_cmp(&b.0))
                        })
                        .map(|(_, v)| if v.is_nan() { options.white } else { v })
                        .unwrap_or(options.background);
                    sum += value;
                }
            }
            *px = sum * inv_s * inv_s;
        }
    }

    if options.blur_sigma_px > 0.0 {
        gaussian_blur(&mut radiance, w, h, options.blur_sigma_px);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let noise = Normal::new(0.0, options.noise_std.max(f64::MIN_POSITIVE)).ok();
    let pixels = radiance
        .iter()
        .map(|r| {
            let mut v = r * options.exposure * 255.0;
            if options.noise_std > 0.0
                && let Some(n) = &noise
            {
                v += n.sample(&mut rng);
            }
            v.round().clamp(0.0, 255.0) as u8
        })
        .collect();
    Ok(GrayImage::from_vec(w, h, pixels).unwrap_or_else(|| GrayImage::filled(w, h, 0)))
}

/// The pixel box to ray-cast for a tag: its paper outline projected (dense samples, so
/// distortion-curved edges are covered), padded. The whole image if part of the outline does
/// not project; `None` if nothing of it can be in view.
fn tag_bbox(
    camera: &RigCamera,
    centre: &Vector3<f64>,
    right: &Vector3<f64>,
    down: &Vector3<f64>,
    half: f64,
    blur: f64,
) -> Option<(usize, usize, usize, usize)> {
    let model = &camera.model;
    let (w, h) = (model.width as f64, model.height as f64);
    const N: usize = 16;
    let mut pts = Vec::with_capacity(4 * N);
    for i in 0..N {
        let f = -1.0 + 2.0 * i as f64 / N as f64;
        for (a, b) in [(f, -1.0), (1.0, f), (-f, 1.0), (-1.0, -f)] {
            pts.push(centre + right * (a * half) + down * (b * half));
        }
    }
    let projected: Vec<Option<Point2<f64>>> = pts.iter().map(|p| model.project(p)).collect();
    if projected.iter().all(Option::is_none) {
        return None;
    }
    if projected.iter().any(Option::is_none) {
        return Some((0, model.width as usize, 0, model.height as usize));
    }
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in projected.into_iter().flatten() {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    let pad = 2.0 + 3.0 * blur;
    let clamp = |v: f64, hi: f64| v.clamp(0.0, hi) as usize;
    let bbox = (
        clamp((x0 - pad).floor(), w),
        clamp((x1 + pad).ceil() + 1.0, w),
        clamp((y0 - pad).floor(), h),
        clamp((y1 + pad).ceil() + 1.0, h),
    );
    (bbox.0 < bbox.1 && bbox.2 < bbox.3).then_some(bbox)
}

/// Unit rays through the pixel corners (corner (i, j) is at pixel coordinates
/// (i - 0.5, j - 0.5)), computed on first use.
struct CornerRays {
    stride: usize,
    rays: Vec<Option<Option<Vector3<f64>>>>,
}

impl CornerRays {
    fn new(w: usize, h: usize) -> Self {
        CornerRays {
            stride: w + 1,
            rays: vec![None; (w + 1) * (h + 1)],
        }
    }

    fn get(
        &mut self,
        model: &super::camera::CameraModel,
        i: usize,
        j: usize,
    ) -> Option<Vector3<f64>> {
        let slot = self.rays.get_mut(j * self.stride + i)?;
        *slot.get_or_insert_with(|| model.unproject(Point2::new(i as f64 - 0.5, j as f64 - 0.5)))
    }
}

/// Separable Gaussian blur in place (edges clamped).
fn gaussian_blur(buf: &mut [f64], w: usize, h: usize, sigma: f64) {
    let radius = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let norm: f64 = kernel.iter().sum();
    let kernel: Vec<f64> = kernel.iter().map(|k| k / norm).collect();
    let mut tmp = vec![0.0; buf.len()];
    let clampi = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (k, kv) in kernel.iter().enumerate() {
                let xx = clampi(x as isize + k as isize - radius, w);
                acc += kv * buf.get(y * w + xx).copied().unwrap_or(0.0);
            }
            if let Some(t) = tmp.get_mut(y * w + x) {
                *t = acc;
            }
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (k, kv) in kernel.iter().enumerate() {
                let yy = clampi(y as isize + k as isize - radius, h);
                acc += kv * tmp.get(yy * w + x).copied().unwrap_or(0.0);
            }
            if let Some(b) = buf.get_mut(y * w + x) {
                *b = acc;
            }
        }
    }
}

/// Where the corners of `tag`'s black border square appear in `camera` from
/// `world_from_robot` (OpenCV pixel convention, in [`super::Detection::corners_px`] order), or
/// `None` if a corner does not project. Ground truth for tests and simulation.
pub fn project_tag_corners(
    camera: &RigCamera,
    world_from_robot: &Pose2,
    tag: &WorldTag,
) -> Option<[Point2<f64>; 4]> {
    let world_from_base = Isometry3::from_parts(
        Translation3::new(
            world_from_robot.translation.x,
            world_from_robot.translation.y,
            0.0,
        ),
        UnitQuaternion::from_euler_angles(0.0, 0.0, world_from_robot.rotation.angle()),
    );
    let optical_from_tag =
        (world_from_base * camera.base_from_optical).inverse() * tag.world_from_tag();
    let obj = super::pose::tag_object_points(tag.size_m);
    let mut out = [Point2::origin(); 4];
    for (o, p) in out.iter_mut().zip(obj.iter()) {
        let q = optical_from_tag * p;
        if q.z <= 0.0 && !camera.model.distortion.is_fisheye() {
            return None;
        }
        *o = camera.model.project(&q.coords)?;
    }
    Some(out)
}
