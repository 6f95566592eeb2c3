//! The simulated world: where each tag is, which way it faces, and whether it is there in this
//! run (the presence configuration).

use nalgebra::Point2;

use crate::geometry::{Pose2, wrap_angle};
use crate::types::RangeBearing;

/// One AprilTag in the world: a vertical square whose centre is the landmark position.
#[derive(Clone, Debug, PartialEq)]
pub struct SimTag {
    /// Tag id (the landmark id of the map).
    pub id: u32,
    /// Centre, world frame, metres.
    pub position: Point2<f64>,
    /// Direction the printed face looks towards (its outward normal), world frame, radians.
    pub facing_rad: f64,
    /// Edge of the black border square, metres.
    pub size_m: f64,
    /// Height of the centre above the floor, metres.
    pub height_m: f64,
    /// Whether the tag is on the wall in this run.
    pub present: bool,
}

/// All tags of the world.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimWorld {
    /// The tags, in map landmark order.
    pub tags: Vec<SimTag>,
}

/// Which way a tag at `tag` faces by default: towards the nearest of `nodes` (the roadmap), so
/// that the robot following the roadmap sees it; +x if there are no nodes.
pub fn default_facing(tag: &Point2<f64>, nodes: &[Point2<f64>]) -> f64 {
    nodes
        .iter()
        .map(|n| (n, (n - tag).norm()))
        .filter(|(_, d)| *d > 1e-9)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(n, _)| (n.y - tag.y).atan2(n.x - tag.x))
        .unwrap_or(0.0)
}

/// Geometry of a simulated camera for visibility tests: mounted at `robot_from_camera`
/// (x forward; only the planar part matters here), seeing `half_fov_rad` either side of its
/// axis out to `max_range_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewCone {
    /// Planar mount pose in the body frame (heading = optical axis).
    pub robot_from_camera: Pose2,
    /// Half the horizontal field of view, radians.
    pub half_fov_rad: f64,
    /// Farthest detection, metres.
    pub max_range_m: f64,
    /// A tag seen more than this far off its face normal is not detected, radians.
    pub max_incidence_rad: f64,
}

/// Where a tag is as one camera sees it (see [`ViewCone::view_of`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TagView {
    /// Distance from the camera to the tag centre, metres.
    pub range_m: f64,
    /// Bearing of the tag from the optical axis (camera frame, left positive), radians.
    pub bearing_rad: f64,
    /// Angle between the tag's face normal and the direction from the tag to the camera,
    /// radians (0: seen head on).
    pub incidence_rad: f64,
}

impl ViewCone {
    /// The tag at `position` (world frame, m) facing `facing_rad` as this camera sees it from
    /// a robot at `world_from_robot`; `None` when it is behind the camera or at its centre.
    /// The one geometry both the simulated cameras and the presence inference's prediction
    /// of "should have been seen" use.
    pub fn view_of(
        &self,
        world_from_robot: &Pose2,
        position: &Point2<f64>,
        facing_rad: f64,
    ) -> Option<TagView> {
        let world_from_camera = world_from_robot * self.robot_from_camera;
        let in_cam = world_from_camera.inverse_transform_point(position);
        let range_m = in_cam.coords.norm();
        if range_m < 1e-6 || in_cam.x <= 0.0 {
            return None;
        }
        let cam = Point2::from(world_from_camera.translation.vector);
        let to_cam = cam - position;
        Some(TagView {
            range_m,
            bearing_rad: in_cam.y.atan2(in_cam.x),
            incidence_rad: wrap_angle(to_cam.y.atan2(to_cam.x) - facing_rad),
        })
    }

    /// Whether a tag seen as `view` is within range, field of view and incidence (the camera
    /// must be in front of the tag's face).
    pub fn sees(&self, view: &TagView) -> bool {
        view.range_m <= self.max_range_m
            && view.bearing_rad.abs() <= self.half_fov_rad
            && view.incidence_rad.abs() <= self.max_incidence_rad
    }
}

impl SimWorld {
    /// The true range and bearing (body frame) of every present tag visible in `cone` from
    /// `world_from_robot`, noise-free, with `covariance` attached. Ordered by tag.
    pub fn visible(
        &self,
        world_from_robot: &Pose2,
        cone: &ViewCone,
        camera: usize,
        stamp: crate::types::Stamp,
        covariance: nalgebra::Matrix2<f64>,
    ) -> Vec<RangeBearing> {
        self.tags
            .iter()
            .filter(|t| t.present)
            .filter_map(|t| {
                let view = cone.view_of(world_from_robot, &t.position, t.facing_rad)?;
                if !cone.sees(&view) {
                    return None;
                }
                let in_robot = world_from_robot.inverse_transform_point(&t.position);
                Some(RangeBearing {
                    stamp,
                    camera,
                    tag_id: t.id,
                    range_m: in_robot.coords.norm(),
                    bearing_rad: in_robot.y.atan2(in_robot.x),
                    covariance,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose;
    use crate::types::Stamp;
    use nalgebra::Matrix2;

    fn world() -> SimWorld {
        SimWorld {
            tags: vec![
                SimTag {
                    id: 1,
                    position: Point2::new(2.0, 0.0),
                    facing_rad: std::f64::consts::PI, // faces -x, towards the origin
                    size_m: 0.2,
                    height_m: 0.5,
                    present: true,
                },
                SimTag {
                    id: 2,
                    position: Point2::new(0.0, 2.0),
                    facing_rad: -std::f64::consts::FRAC_PI_2,
                    size_m: 0.2,
                    height_m: 0.5,
                    present: true,
                },
                SimTag {
                    id: 3,
                    position: Point2::new(1.0, 0.1),
                    facing_rad: 0.0, // faces away from the origin
                    size_m: 0.2,
                    height_m: 0.5,
                    present: true,
                },
            ],
        }
    }

    fn cone(yaw: f64) -> ViewCone {
        ViewCone {
            robot_from_camera: pose(0.1, 0.0, yaw),
            half_fov_rad: 0.6,
            max_range_m: 2.5,
            max_incidence_rad: 1.3,
        }
    }

    #[test]
    fn sees_present_tags_in_the_cone_facing_it_with_true_range_and_bearing() {
        let w = world();
        let obs = w.visible(
            &pose(0.0, 0.0, 0.0),
            &cone(0.0),
            0,
            Stamp::default(),
            Matrix2::identity(),
        );
        // Tag 3 is in the cone but faces away; tag 2 is outside the cone.
        assert_eq!(obs.len(), 1);
        assert_eq!(obs[0].tag_id, 1);
        assert!((obs[0].range_m - 2.0).abs() < 1e-12 && obs[0].bearing_rad.abs() < 1e-12);
        // A left-looking camera sees tag 2, at bearing +pi/2 in the body frame.
        let obs = w.visible(
            &pose(0.0, 0.0, 0.0),
            &cone(std::f64::consts::FRAC_PI_2),
            4,
            Stamp::default(),
            Matrix2::identity(),
        );
        assert_eq!(obs.iter().map(|o| o.tag_id).collect::<Vec<_>>(), vec![2]);
        assert!((obs[0].bearing_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(obs[0].camera, 4);
        // An absent tag is never seen.
        let mut w2 = w.clone();
        w2.tags[0].present = false;
        assert!(
            w2.visible(
                &pose(0.0, 0.0, 0.0),
                &cone(0.0),
                0,
                Stamp::default(),
                Matrix2::identity()
            )
            .is_empty()
        );
        // Out of range.
        assert!(
            w.visible(
                &pose(-1.0, 0.0, 0.0),
                &cone(0.0),
                0,
                Stamp::default(),
                Matrix2::identity()
            )
            .is_empty()
        );
    }

    #[test]
    fn default_facing_points_at_the_nearest_node() {
        let f = default_facing(
            &Point2::new(6.5, 2.5),
            &[Point2::new(0.0, 0.0), Point2::new(6.0, 3.0)],
        );
        assert!((f - (0.5_f64).atan2(-0.5)).abs() < 1e-12);
    }
}
