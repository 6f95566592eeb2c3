//! Calibration and rig files.
//!
//! - Camera calibrations in the ROS `camera_calibration_parsers` YAML (what ROS calibration
//!   tools write and `camera_info` carries: `image_width`, `image_height`, `camera_name`,
//!   `camera_matrix`, `distortion_model`, `distortion_coefficients`, `rectification_matrix`,
//!   `projection_matrix`), or in OpenCV `FileStorage` YAML (`%YAML:1.0`, `!!opencv-matrix`,
//!   keys `image_width`, `image_height`, `camera_matrix`, `distortion_coefficients`, optional
//!   `distortion_model`), read with OpenCV itself.
//! - Rig files (brule's own): the cameras with their calibration file and mounting, the tag
//!   sizes and the measurement noise model. See `calib/spot-rig.yaml` for a documented example.
//!
//! The intrinsics K and distortion D apply to the raw (distorted) image, which is what the
//! detector should see; `rectification_matrix` and `projection_matrix` are checked but not
//! used. For an already rectified image, give a calibration with zero distortion.
//!
//! Every error names the file and the key ([`ConfigError`]).

use std::path::{Path, PathBuf};

use opencv::core::{
    FileNode, FileStorage, FileStorage_FORMAT_YAML, FileStorage_MEMORY, FileStorage_READ, Mat,
};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use super::camera::{CameraModel, Distortion, ModelError, Pinhole};
use super::pose::MeasurementNoise;
use super::rig::{CameraRig, RigCamera, mount_from_xyz_rpy};
use super::tags::TagSizes;
use crate::config::{ConfigError, parse_yaml, require_finite};

/// Calibration errors are configuration errors: they name the file and the key.
pub type CalibError = ConfigError;

/// A matrix as ROS writes it: `{rows, cols, data}` in row-major order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosMatrix {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Row-major values.
    pub data: Vec<f64>,
}

/// The ROS camera calibration YAML.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosCalibration {
    /// Image width, pixels.
    pub image_width: u32,
    /// Image height, pixels.
    pub image_height: u32,
    /// Camera name.
    #[serde(default)]
    pub camera_name: Option<String>,
    /// K, 3x3.
    pub camera_matrix: RosMatrix,
    /// `plumb_bob`, `rational_polynomial` or `equidistant`.
    pub distortion_model: String,
    /// D, 1xN (5, 8 or 4 values for the three models).
    pub distortion_coefficients: RosMatrix,
    /// R, 3x3 (stereo rectification; checked, not used).
    #[serde(default)]
    pub rectification_matrix: Option<RosMatrix>,
    /// P, 3x4 (checked, not used).
    #[serde(default)]
    pub projection_matrix: Option<RosMatrix>,
}

fn check_matrix(
    file: &Path,
    key: &str,
    m: &RosMatrix,
    rows: usize,
    cols: usize,
) -> Result<(), ConfigError> {
    if m.rows != rows || m.cols != cols || m.rows.checked_mul(m.cols) != Some(m.data.len()) {
        return Err(ConfigError::invalid(
            file,
            key,
            format!(
                "expected a {rows}x{cols} matrix with {} values, got rows: {}, cols: {} and {} values",
                rows * cols,
                m.rows,
                m.cols,
                m.data.len()
            ),
        ));
    }
    for (i, v) in m.data.iter().enumerate() {
        require_finite(file, &format!("{key}.data[{i}]"), *v)?;
    }
    Ok(())
}

/// Builds the distortion of `model` from `coeffs`, naming `model_key`/`coeffs_key` on error.
fn distortion_from(
    file: &Path,
    model_key: &str,
    model: &str,
    coeffs_key: &str,
    coeffs: &[f64],
) -> Result<Distortion, ConfigError> {
    let wrong = |expected: &str| {
        ConfigError::invalid(
            file,
            coeffs_key,
            format!(
                "distortion model `{model}` needs {expected} coefficients, got {}",
                coeffs.len()
            ),
        )
    };
    for (i, v) in coeffs.iter().enumerate() {
        require_finite(file, &format!("{coeffs_key}[{i}]"), *v)?;
    }
    match model {
        "plumb_bob" | "radtan" => match coeffs {
            [k1, k2, p1, p2] => Ok(Distortion::PlumbBob([*k1, *k2, *p1, *p2, 0.0])),
            [k1, k2, p1, p2, k3] => Ok(Distortion::PlumbBob([*k1, *k2, *p1, *p2, *k3])),
            [] => Ok(Distortion::None),
            _ => Err(wrong("5 (or 4)")),
        },
        "rational_polynomial" => match coeffs {
            [a, b, c, d, e, f, g, h] => Ok(Distortion::RationalPolynomial([
                *a, *b, *c, *d, *e, *f, *g, *h,
            ])),
            _ => Err(wrong("8")),
        },
        "equidistant" | "fisheye" => match coeffs {
            [a, b, c, d] => Ok(Distortion::Equidistant([*a, *b, *c, *d])),
            _ => Err(wrong("4")),
        },
        other => Err(ConfigError::invalid(
            file,
            model_key,
            format!(
                "unknown distortion model `{other}` (known: plumb_bob, rational_polynomial, equidistant)"
            ),
        )),
    }
}

/// Where a calibration's camera matrix and distortion were read: the file and their keys, so
/// that an error names the one that is wrong.
#[derive(Clone, Copy)]
struct CalibKeys<'a> {
    file: &'a Path,
    k_key: &'a str,
    d_key: &'a str,
}

/// Checks K and builds the model, naming the camera matrix's key (or the distortion's, for a
/// distortion that cannot be inverted or folds back) on error.
fn model_from(
    keys: CalibKeys<'_>,
    name: String,
    width: u32,
    height: u32,
    k: &[f64],
    distortion: Distortion,
) -> Result<CameraModel, ConfigError> {
    let CalibKeys { file, k_key, d_key } = keys;
    let [fx, skew, cx, z1, fy, cy, z2, z3, one] = k else {
        return Err(ConfigError::invalid(file, k_key, "expected 9 values"));
    };
    if *fx == 0.0 {
        return Err(ConfigError::invalid(
            file,
            format!("{k_key}.data[0]"),
            "fx = K[0] is 0: the camera is uncalibrated",
        ));
    }
    if *fy == 0.0 {
        return Err(ConfigError::invalid(
            file,
            format!("{k_key}.data[4]"),
            "fy = K[4] is 0: the camera is uncalibrated",
        ));
    }
    if *z1 != 0.0 || *z2 != 0.0 || *z3 != 0.0 || *one != 1.0 {
        return Err(ConfigError::invalid(
            file,
            k_key,
            "K must have the form [fx s cx; 0 fy cy; 0 0 1]",
        ));
    }
    if width == 0 || height == 0 {
        return Err(ConfigError::invalid(
            file,
            "image_width/image_height",
            "image size must be positive",
        ));
    }
    check_focal_and_centre(
        file,
        k_key,
        [*fx, *fy, *cx, *cy],
        [0, 4, 2, 5],
        width,
        height,
    )?;
    let mut model = CameraModel::try_new(
        name,
        width,
        height,
        Pinhole {
            fx: *fx,
            fy: *fy,
            cx: *cx,
            cy: *cy,
        },
        distortion,
    )
    .map_err(|e| {
        let key = match e {
            ModelError::NotInvertible { .. } | ModelError::FoldsBack { .. } => d_key,
            _ => k_key,
        };
        ConfigError::invalid(file, key, format!("camera model not usable: {e}"))
    })?;
    model.skew = *skew;
    Ok(model)
}

/// Largest image side accepted, pixels: well past any camera's (a 100-megapixel sensor is
/// about 12,000 px wide), and small enough that a side's square stays exact in f64.
pub const MAX_IMAGE_SIDE_PX: u32 = 100_000;

/// The one rule for the intrinsics in K or in the left 3x3 of P, wherever they come from:
/// focal lengths `[fx, fy, ..]` more than 0 (a negative one mirrors the image) and the
/// principal point `[.., cx, cy]` inside the image, [0, width] x [0, height] px (it is where
/// the optical axis meets the sensor; outside, it is a sign or a unit mistake). `at` gives
/// each value's index in `key.data` for the error.
fn check_focal_and_centre(
    file: &Path,
    key: &str,
    values: [f64; 4],
    at: [usize; 4],
    width: u32,
    height: u32,
) -> Result<(), ConfigError> {
    let names = ["fx", "fy", "cx", "cy"];
    for (i, v) in values.iter().enumerate() {
        let field = format!("{key}.data[{}]", at[i]);
        let ok = match i {
            0 | 1 => v.is_finite() && *v > 0.0,
            2 => (0.0..=f64::from(width)).contains(v),
            _ => (0.0..=f64::from(height)).contains(v),
        };
        if !ok {
            let want = match i {
                0 | 1 => "more than 0".to_string(),
                2 => format!("in [0, {width}] (the image width)"),
                _ => format!("in [0, {height}] (the image height)"),
            };
            return Err(ConfigError::invalid(
                file,
                field,
                format!("{} must be {want}, got {v}", names[i]),
            ));
        }
    }
    Ok(())
}

/// R, the stereo rectification, must be a rotation: orthonormal to within 1e-3 (what six
/// printed decimals keep) with determinant +1. A matrix of -1s is not one.
fn check_rotation(file: &Path, key: &str, r: &[f64]) -> Result<(), ConfigError> {
    let m = nalgebra::Matrix3::from_row_slice(r);
    let off = (m * m.transpose() - nalgebra::Matrix3::identity())
        .abs()
        .max();
    let det = m.determinant();
    if off.is_finite() && off <= 1e-3 && (det - 1.0).abs() <= 1e-3 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            file,
            format!("{key}.data"),
            format!(
                "must be a rotation (R R^T = I, det R = 1), got |R R^T - I| = {off:.3e}, \
                 det R = {det:.6}"
            ),
        ))
    }
}

/// P, the projection of the rectified image, `[fx' s cx' Tx; 0 fy' cy' Ty; 0 0 1 0]`: its
/// intrinsics by [`check_focal_and_centre`] and the fixed entries as written there.
fn check_projection(
    file: &Path,
    key: &str,
    p: &[f64],
    width: u32,
    height: u32,
) -> Result<(), ConfigError> {
    check_focal_and_centre(
        file,
        key,
        [p[0], p[5], p[2], p[6]],
        [0, 5, 2, 6],
        width,
        height,
    )?;
    for (i, want) in [(4, 0.0), (8, 0.0), (9, 0.0), (10, 1.0), (11, 0.0)] {
        if p[i] != want {
            return Err(ConfigError::invalid(
                file,
                format!("{key}.data[{i}]"),
                format!(
                    "must be {want} (P has the form [fx' s cx' Tx; 0 fy' cy' Ty; 0 0 1 0]), got {}",
                    p[i]
                ),
            ));
        }
    }
    Ok(())
}

fn check_image_side(file: &Path, key: &str, v: u32) -> Result<(), ConfigError> {
    if (1..=MAX_IMAGE_SIDE_PX).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            file,
            key,
            format!("must be a number of pixels in 1..={MAX_IMAGE_SIDE_PX}, got {v}"),
        ))
    }
}

impl RosCalibration {
    /// Validates and converts to a camera model; `file` is named in errors.
    pub fn to_model(&self, file: &Path) -> Result<CameraModel, ConfigError> {
        check_matrix(file, "camera_matrix", &self.camera_matrix, 3, 3)?;
        let d = &self.distortion_coefficients;
        // Computed without overflow: 2^63 x 2 with no data is a mismatch, not a wrap to 0.
        if d.rows.checked_mul(d.cols) != Some(d.data.len()) {
            return Err(ConfigError::invalid(
                file,
                "distortion_coefficients",
                format!(
                    "rows x cols = {}x{} but {} values",
                    d.rows,
                    d.cols,
                    d.data.len()
                ),
            ));
        }
        if d.rows > 1 && d.cols > 1 {
            return Err(ConfigError::invalid(
                file,
                "distortion_coefficients",
                format!("expected a 1xN or Nx1 matrix, got {}x{}", d.rows, d.cols),
            ));
        }
        check_image_side(file, "image_width", self.image_width)?;
        check_image_side(file, "image_height", self.image_height)?;
        if let Some(r) = &self.rectification_matrix {
            check_matrix(file, "rectification_matrix", r, 3, 3)?;
            check_rotation(file, "rectification_matrix", &r.data)?;
        }
        if let Some(p) = &self.projection_matrix {
            check_matrix(file, "projection_matrix", p, 3, 4)?;
            check_projection(
                file,
                "projection_matrix",
                &p.data,
                self.image_width,
                self.image_height,
            )?;
        }
        let distortion = distortion_from(
            file,
            "distortion_model",
            &self.distortion_model,
            "distortion_coefficients.data",
            &d.data,
        )?;
        let name = self
            .camera_name
            .clone()
            .unwrap_or_else(|| default_name(file));
        let keys = CalibKeys {
            file,
            k_key: "camera_matrix",
            d_key: "distortion_coefficients.data",
        };
        model_from(
            keys,
            name,
            self.image_width,
            self.image_height,
            &self.camera_matrix.data,
            distortion,
        )
    }

    /// The ROS calibration of a model (R = I, P = [K | 0] for a monocular camera).
    pub fn from_model(model: &CameraModel) -> Self {
        let k = model.k();
        let kd: Vec<f64> = (0..3)
            .flat_map(|r| (0..3).map(move |c| k[(r, c)]))
            .collect();
        let coeffs = match model.distortion {
            Distortion::None => vec![0.0; 5],
            _ => model.distortion.coefficients(),
        };
        let mut p = Vec::new();
        for r in 0..3 {
            for c in 0..3 {
                p.push(k[(r, c)]);
            }
            p.push(0.0);
        }
        RosCalibration {
            image_width: model.width,
            image_height: model.height,
            camera_name: Some(model.name.clone()),
            camera_matrix: RosMatrix {
                rows: 3,
                cols: 3,
                data: kd,
            },
            distortion_model: model.distortion.model_name().to_string(),
            distortion_coefficients: RosMatrix {
                rows: 1,
                cols: coeffs.len(),
                data: coeffs,
            },
            rectification_matrix: Some(RosMatrix {
                rows: 3,
                cols: 3,
                data: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            }),
            projection_matrix: Some(RosMatrix {
                rows: 3,
                cols: 4,
                data: p,
            }),
        }
    }
}

/// Writes `model` as a ROS calibration YAML file.
pub fn write_ros_calibration(model: &CameraModel, path: &Path) -> Result<(), ConfigError> {
    let cal = RosCalibration::from_model(model);
    let text = serde_saphyr::to_string(&cal).map_err(|e| ConfigError::Parse {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    std::fs::write(path, text).map_err(|source| ConfigError::Io {
        file: path.to_path_buf(),
        source,
    })
}

fn default_name(file: &Path) -> String {
    file.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "camera".to_string())
}

/// True if the text looks like OpenCV FileStorage YAML rather than ROS YAML.
fn is_opencv_yaml(text: &str) -> bool {
    text.trim_start().starts_with("%YAML:1.0") || text.contains("!!opencv-matrix")
}

/// Largest calibration or rig file read, bytes (a calibration is about 1 kB).
pub const MAX_CALIBRATION_FILE_BYTES: u64 = 1 << 20;

/// Deepest nesting of maps, sequences and flow collections accepted in an OpenCV YAML file
/// before OpenCV sees it (a calibration needs 3: top-level map, matrix map, data list).
/// libopencv's YAML parser recurses once per level and overflows its stack (SIGABRT) on files
/// nested a few thousand deep; this check is what keeps such a file from reaching it.
pub const MAX_OPENCV_YAML_DEPTH: usize = 16;

/// Reads a text file of at most [`MAX_CALIBRATION_FILE_BYTES`] (so `/dev/zero` or a huge file
/// is an error, not an allocation), naming `path` in errors.
pub(crate) fn read_capped_text(path: &Path) -> Result<String, ConfigError> {
    crate::config::read_text_capped(path, MAX_CALIBRATION_FILE_BYTES)
}

/// Checks the structure of an OpenCV YAML text before OpenCV parses it: size, no NUL byte, and
/// nesting at most [`MAX_OPENCV_YAML_DEPTH`] (block indentation levels, `- ` sequence markers
/// and `[`/`{` flow collections, outside quotes and comments, all counted). Conservative: it
/// may overcount the depth of odd but valid YAML, never undercount.
pub fn check_opencv_yaml_structure(text: &str, file: &Path) -> Result<(), ConfigError> {
    let err = |line: usize, message: String| ConfigError::Parse {
        file: file.to_path_buf(),
        message: format!("line {line}: {message}"),
    };
    if text.len() as u64 > MAX_CALIBRATION_FILE_BYTES {
        return Err(ConfigError::Parse {
            file: file.to_path_buf(),
            message: format!("larger than {MAX_CALIBRATION_FILE_BYTES} bytes"),
        });
    }
    let mut indents: Vec<usize> = Vec::new();
    let mut flow = 0usize;
    let mut quote: Option<char> = None;
    for (i, line) in text.lines().enumerate() {
        let lineno = i + 1;
        if line.contains('\0') {
            return Err(err(lineno, "NUL byte".into()));
        }
        let rest = line.trim_start_matches([' ', '\t']);
        let indent = line.len() - rest.len();
        if quote.is_none() && (rest.is_empty() || rest.starts_with('#')) {
            continue;
        }
        let mut depth_here = indents.len();
        let mut body = rest;
        if flow == 0 && quote.is_none() {
            while indents.last().is_some_and(|&top| top >= indent) {
                indents.pop();
            }
            indents.push(indent);
            depth_here = indents.len();
            // Each leading `- ` opens a sequence level on this line.
            while let Some(t) = body.strip_prefix('-') {
                if t.is_empty() || t.starts_with([' ', '\t']) {
                    depth_here += 1;
                    body = t.trim_start_matches([' ', '\t']);
                } else {
                    break;
                }
            }
        }
        let check_depth = |depth: usize| {
            if depth > MAX_OPENCV_YAML_DEPTH {
                Err(err(
                    lineno,
                    format!(
                        "nested deeper than {MAX_OPENCV_YAML_DEPTH} levels (a calibration needs 3); refused before OpenCV parses it"
                    ),
                ))
            } else {
                Ok(())
            }
        };
        check_depth(depth_here + flow)?;
        let mut prev = ' ';
        let mut escaped = false;
        for c in body.chars() {
            match quote {
                Some(q) => {
                    if escaped {
                        escaped = false;
                    } else if c == '\\' && q == '"' {
                        escaped = true;
                    } else if c == q {
                        quote = None;
                    }
                }
                None => match c {
                    '"' | '\'' => quote = Some(c),
                    '#' if prev == ' ' || prev == '\t' => break,
                    '[' | '{' => {
                        flow += 1;
                        check_depth(depth_here + flow)?;
                    }
                    ']' | '}' => flow = flow.saturating_sub(1),
                    _ => {}
                },
            }
            prev = c;
        }
    }
    Ok(())
}

/// Largest `rows`/`cols` of an `!!opencv-matrix` accepted (OpenCV allocates rows x cols before
/// it reads the data; a calibration matrix is at most 3x4, a distortion vector 1x14).
pub const MAX_OPENCV_MATRIX_SIDE: u32 = 64;

/// Checks that an OpenCV YAML text uses only the constructs of a calibration file, which is
/// all OpenCV is then asked to parse: an optional `%YAML:1.0` first line and one `---`,
/// comments, and top-level `key: value` lines whose value is a scalar (number, plain word or
/// quoted string), a flow list of scalars `[ a, b, ... ]` (which may continue over lines), or
/// `!!opencv-matrix` followed by indented `rows`, `cols`, `dt` and `data` lines. No control
/// characters. libopencv 4.6's YAML parser loops forever on some malformed files (fuzzing
/// found a 29-byte one with block sequences) and aborts on deep nesting; this grammar admits
/// neither.
pub fn check_opencv_calibration_grammar(text: &str, file: &Path) -> Result<(), ConfigError> {
    let err = |line: usize, message: String| ConfigError::Parse {
        file: file.to_path_buf(),
        message: format!(
            "line {line}: {message} (brule reads OpenCV calibration files of the form `key: value` and `key: !!opencv-matrix` with rows, cols, dt and data)"
        ),
    };
    let is_key = |k: &str| {
        let mut c = k.chars();
        c.next()
            .is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
            && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
    };
    let scalar_ok = |v: &str| -> bool {
        let v = v.trim();
        if v.is_empty() {
            return false;
        }
        if let Some(inner) = v.strip_prefix('"') {
            return inner.strip_suffix('"').is_some_and(|i| !i.contains('"'));
        }
        if let Some(inner) = v.strip_prefix('\'') {
            return inner.strip_suffix('\'').is_some_and(|i| !i.contains('\''));
        }
        !v.starts_with([
            '[', ']', '{', '}', '&', '*', '!', '|', '>', '%', '@', '`', '-', '?', ',',
        ]) || v.parse::<f64>().is_ok()
    };
    let scalar_ok =
        |v: &str| scalar_ok(v) && !v.contains(": ") && !v.contains(['{', '}', '[', ']']);
    // Inside `[ ... ]`: comma-separated scalars (empty items allowed only at a line end).
    let list_items_ok = |items: &str| {
        items.split(',').enumerate().all(|(i, item)| {
            let t = item.trim();
            (t.is_empty() && (i > 0 || items.trim().is_empty())) || scalar_ok(t)
        })
    };
    #[derive(PartialEq)]
    enum State {
        Top,
        Matrix,
        List { then_matrix: bool },
    }
    let mut state = State::Top;
    let mut seen_key = false;
    let mut seen_doc_start = false;
    for (i, raw_line) in text.lines().enumerate() {
        let lineno = i + 1;
        let line = raw_line.strip_suffix('\r').unwrap_or(raw_line);
        if let Some(c) = line.chars().find(|c| c.is_control() && *c != '\t') {
            return Err(err(lineno, format!("control character U+{:04X}", c as u32)));
        }
        // Drop a comment (a `#` at the start or after whitespace, outside quotes).
        let mut quote = None;
        let mut prev = ' ';
        let mut cut = line.len();
        for (at, c) in line.char_indices() {
            match quote {
                Some(q) if c == q => quote = None,
                Some(_) => {}
                None if c == '"' || c == '\'' => quote = Some(c),
                None if c == '#' && (prev == ' ' || prev == '\t') => {
                    cut = at;
                    break;
                }
                None => {}
            }
            prev = c;
        }
        let content = line[..cut].trim_end();
        if content.trim().is_empty() {
            continue;
        }
        if let State::List { then_matrix } = state {
            let (items, closed) = match content.split_once(']') {
                Some((items, rest)) if rest.trim().is_empty() => (items, true),
                Some(_) => return Err(err(lineno, "text after `]`".into())),
                None => (content, false),
            };
            if !list_items_ok(items) {
                return Err(err(lineno, "a list may hold only numbers or words".into()));
            }
            if closed {
                state = if then_matrix {
                    State::Matrix
                } else {
                    State::Top
                };
            }
            continue;
        }
        if i == 0 && (content == "%YAML:1.0" || content == "%YAML 1.0") {
            continue;
        }
        if content == "---" {
            if seen_key || seen_doc_start {
                return Err(err(lineno, "a second document (`---`)".into()));
            }
            seen_doc_start = true;
            continue;
        }
        let indented = content.starts_with([' ', '\t']);
        let Some((key, value)) = content.trim_start().split_once(':') else {
            return Err(err(
                lineno,
                format!("expected `key: value`, found `{}`", content.trim()),
            ));
        };
        let (key, value) = (key.trim_end(), value.trim());
        if !is_key(key) {
            return Err(err(lineno, format!("`{key}` is not a plain key")));
        }
        seen_key = true;
        if indented {
            if state != State::Matrix {
                return Err(err(
                    lineno,
                    "an indented key outside an `!!opencv-matrix`".into(),
                ));
            }
            match key {
                "rows" | "cols" => match value.parse::<u32>() {
                    Ok(n) if n <= MAX_OPENCV_MATRIX_SIDE => {}
                    _ => {
                        return Err(err(
                            lineno,
                            format!(
                                "`{key}` must be an integer in 0..={MAX_OPENCV_MATRIX_SIDE}, got `{value}`"
                            ),
                        ));
                    }
                },
                "dt" => {
                    if !(1..=4).contains(&value.len())
                        || !value.chars().all(|c| c.is_ascii_alphanumeric())
                    {
                        return Err(err(
                            lineno,
                            format!("`dt` must be a type letter, got `{value}`"),
                        ));
                    }
                }
                "data" => {
                    let Some(rest) = value.strip_prefix('[') else {
                        return Err(err(lineno, "`data` must be a list `[ ... ]`".into()));
                    };
                    match rest.split_once(']') {
                        Some((items, tail)) if tail.trim().is_empty() => {
                            if !list_items_ok(items) {
                                return Err(err(lineno, "`data` may hold only numbers".into()));
                            }
                        }
                        Some(_) => return Err(err(lineno, "text after `]`".into())),
                        None => {
                            if !list_items_ok(rest) {
                                return Err(err(lineno, "`data` may hold only numbers".into()));
                            }
                            state = State::List { then_matrix: true };
                        }
                    }
                }
                other => {
                    return Err(err(lineno, format!("unknown matrix field `{other}`")));
                }
            }
            continue;
        }
        state = State::Top;
        if value == "!!opencv-matrix" {
            state = State::Matrix;
        } else if let Some(rest) = value.strip_prefix('[') {
            match rest.split_once(']') {
                Some((items, tail)) if tail.trim().is_empty() => {
                    if !list_items_ok(items) {
                        return Err(err(
                            lineno,
                            format!("`{key}` may hold only numbers or words"),
                        ));
                    }
                }
                Some(_) => return Err(err(lineno, "text after `]`".into())),
                None => {
                    if !list_items_ok(rest) {
                        return Err(err(
                            lineno,
                            format!("`{key}` may hold only numbers or words"),
                        ));
                    }
                    state = State::List { then_matrix: false };
                }
            }
        } else if !scalar_ok(value) {
            return Err(err(
                lineno,
                format!("the value of `{key}` must be a number, a word or a quoted string"),
            ));
        }
    }
    if matches!(state, State::List { .. }) {
        return Err(ConfigError::Parse {
            file: file.to_path_buf(),
            message: "a list `[` is not closed by `]`".into(),
        });
    }
    Ok(())
}

/// Loads a camera calibration (ROS or OpenCV YAML, detected from the content). Files over
/// [`MAX_CALIBRATION_FILE_BYTES`] are refused.
pub fn load_calibration(path: &Path) -> Result<CameraModel, ConfigError> {
    let text = read_capped_text(path)?;
    parse_calibration(&text, path)
}

/// [`load_calibration`] on text already read; `file` names it in errors (and gives the
/// camera its default name).
pub fn parse_calibration(text: &str, file: &Path) -> Result<CameraModel, ConfigError> {
    if is_opencv_yaml(text) {
        parse_opencv_calibration(text, file)
    } else {
        let cal: RosCalibration = parse_yaml(text, file)?;
        cal.to_model(file)
    }
}

fn cv_err(file: &Path, key: &str, e: opencv::Error) -> ConfigError {
    ConfigError::invalid(file, key, format!("OpenCV: {}", e.message))
}

fn node(fs: &FileStorage, file: &Path, key: &str) -> Result<FileNode, ConfigError> {
    let n = fs.get(key).map_err(|e| cv_err(file, key, e))?;
    if n.empty().map_err(|e| cv_err(file, key, e))? {
        return Err(ConfigError::invalid(file, key, "missing"));
    }
    Ok(n)
}

fn node_matrix(
    fs: &FileStorage,
    file: &Path,
    key: &str,
) -> Result<(usize, usize, Vec<f64>), ConfigError> {
    let n = node(fs, file, key)?;
    let m = n.mat().map_err(|e| cv_err(file, key, e))?;
    let mut m64 = Mat::default();
    m.convert_to_def(&mut m64, opencv::core::CV_64F)
        .map_err(|e| cv_err(file, key, e))?;
    let (rows, cols) = (m64.rows().max(0) as usize, m64.cols().max(0) as usize);
    let m64 = if m64.is_continuous() {
        m64
    } else {
        m64.try_clone().map_err(|e| cv_err(file, key, e))?
    };
    let data = m64
        .data_typed::<f64>()
        .map_err(|e| cv_err(file, key, e))?
        .to_vec();
    Ok((rows, cols, data))
}

/// An image side: OpenCV converts a word (`image_width: wide`) to some number without
/// complaint, so the node's type is checked first and the error stays on this key instead of
/// surfacing later as an impossible distortion.
fn node_int(fs: &FileStorage, file: &Path, key: &str) -> Result<u32, ConfigError> {
    let n = node(fs, file, key)?;
    if !n.is_int().map_err(|e| cv_err(file, key, e))? {
        let shown = n.to_string().unwrap_or_default();
        return Err(ConfigError::invalid(
            file,
            key,
            format!("must be an integer number of pixels, got `{shown}`"),
        ));
    }
    let v = n.to_i32().map_err(|e| cv_err(file, key, e))?;
    let v = u32::try_from(v)
        .map_err(|_| ConfigError::invalid(file, key, format!("must be positive, got {v}")))?;
    check_image_side(file, key, v)?;
    Ok(v)
}

/// Loads an OpenCV FileStorage YAML calibration (size-capped, structure-checked).
pub fn load_opencv_calibration(path: &Path) -> Result<CameraModel, ConfigError> {
    let text = read_capped_text(path)?;
    parse_opencv_calibration(&text, path)
}

/// Parses an OpenCV FileStorage YAML calibration from text: the structure is checked in Rust
/// first ([`check_opencv_yaml_structure`], [`check_opencv_calibration_grammar`]), then OpenCV reads the same bytes from memory as
/// YAML (never as XML or JSON, whatever the content). `path` names the file in errors.
///
/// `distortion_model` may be omitted only where the coefficient count says which model it is:
/// 5 (plumb_bob), 8, 12 or 14 (rational_polynomial), or none. Four coefficients are either
/// plumb_bob (k1, k2, p1, p2) or fisheye (k1..k4), which differ by 8-23 % in range on a wide
/// lens: that is an error naming `distortion_model`.
pub fn parse_opencv_calibration(text: &str, path: &Path) -> Result<CameraModel, ConfigError> {
    check_opencv_yaml_structure(text, path)?;
    check_opencv_calibration_grammar(text, path)?;
    let fs = FileStorage::new(
        text,
        FileStorage_READ | FileStorage_MEMORY | FileStorage_FORMAT_YAML,
        "",
    )
    .map_err(|e| ConfigError::Parse {
        file: path.to_path_buf(),
        message: format!("OpenCV FileStorage: {}", e.message),
    })?;
    if !fs.is_opened().unwrap_or(false) {
        return Err(ConfigError::Parse {
            file: path.to_path_buf(),
            message: "OpenCV FileStorage could not parse the file".into(),
        });
    }
    let width = node_int(&fs, path, "image_width")?;
    let height = node_int(&fs, path, "image_height")?;
    let (rows, cols, k) = node_matrix(&fs, path, "camera_matrix")?;
    if rows != 3 || cols != 3 {
        return Err(ConfigError::invalid(
            path,
            "camera_matrix",
            format!("expected a 3x3 matrix, got {rows}x{cols}"),
        ));
    }
    let (drows, dcols, d) = node_matrix(&fs, path, "distortion_coefficients")?;
    if drows != 1 && dcols != 1 {
        return Err(ConfigError::invalid(
            path,
            "distortion_coefficients",
            format!("expected a 1xN or Nx1 matrix, got {drows}x{dcols}"),
        ));
    }
    let model_name = match fs.get("distortion_model") {
        Ok(n) if !n.empty().unwrap_or(true) => n
            .to_string()
            .map_err(|e| cv_err(path, "distortion_model", e))?,
        _ => match d.len() {
            0 | 5 => "plumb_bob".to_string(),
            8 | 12 | 14 => "rational_polynomial".to_string(),
            4 => {
                return Err(ConfigError::invalid(
                    path,
                    "distortion_model",
                    "missing, and 4 distortion coefficients are ambiguous: plumb_bob \
                     (k1, k2, p1, p2) or equidistant/fisheye (k1, k2, k3, k4); add \
                     `distortion_model: plumb_bob` or `distortion_model: equidistant`",
                ));
            }
            n => {
                return Err(ConfigError::invalid(
                    path,
                    "distortion_model",
                    format!(
                        "missing, and {n} distortion coefficients match no model (5: plumb_bob, \
                         8/12/14: rational_polynomial, 4 with `distortion_model: equidistant`)"
                    ),
                ));
            }
        },
    };
    let d = if model_name == "rational_polynomial" && d.len() > 8 {
        // Thin-prism / tilt terms beyond k6 must be zero to be representable.
        if d.iter().skip(8).any(|v| *v != 0.0) {
            return Err(ConfigError::invalid(
                path,
                "distortion_coefficients",
                "thin-prism or tilt coefficients (beyond 8) are not supported",
            ));
        }
        d[..8].to_vec()
    } else {
        d
    };
    let distortion = distortion_from(
        path,
        "distortion_model",
        &model_name,
        "distortion_coefficients",
        &d,
    )?;
    let keys = CalibKeys {
        file: path,
        k_key: "camera_matrix",
        d_key: "distortion_coefficients",
    };
    model_from(keys, default_name(path), width, height, &k, distortion)
}

/// A camera's mounting in a rig file: `base_link_from_camera_link` (camera_link: x forward,
/// y left, z up; the optical frame is derived from it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountConfig {
    /// Translation of the camera in `base_link`, metres.
    pub xyz_m: [f64; 3],
    /// Roll, pitch, yaw of `camera_link` in `base_link`, radians (URDF convention).
    pub rpy_rad: [f64; 3],
}

/// One camera of a rig file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigCameraConfig {
    /// Unique camera name.
    pub name: String,
    /// Calibration file, relative to the rig file's directory.
    pub calibration: PathBuf,
    /// Optical frame id of its images (default `<name>_optical`).
    #[serde(default)]
    pub frame_id: Option<String>,
    /// Mounting on the robot.
    pub mount: MountConfig,
}

/// A rig file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// The cameras, in the order `RangeBearing::camera` indexes.
    pub cameras: Vec<RigCameraConfig>,
    /// Tag sizes.
    #[serde(default)]
    pub tags: TagSizes,
    /// Measurement noise model (defaults documented in [`MeasurementNoise`]).
    #[serde(default)]
    pub noise: MeasurementNoise,
}

/// Loads a rig file and every calibration it names.
pub fn load_rig(path: &Path) -> Result<CameraRig, ConfigError> {
    let text = read_capped_text(path)?;
    let cfg: RigConfig = parse_yaml(&text, path)?;
    if cfg.cameras.is_empty() {
        return Err(ConfigError::invalid(
            path,
            "cameras",
            "at least one camera is needed",
        ));
    }
    crate::config::check_unique_ids(path, cfg.cameras.iter().map(|c| c.name.as_str()), |i| {
        format!("cameras[{i}].name")
    })?;
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let mut cameras = Vec::new();
    for (i, c) in cfg.cameras.iter().enumerate() {
        let key = format!("cameras[{i}]");
        for (j, v) in c
            .mount
            .xyz_m
            .iter()
            .chain(c.mount.rpy_rad.iter())
            .enumerate()
        {
            let field = if j < 3 {
                format!("{key}.mount.xyz_m[{j}]")
            } else {
                format!("{key}.mount.rpy_rad[{}]", j - 3)
            };
            require_finite(path, &field, *v)?;
        }
        let cal_path = dir.join(&c.calibration);
        if !cal_path.is_file() {
            return Err(ConfigError::invalid(
                path,
                format!("{key}.calibration"),
                format!("calibration file {} does not exist", cal_path.display()),
            ));
        }
        let mut model = load_calibration(&cal_path)?;
        model.name = c.name.clone();
        let mut cam = RigCamera::new(
            c.name.clone(),
            model,
            mount_from_xyz_rpy(c.mount.xyz_m, c.mount.rpy_rad),
        );
        if let Some(f) = &c.frame_id {
            cam.frame_id = f.clone();
        }
        cameras.push(cam);
    }
    cfg.tags.validate(path, "tags")?;
    cfg.noise.validate(path, "noise")?;
    Ok(CameraRig {
        cameras,
        tag_sizes: cfg.tags,
        noise: cfg.noise,
    })
}

/// Loads either a rig file (it has a `cameras:` key) or a single calibration (ROS or OpenCV),
/// which becomes a one-camera rig with the camera at the `base_link` origin looking along +x,
/// no tag sizes and the default noise model.
pub fn load_rig_or_calibration(path: &Path) -> Result<CameraRig, ConfigError> {
    let text = read_capped_text(path)?;
    let is_rig = !is_opencv_yaml(&text) && text.lines().any(|l| l.starts_with("cameras:"));
    if is_rig {
        return load_rig(path);
    }
    let model = load_calibration(path)?;
    Ok(CameraRig {
        cameras: vec![RigCamera::forward_at_origin(model.name.clone(), model)],
        tag_sizes: TagSizes::default(),
        noise: MeasurementNoise::default(),
    })
}

#[cfg(test)]
mod tests {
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

        let bad = OPENCV.replace("   rows: 3\n   cols: 3\n   dt: d\n   data: [ 900., 0., 640., 0., 905., 360., 0., 0., 1. ]", "   rows: 2\n   cols: 3\n   dt: d\n   data: [ 900., 0., 640., 0., 905., 360. ]");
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
}
