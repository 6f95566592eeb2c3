//! Map files: any text must load or give a `ConfigError`, never panic or hang.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = brule::map::Map::parse(text, Path::new("fuzz-map.yaml"));
    }
});
