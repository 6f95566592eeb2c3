//! ROS 2 over loopback, inside a private network namespace: a test node (its own DDS
//! participant) publishes `nav_msgs/Odometry` and `sensor_msgs/Image` + `CameraInfo`; the
//! robot binary's node (`brule::ros::connect`) consumes them through the runtime's `Odometry`
//! and `Camera` seams and publishes `geometry_msgs/Twist` on `cmd_vel` and `nav_msgs/Path`;
//! the test node receives those and checks every field.
//!
//! Outside a private network namespace the tests print why and return (they never open a
//! participant there). Run them for real with
//! `unshare -n bash -c 'ip link set lo up; cargo test --test ros_loopback'` (as `.ci/test` does).

// Test harness: a failed unwrap/expect here is a failed test, not a panic on input
// (clippy.toml lets `#[test]` fns unwrap; this covers the helpers too).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::time::{Duration, Instant};

use brule::geometry::{heading, pose};
use brule::msgs::RosMessage;
use brule::msgs::convert::{covariance36_from_planar, pose2_from_pose, quaternion_from_yaw};
use brule::msgs::geometry_msgs::{Twist, TwistStamped};
use brule::msgs::nav_msgs::{Odometry as OdometryMsg, Path};
use brule::msgs::sensor_msgs::{CameraInfo, Image};
use brule::msgs::std_msgs::Header;
use brule::ros::outputs::publisher_qos;
use brule::ros::robot::subscription_qos;
use brule::ros::{CmdVelKind, RosCameraTopics, RosConfig, RosNode, SensorReliability, connect};
use brule::sensors::{
    Camera, Clock, CommandSink, Odometry, PlanReport, SimClock, Telemetry, VelocityCommand,
    WallClock,
};
use brule::types::Stamp;
use futures::StreamExt;
use nalgebra::Matrix3;

fn in_private_netns(test: &str) -> bool {
    brule::ros::peers::in_private_netns(test)
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("tokio runtime")
}

const W: u32 = 320;
const H: u32 = 240;

/// An rgb8 test image (230 KB: DDS fragments it) whose pixel (u, v) encodes u, v and `seq`.
fn test_image(seq: u32, stamp: Stamp) -> Image {
    let mut data = Vec::with_capacity((W * H * 3) as usize);
    for v in 0..H {
        for u in 0..W {
            data.extend([(u % 256) as u8, (v % 256) as u8, (seq % 256) as u8]);
        }
    }
    Image {
        header: Header::new(stamp, "cam0_optical"),
        height: H,
        width: W,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: W * 3,
        data,
    }
}

fn test_info(stamp: Stamp) -> CameraInfo {
    CameraInfo {
        header: Header::new(stamp, "cam0_optical"),
        height: H,
        width: W,
        distortion_model: "plumb_bob".into(),
        d: vec![0.01, -0.02, 0.0, 0.0, 0.0],
        k: [400.0, 0.0, 160.0, 0.0, 400.0, 120.0, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            400.0, 0.0, 160.0, 0.0, 0.0, 400.0, 120.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        ..CameraInfo::default()
    }
}

/// The odometry message number `k`: a known pose, yaw and covariance.
fn test_odometry(k: u32) -> OdometryMsg {
    let mut m = OdometryMsg {
        header: Header::new(
            Stamp {
                nanos: 1_000_000_000 + k as i64 * 20_000_000,
            },
            "odom",
        ),
        child_frame_id: "base_link".into(),
        ..OdometryMsg::default()
    };
    m.pose.pose.position.x = 0.1 * k as f64;
    m.pose.pose.position.y = -0.05 * k as f64;
    m.pose.pose.orientation = quaternion_from_yaw(0.01 * k as f64);
    m.pose.covariance = covariance36_from_planar(&Matrix3::from_diagonal(&nalgebra::Vector3::new(
        0.04, 0.04, 0.01,
    )));
    m.twist.twist.linear.x = 0.5;
    m.twist.twist.angular.z = 0.25;
    m
}

fn robot_config(domain_id: u16) -> RosConfig {
    RosConfig {
        domain_id: Some(domain_id),
        node_name: "brule".into(),
        cameras: vec![RosCameraTopics {
            image_topic: "/cam0/image_raw".into(),
            camera_info_topic: "/cam0/camera_info".into(),
        }],
        ..RosConfig::default()
    }
}

#[test]
fn robot_node_consumes_odometry_and_images_and_publishes_twist_and_path() {
    if !in_private_netns("robot_node_consumes_odometry_and_images_and_publishes_twist_and_path") {
        return;
    }
    let rt = runtime();
    rt.block_on(async {
        let domain = 211;
        let config = robot_config(domain);
        // The sink's clock is simulated: the expiry stop is checked against the time the test
        // sets, not against DDS latency on the wall clock (qemu is 10-30x slower).
        let sim_clock = SimClock::new(Stamp {
            nanos: 7_000_000_000,
        });
        let clock: Arc<dyn Clock> = Arc::new(sim_clock.clone());
        let mut robot = connect(&config, clock.clone()).expect("robot node");
        assert_eq!(robot.domain_id, domain);

        // The test node: its own participant, publishing sensors and listening to commands.
        let mut tester = RosNode::new(&RosConfig {
            node_name: "sensor_sim".into(),
            ..config.clone()
        })
        .expect("test node");
        let pq = publisher_qos(10);
        let odom_pub = tester
            .publisher::<OdometryMsg>("/odom", OdometryMsg::type_name(), &pq)
            .unwrap();
        let image_pub = tester
            .publisher::<Image>("/cam0/image_raw", Image::type_name(), &pq)
            .unwrap();
        let info_pub = tester
            .publisher::<CameraInfo>("/cam0/camera_info", CameraInfo::type_name(), &pq)
            .unwrap();
        let sq = subscription_qos(SensorReliability::Reliable, 50);
        let twist_sub = tester
            .subscription::<Twist>("/cmd_vel", Twist::type_name(), &sq)
            .unwrap();
        let path_sub = tester
            .subscription::<Path>(
                "/brule/plan",
                Path::type_name(),
                &brule::ros::outputs::latched_qos(),
            )
            .unwrap();

        let publisher = async move {
            let mut k = 0u32;
            loop {
                let stamp = Stamp {
                    nanos: 2_000_000_000 + k as i64 * 50_000_000,
                };
                let _ = odom_pub.async_publish(test_odometry(k)).await;
                let _ = info_pub.async_publish(test_info(stamp)).await;
                let _ = image_pub.async_publish(test_image(k, stamp)).await;
                k += 1;
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        };
        let publisher = tokio::spawn(publisher);

        let checks = async {
            // Odometry: pose, yaw, covariance (rotated into the body frame), twist, stamp.
            let mut got_odom = 0;
            while got_odom < 5 {
                let r = robot
                    .odometry
                    .next_reading()
                    .await
                    .expect("odometry")
                    .expect("a valid reading");
                let k = ((r.sample.stamp.nanos - 1_000_000_000) / 20_000_000) as u32;
                let want = test_odometry(k);
                let p = r.sample.odom_from_robot;
                assert!((p.translation.vector.x - want.pose.pose.position.x).abs() < 1e-12);
                assert!((p.translation.vector.y - want.pose.pose.position.y).abs() < 1e-12);
                assert!((heading(&p) - 0.01 * k as f64).abs() < 1e-12);
                let c = r.covariance_body;
                assert!(
                    (c[(0, 0)] - 0.04).abs() < 1e-12 && (c[(2, 2)] - 0.01).abs() < 1e-12,
                    "{c}"
                );
                let t = r.twist.expect("twist");
                assert_eq!((t.linear_mps, t.angular_radps), (0.5, 0.25));
                got_odom += 1;
            }
            // Images: rgb8 -> mono8 luma, stamp and camera index kept, camera info latched.
            let cam = robot.cameras.first_mut().expect("one camera");
            let frame = loop {
                if let Some(f) = cam.next_frame().await.expect("camera") {
                    break f;
                }
            };
            assert_eq!(
                (
                    frame.width(),
                    frame.height(),
                    frame.stride(),
                    frame.camera()
                ),
                (W, H, W, 0)
            );
            let seq = ((frame.stamp().nanos - 2_000_000_000) / 50_000_000) as u32;
            for (v, u) in [(0u32, 0u32), (10, 300), (239, 319), (128, 64)] {
                let want =
                    brule::ros::image::luma((u % 256) as u8, (v % 256) as u8, (seq % 256) as u8);
                assert_eq!(frame.pixel(u, v), Some(want), "pixel ({u}, {v})");
            }
            let info = cam.camera_info().expect("camera info kept");
            assert_eq!((info.width, info.height, info.k[0]), (W, H, 400.0));

            // Outputs: a Twist with its values, then a zero Twist from the expiry task.
            let now = clock.now();
            let cmd = VelocityCommand {
                stamp: now,
                expires_at: now.plus_secs(0.3),
                linear_mps: 0.3,
                angular_radps: -0.2,
            };
            let plan = PlanReport {
                replan: None,
                stamp: now,
                node_ids: vec![0, 3, 7],
                map_from_waypoints: vec![
                    pose(0.0, 0.0, 0.0),
                    pose(2.0, 0.0, 0.5),
                    pose(2.0, 3.0, 1.5),
                ],
            };
            let twists = twist_sub.async_stream();
            futures::pin_mut!(twists);
            let sent_at = Instant::now();
            // Publish until the subscriber has matched and received one (volatile QoS). The
            // simulated clock stands still meanwhile, so no command expires.
            let first = loop {
                robot.commands.send_velocity(&cmd).expect("send");
                match tokio::time::timeout(Duration::from_millis(200), twists.next()).await {
                    Ok(Some(Ok((t, _)))) => break t,
                    Ok(other) => panic!("twist stream: {other:?}"),
                    Err(_) => continue,
                }
            };
            assert_eq!((first.linear.x, first.angular.z), (0.3, -0.2));
            assert_eq!(
                (
                    first.linear.y,
                    first.linear.z,
                    first.angular.x,
                    first.angular.y
                ),
                (0.0, 0.0, 0.0, 0.0)
            );
            eprintln!(
                "first Twist after {:.0} ms",
                sent_at.elapsed().as_secs_f64() * 1e3
            );
            // The expiry task waits for exactly the command's expiry on the clock...
            while sim_clock.next_deadline().is_none() {
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            assert_eq!(sim_clock.next_deadline(), Some(cmd.expires_at));
            // ...and does not fire before it: 1 ns short of it, its sleep is still registered
            // (a sleep that fires leaves the clock's list at once, in `set_time`).
            sim_clock.set_time(Stamp {
                nanos: cmd.expires_at.nanos - 1,
            });
            assert_eq!(sim_clock.next_deadline(), Some(cmd.expires_at));
            // At the expiry, the zero command follows (after any duplicates of the command
            // sent while matching), and the expiry task has nothing left to wait for.
            sim_clock.set_time(cmd.expires_at);
            loop {
                match twists.next().await {
                    Some(Ok((t, _))) if t.linear.x == 0.0 && t.angular.z == 0.0 => break,
                    Some(Ok((t, _))) => assert_eq!((t.linear.x, t.angular.z), (0.3, -0.2)),
                    other => panic!("twist stream: {other:?}"),
                }
            }
            assert_eq!(sim_clock.next_deadline(), None);

            robot.telemetry.publish_plan(&plan).expect("plan");
            let paths = path_sub.async_stream();
            futures::pin_mut!(paths);
            let (path, _) = tokio::time::timeout(Duration::from_secs(5), paths.next())
                .await
                .expect("a Path within 5 s")
                .expect("stream")
                .expect("path");
            assert_eq!(path.header.frame_id, "map");
            assert_eq!(path.poses.len(), 3);
            for (ps, w) in path.poses.iter().zip(&plan.map_from_waypoints) {
                let q = pose2_from_pose(&ps.pose).expect("finite pose");
                assert!((q.translation.vector - w.translation.vector).norm() < 1e-12);
                assert!((heading(&q) - heading(w)).abs() < 1e-12);
            }
            assert_eq!(Stamp::from(path.header.stamp), now);
        };
        tokio::time::timeout(Duration::from_secs(30), checks)
            .await
            .expect("loopback checks within 30 s");
        publisher.abort();
        let counts = robot
            .cameras
            .first()
            .map(|c| c.counters().snapshot())
            .unwrap_or_default();
        assert!(
            counts.accepted >= 1 && counts.received >= counts.accepted,
            "{counts:?}"
        );
    });
}

#[test]
fn oversized_images_are_refused_and_twist_stamped_is_offered() {
    if !in_private_netns("oversized_images_are_refused_and_twist_stamped_is_offered") {
        return;
    }
    let rt = runtime();
    rt.block_on(async {
        let config = RosConfig {
            max_image_bytes: 100_000, // the 230 KB rgb8 test image is over it
            cmd_vel_kind: CmdVelKind::TwistStamped,
            ..robot_config(212)
        };
        let clock: Arc<dyn Clock> = Arc::new(WallClock);
        let mut robot = connect(&config, clock.clone()).expect("robot node");
        let mut tester = RosNode::new(&RosConfig {
            node_name: "sensor_sim".into(),
            ..config.clone()
        })
        .expect("test node");
        let pq = publisher_qos(10);
        let image_pub = tester
            .publisher::<Image>("/cam0/image_raw", Image::type_name(), &pq)
            .unwrap();
        let info_pub = tester
            .publisher::<CameraInfo>("/cam0/camera_info", CameraInfo::type_name(), &pq)
            .unwrap();
        let sq = subscription_qos(SensorReliability::Reliable, 50);
        let twist_sub = tester
            .subscription::<TwistStamped>("/cmd_vel", TwistStamped::type_name(), &sq)
            .unwrap();
        let publisher = tokio::spawn(async move {
            let mut k = 0u32;
            loop {
                let stamp = Stamp {
                    nanos: 5_000_000_000 + k as i64,
                };
                let _ = info_pub.async_publish(test_info(stamp)).await;
                let _ = image_pub.async_publish(test_image(k, stamp)).await;
                k += 1;
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        });
        let checks = async {
            let cam = robot.cameras.first_mut().expect("one camera");
            let counters = cam.counters();
            for _ in 0..3 {
                let r = cam.next_frame().await.expect("camera alive");
                assert!(
                    r.is_none(),
                    "an image over max_image_bytes must not become a frame"
                );
            }
            let c = counters.snapshot();
            assert!(c.rejected >= 3 && c.accepted == 0, "{c:?}");

            let twists = twist_sub.async_stream();
            futures::pin_mut!(twists);
            let t = loop {
                let now = clock.now();
                let cmd = VelocityCommand {
                    stamp: now,
                    expires_at: now.plus_secs(1.0),
                    linear_mps: -0.1,
                    angular_radps: 0.4,
                };
                robot.commands.send_velocity(&cmd).expect("send");
                match tokio::time::timeout(Duration::from_millis(200), twists.next()).await {
                    Ok(Some(Ok((t, _)))) => break (t, now),
                    Ok(other) => panic!("twist stream: {other:?}"),
                    Err(_) => continue,
                }
            };
            let (msg, _) = t;
            assert_eq!(msg.header.frame_id, "base_link");
            assert_eq!((msg.twist.linear.x, msg.twist.angular.z), (-0.1, 0.4));
            // A NaN command is never forwarded: the sink stops the robot and reports it.
            let now = clock.now();
            let bad = VelocityCommand {
                stamp: now,
                expires_at: now.plus_secs(1.0),
                linear_mps: f64::NAN,
                angular_radps: 0.0,
            };
            assert!(robot.commands.send_velocity(&bad).is_err());
            loop {
                match twists.next().await {
                    Some(Ok((t, _))) if t.twist.linear.x == 0.0 && t.twist.angular.z == 0.0 => {
                        break;
                    }
                    Some(Ok((t, _))) => {
                        assert!(t.twist.linear.x.is_finite(), "NaN reached the wire")
                    }
                    other => panic!("twist stream: {other:?}"),
                }
            }
        };
        tokio::time::timeout(Duration::from_secs(30), checks)
            .await
            .expect("checks within 30 s");
        publisher.abort();
    });
}

#[test]
fn estimate_tf_detections_and_diagnostics_reach_ros_subscribers() {
    use brule::msgs::brule_msgs::TagDetection;
    use brule::msgs::convert::{planar_from_covariance36, pose2_from_transform};
    use brule::msgs::diagnostic_msgs::DiagnosticArray;
    use brule::msgs::geometry_msgs::PoseWithCovarianceStamped;
    use brule::msgs::tf2_msgs::TfMessage;
    use brule::sensors::{DetectionReport, EstimateReport, HealthLevel, HealthReport};
    use brule::types::RangeBearing;

    if !in_private_netns("estimate_tf_detections_and_diagnostics_reach_ros_subscribers") {
        return;
    }
    let rt = runtime();
    rt.block_on(async {
        let config = robot_config(214);
        let clock: Arc<dyn Clock> = Arc::new(WallClock);
        let mut robot = connect(&config, clock.clone()).expect("robot node");
        let mut tester = RosNode::new(&RosConfig {
            node_name: "viewer".into(),
            ..config.clone()
        })
        .expect("test node");
        let sq = subscription_qos(SensorReliability::Reliable, 50);
        let est_sub = tester
            .subscription::<PoseWithCovarianceStamped>(
                "/brule/estimate",
                PoseWithCovarianceStamped::type_name(),
                &sq,
            )
            .unwrap();
        let tf_sub = tester
            .subscription::<TfMessage>("/tf", TfMessage::type_name(), &sq)
            .unwrap();
        let det_sub = tester
            .subscription::<TagDetection>("/brule/tag_detections", TagDetection::type_name(), &sq)
            .unwrap();
        let diag_sub = tester
            .subscription::<DiagnosticArray>("/diagnostics", DiagnosticArray::type_name(), &sq)
            .unwrap();
        let stamp = Stamp {
            nanos: 7_000_000_123,
        };
        let estimate = EstimateReport {
            stamp,
            map_from_robot: pose(3.0, -1.0, 0.4),
            covariance_body: Matrix3::from_diagonal(&nalgebra::Vector3::new(0.5, 0.2, 0.05)),
            map_from_odom: pose(0.25, 0.5, -0.1),
        };
        let detection = DetectionReport {
            observation: RangeBearing {
                stamp,
                camera: 2,
                tag_id: 17,
                range_m: 4.5,
                bearing_rad: -0.3,
                covariance: nalgebra::Matrix2::new(0.01, 0.001, 0.001, 0.002),
            },
            masked: true,
        };
        let health = HealthReport {
            stamp,
            name: "watchdog".into(),
            level: HealthLevel::Error,
            message: "odometry stale for 0.6 s".into(),
        };
        let checks = async {
            let est = est_sub.async_stream();
            let tf = tf_sub.async_stream();
            let det = det_sub.async_stream();
            let diag = diag_sub.async_stream();
            futures::pin_mut!(est, tf, det, diag);
            let (mut e, mut t, mut d, mut g) = (None, None, None, None);
            // Volatile QoS: publish until every subscriber has matched and received one.
            while e.is_none() || t.is_none() || d.is_none() || g.is_none() {
                robot
                    .telemetry
                    .publish_estimate(&estimate)
                    .expect("estimate");
                robot
                    .telemetry
                    .publish_detections(std::slice::from_ref(&detection))
                    .expect("detections");
                robot
                    .telemetry
                    .publish_health(std::slice::from_ref(&health))
                    .expect("health");
                let window = tokio::time::sleep(Duration::from_millis(100));
                tokio::pin!(window);
                loop {
                    tokio::select! {
                        Some(Ok((m, _))) = est.next(), if e.is_none() => e = Some(m),
                        Some(Ok((m, _))) = tf.next(), if t.is_none() => t = Some(m),
                        Some(Ok((m, _))) = det.next(), if d.is_none() => d = Some(m),
                        Some(Ok((m, _))) = diag.next(), if g.is_none() => g = Some(m),
                        _ = &mut window => break,
                    }
                }
            }
            (e, t, d, g)
        };
        let (e, t, d, g) = tokio::time::timeout(Duration::from_secs(30), checks)
            .await
            .expect("all four topics within 30 s");
        let (e, t, d, g) = (e.unwrap(), t.unwrap(), d.unwrap(), g.unwrap());

        assert_eq!(e.header.frame_id, "map");
        assert_eq!(Stamp::from(e.header.stamp), stamp);
        let p = pose2_from_pose(&e.pose.pose).unwrap();
        assert!((p.translation.vector.x - 3.0).abs() < 1e-12 && (heading(&p) - 0.4).abs() < 1e-12);
        // Body covariance rotated by the heading into the map frame: trace and theta kept.
        let c = planar_from_covariance36(&e.pose.covariance).unwrap();
        let (s, co) = 0.4f64.sin_cos();
        assert!(
            (c[(0, 0)] - (0.5 * co * co + 0.2 * s * s)).abs() < 1e-12,
            "{c}"
        );
        assert!((c[(0, 1)] - (0.5 - 0.2) * s * co).abs() < 1e-12, "{c}");
        assert!((c[(2, 2)] - 0.05).abs() < 1e-12);

        let tr = t.transforms.first().expect("one transform");
        assert_eq!(
            (tr.header.frame_id.as_str(), tr.child_frame_id.as_str()),
            ("map", "odom")
        );
        let mo = pose2_from_transform(&tr.transform).unwrap();
        assert!(
            (mo.translation.vector.y - 0.5).abs() < 1e-12 && (heading(&mo) + 0.1).abs() < 1e-12
        );

        assert_eq!((d.tag_id, d.camera_index, d.masked), (17, 2, true));
        assert_eq!((d.range_m, d.bearing_rad), (4.5, -0.3));
        assert_eq!(d.covariance, [0.01, 0.001, 0.001, 0.002]);
        assert_eq!(d.header.frame_id, "base_link");

        let st = g.status.first().expect("one status");
        assert_eq!(st.level, 2);
        assert_eq!(st.name, "brule/watchdog");
        assert_eq!(st.message, "odometry stale for 0.6 s");
        assert_eq!(st.hardware_id, "/brule");
    });
}

/// With `publish_odom_tf`, each odometry message received is republished as the
/// `odom -> base_link` transform (its stamp and pose), next to nothing else on `/tf`.
#[test]
fn odometry_is_republished_as_odom_to_base_tf_when_configured() {
    use brule::msgs::convert::pose2_from_transform;
    use brule::msgs::tf2_msgs::TfMessage;

    if !in_private_netns("odometry_is_republished_as_odom_to_base_tf_when_configured") {
        return;
    }
    let rt = runtime();
    rt.block_on(async {
        let config = RosConfig {
            publish_odom_tf: true,
            ..robot_config(216)
        };
        let mut robot = connect(&config, Arc::new(WallClock)).expect("robot node");
        let mut tester = RosNode::new(&RosConfig {
            node_name: "driver".into(),
            ..config.clone()
        })
        .expect("test node");
        let odom_pub = tester
            .publisher::<OdometryMsg>("/odom", OdometryMsg::type_name(), &publisher_qos(10))
            .unwrap();
        let tf_sub = tester
            .subscription::<TfMessage>(
                "/tf",
                TfMessage::type_name(),
                &subscription_qos(SensorReliability::Reliable, 50),
            )
            .unwrap();
        let odometry = &mut robot.odometry;
        let check = async {
            let tf = tf_sub.async_stream();
            futures::pin_mut!(tf);
            let mut k = 0u32;
            loop {
                k += 1;
                odom_pub
                    .publish(test_odometry(k))
                    .expect("publish odometry");
                let window = tokio::time::sleep(Duration::from_millis(50));
                tokio::pin!(window);
                loop {
                    tokio::select! {
                        r = odometry.next_reading() => { r.expect("odometry"); }
                        Some(Ok((m, _))) = tf.next() => return m,
                        _ = &mut window => break,
                    }
                }
            }
        };
        let m: TfMessage = tokio::time::timeout(Duration::from_secs(20), check)
            .await
            .expect("an odom -> base_link transform within 20 s");
        let t = m.transforms.first().expect("one transform");
        assert_eq!(
            (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
            ("odom", "base_link")
        );
        // It is one of the messages sent: pose and stamp of the same k.
        let k = (Stamp::from(t.header.stamp).nanos - 1_000_000_000) / 20_000_000;
        let p = pose2_from_transform(&t.transform).unwrap();
        assert!(
            (p.translation.vector.x - 0.1 * k as f64).abs() < 1e-12,
            "k {k}"
        );
        assert!((heading(&p) - 0.01 * k as f64).abs() < 1e-12, "k {k}");
    });
}
