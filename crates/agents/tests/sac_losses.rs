//! SAC losses and gradients against values PyTorch computed in float64 with SB3's formulas
//! (tests/fixtures/torch/sac_losses.safetensors, described in INDEX.json), plus central
//! finite differences of the actor-loss gradient.

use agents::sac::{temperature_loss, Params, Sac, SacWorkspace, Transitions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

const REL: f64 = 1e-9;
const GAMMA: f64 = 0.99;
const N_OBS: usize = 7;
const N_ACT: usize = 3;

/// All tensors of the fixture (f64, little-endian) by name, flattened row-major.
fn fixture() -> HashMap<String, Vec<f64>> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/torch/sac_losses.safetensors"
    );
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let st = safetensors::SafeTensors::deserialize(&bytes).expect("parse safetensors");
    st.tensors()
        .into_iter()
        .map(|(k, v)| {
            assert_eq!(v.dtype(), safetensors::Dtype::F64, "{k}");
            let vals = v
                .data()
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect();
            (k, vals)
        })
        .collect()
}

/// The fixture in our layout: the actor's two heads merged into one Linear(256, 6).
fn fixture_ours() -> HashMap<String, Vec<f64>> {
    let mut f = fixture();
    let actor = Sac::new(N_OBS, N_ACT).actor;
    for k in ["actor_params", "grad_actor"] {
        let v = actor.from_sb3(&f[k]);
        assert_eq!(actor.to_sb3(&v), f[k], "layout round trip");
        f.insert(k.into(), v);
    }
    f
}

fn params(f: &HashMap<String, Vec<f64>>) -> Params<'_, f64> {
    Params {
        actor: &f["actor_params"],
        critics: [&f["q1_params"], &f["q2_params"]],
        targets: [&f["q1_target_params"], &f["q2_target_params"]],
        log_alpha: f["log_alpha"][0],
    }
}

fn transitions(f: &HashMap<String, Vec<f64>>) -> Transitions<'_, f64> {
    Transitions {
        obs: &f["obs"],
        actions: &f["actions"],
        rewards: &f["rewards"],
        next_obs: &f["next_obs"],
        dones: &f["dones"],
        next_noise: &f["eps_next"],
    }
}

/// max|got − want| / max|want|, asserted ≤ REL.
fn check(name: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{name}: length");
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "{name}: reference is all zeros");
    let err = got
        .iter()
        .zip(want)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        / scale;
    println!("{name:>16}: max rel err {err:.2e}");
    assert!(err <= REL, "{name}: max rel err {err:e} > {REL:e}");
}

#[test]
fn sizes_match_the_fixture() {
    let f = fixture_ours();
    let sac = Sac::new(N_OBS, N_ACT);
    assert_eq!(sac.actor.n_params(), 69382);
    assert_eq!(sac.actor.n_params(), f["actor_params"].len());
    assert_eq!(sac.critic.n_params(), f["q1_params"].len());
}

/// [`losses_and_gradients_match_pytorch`] on our packed AVX2 kernels (`RLSCAPE_GEMM=packed`):
/// its batch of 64 through 256-wide layers takes the large-product path.
#[test]
fn losses_and_gradients_match_pytorch_on_packed_kernels() {
    nn::testing::rerun_on_packed_kernels("losses_and_gradients_match_pytorch");
}

/// One SB3 gradient step's losses in its order, all from the same parameters.
#[test]
fn losses_and_gradients_match_pytorch() {
    nn::testing::assert_packed_kernels_when_asked();
    let f = fixture_ours();
    let (sac, p, batch) = (Sac::new(N_OBS, N_ACT), params(&f), transitions(&f));
    let mut ws = SacWorkspace::default();

    let (actions, log_prob) = sac.sample_policy(p.actor, batch.obs, &f["eps"], &mut ws);
    check("policy_actions", actions, &f["policy_actions"]);
    check("log_prob", log_prob, &f["log_prob"]);

    let (alpha_loss, grad_log_alpha) =
        temperature_loss(p.log_alpha, log_prob, sac.target_entropy());
    check("alpha_loss", &[alpha_loss], &f["alpha_loss"]);
    check("grad_log_alpha", &[grad_log_alpha], &f["grad_log_alpha"]);

    let y = sac.td_target(&p, &batch, GAMMA, &mut ws).to_vec();
    check("td_target", &y, &f["td_target"]);

    let n_q = sac.critic.n_params();
    let (mut g1, mut g2) = (vec![f64::NAN; n_q], vec![f64::NAN; n_q]);
    let loss = sac.critic_loss(&p, &batch, GAMMA, &mut ws, [&mut g1, &mut g2]);
    check("critic_loss", &[loss], &f["critic_loss"]);
    check("td_target (ws)", ws.td_target(), &f["td_target"]);
    check("grad_q1", &g1, &f["grad_q1"]);
    check("grad_q2", &g2, &f["grad_q2"]);

    // The critic loss reused the workspace: the policy sample on s must have survived.
    let mut g = vec![f64::NAN; sac.actor.n_params()];
    let loss = sac.actor_loss(&p, &mut ws, &mut g);
    check("actor_loss", &[loss], &f["actor_loss"]);
    check("grad_actor", &g, &f["grad_actor"]);
}

/// Actor loss at the fixture's state, noise and critics for the given actor parameters.
fn actor_loss_at(f: &HashMap<String, Vec<f64>>, actor: &[f64], grad: &mut [f64]) -> f64 {
    let sac = Sac::new(N_OBS, N_ACT);
    let p = Params { actor, ..params(f) };
    let mut ws = SacWorkspace::default();
    sac.sample_policy(actor, &f["obs"], &f["eps"], &mut ws);
    sac.actor_loss(&p, &mut ws, grad)
}

/// Central differences of the actor loss on `coords`, against the analytic gradient.
fn finite_difference(f: &HashMap<String, Vec<f64>>, actor: &[f64], coords: &[usize]) {
    let h = 1e-6;
    let mut grad = vec![0.0; actor.len()];
    let mut scratch = grad.clone();
    actor_loss_at(f, actor, &mut grad);
    let scale = grad.iter().fold(0.0f64, |m, g| m.max(g.abs()));
    let mut w = actor.to_vec();
    for &i in coords {
        w[i] = actor[i] + h;
        let up = actor_loss_at(f, &w, &mut scratch);
        w[i] = actor[i] - h;
        let down = actor_loss_at(f, &w, &mut scratch);
        w[i] = actor[i];
        let fd = (up - down) / (2.0 * h);
        assert!(
            (fd - grad[i]).abs() <= 1e-6 * scale,
            "coord {i}: finite difference {fd:e} vs analytic {:e} (max|grad| {scale:e})",
            grad[i]
        );
    }
}

/// Four random coordinates in each of the latent's two layers and the two heads.
#[test]
fn actor_gradient_matches_finite_differences() {
    let f = fixture_ours();
    let sac = Sac::new(N_OBS, N_ACT);
    let r = sac.actor.net.layer_ranges();
    // latent layers, mean-head rows, log_std-head rows, head bias
    let blocks = [
        r[0].weight.start,
        r[1].weight.start,
        r[2].weight.start,
        r[2].weight.start + 3 * 256,
        r[2].bias.start,
        sac.actor.n_params(),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let coords: Vec<usize> = blocks
        .windows(2)
        .flat_map(|b| {
            (0..4)
                .map(|_| rng.gen_range(b[0]..b[1]))
                .collect::<Vec<_>>()
        })
        .collect();
    finite_difference(&f, &f["actor_params"], &coords);
}

/// With the log_std head's output pinned beyond either clamp bound, its parameters get no
/// gradient (torch.clamp), while the mean head still does.
#[test]
fn clamped_log_std_has_no_gradient() {
    let f = fixture_ours();
    let sac = Sac::new(N_OBS, N_ACT);
    let last = sac.actor.net.layer_ranges().pop().unwrap();
    // the log_std rows of the head weight, and the log_std half of the head bias
    let rows = last.weight.start + 3 * 256..last.bias.start;
    let bias = last.bias.start + 3..last.bias.end;
    for pinned in [5.0, -25.0] {
        let mut actor = f["actor_params"].clone();
        actor[rows.clone()].fill(0.0);
        actor[bias.clone()].fill(pinned);
        let mut grad = vec![0.0; actor.len()];
        actor_loss_at(&f, &actor, &mut grad);
        assert!(
            grad[rows.clone()].iter().all(|&g| g == 0.0),
            "log_std {pinned}"
        );
        assert!(
            grad[bias.clone()].iter().all(|&g| g == 0.0),
            "log_std {pinned}"
        );
        assert!(
            grad[..rows.start].iter().any(|&g| g != 0.0),
            "log_std {pinned}"
        );
        finite_difference(&f, &actor, &[rows.start, bias.start, rows.start - 1]);
    }
}

/// A critic with an infinite weight that the min never chooses still turns the actor's
/// gradient into NaN, as back-propagating it over the whole batch (0·∞ in its zero rows)
/// always did: the actor loss skips a critic's unchosen rows only while its weights are
/// finite. Critic 2 is lifted far above critic 1 by its output bias, its first hidden unit is
/// kept active, and the weight from that unit to the second layer's first unit is −∞, which
/// the forward only ever turns into a zero ReLU: Q₂ and the loss stay finite.
#[test]
fn an_unchosen_critic_with_an_infinite_weight_still_poisons_the_actor_gradient() {
    let f = fixture_ours();
    let sac = Sac::new(N_OBS, N_ACT);
    let r = sac.critic.layer_ranges();
    let mut q2 = f["q2_params"].clone();
    q2[r[0].bias.start] = 1e3;
    q2[r[1].weight.start] = f64::NEG_INFINITY;
    q2[r[2].bias.start] = 1e30;
    let p = Params {
        critics: [&f["q1_params"], &q2],
        ..params(&f)
    };
    let mut ws = SacWorkspace::default();
    sac.sample_policy(p.actor, &f["obs"], &f["eps"], &mut ws);
    let mut g = vec![0.0; sac.actor.n_params()];
    let loss = sac.actor_loss(&p, &mut ws, &mut g);
    assert!(loss.is_finite(), "the actor loss stays finite ({loss})");
    assert!(
        g.iter().any(|g| g.is_nan()),
        "the actor gradient stays finite: critic 2's unchosen rows were skipped"
    );
    // with finite weights the same critic (still never chosen) leaves the gradient finite
    q2[r[1].weight.start] = -1.0;
    let p = Params {
        critics: [&f["q1_params"], &q2],
        ..params(&f)
    };
    sac.sample_policy(p.actor, &f["obs"], &f["eps"], &mut ws);
    sac.actor_loss(&p, &mut ws, &mut g);
    assert!(
        g.iter().all(|g| g.is_finite()),
        "finite critics, finite gradient"
    );
}

/// The actor loss and its gradient as SB3 computes them: both critics back-propagated over the
/// whole batch, −1/n at the rows where each is the smaller and 0 elsewhere, summed critic 1
/// then critic 2.
fn actor_loss_over_the_whole_batch(sac: &Sac, p: &Params<'_, f64>, eps: &[f64]) -> (f64, Vec<f64>) {
    let f = fixture_ours();
    let (n, inv_n) = (eps.len() / N_ACT, 1.0 / (eps.len() / N_ACT) as f64);
    let mut aws = nn::squashed::ActorWorkspace::default();
    let log_prob = sac
        .actor
        .sample(p.actor, &f["obs"], eps, &mut aws)
        .1
        .to_vec();
    let x = aws.obs_act().to_vec();
    let mut ws = [nn::Workspace::default(), nn::Workspace::default()];
    let q: Vec<Vec<f64>> = (0..2)
        .map(|k| sac.critic.forward(p.critics[k], &x, n, &mut ws[k]).to_vec())
        .collect();
    let chosen: Vec<usize> = (0..n).map(|i| usize::from(q[1][i] < q[0][i])).collect();
    let alpha = p.log_alpha.exp();
    let mut loss = 0.0;
    for i in 0..n {
        loss += alpha * log_prob[i] - q[chosen[i]][i];
    }
    let mut g_act = vec![0.0; n * N_ACT];
    for (k, ws) in ws.iter_mut().enumerate() {
        let g: Vec<f64> = (0..n)
            .map(|i| if chosen[i] == k { -inv_n } else { 0.0 })
            .collect();
        let mut gx = vec![0.0; x.len()];
        sac.critic.vjp(p.critics[k], ws, &g, None, Some(&mut gx));
        for (ga, row) in g_act
            .chunks_exact_mut(N_ACT)
            .zip(gx.chunks_exact(N_OBS + N_ACT))
        {
            ga.iter_mut().zip(&row[N_OBS..]).for_each(|(a, &r)| *a += r);
        }
    }
    let mut grad = vec![0.0; sac.actor.n_params()];
    sac.actor.sample_vjp(
        p.actor,
        &mut aws,
        &g_act,
        &vec![alpha * inv_n; n],
        &mut grad,
    );
    (loss * inv_n, grad)
}

/// The actor loss back-propagates each critic through only the rows where it is the smaller,
/// and the rows of a critic chosen at most of them partly on the other core: neither moves a
/// bit from SB3's whole-batch back-propagations. Critic 2's output bias puts it above critic 1
/// everywhere (critic 1 takes all 64 rows, and the other core 32 of them), below it
/// everywhere, and nowhere (the fixture's own split).
fn actor_loss_rows() {
    nn::testing::assert_packed_kernels_when_asked();
    let f = fixture_ours();
    let sac = Sac::new(N_OBS, N_ACT);
    let out_bias = sac.critic.layer_ranges()[2].bias.start;
    for lift in [1e3, -1e3, 0.0] {
        let mut q2 = f["q2_params"].clone();
        q2[out_bias] += lift;
        let p = Params {
            critics: [&f["q1_params"], &q2],
            ..params(&f)
        };
        let (want_loss, want) = actor_loss_over_the_whole_batch(&sac, &p, &f["eps"]);
        let mut ws = SacWorkspace::default();
        sac.sample_policy(p.actor, &f["obs"], &f["eps"], &mut ws);
        let mut got = vec![f64::NAN; sac.actor.n_params()];
        let loss = sac.actor_loss(&p, &mut ws, &mut got);
        assert_eq!(
            loss.to_bits(),
            want_loss.to_bits(),
            "lift {lift}: actor loss"
        );
        let differ = got
            .iter()
            .zip(&want)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert_eq!(
            differ,
            0,
            "lift {lift}: {differ} of {} gradient entries differ",
            want.len()
        );
    }
}

#[test]
fn the_actor_gradient_is_the_whole_batch_one_bit_for_bit() {
    actor_loss_rows();
}

#[test]
fn the_actor_gradient_is_the_whole_batch_one_bit_for_bit_on_packed_kernels() {
    nn::testing::rerun_on_packed_kernels("the_actor_gradient_is_the_whole_batch_one_bit_for_bit");
}
