//! Interoperability with eProsima Fast DDS, the default DDS of ROS 2 Humble and of the public
//! Spot driver (spot_ros2): `tests/interop/fastdds_peer/` is a C++ program on Debian 12's
//! libfastrtps 2.9 that stands in for spot_ros2 launched with `spot_name:=spot` (odometry,
//! `/tf_static` camera mounts, 640x480 bgr8 images and camera infos for five cameras, the
//! claim/power_on/stand/sit/release Trigger services, cmd_vel obeyed only once standing). Our
//! node (`brule::ros::connect`) must decode what it sends, its services must answer our calls
//! and it must obey our Twist.
//!
//! Runs only inside a private network namespace (like `tests/ros_interop.rs`) and when the peer
//! can be built: `$BRULE_FASTDDS_PEER` (what `.ci/test` builds and exports), else
//! `tests/interop/build_fastdds_peer.sh` is run here (needs `libfastrtps-dev libfastcdr-dev` and
//! g++; fast when up to date). Otherwise the test prints SKIPPED and returns; under `CI=true` it
//! fails (`brule::ros::peers::skip_test`).
//!
//! Services: the crate has no service client yet, so `TestNode::trigger` below is a minimal one
//! on ros2-client. It uses `ServiceMapping::Enhanced`, the mapping rmw_fastrtps uses: no header
//! in the payload, the request identified by the DDS sample identity of its DATA, the reply
//! carrying it as the `related_sample_identity` inline QoS (see the comment at the top of
//! `tests/interop/fastdds_peer/fastdds_peer.cpp`). Measured 2026-12-24 against the peer:
//! `Basic` and `Cyclone` get every reply but fail to decode it ("unexpected end of input",
//! "Expected 0 or 1 as Boolean, got: 116": they look for a header the reply does not have).

// Test helpers outside `#[test]` functions unwrap too: a failure is a test failure.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader};
use std::net::Ipv4Addr;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use brule::geometry::heading;
use brule::msgs::tf2_msgs::TfMessage;
use brule::ros::{RosCameraTopics, RosConfig, connect};
use brule::sensors::{Camera, Clock, CommandSink, Odometry, VelocityCommand, WallClock};
use futures::StreamExt;
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::ros2::QosProfile;
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, ServiceMapping, ServiceTypeName,
};
use serde::{Deserialize, Serialize};

/// The robot's namespace (`spot_name:=spot`).
const NS: &str = "/spot";

/// The peer binary: `$BRULE_FASTDDS_PEER`, else built here by the build script.
fn fastdds_peer() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("BRULE_FASTDDS_PEER") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(format!(
                "BRULE_FASTDDS_PEER={} is not a file (did tests/interop/build_fastdds_peer.sh fail?)",
                p.display()
            ))
        };
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new("bash")
        .arg(root.join("tests/interop/build_fastdds_peer.sh"))
        .output()
        .map_err(|e| format!("cannot run the Fast DDS peer build script: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "the Fast DDS peer did not build ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    Ok(root.join("target/fastdds-peer/fastdds_peer"))
}

/// A running peer whose stdout lines are collected as they arrive.
struct Peer {
    child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Peer {
    fn start(bin: &PathBuf, domain: u16, duration_s: u32) -> Peer {
        let mut child = Command::new(bin)
            .args([domain.to_string(), duration_s.to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start the Fast DDS peer");
        let stdout = child.stdout.take().expect("peer stdout");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let sink = lines.clone();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                sink.lock().unwrap().push(line);
            }
        });
        Peer {
            child,
            lines,
            reader: Some(reader),
        }
    }

    /// The first collected JSON line whose `event` is `event`.
    fn event(&self, event: &str) -> Option<serde_json::Value> {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .find(|v| v["event"] == event)
    }

    fn output(&self) -> Vec<String> {
        self.lines.lock().unwrap().clone()
    }

    /// SIGTERM, then the exit status and every line.
    fn stop(mut self) -> (std::process::ExitStatus, Vec<String>) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let status = self.child.wait().expect("peer exit");
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        let lines = self.output();
        (status, lines)
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// `std_srvs/srv/Trigger` request (an empty ROS struct gets this placeholder member).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct TriggerRequest {
    structure_needs_at_least_one_member: u8,
}
impl ros2_client::Message for TriggerRequest {}

/// `std_srvs/srv/Trigger` response.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct TriggerResponse {
    success: bool,
    message: String,
}
impl ros2_client::Message for TriggerResponse {}

/// A second participant for what the crate does not offer yet: service calls and `/tf_static`.
struct TestNode {
    node: Node,
    _spinner: tokio::task::JoinHandle<()>,
}

impl TestNode {
    fn new(domain: u16) -> TestNode {
        let dp = DomainParticipantBuilder::new(domain)
            .with_only_networks([std::net::IpAddr::V4(Ipv4Addr::LOCALHOST)])
            .same_host_loopback(true)
            .build()
            .expect("participant");
        let ctx = Context::from_domain_participant(dp).expect("context");
        let mut node = ctx
            .new_node(
                NodeName::new("/", "brule_fastdds_test").unwrap(),
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .expect("node");
        let spinner = node.spinner().expect("spinner");
        let task = tokio::spawn(async move {
            let _ = spinner.spin().await;
        });
        TestNode {
            node,
            _spinner: task,
        }
    }

    /// Calls `/spot/<name>` (std_srvs/Trigger), retrying until `deadline` (a request written
    /// before the server's reader matched is lost, as with any volatile DDS writer).
    async fn trigger(&mut self, name: &str, deadline: Duration) -> TriggerResponse {
        // The rmw default for services: reliable, volatile, keep-last 10.
        let qos = QosProfile::publisher_default()
            .history(ros2_client::qos::History::KeepLast { depth: 10 });
        let started = Instant::now();
        loop {
            // A fresh client on every try: if the peer never matched this client's reply
            // reader (its discovery of our new endpoints lost), retrying on the same one
            // would wait for that forever.
            let client = self
                .node
                .create_client::<TriggerRequest, TriggerResponse>(
                    ServiceMapping::Enhanced,
                    &Name::new(NS, name).unwrap(),
                    &ServiceTypeName::new("std_srvs", "Trigger"),
                    qos.clone(),
                    qos.clone(),
                )
                .expect("service client");
            let left = deadline.saturating_sub(started.elapsed());
            let _ = tokio::time::timeout(left, client.wait_for_service(&self.node)).await;
            for _ in 0..2 {
                let call = client.async_call_service(TriggerRequest {
                    structure_needs_at_least_one_member: 0,
                });
                match tokio::time::timeout(Duration::from_secs(2), call).await {
                    Ok(Ok(r)) => return r,
                    Ok(Err(e)) => {
                        eprintln!("{NS}/{name}: call failed: {e:?}, retrying");
                        tokio::time::sleep(Duration::from_millis(200)).await;
                    }
                    Err(_) => eprintln!("{NS}/{name}: no reply within 2 s, retrying"),
                }
                assert!(
                    started.elapsed() < deadline,
                    "no reply from {NS}/{name} within {deadline:?}"
                );
            }
        }
    }
}

/// The Spot driver's topics in the robot config: odometry `spot/odom -> spot/body`, the
/// `frontleft` camera, cmd_vel in the namespace.
fn spot_config(domain: u16) -> RosConfig {
    RosConfig {
        domain_id: Some(domain),
        odom_topic: format!("{NS}/odometry"),
        cmd_vel_topic: format!("{NS}/cmd_vel"),
        odom_frame: "spot/odom".into(),
        base_frame: "spot/body".into(),
        cameras: vec![RosCameraTopics {
            image_topic: format!("{NS}/camera/frontleft/image"),
            camera_info_topic: format!("{NS}/camera/frontleft/camera_info"),
        }],
        ..RosConfig::default()
    }
}

/// Logs (RustDDS's too) on stderr when `RUST_LOG` asks for them; silent otherwise.
fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("off"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// Roll of an optical frame about its own z axis relative to an upright camera looking the
/// same way (image x horizontal, pointing right), degrees in (-180, 180]; `q` is body <- camera.
fn optical_roll_deg(q: &brule::msgs::geometry_msgs::Quaternion) -> f64 {
    let r =
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z))
            .to_rotation_matrix();
    let m = r.matrix();
    let x_opt = m.column(0).into_owned();
    let f = m.column(2).into_owned();
    let up = nalgebra::Vector3::z();
    let right_upright = f.cross(&up).normalize();
    right_upright
        .cross(&x_opt)
        .dot(&f)
        .atan2(right_upright.dot(&x_opt))
        .to_degrees()
}

#[test]
fn fastdds_spot_driver_and_our_node_understand_each_other() {
    let test = "fastdds_spot_driver_and_our_node_understand_each_other";
    init_logging();
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let bin = match fastdds_peer() {
        Ok(p) => p,
        Err(why) => {
            brule::ros::peers::skip_test(test, &why);
            return;
        }
    };
    let domain = 216u16;
    let peer = Peer::start(&bin, domain, 60);
    let rt = runtime();
    let started = Instant::now();
    let (odom_ms, frame_ms) = rt.block_on(async {
        let clock: Arc<dyn Clock> = Arc::new(WallClock);
        let mut robot = connect(&spot_config(domain), clock.clone()).expect("robot node");
        let mut extra = TestNode::new(domain);
        let tf_topic = extra
            .node
            .create_topic(
                &Name::new("/", "tf_static").unwrap(),
                MessageTypeName::new("tf2_msgs", "TFMessage"),
                &brule::ros::outputs::latched_qos(),
            )
            .expect("tf_static topic");
        let tf_sub = extra
            .node
            .create_subscription::<TfMessage>(&tf_topic, Some(brule::ros::outputs::latched_qos()))
            .expect("tf_static subscription");

        let odometry = &mut robot.odometry;
        let camera = robot.cameras.first_mut().expect("camera");
        let odom_check = async {
            let mut first_ms = None;
            for _ in 0..3 {
                let r = odometry
                    .next_reading()
                    .await
                    .expect("odometry")
                    .expect("a reading in spot/odom -> spot/body");
                first_ms.get_or_insert(started.elapsed().as_millis());
                // Standing still (no command yet): the pose covariance diagonal as sent.
                let c = r.covariance_body;
                assert!(r.sample.odom_from_robot.translation.vector.norm() < 1e-12);
                assert!((c[(0, 0)] - 1e-4).abs() < 1e-15, "{c}");
                assert!((c[(1, 1)] - 4e-4).abs() < 1e-15, "{c}");
                assert!((c[(2, 2)] - 9e-4).abs() < 1e-15, "{c}");
                let age = clock.now().nanos - r.sample.stamp.nanos;
                assert!(age.abs() < 2_000_000_000, "stamp {age} ns away from now");
            }
            first_ms
        };
        let camera_check = async {
            let frame = loop {
                if let Some(f) = camera.next_frame().await.expect("camera") {
                    break f;
                }
            };
            assert_eq!((frame.width(), frame.height()), (640, 480));
            // bgr8 with B = u % 256, G = v % 256, R = 200, reduced to mono8.
            for (u, v) in [(0u32, 0u32), (639, 479), (100, 50), (300, 400)] {
                let want = brule::ros::image::luma(200, (v % 256) as u8, (u % 256) as u8);
                assert_eq!(frame.pixel(u, v), Some(want), "pixel ({u}, {v})");
            }
            let info = camera.camera_info().expect("camera info");
            assert_eq!(info.distortion_model, "plumb_bob");
            assert_eq!(info.d, vec![0.0; 5]);
            assert_eq!(
                (info.k[0], info.k[2], info.k[4], info.k[5]),
                (330.0, 320.0, 330.0, 240.0)
            );
            assert_eq!(info.header.frame_id, "spot/frontleft_fisheye");
            started.elapsed().as_millis()
        };
        let tf_check = async {
            let stream = tf_sub.async_stream();
            futures::pin_mut!(stream);
            let (tf, _) = stream
                .next()
                .await
                .expect("tf_static stream")
                .expect("tf_static message");
            let want = [
                ("frontleft", 78.0),
                ("frontright", 102.0),
                ("left", 0.0),
                ("right", 180.0),
                ("back", 0.0),
            ];
            assert_eq!(tf.transforms.len(), want.len(), "{tf:?}");
            for (cam, roll) in want {
                let t = tf
                    .transforms
                    .iter()
                    .find(|t| t.child_frame_id == format!("spot/{cam}_fisheye"))
                    .unwrap_or_else(|| panic!("no transform to spot/{cam}_fisheye in {tf:?}"));
                assert_eq!(t.header.frame_id, "spot/body");
                let got = optical_roll_deg(&t.transform.rotation);
                let err = (got - roll + 540.0).rem_euclid(360.0) - 180.0;
                assert!(err.abs() < 0.01, "{cam}: roll {got:.3} deg, want {roll}");
            }
        };
        let received = tokio::time::timeout(Duration::from_secs(30), async {
            tokio::join!(odom_check, camera_check, tf_check)
        })
        .await;
        let Ok((odom_ms, frame_ms, ())) = received else {
            panic!(
                "no odometry, image or tf_static from the Fast DDS peer within 30 s; peer: {:?}",
                peer.output()
            );
        };

        // cmd_vel before claim/power_on/stand is ignored ...
        let twist = |now: brule::types::Stamp| VelocityCommand {
            stamp: now,
            expires_at: now.plus_secs(1.0),
            linear_mps: 0.2,
            angular_radps: 0.1,
        };
        let t0 = Instant::now();
        while peer.event("cmd_vel_ignored").is_none() {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "the peer never saw our cmd_vel: {:?}",
                peer.output()
            );
            robot
                .commands
                .send_velocity(&twist(clock.now()))
                .expect("send");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        assert!(peer.event("first_cmd_vel_obeyed").is_none());
        // ... the robot refuses to power on before it is claimed ...
        let refused = extra.trigger("power_on", Duration::from_secs(15)).await;
        assert!(!refused.success, "power_on before claim: {refused:?}");
        // ... the services answer, in order ...
        for name in ["claim", "power_on", "stand"] {
            let r = extra.trigger(name, Duration::from_secs(15)).await;
            assert!(r.success, "{name}: {r:?}");
            assert!(!r.message.is_empty(), "{name}: {r:?}");
        }
        // ... and then the robot drives.
        let drive_start = Instant::now();
        let mut moved = None;
        while drive_start.elapsed() < Duration::from_secs(10) {
            robot
                .commands
                .send_velocity(&twist(clock.now()))
                .expect("send");
            if let Ok(Ok(Some(r))) =
                tokio::time::timeout(Duration::from_millis(100), robot.odometry.next_reading())
                    .await
            {
                let p = r.sample.odom_from_robot;
                if p.translation.vector.x > 0.1 {
                    moved = Some((p, r.twist));
                    break;
                }
            }
        }
        let (p, tw) = moved.unwrap_or_else(|| {
            panic!(
                "the robot did not move 0.1 m within 10 s; peer: {:?}",
                peer.output()
            )
        });
        assert!(heading(&p) > 0.0, "turning left: {p:?}");
        let tw = tw.expect("twist");
        assert!(
            (tw.linear_mps - 0.2).abs() < 1e-12 || tw.linear_mps == 0.0,
            "{tw:?}"
        );
        for name in ["sit", "release"] {
            assert!(extra.trigger(name, Duration::from_secs(15)).await.success);
        }
        (odom_ms, frame_ms)
    });
    drop(rt);
    let (status, lines) = peer.stop();
    assert!(
        status.success(),
        "Fast DDS peer failed ({status}); output: {lines:?}"
    );
    let events: Vec<serde_json::Value> = lines
        .iter()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let find = |e: &str| {
        events
            .iter()
            .find(|v| v["event"] == e)
            .unwrap_or_else(|| panic!("no {e} event in {lines:?}"))
    };
    let obeyed: Vec<f64> = find("first_cmd_vel_obeyed")["twist"]
        .as_array()
        .expect("twist array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect();
    assert_eq!(obeyed, [0.2, 0.0, 0.0, 0.0, 0.0, 0.1]);
    let calls: Vec<&str> = events
        .iter()
        .filter(|v| v["event"] == "service_call")
        .map(|v| v["service"].as_str().unwrap())
        .collect();
    assert_eq!(
        calls,
        [
            "/spot/power_on",
            "/spot/claim",
            "/spot/power_on",
            "/spot/stand",
            "/spot/sit",
            "/spot/release"
        ]
    );
    let successes: Vec<bool> = events
        .iter()
        .filter(|v| v["event"] == "service_call")
        .map(|v| v["success"].as_bool().unwrap())
        .collect();
    assert_eq!(successes, [false, true, true, true, true, true]);
    let summary = find("summary");
    assert!(
        summary["cmd_vel_ignored"].as_u64().unwrap() >= 1,
        "{summary}"
    );
    assert!(
        summary["cmd_vel_obeyed"].as_u64().unwrap() >= 1,
        "{summary}"
    );
    assert!(summary["distance_m"].as_f64().unwrap() > 0.1, "{summary}");
    assert_eq!(summary["services_called"]["power_on"], 2, "{summary}");
    assert_eq!(summary["signal"], true);
    eprintln!(
        "Fast DDS (spot_ros2 stand-in) -> brule: first odometry after {} ms, first 921,600-byte \
         bgr8 image after {frame_ms} ms (both started together); summary {summary}",
        odom_ms.unwrap_or_default()
    );
}

/// Time from creating our node to its first odometry from a peer that has been running for
/// `warm_up` (a robot whose driver is up before `brule run`). Returns (when our node was
/// created, seconds after `peer_started`; seconds to the first odometry).
fn time_to_first_odometry(
    config: &RosConfig,
    peer_started: Instant,
    warm_up: Duration,
) -> (f64, Option<f64>) {
    std::thread::sleep(warm_up);
    let rt = runtime();
    rt.block_on(async {
        let started = Instant::now();
        let offset = started.duration_since(peer_started).as_secs_f64();
        let mut robot = connect(config, Arc::new(WallClock)).expect("robot node");
        let first = tokio::time::timeout(Duration::from_secs(15), async {
            loop {
                if let Ok(Some(_)) = robot.odometry.next_reading().await {
                    break started.elapsed().as_secs_f64();
                }
            }
        })
        .await
        .ok();
        (offset, first)
    })
}

/// Whether `lo` has the MULTICAST flag here (for the printed line only: the goal holds either way).
fn lo_multicast() -> bool {
    brule::ros::discovery::multicast_interfaces(&[Ipv4Addr::LOCALHOST])
        .iter()
        .any(|c| c.multicast)
}

/// Start-up against a running Fast DDS peer: our first odometry within 2 s of creating the node,
/// with or without the MULTICAST flag on `lo` (Fast DDS listens on the well-known unicast
/// discovery ports, where RustDDS announces itself; see `brule::ros::discovery`).
#[test]
fn a_running_fastdds_peer_is_discovered_within_2_s() {
    let test = "a_running_fastdds_peer_is_discovered_within_2_s";
    init_logging();
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let bin = match fastdds_peer() {
        Ok(p) => p,
        Err(why) => {
            brule::ros::peers::skip_test(test, &why);
            return;
        }
    };
    let domain = 217u16;
    let peer_started = Instant::now();
    let peer = Peer::start(&bin, domain, 40);
    let (offset, ours) =
        time_to_first_odometry(&spot_config(domain), peer_started, Duration::from_secs(3));
    let (_, lines) = peer.stop();
    let ours = ours.unwrap_or_else(|| panic!("no odometry within 15 s; peer: {lines:?}"));
    // When the peer matched our odometry reader, on our clock (the peer prints its own time).
    let matched = lines
        .iter()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v["event"] == "first_subscriber_matched" && v["topic"] == "rt/spot/odometry")
        .and_then(|v| v["t_s"].as_f64())
        .map(|t| format!("{:.3}", t - offset))
        .unwrap_or_else(|| "never".into());
    eprintln!(
        "DISCOVERY fastdds multicast_flag={} first_odometry_s={ours:.3} peer_matched_our_reader_s={matched}",
        lo_multicast()
    );
    assert!(
        ours < 2.0,
        "first odometry after {ours:.3} s; peer: {lines:?}"
    );
}

/// A short site for `brule run`: start, two nodes, the goal 2.6 m ahead (the peer's images are
/// blank: the robot drives on its odometry).
const SITE: &str = include_str!("interop/spot-site.yaml");

/// The whole robot stack, `brule run launch-configs/spot-ros2.yaml` unchanged (the Humble
/// build, as on the robot), against the Fast DDS stand-in of the Spot driver: it must read the
/// five cameras' live CameraInfo and their mounts on `/tf_static`, call claim, power_on and
/// stand over Fast DDS's request/reply mapping, walk to the goal on the peer's odometry, and
/// call sit and release at the end. On `lo` with or without the MULTICAST flag (Fast DDS is on
/// the well-known ports).
#[test]
fn brule_run_spot_ros2_reaches_the_goal_over_fast_dds() {
    let test = "brule_run_spot_ros2_reaches_the_goal_over_fast_dds";
    if brule::ros::RosDistroFamily::compiled() != brule::ros::RosDistroFamily::Humble {
        println!("{test}: spot-ros2.yaml says distro: humble; run in the Humble build");
        return;
    }
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let bin = match fastdds_peer() {
        Ok(p) => p,
        Err(why) => {
            brule::ros::peers::skip_test(test, &why);
            return;
        }
    };
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("site.yaml"), SITE).unwrap();
    let domain = 218u16;
    let peer = Peer::start(&bin, domain, 120);
    let config = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("launch-configs/spot-ros2.yaml");
    let mut robot = Command::new(env!("CARGO_BIN_EXE_brule"))
        .args(["run", config.to_str().unwrap(), "--map", "site.yaml"])
        .current_dir(dir.path())
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("RUST_LOG", "info,rustdds=off,ros2_client=warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start brule run");
    let deadline = Instant::now() + Duration::from_secs(120);
    while matches!(robot.try_wait(), Ok(None)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    if matches!(robot.try_wait(), Ok(None)) {
        let _ = robot.kill();
    }
    let out = robot.wait_with_output().expect("brule run output");
    let (_, lines) = peer.stop();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let report = format!("robot:\n{stdout}\n{stderr}\npeer:\n{}", lines.join("\n"));
    assert!(
        out.status.success() && stdout.contains("result: goal reached"),
        "{report}"
    );
    // The mounts came from the Fast DDS peer's /tf_static (its front-left camera is rolled).
    assert!(
        stderr.contains("camera `frontleft` from TF spot/frontleft_fisheye"),
        "{report}"
    );
    let summary: serde_json::Value = lines
        .iter()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v["event"] == "summary")
        .unwrap_or_else(|| panic!("no peer summary\n{report}"));
    for s in ["claim", "power_on", "stand", "sit", "release"] {
        assert_eq!(summary["services_called"][s], 1, "{s}\n{report}");
    }
    assert_eq!(summary["cmd_vel_ignored"], 0, "{report}");
    let driven = summary["distance_m"].as_f64().unwrap_or(0.0);
    assert!((2.0..3.0).contains(&driven), "driven {driven} m\n{report}");
}
