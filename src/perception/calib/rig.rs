//! Rig files (brule's own): the cameras with their calibration file and mounting, the tag
//! sizes and the measurement noise model. See `calib/spot-rig.yaml` for a documented example.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{is_opencv_yaml, load_calibration, read_capped_text};
use crate::config::{ConfigError, parse_yaml, require_finite};
use crate::perception::noise::MeasurementNoise;
use crate::perception::rig::{CameraRig, RigCamera, mount_from_xyz_rpy};
use crate::perception::tags::TagSizes;

/// A camera's mounting in a rig file: `base_link_from_camera_link` (camera_link: x forward,
/// y left, z up; the optical frame is derived from it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountConfig {
    /// Translation of the camera in `base_link`, metres.
    pub xyz_m: [f64; 3],
    /// Roll, pitch, yaw of `camera_link` in `base_link`, radians (URDF convention).
    pub rpy_rad: [f64; 3],
}

/// One camera of a rig file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigCameraConfig {
    /// Unique camera name.
    pub name: String,
    /// Calibration file, relative to the rig file's directory.
    pub calibration: PathBuf,
    /// Optical frame id of its images (default `<name>_optical`).
    #[serde(default)]
    pub frame_id: Option<String>,
    /// Mounting on the robot.
    pub mount: MountConfig,
}

/// A rig file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// The cameras, in the order `RangeBearing::camera` indexes.
    pub cameras: Vec<RigCameraConfig>,
    /// Tag sizes.
    #[serde(default)]
    pub tags: TagSizes,
    /// Measurement noise model (defaults documented in [`MeasurementNoise`]).
    #[serde(default)]
    pub noise: MeasurementNoise,
}

/// Loads a rig file and every calibration it names.
pub fn load_rig(path: &Path) -> Result<CameraRig, ConfigError> {
    let text = read_capped_text(path)?;
    let cfg: RigConfig = parse_yaml(&text, path)?;
    if cfg.cameras.is_empty() {
        return Err(ConfigError::invalid(
            path,
            "cameras",
            "at least one camera is needed",
        ));
    }
    crate::config::check_unique_ids(path, cfg.cameras.iter().map(|c| c.name.as_str()), |i| {
        format!("cameras[{i}].name")
    })?;
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let mut cameras = Vec::new();
    for (i, c) in cfg.cameras.iter().enumerate() {
        let key = format!("cameras[{i}]");
        for (j, v) in c
            .mount
            .xyz_m
            .iter()
            .chain(c.mount.rpy_rad.iter())
            .enumerate()
        {
            let field = if j < 3 {
                format!("{key}.mount.xyz_m[{j}]")
            } else {
                format!("{key}.mount.rpy_rad[{}]", j - 3)
            };
            require_finite(path, &field, *v)?;
        }
        let cal_path = dir.join(&c.calibration);
        if !cal_path.is_file() {
            return Err(ConfigError::invalid(
                path,
                format!("{key}.calibration"),
                format!("calibration file {} does not exist", cal_path.display()),
            ));
        }
        let mut model = load_calibration(&cal_path)?;
        model.name = c.name.clone();
        let mut cam = RigCamera::new(
            c.name.clone(),
            model,
            mount_from_xyz_rpy(c.mount.xyz_m, c.mount.rpy_rad),
        );
        if let Some(f) = &c.frame_id {
            cam.frame_id = f.clone();
        }
        cameras.push(cam);
    }
    cfg.tags.validate(path, "tags")?;
    cfg.noise.validate(path, "noise")?;
    Ok(CameraRig {
        cameras,
        tag_sizes: cfg.tags,
        noise: cfg.noise,
    })
}

/// Loads either a rig file (it has a `cameras:` key) or a single calibration (ROS or OpenCV),
/// which becomes a one-camera rig with the camera at the `base_link` origin looking along +x,
/// no tag sizes and the default noise model.
pub fn load_rig_or_calibration(path: &Path) -> Result<CameraRig, ConfigError> {
    let text = read_capped_text(path)?;
    let is_rig = !is_opencv_yaml(&text) && text.lines().any(|l| l.starts_with("cameras:"));
    if is_rig {
        return load_rig(path);
    }
    let model = load_calibration(path)?;
    Ok(CameraRig {
        cameras: vec![RigCamera::forward_at_origin(model.name.clone(), model)],
        tag_sizes: TagSizes::default(),
        noise: MeasurementNoise::default(),
    })
}
