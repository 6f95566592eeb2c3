//! `brule plan` end to end, through the built binary.

// Test harness: a failed unwrap/expect here is a failed test, not a panic on input
// (clippy.toml lets `#[test]` fns unwrap; this covers the helpers too).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::Command;

fn brule() -> Command {
    Command::new(env!("CARGO_BIN_EXE_brule"))
}

fn map(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("maps")
        .join(name)
        .display()
        .to_string()
}

/// Runs `brule plan --json` and returns the parsed report.
fn plan_json(args: &[&str]) -> serde_json::Value {
    let out = brule()
        .arg("plan")
        .args(args)
        .arg("--json")
        .output()
        .expect("run brule");
    assert!(
        out.status.success(),
        "brule plan {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn roadmap_nodes(v: &serde_json::Value) -> Vec<u64> {
    v["roadmap_nodes"]
        .as_array()
        .expect("roadmap_nodes")
        .iter()
        .map(|n| n.as_u64().expect("index"))
        .collect()
}

#[test]
fn brule_visits_both_mutex_landmark_nodes() {
    let v = plan_json(&["--map", &map("mutex-stress.yaml"), "--planner", "brule"]);
    let nodes = roadmap_nodes(&v);
    assert!(
        nodes == [0, 1, 2] || nodes == [2, 1, 0],
        "BRULE should visit both landmark nodes, got {nodes:?}"
    );
    // The report carries the belief at every node: start, three nodes, goal.
    let beliefs = v["nodes"].as_array().unwrap();
    assert_eq!(beliefs.len(), 5);
    assert_eq!(beliefs[0]["node"], "start");
    assert_eq!(beliefs[4]["node"], "goal");
    for b in beliefs {
        let w: f64 = b["weights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .sum();
        assert!((w - 1.0).abs() < 1e-9, "weights sum to {w}");
        assert_eq!(
            b["components"].as_u64().unwrap() as usize,
            b["covariances"].as_array().unwrap().len()
        );
    }
    // After passing both landmark nodes the mixture has one component per configuration.
    assert_eq!(beliefs[4]["components"], 2);
}

#[test]
fn brule_e_visits_only_one_mutex_landmark_node() {
    let v = plan_json(&[
        "--map",
        &map("mutex-stress.yaml"),
        "--planner",
        "brule-e",
        "--size",
        "10",
    ]);
    let nodes = roadmap_nodes(&v);
    let landmark_nodes = nodes.iter().filter(|&&n| n == 0 || n == 2).count();
    assert_eq!(landmark_nodes, 1, "BRULE-E plan {nodes:?}");
}

#[test]
fn start_goal_and_svg_options_work() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("plan.svg");
    let out = brule()
        .args([
            "plan",
            "--map",
            &map("mutex-stress.yaml"),
            "--planner",
            "brm-optimistic",
        ])
        .args(["--start", "0,-0.5", "--goal", "6,0.5", "--svg"])
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("plan: start -> "), "{text}");
    assert!(text.contains("covariance"), "{text}");
    let picture = std::fs::read_to_string(&svg).unwrap();
    assert!(picture.starts_with("<svg") && picture.contains("<polyline"));
    // The plan path itself (roadmap edges are polylines too): drawn in the path colour.
    assert!(
        picture.to_lowercase().contains("stroke=\"#0050ff\""),
        "no plan path in the picture"
    );
    // The plan starts and ends where the options say, not at the map's scenario points.
    let v = plan_json(&[
        "--map",
        &map("mutex-stress.yaml"),
        "--planner",
        "brm-optimistic",
        "--start",
        "0,-0.5",
        "--goal",
        "6,0.5",
    ]);
    let nodes = v["nodes"].as_array().unwrap();
    let at = |i: usize| {
        (
            nodes[i]["x_m"].as_f64().unwrap(),
            nodes[i]["y_m"].as_f64().unwrap(),
        )
    };
    assert_eq!(at(0), (0.0, -0.5));
    let (gx, gy) = at(nodes.len() - 1);
    assert!(
        (gx - 6.0).abs() < 1e-12 && (gy - 0.5).abs() < 1e-12,
        "{gx}, {gy}"
    );
    // Start and goal are never joined directly: the plan goes through the roadmap.
    assert!(!roadmap_nodes(&v).is_empty());
}

#[test]
fn bad_map_gives_an_error_naming_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(map("mutex-stress.yaml"))
        .unwrap()
        .replace("members: [0, 1]", "members: [0, 17]");
    let bad = dir.path().join("bad-map.yaml");
    std::fs::write(&bad, text).unwrap();
    let out = brule().args(["plan", "--map"]).arg(&bad).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad-map.yaml")
            && err.contains("lepd.groups[0].members[1]")
            && err.contains("unknown landmark id 17"),
        "{err}"
    );
}

/// `brule plan --launch` plans for the launch's robot: its noise model reaches the planner, so a
/// noisier heading in the config gives a larger final size (and the model is printed).
#[test]
fn plan_with_a_launch_uses_its_robot_model() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("launch-configs/sim-killian.yaml")).unwrap();
    let text = text.replace(
        "map: ../maps/killian.yaml",
        &format!("map: {}", map("killian.yaml")),
    );
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let matched = write("matched.yaml", &text);
    let noisy = write(
        "noisy.yaml",
        &text.replace(
            "    heading_noise_rad_per_sqrt_m: 0.001\n",
            "    heading_noise_rad_per_sqrt_m: 0.01\n",
        ),
    );
    let size = |launch: &str| {
        let v = plan_json(&["--launch", launch, "--planner", "brm-optimistic"]);
        v["final_size"].as_f64().expect("final_size")
    };
    let (a, b) = (size(&matched), size(&noisy));
    assert!(
        b > a,
        "a noisier heading must not shrink the plan's size: {a} -> {b}"
    );
    let out = brule()
        .args(["plan", "--launch", &matched, "--planner", "brm-optimistic"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("model (") && err.contains("preset simulated"),
        "{err}"
    );
}
