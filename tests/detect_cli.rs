//! `brule detect` through the built binary: output into a closed pipe (`brule detect ... | head`)
//! ends with success, not a BrokenPipe panic.

use std::path::Path;
use std::process::{Command, Stdio};

use brule::perception::{FamilyKind, FamilyLayout, RenderOptions, WorldTag, load_rig, render};

#[test]
fn a_closed_stdout_exits_zero_without_a_panic() {
    let calib = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/sim-front-rig.yaml");
    let rig = load_rig(&calib).expect("rig");
    let family = FamilyLayout::load(FamilyKind::Tag36h11).expect("family");
    let tag = WorldTag {
        id: 3,
        centre_world_m: nalgebra::Point3::new(2.0, 0.0, 0.45),
        facing_rad: std::f64::consts::PI,
        size_m: 0.16,
    };
    let image = render(
        &rig.cameras[0],
        &brule::geometry::pose(0.0, 0.0, 0.0),
        &family,
        &[tag],
        &RenderOptions::default(),
    )
    .expect("render");
    let dir = tempfile::tempdir().expect("tempdir");
    let png = dir.path().join("tag.png");
    image.write(&png).expect("write png");
    // Many images, so that the report is written after the reader has gone.
    let images: Vec<&Path> = std::iter::repeat_n(png.as_path(), 20).collect();
    let mut child = Command::new(env!("CARGO_BIN_EXE_brule"))
        .arg("detect")
        .args(&images)
        .arg("--calib")
        .arg(&calib)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn brule");
    // Close the read end before the process writes anything.
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "status {:?}: {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
}
