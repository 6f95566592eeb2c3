//! Input adapters: `nav_msgs/Odometry` as a [`crate::sensors::Odometry`] source and
//! `sensor_msgs/Image` + `CameraInfo` as a [`crate::sensors::Camera`] source.
//!
//! What flows in: DDS samples, held by each subscription's keep-last history (depth
//! `sensor_queue_depth`): a slow consumer gets the newest samples and the older ones are
//! overwritten, never queued without bound. What flows out: [`OdometryReading`]s and mono8
//! [`Frame`]s, or `Ok(None)` for a refused message. Every refusal is counted
//! ([`InputCounts`]) and logged (rate-limited); samples lost on the way (overwritten in the
//! history or lost by best-effort transport) are counted from gaps in each publisher's
//! sequence numbers.
//!
//! Odometry readings are passed on with NaN/Inf values intact, as the `Odometry` trait asks
//! (the watchdog counts and reports them); only structurally wrong messages (wrong frames,
//! zero quaternion) are refused here.

use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use futures::future::BoxFuture;
use nalgebra::Matrix3;
use ros2_client::{Gid, MessageInfo, Publisher, Subscription};

use super::context::RosNode;
use super::image::{ImageError, check_camera_info, check_size_matches, frame_from_image};
use crate::geometry::{heading, pose};
use crate::msgs::convert::{PLANAR_COVARIANCE_INDICES, transform_from_pose2};
use crate::msgs::geometry_msgs::TransformStamped;
use crate::msgs::nav_msgs::Odometry as OdometryMsg;
use crate::msgs::sensor_msgs::{CameraInfo, Image};
use crate::msgs::std_msgs::Header;
use crate::msgs::tf2_msgs::TfMessage;
use crate::sensors::{BodyTwist, Camera, Frame, Odometry, OdometryReading, SensorError};
use crate::types::OdometrySample;

/// Running counts of one input (shared with the adapter; read them with [`InputCounters::snapshot`]).
#[derive(Debug, Default)]
pub struct InputCounters {
    received: AtomicU64,
    accepted: AtomicU64,
    rejected: AtomicU64,
    lost: AtomicU64,
}

/// A snapshot of an input's counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct InputCounts {
    /// Samples taken from DDS.
    pub received: u64,
    /// Samples passed on.
    pub accepted: u64,
    /// Samples refused (invalid, too large, no camera info...).
    pub rejected: u64,
    /// Samples that never reached us: gaps in the publishers' sequence numbers (overwritten in
    /// the bounded history, or lost in best-effort transport).
    pub lost: u64,
}

impl InputCounters {
    /// The current counts.
    pub fn snapshot(&self) -> InputCounts {
        InputCounts {
            received: self.received.load(Ordering::Relaxed),
            accepted: self.accepted.load(Ordering::Relaxed),
            rejected: self.rejected.load(Ordering::Relaxed),
            lost: self.lost.load(Ordering::Relaxed),
        }
    }

    fn reject(&self, source: &str, why: &dyn std::fmt::Display) {
        let n = self.rejected.fetch_add(1, Ordering::Relaxed) + 1;
        // First refusal, then every power of two: visible without flooding the log.
        if n.is_power_of_two() {
            tracing::warn!("{source}: refused message ({n} so far): {why}");
        } else {
            tracing::debug!("{source}: refused message: {why}");
        }
    }
}

/// Counts gaps in per-publisher sequence numbers.
#[derive(Debug, Default)]
struct GapCounter {
    last: HashMap<Gid, i64>,
}

impl GapCounter {
    /// Records `seq` from `publisher`; returns how many samples were skipped since the last one.
    fn observe(&mut self, publisher: Gid, seq: i64) -> u64 {
        // Sequence numbers come off the wire: no arithmetic here may overflow.
        let gap = match self.last.get(&publisher) {
            Some(&prev) if seq > prev => seq.abs_diff(prev) - 1,
            _ => 0,
        };
        let entry = self.last.entry(publisher).or_insert(seq);
        *entry = (*entry).max(seq);
        gap
    }

    fn observe_info(&mut self, info: &MessageInfo) -> u64 {
        self.observe(info.publisher_gid(), info.sequence_number())
    }
}

/// Why an odometry message was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdometryInputError {
    /// `header.frame_id` or `child_frame_id` is not the configured one.
    #[error(
        "frames `{frame_id}` -> `{child_frame_id}` differ from the configured `{want_frame}` -> `{want_child}`"
    )]
    Frames {
        /// The message's `header.frame_id`.
        frame_id: String,
        /// The message's `child_frame_id`.
        child_frame_id: String,
        /// The configured odometry frame.
        want_frame: String,
        /// The configured body frame.
        want_child: String,
    },
    /// The orientation quaternion has zero norm (no rotation can be read from it).
    #[error("orientation quaternion has zero norm")]
    ZeroQuaternion,
}

/// Converts `nav_msgs/Odometry` to a reading: the pose flattened onto the ground plane (yaw
/// of the quaternion), the (x, y, yaw) block of the pose covariance rotated from the `odom`
/// frame (where ROS expresses it) into the body frame (`C_body = J^T C_odom J`,
/// `J = diag(R(yaw), 1)`), and the body twist (linear.x, angular.z). Empty frame ids are
/// accepted; other frame ids must match. NaN/Inf values pass through (see the module doc).
pub fn reading_from_odometry(
    msg: &OdometryMsg,
    odom_frame: &str,
    base_frame: &str,
) -> Result<OdometryReading, OdometryInputError> {
    let fid = msg.header.frame_id.trim_start_matches('/');
    let cid = msg.child_frame_id.trim_start_matches('/');
    if (!fid.is_empty() && fid != odom_frame) || (!cid.is_empty() && cid != base_frame) {
        return Err(OdometryInputError::Frames {
            frame_id: msg.header.frame_id.clone(),
            child_frame_id: msg.child_frame_id.clone(),
            want_frame: odom_frame.to_string(),
            want_child: base_frame.to_string(),
        });
    }
    let q = &msg.pose.pose.orientation;
    let n2 = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
    if n2 < 1e-12 {
        return Err(OdometryInputError::ZeroQuaternion);
    }
    let yaw = (2.0 * (q.w * q.z + q.x * q.y)).atan2(n2 - 2.0 * (q.y * q.y + q.z * q.z));
    let p = &msg.pose.pose.position;
    let mut cov_odom = Matrix3::zeros();
    for (r, &ri) in PLANAR_COVARIANCE_INDICES.iter().enumerate() {
        for (c, &ci) in PLANAR_COVARIANCE_INDICES.iter().enumerate() {
            cov_odom[(r, c)] = msg
                .pose
                .covariance
                .get(ri * 6 + ci)
                .copied()
                .unwrap_or(f64::NAN);
        }
    }
    let (s, c) = yaw.sin_cos();
    let j = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let covariance_body = j.transpose() * cov_odom * j;
    let t = &msg.twist.twist;
    Ok(OdometryReading {
        sample: OdometrySample {
            stamp: msg.header.stamp.into(),
            odom_from_robot: pose(p.x, p.y, yaw),
        },
        covariance_body,
        twist: Some(BodyTwist {
            linear_mps: t.linear.x,
            angular_radps: t.angular.z,
        }),
    })
}

fn transport(name: &str, e: impl std::fmt::Display) -> SensorError {
    SensorError::Transport {
        name: name.to_string(),
        message: e.to_string(),
    }
}

/// `nav_msgs/Odometry` subscriber as an [`Odometry`] source; with `ros.publish_odom_tf` it
/// also republishes each accepted reading as the `odom -> base_link` transform.
pub struct RosOdometry {
    name: String,
    sub: Subscription<OdometryMsg>,
    odom_frame: String,
    base_frame: String,
    gaps: GapCounter,
    counters: Arc<InputCounters>,
    odom_tf: Option<OdomTf>,
    _node: Arc<RosNode>,
}

/// The `odom -> base_link` TF publisher of [`RosOdometry`] and its failure count.
pub(crate) struct OdomTf {
    publisher: Publisher<TfMessage>,
    failures: u64,
}

impl OdomTf {
    pub(crate) fn new(publisher: Publisher<TfMessage>) -> Self {
        Self {
            publisher,
            failures: 0,
        }
    }
}

/// The `odom_frame -> base_frame` transform of a reading, or `None` when its pose is not
/// finite (TF must never carry NaN).
pub fn odom_to_base_message(
    r: &OdometryReading,
    odom_frame: &str,
    base_frame: &str,
) -> Option<TfMessage> {
    let p = &r.sample.odom_from_robot;
    let finite = p.translation.vector.iter().all(|x| x.is_finite()) && heading(p).is_finite();
    finite.then(|| TfMessage {
        transforms: vec![TransformStamped {
            header: Header::new(r.sample.stamp, odom_frame),
            child_frame_id: base_frame.to_string(),
            transform: transform_from_pose2(p),
        }],
    })
}

impl RosOdometry {
    pub(crate) fn new(
        topic: &str,
        sub: Subscription<OdometryMsg>,
        odom_frame: &str,
        base_frame: &str,
        node: Arc<RosNode>,
    ) -> Self {
        Self {
            name: format!("ros:{topic}"),
            sub,
            odom_frame: odom_frame.to_string(),
            base_frame: base_frame.to_string(),
            gaps: GapCounter::default(),
            counters: Arc::default(),
            odom_tf: None,
            _node: node,
        }
    }

    /// Republishes each accepted reading on `odom_tf` (see the type's doc).
    pub(crate) fn with_odom_tf(mut self, odom_tf: Option<OdomTf>) -> Self {
        self.odom_tf = odom_tf;
        self
    }

    /// The counts of this input, shared (they keep updating).
    pub fn counters(&self) -> Arc<InputCounters> {
        self.counters.clone()
    }

    fn republish_tf(&mut self, r: &OdometryReading) {
        let Some(tf) = self.odom_tf.as_mut() else {
            return;
        };
        let Some(msg) = odom_to_base_message(r, &self.odom_frame, &self.base_frame) else {
            return;
        };
        if let Err(e) = tf.publisher.publish(msg) {
            tf.failures += 1;
            if tf.failures.is_power_of_two() {
                tracing::warn!(
                    "{}: cannot publish odom -> base TF ({} failures so far): {e:?}",
                    self.name,
                    tf.failures
                );
            }
        }
    }
}

impl Odometry for RosOdometry {
    fn name(&self) -> &str {
        &self.name
    }

    fn next_reading(&mut self) -> BoxFuture<'_, Result<Option<OdometryReading>, SensorError>> {
        Box::pin(async move {
            let (msg, info) = self
                .sub
                .async_take()
                .await
                .map_err(|e| transport(&self.name, format!("{e:?}")))?;
            self.counters.received.fetch_add(1, Ordering::Relaxed);
            let lost = self.gaps.observe_info(&info);
            self.counters.lost.fetch_add(lost, Ordering::Relaxed);
            match reading_from_odometry(&msg, &self.odom_frame, &self.base_frame) {
                Ok(r) => {
                    self.counters.accepted.fetch_add(1, Ordering::Relaxed);
                    self.republish_tf(&r);
                    Ok(Some(r))
                }
                Err(e) => {
                    self.counters.reject(&self.name, &e);
                    Ok(None)
                }
            }
        })
    }
}

/// One camera's `Image` + `CameraInfo` subscribers as a [`Camera`] source.
///
/// Images are accepted only after a valid camera info (calibrated, consistent) of the same
/// size has arrived; the latest valid info is kept ([`RosCamera::camera_info`]).
pub struct RosCamera {
    index: usize,
    name: String,
    image_sub: Subscription<Image>,
    info_sub: Subscription<CameraInfo>,
    info: Option<CameraInfo>,
    max_image_bytes: usize,
    image_gaps: GapCounter,
    counters: Arc<InputCounters>,
    _node: Arc<RosNode>,
}

impl RosCamera {
    pub(crate) fn new(
        index: usize,
        image_topic: &str,
        image_sub: Subscription<Image>,
        info_sub: Subscription<CameraInfo>,
        max_image_bytes: usize,
        node: Arc<RosNode>,
    ) -> Self {
        Self {
            index,
            name: format!("ros:{image_topic}"),
            image_sub,
            info_sub,
            info: None,
            max_image_bytes,
            image_gaps: GapCounter::default(),
            counters: Arc::default(),
            _node: node,
        }
    }

    /// The latest valid camera info, if any arrived.
    pub fn camera_info(&self) -> Option<&CameraInfo> {
        self.info.as_ref()
    }

    /// The counts of this camera's images, shared (they keep updating).
    pub fn counters(&self) -> Arc<InputCounters> {
        self.counters.clone()
    }

    /// Waits for the next valid camera info (invalid ones are refused and counted, as in
    /// [`Camera::next_frame`]) and keeps it; images are left in the subscription's bounded
    /// history meanwhile. For the start of a run, when the calibration comes from the robot.
    pub async fn next_camera_info(&mut self) -> Result<CameraInfo, SensorError> {
        loop {
            let (info, _) = self
                .info_sub
                .async_take()
                .await
                .map_err(|e| transport(&self.name, format!("{e:?}")))?;
            self.take_info(info);
            if let Some(info) = &self.info {
                return Ok(info.clone());
            }
        }
    }

    fn take_info(&mut self, info: CameraInfo) {
        match check_camera_info(&info) {
            Ok(()) => self.info = Some(info),
            Err(e) => {
                // A bad info invalidates the old one: the camera may have been re-calibrated.
                self.info = None;
                self.counters
                    .reject(&format!("{} camera_info", self.name), &e);
            }
        }
    }

    fn take_image(&mut self, img: &Image) -> Result<Frame, ImageError> {
        let info = self.info.as_ref().ok_or(ImageError::NoCameraInfo)?;
        check_size_matches(img, info)?;
        frame_from_image(img, self.index, self.max_image_bytes)
    }
}

enum CameraEvent {
    Info(Box<CameraInfo>),
    Image(Box<Image>, MessageInfo),
}

impl Camera for RosCamera {
    fn index(&self) -> usize {
        self.index
    }

    fn name(&self) -> &str {
        &self.name
    }

    fn next_frame(&mut self) -> BoxFuture<'_, Result<Option<Frame>, SensorError>> {
        Box::pin(async move {
            loop {
                // Camera info first, so an info and its image that arrive together pair up.
                // Both branches are cancel-safe: a sample is taken only by the branch that
                // completes.
                let event = tokio::select! {
                    biased;
                    r = self.info_sub.async_take() => r.map(|(m, _)| CameraEvent::Info(Box::new(m))),
                    r = self.image_sub.async_take() => r.map(|(m, i)| CameraEvent::Image(Box::new(m), i)),
                }
                .map_err(|e| transport(&self.name, format!("{e:?}")))?;
                match event {
                    CameraEvent::Info(info) => self.take_info(*info),
                    CameraEvent::Image(img, info) => {
                        self.counters.received.fetch_add(1, Ordering::Relaxed);
                        let lost = self.image_gaps.observe_info(&info);
                        self.counters.lost.fetch_add(lost, Ordering::Relaxed);
                        return match self.take_image(&img) {
                            Ok(frame) => {
                                self.counters.accepted.fetch_add(1, Ordering::Relaxed);
                                Ok(Some(frame))
                            }
                            Err(e) => {
                                self.counters.reject(&self.name, &e);
                                Ok(None)
                            }
                        };
                    }
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::heading;
    use crate::msgs::convert::{covariance36_from_planar, quaternion_from_yaw};
    use crate::msgs::std_msgs::Header;
    use crate::types::Stamp;

    fn odom(x: f64, y: f64, yaw: f64, cov_odom: &Matrix3<f64>) -> OdometryMsg {
        let mut m = OdometryMsg {
            header: Header::new(Stamp { nanos: 42 }, "odom"),
            child_frame_id: "base_link".into(),
            ..OdometryMsg::default()
        };
        m.pose.pose.position.x = x;
        m.pose.pose.position.y = y;
        m.pose.pose.orientation = quaternion_from_yaw(yaw);
        m.pose.covariance = covariance36_from_planar(cov_odom);
        m.twist.twist.linear.x = 0.5;
        m.twist.twist.angular.z = -0.1;
        m
    }

    #[test]
    fn odometry_pose_twist_and_stamp_are_read() {
        let m = odom(1.0, -2.0, 2.5, &Matrix3::identity());
        let r = reading_from_odometry(&m, "odom", "base_link").unwrap();
        assert_eq!(r.sample.stamp, Stamp { nanos: 42 });
        let p = r.sample.odom_from_robot;
        assert!((p.translation.vector.x - 1.0).abs() < 1e-12);
        assert!((p.translation.vector.y + 2.0).abs() < 1e-12);
        assert!((heading(&p) - 2.5).abs() < 1e-12);
        assert_eq!(
            r.twist,
            Some(BodyTwist {
                linear_mps: 0.5,
                angular_radps: -0.1
            })
        );
    }

    #[test]
    fn odom_tf_carries_the_reading_and_never_nan() {
        let mut r = reading_from_odometry(
            &odom(1.0, 2.0, 0.7, &Matrix3::identity()),
            "odom",
            "base_link",
        )
        .expect("valid");
        let tf = odom_to_base_message(&r, "odom", "base_link").expect("finite pose");
        let t = &tf.transforms[0];
        assert_eq!(
            (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
            ("odom", "base_link")
        );
        assert_eq!(crate::types::Stamp::from(t.header.stamp), r.sample.stamp);
        let p = crate::msgs::convert::pose2_from_transform(&t.transform).unwrap();
        assert!((heading(&p) - 0.7).abs() < 1e-12);
        r.sample.odom_from_robot = pose(f64::NAN, 0.0, 0.0);
        assert!(odom_to_base_message(&r, "odom", "base_link").is_none());
    }

    #[test]
    fn covariance_is_rotated_into_the_body_frame() {
        // Robot facing +y (yaw 90 deg): variance along odom x is variance along body -y.
        let cov_odom = Matrix3::from_diagonal(&nalgebra::Vector3::new(4.0, 1.0, 0.25));
        let r = reading_from_odometry(
            &odom(0.0, 0.0, std::f64::consts::FRAC_PI_2, &cov_odom),
            "odom",
            "base_link",
        )
        .unwrap();
        let c = r.covariance_body;
        assert!(
            (c[(0, 0)] - 1.0).abs() < 1e-12 && (c[(1, 1)] - 4.0).abs() < 1e-12,
            "{c}"
        );
        assert!((c[(2, 2)] - 0.25).abs() < 1e-12 && c[(0, 1)].abs() < 1e-12);
        // Monte Carlo check of the same rule at an arbitrary yaw with a correlated covariance:
        // body-frame samples rotated into odom must have the message's covariance.
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let yaw = 0.7;
        let cov_odom = Matrix3::new(2.0, 0.6, 0.1, 0.6, 1.0, -0.2, 0.1, -0.2, 0.5);
        let r =
            reading_from_odometry(&odom(0.0, 0.0, yaw, &cov_odom), "odom", "base_link").unwrap();
        let l = r.covariance_body.cholesky().unwrap().l();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (s, c) = f64::sin_cos(yaw);
        let rot = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let n = 100_000;
        let mut acc = Matrix3::zeros();
        for _ in 0..n {
            let z = nalgebra::Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let v = rot * (l * z);
            acc += v * v.transpose();
        }
        let emp = acc / n as f64;
        assert!((emp - cov_odom).abs().max() < 0.05, "{emp} vs {cov_odom}");
    }

    #[test]
    fn nan_passes_through_and_bad_frames_are_refused() {
        let mut m = odom(1.0, 2.0, 0.0, &Matrix3::identity());
        m.pose.pose.position.x = f64::NAN;
        let r = reading_from_odometry(&m, "odom", "base_link").unwrap();
        assert!(!r.is_finite());
        let m = odom(1.0, 2.0, 0.0, &Matrix3::identity());
        assert!(matches!(
            reading_from_odometry(&m, "odom", "body"),
            Err(OdometryInputError::Frames { .. })
        ));
        assert!(reading_from_odometry(&m, "odom", "base_link").is_ok());
        let mut m = odom(1.0, 2.0, 0.0, &Matrix3::identity());
        m.header.frame_id.clear();
        m.child_frame_id = "/base_link".into();
        assert!(reading_from_odometry(&m, "odom", "base_link").is_ok());
        m.pose.pose.orientation = crate::msgs::geometry_msgs::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert_eq!(
            reading_from_odometry(&m, "odom", "base_link"),
            Err(OdometryInputError::ZeroQuaternion)
        );
    }

    #[test]
    fn sequence_gaps_are_counted_per_publisher() {
        let a = Gid::from([1u8; 16]);
        let b = Gid::from([2u8; 16]);
        let mut g = GapCounter::default();
        assert_eq!(g.observe(a, 1), 0);
        assert_eq!(g.observe(a, 2), 0);
        assert_eq!(g.observe(b, 10), 0);
        assert_eq!(g.observe(a, 5), 2);
        assert_eq!(g.observe(b, 11), 0);
        assert_eq!(g.observe(a, 4), 0); // late sample: no gap, and the high mark stays
        assert_eq!(g.observe(a, 6), 0);
        // Extreme values from a broken or hostile peer: counted, never an overflow panic.
        let c = Gid::from([3u8; 16]);
        assert_eq!(g.observe(c, i64::MIN), 0);
        assert_eq!(g.observe(c, i64::MAX), u64::MAX - 1);
        assert_eq!(g.observe(c, i64::MAX), 0);
        assert_eq!(g.observe(c, i64::MIN), 0);
    }
}
