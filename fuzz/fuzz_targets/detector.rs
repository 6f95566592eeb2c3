//! The image-to-detector boundary: arbitrary width, height, stride and bytes. `ImageView::new`
//! must refuse every inconsistent layout; whatever it accepts libapriltag must process
//! without reading outside the buffer.
#![no_main]
use std::sync::Mutex;

use brule::perception::{Detector, DetectorConfig, FamilyKind, ImageView};
use libfuzzer_sys::fuzz_target;

static DETECTOR: Mutex<Option<Detector>> = Mutex::new(None);

fuzz_target!(|data: &[u8]| {
    if data.len() < 6 {
        return;
    }
    // Sizes up to 1023 px keep each run fast; the checks are the same at any size.
    let width = usize::from(u16::from_le_bytes([data[0], data[1]]) & 0x3ff);
    let height = usize::from(u16::from_le_bytes([data[2], data[3]]) & 0x3ff);
    let stride = width + usize::from(data[4]);
    let family = FamilyKind::ALL[usize::from(data[5]) % FamilyKind::ALL.len()];
    let pixels = &data[6..];
    let Ok(view) = ImageView::new(width, height, stride, pixels) else {
        return;
    };
    let mut guard = DETECTOR.lock().unwrap_or_else(|e| e.into_inner());
    let config = DetectorConfig {
        family,
        ..DetectorConfig::default()
    };
    if guard.as_ref().map(|d| d.config().family) != Some(family) {
        *guard = Detector::new(config).ok();
    }
    if let Some(detector) = guard.as_mut() {
        let _ = detector.detect(&view);
    }
});
