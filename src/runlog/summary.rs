//! The summary section of a finished MCAP file, read only when the footer and the summary's
//! CRC check out: its repeated schema and channel records (so that messages whose channel
//! record sat in a lost chunk can still be kept) and its chunk indexes (so that the
//! messages a damaged stretch held can be counted per channel, from the message index records
//! each chunk index points at).
//!
//! Layout (mcap crate `write.rs`, `Writer::finish`): data section, data end record, summary
//! section (schemas, channels, statistics, chunk indexes, metadata indexes, summary offsets),
//! footer (summary start, summary offset start, CRC of the summary section up to and
//! including the footer's summary offset start), closing magic.

use std::collections::BTreeMap;

use mcap::records::{ChunkIndex, Record, op};

use super::raw::{LoggedChannel, LoggedSchema};
use super::wire::{
    FOOTER_BODY_BYTES, Le, RECORD_PREFIX_BYTES, body_at, message_index_count, well_formed,
};

/// An intact summary section.
#[derive(Default)]
pub(super) struct Summary {
    /// Repeated schema records, by id.
    pub schemas: BTreeMap<u16, LoggedSchema>,
    /// Repeated channel records, by id.
    pub channels: BTreeMap<u16, LoggedChannel>,
    /// One per chunk of the data section.
    pub chunk_indexes: Vec<ChunkIndex>,
}

/// What the end of the file says about the summary section.
pub(super) enum SummaryState {
    /// The file does not end with a footer and the closing magic (unfinished), or its footer
    /// says there is no summary.
    Absent,
    /// Footer and summary check out.
    Intact(Summary),
    /// The footer or summary is damaged: `start..end` of the file is unusable (at least).
    Damaged {
        start: usize,
        end: usize,
        why: String,
    },
}

/// Reads the footer at the end of `buf` and the summary section it points at.
pub(super) fn read_summary(buf: &[u8]) -> SummaryState {
    let magic = mcap::MAGIC.len();
    let footer_record = RECORD_PREFIX_BYTES + FOOTER_BODY_BYTES;
    if buf.len() < 2 * magic + footer_record || !buf.ends_with(mcap::MAGIC) {
        return SummaryState::Absent;
    }
    let footer_pos = buf.len() - magic - footer_record;
    let damaged = |start: usize, why: String| SummaryState::Damaged {
        start,
        end: buf.len(),
        why,
    };
    let footer = match body_at(buf, footer_pos) {
        Some((op::FOOTER, body)) if body.len() == FOOTER_BODY_BYTES => body,
        _ => {
            return damaged(
                footer_pos,
                format!("no footer record at byte {footer_pos} before the closing magic"),
            );
        }
    };
    let mut f = Le::new(footer);
    let (Some(summary_start), Some(_offsets), Some(crc)) = (f.u64(), f.u64(), f.u32()) else {
        return damaged(footer_pos, "footer record cut short".into());
    };
    if summary_start == 0 {
        return SummaryState::Absent;
    }
    let start = match usize::try_from(summary_start) {
        Ok(s) if (magic..=footer_pos).contains(&s) => s,
        _ => {
            return damaged(
                footer_pos,
                format!("the footer's summary start {summary_start} is outside the file"),
            );
        }
    };
    // The CRC covers the summary section and the footer up to its CRC field.
    let crc_end = footer_pos + RECORD_PREFIX_BYTES + 16;
    if crc != 0 && crc32fast::hash(&buf[start..crc_end]) != crc {
        return damaged(
            start,
            format!(
                "the summary section (bytes {start}..{}) or the footer does not match the footer's CRC",
                buf.len()
            ),
        );
    }
    let mut summary = Summary::default();
    let mut pos = start;
    while pos < footer_pos {
        let Some((opcode, body)) = body_at(buf, pos).filter(|(o, b)| well_formed(*o, b)) else {
            return damaged(
                pos,
                format!("summary record at byte {pos} is not well formed"),
            );
        };
        match opcode {
            op::SCHEMA | op::CHANNEL | op::CHUNK_INDEX => match mcap::parse_record(opcode, body) {
                Ok(Record::Schema { header, data }) => {
                    summary.schemas.insert(
                        header.id,
                        LoggedSchema {
                            name: header.name,
                            encoding: header.encoding,
                            data: data.into_owned(),
                        },
                    );
                }
                Ok(Record::Channel(c)) => {
                    summary.channels.insert(
                        c.id,
                        LoggedChannel {
                            topic: c.topic,
                            schema_id: c.schema_id,
                            message_encoding: c.message_encoding,
                            metadata: c.metadata,
                        },
                    );
                }
                Ok(Record::ChunkIndex(c)) => summary.chunk_indexes.push(c),
                Ok(_) => {}
                Err(e) => return damaged(pos, format!("summary record at byte {pos}: {e}")),
            },
            _ => {}
        }
        pos += RECORD_PREFIX_BYTES + body.len();
    }
    if pos != footer_pos {
        return damaged(footer_pos, "the summary section overruns the footer".into());
    }
    SummaryState::Intact(summary)
}

/// What the summary's chunk indexes say a damaged stretch `start..end` of the file held.
pub(super) struct IndexedLoss {
    /// Log-time range of the chunks it overlaps, if any.
    pub time_range: Option<(u64, u64)>,
    /// Messages per channel in those chunks; `None` if a chunk's message index records are
    /// not readable.
    pub per_channel: Option<BTreeMap<u16, u64>>,
}

/// The chunks of `summary` that overlap `start..end` (other than those at `read_chunks`,
/// which were read intact) and the messages their message index records count.
pub(super) fn indexed_loss(
    buf: &[u8],
    summary: &Summary,
    start: u64,
    end: u64,
    read_chunks: &[u64],
) -> IndexedLoss {
    let mut time_range: Option<(u64, u64)> = None;
    let mut per_channel = Some(BTreeMap::new());
    for c in &summary.chunk_indexes {
        let c_end = c.chunk_start_offset.saturating_add(c.chunk_length);
        if c_end <= start
            || c.chunk_start_offset >= end
            || read_chunks.contains(&c.chunk_start_offset)
        {
            continue;
        }
        time_range = Some(match time_range {
            None => (c.message_start_time, c.message_end_time),
            Some((a, b)) => (a.min(c.message_start_time), b.max(c.message_end_time)),
        });
        for (&channel, &offset) in &c.message_index_offsets {
            let count = usize::try_from(offset)
                .ok()
                .and_then(|o| body_at(buf, o))
                .filter(|(opcode, _)| *opcode == op::MESSAGE_INDEX)
                .and_then(|(_, body)| message_index_count(body))
                .filter(|(id, _)| *id == channel);
            match (count, per_channel.as_mut()) {
                (Some((_, n)), Some(map)) => *map.entry(channel).or_insert(0) += n,
                _ => per_channel = None,
            }
        }
    }
    IndexedLoss {
        time_range,
        per_channel,
    }
}
