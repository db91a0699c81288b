//! What an algorithm is to the rest of the crate. Each algorithm's settings type implements
//! [`AlgorithmSpec`] (what a resolved config asks of it: its networks, its analysis section,
//! the checks against the plant, its trainer) and [`Section`] (how its TOML section is read);
//! one [`Entry`] per algorithm in [`crate::ALGORITHMS`] is the only list of them. A
//! [`crate::Config`] holds the chosen one as an [`Algorithm`], so nothing in the crate matches
//! on which algorithm it is.

use crate::section::{ConfigError, RecordConfig};
use plants::Plant;
use run::{RunError, RunWriter};
use std::any::Any;
use std::fmt::Debug;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// A whole training configuration, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub algorithm: Algorithm,
    pub seed: u64,
    pub plant: Plant,
    pub record: RecordConfig,
}

/// How far a training has got, reported once per episode (ADHDP) or every 1000 env steps (the
/// step-based learners).
#[derive(Clone, Debug)]
pub struct Progress {
    /// episodes or env steps done, of `total`
    pub done: u64,
    pub total: u64,
    /// what `done` counts: "episodes" or "steps"
    pub unit: &'static str,
    /// a short note for a progress bar (the last episode's length, the last return)
    pub message: String,
}

/// What a finished training returns, whichever the algorithm.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub manifest: run::Manifest,
    /// the final (after a divergence: the last finite) primary critic and actor, in f64
    pub critic: Vec<f64>,
    pub actor: Vec<f64>,
    pub total_steps: u64,
    pub episodes_run: u64,
    pub wall_seconds: f64,
}

/// The layer lists of the networks one hidden-width field sets, for the memory check of
/// [`Config::from_toml`]: (`sac.hidden`, [critic 1, critic 2, actor]).
pub type SizedNets = (&'static str, Vec<Vec<usize>>);

/// A resolved algorithm's settings, as the rest of the crate asks for them.
pub trait AlgorithmSpec: Erased + Debug + Send + Sync {
    /// Discount factor γ of the targets.
    fn gamma(&self) -> f64;

    /// The networks the run's analysis section describes.
    fn networks(&self, plant: &Plant) -> run::Networks;

    /// The run's analysis section: what its losses are, written as data.
    fn analysis(&self, plant: &Plant) -> run::Analysis;

    /// Each hidden-width field with the layer lists of the networks it sets (every network
    /// trained, twins counted twice): what the memory check weighs, and the field it names.
    fn sized_nets(&self, plant: &Plant) -> Vec<SizedNets>;

    /// The plant and the `[record]` settings against these settings, after each is valid on
    /// its own; an error is one line naming the field to change.
    fn check_with(&self, plant: &Plant, record: &RecordConfig) -> Result<(), ConfigError>;

    /// Whether its reference batches are taken at episodes (`record.reference_episodes`), so
    /// that a batch at any episode can be had by training the run again (ADHDP); the
    /// step-based learners take theirs at their own `reference_steps`.
    fn episodic_references(&self) -> bool {
        false
    }

    /// Train with these settings of `cfg` (see [`crate::train`]).
    fn train(
        &self,
        cfg: &Config,
        writer: RunWriter,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Outcome, RunError>;
}

/// How an algorithm's settings are read: the section's name (also the config's `algorithm`
/// value) and the validation of each field on its own, whose error names the field without
/// the section's prefix (`lr = -1 must be > 0`; the caller writes `sac.lr = ...`).
pub trait Section:
    AlgorithmSpec + serde::de::DeserializeOwned + serde::Serialize + Default + PartialEq + 'static
{
    const NAME: &'static str;
    fn check(&self) -> Result<(), String>;
}

/// What the trait object needs of the settings' own type: equality, downcasting and the
/// manifest's JSON. Implemented for every settings type at once.
pub trait Erased {
    fn as_any(&self) -> &dyn Any;
    fn same(&self, other: &dyn Any) -> bool;
    fn to_json(&self) -> serde_json::Value;
}

impl<T: Any + PartialEq + serde::Serialize> Erased for T {
    fn as_any(&self) -> &dyn Any {
        self
    }

    fn same(&self, other: &dyn Any) -> bool {
        other.downcast_ref::<T>() == Some(self)
    }

    fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("config serialises")
    }
}

/// An algorithm's line in the registry: its name and how its section is read.
pub struct Entry {
    pub name: &'static str,
    parse: fn(&toml::Table) -> Result<Algorithm, ConfigError>,
}

impl Entry {
    pub const fn of<T: Section>() -> Entry {
        Entry {
            name: T::NAME,
            parse: parse::<T>,
        }
    }

    /// The section `[name]` of `root` (absent: the defaults), checked field by field.
    pub(crate) fn parse(&self, root: &toml::Table) -> Result<Algorithm, ConfigError> {
        (self.parse)(root)
    }
}

fn parse<T: Section>(root: &toml::Table) -> Result<Algorithm, ConfigError> {
    let s: T = crate::section::section(root, T::NAME)?;
    s.check()
        .map_err(|m| ConfigError(format!("{}.{m}", T::NAME)))?;
    Ok(Algorithm::new(s))
}

/// The learning algorithm of a config, with its settings: one of [`crate::ALGORITHMS`].
#[derive(Clone, Debug)]
pub struct Algorithm {
    name: &'static str,
    spec: Arc<dyn AlgorithmSpec>,
}

impl PartialEq for Algorithm {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name && self.spec.same(other.spec.as_any())
    }
}

impl Algorithm {
    /// These settings as a config's algorithm (unchecked: [`crate::Config::from_toml`] checks).
    pub fn new<T: Section>(settings: T) -> Self {
        Algorithm {
            name: T::NAME,
            spec: Arc::new(settings),
        }
    }

    /// The config's `algorithm` value and its section's name.
    pub fn name(&self) -> &'static str {
        self.name
    }

    pub fn spec(&self) -> &dyn AlgorithmSpec {
        &*self.spec
    }

    /// The settings, when they are a `T` (`algorithm.settings::<SacConfig>()`).
    pub fn settings<T: 'static>(&self) -> Option<&T> {
        self.spec.as_any().downcast_ref()
    }
}

/// `"a"`, `"a" or "b"`, `"a", "b" or "c"`: the registry's names for an error message.
pub(crate) fn choices(names: &[&str]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
    match q.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
    }
}

/// What the step-based off-policy learners (SAC, TD3) ask of a config beside their own section:
/// a continuous action (the discrete cart-pole's is only a sign), and no episode reference
/// batches (theirs are at `SECTION.reference_steps`). `label` names the learner in the errors.
pub(crate) fn check_step_based(
    label: &str,
    section: &str,
    plant: &Plant,
    record: &RecordConfig,
) -> Result<(), ConfigError> {
    if !plant.continuous_action() {
        return Err(ConfigError(format!(
            "plant.preset: {label} needs a continuous action; use cartpole-continuous or a spacecraft"
        )));
    }
    if !record.reference_episodes.is_empty() {
        return Err(ConfigError(format!(
            "record.reference_episodes: {label} records its reference batches at {section}.reference_steps; remove it"
        )));
    }
    Ok(())
}

/// The memory check's nets of a learner with twin critics and an actor, all set by `field`.
pub(crate) fn twin_critics_and_actor(field: &'static str, n: &run::Networks) -> Vec<SizedNets> {
    let c = n.critic.mlp.layers.clone();
    vec![(field, vec![c.clone(), c, n.actor.mlp.layers.clone()])]
}
