//! The `analysis` section of `run.json` (format `rlscape-run/3`, as /2): everything an analysis needs
//! to rebuild a run's losses and policy from its files — the networks with their output heads,
//! the role of every snapshot tensor, the discount, the action space, and the critic match loss
//! and the actor loss as data. Every writer fills it (`rlscape train`, the Python `Recorder`,
//! the SB3 callback); landscapes, views and figures read only it, so nothing downstream asks
//! which algorithm wrote a run. `docs/run-format.md` is the contract in prose.

use nn::MlpSpec;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

mod validate;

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
    /// SB3's and CleanRL's diagonal Gaussian with a state-independent log-std (PPO, A2C): the m
    /// outputs are the mean μ(s); the log-std is m parameters of its own, stored after the MLP's
    /// in the snapshot row (SB3's `log_std`, CleanRL's `actor_logstd`). The action is μ + σε,
    /// deterministically μ; `squash`: tanh of it (SB3's `squash_output`). `output_activation`
    /// is identity.
    Gaussian {
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        squash: bool,
    },
    /// a categorical over the `action.discrete` actions: the outputs are the logits, the action
    /// is drawn from softmax(logits), deterministically their argmax
    Categorical,
    /// DQN's policy: the outputs are the action values Q(s, ·) and the action is their argmax;
    /// the actor role holds the online Q-network's parameters, the critic's again
    Greedy,
}

impl Head {
    /// Parameters the head holds besides the MLP's, after them in a snapshot row: the Gaussian's
    /// log-std, one per action.
    pub fn extra_params(&self, mlp: &MlpSpec) -> usize {
        match self {
            Head::Gaussian { .. } => mlp.n_outputs(),
            _ => 0,
        }
    }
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
    /// a discrete action space of this many actions (Gymnasium's `Discrete(k)`): one action
    /// component, the action's index 0..k−1 as a number, with low 0, high k − 1, scale 1,
    /// offset 0; absent for a continuous space
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discrete: Option<usize>,
}

impl ActionSpace {
    /// [−bound, bound]ᵐ with the policy's units mapped by `scale` (offset 0).
    pub fn symmetric(m: usize, bound: f64, scale: f64) -> Self {
        ActionSpace {
            low: vec![-bound; m],
            high: vec![bound; m],
            scale: vec![scale; m],
            offset: vec![0.0; m],
            discrete: None,
        }
    }

    /// Gymnasium's `Discrete(k)`: the index 0..k−1 as the one action component.
    pub fn discrete(k: usize) -> Self {
        ActionSpace {
            low: vec![0.0],
            high: vec![k.saturating_sub(1) as f64],
            scale: vec![1.0],
            offset: vec![0.0],
            discrete: Some(k),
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
    /// what the critic computes: Q(s, a) of concat(state, action) (the default), V(s) (PPO's and
    /// A2C's value function), or Q(s, ·) with one output per discrete action, read at the
    /// batch's action (DQN)
    #[serde(default, skip_serializing_if = "CriticOf::is_default")]
    pub of: CriticOf,
    /// the per-sample penalty of the residual: squared (the default) or SB3's DQN Huber
    #[serde(default, skip_serializing_if = "Form::is_default")]
    pub form: Form,
    /// PPO's value clipping against the batch's `old_values` (SB3's `clip_range_vf`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value_clip: Option<ValueClip>,
}

impl CriticLoss {
    /// The match of Q(s, a) to the batch's frozen TD targets, squared: eq. 2.9 / 4.3 as
    /// rlscape's own off-policy trainers and SB3's SAC, TD3 and DDPG define it.
    pub fn td(critics: Vec<Role>, coefficient: f64) -> Self {
        CriticLoss {
            critics,
            coefficient,
            targets: Targets::TdTargets,
            of: CriticOf::Q,
            form: Form::Squared,
            value_clip: None,
        }
    }
}

/// Where the match loss's targets come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Targets {
    /// the reference batch's `td_targets`, computed when it was recorded, frozen
    TdTargets,
    /// the rollout batch's `returns` (advantages + old values: PPO's and A2C's λ-returns)
    Returns,
}

/// What the critic network computes (its input and how its output is read).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CriticOf {
    /// Q(s, a): the input is concat(state, action), one output
    #[default]
    Q,
    /// V(s): the input is the state, one output
    V,
    /// Q(s, ·): the input is the state, one output per discrete action; the loss reads the
    /// output at the batch's action index
    QDiscrete,
}

impl CriticOf {
    fn is_default(&self) -> bool {
        *self == CriticOf::Q
    }
}

/// The penalty of a residual d = prediction − target.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Form {
    /// d²
    #[default]
    Squared,
    /// PyTorch's `smooth_l1_loss` with β = 1 (SB3's DQN): d²/2 for |d| < 1, else |d| − ½
    Huber,
}

impl Form {
    fn is_default(&self) -> bool {
        *self == Form::Squared
    }
}

/// PPO's clipped value prediction v_c = v_old + clip(V(s) − v_old, ±range).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ValueClip {
    pub range: f64,
    /// false: SB3's (R − v_c)²; true: CleanRL's max((R − V)², (R − v_c)²)
    #[serde(default)]
    pub pessimistic: bool,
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
    /// PPO's clipped surrogate over the rollout batch (SB3's and CleanRL's): with the ratio
    /// r = exp(log π(a|s) − old_log_prob) and A the batch's advantages (normalised over the
    /// whole batch, (A − mean)/(std + 1e-8), when `normalize_advantage`), L = −mean min(A·r,
    /// A·clip(r, 1 ± clip_range)) − ent_coef · mean H(π(·|s))
    ClippedSurrogate {
        clip_range: f64,
        normalize_advantage: bool,
        ent_coef: f64,
    },
    /// A2C's L = −mean A·log π(a|s) − ent_coef · mean H(π(·|s)) over the rollout batch
    PolicyGradient {
        normalize_advantage: bool,
        ent_coef: f64,
    },
    /// the policy has no loss of its own (DQN: greedy in its Q-network); there is no actor
    /// landscape
    None,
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
}

impl Net {
    /// The parameters of a snapshot row: the MLP's, then the head's own (a Gaussian's log-std).
    pub fn n_params(&self) -> usize {
        self.mlp.n_params() + self.head.extra_params(&self.mlp)
    }

    /// The MLP's part of a snapshot row `w` (all of it but a Gaussian's log-std).
    pub fn mlp_params<'w>(&self, w: &'w [f64]) -> &'w [f64] {
        &w[..self.mlp.n_params()]
    }
}
