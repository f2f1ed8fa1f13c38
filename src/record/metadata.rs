//! The `graspsim` metadata record of a recording: what `run` (or `try --record`) writes and what
//! `replay` reads, as one type. MCAP metadata is a map of strings, so the type converts to and
//! from one; an empty string stands for "none".

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The name of the metadata record.
pub const NAME: &str = "graspsim";

/// A metadata record that is not graspsim's, or lacks a field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct MetadataError(pub String);

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunMetadata {
    pub graspsim_version: String,
    pub git_commit: String,
    pub command_line: String,
    /// RFC 3339, UTC.
    pub started: String,
    pub suite: String,
    pub suite_path: String,
    pub suite_sha256: String,
    pub detector: String,
    /// Empty for detectors without a model.
    pub model: String,
    pub model_sha256: String,
    pub gripper: String,
    pub gripper_sha256: String,
    pub top_k: usize,
    pub seed: u64,
    /// `I/N` for a shard, else empty.
    pub shard: String,
}

impl RunMetadata {
    /// The string map MCAP stores.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let serde_json::Value::Object(m) =
            serde_json::to_value(self).expect("plain data serialises")
        else {
            return BTreeMap::new();
        };
        m.into_iter()
            .map(|(k, v)| {
                let s = match v {
                    serde_json::Value::String(s) => s,
                    other => other.to_string(),
                };
                (k, s)
            })
            .collect()
    }

    /// Reads the map back; a key missing or a number that does not parse names itself.
    pub fn from_map(m: &BTreeMap<String, String>) -> Result<RunMetadata, MetadataError> {
        let get = |k: &str| {
            m.get(k)
                .cloned()
                .ok_or_else(|| MetadataError(format!("the metadata record lacks {k:?}")))
        };
        let num = |k: &str| -> Result<u64, MetadataError> {
            get(k)?
                .parse()
                .map_err(|_| MetadataError(format!("the metadata's {k:?} is not a number")))
        };
        Ok(RunMetadata {
            graspsim_version: get("graspsim_version")?,
            git_commit: get("git_commit")?,
            command_line: get("command_line")?,
            started: get("started")?,
            suite: get("suite")?,
            suite_path: get("suite_path")?,
            suite_sha256: get("suite_sha256")?,
            detector: get("detector")?,
            model: get("model")?,
            model_sha256: get("model_sha256")?,
            gripper: get("gripper")?,
            gripper_sha256: get("gripper_sha256")?,
            top_k: num("top_k")? as usize,
            seed: num("seed")?,
            shard: get("shard")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_round_trips_through_the_string_map() {
        let m = RunMetadata {
            graspsim_version: "0.1.0".into(),
            suite: "default".into(),
            top_k: 3,
            seed: 7,
            ..Default::default()
        };
        let map = m.to_map();
        assert_eq!(map["top_k"], "3");
        assert_eq!(map["suite"], "default");
        assert_eq!(RunMetadata::from_map(&map).unwrap(), m);
        let mut broken = map.clone();
        broken.remove("gripper_sha256");
        assert!(RunMetadata::from_map(&broken)
            .unwrap_err()
            .0
            .contains("gripper_sha256"));
    }
}
