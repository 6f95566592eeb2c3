//! Tag sizes by id or id range. The size of a tag is the edge of its **black border square**, in
//! metres (not the printed paper, the most common user mistake with AprilTags).
//!
//! YAML form (inside a rig file, or on its own):
//! ```yaml
//! default_size_m: 0.16          # optional: ids matching no rule
//! sizes:
//!   - { first_id: 0, last_id: 9, size_m: 0.113 }
//!   - { id: 206, size_m: 0.072 }
//! ```
//! A single-id rule wins over a range; ranges must not overlap.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, require_positive};

/// One size rule: a single id (`id`) or an inclusive range (`first_id`..=`last_id`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagSizeRule {
    /// A single tag id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<u32>,
    /// First id of a range (inclusive).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first_id: Option<u32>,
    /// Last id of a range (inclusive).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_id: Option<u32>,
    /// Black border edge, metres.
    pub size_m: f64,
}

impl TagSizeRule {
    /// The inclusive id range this rule covers, or `None` if it is malformed.
    fn range(&self) -> Option<(u32, u32)> {
        match (self.id, self.first_id, self.last_id) {
            (Some(id), None, None) => Some((id, id)),
            (None, Some(a), Some(b)) if a <= b => Some((a, b)),
            _ => None,
        }
    }
}

/// Tag size lookup by id.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagSizes {
    /// Size for ids no rule matches (metres); `None`: such tags are skipped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub default_size_m: Option<f64>,
    /// Rules by id or id range.
    #[serde(default)]
    pub sizes: Vec<TagSizeRule>,
}

impl TagSizes {
    /// Every tag has the same size.
    pub fn uniform(size_m: f64) -> Self {
        TagSizes {
            default_size_m: Some(size_m),
            sizes: Vec::new(),
        }
    }

    /// The tags of the paper's Spot experiments: ids 0-9 0.113 m, 50-89 0.09525 m,
    /// 200-229 0.072 m.
    pub fn spot() -> Self {
        let r = |a, b, s| TagSizeRule {
            id: None,
            first_id: Some(a),
            last_id: Some(b),
            size_m: s,
        };
        TagSizes {
            default_size_m: None,
            sizes: vec![r(0, 9, 0.113), r(50, 89, 0.09525), r(200, 229, 0.072)],
        }
    }

    /// The size of tag `id` in metres, or `None` if no rule matches and there is no default.
    pub fn size_m(&self, id: u32) -> Option<f64> {
        let mut range_hit = None;
        for rule in &self.sizes {
            match rule.range() {
                Some((a, b)) if a == b && a == id => return Some(rule.size_m),
                Some((a, b)) if (a..=b).contains(&id) && range_hit.is_none() => {
                    range_hit = Some(rule.size_m)
                }
                _ => {}
            }
        }
        range_hit.or(self.default_size_m)
    }

    /// Checks sizes and id ranges; `prefix` is the key path of this table in `file`
    /// (e.g. `tags`), used in error messages.
    pub fn validate(&self, file: &Path, prefix: &str) -> Result<(), ConfigError> {
        if let Some(d) = self.default_size_m {
            require_positive(file, &format!("{prefix}.default_size_m"), d)?;
        }
        let mut ranges: Vec<(u32, u32, usize)> = Vec::new();
        for (i, rule) in self.sizes.iter().enumerate() {
            let key = format!("{prefix}.sizes[{i}]");
            require_positive(file, &format!("{key}.size_m"), rule.size_m)?;
            let Some((a, b)) = rule.range() else {
                return Err(ConfigError::invalid(
                    file,
                    key,
                    "give either `id` or both `first_id` and `last_id` (first_id <= last_id)",
                ));
            };
            for &(c, d, j) in &ranges {
                let both_ranges = a != b && c != d;
                let same_single = a == b && c == d && a == c;
                if (both_ranges && a <= d && c <= b) || same_single {
                    return Err(ConfigError::invalid(
                        file,
                        key,
                        format!("ids {a}..={b} overlap rule {prefix}.sizes[{j}] ({c}..={d})"),
                    ));
                }
            }
            ranges.push((a, b, i));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_ids_win_over_ranges_and_default_applies_last() {
        let mut t = TagSizes::spot();
        t.sizes.push(TagSizeRule {
            id: Some(206),
            first_id: None,
            last_id: None,
            size_m: 0.2,
        });
        t.default_size_m = Some(0.5);
        assert_eq!(t.size_m(0), Some(0.113));
        assert_eq!(t.size_m(9), Some(0.113));
        assert_eq!(t.size_m(89), Some(0.09525));
        assert_eq!(t.size_m(206), Some(0.2));
        assert_eq!(t.size_m(207), Some(0.072));
        assert_eq!(t.size_m(10), Some(0.5));
        t.default_size_m = None;
        assert_eq!(t.size_m(10), None);
        assert!(t.validate(Path::new("t.yaml"), "tags").is_ok());
    }

    #[test]
    fn overlapping_ranges_and_bad_sizes_name_the_rule() {
        let yaml = "sizes:\n  - {first_id: 0, last_id: 9, size_m: 0.1}\n  - {first_id: 5, last_id: 12, size_m: 0.2}\n";
        let t: TagSizes = crate::config::parse_yaml(yaml, Path::new("t.yaml")).unwrap();
        let e = t
            .validate(Path::new("t.yaml"), "tags")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("t.yaml") && e.contains("tags.sizes[1]") && e.contains("overlap"),
            "{e}"
        );

        let yaml = "sizes:\n  - {id: 3, size_m: -0.1}\n";
        let t: TagSizes = crate::config::parse_yaml(yaml, Path::new("t.yaml")).unwrap();
        let e = t
            .validate(Path::new("t.yaml"), "tags")
            .unwrap_err()
            .to_string();
        assert!(e.contains("tags.sizes[0].size_m"), "{e}");

        let yaml = "sizes:\n  - {id: 3, first_id: 1, size_m: 0.1}\n";
        let t: TagSizes = crate::config::parse_yaml(yaml, Path::new("t.yaml")).unwrap();
        let e = t
            .validate(Path::new("t.yaml"), "tags")
            .unwrap_err()
            .to_string();
        assert!(e.contains("tags.sizes[0]"), "{e}");
    }
}
