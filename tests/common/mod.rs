//! What the tests that run `brule` processes share (tests/hil.rs, tests/spot_hil.rs): a child
//! that dies with the test, waiting for it with a deadline, and reading its output.

use std::io::Read as _;
use std::path::Path;
use std::process::Child;
use std::time::{Duration, Instant};

/// A child process that is killed if the test ends early.
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Waits for the process to exit until `deadline`; its status and stdout. Past the deadline
/// the test fails with the process's stderr (`dir/<what>.stderr`).
pub fn wait(p: &mut Proc, deadline: Instant, what: &str, dir: &Path) -> (bool, String) {
    loop {
        if let Some(status) = p.0.try_wait().expect("try_wait") {
            let mut out = String::new();
            if let Some(mut s) = p.0.stdout.take() {
                s.read_to_string(&mut out).expect("stdout");
            }
            return (status.success(), out);
        }
        if Instant::now() > deadline {
            panic!(
                "{what} did not finish in time; stderr:\n{}",
                stderr_of(dir, what)
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The stderr a process named `name` left in `dir` (`<name>.stderr`), empty if none.
pub fn stderr_of(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(format!("{name}.stderr"))).unwrap_or_default()
}

/// Every `*.stderr` file in `dir`, concatenated (a trial's simulators), empty if none.
pub fn stderr_files(dir: &Path) -> String {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "stderr"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
        .collect()
}

/// The number after `key` in `text` (`key 0.123 m`).
pub fn number_after(text: &str, key: &str) -> f64 {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("no `{key}` in:\n{text}"));
    text[at + key.len()..]
        .split_whitespace()
        .next()
        .and_then(|w| w.trim_end_matches([',', ';']).parse().ok())
        .unwrap_or_else(|| panic!("no number after `{key}` in:\n{text}"))
}

/// How many times slower than native this machine runs the test binaries: the environment's
/// `BRULE_TEST_SLOWDOWN` (`.ci/aarch64-tests.sh` sets it under qemu-user), else 1. Tests of
/// real-time processes multiply their wall-clock deadlines by it; nothing else changes.
pub fn slowdown() -> f64 {
    std::env::var("BRULE_TEST_SLOWDOWN")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|k| k.is_finite() && *k >= 1.0)
        .unwrap_or(1.0)
}
