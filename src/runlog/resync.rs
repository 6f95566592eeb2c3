//! Finding the next readable record after damage.
//!
//! When the record stream itself is damaged (a flipped opcode or length byte), the records
//! after it cannot be found by following lengths. MCAP has no sync markers, so the scan moves
//! forward one byte at a time to the first position where a record parses *and checks out*,
//! and goes on from there. "Checks out" is strict, so that garbage (mostly compressed chunk
//! data) is not taken for a record:
//! - a chunk: well formed (its compressed data exactly fills its declared length, which fits
//!   in the file), under the size limit, and it decompresses to its declared size with a
//!   matching CRC ([`super::chunk::chunk_records`]);
//! - a footer: exactly where a footer must be, before the closing magic at the end;
//! - a message: its channel is known, and the record after it is well formed too;
//! - any other kind: well formed ([`super::wire::well_formed`]: every nested length
//!   consumed exactly) and the record after it well formed too.
//!
//! Headers are only accepted at the start of the file. The scan is linear in the damaged
//! stretch: most positions are rejected on their opcode byte or their length.

use mcap::records::op;

use super::chunk::{MAX_CHUNK_UNCOMPRESSED_BYTES, chunk_records};
use super::wire::{RECORD_PREFIX_BYTES, body_at, chunk_head, well_formed};

/// The first position at or after `from` where a record checks out, if any.
/// `known_channel` says whether a channel id has been seen (in the file or its summary).
pub(super) fn next_record(
    buf: &[u8],
    from: usize,
    known_channel: &dyn Fn(u16) -> bool,
) -> Option<usize> {
    (from..buf.len()).find(|&pos| checks_out(buf, pos, known_channel))
}

/// Whether the record at `pos` checks out (see the module documentation).
pub(super) fn checks_out(buf: &[u8], pos: usize, known_channel: &dyn Fn(u16) -> bool) -> bool {
    // Cheap rejections first: this runs at every byte of a damaged stretch.
    match buf.get(pos) {
        Some(&opcode) if (op::FOOTER..=op::DATA_END).contains(&opcode) => {}
        _ => return false,
    }
    let Some((opcode, body)) = body_at(buf, pos) else {
        return false;
    };
    if !well_formed(opcode, body) {
        return false;
    }
    let end = pos + RECORD_PREFIX_BYTES + body.len();
    match opcode {
        op::CHUNK => chunk_checks_out(body),
        op::FOOTER => buf.get(end..) == Some(mcap::MAGIC),
        op::MESSAGE => {
            let channel = body.get(..2).map(|b| u16::from_le_bytes([b[0], b[1]]));
            channel.is_some_and(known_channel) && next_well_formed(buf, end)
        }
        _ => next_well_formed(buf, end),
    }
}

/// A chunk whose content matches its CRC and sizes. A chunk without a CRC (0: not computed)
/// must at least decompress to whole, parseable records, at least one of them.
fn chunk_checks_out(body: &[u8]) -> bool {
    let Some(head) = chunk_head(body) else {
        return false;
    };
    if head.uncompressed_size > MAX_CHUNK_UNCOMPRESSED_BYTES {
        return false;
    }
    let (records, stopped) = chunk_records(body, true);
    stopped.is_none() && (head.uncompressed_crc != 0 || !records.is_empty())
}

/// Whether a well-formed record (or the closing magic, or the end of the data) starts at `pos`.
fn next_well_formed(buf: &[u8], pos: usize) -> bool {
    let rest = buf.get(pos..).unwrap_or_default();
    rest.is_empty()
        || rest == mcap::MAGIC
        || body_at(buf, pos).is_some_and(|(opcode, body)| well_formed(opcode, body))
}
