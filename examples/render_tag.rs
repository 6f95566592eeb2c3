//! Renders one tag36h11 tag (id 3, 0.16 m) 2 m in front of `base_link` as seen by the first
//! camera of calib/sim-front-rig.yaml and writes it as a PNG: the ground-truth image the
//! aarch64 bundle check (`.ci/aarch64`) gives to `brule detect`.
//!
//! `cargo run --example render_tag -- OUT.png` prints the true horizontal range from
//! `base_link` to the tag centre in metres (what `brule detect` reports as `range_m`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use brule::perception::{FamilyKind, FamilyLayout, RenderOptions, WorldTag, load_rig, render};

fn main() -> ExitCode {
    let Some(out) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: render_tag OUT.png");
        return ExitCode::from(2);
    };
    match run(&out) {
        Ok(range_m) => {
            println!("{range_m}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("render_tag: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(out: &Path) -> anyhow::Result<f64> {
    let calib = Path::new(env!("CARGO_MANIFEST_DIR")).join("calib/sim-front-rig.yaml");
    let rig = load_rig(&calib)?;
    let camera = rig
        .cameras
        .first()
        .ok_or_else(|| anyhow::anyhow!("{} has no camera", calib.display()))?;
    let family = FamilyLayout::load(FamilyKind::Tag36h11)?;
    let tag = WorldTag {
        id: 3,
        centre_world_m: nalgebra::Point3::new(2.0, 0.0, 0.45),
        facing_rad: std::f64::consts::PI,
        size_m: 0.16,
    };
    // base_link at the world origin, so the true range is the tag centre's horizontal distance.
    let range_m = tag.centre_world_m.x.hypot(tag.centre_world_m.y);
    let world_from_base = brule::geometry::pose(0.0, 0.0, 0.0);
    let image = render(
        camera,
        &world_from_base,
        &family,
        &[tag],
        &RenderOptions::default(),
    )?;
    image.write(out)?;
    Ok(range_m)
}
