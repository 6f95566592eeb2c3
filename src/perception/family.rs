//! AprilTag families: which ones brule binds, and each family's bit layout (read from
//! libapriltag's own family struct) so the synthetic renderer draws the real patterns.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// A tag family bound from libapriltag. The Spot experiments used `tagStandard41h12`;
/// `tag36h11` is the common default elsewhere.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FamilyKind {
    #[serde(rename = "tag16h5")]
    Tag16h5,
    #[serde(rename = "tag25h9")]
    Tag25h9,
    #[serde(rename = "tag36h11")]
    Tag36h11,
    #[serde(rename = "tagCircle21h7")]
    TagCircle21h7,
    #[serde(rename = "tagStandard41h12")]
    TagStandard41h12,
    #[serde(rename = "tagStandard52h13")]
    TagStandard52h13,
}

impl FamilyKind {
    /// Every bound family.
    pub const ALL: [FamilyKind; 6] = [
        FamilyKind::Tag16h5,
        FamilyKind::Tag25h9,
        FamilyKind::Tag36h11,
        FamilyKind::TagCircle21h7,
        FamilyKind::TagStandard41h12,
        FamilyKind::TagStandard52h13,
    ];

    /// libapriltag's name for the family (`tag36h11`, ...), also what `apriltag -f` takes.
    pub fn name(self) -> &'static str {
        match self {
            FamilyKind::Tag16h5 => "tag16h5",
            FamilyKind::Tag25h9 => "tag25h9",
            FamilyKind::Tag36h11 => "tag36h11",
            FamilyKind::TagCircle21h7 => "tagCircle21h7",
            FamilyKind::TagStandard41h12 => "tagStandard41h12",
            FamilyKind::TagStandard52h13 => "tagStandard52h13",
        }
    }

    /// Number of data bits (the `NN` in `tagNNhM`); decode tables grow as `C(nbits, hamming)`.
    pub fn nbits(self) -> u32 {
        match self {
            FamilyKind::Tag16h5 => 16,
            FamilyKind::Tag25h9 => 25,
            FamilyKind::Tag36h11 => 36,
            FamilyKind::TagCircle21h7 => 21,
            FamilyKind::TagStandard41h12 => 41,
            FamilyKind::TagStandard52h13 => 52,
        }
    }

    /// Number of codes (tag ids) in the family, as libapriltag 3.3 defines it.
    pub fn ncodes(self) -> u64 {
        match self {
            FamilyKind::Tag16h5 => 30,
            FamilyKind::Tag25h9 => 35,
            FamilyKind::Tag36h11 => 587,
            FamilyKind::TagCircle21h7 => 38,
            FamilyKind::TagStandard41h12 => 2115,
            FamilyKind::TagStandard52h13 => 48714,
        }
    }

    /// Bytes libapriltag 3.3 allocates (and touches) for this family's decode table at
    /// `max_hamming`, or `None` for a max hamming libapriltag does not support (> 3) or whose
    /// table size overflows its `int` arithmetic (undefined behaviour in C).
    ///
    /// The codes within hamming distance h of a code number `sum_{k<=h} C(nbits, k)`, but
    /// `quick_decode_init` (apriltag.c, 3.3) sizes its open-addressing hash table by ordered bit
    /// tuples, three slots per entry:
    /// `capacity = ncodes * (1 + n + n(n-1) + n(n-1)(n-2))` (terms up to h), `nentries =
    /// 3 * capacity`, each a 16-byte `struct quick_decode_entry` (u64 code, u16 id, two u8,
    /// padded), all written at init. So tagStandard52h13 at 2 takes 6.3 GB and tag36h11 at 3
    /// takes 1.24 GB (peak resident memory measured with Debian's libapriltag 3.3).
    pub fn decode_table_bytes(self, max_hamming: u32) -> Option<u64> {
        if max_hamming > 3 {
            return None;
        }
        let n = u64::from(self.nbits());
        let ncodes = self.ncodes();
        // Ordered tuples of k distinct bit positions, k = 0..=max_hamming.
        let mut per_code = 0u64;
        let mut tuples = 1u64;
        for k in 0..=u64::from(max_hamming) {
            per_code += tuples;
            tuples *= n - k;
        }
        let capacity = ncodes * per_code;
        let nentries = 3 * capacity;
        // libapriltag keeps both in a C `int`.
        if nentries > i32::MAX as u64 {
            return None;
        }
        Some(nentries * DECODE_ENTRY_BYTES)
    }

    /// The number of distinct codewords within `max_hamming` bits of some tag
    /// (`ncodes * sum_{k<=h} C(nbits, k)`): what the decode table holds, as opposed to what it
    /// allocates ([`Self::decode_table_bytes`]).
    pub fn codes_within_hamming(self, max_hamming: u32) -> u64 {
        let n = u64::from(self.nbits());
        let mut total = 0u64;
        let mut binom = 1u64;
        for k in 0..=u64::from(max_hamming) {
            total += binom;
            binom = binom * (n - k) / (k + 1);
        }
        self.ncodes() * total
    }
}

/// `sizeof(struct quick_decode_entry)` in libapriltag 3.3 on 64-bit targets: `uint64_t rcode;
/// uint16_t id; uint8_t hamming; uint8_t rotation;` = 12 bytes, padded to 16.
pub const DECODE_ENTRY_BYTES: u64 = 16;

impl fmt::Display for FamilyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A family name that brule does not bind.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown tag family `{0}` (known: tag16h5, tag25h9, tag36h11, tagCircle21h7, tagStandard41h12, tagStandard52h13)"
)]
pub struct UnknownFamily(pub String);

impl FromStr for FamilyKind {
    type Err = UnknownFamily;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        FamilyKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownFamily(s.to_string()))
    }
}

/// A family's code book and bit positions, copied from libapriltag's `apriltag_family_t`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FamilyLayout {
    /// Which family.
    pub kind: FamilyKind,
    /// One code per tag id; bit `nbits - 1 - i` is data bit `i`.
    pub codes: Vec<u64>,
    /// Cell (x, y) of data bit `i`, relative to the top-left cell of the black border; negative
    /// for bits outside it.
    pub bits: Vec<(i32, i32)>,
    /// Cells across the border square (the tag size is measured on this square).
    pub width_at_border: i32,
    /// Cells across the whole pattern.
    pub total_width: i32,
    /// True for families whose border is white inside black (standard and circle families).
    pub reversed_border: bool,
    /// Minimum hamming distance between codes.
    pub min_hamming: u32,
}

impl FamilyLayout {
    /// Number of tag ids in the family.
    pub fn len(&self) -> usize {
        self.codes.len()
    }

    /// True if the family has no codes (never for a bound family).
    pub fn is_empty(&self) -> bool {
        self.codes.is_empty()
    }

    /// The pattern of tag `id` as `total_width` x `total_width` cells, row-major, row 0 at the
    /// top as seen from the front, 0 = black and 255 = white (the same picture as libapriltag's
    /// `apriltag_to_image`). `None` if `id` is not in the family.
    pub fn cells(&self, id: u32) -> Option<Vec<u8>> {
        let code = *self.codes.get(id as usize)?;
        let tw = usize::try_from(self.total_width).ok()?;
        let mut cells = vec![0u8; tw * tw];
        // A one-cell-wide white square outline: around the black border for the classic
        // families, or the inner white ring of the reversed-border families.
        let ring = self.width_at_border + if self.reversed_border { 0 } else { 2 };
        let ring_start = (self.total_width - ring) / 2;
        let ring_end = ring_start + ring - 1;
        let mut set = |x: i32, y: i32| {
            if (0..self.total_width).contains(&x)
                && (0..self.total_width).contains(&y)
                && let Some(c) = cells.get_mut(y as usize * tw + x as usize)
            {
                *c = 255;
            }
        };
        for i in ring_start..=ring_end {
            set(i, ring_start);
            set(i, ring_end);
            set(ring_start, i);
            set(ring_end, i);
        }
        let origin = (self.total_width - self.width_at_border) / 2;
        let nbits = self.bits.len();
        for (i, &(bx, by)) in self.bits.iter().enumerate() {
            if (code >> (nbits - 1 - i)) & 1 == 1 {
                set(bx + origin, by + origin);
            }
        }
        Some(cells)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for k in FamilyKind::ALL {
            assert_eq!(k.name().parse::<FamilyKind>().unwrap(), k);
        }
        assert!("tag36h10".parse::<FamilyKind>().is_err());
    }

    #[test]
    fn ncodes_match_the_library_layouts() {
        for k in FamilyKind::ALL {
            let layout = FamilyLayout::load(k).unwrap();
            assert_eq!(layout.len() as u64, k.ncodes(), "{k}");
            assert_eq!(layout.bits.len() as u32, k.nbits(), "{k}");
        }
    }

    #[test]
    fn decode_table_estimate_matches_the_measured_allocations() {
        // Measured with Debian's libapriltag 3.3 (peak RSS of a detector): 6.2 GB and 1.3 GB.
        let big = FamilyKind::TagStandard52h13.decode_table_bytes(2).unwrap();
        assert_eq!(big, 48714 * (1 + 52 + 52 * 51) * 3 * 16);
        assert!((6.0e9..6.5e9).contains(&(big as f64)), "{big}");
        let t36 = FamilyKind::Tag36h11.decode_table_bytes(3).unwrap();
        assert!((1.2e9..1.3e9).contains(&(t36 as f64)), "{t36}");
        // Small tables: tag16h5 at 0 is 30 codes x 3 slots.
        assert_eq!(FamilyKind::Tag16h5.decode_table_bytes(0), Some(30 * 3 * 16));
        // tagStandard52h13 at 3 overflows libapriltag's `int`; above 3 is unsupported.
        assert_eq!(FamilyKind::TagStandard52h13.decode_table_bytes(3), None);
        assert_eq!(FamilyKind::Tag16h5.decode_table_bytes(4), None);
        // The table holds the distinct codewords, fewer than its slots.
        assert_eq!(
            FamilyKind::Tag36h11.codes_within_hamming(2),
            587 * (1 + 36 + 36 * 35 / 2)
        );
        for k in FamilyKind::ALL {
            for h in 0..=2 {
                let slots = k.decode_table_bytes(h).unwrap() / DECODE_ENTRY_BYTES;
                assert!(slots >= 3 * k.codes_within_hamming(h), "{k} {h}");
            }
        }
    }

    #[test]
    fn layouts_match_the_documented_family_parameters() {
        let f = FamilyLayout::load(FamilyKind::Tag36h11).unwrap();
        assert_eq!(
            (
                f.len(),
                f.bits.len(),
                f.width_at_border,
                f.total_width,
                f.reversed_border,
                f.min_hamming
            ),
            (587, 36, 8, 10, false, 11)
        );
        let s = FamilyLayout::load(FamilyKind::TagStandard41h12).unwrap();
        assert_eq!(
            (
                s.len(),
                s.bits.len(),
                s.width_at_border,
                s.total_width,
                s.reversed_border,
                s.min_hamming
            ),
            (2115, 41, 5, 9, true, 12)
        );
    }

    #[test]
    fn cells_equal_libapriltag_apriltag_to_image() {
        for kind in FamilyKind::ALL {
            let layout = FamilyLayout::load(kind).unwrap();
            let n = layout.len() as u32;
            for id in [0, 1, 7, n / 2, n - 1] {
                let ours = layout.cells(id).unwrap();
                let theirs = super::super::ffi::library_tag_image(kind, id)
                    .unwrap()
                    .unwrap();
                assert_eq!(ours, theirs, "{kind} id {id}");
            }
            assert!(layout.cells(n).is_none());
            assert!(
                super::super::ffi::library_tag_image(kind, n)
                    .unwrap()
                    .is_none()
            );
        }
    }
}
