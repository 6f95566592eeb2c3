//! Launch configs: any text must load (parse and validate) or give a `ConfigError`. The file
//! sits in a directory holding a real map and calibration (`map.yaml`, `cam.yaml`), so that
//! inputs naming them get past the path checks into the value checks.
#![no_main]
use std::path::PathBuf;
use std::sync::OnceLock;

use brule::config::parse_yaml;
use brule::runtime::{Launch, LaunchConfig};
use libfuzzer_sys::fuzz_target;

fn dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().map(|d| d.keep()).unwrap_or_else(|_| std::env::temp_dir());
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let _ = std::fs::copy(root.join("maps/paper-grid.yaml"), dir.join("map.yaml"));
        let _ = std::fs::copy(root.join("calib/pinhole-640x480.yaml"), dir.join("cam.yaml"));
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let file = dir().join("launch.yaml");
    if let Ok(config) = parse_yaml::<LaunchConfig>(text, &file) {
        let _ = Launch::from_config(config, &file);
    }
});
