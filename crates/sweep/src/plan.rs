//! A sweep's plan: the TOML a user writes (configs, seeds, overrides, factors, the analyses of
//! every run), checked key by key with errors that name the key, and the runs it stands for in
//! their fixed order.

use crate::usage;
use anyhow::Result;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A plan file. Unknown keys are errors (a misspelt key would otherwise silently not apply).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlanFile {
    /// base configs, relative to the plan file: each a path, or a table { path, seeds, sets }
    /// whose seeds replace the plan's and whose sets come after the plan's
    configs: Vec<toml::Value>,
    /// a list, or a half-open range { start = 0, end = 8 }
    seeds: toml::Value,
    /// `--set` overrides applied to every run, before the factors' own
    #[serde(default)]
    sets: Vec<String>,
    /// how factors combine: "cross" (every combination) or "zip" (level i of each)
    #[serde(default = "cross")]
    combine: String,
    #[serde(default)]
    factors: Vec<FactorFile>,
    #[serde(default)]
    landscapes: Vec<LandscapeSpec>,
    /// the chapter-4 views of every run
    #[serde(default)]
    views: bool,
    /// each run's training and landscape figures (off: a sweep is read through its tables)
    #[serde(default)]
    figures: bool,
    /// claims about the settings, decided from the sweep's statistics into `claims.md`
    #[serde(default)]
    claims: Vec<Claim>,
    /// what a thesis chapter's own tables read of its plan (`reproduce`); the sweep ignores it
    #[serde(default)]
    #[allow(dead_code)]
    chapter: Option<toml::Value>,
}

/// The metrics a claim may name, each a column of the sweep's statistics (`stats.md`): J̃_H;
/// with views, the TD's spread and peak in cost units and the final-episode saturation; with
/// `landscape`, that landscape's grid-relative sharpness.
pub(crate) const CLAIM_METRICS: [&str; 5] = [
    "j_tilde_h",
    "td_std",
    "td_max_abs",
    "final_episode_saturation",
    "sharpness_grid_relative",
];

/// A claim about the plan's settings (a thesis's, say), declared as data and decided from the
/// runs once: either `smaller` has the smaller median `metric` than `larger` (medians within
/// `tolerance` of the larger decide nothing), or every setting's median is `at_least`.
#[derive(Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Claim {
    /// the claim, in words
    pub(crate) claim: String,
    /// one of [`CLAIM_METRICS`]
    pub(crate) metric: String,
    /// the landscape of `sharpness_grid_relative` (its name, `critic-final-pca`)
    #[serde(default)]
    pub(crate) landscape: Option<String>,
    /// the config (its stem) the claim says is smaller, and the one it is smaller than
    #[serde(default)]
    pub(crate) smaller: Option<String>,
    #[serde(default)]
    pub(crate) larger: Option<String>,
    /// relative: medians closer than this fraction of the larger |median| decide nothing
    #[serde(default = "ten_percent")]
    pub(crate) tolerance: f64,
    /// every setting's median at least this
    #[serde(default)]
    pub(crate) at_least: Option<f64>,
}

fn ten_percent() -> f64 {
    0.1
}

fn cross() -> String {
    "cross".into()
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FactorFile {
    name: String,
    /// each level a `--set` override or a list of them
    levels: Vec<toml::Value>,
}

/// One landscape of every run.
#[derive(Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LandscapeSpec {
    #[serde(default = "critic")]
    pub(crate) net: String,
    #[serde(default = "pca")]
    directions: String,
    #[serde(default = "final_")]
    reference: String,
    #[serde(default = "grid51")]
    grid: usize,
    #[serde(default)]
    seed: u64,
    /// only the runs of these configs (their stems; all when empty)
    #[serde(default)]
    only_configs: Vec<String>,
    /// only the runs of these seeds (all when empty)
    #[serde(default)]
    only_seeds: Vec<u64>,
}

/// The reference found after training: the episode by which half the critic's weight change
/// (its path length over the episode snapshots) is done.
pub(crate) const MID_LEARNING: &str = "mid-learning";

fn critic() -> String {
    "critic".into()
}
fn pca() -> String {
    "pca".into()
}
fn final_() -> String {
    "final".into()
}
fn grid51() -> usize {
    51
}

impl LandscapeSpec {
    /// The network it perturbs (`None` for a name the plan's check refuses).
    pub(crate) fn net(&self) -> Option<run::NetKind> {
        run::NetKind::parse(&self.net)
    }

    /// Its name in run directories and table columns: `critic-final-pca`.
    pub(crate) fn name(&self) -> String {
        format!("{}-{}-{}", self.net, self.reference, self.directions)
    }

    /// Whether a run of config `stem` with seed `seed` gets this landscape.
    pub(crate) fn applies(&self, stem: &str, seed: u64) -> bool {
        (self.only_configs.is_empty() || self.only_configs.iter().any(|c| c == stem))
            && (self.only_seeds.is_empty() || self.only_seeds.contains(&seed))
    }

    /// Points per axis of its grid.
    pub(crate) fn grid(&self) -> usize {
        self.grid
    }

    /// Its reference batch's label (`final`, `episode-N`, `step-N`).
    pub(crate) fn reference(&self) -> &str {
        &self.reference
    }

    /// `reference = "mid-learning"`: the episode by which half of the critic's weight change
    /// is done, found after training (the run is trained again with that episode's batch).
    pub(crate) fn mid_learning(&self) -> bool {
        self.reference == MID_LEARNING
    }

    /// The options, with the mid-learning reference resolved to `mid` when it is one.
    pub(crate) fn options(&self, mid: Option<u64>) -> landscape::Options {
        let reference = match mid {
            Some(e) if self.mid_learning() => landscape::Reference::Episode(e),
            _ => landscape::Reference::parse(&self.reference).expect("validated"),
        };
        landscape::Options {
            directions: landscape::DirectionKind::parse(&self.directions).expect("validated"),
            reference,
            grid: self.grid,
            seed: self.seed,
            ..Default::default()
        }
    }
}

/// A validated plan: what runs, named, in a fixed order.
pub struct Plan {
    pub(crate) text: String,
    pub(crate) configs: Vec<ConfigPlan>,
    pub(crate) sets: Vec<String>,
    /// (name, levels), each level its overrides
    pub(crate) factors: Vec<(String, Vec<Vec<String>>)>,
    pub(crate) zip: bool,
    pub(crate) landscapes: Vec<LandscapeSpec>,
    pub(crate) views: bool,
    pub(crate) figures: bool,
    pub(crate) claims: Vec<Claim>,
}

/// One base config of a plan, with the seeds its runs take and its own overrides.
pub(crate) struct ConfigPlan {
    pub(crate) stem: String,
    pub(crate) path: PathBuf,
    pub(crate) seeds: Vec<u64>,
    pub(crate) sets: Vec<String>,
}

/// One run of a plan.
pub(crate) struct RunSpec {
    pub(crate) id: String,
    pub(crate) config: String,
    /// per factor, its level's overrides joined by spaces
    pub(crate) levels: Vec<String>,
    pub(crate) sets: Vec<String>,
    pub(crate) seed: u64,
}

/// `plan.toml: KEY: what is wrong; what to write`, as a usage error.
fn bad(path: &Path, key: &str, msg: impl std::fmt::Display) -> anyhow::Error {
    usage(format!("{}: {key}: {msg}", path.display()))
}

impl Plan {
    /// Parses and checks a plan (nothing written, no config loaded yet).
    pub fn parse(path: &Path, text: &str) -> Result<Plan> {
        let f: PlanFile = toml::from_str(text).map_err(|e| {
            usage(format!(
                "{}: {}",
                path.display(),
                e.to_string().replace('\n', " ")
            ))
        })?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        if f.configs.is_empty() {
            return Err(bad(
                path,
                "configs",
                "is empty; name at least one config file",
            ));
        }
        if let Some(s) = f.sets.iter().find(|s| !s.contains('=')) {
            return Err(bad(
                path,
                "sets",
                format!("`{s}` is not an override: write section.key=value"),
            ));
        }
        let seeds = parse_seeds(path, "seeds", &f.seeds)?;
        let mut configs: Vec<ConfigPlan> = Vec::new();
        for (k, c) in f.configs.iter().enumerate() {
            let key = format!("configs[{k}]");
            let (file, own_seeds, sets) = match c {
                toml::Value::String(s) => (PathBuf::from(s), None, vec![]),
                toml::Value::Table(t) => {
                    if let Some(u) = t.keys().find(|u| !["path", "seeds", "sets"].contains(&u.as_str())) {
                        return Err(bad(
                            path,
                            &key,
                            format!("unknown key `{u}`: a config is a path or {{ path = \"…\", seeds = …, sets = […] }}"),
                        ));
                    }
                    let file = t
                        .get("path")
                        .and_then(|v| v.as_str())
                        .ok_or_else(|| bad(path, &format!("{key}.path"), "give the config file's path as a string"))?;
                    let own = t
                        .get("seeds")
                        .map(|v| parse_seeds(path, &format!("{key}.seeds"), v))
                        .transpose()?;
                    let sets = match t.get("sets") {
                        None => vec![],
                        Some(v) => overrides(path, &format!("{key}.sets"), v)?,
                    };
                    (PathBuf::from(file), own, sets)
                }
                _ => {
                    return Err(bad(
                        path,
                        &key,
                        "write a config file's path, or a table { path = \"…\", seeds = …, sets = […] }",
                    ))
                }
            };
            let stem = file
                .file_stem()
                .and_then(|s| s.to_str())
                .filter(|s| id_safe(s))
                .ok_or_else(|| {
                    bad(
                        path,
                        &key,
                        format!(
                            "{}: name configs with letters, digits, '-' and '_' only",
                            file.display()
                        ),
                    )
                })?;
            if configs.iter().any(|c| c.stem == stem) {
                return Err(bad(
                    path,
                    "configs",
                    format!("two configs are named `{stem}`; rename one"),
                ));
            }
            configs.push(ConfigPlan {
                stem: stem.to_string(),
                path: dir.join(file),
                seeds: own_seeds.unwrap_or_else(|| seeds.clone()),
                sets,
            });
        }
        let zip = match f.combine.as_str() {
            "cross" => false,
            "zip" => true,
            other => {
                return Err(bad(
                    path,
                    "combine",
                    format!("`{other}`: use \"cross\" or \"zip\""),
                ))
            }
        };
        let mut factors: Vec<(String, Vec<Vec<String>>)> = Vec::new();
        for (k, fa) in f.factors.iter().enumerate() {
            let key = format!("factors[{k}]");
            if !id_safe(&fa.name) {
                return Err(bad(
                    path,
                    &format!("{key}.name"),
                    format!("`{}`: use letters, digits, '-' and '_'", fa.name),
                ));
            }
            if factors.iter().any(|(n, _)| n == &fa.name) {
                return Err(bad(
                    path,
                    &format!("{key}.name"),
                    format!("`{}` names two factors", fa.name),
                ));
            }
            if fa.levels.is_empty() {
                return Err(bad(
                    path,
                    &format!("factors.{}.levels", fa.name),
                    "is empty; give at least one level (a --set override or a list of them)",
                ));
            }
            let mut levels = Vec::new();
            for (j, l) in fa.levels.iter().enumerate() {
                let lkey = format!("factors.{}.levels[{j}]", fa.name);
                levels.push(overrides(path, &lkey, l)?);
            }
            factors.push((fa.name.clone(), levels));
        }
        if zip {
            if let Some((n, l)) = factors.iter().find(|(_, l)| l.len() != factors[0].1.len()) {
                return Err(bad(
                    path,
                    &format!("factors.{n}.levels"),
                    format!(
                        "has {} levels where `{}` has {}; zipped factors need as many each",
                        l.len(),
                        factors[0].0,
                        factors[0].1.len()
                    ),
                ));
            }
        }
        // the runs the plan names, counted before any list of them is built
        let combos: f64 = if zip {
            factors.first().map_or(1.0, |(_, l)| l.len() as f64)
        } else {
            factors.iter().map(|(_, l)| l.len() as f64).product()
        };
        let total: f64 = configs.iter().map(|c| c.seeds.len() as f64 * combos).sum();
        if total > MAX_RUNS as f64 {
            return Err(bad(
                path,
                "factors",
                format!(
                    "configs × factor levels × seeds make {total:.0} runs; a plan runs at most {MAX_RUNS}: use fewer levels or seeds"
                ),
            ));
        }
        let mut names = Vec::new();
        for (k, l) in f.landscapes.iter().enumerate() {
            let key = format!("landscapes[{k}]");
            if l.net().is_none() {
                return Err(bad(
                    path,
                    &format!("{key}.net"),
                    format!("`{}`: use \"critic\" or \"actor\"", l.net),
                ));
            }
            if landscape::DirectionKind::parse(&l.directions).is_none() {
                return Err(bad(
                    path,
                    &format!("{key}.directions"),
                    format!(
                        "`{}`: use one of {}",
                        l.directions,
                        landscape::DirectionKind::NAMES.join(", ")
                    ),
                ));
            }
            if !l.mid_learning() {
                landscape::Reference::parse(&l.reference).map_err(|e| {
                    bad(
                        path,
                        &format!("{key}.reference"),
                        format!("{} (or \"{MID_LEARNING}\")", e.0),
                    )
                })?;
            }
            if l.grid < 3 {
                return Err(bad(
                    path,
                    &format!("{key}.grid"),
                    format!("{}: use at least 3 points per axis", l.grid),
                ));
            }
            landscape::check_grid(l.grid, landscape::BYTES_PER_POINT, 0.0, "points")
                .map_err(|e| bad(path, &format!("{key}.grid"), e.0))?;
            if let Some(c) = l
                .only_configs
                .iter()
                .find(|c| !configs.iter().any(|k| &k.stem == *c))
            {
                return Err(bad(
                    path,
                    &format!("{key}.only_configs"),
                    format!(
                        "`{c}` is not one of the plan's configs (name a config by its file's stem)"
                    ),
                ));
            }
            if names.contains(&l.name()) {
                return Err(bad(path, &key, format!("`{}` is listed twice", l.name())));
            }
            names.push(l.name());
        }
        check_claims(path, &f, &configs, &names)?;
        Ok(Plan {
            text: text.to_string(),
            configs,
            sets: f.sets,
            factors,
            zip,
            landscapes: f.landscapes,
            views: f.views,
            figures: f.figures,
            claims: f.claims,
        })
    }

    /// Whether every run gets its views.
    pub(crate) fn views(&self) -> bool {
        self.views
    }

    /// The names of its landscapes, in the plan's order.
    pub(crate) fn landscape_names(&self) -> Vec<String> {
        self.landscapes.iter().map(LandscapeSpec::name).collect()
    }

    /// Every run, in the plan's order: config, then factor levels (the last factor fastest),
    /// then seed.
    pub(crate) fn runs(&self) -> Vec<RunSpec> {
        let combos: Vec<Vec<usize>> = if self.factors.is_empty() {
            vec![vec![]]
        } else if self.zip {
            (0..self.factors[0].1.len())
                .map(|j| vec![j; self.factors.len()])
                .collect()
        } else {
            let mut c = vec![vec![]];
            for (_, levels) in &self.factors {
                c = c
                    .into_iter()
                    .flat_map(|p: Vec<usize>| {
                        (0..levels.len()).map(move |j| {
                            let mut q = p.clone();
                            q.push(j);
                            q
                        })
                    })
                    .collect();
            }
            c
        };
        let mut runs = Vec::new();
        for c in &self.configs {
            for combo in &combos {
                for &seed in &c.seeds {
                    let mut id = c.stem.clone();
                    let mut sets = self.sets.clone();
                    sets.extend(c.sets.iter().cloned());
                    let mut levels = Vec::new();
                    for ((name, ls), &j) in self.factors.iter().zip(combo) {
                        id.push_str(&format!(".{name}{j}"));
                        sets.extend(ls[j].iter().cloned());
                        levels.push(ls[j].join(" "));
                    }
                    id.push_str(&format!(".seed{seed}"));
                    runs.push(RunSpec {
                        id,
                        config: c.stem.clone(),
                        levels,
                        sets,
                        seed,
                    });
                }
            }
        }
        runs
    }
}

/// A `--set` override, or a list of them, at `key`.
fn overrides(path: &Path, key: &str, v: &toml::Value) -> Result<Vec<String>> {
    let sets: Vec<String> = match v {
        toml::Value::String(s) => vec![s.clone()],
        toml::Value::Array(a) => a
            .iter()
            .map(|v| v.as_str().map(str::to_string))
            .collect::<Option<_>>()
            .ok_or_else(|| bad(path, key, "write each override as a string"))?,
        _ => {
            return Err(bad(
                path,
                key,
                "write \"section.key=value\" or a list of such strings",
            ))
        }
    };
    if let Some(s) = sets.iter().find(|s| !s.contains('=')) {
        return Err(bad(
            path,
            key,
            format!("`{s}` is not an override: write section.key=value"),
        ));
    }
    Ok(sets)
}

fn id_safe(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// Runs a plan may name: configs × factor levels × seeds. Each run trains and analyses for a
/// second at the least (a chapter-2 run) and minutes to hours at the most, so a plan past this is
/// a typo (a range's end), never a sweep; the list it would build is refused before it is.
pub(crate) const MAX_RUNS: u64 = 100_000;

/// Each claim names a known metric (with its landscape, and views when it needs them), the
/// plan's own configs, and one kind: a comparison or a bound.
fn check_claims(
    path: &Path,
    f: &PlanFile,
    configs: &[ConfigPlan],
    landscapes: &[String],
) -> Result<()> {
    for (k, c) in f.claims.iter().enumerate() {
        let key = format!("claims[{k}]");
        if !CLAIM_METRICS.contains(&c.metric.as_str()) {
            return Err(bad(
                path,
                &format!("{key}.metric"),
                format!("`{}`: use one of {}", c.metric, CLAIM_METRICS.join(", ")),
            ));
        }
        let needs_views = c.metric.starts_with("td_") || c.metric == "final_episode_saturation";
        if needs_views && !f.views {
            return Err(bad(
                path,
                &format!("{key}.metric"),
                format!("`{}` is a view: set views = true", c.metric),
            ));
        }
        match (&c.landscape, c.metric == "sharpness_grid_relative") {
            (None, true) => {
                return Err(bad(
                    path,
                    &format!("{key}.landscape"),
                    "is missing: name the landscape whose sharpness is meant",
                ))
            }
            (Some(l), true) if !landscapes.contains(l) => {
                return Err(bad(
                    path,
                    &format!("{key}.landscape"),
                    format!(
                        "`{l}` is not one of the plan's landscapes ({})",
                        landscapes.join(", ")
                    ),
                ))
            }
            (Some(_), false) => {
                return Err(bad(
                    path,
                    &format!("{key}.landscape"),
                    "is only for sharpness_grid_relative: remove it",
                ))
            }
            _ => {}
        }
        for (field, stem) in [("smaller", &c.smaller), ("larger", &c.larger)] {
            if let Some(s) = stem {
                if !configs.iter().any(|k| &k.stem == s) {
                    return Err(bad(
                        path,
                        &format!("{key}.{field}"),
                        format!("`{s}` is not one of the plan's configs (name a config by its file's stem)"),
                    ));
                }
            }
        }
        let comparison = c.smaller.is_some() && c.larger.is_some();
        if comparison == c.at_least.is_some() || (c.smaller.is_some() != c.larger.is_some()) {
            return Err(bad(
                path,
                &key,
                "give either smaller and larger (a comparison) or at_least (a bound)",
            ));
        }
        if !(0.0..1.0).contains(&c.tolerance) {
            return Err(bad(
                path,
                &format!("{key}.tolerance"),
                format!("{}: use a fraction in [0, 1)", c.tolerance),
            ));
        }
        if c.at_least.is_some_and(|v| !v.is_finite()) {
            return Err(bad(
                path,
                &format!("{key}.at_least"),
                "give a finite number",
            ));
        }
    }
    Ok(())
}

fn parse_seeds(path: &Path, key: &str, v: &toml::Value) -> Result<Vec<u64>> {
    let seed = |x: &toml::Value, key: &str| -> Result<u64> {
        x.as_integer()
            .and_then(|i| u64::try_from(i).ok())
            .ok_or_else(|| bad(path, key, format!("{x}: a seed is a non-negative integer")))
    };
    let seeds = match v {
        toml::Value::Array(a) => {
            let s = a.iter().map(|x| seed(x, key)).collect::<Result<Vec<_>>>()?;
            if let Some(d) = s.iter().enumerate().find(|(i, x)| s[..*i].contains(x)) {
                return Err(bad(path, key, format!("seed {} is listed twice", d.1)));
            }
            s
        }
        toml::Value::Table(t) => {
            if let Some(k) = t.keys().find(|k| *k != "start" && *k != "end") {
                return Err(bad(
                    path,
                    key,
                    format!("unknown key `{k}`: a range is {{ start = 0, end = 8 }}"),
                ));
            }
            let get = |k: &str| {
                t.get(k)
                    .ok_or_else(|| bad(path, key, format!("the range needs `{k}`")))
                    .and_then(|x| seed(x, &format!("{key}.{k}")))
            };
            let (a, b) = (get("start")?, get("end")?);
            if b < a {
                return Err(bad(
                    path,
                    key,
                    format!(
                        "the range {a}..{b} runs backwards; write {{ start = {b}, end = {a} }}"
                    ),
                ));
            }
            if b - a > MAX_RUNS {
                return Err(bad(
                    path,
                    key,
                    format!(
                        "the range {a}..{b} names {} seeds; a plan runs at most {MAX_RUNS} runs, so narrow it (e.g. {{ start = {a}, end = {} }})",
                        b - a,
                        a.saturating_add(10)
                    ),
                ));
            }
            (a..b).collect()
        }
        _ => {
            return Err(bad(
                path,
                key,
                "write a list [0, 1, 2] or a range { start = 0, end = 8 }",
            ))
        }
    };
    if seeds.is_empty() {
        return Err(bad(path, key, "names no seed"));
    }
    Ok(seeds)
}
