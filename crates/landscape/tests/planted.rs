//! Landscapes of runs whose answer is known in closed form: snapshots planted in a 2-D plane,
//! and perturbations confined to the critic's linear output layer, where the match loss is
//! exactly quadratic in (α, β) with a Hessian computable by hand.

mod common;

use landscape::{critic_landscape, DirectionKind, Options, Reference};
use nn::{Activation, MlpSpec};
use rand::{Rng, SeedableRng};
use run::{ReferenceBatch, RunWriter};

const H: usize = 4; // hidden units of the [3, 4, 1] critic

fn spec(layers: Vec<usize>, out: Activation) -> MlpSpec {
    MlpSpec {
        layers,
        hidden_activation: Activation::Tanh,
        output_activation: out,
        output_scale: 1.0,
    }
}

/// Hidden features [tanh(W1 x + b1), 1] of the [3, H, 1] critic, written out by hand.
fn features(w: &[f64], x: &[f64]) -> Vec<f64> {
    let mut f: Vec<f64> = (0..H)
        .map(|i| ((0..3).map(|j| w[i * 3 + j] * x[j]).sum::<f64>() + w[H * 3 + i]).tanh())
        .collect();
    f.push(1.0);
    f
}

fn j(w: &[f64], x: &[f64]) -> f64 {
    features(w, x)
        .iter()
        .zip(&w[H * 4..])
        .map(|(a, b)| a * b)
        .sum()
}

struct Planted {
    _dir: tempfile::TempDir,
    run: run::Run,
    inputs: Vec<Vec<f64>>,
    targets: Vec<f64>,
    coords: Vec<(f64, f64)>,
}

/// A run of the [3, H, 1] critic whose snapshots are w_r + a_k·d1 + b_k·d2 with d1, d2 touching
/// only the output layer; the reference batch's targets come from w_r (eq. 2.9's frozen y).
fn planted() -> Planted {
    let t = tempfile::tempdir().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let critic = spec(vec![3, H, 1], Activation::Identity);
    let actor = spec(vec![2, 2, 1], Activation::Tanh);
    let p = critic.n_params();
    let wr: Vec<f64> = critic.init_uniform(&mut rng, 0.9);
    let out = H * 4..p; // the output layer's weights and bias
    let mut d1 = vec![0.0; p];
    let mut d2 = vec![0.0; p];
    for i in out.clone() {
        d1[i] = rng.gen_range(-1.0..1.0);
        d2[i] = rng.gen_range(-1.0..1.0);
    }
    let dir = t.path().join("run");
    let mut w =
        RunWriter::create(&dir, common::cost_critic(critic.clone(), actor.clone())).unwrap();
    let wa = vec![0.0; actor.n_params()];
    let coords: Vec<(f64, f64)> = (0..30)
        .map(|k| {
            let s = k as f64 / 29.0;
            (
                2.0 * (1.0 - s) - 0.3 * (6.0 * s).sin(),
                -(1.0 - s) + 0.5 * (4.0 * s).cos() - 0.5,
            )
        })
        .chain([(0.0, 0.0)])
        .collect();
    for (k, (a, b)) in coords.iter().enumerate() {
        let wk: Vec<f64> = (0..p).map(|i| wr[i] + a * d1[i] + b * d2[i]).collect();
        w.snapshot(k as u64, k as u64, &[("critic", &wk), ("actor", &wa)])
            .unwrap();
    }
    // reference batch: inputs (x, u) packed as states [M, 2] and actions [M, 1]
    let m = 40;
    let inputs: Vec<Vec<f64>> = (0..m)
        .map(|_| (0..3).map(|_| rng.gen_range(-1.5..1.5)).collect())
        .collect();
    let next: Vec<Vec<f64>> = (0..m)
        .map(|_| (0..3).map(|_| rng.gen_range(-1.5..1.5)).collect())
        .collect();
    let costs: Vec<f64> = (0..m).map(|_| rng.gen_range(0.0..1.0)).collect();
    let targets: Vec<f64> = (0..m).map(|i| costs[i] + 0.9 * j(&wr, &next[i])).collect();
    let b = ReferenceBatch {
        rollout: None,
        state_dim: 2,
        action_dim: 1,
        states: inputs.iter().flat_map(|x| x[..2].to_vec()).collect(),
        actions: inputs.iter().map(|x| x[2]).collect(),
        costs,
        next_states: next.iter().flat_map(|x| x[..2].to_vec()).collect(),
        next_actions: next.iter().map(|x| x[2]).collect(),
        dones: vec![0.0; m],
        td_targets: targets.clone(),
        episode: None,
        ..Default::default()
    };
    w.reference("final", &b).unwrap();
    w.finish(false).unwrap();
    let run = run::Run::open(&dir).unwrap();
    Planted {
        _dir: t,
        run,
        inputs,
        targets,
        coords,
    }
}

fn loss_by_hand(w: &[f64], p: &Planted) -> f64 {
    p.inputs
        .iter()
        .zip(&p.targets)
        .map(|(x, y)| (j(w, x) - y).powi(2))
        .sum::<f64>()
        / p.targets.len() as f64
}

#[test]
fn pca_plane_holds_a_planted_trajectory_and_the_grid_is_eq_2_9() {
    let p = planted();
    let l = critic_landscape(
        &p.run,
        &Options {
            grid: 21,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    let js = &l.json;
    // the snapshots span exactly two directions: PC1 + PC2 explain everything
    assert!(
        (js.explained_variance[0] + js.explained_variance[1] - 1.0).abs() < 1e-10,
        "{:?}",
        js.explained_variance
    );
    assert!(
        js.trajectory_residual.iter().all(|r| *r < 1e-7),
        "{:?}",
        js.trajectory_residual
    );
    // in-plane: the loss at the projection is the snapshot's own loss, and both are eq. 2.9
    for k in 0..p.coords.len() {
        let own = loss_by_hand(p.run.critic.row(k), &p);
        assert!((js.trajectory_loss[k] - own).abs() < 1e-12 * own.max(1.0));
        assert!((js.plane_loss_at_trajectory[k] - own).abs() < 1e-9 * own.max(1.0));
    }
    // distances in the plane are those of the planted coordinates (PCA is a rotation of them
    // in this plane, so pairwise distances are preserved once (a, b) are expressed through
    // the orthonormal basis): compare |Δ|² of consecutive snapshots in parameter space
    for k in 1..p.coords.len() {
        let dw: f64 = p
            .run
            .critic
            .row(k)
            .iter()
            .zip(p.run.critic.row(k - 1))
            .map(|(a, b)| (a - b).powi(2))
            .sum();
        let (a, b) = (js.trajectory[k], js.trajectory[k - 1]);
        let dp = (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
        assert!((dw - dp).abs() < 1e-10 * dw.max(1e-12), "{dw} vs {dp}");
    }
    // every grid value is eq. 2.9 at w_r + αδ + βη, evaluated by hand
    let nb = js.beta.len();
    for (i, a) in js.alpha.iter().enumerate().step_by(5) {
        for (jj, b) in js.beta.iter().enumerate().step_by(4) {
            let w: Vec<f64> = l
                .center
                .iter()
                .zip(l.delta.iter().zip(&l.eta))
                .map(|(c, (d, e))| c + a * d + b * e)
                .collect();
            let want = loss_by_hand(&w, &p);
            assert!((l.loss[i * nb + jj] - want).abs() < 1e-12 * want.max(1.0));
        }
    }
    // the reference is the last snapshot, at the grid's centre
    assert_eq!(js.trajectory.last().unwrap(), &[0.0, 0.0]);
    assert_eq!(js.alpha[10], 0.0);
    // the grid covers the trajectory with the 1.25 margin
    let ext = js.trajectory.iter().map(|t| t[0].abs()).fold(0.0, f64::max);
    assert!((js.alpha[20] - (1.25 * ext).max(1.0)).abs() < 1e-12);
}

#[test]
fn log_kappa_is_the_analytic_condition_number_of_an_exactly_quadratic_landscape() {
    let p = planted();
    let l = critic_landscape(
        &p.run,
        &Options {
            grid: 31,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    // Only the linear output layer moves, so L(α, β) = mean((g_i·(α, β) + J_r,i − y_i)²) with
    // g_i = (f_i·δ_out, f_i·η_out): its Hessian is 2·mean(g gᵀ), and L̃'s is that / IQR.
    let out = H * 4..H * 4 + H + 1;
    let (mut haa, mut hab, mut hbb) = (0.0, 0.0, 0.0);
    for x in &p.inputs {
        let f = features(&l.center, x);
        let ga: f64 = f
            .iter()
            .zip(&l.delta[out.clone()])
            .map(|(a, b)| a * b)
            .sum();
        let gb: f64 = f.iter().zip(&l.eta[out.clone()]).map(|(a, b)| a * b).sum();
        haa += 2.0 * ga * ga;
        hab += 2.0 * ga * gb;
        hbb += 2.0 * gb * gb;
    }
    let m = p.inputs.len() as f64;
    let (haa, hab, hbb) = (haa / m, hab / m, hbb / m);
    let tr = haa + hbb;
    let disc = ((haa - hbb).powi(2) + 4.0 * hab * hab).sqrt();
    let (l1, l2) = ((tr + disc) / 2.0, (tr - disc) / 2.0);
    let ix = &l.json.indices;
    assert!(
        (ix.log_kappa.unwrap() - (l1 / l2).ln()).abs() < 1e-8,
        "{:?} vs {}",
        ix.log_kappa,
        (l1 / l2).ln()
    );
    // L̃ = ΔL / IQR: the IQR of ΔL over the grid by numpy's linear percentile, written out here
    let mut dl: Vec<f64> = l
        .loss
        .iter()
        .map(|v| v - l.json.loss_at_reference)
        .filter(|v| v.is_finite())
        .collect();
    dl.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        let at = q * (dl.len() - 1) as f64;
        let (k, frac) = (at.floor() as usize, at - at.floor());
        dl[k] + frac * (dl[(k + 1).min(dl.len() - 1)] - dl[k])
    };
    let iqr = pct(0.75) - pct(0.25);
    assert!((ix.iqr - iqr).abs() <= 1e-12 * iqr, "{} vs {iqr}", ix.iqr);
    assert!((ix.hessian_eigenvalues[0] - l1 / iqr).abs() < 1e-8 * l1 / iqr);
    // in grid-relative units the axes are scaled by the half-widths: H' = S H S
    let (ha, hb) = (l.json.alpha[30], l.json.beta[30]);
    let (a2, b2, c2) = (haa * ha * ha, hab * ha * hb, hbb * hb * hb);
    let disc2 = ((a2 - c2).powi(2) + 4.0 * b2 * b2).sqrt();
    let want_rel = ((a2 + c2 + disc2) / (a2 + c2 - disc2)).ln();
    assert!((l.json.indices_grid_relative.log_kappa.unwrap() - want_rel).abs() < 1e-8);
}

#[test]
fn random_and_filter_directions_are_reproducible_and_report_their_geometry() {
    let p = planted();
    for kind in [DirectionKind::Random, DirectionKind::Filter] {
        let o = Options {
            directions: kind,
            grid: 11,
            seed: 5,
            ..Default::default()
        };
        let a = critic_landscape(&p.run, &o, &|| {}).unwrap();
        let b = critic_landscape(&p.run, &o, &|| {}).unwrap();
        assert_eq!(a.loss, b.loss);
        assert_eq!(a.delta, b.delta);
        let c = critic_landscape(
            &p.run,
            &Options {
                seed: 6,
                ..o.clone()
            },
            &|| {},
        )
        .unwrap();
        assert_ne!(a.delta, c.delta, "the seed chooses the directions");
        if kind == DirectionKind::Filter {
            // each output neuron's row has the norm of the same row of w_r; biases are 0
            let spec = &p.run.analysis().networks.critic.mlp;
            for lr in spec.layer_ranges() {
                for o in 0..lr.n_out {
                    let r = lr.weight.start + o * lr.n_in..lr.weight.start + (o + 1) * lr.n_in;
                    let nd: f64 = a.delta[r.clone()].iter().map(|v| v * v).sum::<f64>().sqrt();
                    let nw: f64 = a.center[r].iter().map(|v| v * v).sum::<f64>().sqrt();
                    assert!((nd - nw).abs() < 1e-12 * nw.max(1.0));
                }
                assert!(a.delta[lr.bias.clone()].iter().all(|v| *v == 0.0));
            }
        } else {
            assert!(a.json.direction_cosine.abs() < 1e-12);
        }
    }
    let e = critic_landscape(
        &p.run,
        &Options {
            reference: Reference::Episode(99),
            ..Default::default()
        },
        &|| {},
    );
    assert!(e.err().unwrap().0.contains("episode 99"));
}

/// What `Landscape::write` writes, `Landscape::read` gives back bit for bit; a file that does
/// not match its landscape.json is refused, naming the directory.
#[test]
fn a_written_landscape_reads_back_the_same_bits() {
    let p = planted();
    let o = Options {
        grid: 9,
        ..Default::default()
    };
    let l = critic_landscape(&p.run, &o, &|| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    l.write(dir.path()).unwrap();
    let r = landscape::Landscape::read(dir.path()).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&r.loss), bits(&l.loss));
    assert_eq!(bits(&r.center), bits(&l.center));
    assert_eq!(bits(&r.delta), bits(&l.delta));
    assert_eq!(bits(&r.eta), bits(&l.eta));
    assert_eq!(
        serde_json::to_string(&r.json).unwrap(),
        serde_json::to_string(&l.json).unwrap()
    );
    // another grid's json beside this loss
    let other = critic_landscape(
        &p.run,
        &Options {
            grid: 7,
            ..Default::default()
        },
        &|| {},
    )
    .unwrap();
    std::fs::write(
        dir.path().join("landscape.json"),
        serde_json::to_vec(&other.json).unwrap(),
    )
    .unwrap();
    let e = landscape::Landscape::read(dir.path()).err().unwrap().0;
    assert!(
        e.contains("landscape.safetensors") || e.contains(&dir.path().display().to_string()),
        "{e}"
    );
}

/// The indices a landscape reports are `indices::compute` (itself checked against numpy and
/// scipy, tests/oracle_indices.rs) of its own grid, as docs/decisions.md defines the two units:
/// in the plane, with L* the reference's loss, ε and the cell dα·dβ; grid-relative, each axis
/// over its half-width (its last node), ε = 0.05 and a cell 1/(Nα·Nβ).
#[test]
fn a_landscapes_indices_are_those_of_its_grid_in_both_units() {
    let p = planted();
    let o = Options {
        grid: 21,
        ..Default::default()
    };
    let l = critic_landscape(&p.run, &o, &|| {}).unwrap();
    let j = &l.json;
    let (na, nb) = (j.alpha.len(), j.beta.len());
    let plane = landscape::indices::GridView {
        alpha: &j.alpha,
        beta: &j.beta,
        loss: &l.loss,
        cell_area: (j.alpha[1] - j.alpha[0]) * (j.beta[1] - j.beta[0]),
    };
    let eps = o.index.epsilon;
    let want = landscape::indices::compute(&plane, j.loss_at_reference, (eps, eps), &o.index);
    assert_eq!(j.indices, want);
    let (ha, hb) = (j.alpha[na - 1], j.beta[nb - 1]);
    assert_eq!(
        (j.alpha[0], j.beta[0]),
        (-ha, -hb),
        "a grid symmetric about the reference"
    );
    let (ra, rb): (Vec<f64>, Vec<f64>) = (
        j.alpha.iter().map(|a| a / ha).collect(),
        j.beta.iter().map(|b| b / hb).collect(),
    );
    let rel = landscape::indices::GridView {
        alpha: &ra,
        beta: &rb,
        loss: &l.loss,
        cell_area: 1.0 / (na * nb) as f64,
    };
    let want = landscape::indices::compute(&rel, j.loss_at_reference, (0.05, 0.05), &o.index);
    // the half-width here is the axis's last node, the code's the value it spaced the axis
    // from: the same to the last bits, so the values agree to rounding and the counts exactly
    let (got, want) = (
        serde_json::to_value(&j.indices_grid_relative).unwrap(),
        serde_json::to_value(&want).unwrap(),
    );
    for (k, w) in want.as_object().unwrap() {
        let g = &got[k];
        let nums = |v: &serde_json::Value| -> Vec<f64> {
            match v {
                serde_json::Value::Array(a) => a.iter().map(|x| x.as_f64().unwrap()).collect(),
                v => v.as_f64().into_iter().collect(),
            }
        };
        assert_eq!(g.is_null(), w.is_null(), "{k}");
        for (a, b) in nums(g).iter().zip(nums(w)) {
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{k}: {a} vs {b}");
        }
        if w.is_boolean() {
            assert_eq!(g, w, "{k}");
        }
    }
    // and they are defined here, not vacuous: a sharpness and a condition number
    assert!(j.indices.log_kappa.is_some() && j.indices.sharpness.is_some());
}

#[test]
fn a_hessian_whose_lanczos_basis_would_not_fit_in_memory_is_refused() {
    let p = planted();
    let o = landscape::hessian::Options {
        top: 3,
        bottom: 1,
        exact: Some(false),
        ..Default::default()
    };
    let r = landscape::hessian::analyse(&p.run, &o).unwrap();
    assert_eq!(
        (r.top.len(), r.bottom.len(), r.method.as_str()),
        (3, 1, "lanczos")
    );
    // the same request with room for fewer than its vectors: one line naming what to change
    let free = r.free_parameters as u64;
    let tight = landscape::hessian::Options {
        memory: 8 * free * 3,
        ..o
    };
    let err = landscape::hessian::analyse(&p.run, &tight).unwrap_err().0;
    assert!(
        err.starts_with("--top 3 --bottom 1: Lanczos may keep"),
        "{err}"
    );
    assert!(err.contains("--max-steps") && !err.contains('\n'), "{err}");
}
