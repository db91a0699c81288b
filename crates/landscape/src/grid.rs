//! The critic match loss (eq. 2.9 / 4.3) and its evaluation over a plane grid.
//!
//! L(w) = mean over the reference batch of (J(x, u; w) − y)², with y frozen. Grid points are
//! independent, so they are evaluated in parallel; each point's value is computed by the same
//! sequential code whatever the thread count, so the grid is bit-identical for 1 or N threads.

use nn::{MlpSpec, Workspace};
use rayon::prelude::*;

/// The fixed data of a match loss: network inputs [M, n_in] and frozen targets [M].
pub struct MatchLoss<'a> {
    pub spec: &'a MlpSpec,
    pub inputs: Vec<f64>,
    pub targets: Vec<f64>,
}

impl MatchLoss<'_> {
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// L(w) for one parameter vector.
    pub fn eval(&self, w: &[f64], ws: &mut Workspace<f64>) -> f64 {
        let m = self.len();
        let y = self.spec.forward(w, &self.inputs, m, ws);
        // Summed in index order: the same bits on any thread.
        let mut s = 0.0;
        for (p, t) in y.iter().zip(&self.targets) {
            let d = p - t;
            s += d * d;
        }
        s / m as f64
    }

    /// L over the grid w_r + α_i δ + β_j η (eq. 2.8), row-major [i][j]. `tick` is called once
    /// per finished grid point (for a progress bar).
    pub fn grid(
        &self,
        center: &[f64],
        delta: &[f64],
        eta: &[f64],
        alpha: &[f64],
        beta: &[f64],
        tick: &(dyn Fn() + Sync),
    ) -> Vec<f64> {
        let nb = beta.len();
        (0..alpha.len() * nb)
            .into_par_iter()
            .map_init(
                || (Workspace::default(), vec![0.0; center.len()]),
                |(ws, w), k| {
                    let (a, b) = (alpha[k / nb], beta[k % nb]);
                    for ((wi, c), (d, e)) in w.iter_mut().zip(center).zip(delta.iter().zip(eta)) {
                        *wi = c + a * d + b * e;
                    }
                    let l = self.eval(w, ws);
                    tick();
                    l
                },
            )
            .collect()
    }
}

/// `n` evenly spaced values over [−half, half] (n odd puts 0 exactly on the grid).
pub fn axis(half: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![0.0];
    }
    // symmetric by construction: the middle value is exactly 0 and ±ends are exactly ±half
    (0..n)
        .map(|i| half * (2.0 * i as f64 - (n - 1) as f64) / (n - 1) as f64)
        .collect()
}
