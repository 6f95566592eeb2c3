//! The libapriltag binding: the only module of the crate with `unsafe` code.
//!
//! In: a validated [`ImageView`] (its constructor guarantees the sizes, stride and buffer length
//! that libapriltag 3.3 needs) and detector parameters already range-checked by
//! [`DetectorConfig::validate`](super::DetectorConfig::validate). Out: owned Rust values
//! ([`RawDetection`], [`FamilyLayout`]); no C pointer ever leaves this module.
//!
//! Ownership rules of libapriltag 3.3 that the code below relies on:
//! - `tagXXX_create()` returns a heap family that must be freed with the matching
//!   `tagXXX_destroy()`, after every detector that uses it is destroyed (a detector stores a
//!   decode table in `family->impl` and frees it in `apriltag_detector_destroy`).
//! - `apriltag_detector_detect` returns a `zarray_t` of `apriltag_detection_t*` owned by the
//!   caller, freed (with each detection and its homography `matd_t`) by
//!   `apriltag_detections_destroy`.
//! - `apriltag_to_image` returns an `image_u8_t` freed by `image_u8_destroy` (libapriltag-utils).
//! - Debian's build crashes on images of 4x4 pixels or less and on 1-pixel-tall images, so
//!   [`ImageView`] rejects those before we get here.
//!
//! Threads. Every object here is owned by one Rust value and used through `&mut self`, so no
//! libapriltag object is ever touched by two threads at once; different detectors share nothing
//! (each creates its own family, whose tables are `calloc`ed by `tagXXX_create` and freed by
//! `tagXXX_destroy`, and its own worker pool). libapriltag 3.3 keeps no global state in these
//! calls. Two hazards remain, both inside the library:
//! - Object life cycles (family and detector create/destroy, adding a family, which builds the
//!   decode table) are serialised by one process-wide lock, [`LIFECYCLE`]. 3.3 does not need it
//!   (nothing shared, see above); it costs one uncontended lock per detector built, never per
//!   frame, and keeps these calls safe with builds that do share state there (the decode-table
//!   allocation is also the one place that can fail under memory pressure, and doing one at a
//!   time bounds the peak when several cameras start together).
//! - With `nthreads > 1`, libapriltag 3.3 is not safe: its worker pool queues tasks without
//!   the pool's mutex, so a worker that wakes early can hold a pointer into the task array
//!   while it is reallocated (fixed upstream after 3.3, AprilRobotics/apriltag#339), and its
//!   threads share a union-find without synchronisation (AprilRobotics/apriltag#387). No lock
//!   of ours can help: the race is between the library's own threads. Measured here: 2-thread
//!   detectors crashed with SIGSEGV in 6 of 12 stress runs, 1-thread ones in none; this is
//!   the SIGSEGV once seen in the lib tests (the random-bytes property test drew 2 threads for
//!   half its cases). So [`DetectorConfig::validate`](super::DetectorConfig::validate)
//!   accepts only 1 thread, and brule runs one detector per camera in parallel instead.

// The crate denies `unsafe_code` (Cargo.toml `[lints]`); this binding is the one exception.
#![allow(unsafe_code)]

use std::ptr::NonNull;
use std::sync::{Mutex, MutexGuard};

use super::family::{FamilyKind, FamilyLayout};
use super::image::ImageView;

#[allow(
    non_camel_case_types,
    non_snake_case,
    non_upper_case_globals,
    dead_code,
    unsafe_op_in_unsafe_fn,
    clippy::all,
    clippy::undocumented_unsafe_blocks
)]
mod sys {
    include!(concat!(env!("OUT_DIR"), "/apriltag_bindings.rs"));
}

/// Serialises libapriltag object life cycles (see the module doc).
static LIFECYCLE: Mutex<()> = Mutex::new(());

/// Holds [`LIFECYCLE`] (a panic while holding it poisons nothing we rely on: the guarded data
/// is `()`).
fn lifecycle() -> MutexGuard<'static, ()> {
    LIFECYCLE.lock().unwrap_or_else(|e| e.into_inner())
}

/// An error reported by the C library (rather than by our own validation).
#[derive(Debug, Clone, thiserror::Error, PartialEq, Eq)]
pub enum FfiError {
    /// A `*_create` call returned NULL (out of memory).
    #[error("libapriltag could not allocate {what}")]
    Allocation { what: &'static str },
    /// The hamming decode table for a family could not be allocated (libapriltag prints
    /// "Failed to allocate hamming decode table" and leaves the family unusable).
    #[error("libapriltag could not build the decode table for {family} with max hamming {bits}")]
    DecodeTable { family: &'static str, bits: u32 },
    /// A detection came back with a homography that is not 3x3.
    #[error("libapriltag returned a malformed detection ({what})")]
    Malformed { what: &'static str },
}

/// One detection copied out of C, in libapriltag's own pixel convention (the centre of pixel
/// `i` is at `i + 0.5`); [`super::Detector`] converts it to OpenCV's.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RawDetection {
    pub id: i32,
    pub hamming: i32,
    pub decision_margin: f32,
    pub centre: [f64; 2],
    pub corners: [[f64; 2]; 4],
    /// Row-major 3x3, maps tag coordinates in [-1, 1]^2 to pixels.
    pub homography: [f64; 9],
}

/// An owned libapriltag family (`apriltag_family_t*` from `tagXXX_create`).
struct RawFamily {
    ptr: NonNull<sys::apriltag_family_t>,
    kind: FamilyKind,
}

impl RawFamily {
    fn create(kind: FamilyKind) -> Result<Self, FfiError> {
        let _lock = lifecycle();
        // SAFETY: the `tagXXX_create` functions take no arguments and return either NULL or a
        // freshly allocated, fully initialised family that nobody else references.
        let ptr = unsafe {
            match kind {
                FamilyKind::Tag16h5 => sys::tag16h5_create(),
                FamilyKind::Tag25h9 => sys::tag25h9_create(),
                FamilyKind::Tag36h11 => sys::tag36h11_create(),
                FamilyKind::TagCircle21h7 => sys::tagCircle21h7_create(),
                FamilyKind::TagStandard41h12 => sys::tagStandard41h12_create(),
                FamilyKind::TagStandard52h13 => sys::tagStandard52h13_create(),
            }
        };
        NonNull::new(ptr)
            .map(|ptr| RawFamily { ptr, kind })
            .ok_or(FfiError::Allocation { what: "a family" })
    }

    /// Copies the code book and bit positions out of the C struct.
    fn layout(&self) -> FamilyLayout {
        // SAFETY: `ptr` is a live family from `tagXXX_create` (owned by `self`, freed only in
        // Drop). Its `codes` array has `ncodes` entries and `bit_x`/`bit_y` have `nbits` entries
        // each (static tables in the library), which is exactly what is read here. Nothing
        // writes to these tables after creation (the detector writes only `impl`).
        unsafe {
            let fam = self.ptr.as_ref();
            let codes = std::slice::from_raw_parts(fam.codes, fam.ncodes as usize).to_vec();
            let bit_x = std::slice::from_raw_parts(fam.bit_x, fam.nbits as usize);
            let bit_y = std::slice::from_raw_parts(fam.bit_y, fam.nbits as usize);
            // bit_x/bit_y are stored as uint32 but hold small signed offsets (negative for the
            // data bits outside the border of the "standard"/"circle" families).
            let bits = bit_x
                .iter()
                .zip(bit_y)
                .map(|(&x, &y)| (x as i32, y as i32))
                .collect();
            FamilyLayout {
                kind: self.kind,
                codes,
                bits,
                width_at_border: fam.width_at_border,
                total_width: fam.total_width,
                reversed_border: fam.reversed_border,
                min_hamming: fam.h,
            }
        }
    }
}

impl Drop for RawFamily {
    fn drop(&mut self) {
        let _lock = lifecycle();
        // SAFETY: `ptr` came from the matching `tagXXX_create` and is freed exactly once, here.
        // Every detector holding it is destroyed first (RawDetector drops its detector before
        // its families; stand-alone families are never added to a detector).
        unsafe {
            let p = self.ptr.as_ptr();
            match self.kind {
                FamilyKind::Tag16h5 => sys::tag16h5_destroy(p),
                FamilyKind::Tag25h9 => sys::tag25h9_destroy(p),
                FamilyKind::Tag36h11 => sys::tag36h11_destroy(p),
                FamilyKind::TagCircle21h7 => sys::tagCircle21h7_destroy(p),
                FamilyKind::TagStandard41h12 => sys::tagStandard41h12_destroy(p),
                FamilyKind::TagStandard52h13 => sys::tagStandard52h13_destroy(p),
            }
        }
    }
}

impl FamilyLayout {
    /// Reads the layout of `kind` from libapriltag (here, beside the binding, so that the
    /// family types know nothing of the FFI).
    pub fn load(kind: FamilyKind) -> Result<Self, FfiError> {
        family_layout(kind)
    }
}

/// Reads a family's layout (code book and bit positions) from libapriltag.
pub(crate) fn family_layout(kind: FamilyKind) -> Result<FamilyLayout, FfiError> {
    Ok(RawFamily::create(kind)?.layout())
}

/// The tag image libapriltag itself draws for `id` (`apriltag_to_image`): `total_width` squared
/// bytes, row-major, 0 = black, 255 = white. `None` if `id` is not in the family.
pub fn library_tag_image(kind: FamilyKind, id: u32) -> Result<Option<Vec<u8>>, FfiError> {
    let fam = RawFamily::create(kind)?;
    let ncodes = fam.layout().codes.len();
    if id as usize >= ncodes {
        return Ok(None);
    }
    // `int idx` in libapriltag 3.3, `uint32_t idx` from 3.4: the parameter's type decides.
    let idx = id
        .try_into()
        .map_err(|_| FfiError::Malformed { what: "tag id" })?;
    // SAFETY: `fam` is a live family and `idx` is in [0, ncodes) (checked above), the
    // function's only precondition (it asserts on it). It returns NULL or a new image we own.
    let im = unsafe { sys::apriltag_to_image(fam.ptr.as_ptr(), idx) };
    let Some(im) = NonNull::new(im) else {
        return Err(FfiError::Allocation {
            what: "a tag image",
        });
    };
    // SAFETY: `im` is a valid image_u8 from the library: `buf` holds `height * stride` bytes
    // with `stride >= width`; we read `width` bytes of each row, then free it exactly once.
    // Sizes are checked (non-negative, stride >= width >= 1) before any read, so a malformed
    // image is an error, not a panic; the image is freed on every path.
    let pixels = unsafe {
        let r = im.as_ref();
        let dims = (
            usize::try_from(r.width),
            usize::try_from(r.height),
            usize::try_from(r.stride),
        );
        let out = match dims {
            (Ok(w), Ok(h), Ok(s)) if w >= 1 && s >= w && !r.buf.is_null() => {
                let buf = std::slice::from_raw_parts(r.buf, h * s);
                let mut out = Vec::with_capacity(w * h);
                for row in buf.chunks_exact(s).take(h) {
                    out.extend(row.iter().take(w));
                }
                Ok(out)
            }
            _ => Err(FfiError::Malformed {
                what: "tag image size",
            }),
        };
        sys::image_u8_destroy(im.as_ptr());
        out
    };
    Ok(Some(pixels?))
}

/// Detector parameters as libapriltag sees them (validated by the caller).
#[derive(Clone, Copy, Debug)]
pub(crate) struct RawParams {
    pub nthreads: i32,
    pub quad_decimate: f32,
    pub quad_sigma: f32,
    pub refine_edges: bool,
    pub decode_sharpening: f64,
}

/// An owned `apriltag_detector_t` with the families added to it and a reusable copy of the
/// input image.
pub(crate) struct RawDetector {
    td: NonNull<sys::apriltag_detector_t>,
    /// Families registered with `td`; must outlive it (dropped after it, see Drop).
    families: Vec<RawFamily>,
    /// The image handed to C: a private copy, so C never sees memory the caller still borrows
    /// and may write to. Grown as needed, reused across frames.
    scratch: Vec<u8>,
}

// SAFETY: the detector and its families are plain heap data reachable only through this value;
// libapriltag keeps no thread-local state, and its worker threads (created inside
// `apriltag_detector_detect`) only touch memory owned by the detector and finish their work
// before `detect` returns. Moving the owner to another thread is therefore sound. It is not
// `Sync`: `detect` mutates the detector and needs `&mut self`.
unsafe impl Send for RawDetector {}

impl RawDetector {
    pub fn new(params: RawParams) -> Result<Self, FfiError> {
        let lock = lifecycle();
        // SAFETY: no preconditions; returns NULL or a new detector with default parameters.
        let td = unsafe { sys::apriltag_detector_create() };
        drop(lock);
        let td = NonNull::new(td).ok_or(FfiError::Allocation { what: "a detector" })?;
        let mut det = RawDetector {
            td,
            families: Vec::new(),
            scratch: Vec::new(),
        };
        det.set_params(params);
        Ok(det)
    }

    pub fn set_params(&mut self, p: RawParams) {
        // SAFETY: `td` is live and exclusively ours (`&mut self`); these are plain value fields
        // that `apriltag_detector_detect` reads at its start (and re-creates its worker pool if
        // `nthreads` changed).
        unsafe {
            let td = self.td.as_mut();
            td.nthreads = p.nthreads;
            td.quad_decimate = p.quad_decimate;
            td.quad_sigma = p.quad_sigma;
            td.refine_edges = p.refine_edges;
            td.decode_sharpening = p.decode_sharpening;
            td.debug = false;
        }
    }

    /// Registers `kind` with up to `bits` corrected bits (the caller bounds `bits` so that the
    /// decode table fits in memory).
    pub fn add_family(&mut self, kind: FamilyKind, bits: u32) -> Result<(), FfiError> {
        let fam = RawFamily::create(kind)?;
        let bits_c = i32::try_from(bits).map_err(|_| FfiError::DecodeTable {
            family: kind.name(),
            bits,
        })?;
        let lock = lifecycle();
        // SAFETY: `td` and `fam` are live; `fam` is new, so its `impl` is NULL as the function
        // asserts. The detector keeps the pointer in its family list; `fam` is then stored in
        // `self.families`, which is dropped only after `td` is destroyed.
        let ok = unsafe {
            sys::apriltag_detector_add_family_bits(self.td.as_ptr(), fam.ptr.as_ptr(), bits_c);
            !fam.ptr.as_ref().impl_.is_null()
        };
        drop(lock);
        self.families.push(fam);
        if ok {
            Ok(())
        } else {
            // The family sits in the detector's list without a decode table; detecting with it
            // would dereference NULL, so this detector is unusable. The caller drops it.
            Err(FfiError::DecodeTable {
                family: kind.name(),
                bits,
            })
        }
    }

    /// Runs the detector on (a private copy of) `image`, appending to `out`.
    pub fn detect(
        &mut self,
        image: &ImageView<'_>,
        out: &mut Vec<RawDetection>,
    ) -> Result<(), FfiError> {
        let (w, h, stride) = (image.width(), image.height(), image.stride());
        let needed = stride * h;
        self.scratch.clear();
        self.scratch.extend_from_slice(image.rows_span());
        if self.scratch.len() < needed {
            // The last row may be stored without its stride padding; pad it for C.
            self.scratch.resize(needed, 0);
        }
        let mut im = sys::image_u8_t {
            width: i32::try_from(w).map_err(|_| FfiError::Malformed { what: "width" })?,
            height: i32::try_from(h).map_err(|_| FfiError::Malformed { what: "height" })?,
            stride: i32::try_from(stride).map_err(|_| FfiError::Malformed { what: "stride" })?,
            buf: self.scratch.as_mut_ptr(),
        };
        // SAFETY: `td` is live, exclusively borrowed, and has only families with decode tables
        // (add_family errors are fatal to the Detector). `im` describes `self.scratch`, which
        // holds `stride * height` bytes with `stride >= width`, and width/height are at least
        // the minimum that ImageView enforces (libapriltag 3.3 crashes below it). The buffer
        // stays alive and unaliased for the whole call. The returned zarray is either NULL or
        // ours to free.
        let za = unsafe { sys::apriltag_detector_detect(self.td.as_ptr(), &mut im) };
        let Some(za) = NonNull::new(za) else {
            return Err(FfiError::Allocation {
                what: "the detections",
            });
        };
        // SAFETY: `za` is a zarray of `size` elements of type `apriltag_detection_t*`
        // (`el_sz == sizeof(pointer)`, checked), each a live detection whose `H` is NULL or a
        // matd. We copy plain values out, then free the array and its detections exactly once.
        unsafe {
            let z = za.as_ref();
            let mut result = Ok(());
            if z.el_sz != std::mem::size_of::<*mut sys::apriltag_detection_t>() {
                result = Err(FfiError::Malformed {
                    what: "zarray element size",
                });
            } else {
                let n = usize::try_from(z.size).unwrap_or(0);
                let items = z.data as *const *mut sys::apriltag_detection_t;
                for i in 0..n {
                    let Some(d) = NonNull::new(*items.add(i)) else {
                        result = Err(FfiError::Malformed {
                            what: "null detection",
                        });
                        break;
                    };
                    let d = d.as_ref();
                    let mut homography = [0.0; 9];
                    match NonNull::new(d.H) {
                        Some(hm) if hm.as_ref().nrows == 3 && hm.as_ref().ncols == 3 => {
                            // `double data[]` in libapriltag 3.3, `double *data` from 3.4
                            // (build.rs sets the cfg from the installed matd.h).
                            #[cfg(not(apriltag_matd_data_ptr))]
                            let ptr = hm.as_ref().data.as_ptr();
                            #[cfg(apriltag_matd_data_ptr)]
                            let ptr = hm.as_ref().data.cast_const();
                            let data = std::slice::from_raw_parts(ptr, 9);
                            homography.copy_from_slice(data);
                        }
                        _ => {
                            result = Err(FfiError::Malformed { what: "homography" });
                            break;
                        }
                    }
                    out.push(RawDetection {
                        id: d.id,
                        hamming: d.hamming,
                        decision_margin: d.decision_margin,
                        centre: d.c,
                        corners: d.p,
                        homography,
                    });
                }
            }
            sys::apriltag_detections_destroy(za.as_ptr());
            result
        }
    }
}

impl Drop for RawDetector {
    fn drop(&mut self) {
        let lock = lifecycle();
        // SAFETY: `td` came from `apriltag_detector_create` and is destroyed exactly once, here,
        // before the families it references (dropped after this body runs, as fields; each
        // takes the lock itself, after this guard is gone).
        unsafe { sys::apriltag_detector_destroy(self.td.as_ptr()) };
        drop(lock);
    }
}
