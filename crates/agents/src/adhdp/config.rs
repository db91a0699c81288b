//! ADHDP's settings (the thesis's chapter-2 and chapter-4 switches), their validation, and what
//! an ADHDP run's analysis section says of its networks and losses.

use nn::{Activation, MlpSpec};
use plants::Plant;
use serde::{Deserialize, Serialize};

/// Which side of the TD error carries the gradient.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TdForm {
    /// eq. A.9/A.11: through J(t) with the factor γ — moves J(t) toward (J(t−1) − r(t))/γ.
    Thesis,
    /// the usual semi-gradient: moves J(t−1) toward r(t) + γJ(t) (J(t) held fixed).
    SemiGradient,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// PyTorch nn.Linear default, U(±1/√fan_in)
    Pytorch,
    /// U(±init_bound) for every parameter (Si & Wang: [−1, 1])
    Uniform,
}

/// The critic's update at a failure step in the thesis form, where the gradient flows through
/// J(t) — the failed state's own J.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FailureUpdate {
    /// terminal target r(t) with no J(t) term: no gradient path, no update — the literal reading,
    /// which keeps the failure cost out of the critic entirely
    None,
    /// the regular eq. 2.3/A.9 update with the failed state's J(t) kept in e_c
    Td,
    /// train the failed state's J(t) toward the failure cost r(t)
    Cost,
}

/// Si & Wang's learning-rate schedule: from the configured rate down by `decrement` every
/// `every` steps to `final_lr` — counted from the start of training, or from the start of each
/// episode when `per_episode`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LrDecay {
    pub final_lr: f64,
    pub decrement: f64,
    pub every: u64,
    #[serde(default)]
    pub per_episode: bool,
}

/// ADHDP hyperparameters; defaults are the thesis's chapter-2 cart-pole settings (SPEC §3.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdhdpConfig {
    /// 100 (cart-pole) / 300 (spacecraft)
    pub episodes: u64,
    /// γ = 0.95
    pub gamma: f64,
    /// thesis form by default (eq. A.9)
    pub form: TdForm,
    /// one hidden layer of 6 (cart-pole critic) / 10 (spacecraft)
    pub critic_hidden: Vec<usize>,
    /// 4 (cart-pole actor) / 10 (spacecraft)
    pub actor_hidden: Vec<usize>,
    /// tanh; the bipolar sigmoid of eq. A.2 is tanh(q/2)
    pub hidden_activation: Activation,
    pub init: Init,
    pub init_bound: f64,
    /// l_c = 1e-2
    pub critic_lr: f64,
    /// l_a = 1e-3
    pub actor_lr: f64,
    /// critic lr × this after every episode (spacecraft: 1.01) ...
    pub critic_lr_growth: f64,
    /// ... capped at this × its initial value (1.2)
    pub critic_lr_cap: f64,
    pub lr_decay: Option<LrDecay>,
    /// gradient passes per step (spacecraft: 30); the critic's then the actor's
    pub epochs: usize,
    /// Si & Wang's internal cycles: stop a net's passes early once its error is below this
    /// (critic: ½e_c², actor: ½J²); 0 = always run all `epochs`
    pub critic_threshold: f64,
    pub actor_threshold: f64,
    /// overrides `epochs` for one net (Si & Wang: critic 50, actor 100)
    pub critic_cycles: Option<usize>,
    pub actor_cycles: Option<usize>,
    /// thesis form only: what the critic does at a failure step (the semi-gradient form always
    /// trains J(t−1) toward the terminal target r(t))
    pub failure_update: FailureUpdate,
    /// false: every bias held at 0 (Si & Wang's networks have none: eq. A.6 sums over the n
    /// states only, and the critic's (n+1)-th input is u, eq. A.13)
    pub biases: bool,
    /// Gaussian exploration noise, fraction of the action bound (0: none, as in ch.2) ...
    pub noise_sigma: f64,
    /// ... decaying linearly to this over `noise_decay_steps` steps (ch.4: 0.02 → 0.005 over
    /// 50 000); None: constant
    pub noise_sigma_final: Option<f64>,
    pub noise_decay_steps: u64,
    /// the run is marked diverged when any weight exceeds this in magnitude
    pub divergence_threshold: f64,
    /// the networks' floating-point type: f64 (ch.2, bit-identical to the thesis runs) or f32
    /// (ch.4 presets, ~2× faster); the plant, logs and run files stay f64 either way
    pub dtype: Dtype,

    // ---- chapter-4 switches (SPEC §3.1 ch.4; semi-gradient form only) -------------------
    /// plain SGD (ch.2) or Adam with PyTorch semantics (ch.4)
    pub optimizer: Optimizer,
    /// gradient-norm clip of each update (ch.4: 1.0); None: off
    pub grad_clip: Option<f64>,
    /// the action J(x_{t+1}, ·) bootstraps on: the one actually taken (ch.2) or the actor's
    /// (ch.4, with target-policy smoothing when `tps_sigma` > 0)
    pub bootstrap: Bootstrap,
    /// Polyak rate of a target critic, eq. 4.7 (ch.4 variants 2–4: 0.005); None: the online
    /// critic, held fixed for the step, gives the target
    pub target_tau: Option<f64>,
    /// numeric cost scaling, eq. 4.8: the critic trains on c / cost_divisor (variants 3–4: 10)
    pub cost_divisor: f64,
    /// ½e² (eq. A.8) or the Huber loss of eq. 4.9
    pub critic_loss: CriticLoss,
    pub huber_kappa: f64,
    /// target-policy smoothing, eq. 4.10: N(0, (σ·u_max)²) on the bootstrap action, clipped to
    /// ±u_max (variant 3: 0.05); 0: off
    pub tps_sigma: f64,
    /// the actor is frozen for the first this many steps (variants 2–4: 10 000) ...
    pub actor_freeze_steps: u64,
    /// ... then updated every this many steps (variants 2–4: 10)
    pub actor_every: u64,
    /// L2 regularisation of the actor's weights, PyTorch `weight_decay` semantics: β·w added to
    /// the actor's gradient (variants 2–4: 0.1)
    pub actor_l2: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Optimizer {
    Sgd,
    Adam,
}

/// Floating-point type of the learner's networks, their gradients and optimiser state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Dtype {
    F64,
    F32,
}

/// By hand so a bad value names the field (serde's own message would not).
impl<'de> Deserialize<'de> for Dtype {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = toml::Value::deserialize(d)?;
        match v.as_str() {
            Some("f64") => Ok(Dtype::F64),
            Some("f32") => Ok(Dtype::F32),
            _ => Err(serde::de::Error::custom(format!(
                "dtype = {v} is not a network precision; use \"f64\" or \"f32\""
            ))),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Bootstrap {
    /// u(t), the action actually applied next (ch.2)
    Taken,
    /// π(x(t)) of the current actor, smoothed under TPS (ch.4, eq. 4.10–4.11)
    Policy,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CriticLoss {
    /// ½e²
    Squared,
    /// eq. 4.9 with κ = huber_kappa
    Huber,
}

impl Default for AdhdpConfig {
    fn default() -> Self {
        AdhdpConfig {
            episodes: 100,
            gamma: 0.95,
            form: TdForm::Thesis,
            critic_hidden: vec![6],
            actor_hidden: vec![4],
            hidden_activation: Activation::Tanh,
            init: Init::Uniform,
            init_bound: 1.0,
            critic_lr: 1e-2,
            actor_lr: 1e-3,
            critic_lr_growth: 1.0,
            critic_lr_cap: 1.2,
            lr_decay: None,
            epochs: 1,
            critic_threshold: 0.0,
            actor_threshold: 0.0,
            critic_cycles: None,
            actor_cycles: None,
            failure_update: FailureUpdate::Cost,
            biases: true,
            noise_sigma: 0.0,
            noise_sigma_final: None,
            noise_decay_steps: 50_000,
            divergence_threshold: 1e6,
            dtype: Dtype::F64,
            optimizer: Optimizer::Sgd,
            grad_clip: None,
            bootstrap: Bootstrap::Taken,
            target_tau: None,
            cost_divisor: 1.0,
            critic_loss: CriticLoss::Squared,
            huber_kappa: 1.0,
            tps_sigma: 0.0,
            actor_freeze_steps: 0,
            actor_every: 1,
            actor_l2: 0.0,
        }
    }
}

impl AdhdpConfig {
    /// Errors are `field: what to change` (the caller prefixes `adhdp.`).
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64, name: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v} must be a positive finite number"))
            }
        };
        let nonneg = |v: f64, name: &str| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v} must be a finite number ≥ 0"))
            }
        };
        if self.episodes == 0 {
            return Err("episodes must be at least 1".into());
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(format!("gamma = {} must lie in (0, 1]", self.gamma));
        }
        if self.critic_hidden.is_empty() || self.critic_hidden.contains(&0) {
            return Err("critic_hidden must list at least one layer width ≥ 1, e.g. [6]".into());
        }
        if self.actor_hidden.is_empty() || self.actor_hidden.contains(&0) {
            return Err("actor_hidden must list at least one layer width ≥ 1, e.g. [4]".into());
        }
        pos(self.init_bound, "init_bound")?;
        pos(self.critic_lr, "critic_lr")?;
        pos(self.actor_lr, "actor_lr")?;
        pos(self.critic_lr_growth, "critic_lr_growth")?;
        pos(self.critic_lr_cap, "critic_lr_cap")?;
        pos(self.divergence_threshold, "divergence_threshold")?;
        nonneg(self.critic_threshold, "critic_threshold")?;
        nonneg(self.actor_threshold, "actor_threshold")?;
        nonneg(self.noise_sigma, "noise_sigma")?;
        if self.epochs == 0 || self.critic_cycles == Some(0) || self.actor_cycles == Some(0) {
            return Err("epochs (and critic_cycles / actor_cycles) must be at least 1".into());
        }
        if let Some(f) = self.noise_sigma_final {
            nonneg(f, "noise_sigma_final")?;
        }
        if let Some(c) = self.grad_clip {
            pos(c, "grad_clip")?;
        }
        if let Some(t) = self.target_tau {
            if !(t > 0.0 && t <= 1.0) {
                return Err(format!("target_tau = {t} must lie in (0, 1]"));
            }
        }
        pos(self.cost_divisor, "cost_divisor")?;
        pos(self.huber_kappa, "huber_kappa")?;
        nonneg(self.tps_sigma, "tps_sigma")?;
        nonneg(self.actor_l2, "actor_l2")?;
        if self.actor_every == 0 {
            return Err("actor_every must be at least 1 step".into());
        }
        let ch4 = self.target_tau.is_some()
            || self.tps_sigma > 0.0
            || self.bootstrap == Bootstrap::Policy;
        if ch4 && self.form == TdForm::Thesis {
            return Err("target_tau, tps_sigma and bootstrap = \"policy\" need form = \"semi-gradient\" (they shape the target y of J(t−1))".into());
        }
        if self.tps_sigma > 0.0 && self.bootstrap != Bootstrap::Policy {
            return Err(
                "tps_sigma smooths the actor's bootstrap action: set bootstrap = \"policy\"".into(),
            );
        }
        if let Some(d) = &self.lr_decay {
            pos(d.final_lr, "lr_decay.final_lr")?;
            nonneg(d.decrement, "lr_decay.decrement")?;
            if d.every == 0 {
                return Err("lr_decay.every must be at least 1 step".into());
            }
        }
        Ok(())
    }

    /// The two networks as the run's analysis section describes them.
    pub fn networks(&self, plant: &Plant) -> run::Networks {
        let (n, m) = (plant.state_dim(), plant.action_dim());
        let layers = |first: usize, hidden: &[usize], last: usize| {
            std::iter::once(first)
                .chain(hidden.iter().copied())
                .chain(std::iter::once(last))
                .collect()
        };
        run::Networks {
            // critic output linear (eq. A.1)
            critic: run::Net {
                mlp: MlpSpec {
                    layers: layers(n + m, &self.critic_hidden, 1),
                    hidden_activation: self.hidden_activation,
                    output_activation: Activation::Identity,
                    output_scale: 1.0,
                },
                bias: self.biases,
                head: run::Head::Linear,
            },
            // actor output tanh scaled to the action bound (eq. A.4)
            actor: run::Net {
                mlp: MlpSpec {
                    layers: layers(n, &self.actor_hidden, m),
                    hidden_activation: self.hidden_activation,
                    output_activation: Activation::Tanh,
                    output_scale: plant.action_bound(),
                },
                bias: self.biases,
                head: run::Head::Tanh,
            },
        }
    }

    /// The analysis section of an ADHDP run: one critic J(x, u) of the cost-to-go, matched to
    /// the frozen targets (eq. 2.9 / 4.3), and the actor loss of eq. 4.4 over the trace's states.
    pub fn analysis(&self, plant: &Plant) -> run::Analysis {
        use run::Role;
        let m = plant.action_dim();
        run::Analysis {
            networks: self.networks(plant),
            snapshots: Role::named(&[Role::Critic, Role::Actor]),
            gamma: self.gamma,
            state_dim: plant.state_dim(),
            // the actor's output is scaled to the bound already: its units are the plant's
            action: run::ActionSpace::symmetric(m, plant.action_bound(), 1.0),
            signal: run::Signal::Cost,
            signal_divisor: self.cost_divisor, // eq. 4.8
            dtype: match self.dtype {
                Dtype::F64 => run::Dtype::F64,
                Dtype::F32 => run::Dtype::F32,
            },
            dt: Some(plant.dt()),
            learning_starts: 0,
            critic_loss: run::CriticLoss::td(vec![Role::Critic], 1.0),
            actor_loss: run::ActorLoss::CriticValue {
                critic: Role::Critic,
                sign: 1.0,
                probe: run::Probe::Trace,
            },
            labels: run::Labels {
                td_error: "TD error e_c".into(),
                critic_loss: match self.critic_loss {
                    CriticLoss::Squared => "critic loss ½e_c²".into(),
                    CriticLoss::Huber => {
                        format!("critic loss Huber(e_c), κ = {}", self.huber_kappa)
                    }
                },
                actor_signal: "actor signal ∂J/∂u".into(),
            },
        }
    }
}

impl crate::algorithm::Section for AdhdpConfig {
    const NAME: &'static str = "adhdp";
    fn check(&self) -> Result<(), String> {
        self.validate()
    }
}
