//! `brule log recover IN OUT`: rewrite a run log the writer never finished (kill -9, power
//! loss) into a valid, indexed MCAP with every complete message, for the standard readers
//! (`mcap`, rosbags, `ros2 bag`, Foxglove) that need the index.
use std::path::PathBuf;
use std::process::ExitCode;

use crate::runlog::recover_log;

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
            let r = recover_log(&a.input, &a.output, a.force)?;
            let mut out = std::io::stdout().lock();
            let damage = match &r.damage {
                Some(why) => format!("damaged: {why}"),
                None => "the input was a finished log".to_string(),
            };
            std::io::Write::write_all(
                &mut out,
                format!(
                    "{}: {damage}\nwrote {}: {} messages ({} from the unfinished last chunk), {} chunks read, {} metadata records\n",
                    r.input.display(),
                    r.output.display(),
                    r.messages,
                    r.salvaged_messages,
                    r.chunks,
                    r.metadata_records
                )
                .as_bytes(),
            )
            .map_err(|e| anyhow::anyhow!("writing to stdout: {e}"))?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
