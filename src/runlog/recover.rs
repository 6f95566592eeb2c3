//! Recovering a run log the writer never finished (killed with SIGKILL, power lost) or that
//! was damaged afterwards (a flipped bit on disk or in transfer): a streaming read of the file
//! ([`super::read_raw`]: every intact chunk, before and after any damage, and the complete
//! records of a chunk left open) rewritten with the mcap crate's writer into a valid, indexed
//! MCAP that `mcap`'s indexed reader, rosbags and `ros2 bag` read.
//!
//! Kept: the header's profile, every schema and channel (same ids; those of a lost chunk from
//! the summary section's repeats when it is intact), every metadata record and every complete
//! message, in file order with its sequence, log and publish time; added: the metadata message
//! a log never closed lacks ([`topics::RUN_METADATA`]). Not kept: attachments (brule writes
//! none) and the damaged stretches, each reported ([`RecoverReport::damaged`]: bytes, reason,
//! log-time range and messages lost per topic when the file's indexes tell). A file with not
//! one complete message is an error ([`RunLogError::NothingRecovered`]), not an empty log.

use std::fs::OpenOptions;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::reader::read_raw;
use super::{DamagedRegion, METADATA_NAME, RunLogError, topics};
use crate::msgs::std_msgs::StringMsg;
use crate::msgs::{RosMessage, encode_cdr};

/// What a recovery found and wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct RecoverReport {
    /// The damaged input.
    pub input: PathBuf,
    /// The rewritten log.
    pub output: PathBuf,
    /// Messages written: every complete message of the input, and the metadata message when
    /// the input lacked it.
    pub messages: usize,
    /// Of those, messages from the chunk the writer left open.
    pub salvaged_messages: usize,
    /// Complete chunks read from the input.
    pub chunks: usize,
    /// Metadata records written.
    pub metadata_records: usize,
    /// Why the input was incomplete (`None`: it was a finished log, rewritten as is).
    pub damage: Option<String>,
    /// The stretches of the input that could not be read, with what they held.
    pub damaged: Vec<DamagedRegion>,
    /// Messages of intact chunks dropped because their channel record was lost.
    pub unknown_channel_messages: u64,
}

/// The run metadata JSON of a brule log that has its Metadata record but no message on
/// [`topics::RUN_METADATA`] (the writer writes that message when it closes the log).
fn missing_metadata_message(raw: &super::RawLog) -> Option<String> {
    if raw.messages.iter().any(|m| m.topic == topics::RUN_METADATA) {
        return None;
    }
    raw.metadata.get(METADATA_NAME)?.get("json").cloned()
}

/// Rewrites `input` into a finished, indexed MCAP at `output`. `output` must not exist unless
/// `overwrite`; it must not be `input`.
pub fn recover_log(
    input: &Path,
    output: &Path,
    overwrite: bool,
) -> Result<RecoverReport, RunLogError> {
    let same = match (input.canonicalize(), output.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(RunLogError::Write {
            path: output.to_path_buf(),
            message: "the output is the input; write the recovered log to a new file".into(),
        });
    }
    let raw = read_raw(input)?;
    if raw.messages.is_empty() {
        let reason = raw
            .truncated
            .clone()
            .or_else(|| raw.damaged.first().map(|d| d.to_string()))
            .unwrap_or_else(|| "the log holds no message".into());
        return Err(RunLogError::NothingRecovered {
            path: input.to_path_buf(),
            reason,
        });
    }
    let write_err = |e: mcap::McapError| RunLogError::Write {
        path: output.to_path_buf(),
        message: e.to_string(),
    };
    let file = OpenOptions::new()
        .write(true)
        .create(overwrite)
        .truncate(overwrite)
        .create_new(!overwrite)
        .open(output)
        .map_err(|source| RunLogError::Io {
            path: output.to_path_buf(),
            what: if overwrite {
                "cannot create the recovered log"
            } else {
                "cannot create the recovered log (it must not exist yet; pass --force to overwrite)"
            },
            source,
        })?;
    let mut writer = mcap::WriteOptions::new()
        .profile(raw.profile.clone())
        .library(format!("brule {} log recover", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .create(BufWriter::new(file))
        .map_err(write_err)?;
    for (&id, schema) in &raw.schemas {
        writer
            .add_schema_with_id(id, &schema.name, &schema.encoding, &schema.data)
            .map_err(write_err)?;
    }
    for (&id, channel) in &raw.channels {
        // A channel whose schema record was lost cannot name it; keep it schemaless.
        let schema_id = if raw.schemas.contains_key(&channel.schema_id) {
            channel.schema_id
        } else {
            0
        };
        writer
            .add_channel_with_id(
                id,
                schema_id,
                &channel.topic,
                &channel.message_encoding,
                &channel.metadata,
            )
            .map_err(write_err)?;
    }
    for (name, metadata) in &raw.metadata {
        writer
            .write_metadata(&mcap::records::Metadata {
                name: name.clone(),
                metadata: metadata.clone(),
            })
            .map_err(write_err)?;
    }
    let mut messages = raw.messages.len();
    if let Some(json) = missing_metadata_message(&raw) {
        // A log never closed lacks the metadata message (written at close); its Metadata
        // record has the same JSON. Stamped, as the writer does, with the earliest stamp.
        let schema_id = writer
            .add_schema(
                StringMsg::type_name(),
                "ros2msg",
                StringMsg::schema().as_bytes(),
            )
            .map_err(write_err)?;
        let channel_id = writer
            .add_channel(
                schema_id,
                topics::RUN_METADATA,
                "cdr",
                &super::bag::channel_metadata(topics::RUN_METADATA),
            )
            .map_err(write_err)?;
        let data = encode_cdr(&StringMsg { data: json }).map_err(|e| RunLogError::Write {
            path: output.to_path_buf(),
            message: e.to_string(),
        })?;
        let earliest = raw.messages.iter().map(|m| m.log_time).min().unwrap_or(0);
        writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: 0,
                    log_time: earliest,
                    publish_time: earliest,
                },
                &data,
            )
            .map_err(write_err)?;
        messages += 1;
    }
    for m in &raw.messages {
        writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: m.channel_id,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                },
                &m.data,
            )
            .map_err(write_err)?;
    }
    writer.finish().map_err(write_err)?;
    let mut inner = writer.into_inner();
    std::io::Write::flush(&mut inner).map_err(|source| RunLogError::Io {
        path: output.to_path_buf(),
        what: "flushing the recovered log",
        source,
    })?;
    inner
        .get_ref()
        .sync_all()
        .map_err(|source| RunLogError::Io {
            path: output.to_path_buf(),
            what: "syncing the recovered log",
            source,
        })?;
    Ok(RecoverReport {
        input: input.to_path_buf(),
        output: output.to_path_buf(),
        messages,
        salvaged_messages: raw.salvaged.as_ref().map_or(0, |s| s.messages),
        chunks: raw.chunks,
        metadata_records: raw.metadata.len(),
        damage: raw.truncated,
        damaged: raw.damaged,
        unknown_channel_messages: raw.unknown_channel_messages.values().sum(),
    })
}

#[cfg(test)]
pub(super) mod tests {
    use std::process::Command;

    use nalgebra::Matrix3;

    use super::*;
    use crate::geometry::pose;
    use crate::runlog::{RunLog, RunLogOptions, RunMetadata, read_run_log, topics};
    use crate::sensors::{BodyTwist, OdometryReading};
    use crate::types::{OdometrySample, Stamp};

    /// Odometry reading `i`: stamped `i` ms, 1 cm apart (also the damage tests' log).
    pub(in crate::runlog) fn odo(i: i64) -> OdometryReading {
        OdometryReading {
            sample: OdometrySample {
                stamp: Stamp {
                    nanos: 1_000_000 * i,
                },
                odom_from_robot: pose(i as f64 * 0.01, -0.5, 0.001 * i as f64),
            },
            covariance_body: Matrix3::identity() * 0.01,
            twist: Some(BodyTwist {
                linear_mps: 0.25,
                angular_radps: -0.1,
            }),
        }
    }

    /// Why the mcap crate's indexed reader found nothing.
    #[derive(Debug, thiserror::Error)]
    enum IndexedReadError {
        #[error(transparent)]
        Mcap(#[from] mcap::McapError),
        #[error("no summary section")]
        NoSummary,
        #[error("no chunk index")]
        NoChunkIndex,
    }

    /// The (log time, payload) of every message the mcap crate's *indexed* reader finds in
    /// `buf` (summary section, chunk indexes), in log-time order; `Err` if it finds no index.
    fn indexed_messages(buf: &[u8]) -> Result<Vec<(u64, Vec<u8>)>, IndexedReadError> {
        let summary = mcap::Summary::read(buf)?.ok_or(IndexedReadError::NoSummary)?;
        if summary.chunk_indexes.is_empty() {
            return Err(IndexedReadError::NoChunkIndex);
        }
        let mut out = Vec::new();
        for index in &summary.chunk_indexes {
            for m in summary.stream_chunk(buf, index)? {
                let m = m?;
                out.push((m.log_time, m.data.into_owned()));
            }
        }
        out.sort_by_key(|(t, _)| *t);
        Ok(out)
    }

    /// Writes `n` odometry messages (uncompressed, so that each payload can be found in the
    /// file), flushing a chunk every 40; returns the finished file's bytes.
    fn finished_log(path: &Path, n: i64) -> Vec<u8> {
        let options = RunLogOptions {
            chunk_size_bytes: 1 << 20,
            flush_interval_s: 3600.0,
            compress: false,
            ..RunLogOptions::default()
        };
        let mut log = RunLog::create_with(path, &RunMetadata::new("r", "brule"), options).unwrap();
        for i in 0..n {
            log.log_odometry(&odo(i)).unwrap();
            if (i + 1) % 40 == 0 {
                log.flush().unwrap();
            }
        }
        log.close().unwrap();
        std::fs::read(path).unwrap()
    }

    /// Byte offset just past each odometry payload in `file` (payloads differ by their stamp).
    fn payload_ends(file: &[u8], payloads: &[Vec<u8>]) -> Vec<usize> {
        payloads
            .iter()
            .map(|p| {
                let at = file
                    .windows(p.len())
                    .position(|w| w == &p[..])
                    .expect("payload in the file");
                at + p.len()
            })
            .collect()
    }

    #[test]
    fn a_log_cut_anywhere_recovers_every_complete_message_into_an_indexed_file() {
        let dir = tempfile::tempdir().unwrap();
        let full_path = dir.path().join("full.mcap");
        let full = finished_log(&full_path, 200);
        let all = read_run_log(&full_path).unwrap();
        assert_eq!(all.odometry.len(), 200);
        let raw_full = read_raw(&full_path).unwrap();
        let odom: Vec<Vec<u8>> = raw_full
            .messages
            .iter()
            .filter(|m| m.topic == topics::ODOMETRY)
            .map(|m| m.data.clone())
            .collect();
        let ends = payload_ends(&full, &odom);
        // The standard reader finds nothing in a cut file (no summary, no index): that is
        // what recovery is for.
        let cut_mid = full.len() / 2;
        assert!(indexed_messages(&full[..cut_mid]).is_err());
        let mut checked = 0;
        for frac in [0.1, 0.25, 0.5, 0.61, 0.8, 0.93, 0.999] {
            let cut = (full.len() as f64 * frac) as usize;
            let damaged = dir.path().join(format!("cut{cut}.mcap"));
            std::fs::write(&damaged, &full[..cut]).unwrap();
            let out = dir.path().join(format!("rec{cut}.mcap"));
            let report = recover_log(&damaged, &out, false).unwrap();
            assert!(report.damage.is_some(), "cut {cut}");
            // Ground truth: the odometry messages whose payload lies wholly before the cut.
            let complete = ends.iter().filter(|&&e| e <= cut).count();
            let rec = std::fs::read(&out).unwrap();
            let indexed = indexed_messages(&rec).unwrap_or_else(|e| panic!("cut {cut}: {e}"));
            let rec_odom: Vec<&Vec<u8>> = indexed
                .iter()
                .map(|(_, d)| d)
                .filter(|d| odom.contains(d))
                .collect();
            assert_eq!(rec_odom.len(), complete, "cut {cut} of {}", full.len());
            for (k, d) in rec_odom.iter().enumerate() {
                assert_eq!(**d, odom[k], "cut {cut}: message {k}");
            }
            // The strict streaming reader (end magic required) agrees, and so does ours.
            let strict = mcap::MessageStream::new(&rec).unwrap().count();
            assert_eq!(strict, indexed.len());
            let again = read_run_log(&out).unwrap();
            assert_eq!(again.truncated, None, "the recovered log is finished");
            assert_eq!(again.odometry[..], all.odometry[..complete]);
            checked += 1;
        }
        assert_eq!(checked, 7);
    }

    /// The messages on the metadata topic.
    fn metadata_messages(raw: &crate::runlog::RawLog) -> Vec<&crate::runlog::LoggedMessage> {
        raw.messages
            .iter()
            .filter(|m| m.topic == topics::RUN_METADATA)
            .collect()
    }

    #[test]
    fn the_rebuilt_metadata_message_takes_the_earliest_stamp() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("killed.mcap");
        let mut log = RunLog::create(&path, &RunMetadata::new("e", "brule")).unwrap();
        for i in [30, 20, 25] {
            log.log_odometry(&odo(i)).unwrap();
        }
        log.flush().unwrap();
        std::mem::forget(log);
        let out = dir.path().join("recovered.mcap");
        recover_log(&path, &out, false).unwrap();
        let rec = read_raw(&out).unwrap();
        let meta = metadata_messages(&rec);
        assert_eq!(meta.len(), 1);
        assert_eq!(meta[0].log_time, odo(20).sample.stamp.nanos as u64);
        // A finished log has it already: recovery does not add a second one.
        let finished = dir.path().join("finished.mcap");
        let mut log = RunLog::create(&finished, &RunMetadata::new("f", "brule")).unwrap();
        log.log_odometry(&odo(3)).unwrap();
        log.close().unwrap();
        let out = dir.path().join("again.mcap");
        let report = recover_log(&finished, &out, false).unwrap();
        let input = read_raw(&finished).unwrap().messages.len();
        assert_eq!(report.messages, input, "{report:?}");
        let again = read_raw(&out).unwrap();
        let n_meta = again
            .messages
            .iter()
            .filter(|m| m.topic == topics::RUN_METADATA)
            .count();
        assert_eq!(n_meta, 1);
    }

    #[test]
    fn a_writer_that_never_closed_its_chunk_loses_no_complete_message() {
        // `mem::forget` skips every destructor: the file holds exactly what the writer had
        // handed to the OS, as after kill -9 (the open chunk has placeholder sizes).
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("killed.mcap");
        let options = RunLogOptions {
            chunk_size_bytes: 1 << 20,
            flush_interval_s: 3600.0,
            compress: true,
            ..RunLogOptions::default()
        };
        let mut log = RunLog::create_with(&path, &RunMetadata::new("k", "brule"), options).unwrap();
        for i in 0..3000 {
            log.log_odometry(&odo(i)).unwrap();
            if i == 999 {
                log.flush().unwrap();
            }
        }
        std::mem::forget(log);
        let raw = read_raw(&path).unwrap();
        assert!(raw.salvaged.is_some(), "{:?}", raw.truncated);
        let out = dir.path().join("recovered.mcap");
        let report = recover_log(&path, &out, false).unwrap();
        let data = read_run_log(&out).unwrap();
        let n = data.odometry.len();
        assert!(n >= 1000, "{n}: the flushed chunk is all there");
        assert!(report.salvaged_messages > 0, "{report:?}");
        for (i, r) in data.odometry.iter().enumerate() {
            assert_eq!(r.sample.stamp, odo(i as i64).sample.stamp, "message {i}");
        }
        let indexed = indexed_messages(&std::fs::read(&out).unwrap()).unwrap();
        assert_eq!(indexed.len(), report.messages);
        // The metadata message (written at close) is rebuilt from the Metadata record, first
        // in time.
        let rec = read_raw(&out).unwrap();
        let meta = metadata_messages(&rec);
        assert_eq!(meta.len(), 1, "one metadata message");
        assert_eq!(
            report.messages,
            raw.messages.len() + 1,
            "every complete message and the metadata message"
        );
        let json: crate::msgs::std_msgs::StringMsg =
            crate::msgs::decode_cdr(&meta[0].data).unwrap();
        assert_eq!(
            serde_json::from_str::<RunMetadata>(&json.data)
                .unwrap()
                .run_id,
            "k"
        );
        // An existing output is not overwritten unless asked, and never the input.
        let e = recover_log(&path, &out, false).unwrap_err().to_string();
        assert!(e.contains("--force"), "{e}");
        recover_log(&path, &out, true).unwrap();
        let e = recover_log(&out, &out, true).unwrap_err().to_string();
        assert!(e.contains("the output is the input"), "{e}");

        // Python rosbags (a standard reader that needs the index) reads the recovered file.
        let Ok(python) = std::env::var("BRULE_ROSBAGS_PYTHON") else {
            println!("SKIPPED rosbags check: BRULE_ROSBAGS_PYTHON is not set");
            return;
        };
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scripts/rosbags_dump.py");
        let run = Command::new(python)
            .arg(&script)
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "rosbags failed: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let odom_lines = String::from_utf8(run.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .filter(|v| v["topic"] == topics::ODOMETRY)
            .count();
        assert_eq!(
            odom_lines, n,
            "rosbags saw every recovered odometry message"
        );
    }
}
