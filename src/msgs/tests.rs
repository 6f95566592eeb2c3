//! Tests of the wire layout (hand-computed CDR bytes), schema assembly and conversions.

use nalgebra::{Matrix2, Matrix3};

use super::brule_msgs::*;
use super::builtin_interfaces::Time;
use super::convert::*;
use super::diagnostic_msgs::*;
use super::geometry_msgs::*;
use super::nav_msgs::*;
use super::sensor_msgs::*;
use super::std_msgs::*;
use super::tf2_msgs::*;
use super::*;
use crate::geometry::pose;
use crate::types::{OdometrySample, RangeBearing, Stamp};

fn round_trip<T: RosMessage + PartialEq + std::fmt::Debug>(msg: &T) {
    let bytes = encode_cdr(msg).expect("encode");
    assert_eq!(bytes.get(..4), Some(&CDR_LE_HEADER[..]));
    let back: T = decode_cdr(&bytes).expect("decode");
    assert_eq!(&back, msg, "{}", T::type_name());
}

#[test]
fn header_bytes_match_hand_computed_cdr() {
    let h = Header {
        stamp: Time { sec: 1, nanosec: 2 },
        frame_id: "ab".into(),
    };
    let bytes = encode_cdr(&h).unwrap();
    let expected: Vec<u8> = vec![
        0, 1, 0, 0, // CDR_LE
        1, 0, 0, 0, // sec
        2, 0, 0, 0, // nanosec
        3, 0, 0, 0, // string length incl. NUL
        b'a', b'b', 0,
    ];
    assert_eq!(bytes, expected);
}

#[test]
fn pose_stamped_aligns_doubles_to_eight_bytes_of_the_body() {
    // Body: sec(4) nanosec(4) len(4) "ab\0"(3) -> offset 15, pad 1 -> doubles start at 16.
    let msg = PoseStamped {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "ab".into(),
        },
        pose: Pose {
            position: Point {
                x: 1.5,
                y: 0.0,
                z: 0.0,
            },
            orientation: Quaternion::default(),
        },
    };
    let bytes = encode_cdr(&msg).unwrap();
    assert_eq!(bytes.len(), 4 + 16 + 7 * 8);
    assert_eq!(bytes[4 + 15], 0, "padding byte");
    assert_eq!(&bytes[20..28], &1.5f64.to_le_bytes());
    assert_eq!(
        &bytes[bytes.len() - 8..],
        &1.0f64.to_le_bytes(),
        "w = 1 last"
    );
}

#[test]
fn fixed_arrays_have_no_length_prefix_and_sequences_do() {
    let pwc = PoseWithCovariance::default();
    assert_eq!(encode_cdr(&pwc).unwrap().len(), 4 + 7 * 8 + 36 * 8);
    let path = Path::default();
    // header: time 8, len 4, "\0" 1 -> 13, pad to 16, then u32 count 0.
    assert_eq!(encode_cdr(&path).unwrap().len(), 4 + 16 + 4);
}

#[test]
fn image_bytes_serialize_like_a_uint8_sequence() {
    #[derive(serde::Serialize)]
    struct Plain {
        header: Header,
        height: u32,
        width: u32,
        encoding: String,
        is_bigendian: u8,
        step: u32,
        data: Vec<u8>,
    }
    let img = Image {
        header: Header::new(Stamp { nanos: 5 }, "cam0_optical"),
        height: 2,
        width: 3,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: 3,
        data: vec![1, 2, 3, 4, 5, 250],
    };
    let plain = Plain {
        header: img.header.clone(),
        height: 2,
        width: 3,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: 3,
        data: img.data.clone(),
    };
    let a = encode_cdr(&img).unwrap();
    let b = cdr_encoding::to_vec::<Plain, byteorder::LittleEndian>(&plain).unwrap();
    assert_eq!(&a[4..], &b[..]);
    round_trip(&img);
}

#[test]
fn every_type_round_trips() {
    let header = Header::new(Stamp::from_secs_f64(12.25), "map");
    let mut cov = [0.0; 36];
    for (i, c) in cov.iter_mut().enumerate() {
        *c = i as f64 * 0.5;
    }
    let pose = Pose {
        position: Point {
            x: 1.0,
            y: -2.0,
            z: 0.5,
        },
        orientation: quaternion_from_yaw(0.7),
    };
    round_trip(&Time {
        sec: -3,
        nanosec: 7,
    });
    round_trip(&StringMsg {
        data: "{\"a\": 1}".into(),
    });
    round_trip(&PoseWithCovarianceStamped {
        header: header.clone(),
        pose: PoseWithCovariance {
            pose,
            covariance: cov,
        },
    });
    round_trip(&TwistStamped {
        header: header.clone(),
        twist: Twist {
            linear: Vector3 {
                x: 0.3,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3 {
                x: 0.0,
                y: 0.0,
                z: -0.2,
            },
        },
    });
    round_trip(&Odometry {
        header: header.clone(),
        child_frame_id: "base_link".into(),
        pose: PoseWithCovariance {
            pose,
            covariance: cov,
        },
        twist: TwistWithCovariance {
            twist: Twist::default(),
            covariance: cov,
        },
    });
    round_trip(&Path {
        header: header.clone(),
        poses: vec![
            PoseStamped {
                header: header.clone(),
                pose,
            };
            3
        ],
    });
    round_trip(&CameraInfo {
        header: header.clone(),
        height: 480,
        width: 640,
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, -0.2, 0.0, 0.0, 0.01],
        k: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            500.0, 0.0, 320.0, 0.0, 0.0, 500.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        binning_x: 1,
        binning_y: 1,
        roi: RegionOfInterest {
            x_offset: 1,
            y_offset: 2,
            height: 3,
            width: 4,
            do_rectify: true,
        },
    });
    round_trip(&TfMessage {
        transforms: vec![TransformStamped {
            header: header.clone(),
            child_frame_id: "odom".into(),
            transform: transform_from_pose2(&pose2_from_pose(&pose).unwrap()),
        }],
    });
    round_trip(&DiagnosticArray {
        header: header.clone(),
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: "camera0".into(),
            message: "late frames".into(),
            hardware_id: "sim".into(),
            values: vec![KeyValue {
                key: "dropped".into(),
                value: "3".into(),
            }],
        }],
    });
    round_trip(&TagDetection {
        header: header.clone(),
        camera_index: 2,
        tag_id: 206,
        range_m: 3.5,
        bearing_rad: -0.4,
        covariance: [0.01, 0.0, 0.0, 0.0004],
        masked: true,
    });
    round_trip(&ExecutorState {
        header: header.clone(),
        state: "driving".into(),
        target_index: 3,
        plan_node_count: 8,
        distance_to_target_m: 1.25,
        heading_error_rad: 0.05,
        detail: String::new(),
    });
    round_trip(&WatchdogEvent {
        header: header.clone(),
        source: "odometry".into(),
        kind: "stale".into(),
        age_s: 0.6,
        detail: "zero command".into(),
    });
    round_trip(&PlanInfo {
        header: header.clone(),
        planner: "brule".into(),
        node_ids: vec![16, 0, 1, 6],
        waypoints: vec![Point::default(); 4],
        expected_uncertainty: 0.25,
    });
    round_trip(&LandmarkArray {
        header,
        tag_ids: vec![206, 209],
        x_m: vec![1.0, 2.0],
        y_m: vec![3.0, 4.0],
        covariance: vec![0.1, 0.0, 0.1, 0.2, 0.0, 0.2],
    });
}

#[test]
fn decode_rejects_short_foreign_and_truncated_payloads() {
    assert!(matches!(
        decode_cdr::<Header>(&[0, 1]),
        Err(MsgError::TooShort { len: 2, .. })
    ));
    assert!(matches!(
        decode_cdr::<Header>(&[0, 7, 0, 0, 1, 0, 0, 0]),
        Err(MsgError::Encapsulation { .. })
    ));
    let full = encode_cdr(&Header::new(Stamp { nanos: 9 }, "odom")).unwrap();
    for cut in 4..full.len() {
        assert!(
            decode_cdr::<Header>(&full[..cut]).is_err(),
            "cut at {cut} decoded"
        );
    }
}

#[test]
fn big_endian_payloads_decode() {
    let body =
        cdr_encoding::to_vec::<Time, byteorder::BigEndian>(&Time { sec: 5, nanosec: 6 }).unwrap();
    let mut payload = CDR_BE_HEADER.to_vec();
    payload.extend(body);
    assert_eq!(
        decode_cdr::<Time>(&payload).unwrap(),
        Time { sec: 5, nanosec: 6 }
    );
}

#[test]
fn pose_stamped_schema_has_each_dependency_once() {
    let expected = "std_msgs/Header header\nPose pose\n\
================================================================================\n\
MSG: std_msgs/Header\n\
builtin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\n\
int32 sec\nuint32 nanosec\n\
================================================================================\n\
MSG: geometry_msgs/Pose\n\
Point position\nQuaternion orientation\n\
================================================================================\n\
MSG: geometry_msgs/Point\n\
float64 x\nfloat64 y\nfloat64 z\n\
================================================================================\n\
MSG: geometry_msgs/Quaternion\n\
float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
    assert_eq!(PoseStamped::schema(), expected);
    assert_eq!(PoseStamped::type_name(), "geometry_msgs/msg/PoseStamped");
    assert_eq!(POSE_STAMPED_DEF.package(), "geometry_msgs");
    assert_eq!(POSE_STAMPED_DEF.type_name(), "PoseStamped");
}

/// Every complex field type named in a definition must resolve to a section of its schema
/// (same package when unqualified), or readers cannot decode the message.
#[test]
fn every_field_type_is_defined_in_the_schema() {
    const PRIMITIVES: &[&str] = &[
        "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
        "uint64", "float32", "float64", "string", "wstring",
    ];
    for def in all_definitions() {
        let mut defined: Vec<String> = vec![def.short_name()];
        fn collect(d: &MsgDef, out: &mut Vec<String>) {
            for dep in d.deps {
                out.push(dep.short_name());
                collect(dep, out);
            }
        }
        collect(def, &mut defined);
        let schema = def.full_schema();
        let mut package = def.package().to_string();
        for line in schema.lines() {
            if let Some(name) = line.strip_prefix("MSG: ") {
                package = name.split('/').next().unwrap().to_string();
                continue;
            }
            let line = line.split('#').next().unwrap().trim();
            if line.is_empty() || line.starts_with("====") || line.contains('=') {
                continue;
            }
            let ty = line.split_whitespace().next().unwrap();
            let base = ty.split('[').next().unwrap();
            if PRIMITIVES.contains(&base) {
                continue;
            }
            let qualified = if base.contains('/') {
                base.to_string()
            } else {
                format!("{package}/{base}")
            };
            assert!(
                defined.contains(&qualified),
                "{}: field type {qualified} has no section",
                def.name
            );
            assert!(
                schema.contains(&format!("MSG: {qualified}\n")),
                "{}: missing MSG: {qualified}",
                def.name
            );
        }
    }
}

#[test]
fn stamp_time_round_trip_including_negative() {
    for nanos in [
        0i64,
        1,
        999_999_999,
        1_000_000_000,
        -1,
        -1_500_000_000,
        1_765_000_000_123_456_789,
    ] {
        let t: Time = Stamp { nanos }.into();
        assert!(t.nanosec < 1_000_000_000);
        assert_eq!(Stamp::from(t).nanos, nanos);
    }
    let far: Time = Stamp { nanos: i64::MAX }.into();
    assert_eq!(far.sec, i32::MAX);
}

#[test]
fn planar_pose_round_trips_and_flattens() {
    for yaw in [-3.1, -1.0, 0.0, 0.4, 3.1] {
        let p = pose(1.5, -0.25, yaw);
        let back = pose2_from_pose(&pose_from_pose2(&p)).unwrap();
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-12);
        assert!((back.rotation.angle() - yaw).abs() < 1e-12);
        let back_t = pose2_from_transform(&transform_from_pose2(&p)).unwrap();
        assert!((back_t.rotation.angle() - yaw).abs() < 1e-12);
    }
    // An unnormalised quaternion (scaled by 3) still gives the right yaw.
    let q = quaternion_from_yaw(1.2);
    let scaled = Quaternion {
        x: 3.0 * q.x,
        y: 3.0 * q.y,
        z: 3.0 * q.z,
        w: 3.0 * q.w,
    };
    assert!((yaw_from_quaternion(&scaled).unwrap() - 1.2).abs() < 1e-12);
    let mut bad = pose_from_pose2(&pose(0.0, 0.0, 0.0));
    bad.position.x = f64::NAN;
    assert!(matches!(
        pose2_from_pose(&bad),
        Err(MsgError::NonFinite {
            field: "position.x",
            ..
        })
    ));
    let zero = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 0.0,
    };
    assert!(yaw_from_quaternion(&zero).is_err());
}

#[test]
fn planar_covariance_occupies_x_y_yaw_slots() {
    let cov = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 5.0, 3.0, 5.0, 6.0);
    let c36 = covariance36_from_planar(&cov);
    assert_eq!(c36[0], 1.0);
    assert_eq!(c36[1], 2.0);
    assert_eq!(c36[5], 3.0);
    assert_eq!(c36[6 + 1], 4.0);
    assert_eq!(c36[5 * 6], 3.0);
    assert_eq!(c36[5 * 6 + 5], 6.0);
    assert_eq!(c36.iter().filter(|v| **v != 0.0).count(), 9);
    assert_eq!(planar_from_covariance36(&c36).unwrap(), cov);
}

#[test]
fn tag_detection_round_trip_and_validation() {
    let obs = RangeBearing {
        stamp: Stamp { nanos: 42 },
        camera: 3,
        tag_id: 209,
        range_m: 2.5,
        bearing_rad: 0.3,
        covariance: Matrix2::new(0.01, 0.001, 0.001, 0.0004),
    };
    let msg = tag_detection_from_range_bearing(&obs, true);
    let (back, masked) = range_bearing_from_tag_detection(&msg).unwrap();
    assert_eq!(back, obs);
    assert!(masked);
    let mut bad = msg.clone();
    bad.covariance = [0.01, 0.0, 0.0, -1.0];
    assert!(range_bearing_from_tag_detection(&bad).is_err());
    let mut bad = msg.clone();
    bad.range_m = f64::INFINITY;
    assert!(range_bearing_from_tag_detection(&bad).is_err());
    let mut bad = msg;
    bad.covariance = [0.01, 0.005, 0.0, 0.01];
    assert!(
        range_bearing_from_tag_detection(&bad).is_err(),
        "asymmetric"
    );
}

#[test]
fn odometry_conversion_keeps_frames_pose_and_covariance() {
    let sample = OdometrySample {
        stamp: Stamp {
            nanos: 1_500_000_000,
        },
        odom_from_robot: pose(3.0, 4.0, -0.5),
    };
    let cov = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.1, 0.2, 0.03));
    let msg = odometry_from_sample(&sample, &cov, 0.25, 0.1);
    assert_eq!(msg.header.frame_id, "odom");
    assert_eq!(msg.child_frame_id, "base_link");
    assert_eq!(
        msg.header.stamp,
        Time {
            sec: 1,
            nanosec: 500_000_000
        }
    );
    assert_eq!(msg.pose.covariance[35], 0.03);
    let back = sample_from_odometry(&msg).unwrap();
    assert_eq!(back.stamp, sample.stamp);
    assert!(
        (back.odom_from_robot.translation.vector - sample.odom_from_robot.translation.vector)
            .norm()
            < 1e-12
    );
    assert!((back.odom_from_robot.rotation.angle() + 0.5).abs() < 1e-12);
}

/// The ROS 2 interface package `ros2/brule_msgs` holds exactly the crate's definitions: one
/// `msg/<Type>.msg` per message with the same text as the schema embedded in run logs, each
/// listed in `CMakeLists.txt`'s `rosidl_generate_interfaces`, and the package depends on every
/// package the definitions use.
#[test]
fn the_ros_interface_package_matches_the_crate_definitions() {
    let pkg = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("ros2/brule_msgs");
    let cmake = std::fs::read_to_string(pkg.join("CMakeLists.txt")).unwrap();
    let package_xml = std::fs::read_to_string(pkg.join("package.xml")).unwrap();
    assert!(package_xml.contains("<name>brule_msgs</name>"));
    assert!(package_xml.contains("<member_of_group>rosidl_interface_packages</member_of_group>"));
    let mut names = Vec::new();
    for def in crate::msgs::brule_msgs::ALL {
        let ty = def
            .name
            .strip_prefix("brule_msgs/msg/")
            .unwrap_or_else(|| panic!("{} is not in brule_msgs", def.name));
        let file = pkg.join("msg").join(format!("{ty}.msg"));
        let text =
            std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        assert_eq!(
            text,
            def.text,
            "{} differs from {}",
            file.display(),
            def.name
        );
        assert!(
            cmake.contains(&format!("\"msg/{ty}.msg\"")),
            "CMakeLists.txt does not list msg/{ty}.msg"
        );
        for dep in def.deps {
            let dep_pkg = dep.name.split('/').next().unwrap_or_default();
            assert!(
                package_xml.contains(&format!("<depend>{dep_pkg}</depend>"))
                    && cmake.contains(&format!("find_package({dep_pkg} REQUIRED)")),
                "{} uses {dep_pkg}, which the package does not depend on",
                def.name
            );
        }
        names.push(format!("{ty}.msg"));
    }
    let mut on_disk: Vec<String> = std::fs::read_dir(pkg.join("msg"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    names.sort();
    assert_eq!(on_disk, names, "msg/ has files the crate does not define");
}

/// A body-frame covariance with correlations, rotated into the parent frame by hand: at yaw
/// 30 degrees, R = [[c, -s], [s, c]] with c = sqrt(3)/2, s = 1/2, C_parent = J C J^T.
#[test]
fn body_covariance_is_rotated_into_the_header_frame_of_the_6x6_layout() {
    use crate::msgs::convert::{
        covariance_to_body_frame, covariance_to_parent_frame, pose_with_body_covariance,
    };
    let body = Matrix3::new(0.04, 0.01, 0.002, 0.01, 0.09, -0.003, 0.002, -0.003, 0.01);
    let yaw = std::f64::consts::FRAC_PI_6;
    let (c, s) = (3f64.sqrt() / 2.0, 0.5);
    // Position block R P R^T, entry by entry.
    let xx = c * c * 0.04 - 2.0 * c * s * 0.01 + s * s * 0.09;
    let yy = s * s * 0.04 + 2.0 * c * s * 0.01 + c * c * 0.09;
    let xy = c * s * 0.04 + (c * c - s * s) * 0.01 - c * s * 0.09;
    // Cross terms R [p_xt, p_yt]^T.
    let xt = c * 0.002 - s * (-0.003);
    let yt = s * 0.002 + c * (-0.003);
    let want = Matrix3::new(xx, xy, xt, xy, yy, yt, xt, yt, 0.01);
    let got = covariance_to_parent_frame(yaw, &body);
    assert!((got - want).abs().max() < 1e-15, "{got} vs {want}");
    assert!((covariance_to_body_frame(yaw, &got) - body).abs().max() < 1e-15);
    // In the message: rows/columns x = 0, y = 1, yaw = 5 of the row-major 6x6.
    let m = pose_with_body_covariance(&pose(1.0, 2.0, yaw), &body);
    let at = |r: usize, col: usize| m.covariance[r * 6 + col];
    assert!((at(0, 0) - xx).abs() < 1e-15 && (at(1, 1) - yy).abs() < 1e-15);
    assert!((at(0, 1) - xy).abs() < 1e-15 && (at(1, 0) - xy).abs() < 1e-15);
    assert!((at(0, 5) - xt).abs() < 1e-15 && (at(5, 1) - yt).abs() < 1e-15);
    assert_eq!(at(5, 5), 0.01);
    for (r, col) in [(2, 2), (3, 3), (4, 4), (0, 2), (2, 5)] {
        assert_eq!(
            at(r, col),
            0.0,
            "({r}, {col}) is not part of the planar block"
        );
    }
}
