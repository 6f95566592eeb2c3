//! One file per `brule` subcommand: argument parsing (clap) and wiring of library pieces.
//! Each exposes `Args` (or `Command`) and `run(..) -> anyhow::Result<ExitCode>`.

pub mod analyze;
pub mod calibrate;
pub mod detect;
pub mod experiment;
pub mod log;
pub mod netns;
pub mod plan;
pub mod run;
pub mod self_exe;
pub mod simulate;
pub mod soak;
pub mod trial;

/// Logs to stderr through `tracing`; `RUST_LOG` overrides the default level (info, with the
/// DDS stack's shutdown noise silenced, and the pipeline's progress lines at warn: `brule run`
/// prints those on stdout itself). Colour codes only when stderr is a terminal, so that
/// redirected logs are plain text.
pub fn init_tracing() {
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new(
            "info,brule::runtime::stages=warn,rustdds=off,ros2_client=warn",
        )
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .try_init();
}

/// `command` and every subcommand under it with negative numbers accepted as option values,
/// so `--max-sensor-range-m -1` reaches its range check (and `--start-heading-rad -0.5` works)
/// instead of being read as an unknown option. `brule`'s `main` builds its parser with this.
pub fn allow_negative_numbers(command: clap::Command) -> clap::Command {
    let names: Vec<String> = command
        .get_subcommands()
        .map(|c| c.get_name().to_string())
        .collect();
    let mut command = command.allow_negative_numbers(true);
    for name in names {
        command = command.mut_subcommand(name, allow_negative_numbers);
    }
    command
}

/// Writes `text` to stdout and flushes it, so that a failed write is an error instead of the
/// panic `println!` gives (a full disk: `brule plan ... > /mnt/full/plan.txt`). A closed pipe
/// (`brule plan ... | head`) is not an error: the reader has what it wanted.
pub fn write_stdout(text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(anyhow::Error::new(e).context("writing to stdout")),
    }
}

/// An error and its causes on one line, each cause once: most of the crate's errors already
/// say their cause (`file: cannot read file: No such file or directory`), and anyhow's `{:#}`
/// would repeat it; a cause the message does not contain is appended after `: `.
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}

/// Refuses to replace an existing output file unless `overwrite` is set (`--overwrite`):
/// a run log or a trial's output is results, and is not lost to a repeated command line.
pub fn check_overwrite(path: &std::path::Path, overwrite: bool) -> anyhow::Result<()> {
    if !overwrite && std::fs::symlink_metadata(path).is_ok() {
        anyhow::bail!(
            "{} already exists; pass --overwrite to replace it, or choose another path",
            path.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_error_says_each_cause_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory");
        let e = anyhow::Error::new(crate::config::ConfigError::Io {
            file: "x.yaml".into(),
            source: io,
        });
        assert_eq!(
            super::error_text(&e),
            "x.yaml: cannot read file: No such file or directory"
        );
        let wrapped = e.context("loading the launch");
        assert_eq!(
            super::error_text(&wrapped),
            "loading the launch: x.yaml: cannot read file: No such file or directory"
        );
    }

    use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

    #[derive(Parser)]
    struct Cli {
        #[command(subcommand)]
        command: Sub,
    }

    #[derive(Subcommand)]
    enum Sub {
        Plan(super::plan::Args),
        Trial(super::trial::Args),
    }

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        let m = super::allow_negative_numbers(Cli::command()).try_get_matches_from(args)?;
        Cli::from_arg_matches(&m)
    }

    #[test]
    fn negative_numbers_are_values_without_an_equals_sign() {
        let cli = parse(&[
            "brule",
            "plan",
            "--map",
            "m.yaml",
            "--max-sensor-range-m",
            "-1",
            "--start-heading-rad",
            "-0.5",
        ])
        .unwrap_or_else(|e| panic!("{e}"));
        let Sub::Plan(a) = cli.command else {
            panic!("not plan")
        };
        assert_eq!(a.max_sensor_range_m, Some(-1.0));
        assert_eq!(a.start_heading_rad, Some(-0.5));
        let cli = parse(&["brule", "trial", "c.yaml", "--odometry-drift-scale", "-2"]).unwrap();
        let Sub::Trial(a) = cli.command else {
            panic!("not trial")
        };
        assert_eq!(a.odometry_drift_scale, -2.0);
    }

    /// One planner type, one spelling: the command line, configs (serde) and logs (`name`).
    #[test]
    fn planner_kinds_have_one_name_everywhere() {
        use crate::planning::PlannerKind;
        let cli = parse(&[
            "brule",
            "trial",
            "c.yaml",
            "--planners",
            "brule,brule-e,brm-optimistic",
        ])
        .unwrap();
        let Sub::Trial(a) = cli.command else {
            panic!("not trial")
        };
        assert_eq!(
            a.planners,
            [
                PlannerKind::Brule,
                PlannerKind::BruleE,
                PlannerKind::BrmOptimistic
            ]
        );
        for k in a.planners {
            let yaml: PlannerKind =
                crate::config::parse_yaml(k.name(), std::path::Path::new("k.yaml")).unwrap();
            assert_eq!(yaml, k);
            assert_eq!(k.name().parse::<PlannerKind>(), Ok(k));
            assert_eq!(k.to_string(), k.name());
        }
        let e = "brule_e".parse::<PlannerKind>().unwrap_err();
        assert_eq!(e.0, "brule_e");
        assert!(e.to_string().contains("brule-e"), "{e}");
    }

    #[test]
    fn out_of_range_command_line_numbers_are_errors_not_panics() {
        let map = concat!(env!("CARGO_MANIFEST_DIR"), "/maps/mutex-stress.yaml");
        for (flag, value, want) in [
            ("--timeout-s", "1e20", "--timeout-s"),
            ("--timeout-s", "-1", "--timeout-s"),
            ("--max-sensor-range-m", "-1", "--max-sensor-range-m"),
            ("--connection-radius-m", "inf", "--connection-radius-m"),
            ("--start-heading-rad", "NaN", "--start-heading-rad"),
        ] {
            let cli = parse(&["brule", "plan", "--map", map, flag, value]).unwrap();
            let Sub::Plan(a) = cli.command else {
                panic!("not plan")
            };
            let e = super::plan::run(a).unwrap_err().to_string();
            assert!(e.contains(want), "{flag} {value}: {e}");
        }
        for size in ["0", "100001", "1000000000"] {
            let e = parse(&["brule", "plan", "--map", map, "--size", size])
                .err()
                .unwrap_or_else(|| panic!("--size {size} accepted"))
                .to_string();
            assert!(e.contains("--size"), "{e}");
        }
        for runs in ["0", "10001"] {
            assert!(parse(&["brule", "trial", "c.yaml", "--runs", runs]).is_err());
        }
    }

    #[test]
    fn an_existing_output_is_not_replaced_unless_asked() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("run.mcap");
        assert!(super::check_overwrite(&p, false).is_ok());
        std::fs::write(&p, b"x").unwrap();
        let e = super::check_overwrite(&p, false).unwrap_err().to_string();
        assert!(e.contains("run.mcap") && e.contains("--overwrite"), "{e}");
        assert!(super::check_overwrite(&p, true).is_ok());
    }
}
