//! What a ROS run reads from the robot before it starts: each camera's intrinsics from its
//! live `sensor_msgs/CameraInfo` (`cameras[i].calibration: camera_info`) and its mount from
//! the robot's static transforms (`cameras[i].extrinsics: tf`: `ros.base_frame ->` the
//! camera's optical frame on `ros.tf_static_topic`), full 3-D, roll included. A robot's
//! driver knows its cameras better than any file copied beside the binary: spot_ros2
//! publishes the rectified K (plumb_bob, D = 0) and the rolled body cameras' mounts.
//!
//! In: the launch, the robot's cameras and its `/tf_static` subscription. Out: per camera
//! what the robot said ([`CameraFromRobot`]), turned into the detectors' camera rigs
//! ([`rig_on_robot`]) and into the planar mounts and fields of view the planner reads
//! ([`with_robot_mounts`]). Everything is awaited within `ros.startup_timeout_s`; what did
//! not come is named, camera by camera.

use std::path::PathBuf;

use nalgebra::Isometry3;
use ros2_client::Subscription;

use super::RuntimeError;
use super::config::{CameraSection, ExtrinsicsSource, Launch, MountSpec};
use crate::config::ConfigError;
use crate::msgs::sensor_msgs::CameraInfo;
use crate::msgs::tf2_msgs::TfMessage;
use crate::perception::{CameraModel, CameraRig};
use crate::ros::RosCamera;
use crate::ros::camera_info::camera_model_from_info;
use crate::ros::tf::StaticTfTree;

/// What the robot said about one camera at the start of a run.
#[derive(Clone, Debug, Default)]
pub struct CameraFromRobot {
    /// The first valid camera info, when the launch reads the intrinsics or the TF frame
    /// from it.
    pub info: Option<CameraInfo>,
    /// Its intrinsics as a model (`calibration: camera_info`).
    pub model: Option<CameraModel>,
    /// The camera's TF frame and `base_from_optical` (`extrinsics: tf`).
    pub mount: Option<(String, Isometry3<f64>)>,
}

/// Whether camera `c` needs its camera info at start: for its intrinsics, or for the frame
/// id that names its mount in TF.
fn needs_info(c: &CameraSection) -> bool {
    c.live_intrinsics || (c.extrinsics == ExtrinsicsSource::Tf && c.tf_frame.is_none())
}

/// The camera frames whose mount comes from TF (`extrinsics: tf`): `tf_frame`, else the frame of
/// the camera's `camera_info`. A camera whose info names no frame is added to `missing`.
fn mount_frames_wanted(
    sections: &[CameraSection],
    read: &[CameraFromRobot],
    missing: &mut Vec<String>,
) -> Vec<(usize, String)> {
    let mut wanted = Vec::new();
    for (i, section) in sections.iter().enumerate() {
        if section.extrinsics != ExtrinsicsSource::Tf {
            continue;
        }
        let frame = section.tf_frame.clone().or_else(|| {
            read.get(i)?
                .info
                .as_ref()
                .map(|info| info.header.frame_id.trim_start_matches('/').to_string())
        });
        match frame {
            Some(f) if !f.is_empty() => wanted.push((i, f)),
            Some(_) => missing.push(format!(
                "cameras[{i}] `{}`: its camera_info has an empty frame_id; set \
                 cameras[{i}].tf_frame",
                section.name
            )),
            None => {} // already missing its camera info
        }
    }
    wanted
}

/// Waits (within `ros.startup_timeout_s`) for every camera info and static transform the
/// launch reads from the robot. Cameras that need nothing get an empty entry. Errors name
/// each camera and what it lacks.
pub async fn read_from_robot(
    launch: &Launch,
    cameras: &mut [RosCamera],
    tf_static: Option<&Subscription<TfMessage>>,
) -> Result<Vec<CameraFromRobot>, RuntimeError> {
    let c = &launch.config;
    let Some(ros) = &c.ros else {
        return Err(ConfigError::invalid(&launch.file, "ros", "missing").into());
    };
    let waited_s = ros.startup_timeout_s;
    let mut out = vec![CameraFromRobot::default(); c.cameras.len()];
    if !c.cameras.iter().any(|c| c.needs_robot_calibration()) {
        return Ok(out);
    }
    let deadline = tokio::time::Instant::now() + std::time::Duration::from_secs_f64(waited_s);
    let mut missing = Vec::new();
    // Camera infos, all cameras at once.
    let infos = futures::future::join_all(cameras.iter_mut().zip(&c.cameras).map(
        |(cam, section)| async move {
            if needs_info(section) {
                Some(tokio::time::timeout_at(deadline, cam.next_camera_info()).await)
            } else {
                None
            }
        },
    ))
    .await;
    for (i, (info, section)) in infos.into_iter().zip(&c.cameras).enumerate() {
        let topic = ros
            .cameras
            .get(i)
            .map_or("?", |t| t.camera_info_topic.as_str());
        match info {
            None => {}
            Some(Ok(Ok(info))) => {
                if section.live_intrinsics {
                    match camera_model_from_info(&section.name, &info) {
                        Ok(m) => out[i].model = Some(m),
                        Err(e) => missing.push(format!(
                            "cameras[{i}] `{}`: the camera_info on {topic} is unusable: {e}",
                            section.name
                        )),
                    }
                }
                out[i].info = Some(info);
            }
            Some(Ok(Err(e))) => missing.push(format!("cameras[{i}] `{}`: {e}", section.name)),
            Some(Err(_)) => missing.push(format!(
                "cameras[{i}] `{}`: no valid camera_info on {topic}",
                section.name
            )),
        }
    }
    // Static transforms until every camera's mount resolves.
    let wanted = mount_frames_wanted(&c.cameras, &out, &mut missing);
    let mut tree = StaticTfTree::default();
    loop {
        let unresolved = wanted
            .iter()
            .filter(|(_, f)| tree.lookup(&ros.base_frame, f).is_none())
            .count();
        if unresolved == 0 {
            break;
        }
        let Some(tf_static) = tf_static else {
            break; // not subscribed: no camera reads its mount from TF
        };
        match tokio::time::timeout_at(deadline, tf_static.async_take()).await {
            Ok(Ok((msg, _))) => {
                for e in tree.insert(&msg) {
                    tracing::warn!("{}: {e}", ros.tf_static_topic);
                }
            }
            Ok(Err(e)) => {
                tracing::warn!("{}: {e:?}", ros.tf_static_topic);
            }
            Err(_) => break,
        }
    }
    for (i, frame) in wanted {
        let name = &c.cameras[i].name;
        match tree.lookup(&ros.base_frame, &frame) {
            Some(iso) => out[i].mount = Some((frame, iso)),
            None => {
                let known = tree.frames();
                missing.push(format!(
                    "cameras[{i}] `{name}`: no transform {} -> {frame} on {} (frames received: {})",
                    ros.base_frame,
                    ros.tf_static_topic,
                    if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    }
                ));
            }
        }
    }
    if missing.is_empty() {
        Ok(out)
    } else {
        Err(RuntimeError::RobotCalibration {
            file: launch.file.clone(),
            waited_s,
            missing,
        })
    }
}

/// The one-camera rig of camera `index` on this robot: the launch's calibration and mount
/// ([`super::detectors::rig_camera`]) with what the robot gave in their place.
pub fn rig_on_robot(
    launch: &Launch,
    index: usize,
    from_robot: &CameraFromRobot,
) -> Result<CameraRig, ConfigError> {
    let mut rig = match &from_robot.model {
        Some(model) => super::detectors::rig_camera_with_model(launch, index, model.clone())?,
        None => super::detectors::rig_camera(launch, index)?,
    };
    if let (Some((frame, iso)), Some(cam)) = (&from_robot.mount, rig.cameras.first_mut()) {
        cam.base_from_optical = *iso;
        cam.frame_id = frame.clone();
    }
    Ok(rig)
}

/// The launch with every `extrinsics: tf` camera's planar mount and horizontal field of view
/// taken from its mount on the robot ([`crate::perception::RigCamera::planar_footprint`]),
/// for the planner and the summary. Errors name a camera that looks straight up or down.
pub fn with_robot_mounts(mut launch: Launch, rigs: &[CameraRig]) -> Result<Launch, ConfigError> {
    let file: PathBuf = launch.file.clone();
    for (i, (section, rig)) in launch.config.cameras.iter_mut().zip(rigs).enumerate() {
        if section.extrinsics != ExtrinsicsSource::Tf {
            continue;
        }
        let Some(cam) = rig.cameras.first() else {
            continue;
        };
        let (x_m, y_m, yaw_rad, hfov_rad) = cam.planar_footprint().ok_or_else(|| {
            ConfigError::invalid(
                &file,
                format!("cameras[{i}].extrinsics"),
                format!(
                    "camera `{}` looks straight up or down in TF ({}): it has no heading on \
                     the ground",
                    section.name, cam.frame_id
                ),
            )
        })?;
        section.mount = Some(MountSpec { x_m, y_m, yaw_rad });
        section.hfov_rad = hfov_rad;
        tracing::info!(
            "camera `{}` from TF {}: at x {x_m:.3} m, y {y_m:.3} m, looking {yaw_rad:.3} rad, \
             horizontal field of view {hfov_rad:.3} rad",
            section.name,
            cam.frame_id
        );
    }
    Ok(launch)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Pose2, pose, wrap_angle};
    use crate::hil::spot_driver::{spot_camera, spot_model, spot_mount};
    use crate::perception::rig::{RigCamera, mount_from_xyz_rpy};
    use crate::runtime::detectors::{CameraRenderer, apriltag_detector_for, sim_render_options};
    use crate::runtime::stages::FrameDetector;
    use crate::sensors::sim::{SimTag, SimWorld};
    use crate::types::Stamp;
    use nalgebra::Point2;
    use std::sync::Arc;

    fn spot_launch() -> Launch {
        Launch::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/launch-configs/spot-ros2.yaml"
        )))
        .unwrap_or_else(|e| panic!("{e}"))
    }

    /// Renders the world through `truth` (the camera as mounted) and detects through the rig
    /// the launch builds from `from_robot`; the bearings of every detected tag, with the true
    /// ones.
    fn bearings(
        launch: &Launch,
        truth: &RigCamera,
        from_robot: &CameraFromRobot,
        world: &SimWorld,
        at: &Pose2,
    ) -> Vec<(u32, f64, f64)> {
        let family = Arc::new(
            crate::perception::FamilyLayout::load(launch.config.detection.family).unwrap(),
        );
        let renderer = CameraRenderer::new(truth.clone(), family, sim_render_options());
        let frame = renderer
            .render_frame(0, Stamp::from_secs_f64(1.0), at, world)
            .unwrap();
        let rig = rig_on_robot(launch, 0, from_robot).unwrap();
        let mut det = apriltag_detector_for(launch, 0, rig).unwrap();
        det.detect(&frame)
            .unwrap()
            .into_iter()
            .map(|o| {
                let t = world.tags.iter().find(|t| t.id == o.tag_id).unwrap();
                let rel = at.inverse() * nalgebra::Point2::from(t.position.coords);
                (o.tag_id, o.bearing_rad, rel.y.atan2(rel.x))
            })
            .collect()
    }

    fn tag(id: u32, x: f64, y: f64) -> SimTag {
        // Facing the origin, where the robot stands.
        SimTag {
            id,
            position: Point2::new(x, y),
            facing_rad: y.atan2(x) + std::f64::consts::PI,
            size_m: 0.072,
            height_m: 0.45,
            present: true,
        }
    }

    /// Spot's front-left camera, rolled 78 degrees: with its mount from TF every bearing is
    /// the true one; the same camera rotated in TF (turned to look elsewhere, rolled the other
    /// way) still gives true bearings, because the detector follows TF; the planar, unrolled
    /// mount the rig files assume gives bearings that are wrong.
    #[test]
    fn bearings_follow_the_camera_mount_in_tf() {
        let launch = spot_launch();
        let model = spot_model("frontleft").unwrap();
        let fl = spot_camera("frontleft").unwrap();
        let world = SimWorld {
            tags: vec![tag(3, 1.1, -0.6), tag(4, 1.2, -0.05), tag(5, 0.9, -0.9)],
        };
        let at = pose(0.0, 0.0, 0.0);
        let mounts = [
            spot_mount(fl),
            mount_from_xyz_rpy([0.42, 0.04, 0.55], [-1.2, 0.1, -0.3]),
        ];
        for mount in mounts {
            let truth = RigCamera::new("frontleft", model.clone(), mount);
            let from_tf = CameraFromRobot {
                info: None,
                model: Some(model.clone()),
                mount: Some(("spot/frontleft_fisheye".into(), truth.base_from_optical)),
            };
            let got = bearings(&launch, &truth, &from_tf, &world, &at);
            assert!(got.len() >= 2, "only {} tags detected: {got:?}", got.len());
            for (id, bearing, want) in &got {
                assert!(
                    wrap_angle(bearing - want).abs() < 0.02,
                    "tag {id}: bearing {bearing:.4} rad, true {want:.4} rad"
                );
            }
            // The same pixels read through a level, unrolled camera at the same place.
            let planar = CameraFromRobot {
                info: None,
                model: Some(model.clone()),
                mount: Some((
                    "spot/frontleft_fisheye".into(),
                    RigCamera::new(
                        "frontleft",
                        model.clone(),
                        mount_from_xyz_rpy([0.42, 0.04, 0.55], [0.0, 0.0, -0.45]),
                    )
                    .base_from_optical,
                )),
            };
            let wrong = bearings(&launch, &truth, &planar, &world, &at);
            let worst = wrong
                .iter()
                .map(|(_, b, w)| wrap_angle(b - w).abs())
                .fold(0.0, f64::max);
            assert!(
                worst > 0.1,
                "an unrolled mount gave bearings within {worst} rad"
            );
        }
    }

    /// The planner's view of a TF camera: its footprint replaces the launch's mount and field
    /// of view; a camera looking straight down is refused by name.
    #[test]
    fn tf_mounts_set_the_planners_fields_of_view() {
        let launch = spot_launch();
        let model = spot_model("frontleft").unwrap();
        let rigs: Vec<CameraRig> = launch
            .config
            .cameras
            .iter()
            .map(|c| {
                let rig = RigCamera::new(
                    &c.name,
                    model.clone(),
                    spot_mount(spot_camera(&c.name).unwrap()),
                );
                CameraRig {
                    cameras: vec![rig],
                    tag_sizes: crate::perception::TagSizes::uniform(0.072),
                    noise: Default::default(),
                }
            })
            .collect();
        let l = with_robot_mounts(launch.clone(), &rigs).unwrap();
        let fl = &l.config.cameras[0];
        assert!((fl.mount().yaw_rad + 0.45).abs() < 1e-6, "{:?}", fl.mount);
        // Rolled by 78 degrees, the front-left image spans mostly its height on the ground.
        assert!(fl.hfov_rad > 1.5 && fl.hfov_rad < 2.2, "{}", fl.hfov_rad);
        let back = &l.config.cameras[4];
        assert!((wrap_angle(back.mount().yaw_rad - std::f64::consts::PI)).abs() < 1e-6);
        let mut down = rigs.clone();
        down[2].cameras[0].base_from_optical = RigCamera::new(
            "left",
            model,
            mount_from_xyz_rpy([0.0, 0.0, 0.5], [0.0, std::f64::consts::FRAC_PI_2, 0.0]),
        )
        .base_from_optical;
        let e = with_robot_mounts(launch, &down).unwrap_err().to_string();
        assert!(
            e.contains("cameras[2].extrinsics") && e.contains("`left`"),
            "{e}"
        );
    }
}
