//! Planning on a belief roadmap: the roadmap itself, the BRM search, BRULE, BRULE-E and the
//! baselines. Knows nothing of ROS, images or wall-clock time beyond an optional timeout.

pub mod roadmap;

pub use roadmap::{Roadmap, RoadmapError};
