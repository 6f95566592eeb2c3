//! Perception benchmark (release; `cargo bench --bench perception`).
//!
//! 1. Per-frame detection time through brule's wrapper against Debian's `apriltag` command on the
//!    same rendered images and settings, as a ratio (target <= 1.05). The command's own per-image
//!    time (libapriltag's timeprofile around `apriltag_detector_detect`, image loading excluded)
//!    is parsed from its output; our time is wall time around `Detector::detect`, so it includes
//!    the wrapper's image copy and result conversion.
//! 2. Frame-to-range/bearing latency (`TagObserver::observe`: detection + pose + range/bearing)
//!    against detection alone (target <= 1.2).
//! 3. Render time of the synthetic camera, for the simulation's budget.
//!
//! Environment: `BRULE_BENCH_FRAMES` (default 60) frames per measurement. Images are written
//! to `target/perception-bench/` so `brule detect` and `apriltag` can be run on them by hand.

// Benchmark harness: a failed unwrap/expect aborts the measurement, it is not library code
// handling input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use brule::geometry::pose;
use brule::perception::{
    CameraRig, DetectorConfig, FamilyKind, FamilyLayout, GrayImage, RenderOptions, TagObserver,
    WorldTag, load_rig_or_calibration, render,
};
use brule::types::Stamp;
use nalgebra::Point3;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// A scene of `n` tags between 1.2 and 4 m in front of the robot, spread over the view.
fn scene(n: usize, size_m: f64) -> Vec<WorldTag> {
    (0..n)
        .map(|i| {
            let f = i as f64 / (n.max(2) - 1) as f64;
            let bearing = -0.45 + 0.9 * f;
            let range = 1.2 + 2.8 * ((i * 7) % n) as f64 / n as f64;
            WorldTag {
                id: i as u32 * 3,
                centre_world_m: Point3::new(
                    range * bearing.cos(),
                    range * bearing.sin(),
                    0.3 + 0.1 * (i % 3) as f64,
                ),
                facing_rad: std::f64::consts::PI + bearing + 0.3 * (i as f64).sin(),
                size_m,
            }
        })
        .collect()
}

fn rig(calib: &str) -> CameraRig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("calib")
        .join(calib);
    let mut rig = load_rig_or_calibration(&path).unwrap_or_else(|e| panic!("{e}"));
    rig.tag_sizes = brule::perception::TagSizes::uniform(0.16);
    // Mount the camera 0.4 m up so that it looks at the tags' height.
    let model = rig.cameras[0].model.clone();
    rig.cameras[0] = brule::perception::RigCamera::new(
        "cam",
        model,
        brule::perception::rig::mount_from_xyz_rpy([0.0, 0.0, 0.4], [0.0, 0.0, 0.0]),
    );
    rig
}

/// Per-image detection times (ms) of Debian's `apriltag` command over `frames` copies of
/// `image`, the first (warm-up) dropped, and the detection count of the last one.
fn apriltag_cli(image: &Path, frames: usize, c: &DetectorConfig) -> Option<(Vec<f64>, usize)> {
    let mut cmd = Command::new("apriltag");
    cmd.args(["-f", c.family.name()])
        .args(["-x", &c.decimate.to_string()])
        .args(["-t", &c.threads.to_string()])
        .args(["-m", &c.max_hamming.to_string()]);
    // The command's `-b` option does not parse in 3.3; its default is 0, as ours.
    if c.blur_sigma_px != 0.0 {
        return None;
    }
    for _ in 0..=frames {
        cmd.arg(image);
    }
    let out = cmd.output().ok()?;
    if !out.status.success() {
        return None;
    }
    // The 3.3 command prints its per-image lines on stderr.
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let mut times = Vec::new();
    let mut count = 0;
    let mut after_summary = false;
    for line in text.lines() {
        if line.starts_with("Summary") {
            after_summary = true;
        }
        if after_summary || !line.starts_with("hamm") {
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        // hamm h0 h1 ... h9 time_ms nquads
        if fields.len() < 3 {
            continue;
        }
        let t: f64 = fields[fields.len() - 2].parse().ok()?;
        count = fields[1..fields.len() - 2]
            .iter()
            .filter_map(|v| v.parse::<usize>().ok())
            .sum();
        times.push(t);
    }
    if times.len() < 2 {
        return None;
    }
    times.remove(0);
    Some((times, count))
}

fn main() {
    // `cargo bench` passes `--bench`; ignore arguments.
    let frames: usize = std::env::var("BRULE_BENCH_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(60);
    let out_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("target")
        .join("perception-bench");
    std::fs::create_dir_all(&out_dir).expect("create target/perception-bench");
    let family = FamilyLayout::load(FamilyKind::Tag36h11).expect("family");
    println!(
        "perception bench: {frames} frames per measurement, {} cores",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    );

    let mut ratios = Vec::new();
    for (calib, label) in [
        ("pinhole-640x480.yaml", "640x480"),
        ("pinhole-1280x720.yaml", "1280x720"),
    ] {
        let rig = rig(calib);
        let tags = scene(8, 0.16);
        let options = RenderOptions {
            noise_std: 2.0,
            blur_sigma_px: 0.5,
            seed: 3,
            ..Default::default()
        };
        let t0 = Instant::now();
        let image: GrayImage = render(
            &rig.cameras[0],
            &pose(0.0, 0.0, 0.0),
            &family,
            &tags,
            &options,
        )
        .expect("render");
        let render_ms = t0.elapsed().as_secs_f64() * 1e3;
        let pgm = out_dir.join(format!("scene-{label}.pgm"));
        image.write_pgm(&pgm).expect("write pgm");
        image
            .write(&out_dir.join(format!("scene-{label}.png")))
            .expect("write png");
        println!(
            "\n== {label}: {} tags in the scene, render {render_ms:.1} ms (supersampling {})",
            tags.len(),
            options.supersampling
        );

        for decimate in [2.0, 1.0] {
            let config = DetectorConfig {
                family: FamilyKind::Tag36h11,
                decimate,
                threads: 1,
                ..Default::default()
            };
            let mut observer = TagObserver::new(config.clone(), rig.clone()).expect("detector");
            let view = image.view().expect("view");
            for _ in 0..3 {
                let _ = observer.observe(0, Stamp::default(), &view);
            }
            let mut ours = Vec::with_capacity(frames);
            let mut found = 0;
            for _ in 0..frames {
                let t = Instant::now();
                let d = observer.detector_mut().detect(&view).expect("detect");
                ours.push(t.elapsed().as_secs_f64() * 1e3);
                found = d.len();
            }
            let mut full = Vec::with_capacity(frames);
            let mut observed = 0;
            for _ in 0..frames {
                let t = Instant::now();
                let f = observer
                    .observe(0, Stamp::default(), &view)
                    .expect("observe");
                full.push(t.elapsed().as_secs_f64() * 1e3);
                observed = f.observations.len();
            }
            let ours_med = median(&mut ours);
            let full_med = median(&mut full);
            println!(
                "decimate {decimate}: brule detect median {ours_med:.3} ms ({found} tags); detect + pose + range/bearing {full_med:.3} ms ({observed} observations); latency ratio {:.3} (target <= 1.2)",
                full_med / ours_med
            );
            match apriltag_cli(&pgm, frames, &config) {
                Some((mut theirs, count)) => {
                    let theirs_med = median(&mut theirs);
                    let ratio = ours_med / theirs_med;
                    ratios.push((label, decimate, ratio));
                    println!(
                        "            Debian `apriltag` median {theirs_med:.3} ms ({count} tags); brule / apriltag = {ratio:.3} (target <= 1.05)"
                    );
                }
                None => println!(
                    "            Debian `apriltag` command not available or failed: ratio skipped"
                ),
            }
        }
    }
    println!("\nsummary (brule / apriltag per-frame detection time):");
    for (label, d, r) in ratios {
        println!("  {label} decimate {d}: {r:.3}");
    }
    println!("images: {}", out_dir.display());
}
