//! How `brule` starts another `brule` (the simulator of a `--hil` trial, the trial itself again
//! inside a private network namespace): the same build, started the same way this one was.
//!
//! `std::env::current_exe()` is not always that. The Xavier bundle starts its binary through
//! the bundled dynamic loader (`lib/ld-linux-aarch64.so.1 --library-path lib bin/brule-jazzy`),
//! and then the kernel's idea of this process's executable is the loader: starting it with
//! `simulate ...` asks the loader to load a program called `simulate` (exit 127). Under
//! qemu-user, `current_exe()` is the aarch64 binary, which the host kernel cannot execute. So
//! the launcher that started this process says how to start it again, in [`BRULE_EXE_ENV`]
//! (the bundle's `brule` script, the qemu test launcher of `.ci/aarch64`); without it,
//! `current_exe()` is used, and refused when it is a dynamic loader rather than `brule`.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// The environment variable naming the command that starts this same `brule` (a launcher
/// script or the binary), set by whatever started it in a way `current_exe()` cannot repeat.
/// Children inherit it, so a child's children are started the same way too.
pub const BRULE_EXE_ENV: &str = "BRULE_EXE";

/// Why this process cannot start itself again.
#[derive(Debug, thiserror::Error)]
pub enum SelfExeError {
    /// `current_exe()` failed (no `/proc`, the binary deleted).
    #[error("cannot find this brule's own executable to start `brule {what}`: {source}")]
    CurrentExe {
        /// The subcommand that was to be started.
        what: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// This process was started through a dynamic loader, which `current_exe()` returns.
    #[error(
        "cannot start `brule {what}`: this brule was started through the dynamic loader {} \
         (as the Xavier bundle does), so its own executable is the loader; set {BRULE_EXE_ENV} \
         to the command that starts brule (the bundle's `brule` script sets it)",
        loader.display()
    )]
    StartedThroughLoader {
        /// The subcommand that was to be started.
        what: String,
        /// What `current_exe()` returned.
        loader: PathBuf,
    },
}

/// The command that starts this same `brule` again, to run `brule <what>`: [`BRULE_EXE_ENV`]
/// if set and not empty, else `current_exe()` unless that is a dynamic loader.
pub fn brule_executable(what: &str) -> Result<PathBuf, SelfExeError> {
    let from_env = std::env::var_os(BRULE_EXE_ENV);
    let current = std::env::current_exe();
    choose(what, from_env.as_deref(), current)
}

/// [`brule_executable`] on given inputs (the environment's value, `current_exe()`'s answer).
fn choose(
    what: &str,
    from_env: Option<&OsStr>,
    current: std::io::Result<PathBuf>,
) -> Result<PathBuf, SelfExeError> {
    if let Some(exe) = from_env.filter(|v| !v.is_empty()) {
        return Ok(PathBuf::from(exe));
    }
    let exe = current.map_err(|source| SelfExeError::CurrentExe {
        what: what.to_string(),
        source,
    })?;
    if is_dynamic_loader(&exe) {
        return Err(SelfExeError::StartedThroughLoader {
            what: what.to_string(),
            loader: exe,
        });
    }
    Ok(exe)
}

/// Whether `path` names a glibc or musl dynamic loader (`ld-linux-aarch64.so.1`,
/// `ld-linux-x86-64.so.2`, `ld-musl-aarch64.so.1`, `ld.so`), by its file name.
fn is_dynamic_loader(path: &Path) -> bool {
    let Some(name) = path.file_name().and_then(OsStr::to_str) else {
        return false;
    };
    name == "ld.so"
        || ((name.starts_with("ld-linux") || name.starts_with("ld-musl")) && name.contains(".so"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_launchers_word_wins_then_the_executable() {
        let bin = || Ok(PathBuf::from("/opt/brule/bin/brule-jazzy"));
        let launcher = OsStr::new("/opt/brule/brule");
        assert_eq!(
            choose("simulate", Some(launcher), bin()).unwrap(),
            PathBuf::from(launcher)
        );
        assert_eq!(
            choose("simulate", None, bin()).unwrap(),
            PathBuf::from("/opt/brule/bin/brule-jazzy")
        );
        // An empty value is no value.
        assert_eq!(
            choose("simulate", Some(OsStr::new("")), bin()).unwrap(),
            PathBuf::from("/opt/brule/bin/brule-jazzy")
        );
    }

    #[test]
    fn a_brule_started_through_the_loader_needs_the_launchers_word() {
        for loader in [
            "/opt/brule/lib/ld-linux-aarch64.so.1",
            "/lib64/ld-linux-x86-64.so.2",
            "/lib/ld-musl-aarch64.so.1",
        ] {
            let e = choose("simulate", None, Ok(PathBuf::from(loader))).unwrap_err();
            let text = e.to_string();
            assert!(
                text.contains(BRULE_EXE_ENV) && text.contains(loader),
                "{text}"
            );
            assert!(text.contains("brule simulate"), "{text}");
            let given = choose(
                "simulate",
                Some(OsStr::new("/opt/brule/brule")),
                Ok(PathBuf::from(loader)),
            );
            assert_eq!(given.unwrap(), PathBuf::from("/opt/brule/brule"));
        }
        // Names that merely look alike are executables.
        for exe in [
            "/usr/bin/ldd",
            "/opt/ld-linux-tools/brule",
            "/usr/bin/brule",
        ] {
            assert!(!is_dynamic_loader(Path::new(exe)), "{exe}");
        }
        let e = choose(
            "trial",
            None,
            Err(std::io::Error::from(std::io::ErrorKind::NotFound)),
        )
        .unwrap_err();
        assert!(e.to_string().contains("brule trial"), "{e}");
    }
}
