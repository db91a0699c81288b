//! The `analysis` section of `run.json` (format `rlscape-run/3`, as /2): everything an analysis needs
//! to rebuild a run's losses and policy from its files — the networks with their output heads,
//! the role of every snapshot tensor, the discount, the action space, and the critic match loss
//! and the actor loss as data. Every writer fills it (`rlscape train`, the Python `Recorder`,
//! the SB3 callback); landscapes, views and figures read only it, so nothing downstream asks
//! which algorithm wrote a run. `docs/run-format.md` is the contract in prose.

use nn::MlpSpec;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// See the module documentation; every field is validated by [`Analysis::validate`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// the two network shapes; every snapshot tensor but `log_alpha` is one of them
    pub networks: Networks,
    /// snapshot tensor name (in snapshots.safetensors, besides "step" and "episode") → its role
    pub snapshots: BTreeMap<String, Role>,
    /// discount γ of the targets
    pub gamma: f64,
    pub state_dim: usize,
    pub action: ActionSpace,
    /// what the per-step scalar of the logs and reference batches is
    pub signal: Signal,
    /// the critic trained on signal / signal_divisor (eq. 4.8's cost scaling; 1 without it): the
    /// reference batches' `costs`/`rewards`, their targets and the logged TD errors are in those
    /// scaled units
    #[serde(default = "one")]
    pub signal_divisor: f64,
    /// the precision the networks computed in during training; landscapes evaluate them in it
    pub dtype: Dtype,
    /// seconds per step, when the environment has a fixed one (time axes of the views)
    #[serde(default)]
    pub dt: Option<f64>,
    /// the step log rows with step ≤ this carry no update (their losses are placeholders)
    #[serde(default)]
    pub learning_starts: u64,
    pub critic_loss: CriticLoss,
    pub actor_loss: ActorLoss,
    /// what the step log's td_error, critic_loss and actor_signal columns hold, for figure labels
    #[serde(default)]
    pub labels: Labels,
}

fn one() -> f64 {
    1.0
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Networks {
    pub critic: Net,
    pub actor: Net,
}

/// One network: the MLP (`layers`, activations, `output_scale`: y = output_scale ·
/// output_activation(z)), whether its layers have biases, and its output head.
///
/// The flat parameter layout always has bias slots (PyTorch `nn.Linear` order: per layer the
/// weight [out, in] row-major, then the bias [out]); `bias: false` means they are held at zero,
/// and a landscape never moves them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Net {
    #[serde(flatten)]
    pub mlp: MlpSpec,
    #[serde(default = "yes")]
    pub bias: bool,
    pub head: Head,
}

fn yes() -> bool {
    true
}

/// How a network's output is read.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Head {
    /// the output as it is (a critic's value, or an unbounded deterministic action);
    /// `output_activation` is identity
    Linear,
    /// a deterministic action bounded by output_scale · tanh; `output_activation` is tanh
    Tanh,
    /// SB3's squashed diagonal Gaussian: the 2m outputs are the mean, then the log-std (clamped
    /// to [log_std_min, log_std_max]); the action is tanh(mean + σε), deterministically
    /// tanh(mean); `output_activation` is identity
    SquashedGaussian { log_std_min: f64, log_std_max: f64 },
}

/// The role of a snapshot tensor. Critic roles hold the critic network's parameters, actor
/// roles the actor's, `log-alpha` one number per snapshot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Role {
    Critic,
    Critic2,
    CriticTarget,
    Critic2Target,
    Actor,
    ActorTarget,
    LogAlpha,
}

/// Which network a role's parameters belong to, and which network an analysis asks about: the
/// critic (the critic match loss, eq. 2.9 / 4.3) or the actor (the actor loss, eq. 4.4). The one
/// name for "which network" from the command line to the files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NetKind {
    Critic,
    Actor,
}

impl NetKind {
    pub const NAMES: [&'static str; 2] = ["critic", "actor"];

    pub fn as_str(self) -> &'static str {
        match self {
            NetKind::Critic => "critic",
            NetKind::Actor => "actor",
        }
    }

    /// The kind `name` names (one of [`NetKind::NAMES`]).
    pub fn parse(name: &str) -> Option<Self> {
        [NetKind::Critic, NetKind::Actor]
            .into_iter()
            .find(|k| k.as_str() == name)
    }
}

impl Role {
    pub const ALL: [Role; 7] = [
        Role::Critic,
        Role::Critic2,
        Role::CriticTarget,
        Role::Critic2Target,
        Role::Actor,
        Role::ActorTarget,
        Role::LogAlpha,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Role::Critic => "critic",
            Role::Critic2 => "critic2",
            Role::CriticTarget => "critic-target",
            Role::Critic2Target => "critic2-target",
            Role::Actor => "actor",
            Role::ActorTarget => "actor-target",
            Role::LogAlpha => "log-alpha",
        }
    }

    /// `roles`, each under the tensor name rlscape's own writers use: an analysis section's
    /// `snapshots` map.
    pub fn named(roles: &[Role]) -> BTreeMap<String, Role> {
        roles
            .iter()
            .map(|r| (r.tensor_name().to_string(), *r))
            .collect()
    }

    /// The tensor name rlscape's own writers use for this role.
    pub fn tensor_name(self) -> &'static str {
        match self {
            Role::Critic => "critic",
            Role::Critic2 => "critic2",
            Role::CriticTarget => "critic_target",
            Role::Critic2Target => "critic2_target",
            Role::Actor => "actor",
            Role::ActorTarget => "actor_target",
            Role::LogAlpha => "log_alpha",
        }
    }

    /// The network this role's parameters belong to (None: a scalar per snapshot).
    pub fn network(self) -> Option<NetKind> {
        match self {
            Role::Critic | Role::Critic2 | Role::CriticTarget | Role::Critic2Target => {
                Some(NetKind::Critic)
            }
            Role::Actor | Role::ActorTarget => Some(NetKind::Actor),
            Role::LogAlpha => None,
        }
    }
}

/// The action space. The policy acts in its own units a (the tanh or squashed output, or the
/// linear output as is); the environment receives offset + scale ⊙ a, clipped to [low, high].
/// The critic's action input, the reference batches' `actions` and `next_actions` are in policy
/// units; the step log logs the applied (environment) action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionSpace {
    pub low: Vec<f64>,
    pub high: Vec<f64>,
    pub scale: Vec<f64>,
    pub offset: Vec<f64>,
}

impl ActionSpace {
    /// [−bound, bound]ᵐ with the policy's units mapped by `scale` (offset 0).
    pub fn symmetric(m: usize, bound: f64, scale: f64) -> Self {
        ActionSpace {
            low: vec![-bound; m],
            high: vec![bound; m],
            scale: vec![scale; m],
            offset: vec![0.0; m],
        }
    }

    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// The environment's action for the policy's action `a` (unclipped: the plant clips).
    pub fn apply(&self, a: &[f64]) -> Vec<f64> {
        a.iter()
            .zip(self.scale.iter().zip(&self.offset))
            // an offset of 0 is skipped so the policy's −0.0 reaches the plant unchanged
            .map(|(&a, (&s, &o))| if o == 0.0 { s * a } else { o + s * a })
            .collect()
    }
}

/// The per-step scalar of the step log's `cost` column, episodes.csv's `return` and the reference
/// batches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Signal {
    /// a stage cost: the critic estimates the cost-to-go J, the actor lowers it; reference
    /// batches store "costs"
    Cost,
    /// a reward: the critic estimates the return Q, the actor raises it; reference batches store
    /// "rewards" (the step log's `cost` column holds −reward)
    Reward,
}

impl Signal {
    /// The reference-batch tensor holding it.
    pub fn tensor_name(self) -> &'static str {
        match self {
            Signal::Cost => "costs",
            Signal::Reward => "rewards",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dtype {
    F32,
    F64,
}

/// The critic match loss (eq. 2.9 / 4.3) as data: L(w) = coefficient · Σ_i mean_b (Q_i(s_b, a_b;
/// w_i) − y_b)² over the listed critics i, with y the reference batch's stored `td_targets`,
/// frozen at the reference. A landscape perturbs the listed critics' parameters, concatenated
/// in this order. ADHDP and the thesis's SAC: `["critic"]`, 1; SB3's SAC: `["critic",
/// "critic2"]`, 0.5 (its ½·Σ MSE); SB3's TD3: the same critics, 1 (its Σ MSE).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriticLoss {
    pub critics: Vec<Role>,
    pub coefficient: f64,
    pub targets: Targets,
}

/// Where the match loss's targets come from. One source today; a name so the contract says it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Targets {
    /// the reference batch's `td_targets`, computed when it was recorded, frozen
    TdTargets,
}

/// The actor loss as data, with every other network frozen at the reference snapshot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ActorLoss {
    /// L(w_a) = sign · mean_{x ∈ D} Q_critic(x, π(x; w_a)) for a deterministic actor: eq. 4.4
    /// with a cost critic (sign +1), or TD3's and DDPG's −Q₁ with a reward critic (sign −1)
    CriticValue {
        critic: Role,
        sign: f64,
        probe: Probe,
    },
    /// SB3's SAC actor loss mean_{x ∈ D} α·log π(a|x) − min_i Q_i(x, a), a = tanh(μ + σε) with
    /// D the reference batch's `next_states` and ε its `next_noise`, α = exp(log_alpha)
    Soft { critics: Vec<Role> },
}

/// The probe states D of a critic-value actor loss.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Probe {
    /// the trace's sampled states, or the reference batch's states when the run has no trace
    Trace,
    /// the reference batch's states
    States,
}

/// What the three loss columns of the step log hold, in words for figure titles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Labels {
    pub td_error: String,
    pub critic_loss: String,
    pub actor_signal: String,
}

impl Default for Labels {
    fn default() -> Self {
        Labels {
            td_error: "TD error".into(),
            critic_loss: "critic loss".into(),
            actor_signal: "actor signal".into(),
        }
    }
}

impl Analysis {
    pub fn net(&self, kind: NetKind) -> &Net {
        match kind {
            NetKind::Critic => &self.networks.critic,
            NetKind::Actor => &self.networks.actor,
        }
    }

    /// The tensor holding `role`, if the run has one.
    pub fn tensor_of(&self, role: Role) -> Option<&str> {
        self.snapshots
            .iter()
            .find(|(_, r)| **r == role)
            .map(|(t, _)| t.as_str())
    }

    pub fn has(&self, role: Role) -> bool {
        self.tensor_of(role).is_some()
    }

    /// Every field consistent with every other. Errors name the field: `analysis.<path>: what
    /// is wrong and what to do`.
    pub fn validate(&self) -> Result<(), String> {
        let e = |path: &str, msg: String| Err(format!("analysis.{path}: {msg}"));
        let (n, m) = (self.state_dim, self.action.dim());
        if n == 0 {
            return e("state_dim", "must be at least 1".into());
        }
        let a = &self.action;
        if m == 0 {
            return e("action.low", "lists no action component".into());
        }
        for (name, v) in [
            ("high", &a.high),
            ("scale", &a.scale),
            ("offset", &a.offset),
        ] {
            if v.len() != m {
                return e(
                    &format!("action.{name}"),
                    format!("has {} components; action.low has {m}", v.len()),
                );
            }
        }
        for i in 0..m {
            if !(a.low[i].is_finite() && a.high[i].is_finite() && a.low[i] < a.high[i]) {
                return e(
                    "action.low",
                    format!(
                        "component {i}: [{}, {}] is not a finite interval with low < high",
                        a.low[i], a.high[i]
                    ),
                );
            }
            if !(a.scale[i].is_finite() && a.scale[i] > 0.0 && a.offset[i].is_finite()) {
                return e(
                    "action.scale",
                    format!(
                        "component {i}: scale {} and offset {} must be finite, scale > 0",
                        a.scale[i], a.offset[i]
                    ),
                );
            }
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return e("gamma", format!("{} must lie in [0, 1]", self.gamma));
        }
        if !(self.signal_divisor.is_finite() && self.signal_divisor > 0.0) {
            return e(
                "signal_divisor",
                format!("{} must be a positive number", self.signal_divisor),
            );
        }
        if let Some(dt) = self.dt {
            if !(dt.is_finite() && dt > 0.0) {
                return e("dt", format!("{dt} must be a positive number of seconds"));
            }
        }
        // networks: shapes against the state and action dimensions, heads against activations
        let c = &self.networks.critic;
        if c.head != Head::Linear {
            return e(
                "networks.critic.head",
                "a critic's head is linear (its value as it is)".into(),
            );
        }
        check_net("networks.critic", c)?;
        if c.mlp.n_inputs() != n + m || c.mlp.n_outputs() != 1 {
            return e(
                "networks.critic.layers",
                format!(
                    "{:?} must map concat(state, action) = {} inputs to 1 value",
                    c.mlp.layers,
                    n + m
                ),
            );
        }
        let p = &self.networks.actor;
        check_net("networks.actor", p)?;
        let outs = match p.head {
            Head::SquashedGaussian { .. } => 2 * m,
            _ => m,
        };
        if p.mlp.n_inputs() != n || p.mlp.n_outputs() != outs {
            return e(
                "networks.actor.layers",
                format!(
                    "{:?} must map {n} state inputs to {outs} outputs ({} head, {m} actions)",
                    p.mlp.layers,
                    head_name(&p.head)
                ),
            );
        }
        // snapshot tensors: unique roles, a critic and an actor
        let mut seen = std::collections::BTreeSet::new();
        for (t, r) in &self.snapshots {
            if t.is_empty() || t == "step" || t == "episode" {
                return e(
                    "snapshots",
                    format!("`{t}` cannot name a snapshot tensor (step and episode are reserved)"),
                );
            }
            if !seen.insert(*r) {
                return e(
                    &format!("snapshots.{t}"),
                    format!("role {} is given to two tensors", r.as_str()),
                );
            }
        }
        for r in [Role::Critic, Role::Actor] {
            if !self.has(r) {
                return e(
                    "snapshots",
                    format!(
                        "no tensor has role {}; every run snapshots its critic and actor",
                        r.as_str()
                    ),
                );
            }
        }
        // the losses name roles the run has
        let need = |path: &str, r: Role, kind: Option<NetKind>| -> Result<(), String> {
            if !self.has(r) {
                return e(
                    path,
                    format!(
                        "role {} has no snapshot tensor in analysis.snapshots",
                        r.as_str()
                    ),
                );
            }
            if r.network() != kind {
                return e(path, format!("role {} is not a critic", r.as_str()));
            }
            Ok(())
        };
        let cl = &self.critic_loss;
        if cl.critics.is_empty() {
            return e("critic_loss.critics", "lists no critic".into());
        }
        for (i, &r) in cl.critics.iter().enumerate() {
            need("critic_loss.critics", r, Some(NetKind::Critic))?;
            if cl.critics[..i].contains(&r) {
                return e("critic_loss.critics", format!("lists {} twice", r.as_str()));
            }
        }
        if !(cl.coefficient.is_finite() && cl.coefficient > 0.0) {
            return e(
                "critic_loss.coefficient",
                format!("{} must be a positive number", cl.coefficient),
            );
        }
        match &self.actor_loss {
            ActorLoss::CriticValue { critic, sign, .. } => {
                need("actor_loss.critic", *critic, Some(NetKind::Critic))?;
                if *sign != 1.0 && *sign != -1.0 {
                    return e(
                        "actor_loss.sign",
                        format!("{sign}: use 1 for a cost critic, −1 for a reward critic"),
                    );
                }
                if matches!(p.head, Head::SquashedGaussian { .. }) {
                    return e(
                        "actor_loss.kind",
                        "critic-value needs a deterministic actor (linear or tanh head); a squashed-gaussian actor takes kind = \"soft\"".into(),
                    );
                }
            }
            ActorLoss::Soft { critics } => {
                if critics.is_empty() {
                    return e("actor_loss.critics", "lists no critic".into());
                }
                for &r in critics {
                    need("actor_loss.critics", r, Some(NetKind::Critic))?;
                }
                if !self.has(Role::LogAlpha) {
                    return e(
                        "actor_loss.kind",
                        "soft needs a log-alpha snapshot tensor".into(),
                    );
                }
                if !matches!(p.head, Head::SquashedGaussian { .. }) {
                    return e(
                        "actor_loss.kind",
                        "soft needs a squashed-gaussian actor head".into(),
                    );
                }
            }
        }
        Ok(())
    }
}

fn head_name(h: &Head) -> &'static str {
    match h {
        Head::Linear => "linear",
        Head::Tanh => "tanh",
        Head::SquashedGaussian { .. } => "squashed-gaussian",
    }
}

fn check_net(path: &str, net: &Net) -> Result<(), String> {
    use nn::Activation::{Identity, Tanh};
    let s = &net.mlp;
    if s.layers.len() < 2 || s.layers.contains(&0) {
        return Err(format!(
            "analysis.{path}.layers: {:?} must list at least an input and an output width, each ≥ 1",
            s.layers
        ));
    }
    if !(s.output_scale.is_finite() && s.output_scale > 0.0) {
        return Err(format!(
            "analysis.{path}.output_scale: {} must be a positive number",
            s.output_scale
        ));
    }
    let (want, name) = match net.head {
        Head::Tanh => (Tanh, "tanh"),
        Head::Linear | Head::SquashedGaussian { .. } => (Identity, "identity"),
    };
    if s.output_activation != want {
        return Err(format!(
            "analysis.{path}.output_activation: a {} head needs output_activation = \"{name}\"",
            head_name(&net.head),
        ));
    }
    if let Head::SquashedGaussian {
        log_std_min,
        log_std_max,
    } = net.head
    {
        if !(log_std_min.is_finite() && log_std_max.is_finite() && log_std_min < log_std_max) {
            return Err(format!(
                "analysis.{path}.head: log_std_min {log_std_min} must be below log_std_max {log_std_max}"
            ));
        }
    }
    Ok(())
}

impl Net {
    pub fn n_params(&self) -> usize {
        self.mlp.n_params()
    }
}
