//! Tests of the calibration and rig readers.

use std::path::PathBuf;

use super::*;

const ROS: &str = "image_width: 640
image_height: 480
camera_name: test
camera_matrix:
  rows: 3
  cols: 3
  data: [500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.1, 0.01, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [500.0, 0.0, 319.5, 0.0, 0.0, 500.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
";

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn err_of(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "cam.yaml", text);
    load_calibration(&p).unwrap_err().to_string()
}

#[test]
fn ros_calibration_loads() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "cam.yaml", ROS);
    let m = load_calibration(&p).unwrap();
    assert_eq!(
        (m.width, m.height, m.fx, m.cx, m.name.as_str()),
        (640, 480, 500.0, 319.5, "test")
    );
    assert_eq!(
        m.distortion,
        Distortion::PlumbBob([-0.1, 0.01, 0.0, 0.0, 0.0])
    );
}

#[test]
fn wrong_matrix_size_names_file_and_key() {
    let e = err_of(&ROS.replace(
        "  rows: 3\n  cols: 3\n  data: [500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0]",
        "  rows: 2\n  cols: 3\n  data: [500.0, 0.0, 319.5, 0.0, 500.0, 239.5]",
    ));
    assert!(
        e.contains("cam.yaml") && e.contains("`camera_matrix`") && e.contains("3x3"),
        "{e}"
    );
    let e = err_of(&ROS.replace("  cols: 4\n", "  cols: 3\n"));
    assert!(
        e.contains("cam.yaml") && e.contains("`projection_matrix`"),
        "{e}"
    );
}

#[test]
fn unknown_distortion_model_names_file_and_key() {
    let e = err_of(&ROS.replace("distortion_model: plumb_bob", "distortion_model: fov"));
    assert!(
        e.contains("cam.yaml") && e.contains("`distortion_model`") && e.contains("fov"),
        "{e}"
    );
    let e = err_of(&ROS.replace(
        "distortion_model: plumb_bob",
        "distortion_model: equidistant",
    ));
    assert!(
        e.contains("`distortion_coefficients.data`") && e.contains("needs 4"),
        "{e}"
    );
}

#[test]
fn uncalibrated_k0_zero_names_file_and_key() {
    let e = err_of(&ROS.replace(
        "data: [500.0, 0.0, 319.5, 0.0, 500.0",
        "data: [0.0, 0.0, 319.5, 0.0, 500.0",
    ));
    assert!(
        e.contains("cam.yaml")
            && e.contains("`camera_matrix.data[0]`")
            && e.contains("uncalibrated"),
        "{e}"
    );
}

#[test]
fn unknown_key_and_nan_are_named() {
    let e = err_of(&format!("{ROS}lens: wide\n"));
    assert!(e.contains("cam.yaml") && e.contains("lens"), "{e}");
    let e = err_of(&ROS.replace("[-0.1, 0.01", "[.nan, 0.01"));
    assert!(e.contains("distortion_coefficients.data[0]"), "{e}");
}

const OPENCV: &str = "%YAML:1.0
---
image_width: 1280
image_height: 720
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 900., 0., 640., 0., 905., 360., 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.2, 0.05, 0.001, 0.0, 0.0 ]
";

#[test]
fn opencv_filestorage_calibration_loads_and_names_keys() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "cv.yaml", OPENCV);
    let m = load_calibration(&p).unwrap();
    assert_eq!(
        (m.width, m.height, m.fx, m.fy, m.cy),
        (1280, 720, 900.0, 905.0, 360.0)
    );
    assert_eq!(
        m.distortion,
        Distortion::PlumbBob([-0.2, 0.05, 0.001, 0.0, 0.0])
    );

    let bad = OPENCV.replace(
        "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 900., 0., 640., 0., 905., 360., 0., 0., 1. ]",
        "   rows: 2\n   cols: 3\n   dt: d\n   data: [ 900., 0., 640., 0., 905., 360. ]",
    );
    let p = write(dir.path(), "bad.yaml", &bad);
    let e = load_calibration(&p).unwrap_err().to_string();
    assert!(
        e.contains("bad.yaml") && e.contains("`camera_matrix`") && e.contains("2x3"),
        "{e}"
    );

    let fish = format!("{OPENCV}distortion_model: fisheye\n");
    let p = write(dir.path(), "fish.yaml", &fish);
    let e = load_calibration(&p).unwrap_err().to_string();
    assert!(e.contains("fish.yaml") && e.contains("needs 4"), "{e}");

    let k0 = OPENCV.replace("[ 900., 0., 640.", "[ 0., 0., 640.");
    let p = write(dir.path(), "k0.yaml", &k0);
    let e = load_calibration(&p).unwrap_err().to_string();
    assert!(
        e.contains("k0.yaml") && e.contains("camera_matrix.data[0]"),
        "{e}"
    );
}

/// Every value of K, R and P, and the matrix shapes, by the rules of a camera: each bad
/// value refused naming the file and the entry.
#[test]
fn calibration_values_outside_a_cameras_range_name_the_entry() {
    let k = "data: [500.0, 0.0, 319.5, 0.0, 500.0, 239.5, 0.0, 0.0, 1.0]";
    let r = "data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]";
    let p = "data: [500.0, 0.0, 319.5, 0.0, 0.0, 500.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]";
    let cases = [
        (k, k.replace("319.5", "-1"), "`camera_matrix.data[2]`"),
        (k, k.replace("239.5", "-1"), "`camera_matrix.data[5]`"),
        (k, k.replace("319.5", "641"), "`camera_matrix.data[2]`"),
        (
            k,
            k.replacen("500.0", "-500.0", 1),
            "`camera_matrix.data[0]`",
        ),
        (r, r.replace("1.0", "-1.0"), "`rectification_matrix.data`"),
        (r, r.replace("0.0", "-1.0"), "`rectification_matrix.data`"),
        (
            r,
            r.replacen("1.0", "2.0", 1),
            "`rectification_matrix.data`",
        ),
        (p, p.replace("319.5", "-1"), "`projection_matrix.data[2]`"),
        (p, p.replace("239.5", "-1"), "`projection_matrix.data[6]`"),
        (
            p,
            p.replacen("500.0", "-1", 1),
            "`projection_matrix.data[0]`",
        ),
        (
            p,
            p.replace("1.0, 0.0]", "-1, 0.0]"),
            "`projection_matrix.data[10]`",
        ),
        (
            "image_width: 640",
            "image_width: 4294967295".into(),
            "`image_width`",
        ),
        (
            "  rows: 1\n  cols: 5\n  data: [-0.1, 0.01, 0.0, 0.0, 0.0]",
            "  rows: 9223372036854775808\n  cols: 2\n  data: []".into(),
            "`distortion_coefficients`",
        ),
        (
            "  rows: 1\n  cols: 5\n  data: [-0.1, 0.01, 0.0, 0.0, 0.0]",
            "  rows: 2\n  cols: 2\n  data: [-0.1, 0.01, 0.0, 0.0]".into(),
            "`distortion_coefficients`",
        ),
    ];
    for (from, to, key) in cases {
        assert!(ROS.contains(from), "{from}");
        let e = err_of(&ROS.replacen(from, &to, 1));
        assert!(e.contains("cam.yaml") && e.contains(key), "{to}: {e}");
    }
    // The same rule for an OpenCV file's principal point.
    let e = err_of(&OPENCV.replace("640., 0., 905., 360.", "-1., 0., 905., 360."));
    assert!(e.contains("`camera_matrix.data[2]`"), "{e}");
}

/// A word where OpenCV expects an image side is blamed on that key, not on whatever
/// later check the number OpenCV made of it trips.
#[test]
fn an_opencv_image_side_that_is_not_a_number_is_named() {
    for (key, value) in [("image_width", "1280"), ("image_height", "720")] {
        let text = OPENCV.replace(&format!("{key}: {value}"), &format!("{key}: wide"));
        let e = err_of(&text);
        assert!(
            e.contains("cam.yaml") && e.contains(&format!("`{key}`")) && e.contains("wide"),
            "{key}: {e}"
        );
    }
    let e = err_of(&OPENCV.replace("image_width: 1280", "image_width: 1280.5"));
    assert!(e.contains("`image_width`"), "{e}");
}

#[test]
fn deeply_nested_opencv_yaml_is_refused_before_opencv_parses_it() {
    // 100000 nested flow sequences: libopencv's recursive parser overflows its stack
    // (SIGABRT, the whole test binary dies) on this without the check.
    let dir = tempfile::tempdir().unwrap();
    let deep = format!(
        "%YAML:1.0\n---\nimage_width: {}1{}\n",
        "[".repeat(100_000),
        "]".repeat(100_000)
    );
    let p = write(dir.path(), "deep.yaml", &deep);
    let e = load_calibration(&p).unwrap_err().to_string();
    assert!(
        e.contains("deep.yaml") && e.contains("line 3") && e.contains("nested deeper"),
        "{e}"
    );
    // Block nesting by indentation and sequence markers counts too.
    let mut block = String::from("%YAML:1.0\n---\na:\n");
    for i in 1..40 {
        block.push_str(&format!("{}k{i}:\n", " ".repeat(i)));
    }
    block.push_str(&format!(
        "{}- - - - - - - - - - - - - - - - - - 1\n",
        " ".repeat(41)
    ));
    let p = write(dir.path(), "block.yaml", &block);
    let e = load_calibration(&p).unwrap_err().to_string();
    assert!(e.contains("nested deeper"), "{e}");
    let dashes = format!("%YAML:1.0\n---\na: 1\nb:\n{}1\n", "- ".repeat(30));
    let p = write(dir.path(), "dash.yaml", &dashes);
    let e = load_calibration(&p).unwrap_err().to_string();
    assert!(e.contains("nested deeper"), "{e}");
    // Brackets inside quotes or comments do not count; the shipped file passes.
    let quoted = format!(
        "{OPENCV}note: \"{}\" # {}\n",
        "[".repeat(50),
        "{".repeat(50)
    );
    check_opencv_yaml_structure(&quoted, Path::new("q.yaml")).unwrap();
    let shipped = std::fs::read_to_string(calib_dir().join("opencv-640x480.yaml")).unwrap();
    check_opencv_yaml_structure(&shipped, Path::new("s.yaml")).unwrap();
}

/// Fuzzing found (libopencv 4.6): these files make OpenCV's YAML parser loop forever.
#[test]
fn files_that_hang_opencvs_parser_are_refused_before_it() {
    let dir = tempfile::tempdir().unwrap();
    let hang = "%YAML:1.0\n L:1.0\n- ,\n- \n  05,\n";
    let p = write(dir.path(), "hang.yaml", hang);
    let e = load_calibration(&p).unwrap_err().to_string();
    assert!(e.contains("hang.yaml") && e.contains("line 2"), "{e}");
    for bad in [
        "%YAML:1.0\n---\na: 1\n---\nb: 2\n",
        "%YAML:1.0\na:\n  b: 1\n",
        "%YAML:1.0\na: [ [1], 2 ]\n",
        "%YAML:1.0\nm: !!opencv-matrix\n   rows: 100000\n   cols: 100000\n   dt: d\n   data: [ 1 ]\n",
        "%YAML:1.0\na: 1\x0b\n",
        "%YAML:1.0\nm: !!opencv-matrix\n   rows: 1\n   cols: 2\n   dt: d\n   data: [ 1,\n",
    ] {
        let p = write(dir.path(), "bad.yaml", bad);
        let e = load_calibration(&p).unwrap_err().to_string();
        assert!(
            e.contains("bad.yaml") && e.contains("line") || e.contains("not closed"),
            "{bad:?}: {e}"
        );
    }
    // What OpenCV writes passes: a data list wrapped over lines, quoted strings, comments.
    let wrapped = "%YAML:1.0\n---\ncalibration_time: \"Tue 1 Dec\"\nimage_width: 640\nimage_height: 480\nflags: 0\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 5.25e+02, 0., 3.195e+02, 0., 5.25e+02, 2.395e+02, 0., 0.,\n       1. ]\ndistortion_coefficients: !!opencv-matrix # k1 k2 p1 p2 k3\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.12, 0.05, 5.0e-04, -3.0e-04, 0. ]\navg_reprojection_error: 2.1e-01\n";
    let p = write(dir.path(), "wrapped.yaml", wrapped);
    let m = load_calibration(&p).unwrap();
    assert_eq!((m.fx, m.width), (525.0, 640));
}

#[test]
fn oversized_or_device_files_are_refused_without_reading_them_whole() {
    let e = load_calibration(Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/dev/zero") && e.contains("larger than"), "{e}");
    let e = load_rig_or_calibration(Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("larger than"), "{e}");
}

#[test]
fn four_opencv_coefficients_without_a_model_are_ambiguous() {
    let dir = tempfile::tempdir().unwrap();
    let four = OPENCV.replace("cols: 5", "cols: 4").replace(
        "[ -0.2, 0.05, 0.001, 0.0, 0.0 ]",
        "[ -0.02, 0.004, -0.001, 0.0002 ]",
    );
    let p = write(dir.path(), "four.yaml", &four);
    let e = load_calibration(&p).unwrap_err().to_string();
    assert!(
        e.contains("four.yaml") && e.contains("`distortion_model`") && e.contains("ambiguous"),
        "{e}"
    );
    // Naming the model resolves it, either way.
    for (model, fisheye) in [("equidistant", true), ("plumb_bob", false)] {
        let p = write(
            dir.path(),
            "named.yaml",
            &format!("{four}distortion_model: {model}\n"),
        );
        let m = load_calibration(&p).unwrap();
        assert_eq!(m.distortion.is_fisheye(), fisheye, "{model}");
    }
    // A count that matches no model names the key too.
    let three = OPENCV
        .replace("cols: 5", "cols: 3")
        .replace("[ -0.2, 0.05, 0.001, 0.0, 0.0 ]", "[ -0.2, 0.05, 0.001 ]");
    let p = write(dir.path(), "three.yaml", &three);
    let e = load_calibration(&p).unwrap_err().to_string();
    assert!(
        e.contains("`distortion_model`") && e.contains("3 distortion"),
        "{e}"
    );
}

#[test]
fn a_calibration_whose_lens_folds_back_names_the_coefficients() {
    let folded = ROS
        .replace(
            "distortion_model: plumb_bob",
            "distortion_model: equidistant",
        )
        .replace(
            "  cols: 5\n  data: [-0.1, 0.01, 0.0, 0.0, 0.0]",
            "  cols: 4\n  data: [-0.35, 0.05, 0.0, 0.0]",
        )
        .replace(
            "[500.0, 0.0, 319.5, 0.0, 500.0",
            "[400.0, 0.0, 319.5, 0.0, 400.0",
        );
    let e = err_of(&folded);
    assert!(
        e.contains("cam.yaml")
            && e.contains("`distortion_coefficients.data`")
            && e.contains("folds back"),
        "{e}"
    );
}

#[test]
fn ros_yaml_round_trips_through_the_writer() {
    let m = CameraModel::new(
        "fe",
        640,
        480,
        Pinhole {
            fx: 230.0,
            fy: 231.0,
            cx: 320.5,
            cy: 240.5,
        },
        Distortion::Equidistant([-0.02, 0.004, -0.001, 0.0002]),
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("fe.yaml");
    write_ros_calibration(&m, &p).unwrap();
    assert_eq!(load_calibration(&p).unwrap(), m);
}

#[test]
fn rig_file_with_missing_calibration_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "cam.yaml", ROS);
    let rig = "cameras:\n  - name: front\n    calibration: cam.yaml\n    mount: {xyz_m: [0.3, 0.0, 0.5], rpy_rad: [0.0, 0.0, 0.0]}\n  - name: back\n    calibration: nope.yaml\n    mount: {xyz_m: [-0.3, 0.0, 0.5], rpy_rad: [0.0, 0.0, 3.14159]}\n";
    let p = write(dir.path(), "rig.yaml", rig);
    let e = load_rig(&p).unwrap_err().to_string();
    assert!(
        e.contains("rig.yaml") && e.contains("cameras[1].calibration"),
        "{e}"
    );
    let p = write(
        dir.path(),
        "rig2.yaml",
        &rig.replace("nope.yaml", "cam.yaml")
            .replace("name: back", "name: front"),
    );
    let e = load_rig(&p).unwrap_err().to_string();
    assert!(e.contains("cameras[1].name") && e.contains("twice"), "{e}");
    let p = write(
        dir.path(),
        "rig3.yaml",
        &rig.replace("nope.yaml", "cam.yaml"),
    );
    let r = load_rig_or_calibration(&p).unwrap();
    assert_eq!(r.cameras.len(), 2);
    assert_eq!(r.index_of("back"), Some(1));
}

fn calib_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("calib")
}

#[test]
fn every_shipped_calibration_and_rig_loads() {
    let mut n = 0;
    for dir in [calib_dir(), calib_dir().join("spot")] {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().and_then(|e| e.to_str()) != Some("yaml") {
                continue;
            }
            let rig = load_rig_or_calibration(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(!rig.cameras.is_empty());
            n += 1;
        }
    }
    assert!(n >= 11, "{n} files");
    let ros = load_calibration(&calib_dir().join("pinhole-640x480.yaml")).unwrap();
    let cv = load_calibration(&calib_dir().join("opencv-640x480.yaml")).unwrap();
    assert_eq!(
        (ros.fx, ros.cx, &ros.distortion),
        (cv.fx, cv.cx, &cv.distortion)
    );
}

#[test]
fn spot_rig_has_five_cameras_looking_where_spot_looks() {
    let rig = load_rig(&calib_dir().join("spot-rig.yaml")).unwrap();
    let names: Vec<&str> = rig.cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["frontleft", "frontright", "left", "right", "back"]);
    let forward = |i: usize| rig.cameras[i].base_from_optical.rotation * nalgebra::Vector3::z();
    // Front cameras look forward and down (crossed), sides sideways, back backwards.
    assert!(forward(0).x > 0.5 && forward(0).y < 0.0 && forward(0).z < 0.0);
    assert!(forward(1).x > 0.5 && forward(1).y > 0.0);
    assert!(forward(2).y > 0.9 && forward(3).y < -0.9 && forward(4).x < -0.9);
    assert!(rig.cameras.iter().all(|c| c.model.distortion.is_fisheye()));
    assert_eq!(rig.tag_sizes.size_m(206), Some(0.072));
    assert_eq!(rig.cameras[0].frame_id, "frontleft_fisheye");
}
