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

    /// The largest max-hamming whose decode table stays small (well under 1 GB): libapriltag
    /// allocates `3 * ncodes * sum_{k<=h} C(nbits, k)` entries. 3 for up to 36 bits, 2 above
    /// (tagStandard41h12 at 3 would need about 1.2 GB).
    pub fn max_safe_hamming(self) -> u32 {
        if self.nbits() <= 36 { 3 } else { 2 }
    }
}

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
    /// Reads the layout of `kind` from libapriltag.
    pub fn load(kind: FamilyKind) -> Result<Self, super::ffi::FfiError> {
        super::ffi::family_layout(kind)
    }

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
