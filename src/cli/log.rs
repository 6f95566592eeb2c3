//! `brule log recover IN OUT`: rewrite a run log the writer never finished (kill -9, power
//! loss) into a valid, indexed MCAP with every complete message, for the standard readers
//! (`mcap`, rosbags, `ros2 bag`, Foxglove) that need the index.
use std::path::PathBuf;
use std::process::ExitCode;

use crate::runlog::{RecoverReport, recover_log};

/// `brule log ...`.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Rewrite a damaged or unfinished run log into a valid, indexed one.
    Recover(RecoverArgs),
}

/// Arguments of `brule log recover`.
#[derive(clap::Args, Debug)]
pub struct RecoverArgs {
    /// The damaged log.
    pub input: PathBuf,
    /// Where to write the recovered log (must not exist, unless --force).
    pub output: PathBuf,
    /// Overwrite OUTPUT if it exists.
    #[arg(long)]
    pub force: bool,
}

/// Runs a `log` subcommand.
pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Recover(a) => {
            // A log with nothing recoverable is an error (non-zero exit), not an empty output.
            let r = recover_log(&a.input, &a.output, a.force)?;
            super::write_stdout(&report(&r))?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// What `brule log recover` prints: what was kept, then each damaged stretch and what it lost.
fn report(r: &RecoverReport) -> String {
    let mut s = String::new();
    let state = match (&r.damage, r.damaged.is_empty()) {
        (Some(why), _) => format!("unfinished: {why}"),
        (None, false) => "damaged".to_string(),
        (None, true) => "the input was a finished log".to_string(),
    };
    s.push_str(&format!("{}: {state}\n", r.input.display()));
    s.push_str(&format!(
        "wrote {}: kept {} messages ({} from the unfinished last chunk), {} intact chunks read, {} metadata records\n",
        r.output.display(),
        r.messages,
        r.salvaged_messages,
        r.chunks,
        r.metadata_records
    ));
    if !r.damaged.is_empty() {
        let known: Option<u64> = r.damaged.iter().map(|d| d.lost_messages()).sum();
        let total = known.map_or_else(|| "an unknown number of".to_string(), |n| n.to_string());
        s.push_str(&format!(
            "lost: {} damaged regions, {total} messages\n",
            r.damaged.len()
        ));
        for d in &r.damaged {
            s.push_str(&format!("  {d}\n"));
        }
    }
    if r.unknown_channel_messages > 0 {
        s.push_str(&format!(
            "lost: {} messages of intact chunks whose channel record was lost\n",
            r.unknown_channel_messages
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::runlog::DamagedRegion;

    #[test]
    fn the_report_says_what_was_kept_and_what_each_gap_lost() {
        let r = RecoverReport {
            input: PathBuf::from("in.mcap"),
            output: PathBuf::from("out.mcap"),
            messages: 700,
            salvaged_messages: 0,
            chunks: 7,
            metadata_records: 1,
            damage: None,
            damaged: vec![
                DamagedRegion {
                    start: 100,
                    end: 2600,
                    reason: "chunk at byte 100: Chunk CRC failed".into(),
                    time_range: Some((1_500_000_000, 2_000_000_000)),
                    lost: Some(BTreeMap::from([
                        ("/odom".to_string(), 50),
                        ("/tf".to_string(), 50),
                    ])),
                },
                DamagedRegion {
                    start: 9000,
                    end: 9100,
                    reason: "record at byte 9000 is not well formed".into(),
                    time_range: None,
                    lost: None,
                },
            ],
            unknown_channel_messages: 0,
        };
        let text = report(&r);
        assert!(text.contains("in.mcap: damaged"), "{text}");
        assert!(text.contains("kept 700 messages"), "{text}");
        assert!(
            text.contains("2 damaged regions, an unknown number of messages"),
            "{text}"
        );
        assert!(
            text.contains("bytes 100..2600 (2500 bytes): chunk at byte 100: Chunk CRC failed; log time 1.500..2.000 s; lost 100 messages (/odom 50, /tf 50)"),
            "{text}"
        );
        assert!(text.contains("messages lost: unknown"), "{text}");
    }
}
