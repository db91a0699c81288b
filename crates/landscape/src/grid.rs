//! Losses of a parameter vector and their evaluation over a plane grid (eq. 2.8 / 4.2).
//!
//! A landscape is one [`ParamLoss`] — "the loss of a parameter vector, with a reusable scratch
//! space" — evaluated at w_r + αδ + βη for every grid point. Two losses implement it: the critic
//! match loss [`MatchLoss`] (eq. 2.9 / 4.3) here, and the actor loss
//! [`crate::actor::ActorLoss`] (eq. 4.4). Grid points are independent, so [`eval_grid`]
//! evaluates the grid's rows in parallel; each point's value is computed by the same sequential
//! code whatever the thread count, so the grid is bit-identical for 1 or N threads.

use nn::{MlpSpec, Workspace};
use rayon::prelude::*;

/// The loss of one parameter vector of the network a landscape perturbs.
pub trait ParamLoss: Sync {
    /// Buffers reused across evaluations (one per worker thread).
    type Scratch: Default + Send;
    /// L(w). Must be a deterministic function of `w` alone (the scratch holds no state that
    /// changes the result), summing in a fixed order, so grids are reproducible bit for bit.
    fn eval(&self, w: &[f64], scratch: &mut Self::Scratch) -> f64;
    /// L(line + b·η) with `w` as room for the point, where line = center + a·δ: eq. 2.8's
    /// point, center + a·δ + b·η, is summed left to right, so a grid row shares its line and
    /// the bits are those of [`plane_point`]. A loss that evaluates in another precision may
    /// build the point there directly, with the same bits.
    fn eval_line(
        &self,
        line: &[f64],
        eta: &[f64],
        b: f64,
        w: &mut [f64],
        scratch: &mut Self::Scratch,
    ) -> f64 {
        line_point(line, eta, b, w);
        self.eval(w, scratch)
    }
    /// Number of samples the loss averages over (the reference batch or the probe set).
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// L over the grid w_r + α_i δ + β_j η (eq. 2.8 / 4.2), row-major [i][j], in parallel over the
/// rows (each row's line w_r + α_i δ computed once; a 2×67 329-parameter point read three f64
/// vectors where it now reads two). `tick` is called once per finished grid point (for a
/// progress bar).
pub fn eval_grid<L: ParamLoss + ?Sized>(
    loss: &L,
    center: &[f64],
    delta: &[f64],
    eta: &[f64],
    alpha: &[f64],
    beta: &[f64],
    tick: &(dyn Fn() + Sync),
) -> Vec<f64> {
    let rows: Vec<Vec<f64>> = alpha
        .par_iter()
        .map_init(
            || {
                let w = vec![0.0; center.len()];
                (L::Scratch::default(), w.clone(), w)
            },
            |(s, w, line), &a| {
                for ((l, c), d) in line.iter_mut().zip(center).zip(delta) {
                    *l = c + a * d;
                }
                beta.iter()
                    .map(|&b| {
                        let l = loss.eval_line(line, eta, b, w, s);
                        tick();
                        l
                    })
                    .collect()
            },
        )
        .collect();
    rows.concat()
}

/// w ← line + b·η, the point of eq. 2.8 on a grid row's line (center + a·δ).
fn line_point(line: &[f64], eta: &[f64], b: f64, w: &mut [f64]) {
    for ((wi, l), e) in w.iter_mut().zip(line).zip(eta) {
        *wi = l + b * e;
    }
}

/// w ← center + a·δ + b·η (eq. 2.8).
pub fn plane_point(center: &[f64], delta: &[f64], eta: &[f64], a: f64, b: f64, w: &mut [f64]) {
    for ((wi, c), (d, e)) in w.iter_mut().zip(center).zip(delta.iter().zip(eta)) {
        *wi = c + a * d + b * e;
    }
}

/// The critic match loss (eq. 2.9 / 4.3): L(w) = coefficient · Σ_i mean over the reference
/// batch of (J(x, u; w_i) − y)², with y frozen, over `critics` critics of one shape whose
/// parameters w = [w_1, …, w_k] lie side by side (the run's analysis section says which and
/// the coefficient: ADHDP and the thesis's SAC one critic and 1, SB3's SAC two and ½). Network
/// inputs [M, n_in] and targets [M].
///
/// `f32`: evaluate the network in single precision, the precision a run trained in f32 (SAC's
/// default) computed its critic in; the squared errors are summed in f64 either way.
pub struct MatchLoss<'a> {
    pub spec: &'a MlpSpec,
    pub inputs: Vec<f64>,
    pub targets: Vec<f64>,
    pub f32: bool,
    pub critics: usize,
    pub coefficient: f64,
}

impl MatchLoss<'_> {
    /// The loss of the f64 parameters `w`: summed in index order, critic by critic (the same
    /// bits on any thread, and for one critic with coefficient 1 the bits of the plain mean).
    fn eval_f64(&self, w: &[f64], s: &mut MatchScratch) -> f64 {
        let m = self.len();
        let mut total = 0.0;
        for wi in w.chunks_exact(w.len() / self.critics) {
            let y = self.spec.forward(wi, &self.inputs, m, &mut s.ws);
            let mut sum = 0.0;
            for (p, t) in y.iter().zip(&self.targets) {
                let d = p - t;
                sum += d * d;
            }
            total += sum / m as f64;
        }
        self.coefficient * total
    }

    /// The loss of the f32 parameters in `s.w32`, the network in f32, the squared errors in f64.
    fn eval_f32(&self, s: &mut MatchScratch) -> f64 {
        let m = self.len();
        if s.x32.len() != self.inputs.len() {
            s.x32 = self.inputs.iter().map(|&v| v as f32).collect();
        }
        let p = s.w32.len() / self.critics;
        let mut total = 0.0;
        for i in 0..self.critics {
            let y = self
                .spec
                .forward(&s.w32[i * p..(i + 1) * p], &s.x32, m, &mut s.ws32);
            let mut sum = 0.0;
            for (p, t) in y.iter().zip(&self.targets) {
                let d = *p as f64 - t;
                sum += d * d;
            }
            total += sum / m as f64;
        }
        self.coefficient * total
    }
}

/// Buffers of [`MatchLoss`]: both precisions' workspaces and the f32 copies.
#[derive(Default)]
pub struct MatchScratch {
    ws: Workspace<f64>,
    ws32: Workspace<f32>,
    w32: Vec<f32>,
    x32: Vec<f32>,
}

impl ParamLoss for MatchLoss<'_> {
    type Scratch = MatchScratch;

    fn eval(&self, w: &[f64], s: &mut MatchScratch) -> f64 {
        if self.f32 {
            s.w32.clear();
            s.w32.extend(w.iter().map(|&v| v as f32));
            self.eval_f32(s)
        } else {
            self.eval_f64(w, s)
        }
    }

    fn eval_line(
        &self,
        line: &[f64],
        eta: &[f64],
        b: f64,
        w: &mut [f64],
        s: &mut MatchScratch,
    ) -> f64 {
        if !self.f32 {
            line_point(line, eta, b, w);
            return self.eval_f64(w, s);
        }
        // the point in f32 straight away: the same rounding of the same f64 sum as eq. 2.8's
        // point cast afterwards, without writing and reading it in f64
        s.w32.clear();
        s.w32
            .extend(line.iter().zip(eta).map(|(l, e)| (l + b * e) as f32));
        self.eval_f32(s)
    }

    fn len(&self) -> usize {
        self.targets.len()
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
