//! The views of a run (time–TD–actor, state–TD, TD by episode, saturation, TD statistics) on
//! synthetic runs with hand-computed answers: weights and states planted on known lines and
//! planes, TD values and actions written by hand.

// the synthetic runs' headers, shared with landscape's tests
#[path = "../../landscape/tests/common/mod.rs"]
mod common;

use dynamics::views::{saturation, state_td, td_by_episode, td_stats, time_td_actor};
use nn::{Activation, MlpSpec};
use run::RunWriter;

const BOUND: f64 = 0.5;

fn nets() -> (MlpSpec, MlpSpec) {
    (
        MlpSpec {
            layers: vec![5, 3, 1],
            hidden_activation: Activation::Tanh,
            output_activation: Activation::Identity,
            output_scale: 1.0,
        },
        // 3 states → 2 actions bounded by BOUND
        MlpSpec {
            layers: vec![3, 2, 2],
            hidden_activation: Activation::Tanh,
            output_activation: Activation::Tanh,
            output_scale: BOUND,
        },
    )
}

const PA: usize = 14; // (3 + 1)·2 + (2 + 1)·2

fn writer(t: &tempfile::TempDir) -> RunWriter {
    let (critic, actor) = nets();
    assert_eq!(actor.n_params(), PA);
    let mut w =
        RunWriter::create(&t.path().join("run"), common::cost_critic(critic, actor)).unwrap();
    w.snapshot(0, 0, &[("critic", &[0.0; 22]), ("actor", &[0.0; PA])])
        .unwrap();
    w
}

fn open(t: &tempfile::TempDir) -> run::Run {
    run::Run::open(&t.path().join("run")).unwrap()
}

/// TD of step s (1-based): (−1)^s · s/10, except step 7 (NaN) and steps 21–24 (all NaN).
fn td(s: u64) -> f64 {
    if s == 7 || (21..=24).contains(&s) {
        f64::NAN
    } else {
        let v = s as f64 / 10.0;
        if s & 1 == 0 {
            v
        } else {
            -v
        }
    }
}

#[test]
fn time_td_actor_recovers_a_planted_line_and_windowed_td() {
    let t = tempfile::tempdir().unwrap();
    let mut w = writer(&t);
    for s in 1..=30u64 {
        w.log_step(s, 1 + (s - 1) / 10, td(s), 0.0, 0.0, 0.0, &[0.0, 0.0])
            .unwrap();
    }
    // actor weights on the line w0 + τ_k·v, v a unit vector, τ planted (unevenly spaced)
    let v: Vec<f64> = (0..PA)
        .map(|i| match i {
            0 => 0.6,
            5 => -0.8,
            _ => 0.0,
        })
        .collect();
    let w0: Vec<f64> = (0..PA).map(|i| 0.1 * i as f64 - 0.5).collect();
    let tau = [-1.0, -0.25, 0.5, 0.75, 2.0, 3.5];
    let steps = [2u64, 10, 12, 20, 24, 30];
    for (s, tk) in steps.iter().zip(tau) {
        let row: Vec<f64> = w0.iter().zip(&v).map(|(a, b)| a + tk * b).collect();
        w.trace_actor(*s, &row).unwrap();
    }
    w.trace_state(1, &[0.0, 0.0, 0.0], 0.0).unwrap();
    w.finish(false).unwrap();
    let run = open(&t);
    let view = time_td_actor(&run, 4).unwrap();
    assert_eq!(view.step, steps);
    assert_eq!(view.window, 4);
    assert!((view.pc1_explained_variance - 1.0).abs() < 1e-12);
    let mean_tau = tau.iter().sum::<f64>() / 6.0;
    for (k, tk) in tau.iter().enumerate() {
        assert!(
            (view.actor_pc1[k] - (tk - mean_tau)).abs() < 1e-12,
            "{k}: {} vs {}",
            view.actor_pc1[k],
            tk - mean_tau
        );
    }
    // windows of 4 steps ending at each trace step, |TD| = s/10, NaN skipped
    let want = [
        (0.1 + 0.2) / 2.0,       // step 2: only steps 1, 2 exist
        (0.8 + 0.9 + 1.0) / 3.0, // step 10: 7 is NaN
        (0.9 + 1.0 + 1.1 + 1.2) / 4.0,
        (1.7 + 1.8 + 1.9 + 2.0) / 4.0,
        f64::NAN, // step 24: 21–24 all NaN
        (2.7 + 2.8 + 2.9 + 3.0) / 4.0,
    ];
    for (k, w) in want.iter().enumerate() {
        let got = view.mean_abs_td[k];
        if w.is_nan() {
            assert!(got.is_nan(), "{k}: {got}");
        } else {
            assert!((got - w).abs() < 1e-12, "{k}: {got} vs {w}");
        }
    }
    // NaN serialises as null in the JSON the CLI writes
    let js = serde_json::to_string(&view).unwrap();
    assert!(js.contains("null"));
    assert!(time_td_actor(&run, 0).is_err());
}

#[test]
fn views_that_need_a_trace_say_so() {
    let t = tempfile::tempdir().unwrap();
    let mut w = writer(&t);
    w.log_step(1, 1, 0.5, 0.0, 0.0, 0.0, &[0.0, 0.0]).unwrap();
    w.finish(false).unwrap();
    let run = open(&t);
    let e = time_td_actor(&run, 10).err().unwrap().0;
    assert!(e.contains("trace") && !e.contains('\n'), "{e}");
    let e = state_td(&run).err().unwrap().0;
    assert!(e.contains("trace"), "{e}");
}

#[test]
fn state_td_pca_of_planted_states() {
    let t = tempfile::tempdir().unwrap();
    let mut w = writer(&t);
    // x_k = x0 + a_k·u + b_k·v with u ⊥ v unit, a and b centred and uncorrelated:
    // Σa² = 40, Σb² = 10, so the shares are 0.8 / 0.2 and |PC1| = |a_k|, |PC2| = |b_k|
    let a = [-4.0, -2.0, 0.0, 2.0, 4.0];
    let b = [1.0, -2.0, 0.0, 2.0, -1.0];
    let (u, v) = ([0.6, 0.8, 0.0], [0.0, 0.0, 1.0]);
    let x0 = [3.0, -1.0, 2.0];
    let tds = [0.5, -1.5, 2.0, -0.25, 0.0];
    for k in 0..5 {
        let x: Vec<f64> = (0..3).map(|i| x0[i] + a[k] * u[i] + b[k] * v[i]).collect();
        w.trace_state(100 * (k as u64 + 1), &x, tds[k]).unwrap();
    }
    w.finish(false).unwrap();
    let view = state_td(&open(&t)).unwrap();
    assert_eq!(view.step, [100, 200, 300, 400, 500]);
    assert!((view.explained_variance[0] - 0.8).abs() < 1e-12);
    assert!((view.explained_variance[1] - 0.2).abs() < 1e-12);
    for k in 0..5 {
        // PCA orients each axis so the first state's coordinate ≤ the last's: a runs −4 → 4,
        // and b's first (1) > last (−1), so PC2 = −b
        assert!((view.pc1[k] - a[k]).abs() < 1e-12, "{:?}", view.pc1);
        assert!((view.pc2[k] + b[k]).abs() < 1e-12, "{:?}", view.pc2);
        assert_eq!(view.abs_td[k], tds[k].abs());
    }
}

#[test]
fn td_by_episode_and_td_stats_by_hand() {
    let t = tempfile::tempdir().unwrap();
    let mut w = writer(&t);
    let rows: [(u64, f64); 9] = [
        (1, 1.0),
        (1, -3.0),
        (1, f64::NAN),
        (2, f64::NAN),
        (2, f64::INFINITY),
        (3, -0.5),
        (3, 0.25),
        (3, -7.5),
        (3, 0.0),
    ];
    for (s, (ep, d)) in rows.iter().enumerate() {
        w.log_step(s as u64 + 1, *ep, *d, 0.0, 0.0, 0.0, &[0.0, 0.0])
            .unwrap();
    }
    w.finish(false).unwrap();
    let run = open(&t);
    let by = td_by_episode(&run).unwrap();
    assert_eq!(by.len(), 3);
    assert_eq!(by[0], 2.0);
    assert!(by[1].is_nan(), "episode 2 has no finite TD");
    assert_eq!(by[2], (0.5 + 0.25 + 7.5 + 0.0) / 4.0);
    let s = td_stats(&run).unwrap();
    assert_eq!(s.mean_abs, (1.0 + 3.0 + 0.5 + 0.25 + 7.5 + 0.0) / 6.0);
    assert_eq!(s.last_episode_mean_abs, by[2]);
    assert_eq!(s.max_abs, 7.5);
    assert_eq!(s.nonfinite, 3);
}

#[test]
fn saturation_counts_steps_at_the_bound_per_episode() {
    let t = tempfile::tempdir().unwrap();
    let mut w = writer(&t);
    let f = 0.98;
    let at = f * BOUND; // exactly the threshold: counts
    let below = 0.979 * BOUND; // does not
    let eps: [(u64, Vec<[f64; 2]>); 3] = [
        // 2 of 4: the first component at +0.98·bound, the second at −0.98·bound
        (
            1,
            vec![[at, 0.0], [below, 0.1], [0.0, -at], [-below, below]],
        ),
        // every step saturated in some component
        (2, vec![[BOUND, 0.0], [0.2, -BOUND], [-at, at]]),
        // 1 of 5
        (
            3,
            vec![
                [0.0, 0.0],
                [below, -below],
                [0.1, 0.2],
                [-0.3, 0.4],
                [0.0, -0.6],
            ],
        ),
    ];
    let mut s = 0;
    for (ep, acts) in &eps {
        for u in acts {
            s += 1;
            w.log_step(s, *ep, 0.0, 0.0, 0.0, 0.0, u).unwrap();
        }
    }
    w.finish(false).unwrap();
    let run = open(&t);
    let sat = saturation(&run, f).unwrap();
    assert_eq!(
        (sat.low.clone(), sat.high.clone()),
        (vec![-BOUND; 2], vec![BOUND; 2])
    );
    assert_eq!(sat.episodes, [1, 2, 3]);
    assert_eq!(sat.per_episode, [0.5, 1.0, 0.2]);
    assert_eq!(sat.final_episode, 0.2);
    // a lower threshold (0.9·bound = 0.45) counts the 0.4895 steps too: ep 1 → 4/4, ep 3 → 2/5
    let low = saturation(&run, 0.9).unwrap();
    assert_eq!(low.per_episode, [1.0, 1.0, 0.4]);
    assert!(saturation(&run, 0.0).is_err());
}

/// The initial actor (a trace row at step 0, before any step) gets the mean |TD| of the first
/// window after it, so the view starts where training did; later rows keep the window ending
/// at their step.
#[test]
fn time_td_actor_starts_at_step_0_with_the_first_window() {
    let t = tempfile::tempdir().unwrap();
    let mut w = writer(&t);
    for s in 1..=12u64 {
        w.log_step(s, 1, 0.5 * s as f64, 0.0, 0.0, 0.0, &[0.0, 0.0])
            .unwrap();
    }
    for (k, s) in [0u64, 4, 8, 12].iter().enumerate() {
        let row: Vec<f64> = (0..PA).map(|i| (i * (k + 1)) as f64 * 0.01).collect();
        w.trace_actor(*s, &row).unwrap();
    }
    w.trace_state(1, &[0.0, 0.0, 0.0], 0.0).unwrap();
    w.finish(false).unwrap();
    let view = time_td_actor(&open(&t), 4).unwrap();
    assert_eq!(view.step, [0, 4, 8, 12]);
    // step 0: steps 1–4 (|TD| 0.5 … 2); step 8: steps 5–8
    assert!(
        (view.mean_abs_td[0] - 1.25).abs() < 1e-12,
        "{}",
        view.mean_abs_td[0]
    );
    assert!((view.mean_abs_td[1] - 1.25).abs() < 1e-12);
    assert!((view.mean_abs_td[2] - 3.25).abs() < 1e-12);
}

/// Episodes of 6 steps whose |TD| depends on the phase: 1 at the first step, 10 at the last (a
/// failure's penalty), 0.1 between. Windows of 4 steps read 0.325 or 2.8 by where they fall
/// (the chapter-4 stabilisers' zigzag); every episode's mean is (1 + 0.4 + 10)/6 = 1.9, and
/// each row gets that of its episode.
#[test]
fn time_td_actor_gives_each_row_its_episodes_mean_td() {
    let t = tempfile::tempdir().unwrap();
    let mut w = writer(&t);
    for s in 1..=24u64 {
        let phase = (s - 1) % 6;
        let td = match phase {
            0 => 1.0,
            5 => -10.0,
            _ => 0.1,
        };
        w.log_step(s, (s - 1) / 6 + 1, td, 0.0, 0.0, 0.0, &[0.0, 0.0])
            .unwrap();
    }
    for (k, s) in (0..=24u64).step_by(4).enumerate() {
        let row: Vec<f64> = (0..PA).map(|i| (i * (k + 1)) as f64 * 0.01).collect();
        w.trace_actor(s, &row).unwrap();
    }
    w.trace_state(1, &[0.0, 0.0, 0.0], 0.0).unwrap();
    w.finish(false).unwrap();
    let run = open(&t);
    let view = time_td_actor(&run, 4).unwrap();
    assert_eq!(view.episode, [1, 1, 2, 2, 3, 4, 4]);
    let (lo, hi) = view
        .mean_abs_td
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(hi / lo > 5.0, "the windows zigzag: {:?}", view.mean_abs_td);
    let by_episode = td_by_episode(&run).unwrap();
    for (k, &v) in view.episode_mean_abs_td.iter().enumerate() {
        assert!((v - 1.9).abs() < 1e-12, "row {k}: {v}");
        assert_eq!(v, by_episode[view.episode[k] as usize - 1]);
    }
}
