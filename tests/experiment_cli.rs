//! `brule experiment run` killed halfway and resumed, through the built binary.

// Test harness: a failed unwrap/expect here is a failed test, not a panic on input
// (clippy.toml lets `#[test]` fns unwrap; this covers the helpers too).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// A manifest over copies of the shipped stress maps (fast to plan on).
fn tiny_envs(dir: &Path) -> PathBuf {
    let envs = dir.join("envs");
    std::fs::create_dir_all(envs.join("env")).unwrap();
    let maps = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps");
    let mut manifest =
        String::from("generator_seed: 0\nsemantic: paper\ncluster_box: centered\nenvironments:\n");
    for (i, (file, family)) in [
        ("mutex-stress.yaml", "mutex"),
        ("independent-stress.yaml", "independent"),
    ]
    .iter()
    .enumerate()
    {
        std::fs::copy(maps.join(file), envs.join("env").join(file)).unwrap();
        manifest.push_str(&format!(
            "  - name: {i:02}-{family}\n    family: {family}\n    map: env/{file}\n    num_landmarks: 2\n    start_goal_seed: {}\n    evaluation_seed: {}\n    params: {{}}\n",
            7 + i,
            9 + i
        ));
    }
    std::fs::write(envs.join("manifest.yaml"), manifest).unwrap();
    envs
}

fn run_cmd(envs: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_brule"));
    c.args(["experiment", "run", "--tier", "smoke", "--envs"])
        .arg(envs)
        .arg("--out")
        .arg(out)
        .args([
            "--only",
            "mutex,independent",
            "--max-envs-per-family",
            "0",
            "--trials",
            "15",
            "--sizes",
            "1,2",
            "--eval-samples",
            "8",
            "--threads",
            "1",
            "--quiet",
        ]);
    c
}

fn complete_lines(text: &str) -> Vec<String> {
    let end = text.rfind('\n').map_or(0, |i| i + 1);
    text[..end].lines().map(str::to_string).collect()
}

#[test]
fn a_killed_run_resumes_without_recomputing_finished_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    let out = tmp.path().join("out");
    let results = out.join("results.csv");
    let total_rows = 2 * 15 * 6; // optimistic, BRULE K = 1, 2, BRULE-E N = 1, 2, privileged
    let mut child = run_cmd(&envs, &out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Killed once some rows are written (however long they take: qemu is 10-30x slower), or
    // when it ended by itself (then the check below reports that it was not interrupted).
    loop {
        let n = std::fs::read_to_string(&results)
            .map(|t| complete_lines(&t).len())
            .unwrap_or(0);
        if n > 10 || child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let at_kill = complete_lines(&std::fs::read_to_string(&results).unwrap());
    let done = at_kill.len() - 1;
    assert!(
        done > 0 && done < total_rows,
        "the run should be interrupted halfway ({done} of {total_rows} rows)"
    );
    let out_text = run_cmd(&envs, &out).output().unwrap();
    assert!(
        out_text.status.success(),
        "{}",
        String::from_utf8_lossy(&out_text.stderr)
    );
    let stdout = String::from_utf8_lossy(&out_text.stdout);
    assert!(
        stdout.contains(&format!(
            "wrote {} rows, skipped {done} already done",
            total_rows - done
        )),
        "{stdout}"
    );
    let after = complete_lines(&std::fs::read_to_string(&results).unwrap());
    assert_eq!(
        &after[..at_kill.len()],
        &at_kill[..],
        "finished rows changed"
    );
    assert_eq!(after.len() - 1, total_rows);
    let mut keys: Vec<String> = after[1..]
        .iter()
        .map(|l| l.split(',').take(5).collect::<Vec<_>>().join(","))
        .collect();
    keys.sort();
    keys.dedup();
    assert_eq!(keys.len(), total_rows, "duplicate rows after resume");
    // The values, not only the keys: the resumed run equals an uninterrupted one in every
    // column but the wall time (evaluations do not depend on which plans came before).
    let fresh_out = tmp.path().join("fresh");
    let fresh = run_cmd(&envs, &fresh_out).output().unwrap();
    assert!(fresh.status.success());
    let fresh_lines =
        complete_lines(&std::fs::read_to_string(fresh_out.join("results.csv")).unwrap());
    assert_eq!(fresh_lines[0], after[0]);
    let time_col = after[0]
        .split(',')
        .position(|c| c == "plan_time_s")
        .unwrap();
    let timeless = |lines: &[String]| {
        let mut v: Vec<String> = lines[1..]
            .iter()
            .map(|l| {
                let mut cols: Vec<&str> = l.split(',').collect();
                cols[time_col] = "";
                cols.join(",")
            })
            .collect();
        v.sort();
        v
    };
    assert_eq!(timeless(&after), timeless(&fresh_lines));
}

#[test]
fn report_and_resume_refuse_a_repeated_row_naming_the_file_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    let out = tmp.path().join("out");
    let first = Command::new(env!("CARGO_BIN_EXE_brule"))
        .args(["experiment", "run", "--tier", "smoke", "--envs"])
        .arg(&envs)
        .arg("--out")
        .arg(&out)
        .args([
            "--only",
            "mutex",
            "--trials",
            "1",
            "--sizes",
            "1",
            "--eval-samples",
            "4",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let results = out.join("results.csv");
    let text = std::fs::read_to_string(&results).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // Row 2 again at the end (line 5 + 1): a repeat; then a conflicting copy.
    for (name, extra) in [
        ("repeat", lines[2].to_string()),
        ("conflict", lines[2].replacen(",ok,", ",unreachable,", 1)),
    ] {
        std::fs::write(&results, format!("{text}{extra}\n")).unwrap();
        let line = lines.len() + 1;
        let report = Command::new(env!("CARGO_BIN_EXE_brule"))
            .args(["experiment", "report", "--in"])
            .arg(&results)
            .arg("--out")
            .arg(tmp.path().join("report"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&report.stderr);
        assert!(!report.status.success(), "{name}: report accepted it");
        assert!(
            err.contains("results.csv")
                && err.contains(&format!("line {line}"))
                && err.contains(":3"),
            "{name}: {err}"
        );
        let resume = Command::new(env!("CARGO_BIN_EXE_brule"))
            .args(["experiment", "run", "--tier", "smoke", "--envs"])
            .arg(&envs)
            .arg("--out")
            .arg(&out)
            .args([
                "--only",
                "mutex",
                "--trials",
                "1",
                "--sizes",
                "1",
                "--eval-samples",
                "4",
                "--quiet",
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&resume.stderr);
        assert!(!resume.status.success(), "{name}: resume accepted it");
        assert!(err.contains(&format!("line {line}")), "{name}: {err}");
    }
}

#[test]
fn out_of_range_overrides_are_refused_with_the_flag_named() {
    let tmp = tempfile::tempdir().unwrap();
    let envs = tiny_envs(tmp.path());
    for (flag, value) in [
        ("--eval-samples", "2000000"),
        ("--eval-samples", "0"),
        ("--trials", "0"),
        ("--trials", "10000000000"),
        ("--sizes", "0"),
        ("--sizes", "1,1000000000"),
        ("--sizes", "1,1"),
        ("--plan-timeout-s", "1e308"),
        ("--plan-timeout-s", "0"),
        ("--threads", "10000"),
        ("--threads", "0"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_brule"))
            .args(["experiment", "run", "--tier", "smoke", "--envs"])
            .arg(&envs)
            .arg("--out")
            .arg(tmp.path().join("out"))
            .args([flag, value, "--quiet"])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{flag} {value} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag), "{flag} {value}: {err}");
    }
}
