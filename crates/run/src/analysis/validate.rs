//! [`Analysis::validate`]: every field of the analysis section against every other, each error
//! one line naming the field and what to do.

use super::*;

impl Analysis {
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
        // a discrete space: one component, the index
        if let Some(k) = a.discrete {
            if k < 2 || m != 1 || a.low[0] != 0.0 || a.high[0] != (k - 1) as f64 {
                return e(
                    "action.discrete",
                    format!("{k} actions need k ≥ 2 and one component with low 0, high k − 1 (low {:?}, high {:?})", a.low, a.high),
                );
            }
            if a.scale[0] != 1.0 || a.offset[0] != 0.0 {
                return e(
                    "action.scale",
                    "a discrete action takes scale 1 and offset 0".into(),
                );
            }
        }
        let discrete = |path: &str, what: &str| -> Result<usize, String> {
            a.discrete.ok_or_else(|| {
                format!(
                    "analysis.{path}: {what} needs a discrete action space (action.discrete = k)"
                )
            })
        };
        if let Some(v) = self.critic_loss.value_clip {
            if !(v.range.is_finite() && v.range > 0.0) {
                return e(
                    "critic_loss.value_clip.range",
                    format!("{} must be a positive number", v.range),
                );
            }
            if self.critic_loss.targets != Targets::Returns {
                return e(
                    "critic_loss.value_clip",
                    "clips the value against a rollout's old values: it needs targets = \"returns\"".into(),
                );
            }
        }
        if self.critic_loss.targets == Targets::Returns && self.critic_loss.of != CriticOf::V {
            return e(
                "critic_loss.targets",
                "\"returns\" are a value function's targets: they need of = \"v\"".into(),
            );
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
        let (inputs, outputs, what) = match self.critic_loss.of {
            CriticOf::Q => (
                n + m,
                1,
                format!("concat(state, action) = {} inputs to 1 value", n + m),
            ),
            CriticOf::V => (
                n,
                1,
                format!("the {n} state inputs to 1 value (critic_loss.of = \"v\")"),
            ),
            CriticOf::QDiscrete => {
                let k = discrete("critic_loss.of", "\"q-discrete\"")?;
                (n, k, format!("the {n} state inputs to {k} action values (critic_loss.of = \"q-discrete\")"))
            }
        };
        if c.mlp.n_inputs() != inputs || c.mlp.n_outputs() != outputs {
            return e(
                "networks.critic.layers",
                format!("{:?} must map {what}", c.mlp.layers),
            );
        }
        let p = &self.networks.actor;
        check_net("networks.actor", p)?;
        let outs = match p.head {
            Head::SquashedGaussian { .. } => 2 * m,
            Head::Categorical | Head::Greedy => {
                discrete("networks.actor.head", head_name(&p.head))?
            }
            _ => m,
        };
        if matches!(p.head, Head::Gaussian { .. }) && a.discrete.is_some() {
            return e(
                "networks.actor.head",
                "a gaussian head acts in a continuous space; a discrete one takes kind = \"categorical\"".into(),
            );
        }
        if p.mlp.n_inputs() != n || p.mlp.n_outputs() != outs {
            return e(
                "networks.actor.layers",
                format!(
                    "{:?} must map {n} state inputs to {outs} outputs ({} head, {} actions)",
                    p.mlp.layers,
                    head_name(&p.head),
                    a.discrete.unwrap_or(m)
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
        let q_critic = |path: &str| {
            if cl.of == CriticOf::Q {
                Ok(())
            } else {
                e(path, "differentiates a critic of concat(state, action): it needs critic_loss.of = \"q\"".into())
            }
        };
        match &self.actor_loss {
            ActorLoss::CriticValue { critic, sign, .. } => {
                need("actor_loss.critic", *critic, Some(NetKind::Critic))?;
                q_critic("actor_loss.kind")?;
                if *sign != 1.0 && *sign != -1.0 {
                    return e(
                        "actor_loss.sign",
                        format!("{sign}: use 1 for a cost critic, −1 for a reward critic"),
                    );
                }
                if !matches!(p.head, Head::Linear | Head::Tanh) {
                    return e(
                        "actor_loss.kind",
                        format!("critic-value needs a deterministic actor (linear or tanh head); a {} actor takes kind = \"{}\"", head_name(&p.head), match p.head {
                            Head::SquashedGaussian { .. } => "soft",
                            Head::Greedy => "none",
                            _ => "clipped-surrogate\" or \"policy-gradient",
                        }),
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
                q_critic("actor_loss.kind")?;
            }
            ActorLoss::ClippedSurrogate {
                clip_range,
                ent_coef,
                ..
            } => {
                if !(clip_range.is_finite() && *clip_range > 0.0) {
                    return e(
                        "actor_loss.clip_range",
                        format!("{clip_range} must be a positive number"),
                    );
                }
                policy_head("actor_loss.kind", p, "clipped-surrogate")?;
                finite("actor_loss.ent_coef", *ent_coef)?;
            }
            ActorLoss::PolicyGradient { ent_coef, .. } => {
                policy_head("actor_loss.kind", p, "policy-gradient")?;
                finite("actor_loss.ent_coef", *ent_coef)?;
            }
            ActorLoss::None => {}
        }
        if matches!(p.head, Head::Greedy) && self.actor_loss != ActorLoss::None {
            return e(
                "actor_loss.kind",
                "a greedy actor (DQN's) has no loss of its own: kind = \"none\"".into(),
            );
        }
        Ok(())
    }
}

fn head_name(h: &Head) -> &'static str {
    match h {
        Head::Linear => "linear",
        Head::Tanh => "tanh",
        Head::SquashedGaussian { .. } => "squashed-gaussian",
        Head::Gaussian { .. } => "gaussian",
        Head::Categorical => "categorical",
        Head::Greedy => "greedy",
    }
}

/// An on-policy loss's actor: a distribution whose log-probability it reads.
fn policy_head(path: &str, net: &Net, kind: &str) -> Result<(), String> {
    match net.head {
        Head::Gaussian { .. } | Head::Categorical => Ok(()),
        _ => Err(format!(
            "analysis.{path}: {kind} needs a stochastic policy (a gaussian or categorical actor head); this actor's head is {}",
            head_name(&net.head)
        )),
    }
}

fn finite(path: &str, v: f64) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("analysis.{path}: {v} must be a finite number"))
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
        _ => (Identity, "identity"),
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
