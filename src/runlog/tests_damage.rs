//! Damaged logs (issue 24): one flipped byte in a finished log loses at most the chunk it hits.
//! Ground truth is the undamaged file's own layout, read with the mcap crate's indexed reader
//! (its summary's chunk indexes): a flip at byte `p` may cost the messages of the chunk whose
//! bytes hold `p`, never those of any other chunk.

use std::path::Path;

use super::recover::tests::odo;
use super::{RunLog, RunLogError, RunLogOptions, RunMetadata, parse_raw, read_raw, recover_log};

/// A finished, zstd-compressed log of `n` odometry messages, a chunk flushed every `per_chunk`.
fn finished_log(path: &Path, n: i64, per_chunk: i64) -> Vec<u8> {
    let options = RunLogOptions {
        chunk_size_bytes: 1 << 20,
        flush_interval_s: 3600.0,
        compress: true,
        ..RunLogOptions::default()
    };
    let mut log = RunLog::create_with(path, &RunMetadata::new("d", "brule"), options).unwrap();
    for i in 0..n {
        log.log_odometry(&odo(i)).unwrap();
        if (i + 1) % per_chunk == 0 {
            log.flush().unwrap();
        }
    }
    log.close().unwrap();
    std::fs::read(path).unwrap()
}

/// One chunk of the undamaged file, from its summary's chunk index.
#[derive(Debug)]
struct ChunkTruth {
    /// The chunk record's bytes.
    start: usize,
    end: usize,
    /// Its message index records' bytes (they follow it).
    index_end: usize,
    messages: usize,
    times: (u64, u64),
}

/// The chunks of an undamaged file, by the mcap crate's indexed reader.
fn chunk_layout(buf: &[u8]) -> Vec<ChunkTruth> {
    let summary = mcap::Summary::read(buf).unwrap().unwrap();
    summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let start = c.chunk_start_offset as usize;
            let end = start + c.chunk_length as usize;
            ChunkTruth {
                start,
                end,
                index_end: end + c.message_index_length as usize,
                messages: summary.stream_chunk(buf, c).unwrap().count(),
                times: (c.message_start_time, c.message_end_time),
            }
        })
        .collect()
}

/// Messages in the chunks that a flip at `p` leaves untouched.
fn intact_messages(layout: &[ChunkTruth], p: usize) -> usize {
    layout
        .iter()
        .filter(|c| !(c.start..c.end).contains(&p))
        .map(|c| c.messages)
        .sum()
}

fn flipped(buf: &[u8], p: usize) -> Vec<u8> {
    let mut b = buf.to_vec();
    b[p] ^= 0xff;
    b
}

/// Start of the summary section, from the footer.
fn summary_start(buf: &[u8]) -> usize {
    let footer_body = buf.len() - 8 - 20;
    u64::from_le_bytes(buf[footer_body..footer_body + 8].try_into().unwrap()) as usize
}

#[test]
fn one_flipped_byte_loses_at_most_the_chunk_it_hits_and_says_what_was_lost() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    let full = finished_log(&path, 400, 50);
    let layout = chunk_layout(&full);
    assert!(layout.len() >= 8, "{} chunks", layout.len());
    let total: usize = layout.iter().map(|c| c.messages).sum();
    let raw = parse_raw(&full, &path).unwrap();
    assert_eq!(raw.messages.len(), total);
    assert_eq!(
        raw.damaged,
        vec![],
        "an undamaged file has no damaged region"
    );
    assert_eq!(raw.truncated, None);

    let c = &layout[3];
    let footer = full.len() - 8 - 20 - 9;
    let classes = [
        // The chunk's uncompressed CRC, in its header (opcode, length, 2 times, size, CRC).
        ("chunk header (CRC)", c.start + 9 + 24, true),
        ("chunk header (record length)", c.start + 5, true),
        (
            "chunk header of the chunk holding the channel",
            layout[0].start + 9 + 17,
            true,
        ),
        ("compressed data", (c.start + c.end) / 2, true),
        // A log-time byte of the first entry of the chunk's first message index record.
        ("message index", c.end + 9 + 2 + 4, false),
        (
            "summary section",
            (summary_start(&full) + footer) / 2,
            false,
        ),
        ("footer (summary CRC)", footer + 9 + 16, false),
        ("footer (opcode)", footer, false),
    ];
    for (class, p, hits_a_chunk) in classes {
        let bytes = flipped(&full, p);
        let raw = parse_raw(&bytes, &path).unwrap_or_else(|e| panic!("{class}: {e}"));
        let intact = intact_messages(&layout, p);
        assert!(
            raw.messages.len() >= intact,
            "{class}: kept {} < {intact} in intact chunks",
            raw.messages.len()
        );
        let region = raw
            .damaged
            .iter()
            .find(|d| (d.start..d.end).contains(&(p as u64)))
            .unwrap_or_else(|| panic!("{class}: byte {p} not in {:?}", raw.damaged));
        if hits_a_chunk {
            let hit = layout
                .iter()
                .find(|c| (c.start..c.end).contains(&p))
                .unwrap();
            assert_eq!(raw.messages.len(), total - hit.messages, "{class}");
            assert_eq!(
                region.lost_messages(),
                Some(hit.messages as u64),
                "{class}: {region}"
            );
            // Each odometry reading is logged on `/odom` and `/tf`.
            for topic in [super::topics::ODOMETRY, super::topics::TF] {
                assert_eq!(
                    region.lost.as_ref().unwrap().get(topic),
                    Some(&(hit.messages as u64 / 2)),
                    "{class}: {region}"
                );
            }
            assert_eq!(region.time_range, Some(hit.times), "{class}: {region}");
        } else {
            assert_eq!(raw.messages.len(), total, "{class}: nothing lost");
            assert_eq!(region.lost_messages(), Some(0), "{class}: {region}");
        }
        assert_eq!(raw.truncated, None, "{class}: the file is whole");

        // Recovery writes every kept message into a valid, indexed file, and says what it lost.
        let input = dir.path().join(format!("flip{p}.mcap"));
        std::fs::write(&input, &bytes).unwrap();
        let out = dir.path().join(format!("rec{p}.mcap"));
        let report = recover_log(&input, &out, false).unwrap_or_else(|e| panic!("{class}: {e}"));
        assert!(report.messages >= intact, "{class}: {report:?}");
        assert!(!report.damaged.is_empty(), "{class}");
        let rec = std::fs::read(&out).unwrap();
        let indexed = mcap::Summary::read(&rec).unwrap().unwrap();
        let n: usize = indexed
            .chunk_indexes
            .iter()
            .map(|c| indexed.stream_chunk(&rec, c).unwrap().count())
            .sum();
        assert_eq!(n, report.messages, "{class}");
        let again = read_raw(&out).unwrap();
        assert_eq!(again.damaged, vec![], "{class}: the recovered log is clean");
    }
}

#[test]
fn without_a_summary_messages_of_a_lost_channel_record_are_counted_not_kept() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    let full = finished_log(&path, 200, 50);
    let layout = chunk_layout(&full);
    // Lose the first chunk (it holds the `/odom` schema and channel records) and the summary
    // (cut the file after the last chunk's indexes).
    let mut bytes = flipped(&full, layout[0].start + 9 + 24);
    bytes.truncate(layout.last().unwrap().index_end);
    let raw = parse_raw(&bytes, &path).unwrap();
    let odom_later: usize = layout[1..layout.len() - 1].iter().map(|c| c.messages).sum();
    assert_eq!(
        raw.unknown_channel_messages.values().sum::<u64>(),
        odom_later as u64,
        "{raw:?}"
    );
    assert_eq!(raw.damaged.len(), 1);
    assert_eq!(
        raw.damaged[0].lost_messages(),
        Some(layout[0].messages as u64)
    );
    // With the summary, the same messages are kept (its channel records repeat the lost ones).
    let raw = parse_raw(&flipped(&full, layout[0].start + 9 + 24), &path).unwrap();
    assert!(raw.unknown_channel_messages.is_empty());
    let kept_odom = raw
        .messages
        .iter()
        .filter(|m| m.topic == super::topics::ODOMETRY)
        .count();
    // Each odometry reading is logged on `/odom` and `/tf`: a chunk of 50 holds 100 messages.
    assert_eq!(kept_odom, 150);
}

/// Every 97th byte of a small log flipped in turn: no panic, every intact chunk kept. Prints
/// the totals (kept vs. in intact chunks) quoted in the README.
#[test]
fn flipping_any_byte_never_panics_and_keeps_every_intact_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.mcap");
    let full = finished_log(&path, 240, 30);
    let layout = chunk_layout(&full);
    let (mut kept, mut intact_total, mut cases, mut reported) = (0, 0, 0, 0);
    // The first 8 bytes are the magic: without it the file is refused as not MCAP.
    for p in (mcap::MAGIC.len()..full.len()).step_by(97) {
        let bytes = flipped(&full, p);
        let intact = intact_messages(&layout, p);
        match parse_raw(&bytes, &path) {
            Ok(raw) => {
                assert!(
                    raw.messages.len() >= intact,
                    "byte {p}: kept {} < {intact}",
                    raw.messages.len()
                );
                kept += raw.messages.len();
                reported += usize::from(!raw.damaged.is_empty());
            }
            Err(e) => panic!("byte {p} of {}: {e}", full.len()),
        }
        intact_total += intact;
        cases += 1;
    }
    assert!(cases > 50, "{cases} cases");
    println!(
        "byte flips: {cases} positions, kept {kept} messages, {intact_total} in intact chunks, \
         {reported} flips reported as damage"
    );
}

#[test]
fn garbage_after_a_valid_header_recovers_nothing_and_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    let full = finished_log(&path, 10, 5);
    let header_end = 17 + u64::from_le_bytes(full[9..17].try_into().unwrap()) as usize;
    let mut bytes = full[..header_end].to_vec();
    let mut x: u32 = 12345;
    for _ in 0..20_000 {
        x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
        bytes.push((x >> 16) as u8);
    }
    bytes.extend_from_slice(mcap::MAGIC);
    let input = dir.path().join("garbage.mcap");
    std::fs::write(&input, &bytes).unwrap();
    assert!(read_raw(&input).is_err());
    let out = dir.path().join("out.mcap");
    let e = recover_log(&input, &out, false).unwrap_err();
    assert!(
        matches!(
            e,
            RunLogError::Truncated { .. } | RunLogError::NothingRecovered { .. }
        ),
        "{e}"
    );
    assert!(!out.exists(), "no empty output is written");
    // The CLI exits non-zero (its error is the recovery's).
    let cli = crate::cli::log::run(crate::cli::log::Command::Recover(
        crate::cli::log::RecoverArgs {
            input: input.clone(),
            output: out.clone(),
            force: false,
        },
    ));
    assert!(cli.is_err());
    // A log with metadata but not one message: nothing to recover either.
    let mut meta_only = full[..header_end].to_vec();
    let first_chunk = chunk_layout(&full)[0].start;
    meta_only.extend_from_slice(&full[header_end..first_chunk]);
    let input = dir.path().join("meta_only.mcap");
    std::fs::write(&input, &meta_only).unwrap();
    let e = recover_log(&input, &out, false).unwrap_err().to_string();
    assert!(e.contains("nothing recovered"), "{e}");
}

/// Every input the run-log fuzz target has collected (`fuzz/corpus/run_log`, grown by
/// libFuzzer against the earlier reader) through the resynchronising reader: a typed log or a
/// clear error, never a panic. Runs in the ordinary test suite, so the scanner cannot regress
/// on them between fuzzing sessions.
#[test]
fn the_fuzz_corpus_reads_without_a_panic() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/run_log");
    let Ok(entries) = std::fs::read_dir(&corpus) else {
        panic!("{} is missing", corpus.display());
    };
    let mut read = 0;
    for entry in entries.flatten() {
        let bytes = std::fs::read(entry.path()).unwrap();
        let name = entry.path();
        let outcome = std::panic::catch_unwind(|| {
            let _ = crate::runlog::parse_run_log(&bytes, &name);
            let _ = crate::runlog::parse_raw(&bytes, &name);
        });
        assert!(outcome.is_ok(), "{} panicked", name.display());
        read += 1;
    }
    assert!(
        read >= 100,
        "only {read} corpus files in {}",
        corpus.display()
    );
}
