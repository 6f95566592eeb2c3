//! The perception path of the simulated robot: what each camera sees and what turns it into
//! range/bearing observations, built from a [`Launch`].
//!
//! In: the launch config (`detection:` section, `cameras[i].calibration`, `sim.tag_height_m`)
//! and the simulated world (tag ids, to check them against the family). Out: one
//! [`FrameRenderer`] for [`SimRobot::build`](crate::sensors::sim::SimRobot::build) and one
//! [`FrameDetector`] per camera for the pipeline.
//!
//! - `detection.kind: oracle`: blank frames and the simulation's geometric detections.
//! - `detection.kind: apriltag`: [`TagSceneRenderer`] draws the real tag patterns of the world's
//!   present tags into a mono8 image of each camera's calibrated size (ray cast through the
//!   calibrated model, [`crate::perception::render()`]), and [`AprilTagDetector`] runs
//!   libapriltag, the IPPE pose and the range/bearing model on it
//!   ([`crate::perception::TagObserver`]).
//!
//! Camera geometry: `cameras[i].calibration` is either a rig file (it has a `cameras:` list;
//! the camera of the same name is used, or its only camera, with the rig's 3-D extrinsics and
//! noise model) or a single calibration (ROS or OpenCV YAML). A single calibration carries no
//! extrinsics: the camera then sits at the launch's planar mount (`cameras[i].mount`), level,
//! at the height of the tag centres (`sim.tag_height_m`, 0.5 m without a `sim:` section). The
//! height only decides where tags appear in the simulated image: the range and bearing of the
//! flattened body frame do not depend on it for a level camera. Tag sizes always come from
//! `detection.tag_size_m`, the size the simulated world prints its tags at, never from a rig
//! file, so that a rig written for other tags cannot bias the ranges.

use std::sync::Arc;

use nalgebra::Point3;

use super::config::{DetectorKind, Launch};
use super::stages::{DetectError, FrameDetector};
use crate::config::ConfigError;
use crate::geometry::Pose2;
pub use crate::perception::AprilTagDetector;
use crate::perception::calib::{load_calibration, load_rig};
use crate::perception::rig::mount_from_xyz_rpy;
use crate::perception::{
    CameraRig, DetectorConfig, FamilyKind, FamilyLayout, MeasurementNoise, RenderOptions,
    RigCamera, TagObserver, TagSizes, WorldTag, render,
};
use crate::sensors::sim::{BlankRenderer, FrameRenderError, FrameRenderer, OracleStore, SimWorld};
use crate::sensors::{Frame, FrameError};
use crate::types::{RangeBearing, Stamp};

/// Height of the camera of a single calibration when the launch has no `sim:` section, m:
/// the tags' default height, so the camera looks at them level.
const DEFAULT_CAMERA_HEIGHT_M: f64 = super::config::DEFAULT_TAG_HEIGHT_M;

/// The largest image a simulated camera renders, pixels (2048 x 2048): the renderer keeps
/// about 40 bytes of scratch per pixel.
pub const MAX_RENDER_PIXELS: u64 = 2048 * 2048;

/// Renders the present tags of the simulated world into the frames of one camera.
pub struct CameraRenderer {
    camera: RigCamera,
    family: Arc<FamilyLayout>,
    options: RenderOptions,
}

impl CameraRenderer {
    /// Renders for `camera` (its calibrated model decides the image size), drawing tags of
    /// `family` with `options` (the noise seed is replaced per frame, from camera and stamp).
    pub fn new(camera: RigCamera, family: Arc<FamilyLayout>, options: RenderOptions) -> Self {
        Self {
            camera,
            family,
            options,
        }
    }

    /// The camera rendered for.
    pub fn camera(&self) -> &RigCamera {
        &self.camera
    }

    /// The mono8 frame of camera index `index` at `stamp` from `world_from_robot`.
    pub fn render_frame(
        &self,
        index: usize,
        stamp: Stamp,
        world_from_robot: &Pose2,
        world: &SimWorld,
    ) -> Result<Frame, FrameRenderError> {
        let tags: Vec<WorldTag> = world
            .tags
            .iter()
            .filter(|t| t.present)
            .map(|t| WorldTag {
                id: t.id,
                centre_world_m: Point3::new(t.position.x, t.position.y, t.height_m),
                facing_rad: t.facing_rad,
                size_m: t.size_m,
            })
            .collect();
        let options = RenderOptions {
            // Reproducible and different for every frame.
            seed: self.options.seed
                ^ (stamp.nanos as u64).rotate_left(17)
                ^ (index as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
            ..self.options.clone()
        };
        let image = render(
            &self.camera,
            world_from_robot,
            &self.family,
            &tags,
            &options,
        )
        .map_err(|source| FrameRenderError::Render {
            camera: self.camera.name.clone(),
            source: Box::new(source),
        })?;
        let frame_error = |source| FrameRenderError::Frame {
            camera: self.camera.name.clone(),
            source,
        };
        let (w, h) = (image.width(), image.height());
        let too_large = |what, size| frame_error(FrameError::TooLarge { what, size });
        let w32 = u32::try_from(w).map_err(|_| too_large("width", w))?;
        let h32 = u32::try_from(h).map_err(|_| too_large("height", h))?;
        Frame::mono8(stamp, index, w32, h32, w32, image.into_vec()).map_err(frame_error)
    }
}

/// The [`FrameRenderer`] of the simulated robot with the apriltag detector: one
/// [`CameraRenderer`] per camera, by camera index.
pub struct TagSceneRenderer {
    cameras: Vec<CameraRenderer>,
}

impl TagSceneRenderer {
    /// One renderer per camera, index = camera id.
    pub fn new(cameras: Vec<CameraRenderer>) -> Self {
        Self { cameras }
    }
}

impl FrameRenderer for TagSceneRenderer {
    fn render(
        &mut self,
        camera: usize,
        stamp: Stamp,
        world_from_robot: &Pose2,
        world: &SimWorld,
    ) -> Result<Frame, FrameRenderError> {
        let r = self
            .cameras
            .get(camera)
            .ok_or(FrameRenderError::NoSuchCamera {
                camera,
                cameras: self.cameras.len(),
            })?;
        r.render_frame(camera, stamp, world_from_robot, world)
    }
}

/// The detector settings of a launch (`detection:`), errors naming the key.
pub fn detector_config(launch: &Launch) -> Result<DetectorConfig, ConfigError> {
    let d = &launch.config.detection;
    let family: FamilyKind = d.family;
    let threads = u32::try_from(d.threads).map_err(|_| {
        ConfigError::invalid(&launch.file, "detection.threads", "too large (at most 64)")
    })?;
    let config = DetectorConfig {
        family,
        decimate: d.decimate,
        threads,
        min_decision_margin: d.min_decision_margin,
        decode_table_budget_bytes: d.decode_table_budget_mb.saturating_mul(1_000_000),
        ..Default::default()
    };
    config.validate().map_err(|e| {
        let field = match &e {
            crate::perception::DetectorError::InvalidConfig { field, .. } => {
                format!("detection.{field}")
            }
            _ => "detection".to_string(),
        };
        ConfigError::invalid(&launch.file, field, e.to_string())
    })?;
    Ok(config)
}

/// Camera `index` of a launch with its calibration and extrinsics (see the module doc), and
/// the noise model of its rig file (the default for a single calibration).
pub fn rig_camera(launch: &Launch, index: usize) -> Result<CameraRig, ConfigError> {
    let file = &launch.file;
    let key = format!("cameras[{index}]");
    let cam = launch.config.cameras.get(index).ok_or_else(|| {
        ConfigError::invalid(
            file,
            "cameras",
            format!(
                "no camera {index} (the launch has {})",
                launch.config.cameras.len()
            ),
        )
    })?;
    let path = cam.calibration.as_deref().ok_or_else(|| {
        ConfigError::invalid(
            file,
            format!("{key}.calibration"),
            format!(
                "camera `{}` has no calibration file; the apriltag detector needs one",
                cam.name
            ),
        )
    })?;
    let text = crate::config::read_config_text(path)?;
    let from_rig = text.lines().any(|l| l.starts_with("cameras:"));
    let (mut camera, noise) = if from_rig {
        let rig = load_rig(path)?;
        let found = rig
            .cameras
            .iter()
            .find(|c| c.name == cam.name)
            .or_else(|| rig.cameras.first().filter(|_| rig.cameras.len() == 1));
        match found {
            Some(c) => (c.clone(), rig.noise.clone()),
            None => {
                let names: Vec<&str> = rig.cameras.iter().map(|c| c.name.as_str()).collect();
                return Err(ConfigError::invalid(
                    file,
                    format!("{key}.calibration"),
                    format!(
                        "the rig file {} has no camera `{}` (cameras: {})",
                        path.display(),
                        cam.name,
                        names.join(", ")
                    ),
                ));
            }
        }
    } else {
        let model = load_calibration(path)?;
        (
            level_camera(launch, index, model),
            MeasurementNoise::default(),
        )
    };
    camera.name = cam.name.clone();
    Ok(CameraRig {
        cameras: vec![camera],
        tag_sizes: TagSizes::uniform(launch.config.detection.tag_size_m),
        noise,
    })
}

/// Camera `index` with intrinsics `model` at the launch's planar mount, level, at the height
/// of the tag centres (see the module doc).
fn level_camera(launch: &Launch, index: usize, model: crate::perception::CameraModel) -> RigCamera {
    let height = launch
        .config
        .sim
        .as_ref()
        .map_or(DEFAULT_CAMERA_HEIGHT_M, |s| s.tag_height_m);
    let (name, m) = launch
        .config
        .cameras
        .get(index)
        .map(|c| (c.name.clone(), c.mount()))
        .unwrap_or_default();
    RigCamera::new(
        name,
        model,
        mount_from_xyz_rpy([m.x_m, m.y_m, height], [0.0, 0.0, m.yaw_rad]),
    )
}

/// Camera `index` of a launch with the intrinsics `model` (the robot's live camera info) in
/// place of a calibration file: at its planar mount, level, with the default noise model.
pub fn rig_camera_with_model(
    launch: &Launch,
    index: usize,
    model: crate::perception::CameraModel,
) -> Result<CameraRig, ConfigError> {
    if index >= launch.config.cameras.len() {
        return Err(ConfigError::invalid(
            &launch.file,
            "cameras",
            format!(
                "no camera {index} (the launch has {})",
                launch.config.cameras.len()
            ),
        ));
    }
    Ok(CameraRig {
        cameras: vec![level_camera(launch, index, model)],
        tag_sizes: TagSizes::uniform(launch.config.detection.tag_size_m),
        noise: MeasurementNoise::default(),
    })
}

/// The apriltag detector of camera `index` of a launch.
pub fn apriltag_detector(launch: &Launch, index: usize) -> Result<AprilTagDetector, ConfigError> {
    apriltag_detector_for(launch, index, rig_camera(launch, index)?)
}

/// The apriltag detector of camera `index` of a launch, seeing through `rig` (one camera).
pub fn apriltag_detector_for(
    launch: &Launch,
    index: usize,
    rig: CameraRig,
) -> Result<AprilTagDetector, ConfigError> {
    let config = detector_config(launch)?;
    let min_side = config.min_image_side_px();
    if let Some(c) = rig.cameras.first()
        && ((c.model.width as usize) < min_side || (c.model.height as usize) < min_side)
    {
        return Err(ConfigError::invalid(
            &launch.file,
            format!("cameras[{index}].calibration"),
            format!(
                "a {}x{} image is too small for the detector (at least {min_side} px a side at decimate {})",
                c.model.width, c.model.height, config.decimate
            ),
        ));
    }
    let observer = TagObserver::new(config, rig).map_err(|e| {
        ConfigError::invalid(&launch.file, "detection", format!("libapriltag: {e}"))
    })?;
    Ok(AprilTagDetector::new(
        index,
        observer,
        launch.config.detection.max_range_m,
    ))
}

/// The image formation of the simulated cameras: light sensor noise (1.5 grey levels),
/// 2x2 supersampling, no blur.
pub fn sim_render_options() -> RenderOptions {
    RenderOptions {
        supersampling: 2,
        noise_std: 1.5,
        ..Default::default()
    }
}

/// The renderer and the detector of camera `index` of a launch with `detection.kind:
/// apriltag`. `family` is the layout of the configured family (load it once for all cameras).
pub fn camera_perception(
    launch: &Launch,
    index: usize,
    family: Arc<FamilyLayout>,
) -> Result<(CameraRenderer, AprilTagDetector), ConfigError> {
    let detector = apriltag_detector(launch, index)?;
    let camera: RigCamera = detector.rig().cameras.first().cloned().ok_or_else(|| {
        ConfigError::invalid(
            &launch.file,
            format!("cameras[{index}].calibration"),
            "no camera",
        )
    })?;
    let (w, h) = (
        u64::from(camera.model.width),
        u64::from(camera.model.height),
    );
    if w * h > MAX_RENDER_PIXELS {
        return Err(ConfigError::invalid(
            &launch.file,
            format!("cameras[{index}].calibration"),
            format!(
                "a {w}x{h} image is too large for the simulated camera (at most {MAX_RENDER_PIXELS} pixels)"
            ),
        ));
    }
    let renderer = CameraRenderer::new(camera, family, sim_render_options());
    Ok((renderer, detector))
}

/// How the detectors of a simulated run are made once the simulated robot exists.
pub enum SimDetectors {
    /// One oracle detector per camera, reading the simulation's geometric detections.
    Oracle,
    /// The apriltag detectors, one per camera.
    Apriltag(Vec<AprilTagDetector>),
}

impl SimDetectors {
    /// The detectors, one per camera (the oracle ones read `oracle`).
    pub fn build(
        self,
        launch: &Launch,
        oracle: &OracleStore,
        cameras: usize,
    ) -> Vec<Box<dyn FrameDetector>> {
        match self {
            SimDetectors::Oracle => (0..cameras)
                .map(|_| {
                    Box::new(OracleDetector::new(
                        oracle.clone(),
                        launch.config.detection.max_range_m,
                    )) as Box<dyn FrameDetector>
                })
                .collect(),
            SimDetectors::Apriltag(v) => v
                .into_iter()
                .map(|d| Box::new(d) as Box<dyn FrameDetector>)
                .collect(),
        }
    }
}

/// The renderer and detectors of a simulated run, by `detection.kind`. For apriltag: every
/// camera's calibration is loaded and every tag of `world` checked against the family (an id
/// the family lacks could never be drawn), errors naming the launch key.
pub fn sim_perception(
    launch: &Launch,
    world: &SimWorld,
) -> Result<(Box<dyn FrameRenderer>, SimDetectors), ConfigError> {
    match launch.config.detection.kind {
        DetectorKind::Oracle => Ok((Box::new(BlankRenderer), SimDetectors::Oracle)),
        DetectorKind::Apriltag => {
            let kind = detector_config(launch)?.family;
            let family = Arc::new(FamilyLayout::load(kind).map_err(|e| {
                ConfigError::invalid(&launch.file, "detection.family", format!("{e}"))
            })?);
            if let Some(t) = world.tags.iter().find(|t| t.id as usize >= family.len()) {
                return Err(ConfigError::invalid(
                    &launch.file,
                    "detection.family",
                    format!(
                        "the map's tag {} is not in {kind} (ids 0..{})",
                        t.id,
                        family.len()
                    ),
                ));
            }
            let mut renderers = Vec::new();
            let mut detectors = Vec::new();
            for i in 0..launch.config.cameras.len() {
                let (r, d) = camera_perception(launch, i, family.clone())?;
                renderers.push(r);
                detectors.push(d);
            }
            Ok((
                Box::new(TagSceneRenderer::new(renderers)),
                SimDetectors::Apriltag(detectors),
            ))
        }
    }
}

/// The oracle detector: the simulation's geometric detections of each frame, cut at a range.
#[derive(Clone, Debug)]
pub struct OracleDetector {
    store: OracleStore,
    max_range_m: f64,
}

impl OracleDetector {
    /// Reads from `store`, dropping detections beyond `max_range_m`.
    pub fn new(store: OracleStore, max_range_m: f64) -> Self {
        Self { store, max_range_m }
    }
}

impl FrameDetector for OracleDetector {
    fn detect(&mut self, frame: &Frame) -> Result<Vec<RangeBearing>, DetectError> {
        let obs =
            self.store
                .take(frame.camera(), frame.stamp())
                .ok_or(DetectError::NoOracleData {
                    camera: frame.camera(),
                    stamp: frame.stamp(),
                })?;
        Ok(obs
            .into_iter()
            .filter(|o| o.range_m <= self.max_range_m)
            .collect())
    }
}

#[cfg(test)]
#[path = "detectors_tests.rs"]
mod tests;
