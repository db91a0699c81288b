//! The final policy's evaluation rollout (no exploration noise), the system performance index
//! J̃_H (eq. 2.14–2.16) and the control outcome.

use nn::Workspace;
use plants::Plant;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default)]
pub struct Rollout {
    pub dt: f64,
    /// [steps + 1] rows of the state, starting at the initial state
    pub states: Vec<Vec<f64>>,
    /// [steps] actor outputs applied
    pub actions: Vec<Vec<f64>>,
    /// [steps] training stage costs (with the failure penalty at a failure)
    pub costs: Vec<f64>,
    /// [steps] normalised costs in [0, 1]
    pub normalised_costs: Vec<f64>,
    /// step (1-based) at which the plant failed
    pub failed_at: Option<usize>,
}

/// A run's deterministic policy as its analysis section describes it: the actor's action in
/// its own units by its head (the output itself, a Gaussian's mean, tanh of a squashed one's,
/// or the argmax of a categorical's logits and of a greedy Q-network's values), then
/// the action space's scale and offset to the plant's units.
#[derive(Clone, Copy, Debug)]
pub struct Policy<'a> {
    pub actor: &'a run::Net,
    pub action: &'a run::ActionSpace,
}

impl<'a> Policy<'a> {
    pub fn of(a: &'a run::Analysis) -> Self {
        Policy {
            actor: &a.networks.actor,
            action: &a.action,
        }
    }

    /// The plant's action at state `x` for actor weights `w`.
    pub fn act(&self, w: &[f64], x: &[f64], ws: &mut Workspace<f64>) -> Vec<f64> {
        self.act_in(w, x, ws)
    }

    /// [`Self::act`] with the network in precision T (a run trained in f32 acts in f32): `w`
    /// the whole snapshot row in T, `x` one state in T.
    pub fn act_in<T: nn::Scalar>(&self, w: &[T], x: &[T], ws: &mut Workspace<T>) -> Vec<f64> {
        let p = self.actor.mlp.n_params();
        let y: Vec<f64> = self
            .actor
            .mlp
            .forward(&w[..p], x, 1, ws)
            .iter()
            .map(|v| nn::Scalar::to_f64(*v))
            .collect();
        let m = self.action.dim();
        let a: Vec<f64> = match self.actor.head {
            run::Head::Linear | run::Head::Tanh | run::Head::Gaussian { squash: false } => y,
            run::Head::SquashedGaussian { .. } => y[..m].iter().map(|mu| mu.tanh()).collect(),
            run::Head::Gaussian { squash: true } => y.iter().map(|mu| mu.tanh()).collect(),
            // the index of the largest logit or action value (the first of equals, as argmax)
            run::Head::Categorical | run::Head::Greedy => {
                let best = y
                    .iter()
                    .enumerate()
                    .fold(0, |b, (i, v)| if *v > y[b] { i } else { b });
                vec![best as f64]
            }
        };
        self.action.apply(&a)
    }
}

/// Roll the deterministic `policy` (actor weights `w`) out from the plant's initial state for
/// up to `horizon` steps, stopping at a failure.
pub fn rollout(plant: &Plant, policy: Policy, w: &[f64], horizon: usize) -> Rollout {
    let x0 = plant.initial_state();
    rollout_from(plant, policy, w, &x0, horizon, &mut Workspace::default())
}

/// [`rollout`] from the state `x0`, with `ws` as the actor's room.
pub fn rollout_from(
    plant: &Plant,
    policy: Policy,
    w: &[f64],
    x0: &[f64],
    horizon: usize,
    ws: &mut Workspace<f64>,
) -> Rollout {
    let mut x = x0.to_vec();
    let mut r = Rollout {
        dt: plant.dt(),
        states: vec![x.clone()],
        ..Default::default()
    };
    for t in 1..=horizon {
        let u = policy.act(w, &x, ws);
        if u.iter().any(|v| !v.is_finite()) {
            // a non-finite actor cannot act: count it as a failure here
            r.failed_at = Some(t);
            break;
        }
        let o = plant.step(&mut x, &u);
        r.actions.push(u);
        r.costs.push(o.cost);
        r.normalised_costs.push(o.normalised_cost);
        r.states.push(x.clone());
        if o.failed {
            r.failed_at = Some(t);
            break;
        }
    }
    r
}

/// What the evaluation rollout says of a policy (SPEC §6): J̃_H over one training episode's
/// length and the control outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub j_tilde_h: f64,
    pub outcome: Outcome,
    /// H_eval: the plant's episode length in steps
    pub horizon: usize,
    pub gamma: f64,
    /// step (1-based) at which the plant failed
    pub failed_at: Option<usize>,
}

/// Bytes a rollout holds for each step: the state and the action as vectors of their own (a
/// dozen values and two allocations' overhead each), the cost and the normalised cost.
pub const ROLLOUT_BYTES_PER_STEP: f64 = 256.0;

/// Roll `policy` (actor weights `w`) out over one episode of `plant` without exploration, and
/// evaluate it: J̃_H with discount `gamma` (eq. 2.14–2.16) and the outcome.
pub fn evaluate(plant: &Plant, policy: Policy, w: &[f64], gamma: f64) -> (Rollout, Evaluation) {
    let horizon = plant.max_steps();
    let roll = rollout(plant, policy, w, horizon);
    let e = Evaluation {
        j_tilde_h: performance_index(&roll, gamma, horizon),
        outcome: outcome(plant, &roll),
        horizon,
        gamma,
        failed_at: roll.failed_at,
    };
    (roll, e)
}

/// eq. 2.14–2.16: Σ γᵗ c_t over H steps, c = 1 from a failure to the horizon, divided by Σ γᵗ.
pub fn performance_index(r: &Rollout, gamma: f64, horizon: usize) -> f64 {
    let (mut num, mut den, mut g) = (0.0, 0.0, 1.0);
    for t in 0..horizon {
        let c = if r.failed_at.is_some_and(|f| t + 1 >= f) {
            1.0
        } else {
            r.normalised_costs.get(t).copied().unwrap_or(1.0)
        };
        num += g * c;
        den += g;
        g *= gamma;
    }
    num / den
}

/// Control outcome of the evaluation rollout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// cart-pole: no failure over the horizon
    Balanced,
    /// spacecraft: no failure, and the last 10 % of the horizon stays below 1 % of the failure
    /// boundary's normalised cost
    Stabilised,
    /// spacecraft: no failure, but not settled
    NotSettled,
    /// the plant failed (state limit, pole fell, cart left the track)
    Failed,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Balanced => "balanced",
            Outcome::Stabilised => "stabilised",
            Outcome::NotSettled => "not-settled",
            Outcome::Failed => "failed",
        }
    }
    pub fn is_success(self) -> bool {
        matches!(self, Outcome::Balanced | Outcome::Stabilised)
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

pub fn outcome(plant: &Plant, r: &Rollout) -> Outcome {
    if r.failed_at.is_some() {
        return Outcome::Failed;
    }
    match plant.goal() {
        plants::Goal::Balance => Outcome::Balanced,
        plants::Goal::Settle => {
            let n = r.normalised_costs.len();
            let tail = &r.normalised_costs[n - n.div_ceil(10)..];
            if tail.iter().all(|c| *c < 0.01) {
                Outcome::Stabilised
            } else {
                Outcome::NotSettled
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn performance_index_matches_eq_2_16_by_hand() {
        // 3-step horizon, γ = 0.5: costs 0.2, then failure at step 2 → 1, 1.
        let r = Rollout {
            normalised_costs: vec![0.2, 1.0],
            failed_at: Some(2),
            ..Default::default()
        };
        let j = performance_index(&r, 0.5, 3);
        assert!((j - (0.2 + 0.5 + 0.25) / 1.75).abs() < 1e-15);
        let ok = Rollout {
            normalised_costs: vec![0.0; 3],
            ..Default::default()
        };
        assert_eq!(performance_index(&ok, 0.9, 3), 0.0);
    }
}
