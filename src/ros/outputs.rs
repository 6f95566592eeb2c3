//! Output adapters: velocity commands on `cmd_vel` ([`RosCommandSink`], a
//! [`crate::sensors::CommandSink`]) and what the runtime believes ([`RosTelemetry`], a
//! [`crate::sensors::Telemetry`]): estimate, TF `map -> odom`, plan, tag detections and
//! diagnostics.
//!
//! What flows in: the runtime's commands and reports (stamps from its clock). What flows out:
//! ROS messages. Publishing never blocks: reliable writers are set to fail rather than wait
//! when their send window is full, and the failure is returned.
//!
//! Command expiry: ROS `Twist` has no expiry, and many bases keep executing the last command
//! they received. The sink therefore publishes a zero command itself when the last non-zero
//! command's `expires_at` passes without a newer one (a task on the runtime's [`Clock`]).
//!
//! Covariances: the runtime reports body-frame (x, y, theta) covariances; ROS expresses a
//! `PoseWithCovariance` in its header frame, so the estimate's covariance is rotated into the
//! map frame (`C_map = J C_body J^T`, `J = diag(R(yaw), 1)`).

use std::sync::Arc;

use nalgebra::Matrix3;
use parking_lot::Mutex;
use ros2_client::Publisher;
use ros2_client::ros2::QosProfile;
use tokio::sync::watch;

use super::config::RosConfig;
use super::context::RosNode;
use crate::msgs::brule_msgs::TagDetection;
use crate::msgs::convert::{
    covariance_to_parent_frame, pose_from_pose2, pose_with_body_covariance,
    tag_detection_from_range_bearing, transform_from_pose2,
};
use crate::msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus};
use crate::msgs::geometry_msgs::{
    PoseStamped, PoseWithCovarianceStamped, TransformStamped, Twist, TwistStamped,
};
use crate::msgs::nav_msgs::Path;
use crate::msgs::std_msgs::Header;
use crate::msgs::tf2_msgs::TfMessage;
use crate::sensors::{
    Clock, CommandSink, DetectionReport, EstimateReport, HealthLevel, HealthReport, PlanReport,
    SensorError, Telemetry, VelocityCommand,
};
use crate::types::Stamp;

/// QoS of our publishers: reliable (matches reliable and best-effort subscribers), never
/// waiting for send-buffer space, volatile, keep-last `depth`.
pub fn publisher_qos(depth: usize) -> QosProfile {
    use ros2_client::qos::{Durability, History, WhenFull};
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// QoS of the plan publisher: like [`publisher_qos`] with depth 1 but transient-local, so
/// a late subscriber (RViz started after the plan was made) still receives the plan.
pub fn latched_qos() -> QosProfile {
    use ros2_client::qos::Durability;
    publisher_qos(1).durability(Durability::TransientLocal)
}

/// `Twist` from a velocity command (body frame: linear.x forward, angular.z yaw rate).
pub fn twist_from_command(cmd: &VelocityCommand) -> Twist {
    let mut t = Twist::default();
    t.linear.x = cmd.linear_mps;
    t.angular.z = cmd.angular_radps;
    t
}

/// Rotates a body-frame planar covariance into the frame the pose is expressed in (see
/// [`covariance_to_parent_frame`]).
pub fn covariance_in_parent_frame(yaw_rad: f64, cov_body: &Matrix3<f64>) -> Matrix3<f64> {
    covariance_to_parent_frame(yaw_rad, cov_body)
}

fn publish_err(topic: &str, e: impl std::fmt::Debug) -> SensorError {
    SensorError::Transport {
        name: format!("ros:{topic}"),
        message: format!("publish failed: {e:?}"),
    }
}

/// The `cmd_vel` publisher, of the configured message type.
pub(crate) enum CmdPublisher {
    /// `geometry_msgs/Twist`.
    Twist(Publisher<Twist>),
    /// `geometry_msgs/TwistStamped`, stamped in the body frame.
    Stamped(Publisher<TwistStamped>),
}

struct CmdOut {
    publisher: CmdPublisher,
    topic: String,
    base_frame: String,
    /// Generation of the latest command; held while publishing so that the expiry task never
    /// overwrites a newer command with its zero.
    latest: Mutex<u64>,
}

impl CmdOut {
    fn publish(&self, cmd: &VelocityCommand) -> Result<(), SensorError> {
        let twist = twist_from_command(cmd);
        match &self.publisher {
            CmdPublisher::Twist(p) => p.publish(twist).map_err(|e| publish_err(&self.topic, e)),
            CmdPublisher::Stamped(p) => p
                .publish(TwistStamped {
                    header: Header::new(cmd.stamp, self.base_frame.clone()),
                    twist,
                })
                .map_err(|e| publish_err(&self.topic, e)),
        }
    }

    fn lock(&self) -> parking_lot::MutexGuard<'_, u64> {
        self.latest.lock()
    }
}

/// Velocity commands on `cmd_vel` (`Twist` or `TwistStamped`, per config), with a zero
/// command published when the last non-zero command expires. Pose goals are not supported
/// over ROS (the trait's default refuses them).
pub struct RosCommandSink {
    name: String,
    out: Arc<CmdOut>,
    clock: Arc<dyn Clock>,
    expiry: watch::Sender<Option<(u64, Stamp)>>,
    expiry_task: tokio::task::JoinHandle<()>,
    _node: Arc<RosNode>,
}

impl RosCommandSink {
    /// Wraps the publisher; spawns the expiry task on the current tokio runtime.
    pub(crate) fn new(
        publisher: CmdPublisher,
        config: &RosConfig,
        clock: Arc<dyn Clock>,
        node: Arc<RosNode>,
    ) -> Self {
        let out = Arc::new(CmdOut {
            publisher,
            topic: config.cmd_vel_topic.clone(),
            base_frame: config.base_frame.clone(),
            latest: Mutex::new(0),
        });
        let (expiry, rx) = watch::channel(None);
        let expiry_task = tokio::spawn(expire_commands(out.clone(), clock.clone(), rx));
        Self {
            name: format!("ros:{}", config.cmd_vel_topic),
            out,
            clock,
            expiry,
            expiry_task,
            _node: node,
        }
    }
}

/// Publishes a zero command when the watched expiry passes and no newer command was sent.
async fn expire_commands(
    out: Arc<CmdOut>,
    clock: Arc<dyn Clock>,
    mut rx: watch::Receiver<Option<(u64, Stamp)>>,
) {
    loop {
        let current = *rx.borrow_and_update();
        let Some((generation, deadline)) = current else {
            if rx.changed().await.is_err() {
                return;
            }
            continue;
        };
        tokio::select! {
            hold = clock.sleep_until(deadline) => {
                let now = clock.now();
                if now < deadline {
                    continue; // woken early by a backwards clock jump: wait again
                }
                {
                    let latest = out.lock();
                    if *latest == generation {
                        let zero = VelocityCommand::zero(now, now);
                        match out.publish(&zero) {
                            Ok(()) => tracing::warn!(
                                "{}: command expired ({:.3} s ago) with no newer one: sent zero",
                                out.topic,
                                now.seconds_since(deadline)
                            ),
                            Err(e) => tracing::error!("{}: cannot send the expiry stop: {e}", out.topic),
                        }
                    }
                }
                drop(hold);
                // Wait for the next command.
                if rx.changed().await.is_err() {
                    return;
                }
            }
            r = rx.changed() => {
                if r.is_err() {
                    return;
                }
            }
        }
    }
}

impl CommandSink for RosCommandSink {
    fn name(&self) -> &str {
        &self.name
    }

    fn send_velocity(&mut self, cmd: &VelocityCommand) -> Result<(), SensorError> {
        if !(cmd.linear_mps.is_finite() && cmd.angular_radps.is_finite()) {
            // Never forward NaN to a robot; stop instead and report the bug upstream.
            let stop = self.stop(cmd.stamp);
            return Err(SensorError::Invalid {
                name: self.name.clone(),
                message: format!(
                    "non-finite command ({}, {}) replaced by a stop{}",
                    cmd.linear_mps,
                    cmd.angular_radps,
                    stop.err()
                        .map(|e| format!(" (which failed: {e})"))
                        .unwrap_or_default()
                ),
            });
        }
        let mut latest = self.out.lock();
        *latest += 1;
        let generation = *latest;
        let sent = self.out.publish(cmd);
        drop(latest);
        let watch = (!cmd.is_zero()).then_some((generation, cmd.expires_at));
        self.expiry.send_replace(watch);
        sent
    }

    fn stop(&mut self, stamp: Stamp) -> Result<(), SensorError> {
        let stamp = stamp.max(self.clock.now());
        self.send_velocity(&VelocityCommand::zero(stamp, stamp))
    }
}

impl Drop for RosCommandSink {
    fn drop(&mut self) {
        self.expiry_task.abort();
    }
}

/// Publishers of what the runtime believes.
pub(crate) struct TelemetryPublishers {
    pub estimate: Publisher<PoseWithCovarianceStamped>,
    pub tf: Option<Publisher<TfMessage>>,
    pub plan: Publisher<Path>,
    pub detections: Publisher<TagDetection>,
    pub diagnostics: Publisher<DiagnosticArray>,
}

/// Estimate, TF `map -> odom`, plan, detections and diagnostics as ROS messages:
/// - estimate: `geometry_msgs/PoseWithCovarianceStamped` in `map_frame`, covariance rotated
///   into the map frame;
/// - TF: `tf2_msgs/TFMessage` with one `map_frame -> odom_frame` transform (if `publish_tf`);
/// - plan: `nav_msgs/Path` in `map_frame`, one pose per plan node, transient-local;
/// - detections: one `brule_msgs/TagDetection` per detection (header frame `base_frame`,
///   range/bearing in the flattened body frame, `masked` flag), a frame with no detection
///   publishes nothing; the `.msg` text is in `crate::msgs::brule_msgs`;
/// - health: one `diagnostic_msgs/DiagnosticArray` per call, statuses named `brule/<name>`.
pub struct RosTelemetry {
    pubs: TelemetryPublishers,
    config: RosConfig,
    _node: Arc<RosNode>,
}

impl RosTelemetry {
    pub(crate) fn new(pubs: TelemetryPublishers, config: &RosConfig, node: Arc<RosNode>) -> Self {
        Self {
            pubs,
            config: config.clone(),
            _node: node,
        }
    }
}

/// The estimate as `PoseWithCovarianceStamped` in `map_frame`.
pub fn estimate_message(e: &EstimateReport, map_frame: &str) -> PoseWithCovarianceStamped {
    PoseWithCovarianceStamped {
        header: Header::new(e.stamp, map_frame),
        pose: pose_with_body_covariance(&e.map_from_robot, &e.covariance_body),
    }
}

/// The `map -> odom` transform of an estimate.
pub fn map_to_odom_message(e: &EstimateReport, map_frame: &str, odom_frame: &str) -> TfMessage {
    TfMessage {
        transforms: vec![TransformStamped {
            header: Header::new(e.stamp, map_frame),
            child_frame_id: odom_frame.to_string(),
            transform: transform_from_pose2(&e.map_from_odom),
        }],
    }
}

/// The plan as `nav_msgs/Path` in `map_frame` (every pose stamped with the plan's stamp).
pub fn path_message(p: &PlanReport, map_frame: &str) -> Path {
    Path {
        header: Header::new(p.stamp, map_frame),
        poses: p
            .map_from_waypoints
            .iter()
            .map(|w| PoseStamped {
                header: Header::new(p.stamp, map_frame),
                pose: pose_from_pose2(w),
            })
            .collect(),
    }
}

/// Health reports as one `DiagnosticArray` stamped with the latest report's stamp.
pub fn diagnostics_message(health: &[HealthReport], hardware_id: &str) -> DiagnosticArray {
    let stamp = health.iter().map(|h| h.stamp).max().unwrap_or_default();
    DiagnosticArray {
        header: Header::new(stamp, ""),
        status: health
            .iter()
            .map(|h| DiagnosticStatus {
                level: match h.level {
                    HealthLevel::Ok => DiagnosticStatus::OK,
                    HealthLevel::Warn => DiagnosticStatus::WARN,
                    HealthLevel::Error => DiagnosticStatus::ERROR,
                    HealthLevel::Stale => DiagnosticStatus::STALE,
                },
                name: format!("brule/{}", h.name),
                message: h.message.clone(),
                hardware_id: hardware_id.to_string(),
                values: Vec::new(),
            })
            .collect(),
    }
}

impl Telemetry for RosTelemetry {
    fn publish_estimate(&mut self, estimate: &EstimateReport) -> Result<(), SensorError> {
        let c = &self.config;
        self.pubs
            .estimate
            .publish(estimate_message(estimate, &c.map_frame))
            .map_err(|e| publish_err(&c.estimate_topic, e))?;
        if let Some(tf) = &self.pubs.tf {
            tf.publish(map_to_odom_message(estimate, &c.map_frame, &c.odom_frame))
                .map_err(|e| publish_err(&c.tf_topic, e))?;
        }
        Ok(())
    }

    fn publish_plan(&mut self, plan: &PlanReport) -> Result<(), SensorError> {
        let c = &self.config;
        self.pubs
            .plan
            .publish(path_message(plan, &c.map_frame))
            .map_err(|e| publish_err(&c.plan_topic, e))
    }

    fn publish_detections(&mut self, detections: &[DetectionReport]) -> Result<(), SensorError> {
        let c = &self.config;
        for d in detections {
            let mut msg = tag_detection_from_range_bearing(&d.observation, d.masked);
            msg.header.frame_id = c.base_frame.clone();
            self.pubs
                .detections
                .publish(msg)
                .map_err(|e| publish_err(&c.detections_topic, e))?;
        }
        Ok(())
    }

    fn publish_health(&mut self, health: &[HealthReport]) -> Result<(), SensorError> {
        if health.is_empty() {
            return Ok(());
        }
        let c = &self.config;
        let hw = format!("{}/{}", c.namespace.trim_end_matches('/'), c.node_name);
        self.pubs
            .diagnostics
            .publish(diagnostics_message(health, &hw))
            .map_err(|e| publish_err(&c.diagnostics_topic, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{heading, pose};
    use crate::msgs::convert::{planar_from_covariance36, pose2_from_pose, pose2_from_transform};

    #[test]
    fn twist_carries_forward_speed_and_yaw_rate() {
        let cmd = VelocityCommand {
            stamp: Stamp { nanos: 5 },
            expires_at: Stamp { nanos: 9 },
            linear_mps: 0.4,
            angular_radps: -0.3,
        };
        let t = twist_from_command(&cmd);
        assert_eq!((t.linear.x, t.linear.y, t.linear.z), (0.4, 0.0, 0.0));
        assert_eq!((t.angular.x, t.angular.y, t.angular.z), (0.0, 0.0, -0.3));
    }

    #[test]
    fn estimate_covariance_is_expressed_in_the_map_frame() {
        // Facing +y: body-x variance 4 appears along map y.
        let e = EstimateReport {
            stamp: Stamp {
                nanos: 1_000_000_007,
            },
            map_from_robot: pose(1.0, 2.0, std::f64::consts::FRAC_PI_2),
            covariance_body: Matrix3::from_diagonal(&nalgebra::Vector3::new(4.0, 1.0, 0.5)),
            map_from_odom: pose(0.5, -0.5, 0.1),
        };
        let m = estimate_message(&e, "map");
        assert_eq!(m.header.frame_id, "map");
        assert_eq!(m.header.stamp.sec, 1);
        assert_eq!(m.header.stamp.nanosec, 7);
        let c = planar_from_covariance36(&m.pose.covariance).unwrap();
        assert!(
            (c[(0, 0)] - 1.0).abs() < 1e-12 && (c[(1, 1)] - 4.0).abs() < 1e-12,
            "{c}"
        );
        assert!((c[(2, 2)] - 0.5).abs() < 1e-12);
        let p = pose2_from_pose(&m.pose.pose).unwrap();
        assert!((p.translation.vector - e.map_from_robot.translation.vector).norm() < 1e-12);
        // And the inverse rotation (the ROS input side) gives the body covariance back.
        let back = covariance_in_parent_frame(-std::f64::consts::FRAC_PI_2, &c);
        assert!((back - e.covariance_body).abs().max() < 1e-12);
        let tf = map_to_odom_message(&e, "map", "odom");
        let t = tf.transforms.first().unwrap();
        assert_eq!(
            (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
            ("map", "odom")
        );
        let mo = pose2_from_transform(&t.transform).unwrap();
        assert!((mo.translation.vector - e.map_from_odom.translation.vector).norm() < 1e-12);
        assert!((heading(&mo) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn path_has_one_pose_per_waypoint_in_order() {
        let p = PlanReport {
            replan: None,
            stamp: Stamp { nanos: 3 },
            node_ids: vec![0, 4, 2],
            map_from_waypoints: vec![
                pose(0.0, 0.0, 0.0),
                pose(1.0, 0.0, 1.0),
                pose(1.0, 2.0, 1.0),
            ],
        };
        let m = path_message(&p, "map");
        assert_eq!(m.poses.len(), 3);
        for (ps, w) in m.poses.iter().zip(&p.map_from_waypoints) {
            let q = pose2_from_pose(&ps.pose).unwrap();
            assert!((q.translation.vector - w.translation.vector).norm() < 1e-12);
            assert!((heading(&q) - heading(w)).abs() < 1e-12);
            assert_eq!(ps.header.frame_id, "map");
        }
    }

    #[test]
    fn health_levels_map_to_diagnostic_levels() {
        let h = |level, n: i64| HealthReport {
            stamp: Stamp { nanos: n },
            name: "watchdog".into(),
            level,
            message: "m".into(),
        };
        let d = diagnostics_message(
            &[
                h(HealthLevel::Ok, 1),
                h(HealthLevel::Warn, 5),
                h(HealthLevel::Error, 2),
                h(HealthLevel::Stale, 3),
            ],
            "/brule",
        );
        let levels: Vec<u8> = d.status.iter().map(|s| s.level).collect();
        assert_eq!(levels, vec![0, 1, 2, 3]);
        assert_eq!(d.header.stamp.nanosec, 5);
        assert!(
            d.status
                .iter()
                .all(|s| s.name == "brule/watchdog" && s.hardware_id == "/brule")
        );
    }
}
