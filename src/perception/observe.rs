//! One frame in, observations out: detection, tag size lookup, pose, range/bearing.
//!
//! In: a camera index into the [`CameraRig`], the frame's stamp and its pixels. Out:
//! [`FrameObservations`]: every detection that became a [`RangeBearing`] (with its pose), and
//! every detection that did not, with the reason (no size known for the id, pose failure, low
//! decision margin). Nothing is dropped silently.

use super::detector::{Detection, Detector, DetectorConfig, DetectorError};
use super::image::ImageView;
use super::pose::{PoseError, TagPose, estimate_tag_pose, range_bearing, tag_centre_in_base};
use super::rig::{CameraRig, RigCamera};
use crate::types::{RangeBearing, Stamp};
use nalgebra::Vector3;

/// A detection turned into an observation.
#[derive(Clone, Debug, PartialEq)]
pub struct TagObservation {
    /// The raw detection (OpenCV pixel convention).
    pub detection: Detection,
    /// The tag size used, metres.
    pub size_m: f64,
    /// Both pose solutions in the camera optical frame.
    pub pose: TagPose,
    /// The tag centre in `base_link` (3-D, metres).
    pub centre_in_base_m: Vector3<f64>,
    /// Range and bearing in the flattened body frame, with covariance.
    pub range_bearing: RangeBearing,
}

/// Why a detection produced no observation.
#[derive(Debug)]
pub enum SkipReason {
    /// No tag size is configured for this id.
    UnknownSize,
    /// The decision margin is below [`TagObserver::min_decision_margin`].
    LowMargin,
    /// The pose could not be estimated.
    Pose(PoseError),
    /// The tag centre is straight above/below `base_link` (no bearing).
    Degenerate,
}

/// The result of one frame.
#[derive(Debug, Default)]
pub struct FrameObservations {
    /// Detections that became observations.
    pub observations: Vec<TagObservation>,
    /// Detections that did not, with the reason.
    pub skipped: Vec<(Detection, SkipReason)>,
}

/// Errors that stop a whole frame.
#[derive(Debug, thiserror::Error)]
pub enum ObserveError {
    /// No camera with this index in the rig.
    #[error("camera index {index} is out of range (the rig has {count} cameras)")]
    NoSuchCamera { index: usize, count: usize },
    /// The frame size differs from the camera's calibration.
    #[error(
        "frame is {width}x{height} but camera `{camera}` is calibrated for {cal_width}x{cal_height}"
    )]
    SizeMismatch {
        camera: String,
        width: usize,
        height: usize,
        cal_width: u32,
        cal_height: u32,
    },
    /// Detection failed (bad image, library error).
    #[error(transparent)]
    Detector(#[from] DetectorError),
}

/// Detector + rig: turns frames from any of the rig's cameras into observations. One per
/// thread (the detector is `Send`, not `Sync`).
#[derive(Debug)]
pub struct TagObserver {
    detector: Detector,
    rig: CameraRig,
    /// Detections with a lower decision margin are skipped as [`SkipReason::LowMargin`] (0
    /// keeps everything); from [`DetectorConfig::min_decision_margin`].
    pub min_decision_margin: f64,
    detections: Vec<Detection>,
}

impl TagObserver {
    /// Creates the detector for `config`.
    pub fn new(config: DetectorConfig, rig: CameraRig) -> Result<Self, DetectorError> {
        let min_decision_margin = config.min_decision_margin;
        Ok(TagObserver {
            detector: Detector::new(config)?,
            rig,
            min_decision_margin,
            detections: Vec::new(),
        })
    }

    /// The rig in use.
    pub fn rig(&self) -> &CameraRig {
        &self.rig
    }

    /// The detector (e.g. to time detection alone).
    pub fn detector_mut(&mut self) -> &mut Detector {
        &mut self.detector
    }

    /// Camera `index` of the rig, or [`ObserveError::NoSuchCamera`].
    fn camera(&self, index: usize) -> Result<&RigCamera, ObserveError> {
        self.rig
            .cameras
            .get(index)
            .ok_or(ObserveError::NoSuchCamera {
                index,
                count: self.rig.cameras.len(),
            })
    }

    /// Processes one frame of camera `camera` exposed at `stamp`.
    pub fn observe(
        &mut self,
        camera: usize,
        stamp: Stamp,
        image: &ImageView<'_>,
    ) -> Result<FrameObservations, ObserveError> {
        let cam = self.camera(camera)?;
        if image.width() != cam.model.width as usize || image.height() != cam.model.height as usize
        {
            return Err(ObserveError::SizeMismatch {
                camera: cam.name.clone(),
                width: image.width(),
                height: image.height(),
                cal_width: cam.model.width,
                cal_height: cam.model.height,
            });
        }
        self.detector.detect_into(image, &mut self.detections)?;
        let detections = std::mem::take(&mut self.detections);
        let out = self.observations_from(camera, stamp, detections.iter().cloned());
        self.detections = detections;
        out
    }

    /// Turns detections made on a frame of camera `camera` into observations (size lookup,
    /// pose, range/bearing): the part of [`Self::observe`] after detection.
    pub fn observations_from(
        &self,
        camera: usize,
        stamp: Stamp,
        detections: impl IntoIterator<Item = Detection>,
    ) -> Result<FrameObservations, ObserveError> {
        let cam = self.camera(camera)?;
        let mut out = FrameObservations::default();
        for det in detections {
            if det.decision_margin < self.min_decision_margin {
                out.skipped.push((det, SkipReason::LowMargin));
                continue;
            }
            let Some(size_m) = self.rig.tag_sizes.size_m(det.id) else {
                out.skipped.push((det, SkipReason::UnknownSize));
                continue;
            };
            let pose = match estimate_tag_pose(&cam.model, &det, size_m) {
                Ok(p) => p,
                Err(e) => {
                    out.skipped.push((det, SkipReason::Pose(e)));
                    continue;
                }
            };
            let Some(rb) =
                range_bearing(cam, camera, stamp, det.id, size_m, &pose, &self.rig.noise)
            else {
                out.skipped.push((det, SkipReason::Degenerate));
                continue;
            };
            out.observations.push(TagObservation {
                centre_in_base_m: tag_centre_in_base(cam, &pose),
                detection: det,
                size_m,
                pose,
                range_bearing: rb,
            });
        }
        Ok(out)
    }
}
