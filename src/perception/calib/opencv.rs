//! Camera calibrations in OpenCV `FileStorage` YAML (`%YAML:1.0`, `!!opencv-matrix`): the
//! text is checked in Rust first (size, nesting, a calibration's grammar), because libopencv's
//! parser aborts or loops on some malformed files, and only then read by OpenCV from memory.

use std::path::Path;

use opencv::core::{
    FileNode, FileStorage, FileStorage_FORMAT_YAML, FileStorage_MEMORY, FileStorage_READ, Mat,
};
use opencv::prelude::*;

use super::{
    CalibKeys, MAX_CALIBRATION_FILE_BYTES, check_image_side, default_name, distortion_from,
    model_from, read_capped_text,
};
use crate::config::ConfigError;
use crate::perception::camera::CameraModel;

/// Deepest nesting of maps, sequences and flow collections accepted in an OpenCV YAML file
/// before OpenCV sees it (a calibration needs 3: top-level map, matrix map, data list).
/// libopencv's YAML parser recurses once per level and overflows its stack (SIGABRT) on files
/// nested a few thousand deep; this check is what keeps such a file from reaching it.
pub const MAX_OPENCV_YAML_DEPTH: usize = 16;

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
