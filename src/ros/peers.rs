//! What the DDS and interoperability tests need from their surroundings, in one place: a private
//! network namespace ([`super::netns`]) and third-party peers (a Python with `cyclonedds` or
//! `rosbags`). When something is missing, a test calls [`skip_test`]: on a developer machine it
//! prints `SKIPPED <test>: <why>` and the test returns; under `CI=true` it fails instead, so a CI
//! run whose peers went missing (a failed `pip install`, no `unshare -n`) cannot pass silently.
//!
//! What flows in: the `CI` environment variable, candidate Python interpreters. What flows out:
//! a verdict (`Ok` or the reason) and, for [`skip_test`], a panic under CI.

use std::path::PathBuf;
use std::process::{Command, Stdio};

/// True when the `CI` environment variable says this is a CI run (`true` or `1`, any case):
/// the convention of GitHub Actions, GitLab CI and most others.
pub fn running_in_ci() -> bool {
    ci_value_means_ci(std::env::var("CI").ok().as_deref())
}

/// Whether a value of `CI` means "this is a CI run".
pub fn ci_value_means_ci(value: Option<&str>) -> bool {
    value.is_some_and(|v| {
        let v = v.trim();
        v.eq_ignore_ascii_case("true") || v == "1"
    })
}

/// Reports that `test` cannot run because of `why`. Outside CI it prints `SKIPPED test: why` on
/// stderr and returns (the caller then returns). Under `CI=true` it panics with the same text:
/// a skipped interop test in CI is a failure, not a pass. Meant for tests only.
pub fn skip_test(test: &str, why: &str) {
    if running_in_ci() {
        panic!("{test}: cannot run under CI=true: {why} (CI must provide it; see .ci/test)");
    }
    eprintln!("SKIPPED {test}: {why}");
}

/// `true` if this process is in a private network namespace with a working `lo` (where DDS
/// tests may run); otherwise reports the reason through [`skip_test`] and returns `false`.
pub fn in_private_netns(test: &str) -> bool {
    match super::netns::check_private_loopback_netns() {
        Ok(()) => true,
        Err(why) => {
            skip_test(test, &why.to_string());
            false
        }
    }
}

/// The first Python interpreter that can `import module`, tried in order: `$env_var`, then each
/// of `fallbacks` (paths relative to the crate root are the caller's business). `Err` lists
/// what was tried and how to provide one.
pub fn python_with(
    module: &str,
    env_var: &str,
    fallbacks: &[PathBuf],
) -> Result<PathBuf, NoPython> {
    let mut candidates: Vec<PathBuf> = Vec::new();
    if let Some(p) = std::env::var_os(env_var) {
        candidates.push(PathBuf::from(p));
    }
    candidates.extend(fallbacks.iter().cloned());
    for py in &candidates {
        let ok = Command::new(py)
            .args(["-c", &format!("import {module}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            return Ok(py.clone());
        }
    }
    Err(NoPython {
        module: module.to_string(),
        tried: candidates,
        env_var: env_var.to_string(),
    })
}

/// No Python interpreter could import the module a peer test needs.
#[derive(Debug, thiserror::Error)]
#[error(
    "no Python that can `import {module}` among {tried:?} (set {env_var}, or \
     `python3 -m venv target/pyvenv && target/pyvenv/bin/pip install cyclonedds rosbags`)"
)]
pub struct NoPython {
    /// The module.
    pub module: String,
    /// The interpreters tried, in order.
    pub tried: Vec<PathBuf>,
    /// The environment variable that names one.
    pub env_var: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ci_values_are_read_like_ci_services_set_them() {
        for yes in ["true", "TRUE", "True", "1", " true "] {
            assert!(ci_value_means_ci(Some(yes)), "{yes:?}");
        }
        for no in ["false", "0", "", "yes-ish"] {
            assert!(!ci_value_means_ci(Some(no)), "{no:?}");
        }
        assert!(!ci_value_means_ci(None));
    }

    #[test]
    fn a_missing_python_module_is_reported_with_what_was_tried() {
        let e = python_with(
            "surely_no_such_module_brule",
            "BRULE_TEST_NO_SUCH_VAR",
            &[PathBuf::from("/nonexistent/python")],
        )
        .unwrap_err();
        assert_eq!(e.tried, vec![PathBuf::from("/nonexistent/python")]);
        let text = e.to_string();
        assert!(
            text.contains("surely_no_such_module_brule") && text.contains("/nonexistent/python"),
            "{text}"
        );
    }

    /// Under CI the skip is a failure; outside CI it returns. Which branch runs depends on the
    /// environment of this test process, so both are checked against `running_in_ci`.
    #[test]
    fn skipping_fails_exactly_under_ci() {
        let r = std::panic::catch_unwind(|| skip_test("probe", "nothing missing really"));
        assert_eq!(r.is_err(), running_in_ci());
    }
}
