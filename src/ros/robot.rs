//! `connect`: one ROS 2 node with every subscription and publisher of the robot binary,
//! handed out as the runtime's seams (`Odometry`, `Camera`s, `CommandSink`, `Telemetry`).
//!
//! What flows in: a validated [`RosConfig`] and the runtime's [`Clock`]. What flows out:
//! [`RosRobot`]. The adapters share the node; it lives until the last of them is dropped.

use std::sync::Arc;

use super::RosError;
use super::config::{CmdVelKind, RosConfig, SensorReliability, SpotRelease, SpotSetup};
use super::context::RosNode;
use super::inputs::{OdomTf, RosCamera, RosOdometry};
use super::outputs::{
    CmdPublisher, RosCommandSink, RosTelemetry, TelemetryPublishers, latched_qos, publisher_qos,
};
use super::services::{ServiceError, TriggerClient};
use crate::msgs::RosMessage;
use crate::msgs::brule_msgs::TagDetection;
use crate::msgs::diagnostic_msgs::DiagnosticArray;
use crate::msgs::geometry_msgs::{PoseStamped, PoseWithCovarianceStamped, Twist, TwistStamped};
use crate::msgs::nav_msgs::{Odometry as OdometryMsg, Path};
use crate::msgs::sensor_msgs::{CameraInfo, Image};
use crate::msgs::tf2_msgs::TfMessage;
use crate::sensors::Clock;
use ros2_client::Subscription;
use ros2_client::ros2::QosProfile;

/// The ROS 2 robot: sources and sinks for the runtime, all on one node.
pub struct RosRobot {
    /// `nav_msgs/Odometry` on `odom_topic`.
    pub odometry: RosOdometry,
    /// One per configured camera, in config order (index = camera id).
    pub cameras: Vec<RosCamera>,
    /// `cmd_vel`.
    pub commands: RosCommandSink,
    /// Estimate, TF, plan, detections, diagnostics.
    pub telemetry: RosTelemetry,
    /// The DDS domain the node joined.
    pub domain_id: u16,
    /// A simulator's true pose (`ground_truth_topic`, when configured), for the run log only.
    pub ground_truth: Option<GroundTruth>,
    /// The static transforms (`tf_static_topic`; reliable, transient-local, so transforms
    /// latched before we started arrive too): camera mounts for `extrinsics: tf`.
    /// `None` unless `read_tf_static`.
    pub tf_static: Option<Subscription<TfMessage>>,
    /// The driver's motion services, when `spot_setup` or `spot_release` asks for them.
    pub services: Option<DriverServices>,
}

/// The Spot driver's `std_srvs/Trigger` services (spot_ros2), relative to the node's
/// namespace as the driver's are: `claim`, `power_on`, `stand`, `sit`, `release`.
pub struct DriverServices {
    /// `claim`: take the lease.
    pub claim: TriggerClient,
    /// `power_on`: motors on.
    pub power_on: TriggerClient,
    /// `stand`.
    pub stand: TriggerClient,
    /// `sit`.
    pub sit: TriggerClient,
    /// `release`: give the lease back.
    pub release: TriggerClient,
    /// Longest wait for one call.
    pub timeout: std::time::Duration,
    node: Arc<RosNode>,
}

impl DriverServices {
    /// `claim`, `power_on`, `stand`, in order; stops at the first that fails. Each success
    /// is logged with the driver's message.
    pub async fn prepare(&self) -> Result<(), ServiceError> {
        for s in [&self.claim, &self.power_on, &self.stand] {
            let msg = s.call(&self.node, self.timeout).await?;
            tracing::info!("{}: {msg}", s.service());
        }
        Ok(())
    }

    /// `sit`, then `release` (both tried; the errors are returned, not fatal: the robot was
    /// already told to stop).
    pub async fn release(&self) -> Vec<ServiceError> {
        let mut errors = Vec::new();
        for s in [&self.sit, &self.release] {
            match s.call(&self.node, self.timeout).await {
                Ok(msg) => tracing::info!("{}: {msg}", s.service()),
                Err(e) => errors.push(e),
            }
        }
        errors
    }
}

/// Service names of the Spot driver, relative (resolved in the node's namespace).
pub const DRIVER_SERVICES: [&str; 5] = ["claim", "power_on", "stand", "sit", "release"];

/// QoS of the `/tf_static` subscription: reliable and transient-local, as tf2's static
/// broadcaster publishes, so that transforms sent before we joined are delivered.
pub fn tf_static_qos() -> QosProfile {
    use ros2_client::qos::{Durability, History, WhenFull};
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 100 })
}

/// The subscription to a simulator's true pose (hardware-in-the-loop runs). Holds the node.
pub struct GroundTruth {
    subscription: ros2_client::Subscription<PoseStamped>,
    _node: Arc<RosNode>,
}

impl GroundTruth {
    /// The next true pose (stamp, `map_from_robot` flattened onto the ground plane); `None`
    /// once the subscription fails. A message whose pose is not finite is skipped.
    pub async fn next(&self) -> Option<(crate::types::Stamp, crate::geometry::Pose2)> {
        loop {
            let (msg, _) = self.subscription.async_take().await.ok()?;
            if let Ok(p) = crate::msgs::convert::pose2_from_pose(&msg.pose) {
                return Some((msg.header.stamp.into(), p));
            }
        }
    }
}

impl crate::sensors::GroundTruthSource for GroundTruth {
    fn next_truth(
        &mut self,
    ) -> futures::future::BoxFuture<'_, Option<(crate::types::Stamp, crate::geometry::Pose2)>> {
        Box::pin(self.next())
    }
}

/// QoS of our subscriptions: the configured reliability, volatile, keep-last `depth`.
pub fn subscription_qos(reliability: SensorReliability, depth: usize) -> QosProfile {
    use ros2_client::qos::{Durability, History, WhenFull};
    let q = QosProfile::subscription_default()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth });
    match reliability {
        SensorReliability::BestEffort => q.reliability_best_effort(),
        SensorReliability::Reliable => q.reliability_reliable(WhenFull::Fail),
    }
}

/// Creates the node (see [`RosNode::new`]: only `config.networks`, domain from the config or
/// `ROS_DOMAIN_ID`) and every subscription and publisher. Call inside a tokio runtime.
/// `config` must have been validated ([`RosConfig::validate`]).
pub fn connect(config: &RosConfig, clock: Arc<dyn Clock>) -> Result<RosRobot, RosError> {
    let mut node = RosNode::new(config)?;
    let sub_qos = subscription_qos(config.sensor_reliability, config.sensor_queue_depth);
    let odom_sub =
        node.subscription::<OdometryMsg>(&config.odom_topic, OdometryMsg::type_name(), &sub_qos)?;
    let mut camera_subs = Vec::with_capacity(config.cameras.len());
    for cam in &config.cameras {
        let image = node.subscription::<Image>(&cam.image_topic, Image::type_name(), &sub_qos)?;
        let info = node.subscription::<CameraInfo>(
            &cam.camera_info_topic,
            CameraInfo::type_name(),
            &sub_qos,
        )?;
        camera_subs.push((cam.image_topic.clone(), image, info));
    }
    let cmd_qos = publisher_qos(10);
    let cmd = match config.cmd_vel_kind {
        CmdVelKind::Twist => CmdPublisher::Twist(node.publisher(
            &config.cmd_vel_topic,
            Twist::type_name(),
            &cmd_qos,
        )?),
        CmdVelKind::TwistStamped => CmdPublisher::Stamped(node.publisher(
            &config.cmd_vel_topic,
            TwistStamped::type_name(),
            &cmd_qos,
        )?),
    };
    let tf = if config.publish_tf {
        Some(node.publisher::<TfMessage>(
            &config.tf_topic,
            TfMessage::type_name(),
            &publisher_qos(100),
        )?)
    } else {
        None
    };
    let pubs = TelemetryPublishers {
        estimate: node.publisher::<PoseWithCovarianceStamped>(
            &config.estimate_topic,
            PoseWithCovarianceStamped::type_name(),
            &publisher_qos(10),
        )?,
        tf,
        plan: node.publisher::<Path>(&config.plan_topic, Path::type_name(), &latched_qos())?,
        detections: node.publisher::<TagDetection>(
            &config.detections_topic,
            TagDetection::type_name(),
            &publisher_qos(50),
        )?,
        diagnostics: node.publisher::<DiagnosticArray>(
            &config.diagnostics_topic,
            DiagnosticArray::type_name(),
            &publisher_qos(10),
        )?,
    };
    let odom_tf = if config.publish_odom_tf {
        Some(OdomTf::new(node.publisher::<TfMessage>(
            &config.tf_topic,
            TfMessage::type_name(),
            &publisher_qos(100),
        )?))
    } else {
        None
    };
    let truth_sub = match &config.ground_truth_topic {
        Some(t) => Some(node.subscription::<PoseStamped>(
            t,
            PoseStamped::type_name(),
            &subscription_qos(SensorReliability::BestEffort, 10),
        )?),
        None => None,
    };
    let tf_static = if config.read_tf_static {
        Some(node.subscription::<TfMessage>(
            &config.tf_static_topic,
            TfMessage::type_name(),
            &tf_static_qos(),
        )?)
    } else {
        None
    };
    let clients =
        if config.spot_setup != SpotSetup::None || config.spot_release != SpotRelease::None {
            let mut made = Vec::with_capacity(DRIVER_SERVICES.len());
            for name in DRIVER_SERVICES {
                made.push(TriggerClient::new(&mut node, name, config.service_mapping)?);
            }
            Some(made)
        } else {
            None
        };
    let domain_id = node.domain_id();
    let node = Arc::new(node);
    let services = clients.and_then(|made| {
        let [claim, power_on, stand, sit, release]: [TriggerClient; 5] = made.try_into().ok()?;
        Some(DriverServices {
            claim,
            power_on,
            stand,
            sit,
            release,
            timeout: std::time::Duration::from_secs_f64(config.service_timeout_s),
            node: node.clone(),
        })
    });
    let ground_truth = truth_sub.map(|subscription| GroundTruth {
        subscription,
        _node: node.clone(),
    });
    let odometry = RosOdometry::new(
        &config.odom_topic,
        odom_sub,
        &config.odom_frame,
        &config.base_frame,
        node.clone(),
    )
    .with_odom_tf(odom_tf);
    let cameras = camera_subs
        .into_iter()
        .enumerate()
        .map(|(i, (topic, image, info))| {
            RosCamera::new(i, &topic, image, info, config.max_image_bytes, node.clone())
        })
        .collect();
    let commands = RosCommandSink::new(cmd, config, clock, node.clone());
    let telemetry = RosTelemetry::new(pubs, config, node);
    tracing::info!(
        "ROS 2 node {}/{} on domain {domain_id}, interfaces {:?}, {} camera(s)",
        config.namespace.trim_end_matches('/'),
        config.node_name,
        config.networks,
        config.cameras.len()
    );
    Ok(RosRobot {
        odometry,
        cameras,
        commands,
        telemetry,
        domain_id,
        ground_truth,
        tf_static,
        services,
    })
}
