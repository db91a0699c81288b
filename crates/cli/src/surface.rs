//! `rlscape surface`: the return surface of a run's policy on its actor landscape's plane, or
//! with `--scan gradient` Sullivan et al.'s scan; the work is `sweep::surfaces`'.

use crate::args::{Scan, SurfaceArgs};
use anyhow::Result;

pub fn run(a: SurfaceArgs) -> Result<()> {
    let opts = eval::surface::SurfaceOptions {
        plane: landscape::Options {
            directions: a.directions,
            reference: a.reference.clone(),
            grid: a.grid,
            seed: a.seed,
            ..Default::default()
        },
        episodes: a.episodes,
        spread: a.spread,
        horizon: a.horizon,
    };
    let line = match a.scan {
        Some(Scan::Gradient) => {
            sweep::surfaces::scan(&a.run, Some(&a.out), &opts, a.max_step, true)?.1
        }
        None => sweep::surfaces::surface(&a.run, Some(&a.out), &opts, true)?.1,
    };
    println!("{line}");
    Ok(())
}
