//! The raw scan of a run log that may be cut off or damaged: every intact chunk, every complete
//! message, and an account of what could not be read ([`super::DamagedRegion`]).
//!
//! How: records are read front to back by their lengths. MCAP chunks are independent and
//! carry a CRC of their uncompressed records, so
//! - a chunk that does not decode (bad compressed data, CRC or size mismatch, a record inside
//!   that does not parse) is skipped whole by its length and reported; the message index
//!   records after it say how many messages it held per channel;
//! - a record that is not well formed (a flipped opcode or length byte: the stream is lost)
//!   starts a damaged stretch, and the scan resumes at the next position where a record
//!   checks out ([`super::resync`]);
//! - a message index record after an intact chunk is checked against the chunk's messages
//!   (an index that disagrees is reported; nothing is lost);
//! - the summary section, when its CRC checks out, supplies the schemas and channels of lost
//!   chunks (messages of later chunks on those channels are kept) and the chunk indexes that
//!   count what a damaged stretch held; a damaged summary or footer is reported (it holds no
//!   messages);
//! - a file that ends inside a chunk (cut, or a writer killed with the chunk open) gives the
//!   complete records of that chunk ([`super::SalvagedTail`]) and [`super::RawLog::truncated`].

use std::collections::BTreeMap;

use mcap::records::{Record, op};

use super::chunk::{ChunkRecord, chunk_records, parse_used, unfinished_chunk_body};
use super::raw::{DamagedRegion, LoggedChannel, LoggedMessage, LoggedSchema, RawLog, SalvagedTail};
use super::resync::next_record;
use super::summary::{Summary, SummaryState, indexed_loss, read_summary};
use super::wire::{RECORD_PREFIX_BYTES, chunk_head, message_index_entries, prefix_at, well_formed};

/// Schemas and channels known so far, turning message records into [`LoggedMessage`]s.
#[derive(Default)]
struct Channels {
    schemas: BTreeMap<u16, LoggedSchema>,
    channels: BTreeMap<u16, LoggedChannel>,
}

impl Channels {
    /// Handles a record that may appear inside or outside chunks: a schema or channel is
    /// remembered (the first record of an id wins: a damaged repeat in the summary section
    /// must not rename a channel), a message is returned, or `Err(channel id)` for a message
    /// whose channel is not known.
    fn record(&mut self, record: Record<'_>) -> Result<Option<LoggedMessage>, u16> {
        match record {
            Record::Schema { header, data } => {
                self.schemas.entry(header.id).or_insert(LoggedSchema {
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                });
                Ok(None)
            }
            Record::Channel(c) => {
                self.channels.entry(c.id).or_insert(LoggedChannel {
                    topic: c.topic,
                    schema_id: c.schema_id,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                });
                Ok(None)
            }
            Record::Message { header, data } => {
                let ch = self
                    .channels
                    .get(&header.channel_id)
                    .ok_or(header.channel_id)?;
                Ok(Some(LoggedMessage {
                    topic: ch.topic.clone(),
                    schema_name: self
                        .schemas
                        .get(&ch.schema_id)
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    message_encoding: ch.message_encoding.clone(),
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    channel_id: header.channel_id,
                    data: data.into_owned(),
                }))
            }
            _ => Ok(None),
        }
    }
}

/// What the last chunk record left for the message index records that follow it.
enum AfterChunk {
    /// The last record was not a chunk or a message index.
    Nothing,
    /// An intact chunk: its messages' (log time, offset) per channel, to check its indexes.
    Intact(BTreeMap<u16, Vec<(u64, u64)>>),
    /// A chunk lost in damaged region `.0`: its indexes count what it held.
    Lost(usize),
}

/// A damaged region while scanning: lost messages counted by channel id.
struct Gap {
    start: usize,
    end: usize,
    reason: String,
    time_range: Option<(u64, u64)>,
    lost: Option<BTreeMap<u16, u64>>,
}

struct Scan<'a> {
    buf: &'a [u8],
    out: RawLog,
    channels: Channels,
    gaps: Vec<Gap>,
    after_chunk: AfterChunk,
    /// File offsets of the chunks read intact.
    read_chunks: Vec<u64>,
    /// File offset and channel of each message kept from outside a chunk (a resync inside a
    /// damaged uncompressed chunk keeps its complete messages).
    loose_messages: Vec<(u64, u16)>,
    /// End of the data end record: what follows is the summary section (no messages).
    data_end: Option<usize>,
    header: bool,
    footer: bool,
}

/// Why a scan recovered nothing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(super) enum Unrecoverable {
    /// Not one complete message or metadata record: the first damage the scan met, or why
    /// the file ends early.
    #[error("{0}")]
    Damaged(String),
    /// Neither a header record nor any message.
    #[error("no header record")]
    NoHeader,
}

/// Scans a buffer that starts with the MCAP magic. `Err` only if nothing was recoverable.
pub(super) fn scan(buf: &[u8]) -> Result<RawLog, Unrecoverable> {
    let summary = read_summary(buf);
    let mut s = Scan {
        buf,
        out: RawLog::default(),
        channels: Channels::default(),
        gaps: Vec::new(),
        after_chunk: AfterChunk::Nothing,
        read_chunks: Vec::new(),
        loose_messages: Vec::new(),
        data_end: None,
        header: false,
        footer: false,
    };
    if let SummaryState::Intact(summary) = &summary {
        s.channels.schemas = summary.schemas.clone();
        s.channels.channels = summary.channels.clone();
    }
    // A finished file ends with the magic; one that does not was cut or never closed.
    let finished = buf.len() >= 2 * mcap::MAGIC.len() && buf.ends_with(mcap::MAGIC);
    s.records(finished);
    s.finish(&summary, finished)
}

impl Scan<'_> {
    /// Files one record through the channel table: a message is kept (`true`), a schema or
    /// channel is learnt, a message on a channel never seen is counted as such.
    fn keep(&mut self, record: Record<'_>) -> bool {
        match self.channels.record(record) {
            Ok(Some(m)) => {
                self.out.messages.push(m);
                true
            }
            Ok(None) => false,
            Err(channel) => {
                *self
                    .out
                    .unknown_channel_messages
                    .entry(channel)
                    .or_insert(0) += 1;
                false
            }
        }
    }

    /// Reads records from the start of the file to its footer or end.
    fn records(&mut self, finished: bool) {
        let buf = self.buf;
        let mut pos = mcap::MAGIC.len();
        while pos < buf.len() {
            if finished && buf.len() - pos == mcap::MAGIC.len() && buf[pos..] == *mcap::MAGIC {
                break; // the closing magic after a lost footer
            }
            let Some((opcode, len)) = prefix_at(buf, pos) else {
                let why = format!("record at byte {pos} is cut off in its length prefix");
                match self.resync_or_end(pos, why, finished) {
                    Some(next) => {
                        pos = next;
                        continue;
                    }
                    None => break,
                }
            };
            let available = (buf.len() - pos - RECORD_PREFIX_BYTES) as u64;
            if len > available {
                let why = format!(
                    "record 0x{opcode:02x} at byte {pos} declares {len} bytes but only {available} follow"
                );
                // A cut file or an unfinished chunk: the end of the data, not damage.
                if opcode == op::CHUNK && !finished {
                    self.salvage_tail(pos, why);
                    break;
                }
                match self.resync_or_end(pos, why, finished) {
                    Some(next) => {
                        pos = next;
                        continue;
                    }
                    None => break,
                }
            }
            // `len <= available < buf.len()`, so it fits in usize.
            let end = pos + RECORD_PREFIX_BYTES + len as usize;
            let body = &buf[pos + RECORD_PREFIX_BYTES..end];
            if !well_formed(opcode, body) || (opcode == op::HEADER && pos != mcap::MAGIC.len()) {
                let why = format!(
                    "record at byte {pos} (opcode 0x{opcode:02x}, {len} bytes) is not a well-formed MCAP record"
                );
                match self.resync_or_end(pos, why, finished) {
                    Some(next) => {
                        pos = next;
                        continue;
                    }
                    None => break,
                }
            }
            match opcode {
                op::CHUNK => self.chunk(pos, body, end),
                op::MESSAGE_INDEX => self.message_index(pos, body, end),
                _ => {
                    self.after_chunk = AfterChunk::Nothing;
                    self.other(pos, opcode, body, end);
                }
            }
            if self.footer {
                break;
            }
            pos = end;
        }
    }

    /// Records a damaged stretch from `pos` to the next record that checks out, and returns
    /// that record's position; `None` (the scan ends) if nothing after `pos` checks out.
    fn resync_or_end(&mut self, pos: usize, why: String, finished: bool) -> Option<usize> {
        let channels = &self.channels.channels;
        let next = next_record(self.buf, pos + 1, &|id| channels.contains_key(&id));
        if next.is_none() && !finished {
            // Nothing readable after it in a file that was cut off: the end of the data.
            self.out.truncated = Some(why);
            return None;
        }
        let end = next.unwrap_or(self.buf.len());
        let resumed = match next {
            Some(n) => format!("; the scan resumed at byte {n}"),
            None => "; nothing readable after it".to_string(),
        };
        // A stretch starting with a chunk: its fixed header says when its messages were,
        // and if the scan resumed on message index records, they count what it held.
        let chunk_times = (self.buf.get(pos) == Some(&op::CHUNK))
            .then(|| {
                let fixed = self.buf.get(pos + RECORD_PREFIX_BYTES..)?;
                let mut r = super::wire::Le::new(fixed);
                let (a, b) = (r.u64()?, r.u64()?);
                (a <= b).then_some((a, b))
            })
            .flatten();
        self.gaps.push(Gap {
            start: pos,
            end,
            reason: format!("{why}{resumed}"),
            time_range: chunk_times,
            lost: None,
        });
        let lands_on_index = next.and_then(|n| self.buf.get(n)) == Some(&op::MESSAGE_INDEX);
        self.after_chunk = if chunk_times.is_some() && lands_on_index {
            AfterChunk::Lost(self.gaps.len() - 1)
        } else {
            AfterChunk::Nothing
        };
        next
    }

    /// A chunk record: its messages when it decodes and checks out, else a damaged region.
    fn chunk(&mut self, pos: usize, body: &[u8], end: usize) {
        let (records, stopped) = chunk_records(body, true);
        if let Some(why) = stopped {
            let head = chunk_head(body);
            self.gaps.push(Gap {
                start: pos,
                end,
                reason: format!("chunk at byte {pos}: {why}"),
                time_range: head.map(|h| (h.message_start_time, h.message_end_time)),
                lost: None,
            });
            self.after_chunk = AfterChunk::Lost(self.gaps.len() - 1);
            return;
        }
        let mut index: BTreeMap<u16, Vec<(u64, u64)>> = BTreeMap::new();
        for ChunkRecord { offset, record } in records {
            if let Record::Message { header, .. } = &record {
                index
                    .entry(header.channel_id)
                    .or_default()
                    .push((header.log_time, offset));
            }
            self.keep(record);
        }
        self.out.chunks += 1;
        self.read_chunks.push(pos as u64);
        self.after_chunk = AfterChunk::Intact(index);
    }

    /// A message index record after a chunk: checked against an intact chunk, or counting
    /// what a lost chunk held.
    fn message_index(&mut self, pos: usize, body: &[u8], end: usize) {
        let Some((channel, entries)) = message_index_entries(body) else {
            return;
        };
        match &self.after_chunk {
            AfterChunk::Intact(index) => {
                let expected = index.get(&channel).map(Vec::as_slice).unwrap_or_default();
                if entries != expected {
                    self.gaps.push(Gap {
                        start: pos,
                        end,
                        reason: format!(
                            "the message index of channel {channel} at byte {pos} does not match its (intact) chunk"
                        ),
                        time_range: None,
                        lost: Some(BTreeMap::new()),
                    });
                }
            }
            &AfterChunk::Lost(gap) => {
                if let Some(g) = self.gaps.get_mut(gap) {
                    *g.lost
                        .get_or_insert_with(BTreeMap::new)
                        .entry(channel)
                        .or_insert(0) += entries.len() as u64;
                }
            }
            AfterChunk::Nothing => {}
        }
    }

    /// Any other well-formed record.
    fn other(&mut self, pos: usize, opcode: u8, body: &[u8], end: usize) {
        if opcode == op::DATA_END {
            self.data_end = Some(end);
            return;
        }
        let record = match parse_used(opcode, body) {
            Some(Ok(r)) => r,
            Some(Err(e)) => {
                self.gaps.push(Gap {
                    start: pos,
                    end,
                    reason: format!("record 0x{opcode:02x} at byte {pos}: {e}"),
                    time_range: None,
                    lost: None,
                });
                return;
            }
            None => return,
        };
        match record {
            Record::Header(h) => {
                self.header = true;
                self.out.profile = h.profile;
            }
            Record::Metadata(m) => {
                self.out.metadata.entry(m.name).or_insert(m.metadata);
            }
            Record::Footer(_) => self.footer = true,
            other => {
                let channel = match &other {
                    Record::Message { header, .. } => header.channel_id,
                    _ => 0,
                };
                if self.keep(other) {
                    self.loose_messages.push((pos as u64, channel));
                }
            }
        }
    }

    /// The file ends inside the chunk at `pos`: keeps the complete records of what is there.
    fn salvage_tail(&mut self, pos: usize, why: String) {
        self.out.truncated = Some(why);
        let Some(body) = unfinished_chunk_body(&self.buf[pos..]) else {
            return;
        };
        let (records, _) = chunk_records(&body, false);
        let before = self.out.messages.len();
        for r in records {
            match self.channels.record(r.record) {
                Ok(Some(m)) => self.out.messages.push(m),
                Ok(None) => {}
                Err(_) => break,
            }
        }
        let salvaged = self.out.messages.len() - before;
        self.out.salvaged = Some(SalvagedTail { messages: salvaged });
        if let Some(t) = self.out.truncated.as_mut() {
            t.push_str(&format!(
                "; the unfinished last chunk gave {salvaged} complete messages"
            ));
        }
    }

    /// The damaged regions with what they held, the summary's damage when the scan did not
    /// meet it itself, and the verdict.
    fn finish(mut self, summary: &SummaryState, finished: bool) -> Result<RawLog, Unrecoverable> {
        if let SummaryState::Damaged { start, end, why } = summary {
            // A summary start that points into the data section is itself the damage (in
            // the footer): report only the footer's bytes.
            let start = match self.data_end {
                Some(d) if *start < d => self.buf.len().saturating_sub(
                    mcap::MAGIC.len() + RECORD_PREFIX_BYTES + super::wire::FOOTER_BODY_BYTES,
                ),
                _ => *start,
            };
            if !self.gaps.iter().any(|g| g.start < *end && start < g.end) {
                self.gaps.push(Gap {
                    start,
                    end: *end,
                    reason: why.clone(),
                    time_range: None,
                    lost: None,
                });
            }
        }
        let intact = match summary {
            SummaryState::Intact(s) => Some(s),
            _ => None,
        };
        let gaps = std::mem::take(&mut self.gaps);
        self.out.damaged = gaps.into_iter().map(|g| self.region(g, intact)).collect();
        if !self.footer && !finished && self.out.truncated.is_none() {
            self.out.truncated =
                Some("the file ends without a footer (writer did not finish)".into());
        }
        self.out.schemas = std::mem::take(&mut self.channels.schemas);
        self.out.channels = std::mem::take(&mut self.channels.channels);
        let out = self.out;
        if out.messages.is_empty() && out.metadata.is_empty() {
            let why = out
                .truncated
                .clone()
                .or_else(|| out.damaged.first().map(|d| d.to_string()));
            if let Some(why) = why {
                return Err(Unrecoverable::Damaged(why));
            }
        }
        if !self.header && out.messages.is_empty() {
            return Err(Unrecoverable::NoHeader);
        }
        Ok(out)
    }

    /// A gap as reported: what it lost, by topic, from its own chunk's message indexes, else
    /// from the summary's chunk indexes, else nothing if it lies in the summary section.
    fn region(&self, g: Gap, summary: Option<&Summary>) -> DamagedRegion {
        let (mut time_range, mut lost) = (g.time_range, g.lost);
        if lost.is_none()
            && let Some(summary) = summary
        {
            let by_index = indexed_loss(
                self.buf,
                summary,
                g.start as u64,
                g.end as u64,
                &self.read_chunks,
            );
            time_range = time_range.or(by_index.time_range);
            lost = by_index.per_channel.map(|mut per_channel| {
                // Messages kept from inside the stretch were not lost.
                for &(at, channel) in &self.loose_messages {
                    if (g.start as u64..g.end as u64).contains(&at)
                        && let Some(n) = per_channel.get_mut(&channel)
                    {
                        *n = n.saturating_sub(1);
                    }
                }
                per_channel.retain(|_, n| *n > 0);
                per_channel
            });
        }
        if lost.is_none() && self.data_end.is_some_and(|d| g.start >= d) {
            lost = Some(BTreeMap::new());
        }
        DamagedRegion {
            start: g.start as u64,
            end: g.end as u64,
            reason: g.reason,
            time_range,
            lost: lost.map(|per_channel| {
                per_channel
                    .into_iter()
                    .map(|(id, n)| {
                        let topic = self
                            .channels
                            .channels
                            .get(&id)
                            .map_or_else(|| format!("channel {id}"), |c| c.topic.clone());
                        (topic, n)
                    })
                    .collect()
            }),
        }
    }
}
