//! ADHDP's updates checked against the thesis's equations written out by hand (eq. 2.3,
//! A.1–A.15), independently of the nn crate's backpropagation, and its failure handling.

use agents::Config;
use std::sync::atomic::AtomicBool;

const BASE: &str = r#"
algorithm = "adhdp"
seed = 3
[plant]
preset = "cartpole-discrete"
initial_state = [0.02, -0.1, 0.05, 0.2]
[adhdp]
episodes = 1
gamma = 0.9
form = "thesis"
critic_hidden = [3]
actor_hidden = [2]
hidden_activation = "bipolar"
init = "uniform"
init_bound = 0.8
critic_lr = 0.05
actor_lr = 0.02
epochs = 1
"#;

fn train(text: &str, sets: &[&str]) -> (tempfile::TempDir, run::Run) {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = Config::from_toml(text, &sets).unwrap();
    let t = tempfile::tempdir().unwrap();
    let dir = t.path().join("run");
    let w = run::RunWriter::create(&dir, cfg.header()).unwrap();
    agents::train(&cfg, w, &AtomicBool::new(false), &mut |_| {}).unwrap();
    let r = run::Run::open(&dir).unwrap();
    (t, r)
}

/// Bipolar sigmoid p = (1 − e^{−q})/(1 + e^{−q}) (eq. A.2) and its derivative ½(1 − p²).
fn bip(q: f64) -> f64 {
    (1.0 - (-q).exp()) / (1.0 + (-q).exp())
}

/// J(x; w) for the critic [in, h, 1] in the flat layout (W1 [h, in], b1 [h], W2 [1, h], b2):
/// eq. A.1–A.3 with the bias. Returns J and the hidden outputs p.
fn critic(w: &[f64], x: &[f64], h: usize) -> (f64, Vec<f64>) {
    let n = x.len();
    let p: Vec<f64> = (0..h)
        .map(|i| bip((0..n).map(|j| w[i * n + j] * x[j]).sum::<f64>() + w[h * n + i]))
        .collect();
    let off = h * n + h;
    (
        p.iter()
            .enumerate()
            .map(|(i, pi)| w[off + i] * pi)
            .sum::<f64>()
            + w[off + h],
        p,
    )
}

/// w + step·∂J(x; w)/∂w for the critic of [`critic`] (eq. A.9–A.11 with the bias): one
/// gradient step on ½e² is `step` = l_c·e when J is the one the error is taken of.
fn along_dj_dw(w: &[f64], x: &[f64], h: usize, step: f64) -> Vec<f64> {
    let n = x.len();
    let (_, p) = critic(w, x, h);
    let off = h * n + h;
    let mut out = w.to_vec();
    for i in 0..h {
        let back = step * w[off + i] * 0.5 * (1.0 - p[i] * p[i]);
        for j in 0..n {
            out[i * n + j] += back * x[j];
        }
        out[h * n + i] += back;
        out[off + i] += step * p[i];
    }
    out[off + h] += step;
    out
}

/// u = tanh(v) with v from a bipolar hidden layer (eq. A.5–A.7; our actor's output is tanh).
fn actor(w: &[f64], x: &[f64], h: usize) -> (f64, Vec<f64>) {
    let n = x.len();
    let g: Vec<f64> = (0..h)
        .map(|i| bip((0..n).map(|j| w[i * n + j] * x[j]).sum::<f64>() + w[h * n + i]))
        .collect();
    let off = h * n + h;
    (
        (g.iter()
            .enumerate()
            .map(|(i, gi)| w[off + i] * gi)
            .sum::<f64>()
            + w[off + h])
            .tanh(),
        g,
    )
}

#[test]
fn one_step_matches_eq_a9_a11_and_a13_a15() {
    let (_t, r) = train(BASE, &["plant.max_steps=1"]);
    let plant = r.manifest.plant.as_ref().unwrap();
    let (wc0, wa0) = (r.critic.row(0).to_vec(), r.actor.row(0).to_vec());
    let (wc1, wa1) = (r.critic.row(1), r.actor.row(1));
    let (gamma, lc, la) = (0.9, 0.05, 0.02);
    let (hc, ha) = (3, 2);

    // t = 0 → 1: u(0) = π(x0), the plant moves, r(1) is its cost (0: balanced)
    let x0 = plant.initial_state();
    let (u0, _) = actor(&wa0, &x0, ha);
    let mut x1 = x0.clone();
    let o = plant.step(&mut x1, &[u0]);
    assert!(!o.failed);
    let (u1, _) = actor(&wa0, &x1, ha);
    let cat = |x: &[f64], u: f64| x.iter().copied().chain([u]).collect::<Vec<f64>>();
    let (j_prev, _) = critic(&wc0, &cat(&x0, u0), hc);
    let in1 = cat(&x1, u1);
    let (j1, p) = critic(&wc0, &in1, hc);
    let e = o.cost + gamma * j1 - j_prev; // eq. 2.3

    // eq. A.8–A.11: Δw = −l_c ∂E_c/∂w with ∂E_c/∂J(t) = γ e_c
    let n = in1.len();
    let mut wc = wc0.clone();
    let off = hc * n + hc;
    for i in 0..hc {
        let back = gamma * e * wc0[off + i] * 0.5 * (1.0 - p[i] * p[i]); // eq. A.11
        for j in 0..n {
            wc[i * n + j] -= lc * back * in1[j];
        }
        wc[hc * n + i] -= lc * back;
        wc[off + i] -= lc * gamma * e * p[i]; // eq. A.9
    }
    wc[off + hc] -= lc * gamma * e;
    for (k, (a, b)) in wc.iter().zip(wc1).enumerate() {
        assert!(
            (a - b).abs() < 1e-13,
            "critic param {k}: hand {a} vs trained {b}"
        );
    }

    // eq. A.12–A.15 with the updated critic: E_a = ½J², ∂E_a/∂w_a = J ∂J/∂u ∂u/∂w_a
    let (u, g) = actor(&wa0, &x1, ha);
    let (j, p) = critic(&wc, &cat(&x1, u), hc);
    let u_col = n - 1; // the critic's input from the action network (w_c,i,n+1 in eq. A.13)
    let dj_du: f64 = (0..hc)
        .map(|i| wc[off + i] * 0.5 * (1.0 - p[i] * p[i]) * wc[i * n + u_col])
        .sum();
    let du_dv = 1.0 - u * u;
    let m = x1.len();
    let aoff = ha * m + ha;
    let mut wa = wa0.clone();
    for i in 0..ha {
        let back = j * dj_du * du_dv * wa0[aoff + i] * 0.5 * (1.0 - g[i] * g[i]); // eq. A.15
        for k in 0..m {
            wa[i * m + k] -= la * back * x1[k];
        }
        wa[ha * m + i] -= la * back;
        wa[aoff + i] -= la * j * dj_du * du_dv * g[i]; // eq. A.13
    }
    wa[aoff + ha] -= la * j * dj_du * du_dv;
    for (k, (a, b)) in wa.iter().zip(wa1).enumerate() {
        assert!(
            (a - b).abs() < 1e-13,
            "actor param {k}: hand {a} vs trained {b}"
        );
    }
    // the logged TD error is e_c(1) and the actor signal ∂J/∂u of the first actor pass
    let s = &r.steps().unwrap()[0];
    assert!((s.td_error - e).abs() < 1e-14);
}

#[test]
fn semi_gradient_step_is_the_exact_gradient_of_half_e_squared_through_j_prev() {
    // One step: e = y − J(t−1) with y = r + γJ(x(1), u(1)) held fixed, and the critic moves by
    // Δw = −l_c ∂(½e²)/∂w = l_c e ∂J(t−1)/∂w (eq. A.9–A.11 with J(t−1) in J(t)'s place).
    let (_t, r) = train(
        BASE,
        &[
            "plant.max_steps=1",
            "adhdp.form=\"semi-gradient\"",
            "adhdp.actor_lr=1e-12",
        ],
    );
    let plant = r.manifest.plant.as_ref().unwrap();
    let (wc0, wa0) = (r.critic.row(0).to_vec(), r.actor.row(0).to_vec());
    let wc1 = r.critic.row(1).to_vec();
    let (gamma, lc, hc) = (0.9, 0.05, 3);
    let x0 = plant.initial_state();
    let (u0, _) = actor(&wa0, &x0, 2);
    let mut x1 = x0.clone();
    let o = plant.step(&mut x1, &[u0]);
    let (u1, _) = actor(&wa0, &x1, 2);
    let cat = |x: &[f64], u: f64| x.iter().copied().chain([u]).collect::<Vec<f64>>();
    let y = o.cost + gamma * critic(&wc0, &cat(&x1, u1), hc).0;
    let in0 = cat(&x0, u0);
    let e = y - critic(&wc0, &in0, hc).0;
    let wc = along_dj_dw(&wc0, &in0, hc, lc * e);
    for (k, (a, b)) in wc.iter().zip(&wc1).enumerate() {
        assert!(
            (a - b).abs() < 1e-13,
            "critic param {k}: hand {a} vs trained {b}"
        );
    }
    // the logged TD error is this e
    assert!((r.steps().unwrap()[0].td_error - e).abs() < 1e-14);
}

#[test]
fn failure_update_cost_trains_the_failed_state_toward_the_failure_cost() {
    // Start beyond nothing: a pole already at 11.9° falls within a step or two.
    let cfg = [
        "plant.initial_state=[0.2077, 1.5, 0.0, 0.0]",
        "adhdp.failure_update=\"cost\"",
        "adhdp.actor_lr=1e-12",
        "adhdp.critic_lr=0.5",
        "adhdp.epochs=1",
    ];
    let (_t, r) = train(BASE, &cfg);
    let ep = &r.episodes().unwrap()[0];
    assert!(ep.failed);
    let b = r.reference("final").unwrap();
    let last = b.len() - 1;
    assert_eq!(b.dones[last], 1.0);
    let xf: Vec<f64> = b.next_states[last * 4..]
        .iter()
        .copied()
        .chain([b.next_actions[last]])
        .collect();
    let cost = b.costs[last];
    assert_eq!(cost, 1.0, "cart-pole failure cost (Si & Wang convention)");
    // the pole falls in the first step, so snapshot 1 holds that one update, and it is exact:
    // e = c − J(x_f, u_f), Δw = −l_c ∂(½e²)/∂w = l_c e ∂J(x_f, u_f)/∂w
    assert_eq!(ep.steps, 1);
    let (wc0, wc1) = (r.critic.row(0), r.critic.row(1));
    let (hc, lc) = (3, 0.5);
    let e = cost - critic(wc0, &xf, hc).0;
    let wc = along_dj_dw(wc0, &xf, hc, lc * e);
    for (k, (a, b)) in wc.iter().zip(wc1).enumerate() {
        assert!(
            (a - b).abs() < 1e-13,
            "critic param {k}: hand {a} vs trained {b}"
        );
    }
    // the frozen target of the failure transition is the cost alone (no bootstrap)
    assert_eq!(b.td_targets[last], cost);
}

#[test]
fn failure_update_none_leaves_the_critic_untouched_at_a_failure() {
    let cfg = [
        "plant.initial_state=[0.2090, 3.0, 0.0, 0.0]",
        "adhdp.failure_update=\"none\"",
        "adhdp.critic_lr=0.5",
    ];
    let (_t, r) = train(BASE, &cfg);
    let ep = &r.episodes().unwrap()[0];
    assert!(ep.failed && ep.steps == 1, "{ep:?}");
    assert_eq!(r.critic.row(0), r.critic.row(1));
}

#[test]
fn exploding_weights_mark_the_run_diverged_and_keep_finite_snapshots() {
    let (_t, r) = train(
        BASE,
        &[
            "adhdp.episodes=5",
            "adhdp.critic_lr=1e9",
            "adhdp.epochs=5",
            "adhdp.divergence_threshold=1e3",
        ],
    );
    assert_eq!(r.manifest.status, run::Status::Diverged);
    let at = r.manifest.diverged_at_step.unwrap();
    assert!(at >= 1);
    // the blow-up shows first in the critic's weights or, between weight scans, in its TD error
    let why = r.manifest.divergence_reason.as_deref().unwrap();
    assert!(why.contains("critic") || why.contains("TD error"), "{why}");
    assert!(r.critic.data.iter().all(|v| v.is_finite()));
    assert!(r.steps().unwrap().iter().any(|s| s.step == at));
}

#[test]
fn reference_batches_hold_the_episode_and_targets_from_its_snapshot() {
    let (_t, r) = train(BASE, &["adhdp.episodes=4", "record.reference_episodes=[2]"]);
    let eps = r.episodes().unwrap();
    for (label, ep) in [("episode-2", 2u64), ("final", 4)] {
        let b = r.reference(label).unwrap();
        assert_eq!(
            b.len() as u64,
            eps[ep as usize - 1].steps,
            "{label}: one row per step"
        );
        let k = r.snapshot_of_episode(ep).unwrap();
        for i in 0..b.len() {
            let next: Vec<f64> = b.next_states[i * 4..(i + 1) * 4]
                .iter()
                .copied()
                .chain([b.next_actions[i]])
                .collect();
            let y = b.costs[i] + 0.9 * (1.0 - b.dones[i]) * critic(r.critic.row(k), &next, 3).0;
            assert!((b.td_targets[i] - y).abs() < 1e-12, "{label} row {i}");
            if i + 1 < b.len() {
                // consecutive transitions chain: x′_i = x_{i+1}, u′_i = u_{i+1}
                assert_eq!(
                    b.next_states[i * 4..(i + 1) * 4],
                    b.states[(i + 1) * 4..(i + 2) * 4]
                );
                assert_eq!(b.next_actions[i], b.actions[i + 1]);
            }
        }
    }
}

/// The trace's per-bin peaks: for every bin of `state_every` steps (the last one partial), the
/// step of the step log whose finite |TD| is largest in it, with that TD; the regular samples stay
/// every `state_every`-th step.
#[test]
fn trace_peaks_are_each_bins_largest_td() {
    let (_t, r) = train(BASE, &["adhdp.episodes=6", "record.state_every=7"]);
    let steps = r.steps().unwrap();
    let trace = r.trace().unwrap().expect("a trace");
    let last = steps.last().unwrap().step;
    let bins = last.div_ceil(7) as usize;
    assert_eq!(trace.peak_step.len(), bins);
    assert_eq!(trace.state_step.len(), (last / 7) as usize);
    assert!(trace.state_step.iter().all(|s| s % 7 == 0));
    for (b, (&s, &td)) in trace.peak_step.iter().zip(&trace.peak_td).enumerate() {
        let (lo, hi) = (7 * b as u64, 7 * (b as u64 + 1));
        // the first of the largest, as a running maximum finds it
        let best = steps
            .iter()
            .filter(|x| x.step > lo && x.step <= hi && x.td_error.is_finite())
            .fold(None::<&run::StepRow>, |m, x| match m {
                Some(m) if x.td_error.abs() <= m.td_error.abs() => Some(m),
                _ => Some(x),
            })
            .unwrap();
        assert_eq!((s, td), (best.step, best.td_error), "bin {b}");
    }
    // the peak of the whole run is in the trace (a sample every 7th step may miss it)
    let top = steps
        .iter()
        .map(|x| x.td_error.abs())
        .fold(0.0f64, f64::max);
    let got = trace.peak_td.iter().map(|v| v.abs()).fold(0.0f64, f64::max);
    assert_eq!(got, top);
    assert_eq!(trace.peak_states.len(), bins * r.state_dim());
}

/// Chapter-2 ADHDP over several episodes, iterated here by hand (eq. 2.3, A.8–A.15) without the
/// nn crate: internal cycles that stop below their thresholds (Si & Wang), biases held at 0,
/// the per-step learning-rate decay and the per-episode critic-rate growth with its cap. Every
/// episode's snapshot to 1e-13 and episodes.csv's critic_lr against the hand schedule.
#[test]
fn chapter_2_training_iterated_by_hand() {
    const CFG: &str = r#"
algorithm = "adhdp"
seed = 5
[plant]
preset = "spacecraft-euler"
max_steps = 8
initial_state = [0.3, -0.2, 0.1, 0.05, 0.0, -0.05]
[adhdp]
episodes = 3
gamma = 0.95
form = "thesis"
critic_hidden = [4]
actor_hidden = [3]
hidden_activation = "tanh"
init = "uniform"
init_bound = 0.5
critic_lr = 0.05
actor_lr = 0.01
critic_lr_growth = 1.3
critic_lr_cap = 1.5
lr_decay = { final_lr = 0.004, decrement = 0.002, every = 3 }
critic_cycles = 6
actor_cycles = 4
critic_threshold = 1e-6
actor_threshold = 1.3e-3
biases = false
noise_sigma = 0.0
"#;
    let (_t, r) = train(CFG, &[]);
    let plant = r.manifest.plant.as_ref().unwrap();
    let (n, m, hc, ha) = (6, 3, 4, 3);
    let scale = plant.action_bound();
    let (gamma, lr_c, lr_a) = (0.95, 0.05, 0.01);
    let (decay_final, decay_dec, decay_every) = (0.004, 0.002, 3u64);

    // one tanh hidden layer, W1 [h, in], b1 [h], W2 [out, h], b2 [out]
    let hidden = |w: &[f64], x: &[f64], h: usize| -> Vec<f64> {
        let k = x.len();
        (0..h)
            .map(|i| ((0..k).map(|j| w[i * k + j] * x[j]).sum::<f64>() + w[h * k + i]).tanh())
            .collect()
    };
    let critic = |w: &[f64], x: &[f64]| -> (f64, Vec<f64>, Vec<f64>) {
        // J, ∂J/∂w, ∂J/∂x
        let k = x.len();
        let p = hidden(w, x, hc);
        let off = hc * k + hc;
        let j = (0..hc).map(|i| w[off + i] * p[i]).sum::<f64>() + w[off + hc];
        let mut gw = vec![0.0; w.len()];
        let mut gx = vec![0.0; k];
        for i in 0..hc {
            let back = w[off + i] * (1.0 - p[i] * p[i]);
            for jj in 0..k {
                gw[i * k + jj] = back * x[jj];
                gx[jj] += back * w[i * k + jj];
            }
            gw[hc * k + i] = back;
            gw[off + i] = p[i];
        }
        gw[off + hc] = 1.0;
        (j, gw, gx)
    };
    let actor = |w: &[f64], x: &[f64]| -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        // u = scale·tanh(W2 g + b2), g = tanh(W1 x + b1); returns u, g and tanh(v)
        let g = hidden(w, x, ha);
        let off = ha * n + ha;
        let t: Vec<f64> = (0..m)
            .map(|o| {
                ((0..ha).map(|k| w[off + o * ha + k] * g[k]).sum::<f64>() + w[off + m * ha + o])
                    .tanh()
            })
            .collect();
        (t.iter().map(|v| scale * v).collect(), g, t)
    };
    let is_bias_c = |k: usize| {
        let k_in = n + m;
        (hc * k_in..hc * k_in + hc).contains(&k) || k == hc * k_in + hc + hc
    };
    let is_bias_a = |k: usize| (ha * n..ha * n + ha).contains(&k) || k >= ha * n + ha + m * ha;
    let cat = |x: &[f64], u: &[f64]| x.iter().chain(u).copied().collect::<Vec<f64>>();

    let (mut wc, mut wa) = (r.critic.row(0).to_vec(), r.actor.row(0).to_vec());
    assert!(
        wc.iter()
            .enumerate()
            .all(|(k, v)| !is_bias_c(k) || *v == 0.0),
        "biases start at 0"
    );
    assert!(wa
        .iter()
        .enumerate()
        .all(|(k, v)| !is_bias_a(k) || *v == 0.0));
    let (mut lc0, mut step_total) = (lr_c, 0u64);
    let (mut critic_breaks, mut actor_breaks, mut critic_updates, mut actor_updates) = (0, 0, 0, 0);
    let episodes = r.episodes().unwrap();
    for ep in 1..=3usize {
        let lc_ep = lc0;
        assert_eq!(episodes[ep - 1].critic_lr, lc_ep, "episode {ep}: critic_lr");
        let mut x = plant.initial_state();
        let mut u = actor(&wa, &x).0;
        for _t in 1..=8 {
            step_total += 1;
            let k = ((step_total - 1) / decay_every) as f64 * decay_dec;
            let (lc, la) = ((lc_ep - k).max(decay_final), (lr_a - k).max(decay_final));
            let (x_prev, u_prev) = (x.clone(), u.clone());
            let o = plant.step(&mut x, &u_prev);
            assert!(!o.failed);
            u = actor(&wa, &x).0;
            // critic: e = r + γJ(t) − J(t−1) with J(t−1) fixed, Δw = −l_c γ e ∂J(t)/∂w (A.8–A.11)
            let j_prev = critic(&wc, &cat(&x_prev, &u_prev)).0;
            for _ in 0..6 {
                let (j, gw, _) = critic(&wc, &cat(&x, &u));
                let e = o.cost + gamma * j - j_prev;
                if 0.5 * e * e < 1e-6 {
                    critic_breaks += 1;
                    break;
                }
                critic_updates += 1;
                for (kk, w) in wc.iter_mut().enumerate() {
                    if !is_bias_c(kk) {
                        *w -= lc * gamma * e * gw[kk];
                    }
                }
            }
            // actor: E_a = ½J², Δw_a = −l_a J ∂J/∂u ∂u/∂w_a (A.12–A.15)
            for _ in 0..4 {
                let (ua, g, th) = actor(&wa, &x);
                u = ua;
                let (j, _, gx) = critic(&wc, &cat(&x, &u));
                if 0.5 * j * j < 1.3e-3 {
                    actor_breaks += 1;
                    break;
                }
                actor_updates += 1;
                let off = ha * n + ha;
                let mut grad = vec![0.0; wa.len()];
                for o_ in 0..m {
                    let dv = j * gx[n + o_] * scale * (1.0 - th[o_] * th[o_]);
                    for kk in 0..ha {
                        grad[off + o_ * ha + kk] += dv * g[kk];
                        let back = dv * wa[off + o_ * ha + kk] * (1.0 - g[kk] * g[kk]);
                        for jj in 0..n {
                            grad[kk * n + jj] += back * x[jj];
                        }
                        grad[ha * n + kk] += back;
                    }
                    grad[off + m * ha + o_] += dv;
                }
                for (kk, w) in wa.iter_mut().enumerate() {
                    if !is_bias_a(kk) {
                        *w -= la * grad[kk];
                    }
                }
            }
            // the action applied next is the updated actor's
            u = actor(&wa, &x).0;
        }
        for (kk, (a, b)) in wc.iter().zip(r.critic.row(ep)).enumerate() {
            assert!(
                (a - b).abs() < 1e-13,
                "episode {ep}, critic param {kk}: hand {a} vs trained {b}"
            );
        }
        for (kk, (a, b)) in wa.iter().zip(r.actor.row(ep)).enumerate() {
            assert!(
                (a - b).abs() < 1e-13,
                "episode {ep}, actor param {kk}: hand {a} vs trained {b}"
            );
        }
        lc0 = (lc0 * 1.3).min(lr_c * 1.5);
    }
    // the schedule reached its cap, the decay its floor, and the thresholds cut some cycles short
    // while others ran
    assert_eq!(episodes[2].critic_lr, lr_c * 1.5);
    assert!(lr_a - ((step_total - 1) / decay_every) as f64 * decay_dec < decay_final);
    assert!(
        critic_breaks > 0 && critic_updates > 0,
        "{critic_breaks} {critic_updates}"
    );
    assert!(
        actor_breaks > 0 && actor_updates > 0,
        "{actor_breaks} {actor_updates}"
    );
}
