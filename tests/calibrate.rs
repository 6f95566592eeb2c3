//! `brule calibrate` against the simulator it must recover: a seeded 6-run trial on a world
//! whose noise differs from every default, then the fit from its logs.

// Test harness: a failed unwrap/expect here is a failed test, not a panic on input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Command;

fn brule() -> Command {
    Command::new(env!("CARGO_BIN_EXE_brule"))
}

/// The world's noise, deliberately unlike the defaults (and unlike the model the robot runs
/// with, which stays the launch's).
const WORLD: [(&str, f64); 6] = [
    ("odometry.along_track_noise_m_per_sqrt_m", 0.03),
    ("odometry.cross_track_noise_m_per_sqrt_m", 0.015),
    ("odometry.heading_noise_rad_per_sqrt_m", 0.002),
    ("odometry.heading_noise_rad_per_sqrt_s", 0.0005),
    ("range_bearing.range_noise_std_m", 0.08),
    ("range_bearing.bearing_noise_std_rad", 0.015),
];

#[test]
fn calibrate_recovers_the_simulators_noise_from_a_six_run_trial_within_15_percent() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root.join("launch-configs/sim-killian.yaml")).unwrap();
    let world = "    odometry: {along_track_noise_m_per_sqrt_m: 0.03, cross_track_noise_m_per_sqrt_m: 0.015, \
                 heading_noise_rad_per_sqrt_m: 0.002, heading_noise_rad_per_sqrt_s: 0.0005}\n    \
                 oracle: {range_noise_std_m: 0.08, bearing_noise_std_rad: 0.015}\n";
    let marker = "    # mismatch, which the run summary names.\n";
    assert!(
        text.contains(marker),
        "sim-killian.yaml changed: update this test"
    );
    let text = text.replace(marker, &format!("{marker}{world}")).replace(
        "map: ../maps/killian.yaml",
        &format!("map: {}", root.join("maps/killian.yaml").display()),
    );
    let launch = dir.path().join("world.yaml");
    std::fs::write(&launch, text).unwrap();
    let out = dir.path().join("trial");
    let status = brule()
        .args([
            "trial",
            launch.to_str().unwrap(),
            "--planners",
            "brule",
            "--runs",
            "6",
        ])
        .args(["--out", out.to_str().unwrap(), "--quiet"])
        .status()
        .unwrap();
    assert!(status.success());
    let logs: Vec<_> = std::fs::read_dir(out.join("logs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(logs.len(), 6, "{logs:?}");
    let model = dir.path().join("fit.yaml");
    let run = brule()
        .arg("calibrate")
        .args(&logs)
        .args(["--out", model.to_str().unwrap()])
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{report}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let fitted: serde_json::Value =
        serde_saphyr::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    for (key, truth) in WORLD {
        let (section, name) = key.split_once('.').unwrap();
        let value = fitted[section][name]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} not written:\n{report}"));
        assert!(
            (value / truth - 1.0).abs() < 0.15,
            "{key}: fitted {value}, world {truth}\n{report}"
        );
    }
    // The world has no time position noise: the fit must not invent one.
    let p = fitted["odometry"]["position_noise_m_per_sqrt_s"].as_f64();
    assert!(p.is_none_or(|p| p < 1e-3), "position noise {p:?}\n{report}");

    // Without the truth, from the innovations alone (a real robot's way): the measurement
    // noise within 15 %, along-track within 35 %, and nothing written that these six logs do
    // not pin down.
    let model = dir.path().join("innovations.yaml");
    let run = brule()
        .arg("calibrate")
        .args(&logs)
        .args(["--against", "innovations", "--out", model.to_str().unwrap()])
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{report}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let fitted: serde_json::Value =
        serde_saphyr::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    for (key, truth, tolerance) in [
        ("range_bearing.range_noise_std_m", 0.08, 0.15),
        ("range_bearing.bearing_noise_std_rad", 0.015, 0.15),
        ("odometry.along_track_noise_m_per_sqrt_m", 0.03, 0.35),
    ] {
        let (section, name) = key.split_once('.').unwrap();
        let value = fitted[section][name]
            .as_f64()
            .unwrap_or_else(|| panic!("{key} not written:\n{report}"));
        assert!(
            (value / truth - 1.0).abs() < tolerance,
            "{key}: fitted {value}, world {truth}\n{report}"
        );
    }
}
