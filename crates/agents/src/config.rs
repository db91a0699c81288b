//! Training configuration: a TOML file, `--set key=value` overrides, plant presets, and
//! validation. Every error is one line naming the key and what to change.

use crate::algorithm::{choices, AlgorithmSpec};
pub use crate::algorithm::{Algorithm, Config};
use crate::section::{check_finite, err, one_line, section};
pub use crate::section::{ConfigError, RecordConfig};
use crate::ALGORITHMS;
use plants::Plant;
use serde::Deserialize;

/// The config's top-level keys: every algorithm's section between the plant and the record.
fn top_keys() -> Vec<&'static str> {
    let mut keys = vec!["algorithm", "seed", "plant"];
    keys.extend(ALGORITHMS.iter().map(|e| e.name));
    keys.push("record");
    keys
}

impl Config {
    /// Parse `text` (TOML), apply `sets` ("key.path=value", value parsed as a TOML literal or
    /// else taken as a string), resolve the plant preset, validate everything.
    pub fn from_toml(text: &str, sets: &[String]) -> Result<Config, ConfigError> {
        let mut root: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            err(format!(
                "config is not valid TOML: {}",
                one_line(e.message())
            ))
        })?;
        for s in sets {
            apply_set(&mut root, s)?;
        }
        let top = top_keys();
        for k in root.keys() {
            if !top.contains(&k.as_str()) {
                return Err(err(format!(
                    "config: `{k}` is not a known key (expected one of {})",
                    top.join(", ")
                )));
            }
        }
        let names: Vec<&str> = ALGORITHMS.iter().map(|e| e.name).collect();
        let entry = match root.get("algorithm") {
            None => {
                return Err(err(format!(
                    "config: `algorithm` is missing; set algorithm = \"{}\"",
                    names[0]
                )))
            }
            Some(v) => match v
                .as_str()
                .and_then(|s| ALGORITHMS.iter().find(|e| e.name == s))
            {
                Some(e) => e,
                None => {
                    return Err(err(format!(
                        "config: algorithm = {v} is not supported; use {}",
                        choices(&names)
                    )))
                }
            },
        };
        let name = entry.name;
        let seed = match root.get("seed") {
            None => 0,
            Some(toml::Value::Integer(i)) if *i >= 0 => *i as u64,
            Some(v) => {
                return Err(err(format!(
                    "config: seed = {v} must be a non-negative integer"
                )))
            }
        };
        let plant = resolve_plant(root.get("plant"))?;
        if let Some(other) = names.iter().find(|&&o| o != name && root.contains_key(o)) {
            return Err(err(format!(
                "config: [{other}] is set but algorithm = \"{name}\"; remove [{other}] or change algorithm"
            )));
        }
        let record: RecordConfig = section(&root, "record")?;
        let algorithm = entry.parse(&root)?;
        algorithm.spec().check_with(&plant, &record)?;
        check_fits(algorithm.spec(), &plant)?;
        Ok(Config {
            algorithm,
            seed,
            plant,
            record,
        })
    }

    /// The resolved config as recorded in the manifest: `algorithm`, `seed`, `plant`, the
    /// algorithm's own section and `record`.
    pub fn to_json(&self) -> serde_json::Value {
        let section = self.algorithm.spec().to_json();
        let name = self.algorithm.name();
        serde_json::json!({
            "algorithm": name,
            "seed": self.seed,
            "plant": self.plant,
            name: section,
            "record": self.record,
        })
    }

    /// Whether a reference batch can be asked for at any episode by training the config again
    /// with `record.reference_episodes` (ADHDP's episode snapshots); the step-based learners
    /// take theirs at their own `reference_steps`.
    pub fn episodic_references(&self) -> bool {
        self.algorithm.spec().episodic_references()
    }

    /// The networks the run's analysis section describes.
    pub fn networks(&self) -> run::Networks {
        self.algorithm.spec().networks(&self.plant)
    }

    /// Discount factor of the configured algorithm.
    pub fn gamma(&self) -> f64 {
        self.algorithm.spec().gamma()
    }

    /// The run's analysis section: what its losses are, written as data.
    pub fn analysis(&self) -> run::Analysis {
        self.algorithm.spec().analysis(&self.plant)
    }

    /// What the run's manifest records of this config.
    pub fn header(&self) -> run::Header {
        run::Header {
            algorithm: self.algorithm.name().into(),
            plant: Some(self.plant.clone()),
            environment: None,
            config: self.to_json(),
            seed: Some(self.seed),
            analysis: self.analysis(),
        }
    }
}

/// Bytes a network parameter costs while training: the weights, their gradients, the optimiser's
/// moments, the off-policy learners' target copies and the scratch of a step, with room to
/// spare (snapshots go to disk as they are taken, not to memory).
const BYTES_PER_PARAMETER: f64 = 24.0 * 8.0;
/// Bytes one step of an episode holds: the evaluation rollout's state, action and costs (as
/// vectors of their own) and, for ADHDP, the episode's transitions kept for its reference batch.
const BYTES_PER_EPISODE_STEP: f64 = 320.0;

/// Parameters of an MLP with these layer widths, in f64 (a width from a config may be absurd).
fn params(layers: &[usize]) -> f64 {
    layers
        .windows(2)
        .map(|p| (p[0] as f64 + 1.0) * p[1] as f64)
        .sum()
}

/// The networks and the episode the config asks for, against this machine's memory and one
/// request's work (`run::limits`), before anything is allocated: a network that cannot fit is
/// refused naming its width field and the largest width that fits, an episode naming
/// `plant.max_steps`.
fn check_fits(algorithm: &dyn AlgorithmSpec, plant: &Plant) -> Result<(), ConfigError> {
    // (hidden-layer widths' field, the nets' layer lists it sets)
    let nets = algorithm.sized_nets(plant);
    // every hidden width of the field's nets capped at w
    let capped = |ls: &[Vec<usize>], w: usize| -> f64 {
        ls.iter()
            .map(|l| {
                let mut l = l.clone();
                let last = l.len() - 1;
                for x in &mut l[1..last] {
                    *x = (*x).min(w);
                }
                params(&l)
            })
            .sum()
    };
    let total: f64 = nets.iter().map(|(_, ls)| capped(ls, usize::MAX)).sum();
    let budget = run::limits::memory_budget() as f64;
    if total * BYTES_PER_PARAMETER > budget {
        let (field, ls) = nets
            .iter()
            .max_by(|a, b| capped(&a.1, usize::MAX).total_cmp(&capped(&b.1, usize::MAX)))
            .expect("two nets");
        let others = total - capped(ls, usize::MAX);
        let fits = |w: usize| (others + capped(ls, w)) * BYTES_PER_PARAMETER <= budget;
        // the largest width that fits, by bisection (the parameter count grows with it)
        let widest = ls
            .iter()
            .flat_map(|l| l[1..l.len() - 1].iter().copied())
            .max()
            .unwrap_or(1);
        let (mut lo, mut hi) = (0usize, widest);
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if fits(mid) {
                lo = mid
            } else {
                hi = mid
            }
        }
        return Err(err(format!(
            "{field}: networks of {total:.2e} parameters need about {} to train, more than half this machine's available memory ({}); use hidden layers at most {lo} wide",
            run::limits::bytes(total * BYTES_PER_PARAMETER),
            run::limits::bytes(budget)
        )));
    }
    // the evaluation rollout walks the whole episode (eq. 2.14's horizon)
    let h = plant.max_steps() as u64;
    run::limits::check_memory(
        "plant.max_steps",
        h,
        BYTES_PER_EPISODE_STEP,
        "the episode's steps",
    )
    .map_err(err)?;
    // a rollout step is the actor's forward and the plant's own step
    let actor = algorithm.networks(plant).actor;
    run::limits::check_work(
        "plant.max_steps",
        h,
        params(&actor.mlp.layers) + run::limits::PLANT_STEP_COST,
        "the evaluation rollout's steps",
    )
    .map_err(err)
}

/// `[plant] preset = "NAME"` plus any of that plant's fields as overrides.
fn resolve_plant(v: Option<&toml::Value>) -> Result<Plant, ConfigError> {
    let Some(toml::Value::Table(t)) = v else {
        return Err(err(format!(
            "plant: missing [plant] table; add [plant] with preset = one of {}",
            Plant::preset_names().join(", ")
        )));
    };
    check_finite(v.unwrap(), "plant")?;
    let mut t = t.clone();
    let name = match t.remove("preset") {
        Some(toml::Value::String(s)) => s,
        _ => {
            return Err(err(format!(
                "plant.preset is missing; set it to one of {}",
                Plant::preset_names().join(", ")
            )))
        }
    };
    let preset = Plant::preset(&name).ok_or_else(|| {
        err(format!(
            "plant.preset = \"{name}\" is unknown; use one of {}",
            Plant::preset_names().join(", ")
        ))
    })?;
    if t.contains_key("kind") {
        return Err(err(
            "plant.kind cannot be overridden; choose another plant.preset instead",
        ));
    }
    let mut base = toml::Table::try_from(&preset).expect("plant serialises");
    let preset_table = base.clone();
    let overrides: Vec<(String, toml::Value)> = t.clone().into_iter().collect();
    for (k, v) in t {
        if !base.contains_key(&k) {
            let keys: Vec<&String> = base.keys().filter(|k| *k != "kind").collect();
            return Err(err(format!(
                "plant.{k} is not a setting of plant `{name}` (settings: {})",
                keys.iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        base.insert(k, v);
    }
    let plant: Plant = match Plant::deserialize(toml::Value::Table(base)) {
        Ok(p) => p,
        // the plant is a tagged enum, whose errors lose the key: find the override that fails
        // on the preset by itself
        Err(e) => {
            for (k, v) in overrides {
                let mut one = preset_table.clone();
                one.insert(k.clone(), v);
                if let Err(e) = Plant::deserialize(toml::Value::Table(one)) {
                    return Err(err(format!("plant.{k}: {}", one_line(e.message()))));
                }
            }
            return Err(err(format!("plant: {}", one_line(e.message()))));
        }
    };
    plant.validate().map_err(|e| err(e.to_string()))?;
    Ok(plant)
}

fn apply_set(root: &mut toml::Table, set: &str) -> Result<(), ConfigError> {
    let (key, raw) = set.split_once('=').ok_or_else(|| {
        err(format!(
            "--set {set}: expected key=value, e.g. --set adhdp.episodes=20"
        ))
    })?;
    let key = key.trim();
    let raw = raw.trim();
    // A TOML value (number, bool, array, table, quoted string), or a bare word such as
    // semi-gradient taken as a string; anything else is an error, not a string by accident
    let value = match format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
    {
        Some(v) => v,
        None if !raw.is_empty()
            && raw.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') =>
        {
            toml::Value::String(raw.to_string())
        }
        None => {
            return Err(err(format!(
                "--set {set}: `{raw}` is not a TOML value; write a number, true/false, an array like [1, 2], or a quoted string"
            )))
        }
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err(format!(
            "--set {set}: `{key}` is not a key path like adhdp.critic_lr"
        )));
    }
    let mut table = root;
    for p in &parts[..parts.len() - 1] {
        let entry = table
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
        table = entry
            .as_table_mut()
            .ok_or_else(|| err(format!("--set {set}: `{p}` is a value, not a table")))?;
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}
