//! The filter knows its own error: on a short seeded trial of the shipped simulated robot
//! (matched model, drift x1) the online estimate's NEES against the truth is consistent, and
//! the same check fails on a world that drifts more than the model says, so it can catch an
//! overconfident filter again.

// Test harness: a failed unwrap/expect here is a failed test, not a panic on input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Command;

/// (mean NEES over every sample of the runs, share of them inside the chi-square(3) 95 %
/// bounds, mean NIS) of a 4-run BRULE trial on `sim-killian.yaml` with `edit` applied. The
/// pooled mean, not the median of 4 per-run means: one run's time average of NEES is strongly
/// autocorrelated and skewed (measured over 40 seeded runs: pooled mean 2.66, per-run means
/// 1.4 to 3.9).
fn trial_consistency(name: &str, edit: impl Fn(String) -> String) -> (f64, f64, f64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root.join("launch-configs/sim-killian.yaml")).unwrap();
    let text = edit(text).replace(
        "map: ../maps/killian.yaml",
        &format!("map: {}", root.join("maps/killian.yaml").display()),
    );
    let launch = dir.path().join(format!("{name}.yaml"));
    std::fs::write(&launch, text).unwrap();
    let out = dir.path().join("trial");
    let status = Command::new(env!("CARGO_BIN_EXE_brule"))
        .args([
            "trial",
            launch.to_str().unwrap(),
            "--planners",
            "brule",
            "--runs",
            "4",
        ])
        .args(["--seed", "11", "--out", out.to_str().unwrap(), "--quiet"])
        .status()
        .unwrap();
    assert!(status.success());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis/analysis.json")).unwrap())
            .unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    let (mut sum, mut inside, mut total, mut nis) = (0.0, 0.0, 0.0, Vec::new());
    for r in runs {
        let s = &r["nees_series_vs_truth"];
        let nees: Vec<f64> = s["nees"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!(nees.len() > 1000, "{name}: {} NEES samples", nees.len());
        sum += nees.iter().sum::<f64>();
        inside += s["fraction_inside"].as_f64().unwrap() * nees.len() as f64;
        total += nees.len() as f64;
        nis.push(r["nis"]["mean"].as_f64().unwrap());
    }
    (
        sum / total,
        inside / total,
        nis.iter().sum::<f64>() / nis.len() as f64,
    )
}

#[test]
fn the_matched_filter_is_consistent_and_an_under_modelled_drift_is_caught() {
    let (mean, inside, nis) = trial_consistency("matched", |t| t);
    assert!(
        (1.5..=4.5).contains(&mean) && inside >= 0.85 && (1.6..=2.5).contains(&nis),
        "matched model: mean NEES {mean:.2}, {:.1} % inside, NIS {nis:.2}",
        100.0 * inside
    );
    // The world's heading drifts 5x more than the model says: the filter is overconfident and
    // both checks must say so.
    let (mean, inside, nis) = trial_consistency("drifting", |t| {
        t.replace(
            "    # mismatch, which the run summary names.\n",
            "    # mismatch, which the run summary names.\n    odometry: {heading_noise_rad_per_sqrt_m: 0.005, heading_noise_rad_per_sqrt_s: 0.005}\n",
        )
    });
    assert!(
        mean > 4.5 && inside < 0.85,
        "under-modelled drift not caught: mean NEES {mean:.2}, {:.1} % inside, NIS {nis:.2}",
        100.0 * inside
    );
}
