//! The rosbag2 side of a run log: each channel's offered QoS as rosbag2 records it, the bag
//! directory layout, and its `metadata.yaml`, so `ros2 bag info`, `ros2 bag play` and the
//! `rosbags` reader open a run's log as a bag.
//!
//! Layout (when [`super::RunLogOptions::rosbag2`] is on, as for `brule run --log`): the path the
//! user gives names the bag. `--log out/run.mcap` and `--log out/run` both write the bag
//! directory `out/run/` holding `run_0.mcap` and `metadata.yaml` (rosbag2's own naming:
//! `<bag>_<index>.<ext>`). [`resolve_log_file`] maps any of the three spellings (`out/run.mcap`,
//! `out/run`, `out/run/run_0.mcap`) back to the MCAP file, so `brule analyze` takes what
//! `brule run` was given. A bare `.mcap` (older logs, `rosbag2: false`) is read as it is.
//!
//! `metadata.yaml` is written when the log is closed (as rosbag2 does); a run killed before
//! that leaves the MCAP alone, which `brule analyze` reads and `ros2 bag reindex` can index.
//!
//! QoS: rosbags and rosbag2 match the topics of `metadata.yaml` to the MCAP channels on name,
//! type, serialization format and `offered_qos_profiles`, so both carry the same string
//! ([`OfferedQos::yaml`], the version-8 form Jazzy's rosbag2 writes: enums as integers,
//! infinite durations as `9223372036 s 854775807 ns`). The one-message topics (plan, run
//! metadata) are transient-local so `ros2 bag play` hands them to late subscribers.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::topics;

/// Version of the rosbag2 metadata format written (Iron/Jazzy write 8; Humble reads the
/// fields it knows and ignores the rest).
pub const ROSBAG2_METADATA_VERSION: u32 = 8;

/// The name of the bag metadata file inside a bag directory.
pub const METADATA_FILE: &str = "metadata.yaml";

/// A QoS profile as offered by a publisher, in the terms rosbag2 records.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OfferedQos {
    /// Reliable (true) or best effort.
    pub reliable: bool,
    /// Transient-local (true: late subscribers get the last `depth` samples) or volatile.
    pub transient_local: bool,
    /// Keep-last depth.
    pub depth: u32,
}

/// rmw's "infinite" duration as rosbag2 (Iron and newer) writes it.
const INFINITE: QosTime = QosTime {
    sec: 9_223_372_036,
    nsec: 854_775_807,
};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct QosTime {
    sec: u64,
    nsec: u64,
}

/// One entry of `offered_qos_profiles`, field names and integer enums as rosbag2 writes them
/// (`rmw_qos_*_policy_e`: history 1 = keep last; reliability 1 = reliable, 2 = best effort;
/// durability 1 = transient local, 2 = volatile; liveliness 1 = automatic).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct QosYaml {
    history: u8,
    depth: u32,
    reliability: u8,
    durability: u8,
    deadline: QosTime,
    lifespan: QosTime,
    liveliness: u8,
    liveliness_lease_duration: QosTime,
    avoid_ros_namespace_conventions: bool,
}

impl OfferedQos {
    /// Reliable, volatile, keep-last `depth`: the live publishers' profile.
    pub const fn reliable(depth: u32) -> Self {
        Self {
            reliable: true,
            transient_local: false,
            depth,
        }
    }

    /// Reliable, transient-local, keep-last 1: a "latched" one-message topic.
    pub const fn latched() -> Self {
        Self {
            reliable: true,
            transient_local: true,
            depth: 1,
        }
    }

    /// The `offered_qos_profiles` string (a YAML list with one profile) of the MCAP channel and
    /// of `metadata.yaml`.
    pub fn yaml(&self) -> String {
        let profile = QosYaml {
            history: 1,
            depth: self.depth,
            reliability: if self.reliable { 1 } else { 2 },
            durability: if self.transient_local { 1 } else { 2 },
            deadline: INFINITE,
            lifespan: INFINITE,
            liveliness: 1,
            liveliness_lease_duration: INFINITE,
            avoid_ros_namespace_conventions: false,
        };
        // Serialising a plain struct of integers and a bool cannot fail; an empty string (no
        // profile) is what rosbag2 writes when it knows none.
        serde_saphyr::to_string(&vec![profile])
            .map(|s| s.trim_end().to_string())
            .unwrap_or_default()
    }
}

/// The QoS each of our topics is logged with: what the live node offers for it (see
/// `ros::outputs`), transient-local for the one-message topics.
pub fn offered_qos(topic: &str) -> OfferedQos {
    match topic {
        topics::PLAN_PATH | topics::PLAN_INFO | topics::RUN_METADATA | topics::MAP_LANDMARKS => {
            OfferedQos::latched()
        }
        topics::TF => OfferedQos::reliable(100),
        topics::DETECTIONS => OfferedQos::reliable(50),
        _ => OfferedQos::reliable(10),
    }
}

/// The channel metadata map of a topic (`offered_qos_profiles`).
pub fn channel_metadata(topic: &str) -> BTreeMap<String, String> {
    BTreeMap::from([(
        "offered_qos_profiles".to_string(),
        offered_qos(topic).yaml(),
    )])
}

/// Where a bag given as `path` lives: its directory and its MCAP file. `out/run.mcap` and
/// `out/run` both give (`out/run/`, `out/run/run_0.mcap`).
pub fn bag_paths(path: &Path) -> (PathBuf, PathBuf) {
    let dir = if path.extension().is_some_and(|e| e == "mcap") {
        path.with_extension("")
    } else {
        path.to_path_buf()
    };
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".to_string());
    let file = dir.join(format!("{name}_0.mcap"));
    (dir, file)
}

/// The MCAP file a log path names: the file itself; for a bag directory, the first file its
/// `metadata.yaml` lists (else its only `.mcap`); for `out/run.mcap` that does not exist but
/// the bag `out/run/` does, that bag's file. Anything else is returned unchanged (and fails to
/// open with the reader's error naming it).
pub fn resolve_log_file(path: &Path) -> PathBuf {
    if path.is_file() {
        return path.to_path_buf();
    }
    if path.is_dir() {
        return file_of_bag_dir(path).unwrap_or_else(|| path.to_path_buf());
    }
    if path.extension().is_some_and(|e| e == "mcap") {
        let (dir, _) = bag_paths(path);
        if dir.is_dir()
            && let Some(f) = file_of_bag_dir(&dir)
        {
            return f;
        }
    }
    path.to_path_buf()
}

fn file_of_bag_dir(dir: &Path) -> Option<PathBuf> {
    if let Ok(text) = std::fs::read_to_string(dir.join(METADATA_FILE))
        && let Ok(meta) = serde_saphyr::from_str::<BagMetadataFile>(&text)
        && let Some(first) = meta.rosbag2_bagfile_information.relative_file_paths.first()
    {
        let f = dir.join(first);
        if f.is_file() {
            return Some(f);
        }
    }
    let mut mcaps: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    mcaps.sort();
    (mcaps.len() == 1).then(|| mcaps.swap_remove(0))
}

/// `{nanoseconds: n}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Nanoseconds {
    /// Nanoseconds.
    pub nanoseconds: u64,
}

/// `{nanoseconds_since_epoch: n}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SinceEpoch {
    /// Nanoseconds since the Unix epoch (our log times).
    pub nanoseconds_since_epoch: u64,
}

/// A topic's entry in `metadata.yaml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    /// Topic name.
    pub name: String,
    /// `pkg/msg/Type`.
    #[serde(rename = "type")]
    pub type_name: String,
    /// `cdr`.
    pub serialization_format: String,
    /// The same string as the channel's metadata.
    pub offered_qos_profiles: String,
    /// RIHS01 hash of the type description; empty (we do not compute it; rosbag2 accepts it).
    #[serde(default)]
    pub type_description_hash: String,
}

/// A topic with its message count.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopicWithCount {
    /// The topic.
    pub topic_metadata: TopicMetadata,
    /// Messages on it.
    pub message_count: u64,
}

/// One storage file of the bag.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FileInformation {
    /// Relative to the bag directory.
    pub path: String,
    /// Earliest log time.
    pub starting_time: SinceEpoch,
    /// Latest minus earliest log time.
    pub duration: Nanoseconds,
    /// Messages in the file.
    pub message_count: u64,
}

/// The `rosbag2_bagfile_information` mapping of `metadata.yaml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    /// [`ROSBAG2_METADATA_VERSION`].
    pub version: u32,
    /// `mcap`.
    pub storage_identifier: String,
    /// The storage files, relative to the bag directory.
    pub relative_file_paths: Vec<String>,
    /// Latest minus earliest log time.
    pub duration: Nanoseconds,
    /// Earliest log time.
    pub starting_time: SinceEpoch,
    /// All messages.
    pub message_count: u64,
    /// Every topic.
    pub topics_with_message_count: Vec<TopicWithCount>,
    /// Empty: MCAP chunk compression is internal to the storage file.
    pub compression_format: String,
    /// Empty, as above.
    pub compression_mode: String,
    /// Per file.
    pub files: Vec<FileInformation>,
    /// Free-form: the run id and the brule log format version.
    #[serde(default)]
    pub custom_data: BTreeMap<String, String>,
    /// The distribution family this binary speaks (`jazzy` or `humble`).
    #[serde(default)]
    pub ros_distro: String,
}

/// The whole `metadata.yaml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BagMetadataFile {
    /// The one top-level key.
    pub rosbag2_bagfile_information: BagMetadata,
}

/// What the writer knows about one topic when it closes the bag.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicRecord {
    /// Topic name.
    pub topic: String,
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// Messages written.
    pub count: u64,
}

/// Builds `metadata.yaml` for one MCAP file `file_name` with `topics`, log times
/// `first_ns..=last_ns` (`None` if no message was written).
pub fn bag_metadata(
    file_name: &str,
    topics: &[TopicRecord],
    span_ns: Option<(u64, u64)>,
    custom_data: BTreeMap<String, String>,
) -> BagMetadataFile {
    let (start, end) = span_ns.unwrap_or((0, 0));
    let duration = Nanoseconds {
        nanoseconds: end.saturating_sub(start),
    };
    let starting_time = SinceEpoch {
        nanoseconds_since_epoch: start,
    };
    let message_count = topics.iter().map(|t| t.count).sum();
    let family = crate::ros::RosDistroFamily::compiled().cargo_feature();
    BagMetadataFile {
        rosbag2_bagfile_information: BagMetadata {
            version: ROSBAG2_METADATA_VERSION,
            storage_identifier: "mcap".into(),
            relative_file_paths: vec![file_name.to_string()],
            duration,
            starting_time,
            message_count,
            topics_with_message_count: topics
                .iter()
                .map(|t| TopicWithCount {
                    topic_metadata: TopicMetadata {
                        name: t.topic.clone(),
                        type_name: t.type_name.clone(),
                        serialization_format: "cdr".into(),
                        offered_qos_profiles: offered_qos(&t.topic).yaml(),
                        type_description_hash: String::new(),
                    },
                    message_count: t.count,
                })
                .collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            files: vec![FileInformation {
                path: file_name.to_string(),
                starting_time,
                duration,
                message_count,
            }],
            custom_data,
            ros_distro: family.to_string(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qos_yaml_has_rosbag2_fields_and_integer_enums() {
        let y = OfferedQos::latched().yaml();
        let parsed: Vec<QosYaml> = serde_saphyr::from_str(&y).unwrap();
        assert_eq!(parsed.len(), 1);
        let q = &parsed[0];
        assert_eq!(
            (q.history, q.depth, q.reliability, q.durability),
            (1, 1, 1, 1)
        );
        assert_eq!(q.deadline, INFINITE);
        let v: Vec<QosYaml> = serde_saphyr::from_str(&OfferedQos::reliable(10).yaml()).unwrap();
        assert_eq!((v[0].depth, v[0].durability), (10, 2));
        assert_eq!(offered_qos(topics::PLAN_INFO), OfferedQos::latched());
        assert_eq!(offered_qos(topics::RUN_METADATA), OfferedQos::latched());
        assert_eq!(offered_qos(topics::ODOMETRY), OfferedQos::reliable(10));
    }

    #[test]
    fn every_spelling_of_a_bag_names_the_same_directory() {
        let (d, f) = bag_paths(Path::new("out/run.mcap"));
        assert_eq!(
            (d.as_path(), f.as_path()),
            (Path::new("out/run"), Path::new("out/run/run_0.mcap"))
        );
        assert_eq!(bag_paths(Path::new("out/run")), (d.clone(), f.clone()));
        let tmp = tempfile::tempdir().unwrap();
        let (dir, file) = bag_paths(&tmp.path().join("r1.mcap"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(&file, b"x").unwrap();
        for given in [tmp.path().join("r1.mcap"), dir.clone(), file.clone()] {
            assert_eq!(resolve_log_file(&given), file, "{}", given.display());
        }
        let bare = tmp.path().join("bare.mcap");
        std::fs::write(&bare, b"x").unwrap();
        assert_eq!(resolve_log_file(&bare), bare);
        let missing = tmp.path().join("missing.mcap");
        assert_eq!(resolve_log_file(&missing), missing);
    }

    #[test]
    fn metadata_yaml_round_trips_and_names_the_file() {
        let topics = [TopicRecord {
            topic: topics::PLAN_INFO.into(),
            type_name: "brule_msgs/msg/PlanInfo".into(),
            count: 1,
        }];
        let m = bag_metadata("r_0.mcap", &topics, Some((5, 12)), BTreeMap::new());
        let text = serde_saphyr::to_string(&m).unwrap();
        let back: BagMetadataFile = serde_saphyr::from_str(&text).unwrap();
        assert_eq!(back, m);
        let b = &back.rosbag2_bagfile_information;
        assert_eq!(b.duration.nanoseconds, 7);
        assert_eq!(b.starting_time.nanoseconds_since_epoch, 5);
        assert_eq!(b.relative_file_paths, vec!["r_0.mcap".to_string()]);
        assert_eq!(
            b.topics_with_message_count[0]
                .topic_metadata
                .offered_qos_profiles,
            OfferedQos::latched().yaml()
        );
    }
}
