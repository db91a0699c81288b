//! Reading a config's TOML: its one-line error, the `[record]` section, and a section read
//! into its type with the failing key named. Shared by the config and every algorithm's
//! settings.

use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{0}")]
pub struct ConfigError(pub String);

pub(crate) fn err(msg: impl Into<String>) -> ConfigError {
    ConfigError(msg.into())
}

/// What to record besides the per-episode snapshots (SPEC §4).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordConfig {
    /// episodes whose reference batch is kept as `episode-N` (the final one is always kept)
    pub reference_episodes: Vec<u64>,
    /// record the actor's weights every this many steps in trace.safetensors (0: off)
    pub trace_every: u64,
    /// record the state and its TD error every this many steps (0: off)
    pub state_every: u64,
}

pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Section `name` of `root` (absent: the defaults), an error naming the key that fails.
pub(crate) fn section<T: serde::de::DeserializeOwned + Default>(
    root: &toml::Table,
    name: &str,
) -> Result<T, ConfigError> {
    let Some(v) = root.get(name) else {
        return Ok(T::default());
    };
    check_finite(v, name)?;
    deserialize_at(v.clone(), name)
}

/// `T` from `v`, an error naming the full key that failed (`adhdp.episodes: invalid type: …`).
pub(crate) fn deserialize_at<T: serde::de::DeserializeOwned>(
    v: toml::Value,
    name: &str,
) -> Result<T, ConfigError> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        let at = if path == "." || path.is_empty() {
            name.to_string()
        } else {
            format!("{name}.{path}")
        };
        err(format!("{at}: {}", one_line(e.inner().message())))
    })
}

/// NaN and ±inf are legal TOML but never a legal setting.
pub(crate) fn check_finite(v: &toml::Value, path: &str) -> Result<(), ConfigError> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Err(err(format!(
            "{path} = {f} is not a finite number; give a finite value"
        ))),
        toml::Value::Table(t) => t
            .iter()
            .try_for_each(|(k, v)| check_finite(v, &format!("{path}.{k}"))),
        toml::Value::Array(a) => a.iter().try_for_each(|v| check_finite(v, path)),
        _ => Ok(()),
    }
}
