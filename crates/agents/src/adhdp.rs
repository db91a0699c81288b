//! Online ADHDP (thesis §2.2.2, App. A; Si & Wang 2001), top to bottom in one file.
//!
//! Critic J(x, u; w_c), actor u = π(x; w_a). At every simulation step t the plant moves from
//! x(t−1) under u(t−1) to x(t) and charges r(t); the critic is trained on the TD error
//! e_c(t) = r(t) + γJ(t) − J(t−1) (eq. 2.3) and the actor drives J(t) towards 0 through ∂J/∂u
//! (eq. A.12–A.15). One sample per step, no minibatch, no replay.

use crate::config::Config;
use crate::{Outcome, Progress};
use nn::{Activation, MlpSpec, Scalar, Sgd, Workspace};
use plants::Plant;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use run::{ReferenceBatch, RunError, RunWriter};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};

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
            critic_loss: run::CriticLoss {
                critics: vec![Role::Critic],
                coefficient: 1.0,
                targets: run::Targets::TdTargets,
            },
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

impl crate::algorithm::AlgorithmSpec for AdhdpConfig {
    fn gamma(&self) -> f64 {
        self.gamma
    }

    fn networks(&self, plant: &Plant) -> run::Networks {
        AdhdpConfig::networks(self, plant)
    }

    fn analysis(&self, plant: &Plant) -> run::Analysis {
        AdhdpConfig::analysis(self, plant)
    }

    fn sized_nets(&self, plant: &Plant) -> Vec<crate::algorithm::SizedNets> {
        let n = AdhdpConfig::networks(self, plant);
        vec![
            ("adhdp.critic_hidden", vec![n.critic.mlp.layers.clone()]),
            ("adhdp.actor_hidden", vec![n.actor.mlp.layers.clone()]),
        ]
    }

    fn check_with(
        &self,
        _plant: &Plant,
        record: &crate::config::RecordConfig,
    ) -> Result<(), crate::config::ConfigError> {
        if let Some(&e) = record
            .reference_episodes
            .iter()
            .find(|&&e| e == 0 || e > self.episodes)
        {
            return Err(crate::config::err(format!(
                "record.reference_episodes: episode {e} is outside 1..={}; pick episodes that will run",
                self.episodes
            )));
        }
        Ok(())
    }

    fn episodic_references(&self) -> bool {
        true
    }

    fn train(
        &self,
        cfg: &Config,
        writer: RunWriter,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Outcome, RunError> {
        train(cfg, self, writer, stop, progress)
    }
}

/// A floating-point type the learner's networks run in. f64 is the reference arithmetic
/// (every chapter-2 result depends on its bits); f32 sums the clipping norm in vectorised lanes,
/// since no earlier result pins its order.
trait Real: Scalar {
    /// Adam reads subnormal moments as zero ([`nn::Adam::flush_subnormal`]): f32 only, where a
    /// saturated actor otherwise spends its steps in microcode assists.
    const FLUSH_SUBNORMAL: bool;
    fn clip(grad: &mut [Self], max_norm: f64);
    /// The values as the run files hold them: borrowed in f64, widened (exactly) from f32.
    fn widen(w: &[Self]) -> Cow<'_, [f64]>;
}

impl Real for f64 {
    const FLUSH_SUBNORMAL: bool = false;
    fn clip(grad: &mut [f64], max_norm: f64) {
        nn::clip_grad_norm(grad, max_norm);
    }
    fn widen(w: &[f64]) -> Cow<'_, [f64]> {
        Cow::Borrowed(w)
    }
}

impl Real for f32 {
    const FLUSH_SUBNORMAL: bool = true;
    fn clip(grad: &mut [f32], max_norm: f64) {
        nn::clip_grad_norm_lanes(grad, max_norm as f32);
    }
    fn widen(w: &[f32]) -> Cow<'_, [f64]> {
        Cow::Owned(w.iter().map(|&v| v as f64).collect())
    }
}

/// f64 → the network type (the identity for f64).
#[inline(always)]
fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}

fn to_t<T: Scalar>(dst: &mut [T], src: &[f64]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = c(s);
    }
}

fn to_f64<T: Scalar>(dst: &mut [f64], src: &[T]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = s.to_f64();
    }
}

enum Opt<T> {
    Sgd,
    Adam(nn::Adam<T>),
}

impl<T: Real> Opt<T> {
    fn new(kind: Optimizer, n_params: usize) -> Self {
        match kind {
            Optimizer::Sgd => Opt::Sgd,
            Optimizer::Adam => {
                let mut adam = nn::Adam::new(n_params, T::zero());
                adam.flush_subnormal = T::FLUSH_SUBNORMAL;
                Opt::Adam(adam)
            }
        }
    }
}

/// What one step's updates report for the log.
#[derive(Clone, Copy, Debug)]
pub struct StepLog {
    /// e_c of the first critic pass
    pub td_error: f64,
    /// the critic's loss at that pass (½e² or eq. 4.9)
    pub critic_loss: f64,
    /// ∂J/∂u at the first actor pass (its norm for several actions)
    pub actor_signal: f64,
}

/// One network with its scratch space.
struct Net<T> {
    spec: MlpSpec,
    w: Vec<T>,
    ws: Workspace<T>,
    grad: Vec<T>,
    /// bias ranges held at zero (`biases = false`)
    frozen: Vec<std::ops::Range<usize>>,
}

impl<T: Real> Net<T> {
    fn new(spec: MlpSpec, mut w: Vec<T>, biases: bool) -> Self {
        let n = spec.n_params();
        let frozen: Vec<_> = if biases {
            vec![]
        } else {
            spec.layer_ranges().into_iter().map(|l| l.bias).collect()
        };
        for r in &frozen {
            w[r.clone()].iter_mut().for_each(|v| *v = T::zero());
        }
        Net {
            spec,
            w,
            ws: Workspace::default(),
            grad: vec![T::zero(); n],
            frozen,
        }
    }
    /// One update of the trainable parameters from the gradient in `self.grad`: L2 (β·w added,
    /// PyTorch `weight_decay`), then gradient-norm clipping, then the optimiser.
    fn apply(&mut self, opt: &mut Opt<T>, lr: f64, clip: Option<f64>, l2: f64) {
        if l2 > 0.0 {
            let l2 = c::<T>(l2);
            for (g, &w) in self.grad.iter_mut().zip(&self.w) {
                *g += l2 * w;
            }
        }
        for r in &self.frozen {
            self.grad[r.clone()].iter_mut().for_each(|g| *g = T::zero());
        }
        if let Some(max_norm) = clip {
            T::clip(&mut self.grad, max_norm);
        }
        match opt {
            Opt::Sgd => Sgd { lr: c::<T>(lr) }.step(&mut self.w, &self.grad),
            Opt::Adam(adam) => {
                adam.lr = c(lr);
                adam.step(&mut self.w, &self.grad);
            }
        }
    }
    fn eval(&mut self, x: &[T], out: &mut [T]) {
        let y = self.spec.forward(&self.w, x, 1, &mut self.ws);
        out.copy_from_slice(y);
    }
    fn finite_below(&self, limit: f64) -> bool {
        self.w
            .iter()
            .all(|&v| v.is_finite() && v.to_f64().abs() <= limit)
    }
}

/// One transition of the current episode (for the reference batch).
#[derive(Default)]
struct Episode {
    states: Vec<f64>,
    actions: Vec<f64>,
    costs: Vec<f64>,
    next_states: Vec<f64>,
    next_actions: Vec<f64>,
    dones: Vec<f64>,
}

impl Episode {
    fn clear(&mut self) {
        for v in [
            &mut self.states,
            &mut self.actions,
            &mut self.costs,
            &mut self.next_states,
            &mut self.next_actions,
            &mut self.dones,
        ] {
            v.clear();
        }
    }

    /// The reference batch with TD targets y = r + γ(1 − done)·J(x′, u′; w_r) from the
    /// snapshot critic — the frozen targets of the critic match loss (eq. 2.9).
    fn reference(
        &self,
        spec: &MlpSpec,
        critic: &[f64],
        ws: &mut Workspace<f64>,
        gamma: f64,
        n: usize,
        m: usize,
    ) -> ReferenceBatch {
        let len = self.costs.len();
        let mut input = vec![0.0; len * (n + m)];
        for i in 0..len {
            input[i * (n + m)..i * (n + m) + n]
                .copy_from_slice(&self.next_states[i * n..(i + 1) * n]);
            input[i * (n + m) + n..(i + 1) * (n + m)]
                .copy_from_slice(&self.next_actions[i * m..(i + 1) * m]);
        }
        let j_next = spec.forward(critic, &input, len, ws).to_vec();
        let td_targets = (0..len)
            .map(|i| self.costs[i] + gamma * (1.0 - self.dones[i]) * j_next[i])
            .collect();
        ReferenceBatch {
            state_dim: n,
            action_dim: m,
            states: self.states.clone(),
            actions: self.actions.clone(),
            costs: self.costs.clone(),
            next_states: self.next_states.clone(),
            next_actions: self.next_actions.clone(),
            dones: self.dones.clone(),
            td_targets,
            ..Default::default()
        }
    }
}

/// The networks, optimiser states and scratch space of one ADHDP learner in precision `T`.
struct Core<'a, T> {
    a: &'a AdhdpConfig,
    n: usize,
    critic: Net<T>,
    actor: Net<T>,
    /// target critic w̄_c (eq. 4.7) when `target_tau` is set
    target: Option<Vec<T>>,
    critic_opt: Opt<T>,
    actor_opt: Opt<T>,
    /// the action the last target bootstrapped on (ũ_{t+1}, or u(t) itself)
    boot_u: Vec<f64>,
    boot_in: Vec<T>,
    critic_cycles: usize,
    actor_cycles: usize,
    /// x(t), and the critic's inputs (x(t), u) and (x(t−1), u(t−1)), in `T`
    xin: Vec<T>,
    cin: Vec<T>,
    cin_prev: Vec<T>,
    /// π(x(t)) of the actor as the step found it, and the actor's output in its passes
    pi: Vec<T>,
    uout: Vec<T>,
    j: [T; 1],
    dj_du: Vec<T>,
    grad_in: Vec<T>,
    actor_grad_out: Vec<T>,
}

/// The learner in one of its precisions (`adhdp.dtype`).
enum Cores<'a> {
    F64(Core<'a, f64>),
    F32(Core<'a, f32>),
}

/// The networks and scratch space of one ADHDP learner. Its interface is f64 whatever the
/// networks' `dtype`: states, actions, costs and weights are converted at the boundary.
pub struct Learner<'a> {
    core: Cores<'a>,
    /// scratch of the reference batches' f64 forward pass
    ref_ws: Workspace<f64>,
}

/// `$body` with `$c` bound to the learner's core, whichever its precision.
macro_rules! with_core {
    ($self:expr, $c:ident => $body:expr) => {
        match $self {
            Cores::F64($c) => $body,
            Cores::F32($c) => $body,
        }
    };
}

impl<'a, T: Real> Core<'a, T> {
    fn new(a: &'a AdhdpConfig, plant: &Plant, rng: &mut ChaCha8Rng) -> Self {
        let (n, m) = (plant.state_dim(), plant.action_dim());
        let nets = a.networks(plant);
        let (critic, actor) = (nets.critic.mlp, nets.actor.mlp);
        // drawn in f64 and rounded, so both precisions start from the same weights
        let init = |spec: &MlpSpec, rng: &mut ChaCha8Rng| match a.init {
            Init::Pytorch => spec.init_pytorch::<T, _>(rng),
            Init::Uniform => spec.init_uniform::<T, _>(rng, a.init_bound),
        };
        let wc = init(&critic, rng);
        let wa = init(&actor, rng);
        let critic = Net::new(critic, wc, a.biases);
        let actor = Net::new(actor, wa, a.biases);
        Core {
            a,
            n,
            target: a.target_tau.map(|_| critic.w.clone()),
            critic_opt: Opt::new(a.optimizer, critic.w.len()),
            actor_opt: Opt::new(a.optimizer, actor.w.len()),
            boot_u: vec![0.0; m],
            boot_in: vec![T::zero(); n + m],
            critic,
            actor,
            critic_cycles: a.critic_cycles.unwrap_or(a.epochs),
            actor_cycles: a.actor_cycles.unwrap_or(a.epochs),
            xin: vec![T::zero(); n],
            cin: vec![T::zero(); n + m],
            cin_prev: vec![T::zero(); n + m],
            pi: vec![T::zero(); m],
            uout: vec![T::zero(); m],
            j: [T::zero()],
            dj_du: vec![T::zero(); m],
            grad_in: vec![T::zero(); n + m],
            actor_grad_out: vec![T::zero(); m],
        }
    }

    fn act(&mut self, x: &[f64], u: &mut [f64]) {
        to_t(&mut self.xin, x);
        self.actor.eval(&self.xin, &mut self.uout);
        to_f64(u, &self.uout);
    }

    /// See [`Learner::update`]. Network values are `T`; the scalars of the TD error, the
    /// losses and the target are f64 (exact for f64 networks).
    #[allow(clippy::too_many_arguments)]
    fn update(
        &mut self,
        x_prev: &[f64],
        u_prev: &[f64],
        r: f64,
        x: &[f64],
        u: &mut [f64],
        failed: bool,
        lc: f64,
        la: f64,
        step: u64,
        rng: &mut ChaCha8Rng,
    ) -> StepLog {
        let a = self.a;
        let n = self.n;
        let m = u.len();
        let r = r / a.cost_divisor; // eq. 4.8: c′ = c / α_cost
        to_t(&mut self.xin, x);
        to_t(&mut self.cin_prev[..n], x_prev);
        to_t(&mut self.cin_prev[n..], u_prev);
        self.cin[..n].copy_from_slice(&self.xin);
        to_t(&mut self.cin[n..], u);
        // J(t−1) with the weights as step t−1 left them (nothing changes them in between): the
        // thesis form holds it fixed as the target.
        let j_prev_fixed = if a.form == TdForm::Thesis {
            self.critic.eval(&self.cin_prev, &mut self.j);
            self.j[0].to_f64()
        } else {
            f64::NAN
        };

        // Semi-gradient target, once per step: y = c′ + γ·J̄(x(t), ũ) (eq. 4.11), J̄ the target
        // critic when on, else the online critic held fixed; ũ the action taken (ch.2) or the
        // actor's, smoothed and clipped under TPS (eq. 4.10). Terminal: y = c′ (with penalty).
        self.boot_u.copy_from_slice(u);
        // π(x(t)) is computed here for the policy bootstrap; nothing changes the actor before
        // its first pass, which then reuses it (and the forward pass left in its workspace).
        let mut pi_fresh = false;
        if a.bootstrap == Bootstrap::Policy {
            self.actor.eval(&self.xin, &mut self.pi);
            to_f64(&mut self.boot_u, &self.pi);
            pi_fresh = true;
            if a.tps_sigma > 0.0 {
                let bound = self.actor.spec.output_scale;
                for b in self.boot_u.iter_mut() {
                    let xi: f64 = StandardNormal.sample(rng);
                    *b = (*b + a.tps_sigma * bound * xi).clamp(-bound, bound);
                }
            }
        }
        let y = if a.form == TdForm::Thesis || failed {
            r
        } else {
            self.boot_in[..n].copy_from_slice(&self.xin);
            to_t(&mut self.boot_in[n..], &self.boot_u);
            let w = self.target.as_deref().unwrap_or(&self.critic.w);
            r + a.gamma
                * self
                    .critic
                    .spec
                    .forward(w, &self.boot_in, 1, &mut self.critic.ws)[0]
                    .to_f64()
        };

        // ---- critic: eq. A.8–A.11 (thesis) or the semi-gradient form --------------------
        let (mut td_first, mut loss_first) = (f64::NAN, f64::NAN);
        for cycle in 0..self.critic_cycles {
            let (e, grad_scale) = match (a.form, failed) {
                (TdForm::Thesis, false) => {
                    self.critic.eval(&self.cin, &mut self.j);
                    let e = r + a.gamma * self.j[0].to_f64() - j_prev_fixed; // eq. 2.3
                    (e, a.gamma * e) // ∂E_c/∂w = γ e_c ∂J(t)/∂w (eq. A.9, A.11)
                }
                (TdForm::Thesis, true) => match a.failure_update {
                    FailureUpdate::None => (r - j_prev_fixed, 0.0),
                    FailureUpdate::Td => {
                        self.critic.eval(&self.cin, &mut self.j);
                        let e = r + a.gamma * self.j[0].to_f64() - j_prev_fixed;
                        (e, a.gamma * e)
                    }
                    FailureUpdate::Cost => {
                        self.critic.eval(&self.cin, &mut self.j);
                        let e = r - self.j[0].to_f64();
                        (e, -e)
                    }
                },
                (TdForm::SemiGradient, _) => {
                    self.critic.eval(&self.cin_prev, &mut self.j);
                    let e = y - self.j[0].to_f64();
                    // ∂L/∂J(t−1): −e for ½e², −clip(e, ±κ) for Huber (eq. 4.9)
                    let g = match a.critic_loss {
                        CriticLoss::Squared => -e,
                        CriticLoss::Huber => -e.clamp(-a.huber_kappa, a.huber_kappa),
                    };
                    (e, g)
                }
            };
            if cycle == 0 {
                td_first = e;
                loss_first = match a.critic_loss {
                    CriticLoss::Huber if e.abs() > a.huber_kappa => {
                        a.huber_kappa * (e.abs() - 0.5 * a.huber_kappa)
                    }
                    _ => 0.5 * e * e,
                };
            }
            if grad_scale == 0.0 || (a.critic_threshold > 0.0 && 0.5 * e * e < a.critic_threshold) {
                break;
            }
            // the last eval left the forward pass of the J we differentiate in the workspace
            self.critic.spec.vjp(
                &self.critic.w,
                &mut self.critic.ws,
                &[c::<T>(grad_scale)],
                Some(&mut self.critic.grad),
                None,
            );
            self.critic
                .apply(&mut self.critic_opt, lc, a.grad_clip, 0.0);
            if let (Some(tau), Some(wt)) = (a.target_tau, self.target.as_mut()) {
                // eq. 4.7: w̄ ← (1 − τ) w̄ + τ w after each gradient step
                let (keep, take) = (c::<T>(1.0 - tau), c::<T>(tau));
                for (t, &w) in wt.iter_mut().zip(&self.critic.w) {
                    *t = keep * *t + take * w;
                }
            }
        }

        // ---- actor: drive J(t) toward 0 through ∂J/∂u (eq. A.12–A.15) ------------------
        // frozen for the first `actor_freeze_steps`, then updated every `actor_every` steps
        let actor_on = !failed && step > a.actor_freeze_steps && step.is_multiple_of(a.actor_every);
        let mut signal = f64::NAN;
        for cycle in 0..self.actor_cycles {
            if cycle == 0 && pi_fresh {
                self.uout.copy_from_slice(&self.pi);
            } else {
                self.actor.eval(&self.xin, &mut self.uout);
            }
            to_f64(u, &self.uout);
            self.cin[n..].copy_from_slice(&self.uout);
            self.critic.eval(&self.cin, &mut self.j);
            self.critic.spec.vjp(
                &self.critic.w,
                &mut self.critic.ws,
                &[T::one()],
                None,
                Some(&mut self.grad_in),
            );
            self.dj_du.copy_from_slice(&self.grad_in[n..]);
            if cycle == 0 {
                signal = if m == 1 {
                    self.dj_du[0].to_f64()
                } else {
                    self.dj_du
                        .iter()
                        .map(|&g| g.to_f64() * g.to_f64())
                        .sum::<f64>()
                        .sqrt()
                };
            }
            let j = self.j[0].to_f64();
            let ea = 0.5 * j * j;
            if !actor_on || (a.actor_threshold > 0.0 && ea < a.actor_threshold) {
                break;
            }
            // ∂E_a/∂w_a = J · ∂J/∂u · ∂u/∂w_a
            for (g, &d) in self.actor_grad_out.iter_mut().zip(&self.dj_du) {
                *g = self.j[0] * d;
            }
            self.actor.spec.vjp(
                &self.actor.w,
                &mut self.actor.ws,
                &self.actor_grad_out,
                Some(&mut self.actor.grad),
                None,
            );
            self.actor
                .apply(&mut self.actor_opt, la, a.grad_clip, a.actor_l2);
        }
        StepLog {
            td_error: td_first,
            critic_loss: loss_first,
            actor_signal: signal,
        }
    }
}

impl<'a> Learner<'a> {
    /// Networks initialised from `rng` (critic first, then actor), in `a.dtype`.
    pub fn new(a: &'a AdhdpConfig, plant: &Plant, rng: &mut ChaCha8Rng) -> Self {
        let core = match a.dtype {
            Dtype::F64 => Cores::F64(Core::new(a, plant, rng)),
            Dtype::F32 => Cores::F32(Core::new(a, plant, rng)),
        };
        Learner {
            core,
            ref_ws: Workspace::default(),
        }
    }

    /// u = π(x), noise-free.
    pub fn act(&mut self, x: &[f64], u: &mut [f64]) {
        with_core!(&mut self.core, c => c.act(x, u))
    }

    /// The updates of one step t: the plant went from `x_prev` under `u_prev` to `x` and charged
    /// `r`; `u` holds the action at `x` on entry (the one to be applied) and π(x) after the
    /// actor's passes. `step` is the global step (actor freeze and delay); `rng` draws the
    /// target-policy smoothing noise.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        x_prev: &[f64],
        u_prev: &[f64],
        r: f64,
        x: &[f64],
        u: &mut [f64],
        failed: bool,
        lc: f64,
        la: f64,
        step: u64,
        rng: &mut ChaCha8Rng,
    ) -> StepLog {
        with_core!(&mut self.core, c => c.update(x_prev, u_prev, r, x, u, failed, lc, la, step, rng))
    }

    /// The action the last update's target bootstrapped on.
    pub fn bootstrap_action(&self) -> &[f64] {
        with_core!(&self.core, c => &c.boot_u)
    }

    /// The critic's weights in f64 (a copy; widened exactly from f32 networks).
    pub fn critic_weights(&self) -> Vec<f64> {
        self.critic_f64().into_owned()
    }

    /// The actor's weights in f64 (a copy; widened exactly from f32 networks).
    pub fn actor_weights(&self) -> Vec<f64> {
        self.actor_f64().into_owned()
    }

    /// w̄_c, when a target critic is on
    pub fn target_weights(&self) -> Option<Vec<f64>> {
        with_core!(&self.core, c => c.target.as_deref().map(|w| Real::widen(w).into_owned()))
    }

    fn critic_f64(&self) -> Cow<'_, [f64]> {
        with_core!(&self.core, c => Real::widen(&c.critic.w))
    }

    fn actor_f64(&self) -> Cow<'_, [f64]> {
        with_core!(&self.core, c => Real::widen(&c.actor.w))
    }

    /// Which of (critic, actor) has all weights finite and within `limit`.
    fn finite_below(&self, limit: f64) -> (bool, bool) {
        with_core!(&self.core, c => (c.critic.finite_below(limit), c.actor.finite_below(limit)))
    }

    /// The episode's reference batch, its targets from the critic's weights in f64.
    fn reference(&mut self, episode: &Episode, gamma: f64, n: usize, m: usize) -> ReferenceBatch {
        let w = with_core!(&self.core, c => Real::widen(&c.critic.w));
        let spec = with_core!(&self.core, c => &c.critic.spec);
        episode.reference(spec, &w, &mut self.ref_ws, gamma, n, m)
    }
}

/// Train ADHDP with the settings `a` of `cfg`, writing the run into `writer`. Stops early
/// (status `interrupted`) when `stop` is set; marks the run `diverged` on non-finite or
/// exploding weights and losses.
pub(crate) fn train(
    cfg: &Config,
    a: &AdhdpConfig,
    mut writer: RunWriter,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress),
) -> Result<Outcome, RunError> {
    let started = std::time::Instant::now();
    let plant = &cfg.plant;
    let (n, m) = (plant.state_dim(), plant.action_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut learner = Learner::new(a, plant, &mut rng);
    // Exploration noise draws come from their own stream so they never shift the inits.
    let mut noise_rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    noise_rng.set_stream(1);
    let bound = plant.action_bound();

    let mut critic_lr0 = a.critic_lr;
    let critic_lr_max = a.critic_lr * a.critic_lr_cap;
    let mut step_total: u64 = 0;
    // the largest |TD| of the current bin of `state_every` steps: (|TD|, step, state, TD)
    let mut peak: Option<(f64, u64, Vec<f64>, f64)> = None;
    let mut episodes_run = 0;
    let mut episode = Episode::default();
    let mut diverged = false;
    let mut last_snapshot = (learner.critic_weights(), learner.actor_weights());
    // Snapshot 0 is the initialisation: the optimisation path starts where training did, and a
    // run that diverges in its first episode still has a finite snapshot to analyse.
    snapshot(&mut writer, 0, 0, &last_snapshot)?;
    // the actor trace starts at step 0 too, so the time–TD–actor view starts where training did
    if cfg.record.trace_every > 0 {
        writer.trace_actor(0, &learner.actor_f64())?;
    }
    writer.checkpoint()?;

    let mut x = vec![0.0; n];
    let mut x_prev = vec![0.0; n];
    let mut u = vec![0.0; m];
    let mut u_prev = vec![0.0; m];

    // u = clip(π(x) + σ·bound·ξ) — noise in normalised action units, before clipping (SPEC §3.1),
    // σ decaying linearly from noise_sigma to noise_sigma_final over noise_decay_steps
    let act =
        |learner: &mut Learner, x: &[f64], u: &mut [f64], noise_rng: &mut ChaCha8Rng, step: u64| {
            learner.act(x, u);
            let frac = (step as f64 / a.noise_decay_steps.max(1) as f64).min(1.0);
            let sigma = a.noise_sigma
                + (a.noise_sigma_final.unwrap_or(a.noise_sigma) - a.noise_sigma) * frac;
            if sigma > 0.0 {
                for ui in u.iter_mut() {
                    let xi: f64 = StandardNormal.sample(noise_rng);
                    *ui = (*ui + sigma * bound * xi).clamp(-bound, bound);
                }
            }
        };
    let rec = &cfg.record;

    'episodes: for ep in 1..=a.episodes {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        episode.clear();
        x.copy_from_slice(&plant.initial_state());
        act(&mut learner, &x, &mut u, &mut noise_rng, step_total);
        let critic_lr_ep = critic_lr0;
        let mut ep_return = 0.0;
        let mut failed = false;
        let mut t: u64 = 0;
        while t < plant.max_steps() as u64 {
            t += 1;
            step_total += 1;
            let (lc, la) = match &a.lr_decay {
                None => (critic_lr_ep, a.actor_lr),
                Some(d) => {
                    let clock = if d.per_episode { t } else { step_total };
                    let k = ((clock - 1) / d.every) as f64 * d.decrement;
                    (
                        (critic_lr_ep - k).max(d.final_lr),
                        (a.actor_lr - k).max(d.final_lr),
                    )
                }
            };
            x_prev.copy_from_slice(&x);
            u_prev.copy_from_slice(&u);
            let outcome = plant.step(&mut x, &u_prev);
            let r = outcome.cost;
            failed = outcome.failed;
            ep_return += r;
            // u(t) = π(x(t)), the actor's action at the new state (also at a failed one); the
            // policy bootstrap evaluates it inside the update
            if a.form == TdForm::Thesis || a.bootstrap == Bootstrap::Taken {
                learner.act(&x, &mut u);
            }
            let log = learner.update(
                &x_prev,
                &u_prev,
                r,
                &x,
                &mut u,
                failed,
                lc,
                la,
                step_total,
                &mut noise_rng,
            );
            // the action actually applied next: the updated actor's, with its exploration noise
            if !failed {
                act(&mut learner, &x, &mut u, &mut noise_rng, step_total);
            }
            // the reference batch's bootstrap action: the one taken (ch.2) or ũ (ch.4)
            episode.next_actions.extend_from_slice(match a.bootstrap {
                Bootstrap::Taken => &u,
                Bootstrap::Policy => learner.bootstrap_action(),
            });

            writer.log_step(
                step_total,
                ep,
                log.td_error,
                log.critic_loss,
                log.actor_signal,
                r,
                &u_prev,
            )?;
            if rec.trace_every > 0 && step_total.is_multiple_of(rec.trace_every) {
                writer.trace_actor(step_total, &learner.actor_f64())?;
            }
            if rec.state_every > 0 {
                // the bin's peak: the finite TD of largest magnitude since the last bin ended
                let m = log.td_error.abs();
                if m.is_finite() && peak.as_ref().is_none_or(|p| m > p.0) {
                    peak = Some((m, step_total, x_prev.clone(), log.td_error));
                }
                if step_total.is_multiple_of(rec.state_every) {
                    writer.trace_state(step_total, &x_prev, log.td_error)?;
                    if let Some((_, s, x, td)) = peak.take() {
                        writer.trace_peak(s, &x, td)?;
                    }
                }
            }
            episode.states.extend_from_slice(&x_prev);
            episode.actions.extend_from_slice(&u_prev);
            // the cost the critic trained on (eq. 4.8), so the batch's targets are its targets
            episode.costs.push(r / a.cost_divisor);
            episode.next_states.extend_from_slice(&x);
            episode.dones.push(if failed { 1.0 } else { 0.0 });

            // The TD error every step; the weights (a full scan of both nets) every 64 steps and
            // before every episode-end snapshot, so snapshots stay finite.
            let scan = failed || t == plant.max_steps() as u64 || step_total.is_multiple_of(64);
            let (critic_ok, actor_ok) = if scan {
                learner.finite_below(a.divergence_threshold)
            } else {
                (true, true)
            };
            let bad = if !log.td_error.is_finite() {
                Some("TD error is not finite")
            } else if !critic_ok {
                Some("critic weights are non-finite or exploded")
            } else if !actor_ok {
                Some("actor weights are non-finite or exploded")
            } else {
                None
            };
            if let Some(reason) = bad {
                writer.mark_diverged(step_total, reason);
                diverged = true;
                break 'episodes;
            }
            if failed {
                break;
            }
        }
        episodes_run = ep;
        writer.log_episode(ep, t, ep_return, failed, critic_lr_ep)?;
        last_snapshot = (learner.critic_weights(), learner.actor_weights());
        snapshot(&mut writer, step_total, ep, &last_snapshot)?;
        let mut batch = learner.reference(&episode, a.gamma, n, m);
        batch.episode = Some(ep);
        if cfg.record.reference_episodes.contains(&ep) {
            writer.reference(&format!("episode-{ep}"), &batch)?;
        }
        // "final" is always the last completed episode, so a killed run stays analysable
        writer.set_final(batch);
        writer.checkpoint_soon()?;
        critic_lr0 = (critic_lr0 * a.critic_lr_growth).min(critic_lr_max);
        progress(Progress {
            done: ep,
            total: a.episodes,
            unit: "episodes",
            message: format!("{t} steps{}", if failed { ", failed" } else { "" }),
        });
    }
    let interrupted = !diverged && episodes_run < a.episodes;
    // the last, partial bin
    if let Some((_, s, x, td)) = peak.take() {
        writer.trace_peak(s, &x, td)?;
    }
    let manifest = writer.finish(interrupted)?;
    // a diverged run's result is its last finite snapshot
    let (critic_w, actor_w) = if diverged {
        last_snapshot
    } else {
        (learner.critic_weights(), learner.actor_weights())
    };
    Ok(Outcome {
        manifest,
        critic: critic_w,
        actor: actor_w,
        total_steps: step_total,
        episodes_run,
        wall_seconds: started.elapsed().as_secs_f64(),
    })
}

/// One snapshot row: (critic, actor) weights.
fn snapshot(
    writer: &mut RunWriter,
    step: u64,
    episode: u64,
    (critic, actor): &(Vec<f64>, Vec<f64>),
) -> Result<(), RunError> {
    writer.snapshot(step, episode, &[("critic", critic), ("actor", actor)])
}
