//! The safe AprilTag detector over libapriltag.
//!
//! In: a validated [`ImageView`] (mono8). Out: [`Detection`]s with corners and centre in
//! **OpenCV's pixel convention** (the centre of pixel (x, y) is at (x, y)); libapriltag itself
//! puts pixel centres at +0.5, so 0.5 px is subtracted here, once, and the homography is
//! shifted to match.

use nalgebra::{Matrix3, Point2};
use serde::{Deserialize, Serialize};

use super::family::FamilyKind;
use super::ffi::{FfiError, RawDetection, RawDetector, RawParams};
use super::image::{ImageError, ImageView, MIN_IMAGE_SIDE_PX};

/// Default quad decimation: 2.0 halves the image for quad finding (corners are then refined on
/// the full image when `refine_edges` is on); the Spot experiments used 2.0.
pub const DEFAULT_DECIMATE: f64 = 2.0;
/// Default max corrected bits: 2, as in the Spot experiments (libapriltag's own default).
pub const DEFAULT_MAX_HAMMING: u32 = 2;
/// Default decode sharpening: libapriltag's default (0.25).
pub const DEFAULT_DECODE_SHARPENING: f64 = 0.25;
/// Default minimum decision margin: detections below it are skipped as likely false positives.
/// libapriltag's decision margin is the mean, over the data bits, of how far each bit's
/// sampled intensity lies from the black/white threshold (0..255 scale). Measured here
/// (`perception::tests::print_tag16h5_margins`, tag16h5, max hamming 2, decimate 1): 36 true
/// detections of tags rendered 1 to 4 m away with up to 1.5 px blur and 8 grey levels of noise
/// had margins 36.8 to 204 (p10 125); 107 false positives on textured images (smoothed noise,
/// overlapping rectangles) had 1.0 to 33.2 (p90 21). 35 lies between. On random black and
/// white squares at the tag's cell size (patterns that are tag-like by construction) false
/// positives reach 140 and no margin separates them; none of those, and none of the texture
/// ones, had hamming 0, while every true detection did: `max_hamming: 0` removes them for
/// tag16h5. Set the margin to 0 to keep everything (libapriltag's own behaviour).
pub const DEFAULT_MIN_DECISION_MARGIN: f64 = 35.0;
/// Default budget for libapriltag's decode table (see [`FamilyKind::decode_table_bytes`]):
/// 512 MB admits every family at max hamming 2 except tagStandard52h13 (6.3 GB), and
/// tag36h11 at 3 (1.24 GB) only with a larger budget.
pub const DEFAULT_DECODE_TABLE_BUDGET_BYTES: u64 = 512_000_000;
/// The largest thread count the field's type check accepts before the single-thread rule.
pub const MAX_THREADS: u32 = 64;

/// Why `threads` must be 1: measured here (`perception::detector::tests::stress_*`), 2-thread
/// detectors on 160x120 noise images crashed the process with SIGSEGV in 6 of 12 runs of 1500
/// detectors on this 2-core VM under load, and 1-thread ones in 0 of 6. libapriltag 3.3's
/// worker pool queues tasks without its lock (fixed upstream after 3.3,
/// AprilRobotics/apriltag#339) and its union-find is shared by the threads without
/// synchronisation (AprilRobotics/apriltag#387).
pub const SINGLE_THREAD_REASON: &str = "1: libapriltag 3.3 crashes with more than one thread per detector (run one detector per camera instead)";

/// Detector settings. Field names follow `apriltag_ros`/the `apriltag` command where they exist.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    /// Tag family to look for.
    pub family: FamilyKind,
    /// Quad decimation factor (>= 1). Larger is faster but loses small tags.
    pub decimate: f64,
    /// Gaussian blur sigma in pixels applied before quad finding (0 = none, negative sharpens).
    pub blur_sigma_px: f64,
    /// Refine quad edges on the full-resolution image (recommended with decimation).
    pub refine_edges: bool,
    /// Worker threads inside libapriltag: must be 1. With more, libapriltag 3.3's worker pool
    /// crashes (SIGSEGV) under load, see [`SINGLE_THREAD_REASON`]; run one detector per
    /// camera in parallel instead (what `brule run` does).
    pub threads: u32,
    /// Max corrected bits, 0..=3, and only as far as the decode table fits
    /// `decode_table_budget_bytes`.
    pub max_hamming: u32,
    /// Decode sharpening (libapriltag's `decode_sharpening`, >= 0).
    pub decode_sharpening: f64,
    /// Detections whose decision margin is below this do not become observations (0..=255;
    /// default [`DEFAULT_MIN_DECISION_MARGIN`]): [`super::TagObserver`] reports them as skipped
    /// (`LowMargin`); the detector itself returns every detection. Small families (tag16h5)
    /// otherwise report tags in noise and texture.
    pub min_decision_margin: f64,
    /// Most bytes libapriltag may allocate for the family's decode table (default
    /// [`DEFAULT_DECODE_TABLE_BUDGET_BYTES`]); a family and max hamming needing more are
    /// refused before anything is allocated.
    pub decode_table_budget_bytes: u64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            family: FamilyKind::Tag36h11,
            decimate: DEFAULT_DECIMATE,
            blur_sigma_px: 0.0,
            refine_edges: true,
            threads: 1,
            max_hamming: DEFAULT_MAX_HAMMING,
            decode_sharpening: DEFAULT_DECODE_SHARPENING,
            min_decision_margin: DEFAULT_MIN_DECISION_MARGIN,
            decode_table_budget_bytes: DEFAULT_DECODE_TABLE_BUDGET_BYTES,
        }
    }
}

impl DetectorConfig {
    /// The settings of the paper's Spot experiments (`apriltag_settings.yaml`):
    /// tagStandard41h12, decimate 2, max hamming 2, refine edges; 1 thread where they used 2
    /// (see [`SINGLE_THREAD_REASON`]).
    pub fn spot() -> Self {
        DetectorConfig {
            family: FamilyKind::TagStandard41h12,
            decimate: 2.0,
            threads: 1,
            max_hamming: 2,
            refine_edges: true,
            ..Default::default()
        }
    }

    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), DetectorError> {
        let bad = |field: &'static str, value: f64, expected: &'static str| {
            Err(DetectorError::InvalidConfig {
                field,
                value,
                expected,
            })
        };
        if !(self.decimate.is_finite() && self.decimate >= 1.0 && self.decimate <= 64.0) {
            return bad("decimate", self.decimate, "a finite number in [1, 64]");
        }
        if !(self.blur_sigma_px.is_finite() && self.blur_sigma_px.abs() <= 100.0) {
            return bad(
                "blur_sigma_px",
                self.blur_sigma_px,
                "a finite number in [-100, 100]",
            );
        }
        if self.threads != 1 {
            return bad("threads", f64::from(self.threads), SINGLE_THREAD_REASON);
        }
        if !(self.decode_sharpening.is_finite() && self.decode_sharpening >= 0.0) {
            return bad(
                "decode_sharpening",
                self.decode_sharpening,
                "a finite number >= 0",
            );
        }
        if !(self.min_decision_margin.is_finite()
            && (0.0..=255.0).contains(&self.min_decision_margin))
        {
            return bad(
                "min_decision_margin",
                self.min_decision_margin,
                "a finite number in [0, 255]",
            );
        }
        let needed = self.family.decode_table_bytes(self.max_hamming);
        if needed.is_none_or(|b| b > self.decode_table_budget_bytes) {
            let largest_fitting = (0..=3u32).rev().find(|&h| {
                self.family
                    .decode_table_bytes(h)
                    .is_some_and(|b| b <= self.decode_table_budget_bytes)
            });
            return Err(DetectorError::DecodeTableTooLarge {
                family: self.family,
                max_hamming: self.max_hamming,
                needed_bytes: needed,
                budget_bytes: self.decode_table_budget_bytes,
                largest_fitting,
            });
        }
        Ok(())
    }

    /// The smallest image side this configuration accepts: [`MIN_IMAGE_SIDE_PX`], also after
    /// decimation (libapriltag decimates to `floor(side / decimate)`).
    pub fn min_image_side_px(&self) -> usize {
        let d = self.decimate.max(1.0);
        ((MIN_IMAGE_SIDE_PX as f64) * d).ceil() as usize
    }
}

/// Errors of the detector.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectorError {
    /// A configuration field is out of range.
    #[error("detector config: `{field}` = {value} is invalid: expected {expected}")]
    InvalidConfig {
        field: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// The max hamming would make libapriltag allocate a decode table over the budget (or
    /// one it cannot size at all).
    #[error(
        "detector config: `max_hamming` {max_hamming} for {family} needs a {} decode table, over the budget of {} (`decode_table_budget_bytes`); {}",
        needed_bytes.map_or_else(|| "unsupported (libapriltag handles at most 3, and its table size must fit a C int)".to_string(), format_bytes),
        format_bytes(*budget_bytes),
        largest_fitting.map_or_else(|| "no max hamming fits: raise the budget".to_string(), |h| format!("use max_hamming <= {h} or raise the budget"))
    )]
    DecodeTableTooLarge {
        family: FamilyKind,
        max_hamming: u32,
        needed_bytes: Option<u64>,
        budget_bytes: u64,
        largest_fitting: Option<u32>,
    },
    /// The image was refused before reaching C.
    #[error("invalid image: {0}")]
    Image(#[from] ImageError),
    /// libapriltag failed.
    #[error("libapriltag: {0}")]
    Library(#[from] FfiError),
}

/// `bytes` as MB/GB (10^6, 10^9) for messages.
fn format_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.2} GB", b / 1e9)
    } else {
        format!("{:.1} MB", b / 1e6)
    }
}

/// One detected tag. Pixel coordinates use OpenCV's convention (pixel centres at integers).
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    /// The family the tag belongs to.
    pub family: FamilyKind,
    /// The tag id within its family.
    pub id: u32,
    /// Bits corrected to decode it (0 = exact match).
    pub hamming: u32,
    /// libapriltag's decision margin: mean contrast of the data bits against the threshold;
    /// low values (< ~30) suggest a false positive.
    pub decision_margin: f64,
    /// Tag centre in pixels.
    pub centre_px: Point2<f64>,
    /// Corners in pixels, in the order of tag coordinates (-1, +1), (+1, +1), (+1, -1),
    /// (-1, -1): for an upright tag seen from the front, bottom-left, bottom-right, top-right,
    /// top-left. This is the object-point order of OpenCV's `SOLVEPNP_IPPE_SQUARE`.
    pub corners_px: [Point2<f64>; 4],
    /// Homography from tag coordinates (x, y in [-1, 1], as in `corners_px`) to pixels.
    pub homography: Matrix3<f64>,
}

/// libapriltag's pixel centres are at +0.5 relative to OpenCV's.
const APRILTAG_PIXEL_OFFSET: f64 = 0.5;

impl Detection {
    fn from_raw(family: FamilyKind, r: &RawDetection) -> Option<Self> {
        let o = APRILTAG_PIXEL_OFFSET;
        let p = |xy: [f64; 2]| Point2::new(xy[0] - o, xy[1] - o);
        let h = Matrix3::from_row_slice(&r.homography);
        let shift = Matrix3::new(1.0, 0.0, -o, 0.0, 1.0, -o, 0.0, 0.0, 1.0);
        let finite = r
            .centre
            .iter()
            .chain(r.corners.iter().flatten())
            .all(|v| v.is_finite())
            && r.homography.iter().all(|v| v.is_finite());
        if !finite || r.id < 0 || r.hamming < 0 {
            return None;
        }
        Some(Detection {
            family,
            id: r.id as u32,
            hamming: r.hamming as u32,
            decision_margin: f64::from(r.decision_margin),
            centre_px: p(r.centre),
            corners_px: [
                p(r.corners[0]),
                p(r.corners[1]),
                p(r.corners[2]),
                p(r.corners[3]),
            ],
            homography: shift * h,
        })
    }

    /// The shortest side of the corner quadrilateral, in pixels (how large the tag appears).
    pub fn min_side_px(&self) -> f64 {
        (0..4)
            .map(|i| (self.corners_px[(i + 1) % 4] - self.corners_px[i]).norm())
            .fold(f64::INFINITY, f64::min)
    }
}

/// A libapriltag detector for one family, with its buffers reused across frames.
/// `Send` but not `Sync`: use one per thread (detection needs `&mut self`).
pub struct Detector {
    config: DetectorConfig,
    raw: RawDetector,
    raw_out: Vec<RawDetection>,
}

impl std::fmt::Debug for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Detector")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl Detector {
    /// Validates `config` and creates the detector (building the family's decode table).
    pub fn new(config: DetectorConfig) -> Result<Self, DetectorError> {
        config.validate()?;
        Self::build(config)
    }

    /// Creates the detector for an already validated `config`.
    fn build(config: DetectorConfig) -> Result<Self, DetectorError> {
        let mut raw = RawDetector::new(raw_params(&config))?;
        raw.add_family(config.family, config.max_hamming)?;
        Ok(Detector {
            config,
            raw,
            raw_out: Vec::new(),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &DetectorConfig {
        &self.config
    }

    /// Changes decimate, blur, refine edges, threads, sharpening or the margin without
    /// rebuilding the decode table. The family and max hamming cannot change (create a new detector for that).
    pub fn set_tuning(&mut self, config: DetectorConfig) -> Result<(), DetectorError> {
        config.validate()?;
        if config.family != self.config.family || config.max_hamming != self.config.max_hamming {
            return Err(DetectorError::InvalidConfig {
                field: "family/max_hamming",
                value: f64::from(config.max_hamming),
                expected: "the values the detector was created with",
            });
        }
        self.raw.set_params(raw_params(&config));
        self.config = config;
        Ok(())
    }

    /// Detects tags in `image`.
    pub fn detect(&mut self, image: &ImageView<'_>) -> Result<Vec<Detection>, DetectorError> {
        let mut out = Vec::new();
        self.detect_into(image, &mut out)?;
        Ok(out)
    }

    /// Detects tags in `image`, replacing the contents of `out` (so its allocation is reused).
    pub fn detect_into(
        &mut self,
        image: &ImageView<'_>,
        out: &mut Vec<Detection>,
    ) -> Result<(), DetectorError> {
        out.clear();
        let min_side = self.config.min_image_side_px();
        if image.width() < min_side || image.height() < min_side {
            return Err(ImageError::TooSmall {
                width: image.width(),
                height: image.height(),
                min_side,
            }
            .into());
        }
        self.raw_out.clear();
        self.raw.detect(image, &mut self.raw_out)?;
        let family = self.config.family;
        out.extend(
            self.raw_out
                .iter()
                .filter_map(|r| Detection::from_raw(family, r)),
        );
        Ok(())
    }
}

fn raw_params(c: &DetectorConfig) -> RawParams {
    RawParams {
        nthreads: c.threads as i32,
        quad_decimate: c.decimate as f32,
        quad_sigma: c.blur_sigma_px as f32,
        refine_edges: c.refine_edges,
        decode_sharpening: c.decode_sharpening,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn env_or(name: &str, default: usize) -> usize {
        std::env::var(name)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    }

    /// `iters` fresh detectors with `threads` threads (bypassing the single-thread rule), each
    /// on one 160x120 random binary image. With 2 threads libapriltag 3.3 crashes the process
    /// (SIGSEGV) in about half of the runs of 1500 on a loaded 2-core machine.
    fn fresh_detectors(threads: u32, iters: usize) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (w, h) = (160, 120);
        let config = DetectorConfig {
            decimate: 1.0,
            threads,
            ..Default::default()
        };
        for _ in 0..iters {
            let data: Vec<u8> = (0..w * h)
                .map(|_| if rng.random::<bool>() { 255 } else { 0 })
                .collect();
            let mut d = Detector::build(config.clone()).unwrap();
            let view = ImageView::new(w, h, w, &data).unwrap();
            d.detect(&view).unwrap();
        }
    }

    #[test]
    fn more_than_one_thread_is_refused_with_the_reason() {
        for threads in [0, 2, 8] {
            let e = Detector::new(DetectorConfig {
                threads,
                ..Default::default()
            })
            .unwrap_err();
            assert!(
                matches!(
                    e,
                    DetectorError::InvalidConfig {
                        field: "threads",
                        ..
                    }
                ),
                "{e}"
            );
            assert!(e.to_string().contains("libapriltag 3.3"), "{e}");
        }
        let mut d = Detector::new(DetectorConfig::spot()).unwrap();
        let e = d
            .set_tuning(DetectorConfig {
                threads: 2,
                ..DetectorConfig::spot()
            })
            .unwrap_err();
        assert!(e.to_string().contains("threads"), "{e}");
        fresh_detectors(1, 3);
    }

    #[test]
    fn decode_tables_over_the_budget_are_refused_before_allocating() {
        // 6.3 GB: refused under the default budget, naming the sizes and what would fit.
        let e = Detector::new(DetectorConfig {
            family: FamilyKind::TagStandard52h13,
            max_hamming: 2,
            ..Default::default()
        })
        .unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, DetectorError::DecodeTableTooLarge { .. })
                && msg.contains("6.33 GB")
                && msg.contains("max_hamming <= 1"),
            "{msg}"
        );
        let t36 = DetectorConfig {
            max_hamming: 3,
            ..Default::default()
        };
        assert!(t36.validate().is_err());
        // With a budget that covers it, the same config validates (not built: 1.24 GB).
        assert!(
            DetectorConfig {
                decode_table_budget_bytes: 2_000_000_000,
                ..t36
            }
            .validate()
            .is_ok()
        );
        // Unsupported whatever the budget.
        let e = DetectorConfig {
            family: FamilyKind::TagStandard52h13,
            max_hamming: 3,
            decode_table_budget_bytes: u64::MAX,
            ..Default::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("unsupported"), "{e}");
        // The shipped defaults and the Spot settings fit.
        Detector::new(DetectorConfig::spot()).unwrap();
    }

    #[test]
    fn min_decision_margin_is_range_checked() {
        for bad in [-1.0, 256.0, f64::NAN] {
            let e = DetectorConfig {
                min_decision_margin: bad,
                ..Default::default()
            }
            .validate()
            .unwrap_err();
            assert!(e.to_string().contains("min_decision_margin"), "{e}");
        }
    }

    /// Stress (minutes): `BRULE_STRESS_THREADS=2 BRULE_STRESS_ITERS=1500 cargo test --lib
    /// perception::detector::tests::stress -- --ignored`; repeat a few times, and compare with
    /// `BRULE_STRESS_THREADS=1`.
    #[test]
    #[ignore = "stress test of libapriltag's worker pool; minutes, may crash the process"]
    fn stress_fresh_detectors() {
        let threads = u32::try_from(env_or("BRULE_STRESS_THREADS", 2)).unwrap_or(2);
        fresh_detectors(threads, env_or("BRULE_STRESS_ITERS", 1500));
    }
}
