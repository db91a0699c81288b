//! Issue 15's suspected bug, refuted: torque saturation on a SAC run. A SAC actor's output is
//! a ∈ [−1, 1] (its `output_scale` is 1), while steps.csv logs the applied u = u_max·a; the
//! saturation view takes its bound from the run's action space (the plant's u_max), so its
//! fraction is the one counted here by hand from steps.csv against the plant's own bound.

mod common;
use common::ok;

#[test]
fn saturation_of_a_sac_run_is_counted_against_the_plants_bound() {
    let t = tempfile::tempdir().unwrap();
    let dir = t.path().join("sac");
    let cfg = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/ch3-sac-spacecraft.toml"
    );
    ok(&[
        "train",
        cfg,
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "sac.total_steps=1500",
        "--set",
        "sac.hidden=16",
        "--set",
        "sac.snapshot_every=500",
        "--set",
        "sac.reference_steps=[]",
        "--no-figures",
    ]);
    let run = run::Run::open(&dir).unwrap();
    let plant = run.manifest.plant.as_ref().unwrap();
    let u_max = plant.action_bound();
    assert!(
        u_max != 1.0,
        "a plant whose bound differs from the actor's output scale"
    );
    assert_eq!(run.analysis().networks.actor.mlp.output_scale, 1.0);
    // by hand: steps.csv's last columns are u1..um, in the plant's units
    let text = std::fs::read_to_string(dir.join("steps.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (ep_col, u_cols): (usize, Vec<usize>) = (
        head.iter().position(|h| *h == "episode").unwrap(),
        (0..head.len())
            .filter(|&k| head[k].starts_with('u'))
            .collect(),
    );
    assert_eq!(u_cols.len(), 3);
    let mut per: Vec<(u64, usize, usize)> = vec![];
    let mut any_near = 0;
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let ep: u64 = f[ep_col].parse().unwrap();
        let u: Vec<f64> = u_cols.iter().map(|&k| f[k].parse().unwrap()).collect();
        assert!(
            u.iter().all(|v| v.abs() <= u_max),
            "applied torques within the plant's bound"
        );
        let hit = u.iter().any(|v| v.abs() >= 0.98 * u_max);
        any_near += usize::from(u.iter().any(|v| v.abs() >= 0.98 && v.abs() < 0.98 * u_max));
        match per.last_mut() {
            Some((e, n, h)) if *e == ep => {
                *n += 1;
                *h += usize::from(hit);
            }
            _ => per.push((ep, 1, usize::from(hit))),
        }
    }
    // the run tells the two bounds apart: some steps sit between 0.98 and 0.98·u_max
    assert!(
        any_near > 0,
        "a bound of 1 would count steps that this one does not"
    );
    let want: Vec<f64> = per.iter().map(|&(_, n, h)| h as f64 / n as f64).collect();
    let sat = landscape::views::saturation(&run, 0.98).unwrap();
    assert_eq!(sat.episodes, per.iter().map(|p| p.0).collect::<Vec<_>>());
    assert_eq!(sat.per_episode, want);
    assert_eq!(sat.high, vec![u_max; 3]);
}
