//! The run format's on-policy parts (issue 32): a PPO run's V(s) critic, Gaussian actor and
//! rollout batches read back as the contract spells them, DQN's header, and the on-policy
//! fields' misuses refused naming the field.

use run::{Head, ReferenceBatch, Role, Run, RunWriter};

mod common;
use common::{header, write_run};
/// PPO's run: a V(s) critic matched to the rollout's returns with SB3's value clipping, a
/// Gaussian actor whose log-stds follow its MLP's parameters, the clipped surrogate.
fn ppo_header() -> run::Header {
    let mut h = header();
    let a = &mut h.analysis;
    a.networks.critic.mlp.layers = vec![4, 3, 1];
    a.networks.actor.mlp.layers = vec![4, 2, 1];
    a.networks.actor.mlp.output_activation = nn::Activation::Identity;
    a.networks.actor.head = Head::Gaussian { squash: false };
    a.signal = run::Signal::Reward;
    a.critic_loss = run::CriticLoss {
        critics: vec![Role::Critic],
        coefficient: 0.5,
        targets: run::Targets::Returns,
        of: run::CriticOf::V,
        form: run::Form::Squared,
        value_clip: Some(run::ValueClip {
            range: 0.2,
            pessimistic: false,
        }),
    };
    a.actor_loss = run::ActorLoss::ClippedSurrogate {
        clip_range: 0.2,
        normalize_advantage: true,
        ent_coef: 0.0,
    };
    h
}

/// DQN's run: Q(s, ·) over a discrete space under Huber, its greedy policy the same network.
fn dqn_header() -> run::Header {
    let mut h = header();
    let a = &mut h.analysis;
    a.action = run::ActionSpace::discrete(2);
    a.networks.critic.mlp.layers = vec![4, 3, 2];
    a.networks.actor.mlp.layers = vec![4, 3, 2];
    a.networks.actor.mlp.output_activation = nn::Activation::Identity;
    a.networks.actor.head = Head::Greedy;
    a.signal = run::Signal::Reward;
    a.critic_loss = run::CriticLoss {
        of: run::CriticOf::QDiscrete,
        form: run::Form::Huber,
        ..run::CriticLoss::td(vec![Role::Critic], 1.0)
    };
    a.actor_loss = run::ActorLoss::None;
    h
}

#[test]
fn an_on_policy_run_reads_back_with_its_rollout_and_its_losses_as_the_contract_spells_them() {
    let t = tempfile::tempdir().unwrap();
    let h = ppo_header();
    let (pc, pa) = (
        h.analysis.networks.critic.n_params(),
        h.analysis.networks.actor.n_params(),
    );
    // the Gaussian's log-std: one parameter per action after the MLP's 2·4+2 + 1·2+1
    assert_eq!(pa, 13 + 1);
    let mut w = RunWriter::create(t.path(), h).unwrap();
    let c: Vec<f64> = (0..pc).map(|i| i as f64 * 0.1).collect();
    let a: Vec<f64> = (0..pa).map(|i| -(i as f64) * 0.2).collect();
    // before the update and after it, at the same step
    w.snapshot(4, 0, &[("critic", &c), ("actor", &a)]).unwrap();
    let (c2, a2): (Vec<f64>, Vec<f64>) = (
        c.iter().map(|v| v + 1.0).collect(),
        a.iter().map(|v| v + 1.0).collect(),
    );
    w.snapshot(4, 0, &[("critic", &c2), ("actor", &a2)])
        .unwrap();
    let rollout = run::Rollout {
        old_values: vec![0.5, -0.25],
        old_log_probs: vec![-1.0, -1.5],
        advantages: vec![0.75, -0.125],
        returns: vec![1.25, -0.375],
        episode_starts: vec![1.0, 0.0],
    };
    let b = ReferenceBatch {
        state_dim: 4,
        action_dim: 1,
        states: (0..8).map(|i| i as f64 * 0.1).collect(),
        actions: vec![0.3, -1.7],
        costs: vec![1.0, 0.5],
        next_states: (0..8).map(|i| i as f64 * 0.2).collect(),
        next_actions: vec![0.3, -1.7],
        dones: vec![0.0, 1.0],
        td_targets: vec![0.9, 0.5],
        step: Some(4),
        rollout: Some(rollout),
        ..Default::default()
    };
    w.reference("final", &b).unwrap();
    w.finish(false).unwrap();
    let r = Run::open(t.path()).unwrap();
    assert_eq!(r.reference("final").unwrap(), b);
    assert_eq!(r.actor.cols, pa);
    // the rollout's snapshot is the first of its step
    assert_eq!(r.snapshot_of_step(4), Some(0));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(t.path().join("run.json")).unwrap()).unwrap();
    let an = &j["analysis"];
    assert_eq!(
        an["networks"]["actor"]["head"],
        serde_json::json!({"kind": "gaussian"})
    );
    assert_eq!(
        an["critic_loss"],
        serde_json::json!({"critics": ["critic"], "coefficient": 0.5, "targets": "returns", "of": "v",
                           "value_clip": {"range": 0.2, "pessimistic": false}})
    );
    assert_eq!(
        an["actor_loss"],
        serde_json::json!({"kind": "clipped-surrogate", "clip_range": 0.2, "normalize_advantage": true, "ent_coef": 0.0})
    );
    let mut tensors = vec![];
    run::read_tensors(
        &t.path().join("reference/final.safetensors"),
        |name, _, _, _| {
            tensors.push(name.to_string());
            Ok(())
        },
    )
    .unwrap();
    for name in run::Rollout::TENSORS {
        assert!(tensors.contains(&name.to_string()), "{name} in {tensors:?}");
    }
    // an off-policy run's manifest does not change: none of the new fields is written
    let t2 = tempfile::tempdir().unwrap();
    write_run(t2.path(), 1).finish(false).unwrap();
    let text = std::fs::read_to_string(t2.path().join("run.json")).unwrap();
    for field in [
        "\"of\"",
        "\"form\"",
        "value_clip",
        "\"discrete\"",
        "rollout",
    ] {
        assert!(
            !text.contains(field),
            "{field} written for an off-policy run"
        );
    }
    // DQN's header is valid as it stands
    let t3 = tempfile::tempdir().unwrap();
    RunWriter::create(&t3.path().join("run"), dqn_header()).unwrap();
}

/// The on-policy fields' misuses: one line naming the field, nothing written.
#[test]
fn a_bad_on_policy_analysis_section_is_refused_naming_the_field() {
    type Edit = fn(&mut run::Header);
    let ppo: &[(&str, Edit)] = &[
        ("analysis.critic_loss.targets", |h| {
            h.analysis.critic_loss.of = run::CriticOf::Q
        }),
        ("analysis.critic_loss.value_clip", |h| {
            h.analysis.critic_loss.targets = run::Targets::TdTargets
        }),
        ("analysis.critic_loss.value_clip.range", |h| {
            h.analysis.critic_loss.value_clip = Some(run::ValueClip {
                range: 0.0,
                pessimistic: true,
            })
        }),
        ("analysis.actor_loss.clip_range", |h| {
            h.analysis.actor_loss = run::ActorLoss::ClippedSurrogate {
                clip_range: -0.1,
                normalize_advantage: true,
                ent_coef: 0.0,
            }
        }),
        ("analysis.actor_loss.ent_coef", |h| {
            h.analysis.actor_loss = run::ActorLoss::PolicyGradient {
                normalize_advantage: false,
                ent_coef: f64::NAN,
            }
        }),
        ("analysis.actor_loss.kind", |h| {
            h.analysis.networks.actor.head = Head::Linear
        }),
        ("analysis.networks.actor.head", |h| {
            h.analysis.networks.actor.head = Head::Categorical
        }),
        ("analysis.networks.critic.layers", |h| {
            h.analysis.networks.critic.mlp.layers = vec![5, 3, 1]
        }),
    ];
    let dqn: &[(&str, Edit)] = &[
        ("analysis.actor_loss.kind", |h| {
            h.analysis.actor_loss = run::ActorLoss::PolicyGradient {
                normalize_advantage: false,
                ent_coef: 0.0,
            }
        }),
        ("analysis.action.discrete", |h| {
            h.analysis.action.high = vec![3.0]
        }),
        ("analysis.networks.critic.layers", |h| {
            h.analysis.networks.critic.mlp.layers = vec![4, 3, 3]
        }),
        ("analysis.critic_loss.of", |h| {
            h.analysis.action = run::ActionSpace::symmetric(1, 1.0, 1.0)
        }),
    ];
    for (base, cases) in [(ppo_header as fn() -> run::Header, ppo), (dqn_header, dqn)] {
        for (field, edit) in cases {
            let t = tempfile::tempdir().unwrap();
            let dir = t.path().join("run");
            let mut h = base();
            edit(&mut h);
            let e = RunWriter::create(&dir, h).err().expect(field).to_string();
            assert!(e.contains(field), "`{field}` not named in: {e}");
            assert!(!e.contains('\n'), "{e}");
            assert!(!dir.exists(), "{field}: {} was written", dir.display());
        }
    }
}
