//! OpenCV FileStorage calibration YAML, read through brule's structure check and then
//! OpenCV: any bytes give a model or a `ConfigError`, never an abort inside libopencv.
#![no_main]
use std::path::Path;

use brule::perception::calib::parse_opencv_calibration;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = parse_opencv_calibration(text, Path::new("fuzz-cv.yaml"));
});
