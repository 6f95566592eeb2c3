//! Decoding one MCAP chunk: its records, each with its offset in the chunk's uncompressed
//! data (what the message index records after the chunk point at), under a hard memory bound.
//!
//! Bounded memory: a chunk's declared uncompressed size is checked against
//! [`MAX_CHUNK_UNCOMPRESSED_BYTES`] before anything is allocated. The mcap crate's own chunk
//! reader (`mcap::read::ChunkReader`) sets no record length limit, so a corrupt record length
//! inside a chunk made it allocate until the process aborted; chunks are decoded here with its
//! sans-io reader and an explicit limit instead.

use mcap::records::Record;

use super::wire::{Le, RECORD_PREFIX_BYTES};

/// Most bytes a chunk may declare uncompressed. The reader allocates a chunk's declared size
/// before decompressing it, so this bounds the memory one (possibly corrupt) chunk can take.
/// brule writes 256 KiB chunks; rosbag2 and Foxglove write a few MiB.
pub const MAX_CHUNK_UNCOMPRESSED_BYTES: u64 = 128 * 1024 * 1024;

/// Fixed part of a chunk header: start and end time, uncompressed size, CRC, compression
/// string length (the string follows), compressed size.
pub(super) const MIN_CHUNK_HEADER_BYTES: usize = 8 + 8 + 8 + 4 + 4 + 8;

/// A record decoded from a chunk and its offset in the chunk's uncompressed data.
pub(super) struct ChunkRecord {
    pub offset: u64,
    pub record: Record<'static>,
}

/// Feeds `parts` (in order) to a sans-io reader whenever it asks for bytes.
struct Feed<'a> {
    parts: Vec<&'a [u8]>,
}

impl Feed<'_> {
    fn fill(&mut self, dst: &mut [u8]) -> usize {
        let mut written = 0;
        while written < dst.len() {
            let Some(first) = self.parts.first_mut() else {
                break;
            };
            let n = first.len().min(dst.len() - written);
            dst[written..written + n].copy_from_slice(&first[..n]);
            *first = &first[n..];
            written += n;
            if first.is_empty() {
                self.parts.remove(0);
            }
        }
        written
    }
}

/// Parses a record of a kind the reader uses (header, footer, schema, channel, message, chunk,
/// metadata); `None` for the others (attachments, indexes, statistics, data end), which are
/// skipped without being parsed: `mcap::parse_record` panics on an attachment record shorter
/// than its fixed fields (found by fuzzing, mcap 0.26), and nothing here needs them.
pub(super) fn parse_used(opcode: u8, body: &[u8]) -> Option<mcap::McapResult<Record<'_>>> {
    use mcap::records::op;
    matches!(
        opcode,
        op::HEADER | op::FOOTER | op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK | op::METADATA
    )
    .then(|| mcap::parse_record(opcode, body))
}

/// Decodes the records of one chunk (`body` is the chunk record's body) with the mcap crate's
/// sans-io reader, with its record length limit set to what the chunk can hold: the declared
/// uncompressed size (itself at most [`MAX_CHUNK_UNCOMPRESSED_BYTES`]) or the chunk's own
/// bytes, whichever is larger. With `check_crc` the chunk is decompressed whole and its CRC
/// checked before any record is returned.
///
/// Returns the records decoded and, if decoding stopped early, why.
pub(super) fn chunk_records(body: &[u8], check_crc: bool) -> (Vec<ChunkRecord>, Option<String>) {
    let mut records = Vec::new();
    let header = match mcap::parse_record(mcap::records::op::CHUNK, body) {
        Ok(Record::Chunk { header, .. }) => header,
        Ok(_) => return (records, Some("not a chunk".into())),
        Err(e) => return (records, Some(format!("chunk header: {e}"))),
    };
    if header.uncompressed_size > MAX_CHUNK_UNCOMPRESSED_BYTES {
        return (
            records,
            Some(format!(
                "the chunk declares {} bytes uncompressed, over the limit of {MAX_CHUNK_UNCOMPRESSED_BYTES}",
                header.uncompressed_size
            )),
        );
    }
    if header.compression.is_empty() && header.uncompressed_size != header.compressed_size {
        return (
            records,
            Some(format!(
                "an uncompressed chunk declares {} bytes stored but {} bytes uncompressed",
                header.compressed_size, header.uncompressed_size
            )),
        );
    }
    // Both are at most MAX_CHUNK_UNCOMPRESSED_BYTES or the file length, so they fit in usize.
    let limit = (header.uncompressed_size as usize).max(body.len());
    let mut reader = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(check_crc)
            .with_prevalidate_chunk_crcs(check_crc)
            .with_record_length_limit(limit),
    );
    let mut prefix = [0u8; RECORD_PREFIX_BYTES];
    prefix[0] = mcap::records::op::CHUNK;
    prefix[1..].copy_from_slice(&(body.len() as u64).to_le_bytes());
    let mut feed = Feed {
        parts: vec![&prefix, body],
    };
    // Records follow each other in the uncompressed data: each starts where the last ended.
    let mut offset = 0u64;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(mcap::sans_io::LinearReadEvent::ReadRequest(need)) => {
                let n = feed.fill(reader.insert(need));
                reader.notify_read(n);
            }
            Ok(mcap::sans_io::LinearReadEvent::Record { data, opcode }) => {
                let at = offset;
                offset += (RECORD_PREFIX_BYTES + data.len()) as u64;
                match parse_used(opcode, data) {
                    Some(Ok(r)) => records.push(ChunkRecord {
                        offset: at,
                        record: r.into_owned(),
                    }),
                    Some(Err(e)) => return (records, Some(e.to_string())),
                    None => {}
                }
            }
            Err(e) => return (records, Some(e.to_string())),
        }
    }
    (records, None)
}

/// The body of an unfinished chunk (the writer streams a chunk to the file with placeholder
/// sizes and fills them in when it closes the chunk), rewritten with the sizes of the bytes
/// that are there and no CRC, so that its complete records can be decoded. `None` if not even
/// the header is there. `rest` starts at the chunk record's opcode.
pub(super) fn unfinished_chunk_body(rest: &[u8]) -> Option<Vec<u8>> {
    let body = rest.get(RECORD_PREFIX_BYTES..)?;
    let fixed = body.get(..MIN_CHUNK_HEADER_BYTES)?;
    let mut compression_len = Le::new(fixed.get(28..32)?);
    let compression_len = compression_len.u32()? as usize;
    let header_len = MIN_CHUNK_HEADER_BYTES.checked_add(compression_len)?;
    let data = body.get(header_len..)?;
    let compression = body.get(32..32 + compression_len)?;
    let mut out = Vec::with_capacity(header_len + data.len());
    out.extend_from_slice(fixed.get(..16)?); // start and end time
    let uncompressed = if compression.is_empty() {
        data.len() as u64
    } else {
        MAX_CHUNK_UNCOMPRESSED_BYTES
    };
    out.extend_from_slice(&uncompressed.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes()); // no CRC
    out.extend_from_slice(&(compression_len as u32).to_le_bytes());
    out.extend_from_slice(compression);
    out.extend_from_slice(&(data.len() as u64).to_le_bytes());
    out.extend_from_slice(data);
    Some(out)
}
