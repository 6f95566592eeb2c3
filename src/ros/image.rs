//! `sensor_msgs/Image` and `sensor_msgs/CameraInfo` checks, and the reduction of an image to
//! the mono8 [`Frame`] the detector takes.
//!
//! What flows in: a received message. What flows out: a [`Frame`] (stride = width) or the
//! reason the message was refused ([`ImageError`]): too large for the configured bound,
//! inconsistent layout (`step`, `data.len()`), unsupported encoding, missing or uncalibrated
//! camera info, a size differing from the camera info's. Nothing here panics on any input.

use crate::msgs::sensor_msgs::{CameraInfo, Image};
use crate::sensors::{Frame, FrameError};
use crate::types::Stamp;

/// Why an image or camera info was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImageError {
    /// The pixel buffer is larger than the configured bound (`max_image_bytes`).
    #[error("image of {bytes} bytes exceeds the bound of {max_bytes} bytes (max_image_bytes)")]
    TooLarge {
        /// Bytes in `data` (or implied by width, height, step).
        bytes: usize,
        /// The configured bound.
        max_bytes: usize,
    },
    /// The encoding is not one we can reduce to mono8.
    #[error("unsupported image encoding `{encoding}` (accepted: {})", SUPPORTED_ENCODINGS.join(", "))]
    UnsupportedEncoding {
        /// The message's `encoding`.
        encoding: String,
    },
    /// `width`, `height`, `step` and `data.len()` do not agree.
    #[error("inconsistent image layout: {message}")]
    Layout {
        /// What disagrees.
        message: String,
    },
    /// No valid `CameraInfo` has arrived yet for this camera.
    #[error("no valid camera_info received yet")]
    NoCameraInfo,
    /// The image size differs from the camera info's.
    #[error("image is {width}x{height} but camera_info says {info_width}x{info_height}")]
    SizeMismatch {
        /// Image width, pixels.
        width: u32,
        /// Image height, pixels.
        height: u32,
        /// Camera info width, pixels.
        info_width: u32,
        /// Camera info height, pixels.
        info_height: u32,
    },
    /// The camera info is unusable (uncalibrated `k[0] == 0`, non-finite, bad model).
    #[error("invalid camera_info: {message}")]
    BadCameraInfo {
        /// What is wrong.
        message: String,
    },
}

/// Encodings reduced to mono8 (the `sensor_msgs/image_encodings.hpp` names).
pub const SUPPORTED_ENCODINGS: [&str; 8] = [
    "mono8",
    "8UC1",
    "rgb8",
    "bgr8",
    "rgba8",
    "bgra8",
    "yuv422",
    "yuv422_yuy2",
];

/// How the luma of a pixel is found in its bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Layout {
    /// One byte per pixel.
    Gray,
    /// `bytes` per pixel with red, green, blue at these offsets.
    Color {
        bytes: usize,
        r: usize,
        g: usize,
        b: usize,
    },
    /// 4:2:2 packed, two bytes per pixel, luma at this offset of each pair (UYVY: 1, YUYV: 0).
    Yuv422 { y: usize },
}

fn layout_of(encoding: &str) -> Option<Layout> {
    Some(match encoding {
        "mono8" | "8UC1" => Layout::Gray,
        "rgb8" => Layout::Color {
            bytes: 3,
            r: 0,
            g: 1,
            b: 2,
        },
        "bgr8" => Layout::Color {
            bytes: 3,
            r: 2,
            g: 1,
            b: 0,
        },
        "rgba8" => Layout::Color {
            bytes: 4,
            r: 0,
            g: 1,
            b: 2,
        },
        "bgra8" => Layout::Color {
            bytes: 4,
            r: 2,
            g: 1,
            b: 0,
        },
        "yuv422" | "uyvy" => Layout::Yuv422 { y: 1 },
        "yuv422_yuy2" | "yuyv" => Layout::Yuv422 { y: 0 },
        _ => return None,
    })
}

impl Layout {
    fn bytes_per_pixel(self) -> usize {
        match self {
            Layout::Gray => 1,
            Layout::Color { bytes, .. } => bytes,
            Layout::Yuv422 { .. } => 2,
        }
    }
}

/// BT.601 luma in integer arithmetic: (77 R + 150 G + 29 B + 128) / 256 (weights sum to 256,
/// so white stays 255 and grey stays grey).
pub fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((77 * r as u32 + 150 * g as u32 + 29 * b as u32 + 128) >> 8) as u8
}

/// Checks an image against the bound and its own layout, then reduces it to a mono8
/// [`Frame`] of camera `camera` (stride = width). The size bound is checked first, on the
/// received buffer and on `step * height`, before any copy.
pub fn frame_from_image(msg: &Image, camera: usize, max_bytes: usize) -> Result<Frame, ImageError> {
    if msg.data.len() > max_bytes {
        return Err(ImageError::TooLarge {
            bytes: msg.data.len(),
            max_bytes,
        });
    }
    let layout = layout_of(&msg.encoding).ok_or_else(|| ImageError::UnsupportedEncoding {
        encoding: msg.encoding.clone(),
    })?;
    let (w, h, step) = (msg.width as usize, msg.height as usize, msg.step as usize);
    if w == 0 || h == 0 {
        return Err(ImageError::Layout {
            message: format!("empty image {w}x{h}"),
        });
    }
    let row_bytes = w
        .checked_mul(layout.bytes_per_pixel())
        .ok_or(ImageError::Layout {
            message: "width overflows".into(),
        })?;
    if step < row_bytes {
        return Err(ImageError::Layout {
            message: format!(
                "step {step} < width {w} x {} bytes",
                layout.bytes_per_pixel()
            ),
        });
    }
    let total = step.checked_mul(h).ok_or(ImageError::Layout {
        message: "step x height overflows".into(),
    })?;
    if total > max_bytes {
        return Err(ImageError::TooLarge {
            bytes: total,
            max_bytes,
        });
    }
    if msg.data.len() != total {
        return Err(ImageError::Layout {
            message: format!(
                "data has {} bytes, step {step} x height {h} = {total}",
                msg.data.len()
            ),
        });
    }
    if matches!(layout, Layout::Yuv422 { .. }) && w % 2 != 0 {
        return Err(ImageError::Layout {
            message: format!("4:2:2 image with odd width {w}"),
        });
    }
    let mut out = Vec::with_capacity(w * h);
    for row in msg.data.chunks_exact(step) {
        let pixels = row.get(..row_bytes).unwrap_or(&[]);
        match layout {
            Layout::Gray => out.extend_from_slice(pixels),
            Layout::Color { bytes, r, g, b } => out.extend(pixels.chunks_exact(bytes).map(|p| {
                let at = |i: usize| p.get(i).copied().unwrap_or(0);
                luma(at(r), at(g), at(b))
            })),
            Layout::Yuv422 { y } => out.extend(
                pixels
                    .chunks_exact(2)
                    .map(|p| p.get(y).copied().unwrap_or(0)),
            ),
        }
    }
    let stamp: Stamp = msg.header.stamp.into();
    Frame::mono8(stamp, camera, msg.width, msg.height, msg.width, out).map_err(|e: FrameError| {
        ImageError::Layout {
            message: e.to_string(),
        }
    })
}

/// Checks a camera info: calibrated (`k[0] != 0`, REP: zero means uncalibrated), finite,
/// positive focal lengths, principal point inside the image, a known distortion model with
/// the right number of coefficients.
pub fn check_camera_info(info: &CameraInfo) -> Result<(), ImageError> {
    let bad = |m: String| Err(ImageError::BadCameraInfo { message: m });
    if info.width == 0 || info.height == 0 {
        return bad(format!("empty size {}x{}", info.width, info.height));
    }
    if info
        .k
        .iter()
        .chain(info.d.iter())
        .chain(info.p.iter())
        .any(|v| !v.is_finite())
    {
        return bad("non-finite entry in k, d or p".into());
    }
    let [fx, _, cx, _, fy, cy, ..] = info.k;
    if fx == 0.0 {
        return bad("k[0] == 0: the camera is uncalibrated".into());
    }
    if fx <= 0.0 || fy <= 0.0 {
        return bad(format!(
            "focal lengths must be positive, got fx={fx} fy={fy}"
        ));
    }
    if !(0.0..=info.width as f64).contains(&cx) || !(0.0..=info.height as f64).contains(&cy) {
        return bad(format!(
            "principal point ({cx}, {cy}) outside the {}x{} image",
            info.width, info.height
        ));
    }
    let n = info.d.len();
    let ok = match info.distortion_model.as_str() {
        "plumb_bob" => n == 5,
        "rational_polynomial" => n == 8 || n == 14,
        "equidistant" => n == 4,
        "" => n == 0,
        other => return bad(format!("unknown distortion_model `{other}`")),
    };
    if !ok {
        return bad(format!(
            "distortion_model `{}` with {n} coefficients",
            info.distortion_model
        ));
    }
    Ok(())
}

/// Checks that an image matches the camera info of its camera.
pub fn check_size_matches(img: &Image, info: &CameraInfo) -> Result<(), ImageError> {
    if img.width != info.width || img.height != info.height {
        return Err(ImageError::SizeMismatch {
            width: img.width,
            height: img.height,
            info_width: info.width,
            info_height: info.height,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::std_msgs::Header;

    fn image(encoding: &str, w: u32, h: u32, step: u32, data: Vec<u8>) -> Image {
        Image {
            header: Header::new(
                Stamp {
                    nanos: 1_500_000_123,
                },
                "cam0_optical",
            ),
            height: h,
            width: w,
            encoding: encoding.into(),
            is_bigendian: 0,
            step,
            data,
        }
    }

    pub(crate) fn calibrated_info(w: u32, h: u32) -> CameraInfo {
        CameraInfo {
            width: w,
            height: h,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [
                500.0,
                0.0,
                w as f64 / 2.0,
                0.0,
                500.0,
                h as f64 / 2.0,
                0.0,
                0.0,
                1.0,
            ],
            ..CameraInfo::default()
        }
    }

    #[test]
    fn mono8_with_row_padding_is_copied_without_the_padding() {
        // 3x2 image, step 5: two padding bytes per row that must not appear in the frame.
        let img = image("mono8", 3, 2, 5, vec![1, 2, 3, 99, 99, 4, 5, 6, 99, 99]);
        let f = frame_from_image(&img, 4, 1 << 20).unwrap();
        assert_eq!(
            (f.width(), f.height(), f.stride(), f.camera()),
            (3, 2, 3, 4)
        );
        assert_eq!(f.data(), &[1, 2, 3, 4, 5, 6]);
        assert_eq!(
            f.stamp(),
            Stamp {
                nanos: 1_500_000_123
            }
        );
    }

    #[test]
    fn colour_encodings_reduce_to_the_same_luma() {
        // Each pixel's (r, g, b); the frame must hold luma(r, g, b) whatever the byte order.
        let px = [
            (255u8, 0u8, 0u8),
            (0, 255, 0),
            (0, 0, 255),
            (255, 255, 255),
            (10, 20, 30),
        ];
        let want: Vec<u8> = px.iter().map(|&(r, g, b)| luma(r, g, b)).collect();
        assert_eq!(want[3], 255);
        let mut rgb = Vec::new();
        let mut bgra = Vec::new();
        for &(r, g, b) in &px {
            rgb.extend([r, g, b]);
            bgra.extend([b, g, r, 7]);
        }
        let f = frame_from_image(&image("rgb8", 5, 1, 15, rgb), 0, 1 << 20).unwrap();
        assert_eq!(f.data(), want.as_slice());
        let f = frame_from_image(&image("bgra8", 5, 1, 20, bgra), 0, 1 << 20).unwrap();
        assert_eq!(f.data(), want.as_slice());
    }

    #[test]
    fn yuv422_keeps_the_luma_bytes() {
        // UYVY: U Y0 V Y1; YUYV: Y0 U Y1 V.
        let f = frame_from_image(&image("yuv422", 2, 1, 4, vec![9, 50, 9, 60]), 0, 64).unwrap();
        assert_eq!(f.data(), &[50, 60]);
        let f =
            frame_from_image(&image("yuv422_yuy2", 2, 1, 4, vec![50, 9, 60, 9]), 0, 64).unwrap();
        assert_eq!(f.data(), &[50, 60]);
        let odd = frame_from_image(&image("yuv422", 3, 1, 6, vec![0; 6]), 0, 64);
        assert!(matches!(odd, Err(ImageError::Layout { .. })));
    }

    #[test]
    fn oversized_images_are_refused_before_conversion() {
        let img = image("mono8", 100, 100, 100, vec![0; 10_000]);
        assert!(frame_from_image(&img, 0, 10_000).is_ok());
        assert_eq!(
            frame_from_image(&img, 0, 9_999),
            Err(ImageError::TooLarge {
                bytes: 10_000,
                max_bytes: 9_999
            })
        );
        // A header claiming a huge image with a small buffer is refused by the bound too.
        let liar = image("mono8", 100_000, 100_000, 100_000, vec![0; 16]);
        assert!(matches!(
            frame_from_image(&liar, 0, 1 << 20),
            Err(ImageError::TooLarge { .. })
        ));
    }

    #[test]
    fn inconsistent_layouts_are_refused() {
        let cases = [
            image("mono8", 4, 2, 3, vec![0; 6]),               // step < width
            image("mono8", 4, 2, 4, vec![0; 7]),               // short buffer
            image("mono8", 4, 2, 4, vec![0; 9]),               // long buffer
            image("rgb8", 4, 2, 4, vec![0; 8]),                // step < 3 * width
            image("mono8", 0, 2, 0, vec![]),                   // empty
            image("mono8", u32::MAX, 2, u32::MAX, vec![0; 8]), // overflow / too large
        ];
        for img in cases {
            let r = frame_from_image(&img, 0, 1 << 20);
            assert!(
                matches!(
                    r,
                    Err(ImageError::Layout { .. }) | Err(ImageError::TooLarge { .. })
                ),
                "{}x{} step {} len {}: {r:?}",
                img.width,
                img.height,
                img.step,
                img.data.len()
            );
        }
        let r = frame_from_image(&image("16UC1", 2, 2, 4, vec![0; 8]), 0, 64);
        assert!(matches!(r, Err(ImageError::UnsupportedEncoding { .. })));
    }

    #[test]
    fn camera_info_checks() {
        assert!(check_camera_info(&calibrated_info(640, 480)).is_ok());
        let mut c = calibrated_info(640, 480);
        c.k[0] = 0.0;
        let e = check_camera_info(&c).unwrap_err().to_string();
        assert!(e.contains("uncalibrated"), "{e}");
        let mut c = calibrated_info(640, 480);
        c.k[4] = f64::NAN;
        assert!(check_camera_info(&c).is_err());
        let mut c = calibrated_info(640, 480);
        c.d = vec![0.0; 4];
        assert!(check_camera_info(&c).is_err());
        let mut c = calibrated_info(640, 480);
        c.distortion_model = "fisheye9".into();
        assert!(check_camera_info(&c).is_err());
        let mut c = calibrated_info(640, 480);
        c.k[2] = 700.0;
        assert!(check_camera_info(&c).is_err());
        let img = image("mono8", 320, 240, 320, vec![0; 320 * 240]);
        assert!(matches!(
            check_size_matches(&img, &calibrated_info(640, 480)),
            Err(ImageError::SizeMismatch { .. })
        ));
        assert!(check_size_matches(&img, &calibrated_info(320, 240)).is_ok());
    }
}
