//! `brule detect IMAGE... --calib FILE [--family F] [--tag-size M] [--json]`: AprilTag detection
//! on image files, with each tag's id, corners, pose, range and bearing, and per-image and mean
//! timing.
//!
//! `--calib` takes a rig file (several cameras, tag sizes, noise; `--camera` picks one) or a
//! single calibration (ROS or OpenCV YAML; the camera is then taken to sit at `base_link`'s
//! origin looking along +x, so range and bearing are relative to the camera). Images are read
//! with OpenCV (any format it knows; colour is converted to grey).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use serde::Serialize;

use crate::perception::calib::load_rig_or_calibration;
use crate::perception::{
    DetectorConfig, FamilyKind, GrayImage, SkipReason, TagObservation, TagObserver, TagSizes,
};
use crate::types::Stamp;

/// Arguments of `brule detect`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Image files (PNG, PGM, JPEG, ... anything OpenCV reads).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Calibration (ROS or OpenCV YAML) or rig file (see calib/).
    #[arg(long)]
    pub calib: PathBuf,
    /// Camera of the rig that took the images (default: the first).
    #[arg(long)]
    pub camera: Option<String>,
    /// Tag family.
    #[arg(long, default_value = "tag36h11")]
    pub family: FamilyKind,
    /// Tag size (black border edge) in metres for every id; overrides the rig's sizes.
    #[arg(long)]
    pub tag_size: Option<f64>,
    /// Quad decimation (1 = full resolution).
    #[arg(long, default_value_t = crate::perception::detector::DEFAULT_DECIMATE)]
    pub decimate: f64,
    /// Gaussian blur sigma in pixels before quad detection (negative sharpens; `--blur -0.8`
    /// works without `=`).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub blur: f64,
    /// Detector threads: only 1 is accepted (libapriltag 3.3 crashes with more).
    #[arg(long, default_value_t = 1)]
    pub threads: u32,
    /// Max corrected bits.
    #[arg(long, default_value_t = crate::perception::detector::DEFAULT_MAX_HAMMING)]
    pub max_hamming: u32,
    /// Detections with a lower decision margin are reported as skipped, not as tags (0 keeps
    /// all; see `DEFAULT_MIN_DECISION_MARGIN` for how the default was measured).
    #[arg(long, default_value_t = crate::perception::detector::DEFAULT_MIN_DECISION_MARGIN, allow_negative_numbers = true)]
    pub min_decision_margin: f64,
    /// Most memory libapriltag may take for the family's decode table, MB (10^6 bytes).
    #[arg(long, default_value_t = crate::perception::detector::DEFAULT_DECODE_TABLE_BUDGET_BYTES / 1_000_000)]
    pub decode_table_budget_mb: u64,
    /// Do not refine quad edges.
    #[arg(long)]
    pub no_refine_edges: bool,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct TagJson {
    id: u32,
    family: String,
    hamming: u32,
    decision_margin: f64,
    /// OpenCV pixel convention (pixel centres at integers).
    centre_px: [f64; 2],
    corners_px: [[f64; 2]; 4],
    size_m: f64,
    /// Tag centre in the camera optical frame, metres (best solution).
    position_optical_m: [f64; 3],
    /// Rotation of the tag in the optical frame as a quaternion (x, y, z, w).
    rotation_optical_xyzw: [f64; 4],
    reprojection_rms_px: f64,
    /// The other IPPE solution's error (the pose-flip alternative).
    alternative_reprojection_rms_px: Option<f64>,
    range_m: f64,
    bearing_rad: f64,
    range_std_m: f64,
    bearing_std_rad: f64,
}

#[derive(Serialize)]
struct SkippedJson {
    id: u32,
    reason: String,
}

#[derive(Serialize)]
struct ImageJson {
    image: String,
    width: usize,
    height: usize,
    detect_ms: f64,
    total_ms: f64,
    tags: Vec<TagJson>,
    skipped: Vec<SkippedJson>,
    error: Option<String>,
}

#[derive(Serialize)]
struct ReportJson {
    camera: String,
    family: String,
    images: Vec<ImageJson>,
    mean_detect_ms: f64,
    mean_total_ms: f64,
}

fn tag_json(o: &TagObservation) -> TagJson {
    let d = &o.detection;
    let t = o.pose.best.optical_from_tag.translation.vector;
    let q = o.pose.best.optical_from_tag.rotation;
    let rb = &o.range_bearing;
    TagJson {
        id: d.id,
        family: d.family.name().to_string(),
        hamming: d.hamming,
        decision_margin: d.decision_margin,
        centre_px: [d.centre_px.x, d.centre_px.y],
        corners_px: d.corners_px.map(|c| [c.x, c.y]),
        size_m: o.size_m,
        position_optical_m: [t.x, t.y, t.z],
        rotation_optical_xyzw: [q.i, q.j, q.k, q.w],
        reprojection_rms_px: o.pose.best.reprojection_rms_px,
        alternative_reprojection_rms_px: o.pose.alternative.as_ref().map(|a| a.reprojection_rms_px),
        range_m: rb.range_m,
        bearing_rad: rb.bearing_rad,
        range_std_m: rb.covariance[(0, 0)].sqrt(),
        bearing_std_rad: rb.covariance[(1, 1)].sqrt(),
    }
}

fn skip_text(r: &SkipReason) -> String {
    match r {
        SkipReason::UnknownSize => "no tag size configured for this id (use --tag-size)".into(),
        SkipReason::LowMargin => "decision margin too low".into(),
        SkipReason::Pose(e) => format!("pose: {e}"),
        SkipReason::Degenerate => "tag straight above or below base_link".into(),
    }
}

/// Runs `brule detect`. A closed stdout (`brule detect ... | head`) ends it quietly with
/// success: the reader has what it wanted.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let (report, failed) = detect_images(&args)?;
    let code = if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    };
    let stdout = std::io::stdout();
    match write_report(&mut stdout.lock(), &report, args.json) {
        Ok(()) => Ok(code),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(ExitCode::SUCCESS),
        Err(e) => Err(anyhow::Error::new(e).context("writing the report to stdout")),
    }
}

/// Writes the report as JSON or text to `out` (I/O errors are returned, never panics).
fn write_report(out: &mut dyn Write, report: &ReportJson, json: bool) -> std::io::Result<()> {
    if json {
        serde_json::to_writer_pretty(&mut *out, report)?;
        writeln!(out)?;
    } else {
        for e in &report.images {
            write_text(out, e)?;
        }
        let read = report.images.iter().filter(|i| i.error.is_none()).count();
        writeln!(
            out,
            "{} image(s), {} read: mean detection {:.2} ms, mean detection + pose {:.2} ms",
            report.images.len(),
            read,
            report.mean_detect_ms,
            report.mean_total_ms
        )?;
    }
    out.flush()
}

/// Detects tags in every image; the flag is true if any image failed.
fn detect_images(args: &Args) -> anyhow::Result<(ReportJson, bool)> {
    let mut rig = load_rig_or_calibration(&args.calib)?;
    if let Some(size) = args.tag_size {
        anyhow::ensure!(
            size.is_finite() && size > 0.0,
            "--tag-size must be a positive number of metres, got {size}"
        );
        rig.tag_sizes = TagSizes::uniform(size);
    }
    let camera = match &args.camera {
        Some(name) => rig.index_of(name).with_context(|| {
            let names: Vec<&str> = rig.cameras.iter().map(|c| c.name.as_str()).collect();
            format!(
                "no camera `{name}` in {} (cameras: {})",
                args.calib.display(),
                names.join(", ")
            )
        })?,
        None => 0,
    };
    let camera_name = rig
        .cameras
        .get(camera)
        .map(|c| c.name.clone())
        .unwrap_or_default();
    let config = DetectorConfig {
        family: args.family,
        decimate: args.decimate,
        blur_sigma_px: args.blur,
        refine_edges: !args.no_refine_edges,
        threads: args.threads,
        max_hamming: args.max_hamming,
        min_decision_margin: args.min_decision_margin,
        decode_table_budget_bytes: args.decode_table_budget_mb.saturating_mul(1_000_000),
        ..Default::default()
    };
    let mut observer = TagObserver::new(config, rig)?;
    let mut images = Vec::new();
    let mut failed = false;
    for path in &args.images {
        let mut entry = ImageJson {
            image: path.display().to_string(),
            width: 0,
            height: 0,
            detect_ms: 0.0,
            total_ms: 0.0,
            tags: Vec::new(),
            skipped: Vec::new(),
            error: None,
        };
        let result = (|| -> anyhow::Result<()> {
            let image = GrayImage::read(path)?;
            entry.width = image.width();
            entry.height = image.height();
            let view = image.view().with_context(|| path.display().to_string())?;
            let cam = observer.rig().cameras.get(camera);
            if let Some(cam) = cam
                && (cam.model.width as usize != entry.width
                    || cam.model.height as usize != entry.height)
            {
                anyhow::bail!(
                    "image is {}x{} but camera `{}` is calibrated for {}x{}",
                    entry.width,
                    entry.height,
                    cam.name,
                    cam.model.width,
                    cam.model.height
                );
            }
            let start = Instant::now();
            let detections = observer.detector_mut().detect(&view)?;
            entry.detect_ms = start.elapsed().as_secs_f64() * 1e3;
            let frame = observer.observations_from(camera, Stamp::default(), detections)?;
            entry.total_ms = start.elapsed().as_secs_f64() * 1e3;
            entry.tags = frame.observations.iter().map(tag_json).collect();
            entry.skipped = frame
                .skipped
                .iter()
                .map(|(d, r)| SkippedJson {
                    id: d.id,
                    reason: skip_text(r),
                })
                .collect();
            Ok(())
        })();
        if let Err(e) = result {
            failed = true;
            entry.error = Some(format!("{e:#}"));
            entry.tags.clear();
        }
        images.push(entry);
    }
    let ok: Vec<&ImageJson> = images.iter().filter(|i| i.error.is_none()).collect();
    let n = ok.len().max(1) as f64;
    let mean_detect_ms = ok.iter().map(|i| i.detect_ms).sum::<f64>() / n;
    let mean_total_ms = ok.iter().map(|i| i.total_ms).sum::<f64>() / n;
    let report = ReportJson {
        camera: camera_name,
        family: args.family.name().to_string(),
        images,
        mean_detect_ms,
        mean_total_ms,
    };
    Ok((report, failed))
}

fn write_text(out: &mut dyn Write, e: &ImageJson) -> std::io::Result<()> {
    if let Some(err) = &e.error {
        writeln!(out, "{}: error: {err}", e.image)?;
        return Ok(());
    }
    writeln!(
        out,
        "{} ({}x{}): {} tag(s), detection {:.2} ms, with pose {:.2} ms",
        e.image,
        e.width,
        e.height,
        e.tags.len(),
        e.detect_ms,
        e.total_ms
    )?;
    for t in &e.tags {
        let c = t.corners_px.map(|c| format!("({:.1}, {:.1})", c[0], c[1]));
        writeln!(
            out,
            "  {} {:>4}: range {:.3} m (std {:.3}), bearing {:+.4} rad ({:+.2} deg, std {:.4}), hamming {}, margin {:.1}",
            t.family,
            t.id,
            t.range_m,
            t.range_std_m,
            t.bearing_rad,
            t.bearing_rad.to_degrees(),
            t.bearing_std_rad,
            t.hamming,
            t.decision_margin
        )?;
        let p = t.position_optical_m;
        writeln!(
            out,
            "        corners {}; tag at ({:.3}, {:.3}, {:.3}) m in the optical frame, reprojection {:.2} px (other solution {})",
            c.join(" "),
            p[0],
            p[1],
            p[2],
            t.reprojection_rms_px,
            t.alternative_reprojection_rms_px
                .map(|a| format!("{a:.2} px"))
                .unwrap_or_else(|| "none".into())
        )?;
    }
    for s in &e.skipped {
        writeln!(out, "  tag {} skipped: {}", s.id, s.reason)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::{FamilyLayout, RenderOptions, WorldTag, load_rig, render};

    fn args(images: Vec<PathBuf>, calib: PathBuf) -> Args {
        Args {
            images,
            calib,
            camera: None,
            family: FamilyKind::Tag36h11,
            tag_size: Some(0.16),
            decimate: 1.0,
            blur: 0.0,
            threads: 1,
            max_hamming: 2,
            min_decision_margin: crate::perception::detector::DEFAULT_MIN_DECISION_MARGIN,
            decode_table_budget_mb: 512,
            no_refine_edges: false,
            json: true,
        }
    }

    #[test]
    fn detects_a_rendered_tag_and_fails_on_an_unreadable_image() {
        let calib_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("calib");
        let rig = load_rig(&calib_dir.join("sim-front-rig.yaml")).unwrap();
        let family = FamilyLayout::load(FamilyKind::Tag36h11).unwrap();
        let tag = WorldTag {
            id: 17,
            centre_world_m: nalgebra::Point3::new(2.0, 0.3, 0.45),
            facing_rad: std::f64::consts::PI,
            size_m: 0.16,
        };
        let image = render(
            &rig.cameras[0],
            &crate::geometry::pose(0.0, 0.0, 0.0),
            &family,
            &[tag],
            &RenderOptions::default(),
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("tag.png");
        image.write(&png).unwrap();
        let (report, failed) = detect_images(&args(
            vec![png.clone()],
            calib_dir.join("sim-front-rig.yaml"),
        ))
        .unwrap();
        assert!(!failed);
        let tags = &report.images[0].tags;
        assert_eq!(tags.len(), 1);
        // The camera is 0.2 m ahead of base_link: the tag is at (2.0, 0.3) in base_link.
        let (r, b) = (2.0f64.hypot(0.3), 0.3f64.atan2(2.0));
        assert_eq!(tags[0].id, 17);
        assert!(
            (tags[0].range_m - r).abs() < 0.02 * r,
            "{}",
            tags[0].range_m
        );
        assert!(
            (tags[0].bearing_rad - b).abs() < 0.01,
            "{}",
            tags[0].bearing_rad
        );
        assert!(
            report.images[0].detect_ms > 0.0
                && report.images[0].total_ms >= report.images[0].detect_ms
        );
        let code = run(args(
            vec![png.clone()],
            calib_dir.join("sim-front-rig.yaml"),
        ))
        .unwrap();
        assert_eq!(code, ExitCode::SUCCESS);
        let missing = dir.path().join("missing.png");
        let code = run(args(
            vec![png, missing],
            calib_dir.join("sim-front-rig.yaml"),
        ))
        .unwrap();
        assert_eq!(code, ExitCode::FAILURE);
        // A calibration of another size is refused for this image.
        let code = run(args(
            vec![dir.path().join("tag.png")],
            calib_dir.join("pinhole-1280x720.yaml"),
        ))
        .unwrap();
        assert_eq!(code, ExitCode::FAILURE);
    }

    /// A writer whose reader has gone.
    struct ClosedPipe;
    impl Write for ClosedPipe {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::ErrorKind::BrokenPipe.into())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Err(std::io::ErrorKind::BrokenPipe.into())
        }
    }

    #[test]
    fn writing_into_a_closed_pipe_is_an_error_not_a_panic() {
        let report = ReportJson {
            camera: "front".into(),
            family: "tag36h11".into(),
            images: vec![ImageJson {
                image: "x.png".into(),
                width: 4,
                height: 4,
                detect_ms: 1.0,
                total_ms: 1.0,
                tags: Vec::new(),
                skipped: vec![SkippedJson {
                    id: 1,
                    reason: "r".into(),
                }],
                error: None,
            }],
            mean_detect_ms: 1.0,
            mean_total_ms: 1.0,
        };
        for json in [false, true] {
            let e = write_report(&mut ClosedPipe, &report, json).unwrap_err();
            assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe);
            let mut text = Vec::new();
            write_report(&mut text, &report, json).unwrap();
            assert!(String::from_utf8(text).unwrap().contains("x.png"));
        }
    }
}
