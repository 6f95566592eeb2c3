//! Static transforms (`/tf_static`): a robot driver's camera mounts, looked up as ROS tf2
//! does, so that a camera's extrinsics come from the robot itself, full 3-D (Spot's body
//! cameras are rolled by about 78, 102 and 180 degrees; a planar mount would mirror them).
//!
//! What flows in: `tf2_msgs/TFMessage`s. What flows out: `target_from_source` isometries
//! between any two connected frames, or `None` while the chain is incomplete. Frame ids are
//! compared without a leading `/` (tf2 strips it too).

use std::collections::HashMap;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use crate::msgs::geometry_msgs::{Quaternion as QuaternionMsg, Transform, Vector3};
use crate::msgs::tf2_msgs::TfMessage;

/// Longest parent chain followed, frames: deeper trees are refused as loops (a robot's static
/// tree is a few levels deep).
const MAX_CHAIN: usize = 64;

/// Why a transform cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    /// A translation or rotation entry is NaN or infinite.
    #[error("transform {parent} -> {child}: non-finite value")]
    NonFinite {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
    },
    /// The rotation quaternion is far from unit length (a zero or garbage quaternion).
    #[error("transform {parent} -> {child}: rotation quaternion has norm {norm:.3}, not 1")]
    NotUnit {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
        /// Its norm.
        norm: f64,
    },
}

fn frame(id: &str) -> String {
    id.trim_start_matches('/').to_string()
}

/// `parent_from_child` of a ROS transform; the quaternion must have norm within 1 % of 1
/// (tf2 refuses unnormalised ones too) and is then normalised.
pub fn isometry_from_transform(
    t: &Transform,
    parent: &str,
    child: &str,
) -> Result<Isometry3<f64>, TfError> {
    let (p, q) = (&t.translation, &t.rotation);
    let values = [p.x, p.y, p.z, q.x, q.y, q.z, q.w];
    if values.iter().any(|v| !v.is_finite()) {
        return Err(TfError::NonFinite {
            parent: parent.to_string(),
            child: child.to_string(),
        });
    }
    let quat = Quaternion::new(q.w, q.x, q.y, q.z);
    let norm = quat.norm();
    if (norm - 1.0).abs() > 0.01 {
        return Err(TfError::NotUnit {
            parent: parent.to_string(),
            child: child.to_string(),
            norm,
        });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(p.x, p.y, p.z),
        UnitQuaternion::from_quaternion(quat),
    ))
}

/// The ROS transform of `parent_from_child`.
pub fn transform_from_isometry(iso: &Isometry3<f64>) -> Transform {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Transform {
        translation: Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        rotation: QuaternionMsg {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// The static transform tree received so far: each child frame with its parent and
/// `parent_from_child`. A later transform of the same child replaces the earlier one.
#[derive(Clone, Debug, Default)]
pub struct StaticTfTree {
    parents: HashMap<String, (String, Isometry3<f64>)>,
}

impl StaticTfTree {
    /// Adds every transform of `msg`; returns the ones refused, with the reason (they are
    /// not added).
    pub fn insert(&mut self, msg: &TfMessage) -> Vec<TfError> {
        let mut refused = Vec::new();
        for t in &msg.transforms {
            let (parent, child) = (frame(&t.header.frame_id), frame(&t.child_frame_id));
            match isometry_from_transform(&t.transform, &parent, &child) {
                Ok(iso) if parent != child => {
                    self.parents.insert(child, (parent, iso));
                }
                Ok(_) => {}
                Err(e) => refused.push(e),
            }
        }
        refused
    }

    /// The frames known (children and parents), sorted, for messages.
    pub fn frames(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .parents
            .iter()
            .flat_map(|(c, (p, _))| [c.clone(), p.clone()])
            .collect();
        v.sort();
        v.dedup();
        v
    }

    /// `root_from_frame` for every ancestor of `frame`, from `frame` itself (identity) up to
    /// its root, or `None` on a loop.
    fn chain(&self, frame: &str) -> Option<Vec<(String, Isometry3<f64>)>> {
        let mut out = vec![(frame.to_string(), Isometry3::identity())];
        let mut at = frame.to_string();
        let mut acc = Isometry3::identity();
        while let Some((parent, iso)) = self.parents.get(&at) {
            acc = iso * acc;
            out.push((parent.clone(), acc));
            if out.len() > MAX_CHAIN {
                return None;
            }
            at = parent.clone();
        }
        Some(out)
    }

    /// `target_from_source`, when both frames are in one tree.
    pub fn lookup(&self, target: &str, source: &str) -> Option<Isometry3<f64>> {
        let (target, source) = (frame(target), frame(source));
        let up_source = self.chain(&source)?;
        let up_target = self.chain(&target)?;
        // The first ancestor of the source that is also an ancestor of the target.
        for (ancestor, ancestor_from_source) in &up_source {
            if let Some((_, ancestor_from_target)) = up_target.iter().find(|(f, _)| f == ancestor) {
                return Some(ancestor_from_target.inverse() * ancestor_from_source);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::geometry_msgs::TransformStamped;
    use crate::msgs::std_msgs::Header;
    use crate::types::Stamp;
    use nalgebra::{Point3, Vector3 as V3};

    fn stamped(parent: &str, child: &str, iso: &Isometry3<f64>) -> TransformStamped {
        TransformStamped {
            header: Header::new(Stamp::default(), parent),
            child_frame_id: child.into(),
            transform: transform_from_isometry(iso),
        }
    }

    fn iso(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(xyz[0], xyz[1], xyz[2]),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        )
    }

    #[test]
    fn chains_compose_and_invert_like_tf2() {
        let body_from_head = iso([0.3, 0.0, 0.2], [0.0, 0.1, 0.0]);
        let head_from_cam = iso([0.1, 0.05, 0.0], [1.36, 0.0, -0.4]);
        let body_from_back = iso([-0.4, 0.0, 0.1], [0.0, 0.0, 3.1]);
        let mut tree = StaticTfTree::default();
        let refused = tree.insert(&TfMessage {
            transforms: vec![
                stamped("spot/body", "spot/head", &body_from_head),
                stamped("/spot/head", "spot/frontleft_fisheye", &head_from_cam),
                stamped("spot/body", "spot/back_fisheye", &body_from_back),
            ],
        });
        assert!(refused.is_empty(), "{refused:?}");
        let got = tree
            .lookup("spot/body", "spot/frontleft_fisheye")
            .expect("chain");
        let want = body_from_head * head_from_cam;
        let p = Point3::new(0.3, -0.2, 2.0);
        assert!(((got * p) - (want * p)).norm() < 1e-12);
        // Across branches: back camera from front-left camera.
        let got = tree
            .lookup("spot/back_fisheye", "spot/frontleft_fisheye")
            .expect("chain");
        let want = body_from_back.inverse() * body_from_head * head_from_cam;
        assert!(((got * p) - (want * p)).norm() < 1e-12);
        assert!(tree.lookup("spot/body", "spot/hand").is_none());
        assert!(tree.frames().contains(&"spot/head".to_string()));
    }

    #[test]
    fn bad_transforms_are_refused_not_stored() {
        let mut t = stamped("a", "b", &Isometry3::identity());
        t.transform.rotation.w = 0.0;
        let mut nan = stamped("a", "c", &Isometry3::identity());
        nan.transform.translation.x = f64::NAN;
        let mut tree = StaticTfTree::default();
        let refused = tree.insert(&TfMessage {
            transforms: vec![t, nan],
        });
        assert_eq!(refused.len(), 2, "{refused:?}");
        assert!(matches!(refused[0], TfError::NotUnit { .. }));
        assert!(matches!(refused[1], TfError::NonFinite { .. }));
        assert!(tree.lookup("a", "b").is_none());
        // A self-loop is ignored; a loop between two frames is not followed forever.
        let mut tree = StaticTfTree::default();
        tree.insert(&TfMessage {
            transforms: vec![
                stamped("x", "y", &Isometry3::identity()),
                stamped("y", "x", &Isometry3::identity()),
            ],
        });
        assert!(tree.lookup("x", "z").is_none());
        let round = transform_from_isometry(&iso([1.0, 2.0, 3.0], [0.1, 0.2, 0.3]));
        let back = isometry_from_transform(&round, "a", "b").expect("valid");
        assert!((back.translation.vector - V3::new(1.0, 2.0, 3.0)).norm() < 1e-12);
    }
}
