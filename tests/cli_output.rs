//! The `brule` binary's output failures: a full disk on stdout is an error with a message and a
//! non-zero exit, not a panic; an existing run log is not replaced without `--overwrite`.

use std::path::Path;
use std::process::{Command, Stdio};

fn brule() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_brule"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn a_full_stdout_is_a_clear_error_not_a_panic() {
    if !Path::new("/dev/full").exists() {
        eprintln!("SKIPPED: no /dev/full on this system");
        return;
    }
    for args in [
        &["plan", "--map", "maps/mutex-stress.yaml"][..],
        &["plan", "--map", "maps/mutex-stress.yaml", "--json"],
    ] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = brule()
            .args(args)
            .stdout(Stdio::from(full))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("writing to stdout") && err.contains("No space left"),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn an_existing_run_log_is_not_replaced_without_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    std::fs::write(&log, b"an earlier run").unwrap();
    let out = brule()
        .args([
            "run",
            "launch-configs/sim-killian.yaml",
            "--realtime",
            "false",
        ])
        .arg("--log")
        .arg(&log)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("already exists") && err.contains("--overwrite"),
        "{err}"
    );
    assert_eq!(std::fs::read(&log).unwrap(), b"an earlier run");
}
