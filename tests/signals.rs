//! `brule run` and `brule trial` on the simulated robot in real time, stopped by SIGTERM and
//! SIGHUP: each must command the robot to stop, close its log (readable by the run-log
//! reader, ending with a zero command) and exit with 128 + the signal number.

// Test harness: a failed unwrap/expect here is a failed test, not a panic on input
// (clippy.toml lets `#[test]` fns unwrap; this covers the helpers too).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use brule::runlog::read_run_log;

const BIN: &str = env!("CARGO_BIN_EXE_brule");

fn killian() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("launch-configs/sim-killian.yaml")
        .display()
        .to_string()
}

/// Reads the child's stdout until a line contains `needle` (the run is under way then).
fn wait_for_line(child: &mut Child, needle: &str) -> Vec<String> {
    let stdout = child.stdout.take().expect("stdout is piped");
    let (tx, rx) = std::sync::mpsc::channel();
    // Drains stdout to the end (a closed pipe would make the child's next print fail).
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut seen = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(300);
    while Instant::now() < deadline {
        match rx.recv_timeout(Duration::from_secs(1)) {
            Ok(line) => {
                let found = line.contains(needle);
                seen.push(line);
                if found {
                    return seen;
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    panic!("never saw {needle:?} on stdout; saw {seen:?}");
}

fn send(child: &Child, signal: &str) {
    let ok = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .expect("kill runs")
        .success();
    assert!(ok, "kill -{signal} failed");
}

/// Waits for the child to exit (it must within `limit`), returning its exit code.
fn exit_code(child: &mut Child, limit: Duration) -> Option<i32> {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return status.code();
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("the process did not exit within {limit:?} of the signal");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The log is complete and its last command is a stop, stamped at or after every other.
fn check_log_ends_with_a_stop(path: &Path) {
    let data = read_run_log(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(data.final_plan().is_some(), "the plan is in the log");
    assert!(!data.odometry.is_empty());
    let last = data.commands.last().expect("commands in the log");
    assert!(last.is_zero(), "last command {last:?}");
    assert!(
        data.commands.iter().all(|c| c.stamp <= last.stamp),
        "the stop is the last command"
    );
}

fn run_then_signal(signal: &str, expected_code: i32) {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let mut child = Command::new(BIN)
        .args(["run", &killian(), "--realtime", "true", "--log"])
        .arg(&log)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("brule runs");
    // Once the plan is printed the robot is driving.
    wait_for_line(&mut child, "plan: nodes");
    std::thread::sleep(Duration::from_millis(500));
    send(&child, signal);
    assert_eq!(
        exit_code(&mut child, Duration::from_secs(30)),
        Some(expected_code)
    );
    check_log_ends_with_a_stop(&log);
}

#[test]
fn sigterm_stops_brule_run_closes_the_log_and_exits_143() {
    run_then_signal("TERM", 143);
}

#[test]
fn sighup_stops_brule_run_like_ctrl_c_and_exits_129() {
    run_then_signal("HUP", 129);
}

#[test]
fn sigterm_stops_brule_trial_with_its_logs_closed_and_exits_143() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("trial");
    let mut child = Command::new(BIN)
        .args([
            "trial",
            &killian(),
            "--planners",
            "brule",
            "--runs",
            "6",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("brule runs");
    // The first run's log appears once the run has started.
    let deadline = Instant::now() + Duration::from_secs(300);
    let logs = out.join("logs");
    while std::fs::read_dir(&logs).map_or(true, |mut d| d.next().is_none()) {
        assert!(Instant::now() < deadline, "no run log appeared");
        std::thread::sleep(Duration::from_millis(20));
    }
    send(&child, "TERM");
    assert_eq!(exit_code(&mut child, Duration::from_secs(60)), Some(143));
    // Every run started is stopped with its log closed: the reader reads each to the end,
    // and the trial ended there (no analysis of a partial trial).
    for entry in std::fs::read_dir(&logs).unwrap() {
        let path = entry.unwrap().path();
        let data = read_run_log(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let last = data.commands.last().expect("commands in the log");
        assert!(last.is_zero(), "{}: last command {last:?}", path.display());
    }
    assert!(
        !out.join("analysis").exists(),
        "the trial went on to the analysis"
    );
}
