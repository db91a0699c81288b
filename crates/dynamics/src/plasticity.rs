//! Plasticity and representation metrics at every snapshot (issue 13, part 4), on one
//! reference batch (the critic on its states and actions, the actor on its states):
//!
//! - the τ-dormant ratio (Sokar et al., ICML 2023): neuron i of hidden layer ℓ scores
//!   s_i = E_x|h_i(x)| / ((1/H_ℓ) Σ_k E_x|h_k(x)|) and is dormant when s_i ≤ τ; the ratio is
//!   the dormant share of all hidden neurons;
//! - the effective rank srank_δ of the penultimate features Φ [B, d] (Kumar et al., ICLR 2021):
//!   the least k with Σ_{i≤k} σ_i ≥ (1 − δ) Σ_i σ_i, σ the singular values of Φ;
//! - each layer's weight norm ‖W_ℓ‖_F, and the drift ‖w − w₀‖ / ‖w₀‖ from the first snapshot
//!   (the initialisation, in rlscape's runs).

use crate::DynamicsError;
use nn::{MlpSpec, Workspace};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Dormant and total hidden neurons of `spec` at weights `w` over the inputs `x` ([batch, in]).
pub fn dormant(spec: &MlpSpec, w: &[f64], x: &[f64], batch: usize, tau: f64) -> (usize, usize) {
    let mut ws = Workspace::default();
    spec.forward(w, x, batch, &mut ws);
    dormant_in(spec, &ws, batch, tau)
}

/// [`dormant`] of the forward pass `ws` holds.
fn dormant_in(spec: &MlpSpec, ws: &Workspace<f64>, batch: usize, tau: f64) -> (usize, usize) {
    let hidden = spec.layers.len().saturating_sub(2);
    let (mut dormant, mut total) = (0, 0);
    for l in 0..hidden {
        let width = spec.layers[l + 1];
        let h = ws.layer(l);
        // E_x |h_i| for each neuron, summed in index order
        let mut mean_abs = vec![0.0; width];
        for row in h.chunks_exact(width) {
            for (m, v) in mean_abs.iter_mut().zip(row) {
                *m += v.abs();
            }
        }
        mean_abs.iter_mut().for_each(|m| *m /= batch as f64);
        let layer_mean = mean_abs.iter().sum::<f64>() / width as f64;
        // a layer silent on the whole batch is all dormant
        dormant += mean_abs
            .iter()
            .filter(|&&m| layer_mean.is_nan() || layer_mean <= 0.0 || m / layer_mean <= tau)
            .count();
        total += width;
    }
    (dormant, total)
}

/// srank_δ of the matrix `phi` [rows, cols] row-major: the least k whose k largest singular
/// values hold at least 1 − δ of their sum (0 for a zero matrix).
pub fn srank(phi: &[f64], rows: usize, cols: usize, delta: f64) -> usize {
    // σ² are the eigenvalues of ΦᵀΦ
    let mut g = vec![0.0; cols * cols];
    for r in phi.chunks_exact(cols).take(rows) {
        for i in 0..cols {
            for j in 0..cols {
                g[i * cols + j] += r[i] * r[j];
            }
        }
    }
    let (l, _) = if cols > 32 {
        landscape::linalg::tridiagonal_eigen(&g, cols)
    } else {
        landscape::linalg::symmetric_eigen(&g, cols)
    };
    let mut s: Vec<f64> = l.iter().map(|v| v.max(0.0).sqrt()).collect();
    s.sort_by(|a, b| b.total_cmp(a));
    let total: f64 = s.iter().sum();
    if total.is_nan() || total <= 0.0 {
        return 0;
    }
    let mut acc = 0.0;
    for (k, v) in s.iter().enumerate() {
        acc += v;
        if acc >= (1.0 - delta) * total {
            return k + 1;
        }
    }
    s.len()
}

/// ‖W_ℓ‖_F of each layer's weight matrix (biases apart).
pub fn layer_norms(spec: &MlpSpec, w: &[f64]) -> Vec<f64> {
    spec.layer_ranges()
        .iter()
        .map(|l| {
            w[l.weight.clone()]
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

/// One network's metrics at one snapshot.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct NetMetrics {
    pub dormant_ratio: f64,
    pub srank: usize,
    pub layer_norms: Vec<f64>,
    pub drift: f64,
}

/// The metrics of every snapshot.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Plasticity {
    pub reference: String,
    pub batch_size: usize,
    pub tau: f64,
    pub delta: f64,
    pub snapshot_episodes: Vec<u64>,
    pub snapshot_steps: Vec<u64>,
    pub critic: Vec<NetMetrics>,
    pub actor: Vec<NetMetrics>,
    /// the critic match loss's curvature at the snapshots it was computed for (issue 13,
    /// part 1): the top and bottom eigenvalue by Lanczos, their ratio, Hutchinson's trace
    pub critic_curvature: Vec<Option<landscape::hessian::Curvature>>,
    /// curvature at every this many snapshots (and the last)
    pub curvature_every: usize,
}

fn metrics(
    spec: &MlpSpec,
    w: &[f64],
    w0: &[f64],
    x: &[f64],
    batch: usize,
    tau: f64,
    delta: f64,
) -> NetMetrics {
    // one forward pass serves the dormant count and the penultimate features
    let mut ws = Workspace::default();
    spec.forward(w, x, batch, &mut ws);
    let (d, total) = dormant_in(spec, &ws, batch, tau);
    let pen = spec.layers.len().saturating_sub(2);
    let srank = if pen == 0 {
        0
    } else {
        let width = spec.layers[pen];
        srank(ws.layer(pen - 1), batch, width, delta)
    };
    let diff: f64 = w
        .iter()
        .zip(w0)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    let n0: f64 = w0.iter().map(|v| v * v).sum::<f64>().sqrt();
    NetMetrics {
        dormant_ratio: if total == 0 {
            0.0
        } else {
            d as f64 / total as f64
        },
        srank,
        layer_norms: layer_norms(spec, w),
        drift: if n0 > 0.0 { diff / n0 } else { f64::NAN },
    }
}

/// The metrics of `run`'s critic and actor at every snapshot, on reference batch `label`.
pub fn plasticity(
    run: &run::Run,
    label: &str,
    tau: f64,
    delta: f64,
    curvature_every: Option<usize>,
) -> Result<Plasticity, DynamicsError> {
    plasticity_with(run, label, tau, delta, curvature_every, &|| {})
}

/// [`plasticity`], with `tick` called twice per snapshot: once its metrics are done, and once
/// its curvature is (or is skipped), for a progress bar of 2 × the snapshots.
pub fn plasticity_with(
    run: &run::Run,
    label: &str,
    tau: f64,
    delta: f64,
    curvature_every: Option<usize>,
    tick: &(dyn Fn() + Sync),
) -> Result<Plasticity, DynamicsError> {
    if !(tau.is_finite() && (0.0..1.0).contains(&tau)) {
        return Err(DynamicsError(format!(
            "--tau {tau}: give a threshold in [0, 1) (0.025 by default)"
        )));
    }
    if !(delta.is_finite() && delta > 0.0 && delta < 1.0) {
        return Err(DynamicsError(format!(
            "--delta {delta}: give a share in (0, 1) (0.01 by default)"
        )));
    }
    let b = run.reference(label)?;
    let k = b.len();
    let a = run.analysis();
    // the critic's inputs as its loss reads them: concat(state, action), or the state alone
    let sa = landscape::critic::match_data(a, &b, label)?.inputs;
    let (cs, as_) = (&a.networks.critic.mlp, &a.networks.actor.mlp);
    // the actor's MLP part (a Gaussian head's log-stds are no unit's)
    let actor = |r: usize| a.networks.actor.mlp_params(run.actor.row(r));
    let rows = run.critic.rows;
    let both: Vec<(NetMetrics, NetMetrics)> = (0..rows)
        .into_par_iter()
        .map(|r| {
            let m = (
                metrics(cs, run.critic.row(r), run.critic.row(0), &sa, k, tau, delta),
                metrics(as_, actor(r), actor(0), &b.states, k, tau, delta),
            );
            tick();
            m
        })
        .collect();
    let (critic, actor) = both.into_iter().unzip();
    // every snapshot for a small critic; at least 10 for a large one (SAC's 2×256)
    let every = curvature_every.unwrap_or(if cs.n_params() <= 20_000 {
        1
    } else {
        rows.div_ceil(10).max(1)
    });
    let critic_curvature = (0..rows)
        .into_par_iter()
        .map(|r| {
            let c = (every > 0 && (r % every == 0 || r + 1 == rows))
                .then(|| landscape::hessian::match_curvature(run, label, r))
                .transpose();
            tick();
            c
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Plasticity {
        critic_curvature,
        curvature_every: every,
        reference: label.into(),
        batch_size: k,
        tau,
        delta,
        snapshot_episodes: run.episode.clone(),
        snapshot_steps: run.step.clone(),
        critic,
        actor,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nn::Activation;

    fn relu(layers: Vec<usize>) -> MlpSpec {
        MlpSpec {
            layers,
            hidden_activation: Activation::Relu,
            output_activation: Activation::Identity,
            output_scale: 1.0,
        }
    }

    #[test]
    fn dormant_neurons_are_those_that_never_fire_or_barely_do() {
        // 2 inputs → 4 hidden → 1. Neuron 0 copies x₀, neuron 1 copies x₁ (both |·| mean 1 on
        // the batch), neuron 2 has bias −100 (dead), neuron 3 is x₀/100 (score 0.01/0.5025).
        let spec = relu(vec![2, 4, 1]);
        #[rustfmt::skip]
        let w = vec![
            1.0, 0.0,   0.0, 1.0,   0.0, 0.0,   0.01, 0.0, // W₁ [4, 2]
            0.0, 0.0, -100.0, 0.0,                          // b₁
            1.0, 1.0, 1.0, 1.0,                              // W₂
            0.0,                                             // b₂
        ];
        let x = vec![1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        // layer mean of E|h| = (1 + 1 + 0 + 0.01) / 4 = 0.5025
        assert_eq!(
            dormant(&spec, &w, &x, 3, 0.0),
            (1, 4),
            "τ = 0: the dead one only"
        );
        assert_eq!(
            dormant(&spec, &w, &x, 3, 0.025),
            (2, 4),
            "0.01 / 0.5025 ≈ 0.0199 ≤ 0.025"
        );
        assert_eq!(dormant(&spec, &w, &x, 3, 0.01), (1, 4), "0.0199 > 0.01");
    }

    #[test]
    fn srank_counts_the_singular_values_that_hold_the_mass() {
        // Φ = diag(10, 5, 1, 0.04) (4 × 4): sums 16.04; 99 % is 15.8796
        let mut phi = vec![0.0; 16];
        for (i, s) in [10.0, 5.0, 1.0, 0.04].iter().enumerate() {
            phi[i * 4 + i] = *s;
        }
        assert_eq!(srank(&phi, 4, 4, 0.01), 3, "10 + 5 + 1 = 16 ≥ 15.88");
        assert_eq!(srank(&phi, 4, 4, 0.1), 2, "15 ≥ 14.44");
        assert_eq!(srank(&phi, 4, 4, 0.5), 1, "10 ≥ 8.02");
        // rotated rows keep the singular values
        let (c, s) = (0.6f64, 0.8f64);
        let rot = [
            c, -s, 0.0, 0.0, s, c, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ];
        let mut q = vec![0.0; 16];
        for i in 0..4 {
            for j in 0..4 {
                q[i * 4 + j] = (0..4).map(|k| rot[i * 4 + k] * phi[k * 4 + j]).sum();
            }
        }
        assert_eq!(srank(&q, 4, 4, 0.01), 3);
        assert_eq!(srank(&[0.0; 8], 2, 4, 0.01), 0);
    }

    #[test]
    fn norms_and_drift_are_those_of_the_vectors() {
        let spec = relu(vec![2, 2, 1]);
        let w0 = vec![3.0, 4.0, 0.0, 0.0, 9.0, 9.0, 2.0, 0.0, 5.0];
        assert_eq!(layer_norms(&spec, &w0), [5.0, 2.0]);
        let mut w = w0.clone();
        w[0] += 1.0;
        let x = vec![1.0, 1.0];
        let m = metrics(&spec, &w, &w0, &x, 1, 0.0, 0.01);
        let n0 = w0.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert_eq!(m.drift, 1.0 / n0);
    }
}
