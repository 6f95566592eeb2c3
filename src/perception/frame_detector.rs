//! What turns one camera's frames into range/bearing observations for the pipeline: the
//! [`FrameDetector`] seam (run on the blocking pool, one detector per camera), its errors and
//! counters, and [`AprilTagDetector`], libapriltag with the camera model and the range/bearing
//! model behind that seam. The runtime builds one per camera from the launch
//! (`runtime/detectors.rs`); the simulation's oracle is the other implementation.

use super::{CameraRig, ImageView, TagObserver};
use crate::sensors::Frame;
use crate::types::{RangeBearing, Stamp};

/// Why a detector could not process a frame.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DetectError {
    /// A frame of another camera reached this camera's detector (a wiring error).
    #[error("the detector of camera {expected} got a frame of camera {got}")]
    WrongCamera {
        /// This detector's camera.
        expected: usize,
        /// The frame's camera.
        got: usize,
    },
    /// The frame cannot be read as an image (size, stride, too small for the detector).
    #[error("camera `{camera}`: bad frame: {reason}")]
    BadFrame {
        /// Camera name.
        camera: String,
        /// What is wrong.
        reason: String,
    },
    /// The detector itself failed on the frame.
    #[error("camera `{camera}`: {reason}")]
    Detector {
        /// Camera name.
        camera: String,
        /// What failed.
        reason: String,
    },
    /// The simulation's oracle has no detections for this frame.
    #[error("oracle: no detections recorded for camera {camera} at {stamp:?}")]
    NoOracleData {
        /// Camera index.
        camera: usize,
        /// The frame's stamp.
        stamp: Stamp,
    },
}

/// What a detector has done so far (zero for detectors that do not count).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DetectorCounts {
    /// Frames processed.
    pub frames: u64,
    /// Tags turned into observations within range.
    pub observations: u64,
    /// Observations dropped beyond `detection.max_range_m`.
    pub beyond_range: u64,
    /// Detections without an observation (unknown size, pose failure, degenerate).
    pub skipped: u64,
}

impl std::ops::AddAssign for DetectorCounts {
    fn add_assign(&mut self, o: Self) {
        self.frames += o.frames;
        self.observations += o.observations;
        self.beyond_range += o.beyond_range;
        self.skipped += o.skipped;
    }
}

/// Turns a frame into range/bearing observations (libapriltag + camera model, or the
/// simulation's oracle). Runs on the blocking pool, one detector per camera.
pub trait FrameDetector: Send + 'static {
    /// The detections in `frame` (body-frame range and bearing, stamped with the frame).
    fn detect(&mut self, frame: &Frame) -> Result<Vec<RangeBearing>, DetectError>;
    /// Its counters, for the run summary.
    fn counts(&self) -> DetectorCounts {
        DetectorCounts::default()
    }
}

/// libapriltag + the camera model + the range/bearing model for the frames of one camera: a
/// [`FrameDetector`] for the pipeline (it owns its libapriltag detector; the pipeline runs it
/// on the blocking pool). Observations farther than `max_range_m` are dropped.
pub struct AprilTagDetector {
    camera: usize,
    observer: TagObserver,
    max_range_m: f64,
    counts: DetectorCounts,
}

impl std::fmt::Debug for AprilTagDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AprilTagDetector")
            .field("camera", &self.camera)
            .field("max_range_m", &self.max_range_m)
            .field("counts", &self.counts)
            .finish_non_exhaustive()
    }
}

impl AprilTagDetector {
    /// A detector for the frames of camera index `camera`, `observer` holding a one-camera rig
    /// (that camera).
    pub fn new(camera: usize, observer: TagObserver, max_range_m: f64) -> Self {
        Self {
            camera,
            observer,
            max_range_m,
            counts: DetectorCounts::default(),
        }
    }

    /// The one-camera rig it observes through.
    pub fn rig(&self) -> &CameraRig {
        self.observer.rig()
    }
}

impl FrameDetector for AprilTagDetector {
    fn detect(&mut self, frame: &Frame) -> Result<Vec<RangeBearing>, DetectError> {
        if frame.camera() != self.camera {
            return Err(DetectError::WrongCamera {
                expected: self.camera,
                got: frame.camera(),
            });
        }
        let name = self
            .observer
            .rig()
            .cameras
            .first()
            .map(|c| c.name.clone())
            .unwrap_or_default();
        let view = ImageView::new(
            frame.width() as usize,
            frame.height() as usize,
            frame.stride() as usize,
            frame.data(),
        )
        .map_err(|e| DetectError::BadFrame {
            camera: name.clone(),
            reason: e.to_string(),
        })?;
        let out = self
            .observer
            .observe(0, frame.stamp(), &view)
            .map_err(|e| DetectError::Detector {
                camera: name.clone(),
                reason: e.to_string(),
            })?;
        self.counts.frames += 1;
        self.counts.skipped += out.skipped.len() as u64;
        let mut obs = Vec::with_capacity(out.observations.len());
        for o in out.observations {
            let mut rb = o.range_bearing;
            if rb.range_m > self.max_range_m {
                self.counts.beyond_range += 1;
                continue;
            }
            rb.camera = self.camera;
            obs.push(rb);
        }
        self.counts.observations += obs.len() as u64;
        Ok(obs)
    }

    fn counts(&self) -> DetectorCounts {
        self.counts
    }
}
