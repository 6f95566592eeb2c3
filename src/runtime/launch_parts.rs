//! What a launch config makes of a run, computed once from the validated [`Launch`] and its
//! [`Map`]: start pose and goal (map frame, m and rad), the simulated world and its presence
//! draw, each camera's view cone, the presence tracker, the start covariance and the
//! pipeline's parameters.

use nalgebra::{Matrix3, Point2, Vector3};

use super::RuntimeError;
use super::config::{self, Launch};
use super::stages::{self, PipelineParams};
use crate::config::ConfigError;
use crate::estimation::{PresenceTag, PresenceTracker};
use crate::geometry::{Pose2, pose};
use crate::map::Map;
use crate::sensors::sim::{SimTag, SimWorld, ViewCone, default_facing};

/// Wall time the planner may take beyond `planner.timeout_s` before the run fails, s.
pub const PLAN_BUDGET_GRACE_S: f64 = 5.0;

/// Wall time the planner may take when `planner.timeout_s` is not set, s.
pub const DEFAULT_PLAN_BUDGET_S: f64 = 300.0;

/// The start pose (launch `robot.start`, else the map's scenario start).
pub fn start_pose(launch: &Launch, map: &Map) -> Result<Pose2, ConfigError> {
    if let Some(s) = &launch.config.robot.start {
        return Ok(pose(s.x_m, s.y_m, s.heading_rad));
    }
    let sc = map.scenario();
    match sc.start {
        Some(p) => Ok(pose(p.x, p.y, sc.start_heading_rad)),
        None => Err(ConfigError::invalid(
            &launch.file,
            "robot.start",
            format!(
                "no start given, and the map {} has no scenario start",
                map.file().display()
            ),
        )),
    }
}

/// The goal (launch `planner.goal`, else the map's scenario goal).
pub fn goal_point(launch: &Launch, map: &Map) -> Result<Point2<f64>, ConfigError> {
    if let Some(g) = &launch.config.planner.goal {
        return Ok(Point2::new(g.x_m, g.y_m));
    }
    map.scenario().goal.ok_or_else(|| {
        ConfigError::invalid(
            &launch.file,
            "planner.goal",
            format!(
                "no goal given, and the map {} has no scenario goal",
                map.file().display()
            ),
        )
    })
}

/// The simulated world of a launch: the map's landmarks as tags, with the presence
/// configuration and facings of the `sim:` section.
pub fn build_world(launch: &Launch, map: &Map, present: &dyn Fn(u32) -> bool) -> SimWorld {
    let sim = launch.config.sim.as_ref();
    let nodes = map.roadmap().nodes();
    SimWorld {
        tags: map
            .landmarks()
            .iter()
            .map(|l| {
                let facing = sim
                    .and_then(|s| s.tag_facings.iter().find(|f| f.id == l.id))
                    .map(|f| f.facing_rad)
                    .unwrap_or_else(|| default_facing(&l.position, nodes));
                SimTag {
                    id: l.id,
                    position: l.position,
                    facing_rad: facing,
                    size_m: launch.config.detection.tag_size_m,
                    height_m: sim.map_or(config::DEFAULT_TAG_HEIGHT_M, |s| s.tag_height_m),
                    present: present(l.id),
                }
            })
            .collect(),
    }
}

/// Each camera's view (index = camera id): its planar mount, half its `hfov_rad`, the
/// detection range and [`config::MAX_TAG_INCIDENCE_RAD`]. What the simulated cameras see by,
/// and what presence inference predicts visibility with.
pub fn camera_cones(launch: &Launch) -> Vec<ViewCone> {
    let c = &launch.config;
    c.cameras
        .iter()
        .map(|cam| ViewCone {
            robot_from_camera: {
                let m = cam.mount();
                pose(m.x_m, m.y_m, m.yaw_rad)
            },
            half_fov_rad: 0.5 * cam.hfov_rad,
            max_range_m: c.detection.max_range_m,
            max_incidence_rad: config::MAX_TAG_INCIDENCE_RAD,
        })
        .collect()
}

/// The presence tracker of a launch that replans on observed presence (`None` otherwise):
/// the map's LEPD members at their mapped positions, each facing as in the simulated world
/// (`sim.tag_facings`, else toward its nearest roadmap node), seen through
/// [`camera_cones`], with the estimator's masked tags and the `presence:` section's model.
pub fn presence_tracker(launch: &Launch, map: &Map) -> Option<PresenceTracker> {
    let c = &launch.config;
    if !c.planner.replan_on_observation {
        return None;
    }
    let world = build_world(launch, map, &|_| true);
    let tags: Vec<PresenceTag> = world
        .tags
        .iter()
        .enumerate()
        .map(|(index, t)| PresenceTag {
            id: t.id,
            index,
            position: t.position,
            facing_rad: t.facing_rad,
        })
        .collect();
    Some(PresenceTracker::new(
        c.presence,
        &tags,
        map.lepd(),
        camera_cones(launch),
        &c.estimation.masked_ids,
    ))
}

/// The start covariance of the launch (body frame).
pub fn start_covariance(launch: &Launch) -> Matrix3<f64> {
    let r = &launch.config.robot;
    Matrix3::from_diagonal(&Vector3::new(
        r.start_position_std_m.powi(2),
        r.start_position_std_m.powi(2),
        r.start_heading_std_rad.powi(2),
    ))
}

/// The pipeline parameters of a launch (overrides already applied).
pub fn pipeline_params(launch: &Launch) -> PipelineParams {
    let c = &launch.config;
    PipelineParams {
        executor: c.execution,
        max_frame_age_s: c.detection.max_frame_age_s,
        queue_depth: c.detection.queue_depth,
        startup_timeout_s: c
            .ros
            .as_ref()
            .map_or(config::STARTUP_TIMEOUT_S, |r| r.startup_timeout_s),
        progress_interval_s: c.run.progress_interval_s,
        masked_ids: c.estimation.masked_ids.clone(),
        plan_budget_s: Some(
            c.planner
                .timeout_s
                .map_or(DEFAULT_PLAN_BUDGET_S, |t| t + PLAN_BUDGET_GRACE_S),
        ),
        record_frames: c.run.log_images,
        patrol_until_s: c.run.patrol_until_s,
        vitals: c.run.vitals_csv.as_ref().map(|csv| stages::VitalsParams {
            csv: csv.clone(),
            interval_s: c.run.vitals_interval_s,
        }),
    }
}

/// The present tag ids of a simulated world (`sim.presence`).
pub fn presence(launch: &Launch, map: &Map, seed: Option<u64>) -> Result<Vec<u32>, RuntimeError> {
    use config::PresenceSpec;
    let Some(sim) = &launch.config.sim else {
        return Ok(map.landmarks().iter().map(|l| l.id).collect());
    };
    match &sim.presence {
        PresenceSpec::AllPresent => Ok(map.landmarks().iter().map(|l| l.id).collect()),
        PresenceSpec::Given { present_ids } => {
            for (i, id) in present_ids.iter().enumerate() {
                if map.index_of_id(*id).is_none() {
                    return Err(ConfigError::invalid(
                        &launch.file,
                        format!("sim.presence.present_ids[{i}]"),
                        format!("tag {id} is not a landmark of {}", map.file().display()),
                    )
                    .into());
                }
            }
            Ok(present_ids.clone())
        }
        PresenceSpec::Sample { seed: s } => {
            use rand::SeedableRng;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed.unwrap_or(*s));
            Ok(draw_presence(map, &mut rng).0)
        }
    }
}

/// One draw from the map's LEPD, as (present, absent) tag ids in map order; landmarks in no
/// LEPD group are always present.
pub fn draw_presence(map: &Map, rng: &mut dyn rand::Rng) -> (Vec<u32>, Vec<u32>) {
    let lepd = map.lepd();
    let drawn = lepd.sample(rng);
    let members = lepd.members();
    let (present, absent): (Vec<_>, Vec<_>) = map
        .landmarks()
        .iter()
        .enumerate()
        .partition(|(i, _)| !members.contains(*i) || drawn.contains(*i));
    let ids = |v: Vec<(usize, &crate::map::Landmark)>| v.into_iter().map(|(_, l)| l.id).collect();
    (ids(present), ids(absent))
}

/// Checks that every id names a landmark of the map; `what` names the option in the error.
pub(super) fn check_ids(ids: &[u32], map: &Map, what: &'static str) -> Result<(), RuntimeError> {
    for id in ids {
        if map.index_of_id(*id).is_none() {
            return Err(RuntimeError::UnknownTag {
                what,
                id: *id,
                map: map.file().to_path_buf(),
            });
        }
    }
    Ok(())
}
