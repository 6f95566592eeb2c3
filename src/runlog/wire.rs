//! The MCAP record layout, checked by hand: whether a record body is well formed, with every
//! nested length (strings, maps, arrays, a chunk's compressed data) consumed exactly.
//!
//! Why by hand: a damaged file is read by scanning for records that check out
//! ([`super::resync`]), so the test must be strict (garbage must not pass), cheap (it runs at
//! every byte of a damaged stretch) and must never panic or allocate (`mcap::parse_record`
//! allocates strings and maps, and panics on a short attachment record, mcap 0.26). A body
//! that passes is safe to hand to `mcap::parse_record`. Field layouts are those of the mcap
//! crate's `records.rs` (the MCAP spec, v0).

use mcap::records::op;

/// Opcode and length prefix of every MCAP record.
pub(super) const RECORD_PREFIX_BYTES: usize = 9;

/// Length of a footer record's body: summary start, summary offset start, summary CRC.
pub(super) const FOOTER_BODY_BYTES: usize = 8 + 8 + 4;

/// A little-endian reader over a byte slice: every read is bounds-checked and gives `None`
/// past the end.
#[derive(Clone, Copy)]
pub(super) struct Le<'a> {
    rest: &'a [u8],
}

impl<'a> Le<'a> {
    pub(super) fn new(bytes: &'a [u8]) -> Self {
        Self { rest: bytes }
    }

    /// The next `n` bytes.
    pub(super) fn take(&mut self, n: u64) -> Option<&'a [u8]> {
        let n = usize::try_from(n).ok()?;
        let (head, tail) = self.rest.split_at_checked(n)?;
        self.rest = tail;
        Some(head)
    }

    fn array<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.take(N as u64)?.try_into().ok()
    }

    pub(super) fn u8(&mut self) -> Option<u8> {
        Some(self.array::<1>()?[0])
    }

    pub(super) fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.array()?))
    }

    pub(super) fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.array()?))
    }

    pub(super) fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.array()?))
    }

    /// A `u32`-length-prefixed byte string.
    pub(super) fn prefixed(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()?;
        self.take(u64::from(n))
    }

    /// A `u32`-length-prefixed UTF-8 string.
    pub(super) fn string(&mut self) -> Option<&'a str> {
        std::str::from_utf8(self.prefixed()?).ok()
    }

    /// A `u32`-byte-length-prefixed map of string to string, every entry well formed.
    fn string_map(&mut self) -> Option<()> {
        let mut map = Le::new(self.prefixed()?);
        while !map.is_empty() {
            map.string()?;
            map.string()?;
        }
        Some(())
    }

    /// A `u32`-byte-length-prefixed array of fixed-size entries: the byte length must be a
    /// whole number of entries. Returns the entries' bytes.
    pub(super) fn fixed_array(&mut self, entry_bytes: usize) -> Option<&'a [u8]> {
        let bytes = self.prefixed()?;
        bytes.len().is_multiple_of(entry_bytes).then_some(bytes)
    }

    pub(super) fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }
}

/// The opcode and declared body length of the record at `pos`, if its prefix is in `buf`.
pub(super) fn prefix_at(buf: &[u8], pos: usize) -> Option<(u8, u64)> {
    let mut r = Le::new(buf.get(pos..)?);
    Some((r.u8()?, r.u64()?))
}

/// The body of the record at `pos` when its prefix is there and its declared length fits in
/// what is left of `buf`.
pub(super) fn body_at(buf: &[u8], pos: usize) -> Option<(u8, &[u8])> {
    let (opcode, len) = prefix_at(buf, pos)?;
    let mut r = Le::new(buf.get(pos.checked_add(RECORD_PREFIX_BYTES)?..)?);
    Some((opcode, r.take(len)?))
}

/// The fixed fields of a chunk header, read without allocating.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct ChunkHead {
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub uncompressed_size: u64,
    pub uncompressed_crc: u32,
    pub compressed_size: u64,
}

/// The header of a chunk record body, when it is well formed (its compressed data exactly
/// fills the rest of the body).
pub(super) fn chunk_head(body: &[u8]) -> Option<ChunkHead> {
    let mut r = Le::new(body);
    let message_start_time = r.u64()?;
    let message_end_time = r.u64()?;
    let uncompressed_size = r.u64()?;
    let uncompressed_crc = r.u32()?;
    r.string()?;
    let compressed_size = r.u64()?;
    r.take(compressed_size)?;
    r.is_empty().then_some(ChunkHead {
        message_start_time,
        message_end_time,
        uncompressed_size,
        uncompressed_crc,
        compressed_size,
    })
}

/// The channel id and entry count of a message index record body, when well formed.
pub(super) fn message_index_count(body: &[u8]) -> Option<(u16, u64)> {
    let mut r = Le::new(body);
    let channel = r.u16()?;
    let entries = r.fixed_array(16)?;
    r.is_empty().then_some((channel, entries.len() as u64 / 16))
}

/// The (log time, offset in the chunk's uncompressed records) entries of a well-formed
/// message index record body.
pub(super) fn message_index_entries(body: &[u8]) -> Option<(u16, Vec<(u64, u64)>)> {
    let mut r = Le::new(body);
    let channel = r.u16()?;
    let mut entries = Le::new(r.fixed_array(16)?);
    if !r.is_empty() {
        return None;
    }
    let mut out = Vec::new();
    while !entries.is_empty() {
        out.push((entries.u64()?, entries.u64()?));
    }
    Some((channel, out))
}

/// Whether `body` is a well-formed record of kind `opcode`: every field present, every nested
/// length consumed exactly, strings UTF-8, nothing left over. Unknown opcodes (0, 0x10 and
/// up: brule and the mcap crate write none) are not well formed; neither is a header or
/// footer checked here in isolation of its position (see [`super::resync`]).
pub(super) fn well_formed(opcode: u8, body: &[u8]) -> bool {
    let mut r = Le::new(body);
    let fields = match opcode {
        op::HEADER => r.string().and(r.string()).map(drop),
        op::FOOTER => return body.len() == FOOTER_BODY_BYTES,
        op::SCHEMA => r
            .u16()
            .filter(|&id| id != 0)
            .and(r.string())
            .and(r.string())
            .and(r.prefixed())
            .map(drop),
        op::CHANNEL => r
            .u16()
            .and(r.u16())
            .and(r.string())
            .filter(|topic| !topic.is_empty())
            .and(r.string())
            .and(r.string_map()),
        op::MESSAGE => return body.len() >= 2 + 4 + 8 + 8,
        op::CHUNK => return chunk_head(body).is_some(),
        op::MESSAGE_INDEX => return message_index_count(body).is_some(),
        op::CHUNK_INDEX => r
            .take(4 * 8)
            .and(r.fixed_array(2 + 8))
            .and(r.u64())
            .and(r.string())
            .and(r.take(2 * 8))
            .map(drop),
        op::ATTACHMENT => r
            .take(2 * 8)
            .and(r.string())
            .and(r.string())
            .and(r.u64())
            .and_then(|n| r.take(n))
            .and(r.u32())
            .map(drop),
        op::ATTACHMENT_INDEX => r.take(5 * 8).and(r.string()).and(r.string()).map(drop),
        op::STATISTICS => r
            .take(8 + 2 + 4 * 4 + 2 * 8)
            .and(r.fixed_array(2 + 8))
            .map(drop),
        op::METADATA => r
            .string()
            .filter(|name| !name.is_empty())
            .and(r.string_map()),
        op::METADATA_INDEX => r.take(2 * 8).and(r.string()).map(drop),
        op::SUMMARY_OFFSET => r.take(1 + 2 * 8).map(drop),
        op::DATA_END => r.u32().map(drop),
        _ => None,
    };
    fields.is_some() && r.is_empty()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_lengths_must_be_consumed_exactly() {
        // Metadata "m" with one entry a=b.
        let mut body = Vec::new();
        body.extend_from_slice(&1u32.to_le_bytes());
        body.push(b'm');
        let entry: Vec<u8> =
            [&1u32.to_le_bytes()[..], b"a", &1u32.to_le_bytes()[..], b"b"].concat();
        body.extend_from_slice(&(entry.len() as u32).to_le_bytes());
        body.extend_from_slice(&entry);
        assert!(well_formed(op::METADATA, &body));
        let mut longer = body.clone();
        longer.push(0);
        assert!(!well_formed(op::METADATA, &longer), "a byte left over");
        assert!(!well_formed(op::METADATA, &body[..body.len() - 1]), "cut");
        let mut bad_map = body.clone();
        bad_map[5] += 1;
        assert!(
            !well_formed(op::METADATA, &bad_map),
            "map length off by one"
        );
        assert!(!well_formed(0x42, &body), "unknown opcode");
        assert!(!well_formed(op::ATTACHMENT, &[0; 3]), "short attachment");
        assert!(!well_formed(op::MESSAGE_INDEX, &[1, 0, 17, 0, 0, 0]));
    }
}
