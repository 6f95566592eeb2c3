//! End-to-end checks against ground truth: render a scene with known poses, detect, estimate,
//! compare with the true range and bearing.

use nalgebra::{Point2, Point3};
use proptest::prelude::*;

use super::*;
use crate::geometry::{Pose2, pose};

fn pinhole_rig() -> CameraRig {
    let model = CameraModel::new(
        "front",
        640,
        480,
        Pinhole {
            fx: 500.0,
            fy: 500.0,
            cx: 319.5,
            cy: 239.5,
        },
        Distortion::PlumbBob([-0.2, 0.05, 0.0008, -0.0004, 0.0]),
    )
    .unwrap();
    let cam = RigCamera::new(
        "front",
        model,
        rig::mount_from_xyz_rpy([0.25, 0.05, 0.45], [0.0, 0.02, 0.0]),
    );
    CameraRig {
        cameras: vec![cam],
        tag_sizes: TagSizes::uniform(0.25),
        noise: MeasurementNoise::default(),
    }
}

fn fisheye_rig() -> CameraRig {
    let model = CameraModel::new(
        "fish",
        640,
        480,
        Pinhole {
            fx: 260.0,
            fy: 260.0,
            cx: 320.0,
            cy: 240.0,
        },
        Distortion::Equidistant([-0.015, 0.003, -0.0008, 0.0001]),
    )
    .unwrap();
    let cam = RigCamera::new(
        "fish",
        model,
        rig::mount_from_xyz_rpy([0.0, 0.1, 0.5], [0.0, 0.0, 0.3]),
    );
    CameraRig {
        cameras: vec![cam],
        tag_sizes: TagSizes::uniform(0.3),
        noise: MeasurementNoise::default(),
    }
}

/// Tags on a ring of bearings and distances around the robot, facing it (with a yaw offset).
fn scene(
    robot: &Pose2,
    size_m: f64,
    bearings: &[f64],
    ranges: &[f64],
    first_id: u32,
) -> Vec<WorldTag> {
    let mut tags = Vec::new();
    for (i, (&b, &r)) in bearings.iter().zip(ranges).enumerate() {
        let p_robot = nalgebra::Point2::new(r * b.cos(), r * b.sin());
        let p = robot * p_robot;
        let towards_robot = (robot.translation.y - p.y).atan2(robot.translation.x - p.x);
        tags.push(WorldTag {
            id: first_id + i as u32,
            centre_world_m: Point3::new(p.x, p.y, 0.35 + 0.05 * i as f64),
            facing_rad: towards_robot + 0.35 * ((i as f64) * 1.7).sin(),
            size_m,
        });
    }
    tags
}

struct Outcome {
    required: usize,
    found: usize,
    max_range_rel_err: f64,
    max_bearing_err: f64,
}

/// `corner_tol_px`: how far a detected corner may be from the projected true corner. Under
/// fisheye distortion the tag's edges are curves and libapriltag fits straight lines, so its
/// corners move by up to ~1 px on strongly distorted tags; range and bearing stay accurate.
fn run_scene(
    rig: &CameraRig,
    robot: &Pose2,
    tags: &[WorldTag],
    family: &FamilyLayout,
    options: &RenderOptions,
    corner_tol_px: f64,
) -> Outcome {
    let cam = &rig.cameras[0];
    let image = render(cam, robot, family, tags, options).unwrap();
    if std::env::var("PERC_DEBUG").is_ok() {
        image
            .write(std::path::Path::new(&format!(
                "/tmp/perc_{}_{}.png",
                cam.name, tags[0].id
            )))
            .unwrap();
    }
    let config = DetectorConfig {
        family: family.kind,
        decimate: 1.0,
        ..Default::default()
    };
    let mut observer = TagObserver::new(config, rig.clone()).unwrap();
    let frame = observer
        .observe(0, crate::types::Stamp::default(), &image.view().unwrap())
        .unwrap();
    let mut out = Outcome {
        required: 0,
        found: 0,
        max_range_rel_err: 0.0,
        max_bearing_err: 0.0,
    };
    let (w, h) = (cam.model.width as f64, cam.model.height as f64);
    for tag in tags {
        let Some(corners) = project_tag_corners(cam, robot, tag) else {
            continue;
        };
        let inside = corners
            .iter()
            .all(|c| c.x > 3.0 && c.y > 3.0 && c.x < w - 4.0 && c.y < h - 4.0);
        let min_side = (0..4)
            .map(|i| (corners[(i + 1) % 4] - corners[i]).norm())
            .fold(f64::INFINITY, f64::min);
        let p_robot = robot.inverse() * Point2::new(tag.centre_world_m.x, tag.centre_world_m.y);
        let true_range = p_robot.coords.norm();
        let true_bearing = p_robot.y.atan2(p_robot.x);
        let required = inside && min_side >= 20.0 && (1.0..=5.0).contains(&true_range);
        let Some(obs) = frame.observations.iter().find(|o| o.detection.id == tag.id) else {
            assert!(
                !required,
                "tag {} ({min_side:.1} px, {true_range:.2} m) not found",
                tag.id
            );
            continue;
        };
        // Corners agree with the projection (OpenCV convention, after libapriltag's +0.5).
        if std::env::var("PERC_DEBUG").is_ok() {
            let errs: Vec<String> = corners
                .iter()
                .zip(&obs.detection.corners_px)
                .map(|(c, d)| format!("({:+.2},{:+.2})", d.x - c.x, d.y - c.y))
                .collect();
            eprintln!(
                "tag {} side {min_side:.1} r {true_range:.2} errs {} rb {:.4} {:.4} vs {:.4} {:.4}",
                tag.id,
                errs.join(" "),
                obs.range_bearing.range_m,
                obs.range_bearing.bearing_rad,
                true_range,
                true_bearing
            );
        }
        if required && std::env::var("PERC_DEBUG").is_err() {
            for (c, d) in corners.iter().zip(&obs.detection.corners_px) {
                assert!(
                    (c - d).norm() < corner_tol_px,
                    "tag {} corner {c} detected at {d}",
                    tag.id
                );
            }
        }
        let rb = &obs.range_bearing;
        let rel = (rb.range_m - true_range).abs() / true_range;
        let db = crate::geometry::wrap_angle(rb.bearing_rad - true_bearing).abs();
        if required {
            out.required += 1;
            out.found += 1;
            out.max_range_rel_err = out.max_range_rel_err.max(rel);
            out.max_bearing_err = out.max_bearing_err.max(db);
        }
    }
    out
}

#[test]
fn render_detect_estimate_pinhole_meets_accuracy() {
    let rig = pinhole_rig();
    let family = FamilyLayout::load(FamilyKind::Tag36h11).unwrap();
    let mut total = 0;
    // Spread so that no tag hides another (the check below ignores occlusion).
    let layouts: [(Pose2, [f64; 5], [f64; 5]); 2] = [
        (
            pose(0.0, 0.0, 0.0),
            [-0.42, -0.17, 0.0, 0.17, 0.42],
            [1.5, 3.5, 4.8, 2.6, 1.8],
        ),
        (
            pose(3.0, -2.0, 2.0),
            [-0.4, -0.1, 0.07, 0.23, 0.42],
            [1.2, 2.4, 4.0, 3.0, 1.7],
        ),
    ];
    for (k, (robot, bearings, ranges)) in layouts.iter().enumerate() {
        let tags = scene(robot, 0.25, bearings, ranges, 10 * k as u32);
        let o = run_scene(&rig, robot, &tags, &family, &RenderOptions::default(), 0.6);
        assert!(
            o.max_range_rel_err < 0.02,
            "range error {:.4}",
            o.max_range_rel_err
        );
        assert!(
            o.max_bearing_err < 0.01,
            "bearing error {:.4}",
            o.max_bearing_err
        );
        assert_eq!(o.found, o.required);
        total += o.required;
    }
    assert!(
        total >= 8,
        "only {total} tags were in range and large enough"
    );
}

#[test]
fn render_detect_estimate_fisheye_meets_accuracy() {
    let rig = fisheye_rig();
    let family = FamilyLayout::load(FamilyKind::TagStandard41h12).unwrap();
    let robot = pose(-1.0, 0.5, -0.4);
    let tags = scene(
        &robot,
        0.3,
        &[-0.85, -0.3, 0.3, 0.9, 1.35],
        &[1.3, 2.0, 1.2, 1.8, 1.4],
        200,
    );
    let options = RenderOptions {
        noise_std: 2.0,
        blur_sigma_px: 0.4,
        seed: 7,
        ..Default::default()
    };
    let o = run_scene(&rig, &robot, &tags, &family, &options, 1.5);
    assert!(
        o.required >= 4,
        "only {} tags were in range and large enough",
        o.required
    );
    assert!(
        o.max_range_rel_err < 0.02,
        "range error {:.4}",
        o.max_range_rel_err
    );
    assert!(
        o.max_bearing_err < 0.01,
        "bearing error {:.4}",
        o.max_bearing_err
    );
}

#[test]
fn tags_seen_from_behind_or_out_of_view_are_not_drawn() {
    let rig = pinhole_rig();
    let family = FamilyLayout::load(FamilyKind::Tag36h11).unwrap();
    let robot = pose(0.0, 0.0, 0.0);
    let mut tags = scene(&robot, 0.25, &[0.0], &[2.0], 3);
    tags[0].facing_rad += std::f64::consts::PI; // back side towards the camera
    tags.push(WorldTag {
        id: 4,
        centre_world_m: Point3::new(-2.0, 0.0, 0.4), // behind the robot
        facing_rad: 0.0,
        size_m: 0.25,
    });
    let image = render(
        &rig.cameras[0],
        &robot,
        &family,
        &tags,
        &RenderOptions::default(),
    )
    .unwrap();
    assert!(
        image.data().iter().all(|&v| v == 128),
        "something was drawn"
    );
}

#[test]
fn wrapper_rejects_bad_images_with_errors() {
    let mut det = Detector::new(DetectorConfig {
        decimate: 1.0,
        ..Default::default()
    })
    .unwrap();
    let buf = vec![0u8; 64 * 64];
    for (w, h, s, len) in [
        (0, 0, 0, 0),
        (1, 64, 1, 64),
        (64, 1, 64, 64),
        (4, 4, 4, 16),
        (64, 64, 63, 4096),
        (64, 64, 64, 4095),
    ] {
        let r = ImageView::new(w, h, s, &buf[..len]);
        assert!(r.is_err(), "{w}x{h} stride {s} len {len} accepted");
    }
    // After decimation an image must still be at least 5 px tall.
    let mut det2 = Detector::new(DetectorConfig::default()).unwrap();
    let v = ImageView::new(64, 8, 64, &buf).unwrap();
    assert!(matches!(
        det2.detect(&v),
        Err(DetectorError::Image(ImageError::TooSmall {
            min_side: 10,
            ..
        }))
    ));
    assert!(det.detect(&v).unwrap().is_empty());
}

#[test]
fn detector_config_is_validated() {
    let bad = [
        DetectorConfig {
            decimate: 0.5,
            ..Default::default()
        },
        DetectorConfig {
            decimate: f64::NAN,
            ..Default::default()
        },
        DetectorConfig {
            threads: 0,
            ..Default::default()
        },
        DetectorConfig {
            blur_sigma_px: f64::INFINITY,
            ..Default::default()
        },
        DetectorConfig {
            family: FamilyKind::TagStandard41h12,
            max_hamming: 3,
            ..Default::default()
        },
    ];
    for c in bad {
        assert!(Detector::new(c.clone()).is_err(), "{c:?} accepted");
    }
    assert!(Detector::new(DetectorConfig::spot()).is_ok());
}

#[test]
fn buffers_with_padded_stride_detect_like_packed_ones() {
    let rig = pinhole_rig();
    let family = FamilyLayout::load(FamilyKind::Tag36h11).unwrap();
    let robot = pose(0.0, 0.0, 0.0);
    let tags = scene(&robot, 0.25, &[0.0, 0.3], &[1.5, 2.0], 5);
    let image = render(
        &rig.cameras[0],
        &robot,
        &family,
        &tags,
        &RenderOptions::default(),
    )
    .unwrap();
    let stride = 700;
    let mut padded = vec![0u8; stride * 479 + 640];
    for (y, row) in image.data().chunks_exact(640).enumerate() {
        padded[y * stride..y * stride + 640].copy_from_slice(row);
    }
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    let a = det.detect(&image.view().unwrap()).unwrap();
    let b = det
        .detect(&ImageView::new(640, 480, stride, &padded).unwrap())
        .unwrap();
    assert_eq!(a.len(), 2);
    assert_eq!(a, b);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
    /// Random bytes of random small sizes and settings never crash the detector: they are
    /// either refused with an error or detected (usually nothing).
    #[test]
    fn random_bytes_never_crash(
        w in 0usize..40, h in 0usize..40, pad in 0usize..5, short in 0usize..2,
        decimate in prop::sample::select(vec![1.0, 1.5, 2.0, 3.0]),
        binary in any::<bool>(), seed in any::<u64>(),
    ) {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let stride = w + pad;
        let len = (stride * h).saturating_sub(short * (pad + 1));
        let data: Vec<u8> = (0..len).map(|_| {
            let v: u8 = rng.random();
            if binary { if v > 127 { 255 } else { 0 } } else { v }
        }).collect();
        let mut det = Detector::new(DetectorConfig { decimate, ..Default::default() }).unwrap();
        if let Ok(view) = ImageView::new(w, h, stride, &data) {
            let _ = det.detect(&view);
        }
    }
}

/// One detection's decision margin and corrected bits.
type Margin = (f64, u32);

/// Decision margins of tag16h5 detections: true tags rendered from 1 to 4 m with blur and
/// noise, and everything the detector reports on images without tags: `texture` (smoothed
/// noise and overlapping grey rectangles, like walls, floors and clutter) and `blocks`
/// (random black/white squares at the tag's cell size, an adversarial image full of tag-like
/// patterns). Returns (true positives, texture false positives, block false positives).
fn tag16h5_margins() -> (Vec<Margin>, Vec<Margin>, Vec<Margin>) {
    use rand::{RngExt, SeedableRng};
    let family = FamilyLayout::load(FamilyKind::Tag16h5).unwrap();
    let rig = pinhole_rig();
    let cam = &rig.cameras[0];
    let config = DetectorConfig {
        family: FamilyKind::Tag16h5,
        decimate: 1.0,
        ..Default::default()
    };
    let mut detector = Detector::new(config).unwrap();
    let (mut tp, mut texture, mut blocks) = (Vec::new(), Vec::new(), Vec::new());
    let robot = pose(0.0, 0.0, 0.0);
    let mut seed = 0u32;
    for &range in &[1.0, 2.0, 3.0, 4.0] {
        for &(blur, noise) in &[(0.0, 0.0), (0.8, 3.0), (1.5, 8.0)] {
            seed += 1;
            let tags = scene(
                &robot,
                0.16,
                &[-0.3, 0.0, 0.3],
                &[range; 3],
                (3 * seed) % 27,
            );
            let options = RenderOptions {
                blur_sigma_px: blur,
                noise_std: noise,
                seed: u64::from(seed),
                ..RenderOptions::default()
            };
            let image = render(cam, &robot, &family, &tags, &options).unwrap();
            for d in detector.detect(&image.view().unwrap()).unwrap() {
                let truth = tags.iter().find(|t| t.id == d.id);
                let projected = truth.and_then(|t| project_tag_corners(cam, &robot, t));
                let near = projected.is_some_and(|c| {
                    let centre = c.iter().fold(Point2::origin(), |a, p| a + p.coords / 4.0);
                    (centre - d.centre_px).norm() < 5.0
                });
                let m = (d.decision_margin, d.hamming);
                if near { tp.push(m) } else { texture.push(m) }
            }
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
    let (w, h) = (320usize, 240usize);
    for k in 0..40 {
        // Texture: overlapping rectangles of random grey on smoothed noise.
        let mut data: Vec<f64> = (0..w * h).map(|_| rng.random_range(0.0..255.0)).collect();
        for _ in 0..3 {
            let prev = data.clone();
            for y in 1..h - 1 {
                for x in 1..w - 1 {
                    let i = y * w + x;
                    data[i] =
                        (prev[i] * 4.0 + prev[i - 1] + prev[i + 1] + prev[i - w] + prev[i + w])
                            / 8.0;
                }
            }
        }
        for _ in 0..(5 + k % 20) {
            let (x0, y0) = (rng.random_range(0..w), rng.random_range(0..h));
            let (rw, rh) = (rng.random_range(4..80), rng.random_range(4..80));
            let g = rng.random_range(0.0..255.0);
            for y in y0..(y0 + rh).min(h) {
                for x in x0..(x0 + rw).min(w) {
                    data[y * w + x] = 0.3 * data[y * w + x] + 0.7 * g;
                }
            }
        }
        let bytes: Vec<u8> = data.iter().map(|v| v.clamp(0.0, 255.0) as u8).collect();
        let view = ImageView::new(w, h, w, &bytes).unwrap();
        texture.extend(
            detector
                .detect(&view)
                .unwrap()
                .iter()
                .map(|d| (d.decision_margin, d.hamming)),
        );
        // Blocks at a tag-cell scale.
        let cell = [3usize, 5, 8, 12][k % 4];
        let cells: Vec<u8> = (0..(w / cell + 1) * (h / cell + 1))
            .map(|_| if rng.random::<bool>() { 230 } else { 25 })
            .collect();
        let bytes: Vec<u8> = (0..w * h)
            .map(|i| cells[(i / w / cell) * (w / cell + 1) + (i % w) / cell])
            .collect();
        let view = ImageView::new(w, h, w, &bytes).unwrap();
        blocks.extend(
            detector
                .detect(&view)
                .unwrap()
                .iter()
                .map(|d| (d.decision_margin, d.hamming)),
        );
    }
    (tp, texture, blocks)
}

fn summary(name: &str, v: &[Margin]) -> String {
    let mut m: Vec<f64> = v.iter().map(|x| x.0).collect();
    m.sort_by(f64::total_cmp);
    let q = |p: f64| {
        m.get(((m.len() as f64 - 1.0) * p) as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let h0 = v.iter().filter(|x| x.1 == 0).count();
    format!(
        "{name}: {} (hamming 0: {h0}), margin min {:.1} p10 {:.1} p50 {:.1} p90 {:.1} max {:.1}",
        v.len(),
        q(0.0),
        q(0.1),
        q(0.5),
        q(0.9),
        q(1.0)
    )
}

#[test]
#[ignore = "prints the decision margin distributions"]
fn print_tag16h5_margins() {
    let (tp, texture, blocks) = tag16h5_margins();
    println!("{}", summary("true", &tp));
    println!("{}", summary("texture", &texture));
    println!("{}", summary("blocks", &blocks));
}

/// The default `min_decision_margin` keeps every true tag16h5 tag and rejects every false
/// positive on textured images ([`tag16h5_margins`]); without it (0) they would become
/// landmarks.
#[test]
fn decision_margin_default_separates_tag16h5_tags_from_false_positives() {
    let (tp, texture, _) = tag16h5_margins();
    let min_tp = tp.iter().map(|m| m.0).fold(f64::INFINITY, f64::min);
    let max_fp = texture.iter().map(|m| m.0).fold(0.0, f64::max);
    println!("{}\n{}", summary("true", &tp), summary("texture", &texture));
    assert!(tp.len() >= 30, "{} true detections", tp.len());
    assert!(
        !texture.is_empty(),
        "the textured images must produce false positives"
    );
    let default = detector::DEFAULT_MIN_DECISION_MARGIN;
    assert!(
        max_fp < default,
        "false positive margin {max_fp} >= default {default}"
    );
    assert!(
        min_tp > default,
        "true tag margin {min_tp} <= default {default}"
    );
}

/// The observer skips low-margin detections (reported as `LowMargin`), so they never become
/// observations.
#[test]
fn low_margin_detections_are_skipped_by_the_observer() {
    let mut rig = pinhole_rig();
    rig.tag_sizes = TagSizes::uniform(0.16);
    let config = DetectorConfig {
        family: FamilyKind::Tag16h5,
        decimate: 1.0,
        ..Default::default()
    };
    let observer = TagObserver::new(config, rig).unwrap();
    assert_eq!(
        observer.min_decision_margin,
        detector::DEFAULT_MIN_DECISION_MARGIN
    );
    let det = Detection {
        family: FamilyKind::Tag16h5,
        id: 3,
        hamming: 0,
        decision_margin: detector::DEFAULT_MIN_DECISION_MARGIN - 1.0,
        centre_px: Point2::new(320.0, 240.0),
        corners_px: [
            Point2::new(300.0, 260.0),
            Point2::new(340.0, 260.0),
            Point2::new(340.0, 220.0),
            Point2::new(300.0, 220.0),
        ],
        homography: nalgebra::Matrix3::new(20.0, 0.0, 320.0, 0.0, -20.0, 240.0, 0.0, 0.0, 1.0),
    };
    let frame = observer
        .observations_from(0, crate::types::Stamp::default(), [det])
        .unwrap();
    assert!(frame.observations.is_empty());
    assert!(matches!(frame.skipped[0].1, SkipReason::LowMargin));
}
