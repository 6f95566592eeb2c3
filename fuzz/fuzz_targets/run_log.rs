//! Run logs (MCAP): any bytes give a typed log (possibly marked unfinished) or a
//! `RunLogError`, with memory bounded by the input, never an abort inside the mcap crate.
#![no_main]
use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = brule::runlog::parse_run_log(data, Path::new("fuzz.mcap"));
});
