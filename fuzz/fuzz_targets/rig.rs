//! Rig files (brule's own format naming calibration files): any text gives a rig or a
//! `ConfigError`. The rig sits next to real calibrations (`cam.yaml` ROS, `cv.yaml` OpenCV,
//! `fe.yaml` fisheye) so that inputs naming them reach the mount, tag and noise checks.
#![no_main]
use std::path::PathBuf;
use std::sync::OnceLock;

use brule::perception::load_rig;
use libfuzzer_sys::fuzz_target;

fn dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().map(|d| d.keep()).unwrap_or_else(|_| std::env::temp_dir());
        let calib = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../calib");
        let _ = std::fs::copy(calib.join("pinhole-640x480.yaml"), dir.join("cam.yaml"));
        let _ = std::fs::copy(calib.join("opencv-640x480.yaml"), dir.join("cv.yaml"));
        let _ = std::fs::copy(calib.join("fisheye-640x480.yaml"), dir.join("fe.yaml"));
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let path = dir().join("rig.yaml");
    if std::fs::write(&path, data).is_ok() {
        let _ = load_rig(&path);
    }
});
