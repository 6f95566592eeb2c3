//! Interoperability with a third-party DDS: Eclipse Cyclone DDS (PyPI `cyclonedds`, the DDS
//! of most ROS 2 installs) runs `tests/interop/cyclone_peer.py`, which publishes Odometry and
//! a fragmented 230 KB Image + CameraInfo with its own IDL definitions and listens for our
//! Twist and Path. Our node (`brule::ros::connect`) must decode what Cyclone sends and Cyclone
//! must decode what we send.
//!
//! Runs only inside a private network namespace (like `tests/ros_loopback.rs`) and when a
//! Python with `cyclonedds` is found: `$BRULE_CYCLONEDDS_PYTHON`, else `target/pyvenv/bin/python`
//! (`.ci/test` makes it), else `target/pyvenv-cyclonedds/bin/python`. Create one (network
//! needed, once) with `python3 -m venv target/pyvenv && target/pyvenv/bin/pip install cyclonedds`.
//! Otherwise the test prints why and returns; under `CI=true` it fails
//! (`brule::ros::peers::skip_test`).

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use brule::geometry::{heading, pose};
use brule::ros::{RosCameraTopics, RosConfig, connect};
use brule::sensors::{
    Camera, Clock, CommandSink, Odometry, PlanReport, Telemetry, VelocityCommand, WallClock,
};

/// Cyclone restricted to the loopback interface (in a private namespace there is nothing else;
/// this keeps it so if the test is ever run elsewhere).
const CYCLONE_LOOPBACK_ONLY: &str = r#"<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo" multicast="true"/></Interfaces></General></Domain></CycloneDDS>"#;

/// A Python with `cyclonedds`: `$BRULE_CYCLONEDDS_PYTHON`, else `target/pyvenv/bin/python`
/// (what `.ci/test` makes), else `target/pyvenv-cyclonedds/bin/python`.
fn python_with_cyclonedds() -> Result<PathBuf, brule::ros::peers::NoPython> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    brule::ros::peers::python_with(
        "cyclonedds.domain",
        "BRULE_CYCLONEDDS_PYTHON",
        &[
            root.join("target/pyvenv/bin/python"),
            root.join("target/pyvenv-cyclonedds/bin/python"),
        ],
    )
}

#[test]
fn cyclone_dds_peer_and_our_node_understand_each_other() {
    let test = "cyclone_dds_peer_and_our_node_understand_each_other";
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let py = match python_with_cyclonedds() {
        Ok(p) => p,
        Err(why) => {
            brule::ros::peers::skip_test(test, &why.to_string());
            return;
        }
    };
    let domain = 213u16;
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/interop/cyclone_peer.py");
    let mut child = Command::new(&py)
        .arg(&script)
        .args([domain.to_string(), "25".to_string()])
        .env("CYCLONEDDS_URI", CYCLONE_LOOPBACK_ONLY)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the Cyclone peer");
    let stdout = child.stdout.take().expect("peer stdout");
    let lines = std::thread::spawn(move || {
        BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
            .collect::<Vec<String>>()
    });

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let started = Instant::now();
    let outcome = rt.block_on(async {
        let config = RosConfig {
            domain_id: Some(domain),
            cameras: vec![RosCameraTopics {
                image_topic: "/cam0/image_raw".into(),
                camera_info_topic: "/cam0/camera_info".into(),
            }],
            ..RosConfig::default()
        };
        let clock: Arc<dyn Clock> = Arc::new(WallClock);
        let mut robot = connect(&config, clock.clone()).expect("robot node");
        let odometry = &mut robot.odometry;
        let camera = robot.cameras.first_mut().expect("camera");
        let commands = &mut robot.commands;
        let telemetry = &mut robot.telemetry;
        let odom_check = async {
            let mut first_ms = None;
            for _ in 0..3 {
                let r = odometry
                    .next_reading()
                    .await
                    .expect("odometry")
                    .expect("valid reading");
                first_ms.get_or_insert(started.elapsed().as_millis());
                let k = (r.sample.stamp.nanos / 1_000_000_000 - 100) as f64;
                assert_eq!(r.sample.stamp.nanos % 1_000_000_000, 250_000_000);
                let p = r.sample.odom_from_robot;
                assert!((p.translation.vector.x - 0.5 * k).abs() < 1e-12);
                assert!((p.translation.vector.y - (1.0 - 0.25 * k)).abs() < 1e-12);
                assert!((heading(&p) - 0.02 * k).abs() < 1e-9);
                // Odom-frame diag (0.09, 0.04, 0.01) seen from a body rotated by yaw.
                let c = r.covariance_body;
                let (s, co) = (0.02 * k).sin_cos();
                assert!(
                    (c[(0, 0)] - (0.09 * co * co + 0.04 * s * s)).abs() < 1e-12,
                    "{c}"
                );
                assert!((c[(2, 2)] - 0.01).abs() < 1e-12);
                let t = r.twist.expect("twist");
                assert_eq!((t.linear_mps, t.angular_radps), (0.75, -0.5));
            }
            first_ms
        };
        let camera_check = async {
            let frame = loop {
                if let Some(f) = camera.next_frame().await.expect("camera") {
                    break f;
                }
            };
            assert_eq!((frame.width(), frame.height()), (320, 240));
            let k = (frame.stamp().nanos / 1_000_000_000 - 200) % 4;
            for (u, v) in [(0u32, 0u32), (319, 239), (100, 50)] {
                let want = brule::ros::image::luma((u % 256) as u8, (v % 256) as u8, k as u8);
                assert_eq!(frame.pixel(u, v), Some(want), "pixel ({u}, {v})");
            }
            started.elapsed().as_millis()
        };
        let talk = async {
            let plan = PlanReport {
                replan: None,
                stamp: clock.now(),
                node_ids: vec![1, 2],
                map_from_waypoints: vec![pose(1.0, 2.0, 0.0), pose(4.0, 6.0, 0.9)],
            };
            loop {
                let now = clock.now();
                commands
                    .send_velocity(&VelocityCommand {
                        stamp: now,
                        expires_at: now.plus_secs(1.0),
                        linear_mps: 0.2,
                        angular_radps: 0.1,
                    })
                    .expect("send");
                telemetry.publish_plan(&plan).expect("plan");
                if child.try_wait().expect("peer status").is_some() {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        };
        // Receive first, then talk: the peer exits as soon as it has our messages.
        tokio::time::timeout(Duration::from_secs(40), async {
            let (o, c) = tokio::join!(odom_check, camera_check);
            talk.await;
            (o, c, ())
        })
        .await
    });
    let (odom_ms, frame_ms, ()) = match outcome {
        Ok(v) => v,
        Err(_) => {
            let alive = matches!(child.try_wait(), Ok(None));
            let _ = child.kill();
            let status = child.wait();
            let out = lines.join().unwrap_or_default();
            panic!(
                "interop did not finish within 40 s (peer alive: {alive}, exit: {status:?}, output: {out:?})"
            );
        }
    };
    let status = child.wait().expect("peer exit");
    let lines = lines.join().expect("peer output");
    assert!(
        status.success(),
        "Cyclone peer failed ({status}); output: {lines:?}"
    );
    let twist = lines
        .iter()
        .find(|l| l.contains("\"twist\""))
        .expect("peer saw a Twist");
    let v: serde_json::Value = serde_json::from_str(twist).expect("json");
    assert_eq!(
        v["twist"],
        serde_json::json!([0.2, 0.0, 0.0, 0.0, 0.0, 0.1])
    );
    let path = lines
        .iter()
        .find(|l| l.contains("\"path\""))
        .expect("peer saw a Path");
    let v: serde_json::Value = serde_json::from_str(path).expect("json");
    assert_eq!(v["frame_id"], "map");
    let poses = v["path"].as_array().expect("poses");
    assert_eq!(poses.len(), 2);
    let last: Vec<f64> = poses[1]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!((last[0], last[1]), (4.0, 6.0));
    assert!((2.0 * last[2].atan2(last[3]) - 0.9).abs() < 1e-12);
    eprintln!(
        "Cyclone -> brule: first odometry after {odom_ms:?} ms, first 230 KB image after {frame_ms} ms"
    );
}

/// Start-up against a peer that is already running (a robot's drivers, a simulator): the time
/// from creating our node to the first odometry must be within 2 s of what a Cyclone DDS
/// participant needs for the same (measured here, same peer, same namespace). Needs `lo` with
/// the MULTICAST flag (`ip link set lo multicast on`, as `.ci/test` does); see
/// `brule::ros::discovery` for why and for what happens without it.
#[test]
fn a_running_cyclone_peer_is_discovered_as_fast_as_cyclone_discovers_it() {
    let test = "a_running_cyclone_peer_is_discovered_as_fast_as_cyclone_discovers_it";
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let checks = brule::ros::discovery::multicast_interfaces(&[std::net::Ipv4Addr::LOCALHOST]);
    if let Some(why) = brule::ros::discovery::multicast_warning(&checks) {
        brule::ros::peers::skip_test(test, &why);
        return;
    }
    let py = match python_with_cyclonedds() {
        Ok(p) => p,
        Err(why) => {
            brule::ros::peers::skip_test(test, &why.to_string());
            return;
        }
    };
    let domain = 214u16;
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/interop");
    let mut peer = Command::new(&py)
        .arg(dir.join("cyclone_peer.py"))
        .args([domain.to_string(), "40".to_string()])
        .env("CYCLONEDDS_URI", CYCLONE_LOOPBACK_ONLY)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the Cyclone peer");
    // Let the peer finish its own start-up announcements: we join a running system.
    std::thread::sleep(Duration::from_secs(3));
    let baseline = Command::new(&py)
        .arg(dir.join("cyclone_first_odom.py"))
        .args([domain.to_string(), "15".to_string()])
        .env("CYCLONEDDS_URI", CYCLONE_LOOPBACK_ONLY)
        .output()
        .expect("run the Cyclone listener");
    let line = String::from_utf8_lossy(&baseline.stdout).to_string();
    let v: serde_json::Value = serde_json::from_str(line.trim()).unwrap_or_default();
    let Some(cyclone_s) = v["first_odom_s"].as_f64() else {
        let _ = peer.kill();
        panic!("the Cyclone listener got no odometry: {line:?}");
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let ours = rt.block_on(async {
        let config = RosConfig {
            domain_id: Some(domain),
            ..RosConfig::default()
        };
        let started = Instant::now();
        let mut robot = connect(&config, Arc::new(WallClock)).expect("robot node");
        tokio::time::timeout(Duration::from_secs(15), async {
            loop {
                if let Ok(Some(_)) = robot.odometry.next_reading().await {
                    break started.elapsed().as_secs_f64();
                }
            }
        })
        .await
    });
    let _ = peer.kill();
    let _ = peer.wait();
    let ours = ours.expect("no odometry from the running Cyclone peer within 15 s");
    eprintln!(
        "first odometry from a running Cyclone peer: brule {ours:.3} s, Cyclone {cyclone_s:.3} s"
    );
    assert!(
        ours <= cyclone_s + 2.0,
        "brule needed {ours:.3} s, Cyclone {cyclone_s:.3} s"
    );
}

/// Start-up against a running Cyclone DDS peer on a `lo` with or without the MULTICAST flag:
/// prints the time from creating our node to its first odometry (`DISCOVERY cyclone ...`, the
/// line the discovery measurements in `brule::ros::discovery` were taken from) and, with the
/// flag, asserts the 2-second start-up goal.
#[test]
fn a_running_cyclone_peer_start_up_time_is_measured() {
    let test = "a_running_cyclone_peer_start_up_time_is_measured";
    if !brule::ros::peers::in_private_netns(test) {
        return;
    }
    let py = match python_with_cyclonedds() {
        Ok(p) => p,
        Err(why) => {
            brule::ros::peers::skip_test(test, &why.to_string());
            return;
        }
    };
    let multicast = brule::ros::discovery::multicast_interfaces(&[std::net::Ipv4Addr::LOCALHOST])
        .iter()
        .any(|c| c.multicast);
    let domain = 218u16;
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/interop");
    // `BRULE_CYCLONEDDS_URI` overrides the peer's config (to measure other Cyclone set-ups).
    let uri =
        std::env::var("BRULE_CYCLONEDDS_URI").unwrap_or_else(|_| CYCLONE_LOOPBACK_ONLY.into());
    let mut peer = Command::new(&py)
        .arg(dir.join("cyclone_peer.py"))
        .args([domain.to_string(), "40".to_string()])
        .env("CYCLONEDDS_URI", &uri)
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the Cyclone peer");
    // Let the peer finish its own start-up announcements: we join a running system.
    std::thread::sleep(Duration::from_secs(3));
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let ours = rt.block_on(async {
        let config = RosConfig {
            domain_id: Some(domain),
            ..RosConfig::default()
        };
        let started = Instant::now();
        let mut robot = connect(&config, Arc::new(WallClock)).expect("robot node");
        tokio::time::timeout(Duration::from_secs(20), async {
            loop {
                if let Ok(Some(_)) = robot.odometry.next_reading().await {
                    break started.elapsed().as_secs_f64();
                }
            }
        })
        .await
    });
    let _ = peer.kill();
    let _ = peer.wait();
    let ours = ours.expect("no odometry from the running Cyclone peer within 20 s");
    eprintln!("DISCOVERY cyclone multicast_flag={multicast} first_odometry_s={ours:.3}");
    // The 2-second goal holds only with the flag: without it RustDDS 0.15 cannot announce
    // itself to a Cyclone peer on an ephemeral port, and waits for the peer's periodic SPDP
    // (measured 5.7 s; see `brule::ros::discovery`).
    if multicast {
        assert!(
            ours < 2.0,
            "first odometry after {ours:.3} s with lo multicast on"
        );
    }
}
