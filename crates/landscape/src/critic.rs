//! The critic match loss as a run's analysis section defines it (eq. 2.9 / 4.3 and their
//! on-policy and DQN counterparts): the network's inputs for each sample of a reference batch,
//! the frozen targets, and the per-sample penalty of the critic's output. The landscape
//! ([`crate::grid::MatchLoss`]) and the Hessian ([`crate::hvp::MatchHessian`]) read the same
//! [`MatchData`], so the loss they draw and the loss they differentiate are one.

use crate::LandscapeError;
use run::{Analysis, CriticOf, Form, ReferenceBatch, Targets, ValueClip};

/// How one sample's critic output y_b becomes its share of the loss: the output read (the
/// batch's action of Q(s, ·) for DQN), PPO's value clipping against the rollout's old value,
/// then the penalty ρ of the residual. L = coefficient · (1/B) Σ_b ρ_b(y_b) per critic.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Penalty {
    pub form: Form,
    /// Q(s, ·): the outputs per sample and the one each sample reads (its action's index);
    /// `None`: the one output
    pub select: Option<(usize, Vec<usize>)>,
    /// PPO's clipped value v_c = v_old + clip(y − v_old, ±range), with the old values [B]
    pub clip: Option<(ValueClip, Vec<f64>)>,
}

impl Penalty {
    /// Outputs per sample of the critic.
    pub fn outputs(&self) -> usize {
        self.select.as_ref().map_or(1, |s| s.0)
    }

    /// Where sample `b`'s output is in the network's [B, outputs] output.
    #[inline]
    pub fn at(&self, b: usize) -> usize {
        match &self.select {
            None => b,
            Some((k, idx)) => b * k + idx[b],
        }
    }

    /// ρ(d) of the form.
    #[inline]
    fn rho(&self, d: f64) -> f64 {
        match self.form {
            Form::Squared => d * d,
            // PyTorch's smooth_l1_loss, β = 1 (SB3's DQN)
            Form::Huber if d.abs() < 1.0 => 0.5 * d * d,
            Form::Huber => d.abs() - 0.5,
        }
    }

    /// (ρ′(d), ρ″(d)).
    #[inline]
    fn rho_derivatives(&self, d: f64) -> (f64, f64) {
        match self.form {
            Form::Squared => (2.0 * d, 2.0),
            Form::Huber if d.abs() < 1.0 => (d, 1.0),
            Form::Huber => (d.signum(), 0.0),
        }
    }

    /// The clipped prediction and whether the clip holds it (its derivative in y is then 0).
    #[inline]
    fn clipped(range: f64, old: f64, y: f64) -> (f64, bool) {
        let d = y - old;
        // torch.clamp passes the gradient on the closed interval
        (old + d.clamp(-range, range), d.abs() > range)
    }

    /// Sample `b`'s share before the mean: ρ(y − t), or with PPO's value clipping ρ(v_c − t)
    /// (SB3) or max(ρ(y − t), ρ(v_c − t)) (CleanRL's pessimistic form).
    #[inline]
    pub fn value(&self, b: usize, y: f64, t: f64) -> f64 {
        let Some((c, old)) = &self.clip else {
            return self.rho(y - t);
        };
        let (vc, _) = Self::clipped(c.range, old[b], y);
        let clipped = self.rho(vc - t);
        if c.pessimistic {
            self.rho(y - t).max(clipped)
        } else {
            clipped
        }
    }

    /// (∂/∂y, ∂²/∂y²) of [`Self::value`] at y: piecewise, as autograd takes it.
    pub fn derivatives(&self, b: usize, y: f64, t: f64) -> (f64, f64) {
        let Some((c, old)) = &self.clip else {
            return self.rho_derivatives(y - t);
        };
        let (vc, held) = Self::clipped(c.range, old[b], y);
        let clipped = if held {
            (0.0, 0.0)
        } else {
            self.rho_derivatives(vc - t)
        };
        // torch.max of equals sends the gradient to either; the unclipped one here
        if c.pessimistic && self.rho(y - t) >= self.rho(vc - t) {
            self.rho_derivatives(y - t)
        } else {
            clipped
        }
    }
}

/// A reference batch as the match loss reads it.
pub struct MatchData {
    /// [B, critic inputs]: concat(state, action) for Q(s, a), the state for V(s) and Q(s, ·)
    pub inputs: Vec<f64>,
    /// [B]: the frozen TD targets, or a rollout's returns
    pub targets: Vec<f64>,
    pub penalty: Penalty,
}

/// The match loss's data from reference batch `label` (`batch`), as the analysis section `a`
/// says.
pub fn match_data(
    a: &Analysis,
    batch: &ReferenceBatch,
    label: &str,
) -> Result<MatchData, LandscapeError> {
    let cl = &a.critic_loss;
    let m = batch.action_dim;
    let rollout = || {
        batch.rollout.as_ref().ok_or_else(|| {
            LandscapeError(format!(
                "reference batch `{label}` is not a rollout buffer (it has no advantages, returns, old values); analysis.critic_loss needs one"
            ))
        })
    };
    let targets = match cl.targets {
        Targets::TdTargets => batch.td_targets.clone(),
        Targets::Returns => rollout()?.returns.clone(),
    };
    let clip = match cl.value_clip {
        Some(c) => Some((c, rollout()?.old_values.clone())),
        None => None,
    };
    let (inputs, select) = match cl.of {
        CriticOf::Q => (
            crate::hvp::joined(&batch.states, &batch.actions, batch.len()),
            None,
        ),
        CriticOf::V => (batch.states.clone(), None),
        CriticOf::QDiscrete => {
            let k = a.action.discrete.unwrap_or(0);
            let idx = batch
                .actions
                .iter()
                .enumerate()
                .map(|(b, &u)| {
                    if u >= 0.0 && u.fract() == 0.0 && (u as usize) < k && m == 1 {
                        Ok(u as usize)
                    } else {
                        Err(LandscapeError(format!(
                            "reference batch `{label}`: action {u} of sample {b} is not an index 0..{k} of the discrete action space"
                        )))
                    }
                })
                .collect::<Result<Vec<_>, _>>()?;
            (batch.states.clone(), Some((k, idx)))
        }
    };
    Ok(MatchData {
        inputs,
        targets,
        penalty: Penalty {
            form: cl.form,
            select,
            clip,
        },
    })
}
