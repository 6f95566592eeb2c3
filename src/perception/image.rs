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

    /// Reads an image with OpenCV `imread` as 8-bit grey (colour images are converted).
    pub fn read(path: &std::path::Path) -> Result<Self, opencv::Error> {
        use opencv::prelude::*;
        let mat = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_GRAYSCALE)?;
        if mat.empty() {
            return Err(opencv::Error::new(
                opencv::core::StsError,
                format!("cannot read image {}", path.display()),
            ));
        }
        let mat = if mat.is_continuous() {
            mat
        } else {
            mat.try_clone()?
        };
        let (w, h) = (mat.cols().max(0) as usize, mat.rows().max(0) as usize);
        let data = mat.data_bytes()?.to_vec();
        GrayImage::from_vec(w, h, data).ok_or_else(|| {
            opencv::Error::new(
                opencv::core::StsError,
                "unexpected image layout".to_string(),
            )
        })
    }

    /// Writes the image as binary PGM (P5), the format Debian's `apriltag` command reads.
    pub fn write_pgm(&self, path: &std::path::Path) -> std::io::Result<()> {
        let mut bytes = format!("P5\n{} {}\n255\n", self.width, self.height).into_bytes();
        bytes.extend_from_slice(&self.data);
        std::fs::write(path, bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
