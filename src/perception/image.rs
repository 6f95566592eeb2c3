//! 8-bit grey images: an owned [`GrayImage`] (what the renderer produces and `brule detect`
//! reads) and a borrowed, validated [`ImageView`] (what the detector accepts).
//!
//! Layout is row-major, `stride` bytes from one row to the next, pixel (x, y) at
//! `y * stride + x`. In OpenCV's pixel convention, the centre of pixel (x, y) is at the
//! continuous coordinate (x, y).

/// The smallest image side the detector accepts. Debian's libapriltag 3.3 crashes on images of
/// 4x4 pixels or less and on 1-pixel-tall images (fixed upstream only in 2026); the detector
/// also needs the decimated image to keep this size (see `Detector`).
pub const MIN_IMAGE_SIDE_PX: usize = 5;

/// The largest image side accepted (libapriltag indexes with 32-bit ints).
pub const MAX_IMAGE_SIDE_PX: usize = 32_768;

/// Why an image was refused before reaching the detector.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    /// Zero width or height.
    #[error("image is empty ({width}x{height})")]
    Empty { width: usize, height: usize },
    /// A side is below [`MIN_IMAGE_SIDE_PX`] (or the minimum after decimation).
    #[error("image {width}x{height} is too small: each side must be at least {min_side} px")]
    TooSmall {
        width: usize,
        height: usize,
        min_side: usize,
    },
    /// A side is above [`MAX_IMAGE_SIDE_PX`].
    #[error("image {width}x{height} is too large: each side must be at most {max_side} px")]
    TooLarge {
        width: usize,
        height: usize,
        max_side: usize,
    },
    /// Rows overlap.
    #[error("stride {stride} is smaller than the width {width}")]
    StrideTooSmall { stride: usize, width: usize },
    /// The buffer does not hold `(height - 1) * stride + width` bytes.
    #[error(
        "buffer holds {len} bytes but a {width}x{height} image with stride {stride} needs {needed}"
    )]
    BufferTooShort {
        len: usize,
        needed: usize,
        width: usize,
        height: usize,
        stride: usize,
    },
}

/// A borrowed mono8 image whose size, stride and buffer length have been checked: every
/// `ImageView` is safe to hand to libapriltag.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a> {
    width: usize,
    height: usize,
    stride: usize,
    data: &'a [u8],
}

impl<'a> ImageView<'a> {
    /// Checks and wraps `data` as a `width` x `height` image with `stride` bytes per row.
    /// The last row need not be padded to the full stride.
    pub fn new(
        width: usize,
        height: usize,
        stride: usize,
        data: &'a [u8],
    ) -> Result<Self, ImageError> {
        if width == 0 || height == 0 {
            return Err(ImageError::Empty { width, height });
        }
        if width < MIN_IMAGE_SIDE_PX || height < MIN_IMAGE_SIDE_PX {
            return Err(ImageError::TooSmall {
                width,
                height,
                min_side: MIN_IMAGE_SIDE_PX,
            });
        }
        if width > MAX_IMAGE_SIDE_PX || height > MAX_IMAGE_SIDE_PX || stride > 4 * MAX_IMAGE_SIDE_PX
        {
            return Err(ImageError::TooLarge {
                width,
                height,
                max_side: MAX_IMAGE_SIDE_PX,
            });
        }
        if stride < width {
            return Err(ImageError::StrideTooSmall { stride, width });
        }
        // Cannot overflow: all three are bounded by 4 * 32768 above.
        let needed = (height - 1) * stride + width;
        if data.len() < needed {
            return Err(ImageError::BufferTooShort {
                len: data.len(),
                needed,
                width,
                height,
                stride,
            });
        }
        Ok(ImageView {
            width,
            height,
            stride,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Bytes from one row to the next (>= width).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The bytes from the first pixel to the last one: `(height - 1) * stride + width` bytes.
    pub fn rows_span(&self) -> &'a [u8] {
        let end = (self.height - 1) * self.stride + self.width;
        self.data.get(..end).unwrap_or(self.data)
    }

    /// Pixel (x, y), or `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.data.get(y * self.stride + x).copied()
    }
}

/// An owned, tightly packed (stride = width) mono8 image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl GrayImage {
    /// A `width` x `height` image filled with `value`.
    pub fn filled(width: usize, height: usize, value: u8) -> Self {
        GrayImage {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// Wraps packed pixels; `None` if `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Option<Self> {
        (width.checked_mul(height) == Some(data.len())).then_some(GrayImage {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The packed pixels, row-major.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// Mutable packed pixels, row-major.
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// Consumes the image, returning its packed pixels.
    pub fn into_vec(self) -> Vec<u8> {
        self.data
    }

    /// Pixel (x, y), or `None` outside the image.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.data.get(y * self.width + x).copied()
    }

    /// A validated view for the detector (fails for images too small for libapriltag).
    pub fn view(&self) -> Result<ImageView<'_>, ImageError> {
        ImageView::new(self.width, self.height, self.width, &self.data)
    }

    /// Writes the image with OpenCV `imwrite` (format from the extension: .png, .pgm, ...).
    pub fn write(&self, path: &std::path::Path) -> Result<(), opencv::Error> {
        use opencv::core::{CV_8UC1, Mat, Vector};
        let rows = i32::try_from(self.height).unwrap_or(i32::MAX);
        let cols = i32::try_from(self.width).unwrap_or(i32::MAX);
        let mat = Mat::new_rows_cols_with_data(rows, cols, &self.data)?;
        debug_assert_eq!(opencv::prelude::MatTraitConst::typ(&mat), CV_8UC1);
        let ok = opencv::imgcodecs::imwrite(path, &mat, &Vector::new())?;
        if ok {
            Ok(())
        } else {
            Err(opencv::Error::new(
                opencv::core::StsError,
                format!("cannot write {}", path.display()),
            ))
        }
    }

    /// Reads an image file as 8-bit grey (colour images are converted): at most
    /// [`MAX_IMAGE_FILE_BYTES`] are read, a PNG or JPEG must be structurally complete
    /// ([`check_encoded_image`]: libpng and libjpeg decode a truncated file into a partly grey
    /// picture without an error), then OpenCV decodes the bytes (`imdecode`; any format it
    /// knows).
    pub fn read(path: &std::path::Path) -> Result<Self, ImageFileError> {
        use opencv::prelude::*;
        use std::io::Read;
        let io = |source| ImageFileError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .map_err(io)?
            .take(MAX_IMAGE_FILE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() as u64 > MAX_IMAGE_FILE_BYTES {
            return Err(ImageFileError::TooLarge {
                path: path.to_path_buf(),
            });
        }
        check_encoded_image(&bytes).map_err(|damage| ImageFileError::Damaged {
            path: path.to_path_buf(),
            damage,
        })?;
        let decode_err = |why: String| ImageFileError::Decode {
            path: path.to_path_buf(),
            why,
        };
        let buf = opencv::core::Vector::<u8>::from_slice(&bytes);
        let mat = opencv::imgcodecs::imdecode(&buf, opencv::imgcodecs::IMREAD_GRAYSCALE)
            .map_err(|e| decode_err(e.message))?;
        if mat.empty() {
            return Err(decode_err(
                "not an image format OpenCV reads, or damaged".into(),
            ));
        }
        let mat = if mat.is_continuous() {
            mat
        } else {
            mat.try_clone().map_err(|e| decode_err(e.message))?
        };
        let (w, h) = (mat.cols().max(0) as usize, mat.rows().max(0) as usize);
        let data = mat
            .data_bytes()
            .map_err(|e| decode_err(e.message))?
            .to_vec();
        GrayImage::from_vec(w, h, data)
            .ok_or_else(|| decode_err("unexpected image layout".to_string()))
    }

    /// Writes the image as binary PGM (P5), the format Debian's `apriltag` command reads.
    pub fn write_pgm(&self, path: &std::path::Path) -> std::io::Result<()> {
        let mut bytes = format!("P5\n{} {}\n255\n", self.width, self.height).into_bytes();
        bytes.extend_from_slice(&self.data);
        std::fs::write(path, bytes)
    }
}

/// Largest image file read, bytes (256 MiB: far above any camera frame).
pub const MAX_IMAGE_FILE_BYTES: u64 = 256 * 1024 * 1024;

/// Why an image file could not be read. Each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ImageFileError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is larger than [`MAX_IMAGE_FILE_BYTES`].
    #[error("{}: larger than {MAX_IMAGE_FILE_BYTES} bytes", path.display())]
    TooLarge { path: std::path::PathBuf },
    /// A PNG or JPEG that is cut off or fails its checksums.
    #[error("{}: {damage}", path.display())]
    Damaged {
        path: std::path::PathBuf,
        damage: DamagedImage,
    },
    /// OpenCV could not decode the bytes.
    #[error("{}: cannot decode the image: {why}", path.display())]
    Decode {
        path: std::path::PathBuf,
        why: String,
    },
}

const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

/// Checks that PNG and JPEG bytes are complete before a decoder sees them (other formats pass
/// through): a PNG must be a sequence of chunks with matching CRCs ending in `IEND`; a JPEG
/// must be a sequence of well-formed segments, its entropy-coded data ending in a marker, up
/// to the end-of-image marker.
pub fn check_encoded_image(bytes: &[u8]) -> Result<(), DamagedImage> {
    if bytes.starts_with(PNG_SIGNATURE) {
        check_png(bytes)
    } else if bytes.starts_with(&[0xFF, 0xD8]) {
        check_jpeg(bytes)
    } else {
        Ok(())
    }
}

/// Why PNG or JPEG bytes are not a complete file ([`check_encoded_image`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("damaged {format} file: {why}")]
pub struct DamagedImage {
    /// "PNG" or "JPEG".
    pub format: &'static str,
    /// Where the bytes go wrong, with the byte offset: "(truncated)" or "(corrupt)".
    pub why: String,
}

/// A PNG's chunk walk: the damage names the byte offset where it goes wrong.
fn check_png(bytes: &[u8]) -> Result<(), DamagedImage> {
    let damaged = |why: String| DamagedImage { format: "PNG", why };
    let mut pos = PNG_SIGNATURE.len();
    loop {
        let Some(head) = bytes.get(pos..pos + 8) else {
            return Err(damaged(format!(
                "ends at byte {} before the IEND chunk (truncated)",
                bytes.len()
            )));
        };
        let len = u32::from_be_bytes([head[0], head[1], head[2], head[3]]) as usize;
        let kind = &head[4..8];
        let name = String::from_utf8_lossy(kind).into_owned();
        let end = pos
            .checked_add(12)
            .and_then(|p| p.checked_add(len))
            .ok_or_else(|| {
                damaged(format!(
                    "chunk `{name}` at byte {pos} has an impossible length"
                ))
            })?;
        let Some(chunk) = bytes.get(pos + 4..end) else {
            return Err(damaged(format!(
                "chunk `{name}` at byte {pos} needs {len} bytes of data but the file ends at byte {} (truncated)",
                bytes.len()
            )));
        };
        let (body, crc) = chunk.split_at(chunk.len() - 4);
        let stored = u32::from_be_bytes([crc[0], crc[1], crc[2], crc[3]]);
        if crc32(body) != stored {
            return Err(damaged(format!(
                "chunk `{name}` at byte {pos} fails its CRC (corrupt)"
            )));
        }
        if kind == b"IEND" {
            return Ok(());
        }
        pos = end;
    }
}

/// A JPEG's segment walk: the damage names the byte offset where it goes wrong.
fn check_jpeg(bytes: &[u8]) -> Result<(), DamagedImage> {
    let damaged = |why: String| DamagedImage {
        format: "JPEG",
        why,
    };
    let truncated =
        |what: &str| damaged(format!("ends at byte {} {what} (truncated)", bytes.len()));
    let mut pos = 2;
    loop {
        // Markers may be preceded by fill bytes 0xFF.
        while bytes.get(pos) == Some(&0xFF) && bytes.get(pos + 1) == Some(&0xFF) {
            pos += 1;
        }
        let (Some(&ff), Some(&marker)) = (bytes.get(pos), bytes.get(pos + 1)) else {
            return Err(truncated("before the end-of-image marker"));
        };
        if ff != 0xFF {
            return Err(damaged(format!(
                "expected a marker at byte {pos}, found 0x{ff:02x} (corrupt)"
            )));
        }
        match marker {
            0xD9 => return Ok(()),
            0x01 | 0xD0..=0xD7 => pos += 2,
            _ => {
                let Some(len) = bytes.get(pos + 2..pos + 4) else {
                    return Err(truncated("inside a segment header"));
                };
                let len = usize::from(u16::from_be_bytes([len[0], len[1]]));
                if len < 2 {
                    return Err(damaged(format!(
                        "segment 0x{marker:02x} at byte {pos} has length {len} (corrupt)"
                    )));
                }
                pos += 2 + len;
                if pos > bytes.len() {
                    return Err(truncated(&format!("inside segment 0x{marker:02x}")));
                }
                if marker == 0xDA {
                    // Entropy-coded data: runs to the next marker that is neither a stuffed
                    // 0xFF00 nor a restart marker.
                    loop {
                        match (bytes.get(pos), bytes.get(pos + 1)) {
                            (Some(0xFF), Some(0x00 | 0xD0..=0xD7)) => pos += 2,
                            (Some(0xFF), Some(0xFF)) => pos += 1,
                            (Some(0xFF), Some(_)) => break,
                            (Some(_), _) => pos += 1,
                            (None, _) => return Err(truncated("inside the image data")),
                        }
                    }
                }
            }
        }
    }
}

/// CRC-32 (ISO-HDLC, as PNG uses), bitwise: images are checked once per read.
fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !crc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_the_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    /// A 64x48 image with structure (so JPEG has real entropy-coded data).
    fn textured() -> GrayImage {
        let mut img = GrayImage::filled(64, 48, 0);
        for (i, p) in img.data_mut().iter_mut().enumerate() {
            *p = ((i * 37) % 251) as u8;
        }
        img
    }

    #[test]
    fn truncated_or_corrupt_png_and_jpeg_files_are_errors_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        for ext in ["png", "jpg"] {
            let path = dir.path().join(format!("full.{ext}"));
            textured().write(&path).unwrap();
            let full = std::fs::read(&path).unwrap();
            let back = GrayImage::read(&path).unwrap();
            assert_eq!((back.width(), back.height()), (64, 48));
            // Cut anywhere after the signature: never an image.
            for frac in [0.3, 0.6, 0.9, 0.99] {
                let cut = ((full.len() as f64) * frac) as usize;
                let p = dir.path().join(format!("cut{cut}.{ext}"));
                std::fs::write(&p, &full[..cut]).unwrap();
                let e = GrayImage::read(&p).unwrap_err().to_string();
                assert!(
                    e.contains(&format!("cut{cut}.{ext}")) && e.contains("truncated"),
                    "{ext} cut at {cut} of {}: {e}",
                    full.len()
                );
            }
            let p = dir.path().join(format!("cut2.{ext}"));
            std::fs::write(&p, &full[..full.len() - 2]).unwrap();
            assert!(GrayImage::read(&p).is_err(), "{ext}: last 2 bytes cut");
        }
        // A flipped byte in a PNG fails its chunk CRC.
        let path = dir.path().join("full.png");
        let mut bytes = std::fs::read(&path).unwrap();
        let mid = bytes.len() / 2;
        bytes[mid] ^= 0x40;
        let p = dir.path().join("flip.png");
        std::fs::write(&p, &bytes).unwrap();
        let e = GrayImage::read(&p).unwrap_err().to_string();
        assert!(e.contains("flip.png") && e.contains("CRC"), "{e}");
        // Not an image at all, and a missing file.
        let p = dir.path().join("text.png");
        std::fs::write(&p, b"hello").unwrap();
        assert!(
            GrayImage::read(&p)
                .unwrap_err()
                .to_string()
                .contains("text.png")
        );
        assert!(GrayImage::read(&dir.path().join("none.png")).is_err());
    }

    #[test]
    fn rejects_zero_by_zero() {
        assert_eq!(
            ImageView::new(0, 0, 0, &[]).unwrap_err(),
            ImageError::Empty {
                width: 0,
                height: 0
            }
        );
    }

    #[test]
    fn rejects_one_pixel_tall_and_one_pixel_wide() {
        let buf = vec![0u8; 640];
        assert!(matches!(
            ImageView::new(640, 1, 640, &buf),
            Err(ImageError::TooSmall { height: 1, .. })
        ));
        assert!(matches!(
            ImageView::new(1, 640, 1, &buf),
            Err(ImageError::TooSmall { width: 1, .. })
        ));
    }

    #[test]
    fn rejects_four_by_four_and_accepts_five_by_five() {
        let buf = vec![0u8; 25];
        assert!(matches!(
            ImageView::new(4, 4, 4, &buf),
            Err(ImageError::TooSmall { .. })
        ));
        assert!(ImageView::new(5, 5, 5, &buf).is_ok());
    }

    #[test]
    fn rejects_stride_smaller_than_width() {
        let buf = vec![0u8; 640 * 480];
        assert_eq!(
            ImageView::new(640, 480, 639, &buf).unwrap_err(),
            ImageError::StrideTooSmall {
                stride: 639,
                width: 640
            }
        );
    }

    #[test]
    fn rejects_short_buffer_and_accepts_unpadded_last_row() {
        let (w, h, s) = (64, 48, 80);
        let exact = (h - 1) * s + w;
        let buf = vec![0u8; exact];
        assert!(ImageView::new(w, h, s, &buf).is_ok());
        assert_eq!(
            ImageView::new(w, h, s, &buf[..exact - 1]).unwrap_err(),
            ImageError::BufferTooShort {
                len: exact - 1,
                needed: exact,
                width: w,
                height: h,
                stride: s
            }
        );
    }

    #[test]
    fn view_reads_pixels_through_the_stride() {
        let mut buf = vec![0u8; 10 * 6];
        buf[3 * 10 + 4] = 77;
        let v = ImageView::new(6, 6, 10, &buf).unwrap();
        assert_eq!(v.get(4, 3), Some(77));
        assert_eq!(v.get(6, 0), None);
        assert_eq!(v.rows_span().len(), 5 * 10 + 6);
    }
}
