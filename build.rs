//! Build script: generates Rust bindings for the few libapriltag items brule uses and links the
//! library (Debian's `libapriltag-dev`, found through pkg-config as `apriltag`).
//!
//! Facts this relies on (measured on Debian 12, libapriltag 3.3; see toolchain notes):
//! - `apriltag.pc` links only `-lapriltag`; `image_u8_destroy` (needed to free the image that
//!   `apriltag_to_image` returns) lives in `libapriltag-utils`, so that is linked explicitly
//!   when the library directory has it (Debian 12's 3.3 and sid's 3.4.5, which also moved
//!   `zarray` there, both ship it; a build that has it merged into `libapriltag` links only that).
//!   The directory is `apriltag.pc`'s `libdir`, so a cross build (pkg-config pointed at the
//!   arm64 `.pc` files) looks in the arm64 directory.
//! - `zarray_get`/`zarray_size`/`apriltag_detector_add_family` are `static inline`; bindgen emits
//!   nothing for them and the Rust side reads the structs directly instead.
//! - `matd_destroy` is not exported; nothing here needs it (homographies are copied out and
//!   freed by `apriltag_detections_destroy`).

use std::env;
use std::path::PathBuf;

const HEADER: &str = "src/perception/apriltag_wrapper.h";

fn main() {
    println!("cargo:rerun-if-changed={HEADER}");
    println!("cargo:rerun-if-changed=build.rs");

    let lib = match pkg_config::Config::new()
        .atleast_version("3.1")
        .probe("apriltag")
    {
        Ok(lib) => lib,
        Err(e) => {
            eprintln!(
                "libapriltag not found through pkg-config ({e}); install it with \
                 `apt-get install libapriltag-dev`"
            );
            std::process::exit(1);
        }
    };
    // image_u8_* live in libapriltag-utils, which apriltag.pc does not list.
    if has_apriltag_utils(&lib) {
        println!("cargo:rustc-link-lib=apriltag-utils");
    }

    // libapriltag 3.4 made matd_t's flexible array `double data[]` a pointer `double *data`.
    println!("cargo:rustc-check-cfg=cfg(apriltag_matd_data_ptr)");
    if matd_data_is_pointer(&lib) {
        println!("cargo:rustc-cfg=apriltag_matd_data_ptr");
    }

    let mut builder = bindgen::Builder::default()
        .header(HEADER)
        .allowlist_function(
            "apriltag_detector_(create|destroy|add_family_bits|detect)|apriltag_detections_destroy\
             |apriltag_to_image|image_u8_destroy\
             |tag(16h5|25h9|36h11|Circle21h7|Standard41h12|Standard52h13)_(create|destroy)",
        )
        .allowlist_type("(apriltag_detector|apriltag_detection|apriltag_family|image_u8|zarray)(_t)?|matd_t|pthread_mutex_t")
        // Internal bookkeeping the Rust side never touches: keep them opaque.
        .opaque_type("workerpool|timeprofile|pthread_mutex_t")
        .derive_default(false)
        .derive_debug(false)
        .layout_tests(false)
        .generate_comments(false)
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()));
    for path in &lib.include_paths {
        builder = builder.clang_arg(format!("-I{}", path.display()));
    }
    let bindings = match builder.generate() {
        Ok(b) => b,
        Err(e) => {
            eprintln!("bindgen failed on {HEADER}: {e}");
            std::process::exit(1);
        }
    };
    let out = PathBuf::from(env::var("OUT_DIR").unwrap_or_else(|_| ".".into()));
    if let Err(e) = bindings.write_to_file(out.join("apriltag_bindings.rs")) {
        eprintln!("cannot write the apriltag bindings: {e}");
        std::process::exit(1);
    }
}

/// Whether `libapriltag-utils` is next to `libapriltag`: looked for in `apriltag.pc`'s `libdir`
/// (Debian 12's file has none), its `-L` directories and the target's multiarch and plain
/// library directories. When no directory holds `libapriltag` either, the layout is unknown and
/// the library is linked (the Debian case).
fn has_apriltag_utils(lib: &pkg_config::Library) -> bool {
    let mut dirs: Vec<PathBuf> = lib.link_paths.clone();
    if let Ok(libdir) = pkg_config::get_variable("apriltag", "libdir")
        && !libdir.is_empty()
    {
        dirs.push(PathBuf::from(libdir));
    }
    let arch = env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default();
    for d in [
        format!("/usr/lib/{arch}-linux-gnu"),
        format!("/lib/{arch}-linux-gnu"),
        "/usr/local/lib".to_string(),
        "/usr/lib".to_string(),
    ] {
        dirs.push(PathBuf::from(d));
    }
    let has = |name: &str| {
        dirs.iter().any(|d| {
            [".so", ".a"]
                .iter()
                .any(|ext| d.join(format!("lib{name}{ext}")).exists())
        })
    };
    has("apriltag-utils") || !has("apriltag")
}

/// Whether the installed `apriltag/common/matd.h` declares `double *data;` (3.4 and newer)
/// rather than the flexible array `double data[];` (3.3). Looked for in pkg-config's include
/// paths, the target's multiarch include directory and /usr/include.
fn matd_data_is_pointer(lib: &pkg_config::Library) -> bool {
    let arch = env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default();
    let mut dirs: Vec<PathBuf> = lib.include_paths.clone();
    dirs.push(PathBuf::from(format!("/usr/include/{arch}-linux-gnu")));
    dirs.push(PathBuf::from("/usr/include"));
    for d in dirs {
        for rel in ["apriltag/common/matd.h", "common/matd.h"] {
            let path = d.join(rel);
            if let Ok(text) = std::fs::read_to_string(&path) {
                println!("cargo:rerun-if-changed={}", path.display());
                return text
                    .lines()
                    .map(str::trim)
                    .any(|l| l.starts_with("double *data;"));
            }
        }
    }
    false
}
