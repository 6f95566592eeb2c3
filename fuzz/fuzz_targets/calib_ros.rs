//! ROS `camera_info` calibration YAML: parse and validate into a camera model, or a
//! `ConfigError`.
#![no_main]
use std::path::Path;

use brule::config::parse_yaml;
use brule::perception::calib::RosCalibration;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let file = Path::new("fuzz-cam.yaml");
    if let Ok(cal) = parse_yaml::<RosCalibration>(text, file)
        && let Ok(model) = cal.to_model(file)
    {
        // A model that loaded must project and unproject without panicking.
        let c = nalgebra::Point2::new(model.cx, model.cy);
        let _ = model.unproject(c).and_then(|ray| model.project(&ray));
    }
});
