//! Losses of a parameter vector and their evaluation over a plane grid (eq. 2.8 / 4.2).
//!
//! A landscape is one [`ParamLoss`] — "the loss of a parameter vector, with a reusable scratch
//! space" — evaluated at w_r + αδ + βη for every grid point. Two losses implement it: the critic
//! match loss [`MatchLoss`] (eq. 2.9 / 4.3) here, and the actor loss
//! [`crate::actor::ActorLoss`] (eq. 4.4). Grid points are independent, so [`eval_grid`]
//! evaluates the grid's rows in parallel; each point's value is computed by the same sequential
//! code whatever the thread count, so the grid is bit-identical for 1 or N threads.

pub use crate::critic::Penalty;
use nn::{MlpSpec, Workspace};
use rayon::prelude::*;

/// The loss of one parameter vector of the network a landscape perturbs.
pub trait ParamLoss: Sync {
    /// Buffers reused across evaluations (one per worker thread).
    type Scratch: Default + Send;
    /// L(w). Must be a deterministic function of `w` alone (the scratch holds no state that
    /// changes the result), summing in a fixed order, so grids are reproducible bit for bit.
    fn eval(&self, w: &[f64], scratch: &mut Self::Scratch) -> f64;
    /// Multiply-adds of one [`ParamLoss::eval`], about: what a grid's work budget counts
    /// (`run::limits`). 0: not known, and the grid is bounded by its memory alone.
    fn work(&self) -> f64 {
        0.0
    }
    /// L(line + b·η) for each b of `betas`, with `w` as room for a point, where
    /// line = center + a·δ: eq. 2.8's point, center + a·δ + b·η, summed left to right, so a
    /// grid row shares its line and the bits are those of [`plane_point`]. `tick` is called
    /// once per finished point. A loss may evaluate the row in another order (or build the
    /// point in another precision) if every value keeps the bits of [`ParamLoss::eval`] at
    /// that point.
    fn eval_row(
        &self,
        line: &[f64],
        eta: &[f64],
        betas: &[f64],
        w: &mut [f64],
        scratch: &mut Self::Scratch,
        tick: &(dyn Fn() + Sync),
    ) -> Vec<f64> {
        betas
            .iter()
            .map(|&b| {
                line_point(line, eta, b, w);
                let l = self.eval(w, scratch);
                tick();
                l
            })
            .collect()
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
    eval_plane(center, delta, alpha, L::Scratch::default, |line, w, s| {
        loss.eval_row(line, eta, beta, w, s, tick)
    })
}

/// The one evaluator of a plane: `row(line, w, scratch)` for each α_i, where line = w_r + α_i δ
/// and `w` is room for a point, in parallel over the rows, concatenated row-major. Each row is
/// computed by the same sequential code whatever the thread count and the rows are joined in
/// order, so any grid built on it (the loss landscapes here, `eval`'s return surfaces) is
/// bit-identical for 1 or N threads. A row that visits line + β_j η with [`line_point`] sees
/// the bits of [`plane_point`].
pub fn eval_plane<T: Send, S: Send>(
    center: &[f64],
    delta: &[f64],
    alpha: &[f64],
    scratch: impl Fn() -> S + Sync + Send,
    row: impl Fn(&[f64], &mut [f64], &mut S) -> Vec<T> + Sync + Send,
) -> Vec<T> {
    let rows: Vec<Vec<T>> = alpha
        .par_iter()
        .map_init(
            || {
                let w = vec![0.0; center.len()];
                (scratch(), w.clone(), w)
            },
            |(s, w, line), &a| {
                for ((l, c), d) in line.iter_mut().zip(center).zip(delta) {
                    *l = c + a * d;
                }
                row(line, w, s)
            },
        )
        .collect();
    rows.into_iter().flatten().collect()
}

/// w ← line + b·η, the point of eq. 2.8 on a grid row's line (center + a·δ).
pub fn line_point(line: &[f64], eta: &[f64], b: f64, w: &mut [f64]) {
    for ((wi, l), e) in w.iter_mut().zip(line).zip(eta) {
        *wi = l + b * e;
    }
}

/// w ← the points (line + b·η) as f32 for each b of `bs` (at most [`POINTS`]), one after
/// the other: one mul, one add and one rounding per element (never fused, so the bits are
/// those of the f64 point cast), in the widest vectors the CPU has. The baseline x86-64 build
/// does it two doubles at a time, and at that it was a fifth of a SAC grid.
fn points_f32(line: &[f64], eta: &[f64], bs: &[f64], w: &mut Vec<f32>) {
    #[inline(always)]
    fn build(line: &[f64], eta: &[f64], bs: &[f64], w: &mut Vec<f32>) {
        let p = line.len();
        w.resize(bs.len() * p, 0.0);
        if let &[b0, b1] = bs {
            let (w0, w1) = w.split_at_mut(p);
            for ((l, e), (o0, o1)) in line.iter().zip(eta).zip(w0.iter_mut().zip(w1)) {
                *o0 = (l + b0 * e) as f32;
                *o1 = (l + b1 * e) as f32;
            }
            return;
        }
        for (wk, b) in w.chunks_exact_mut(p).zip(bs) {
            for ((wi, l), e) in wk.iter_mut().zip(line).zip(eta) {
                *wi = (l + b * e) as f32;
            }
        }
    }
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        unsafe fn avx512(line: &[f64], eta: &[f64], bs: &[f64], w: &mut Vec<f32>) {
            build(line, eta, bs, w)
        }
        #[target_feature(enable = "avx2")]
        unsafe fn avx2(line: &[f64], eta: &[f64], bs: &[f64], w: &mut Vec<f32>) {
            build(line, eta, bs, w)
        }
        // SAFETY: each runs only where the CPU has its feature.
        if is_x86_feature_detected!("avx512f") {
            return unsafe { avx512(line, eta, bs, w) };
        }
        if is_x86_feature_detected!("avx2") {
            return unsafe { avx2(line, eta, bs, w) };
        }
    }
    build(line, eta, bs, w)
}

/// w ← center + a·δ + b·η (eq. 2.8).
pub fn plane_point(center: &[f64], delta: &[f64], eta: &[f64], a: f64, b: f64, w: &mut [f64]) {
    for ((wi, c), (d, e)) in w.iter_mut().zip(center).zip(delta.iter().zip(eta)) {
        *wi = c + a * d + b * e;
    }
}

/// The critic match loss (eq. 2.9 / 4.3): L(w) = coefficient · Σ_i mean over the reference
/// batch of (J(x, u; w_i) − y)², with y frozen (in general of ρ_b(output), [`Penalty`]: a
/// value function's clipped residual, DQN's Huber of its action's value), over `critics` critics of one shape whose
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
    /// each sample's output read and penalised ([`Penalty::default`]: the one output, squared)
    pub penalty: Penalty,
}

impl MatchLoss<'_> {
    /// Σ over the reference batch of (J(x, u; w) − y)² / M for one critic's f64 parameters.
    fn critic_f64(&self, w: &[f64], ws: &mut Workspace<f64>) -> f64 {
        let m = self.len();
        let y = self.spec.forward(w, &self.inputs, m, ws);
        let mut sum = 0.0;
        for (b, t) in self.targets.iter().enumerate() {
            sum += self.penalty.value(b, y[self.penalty.at(b)], *t);
        }
        sum / m as f64
    }

    /// The same for one critic's f32 parameters, the network in f32, the squared errors in
    /// f64 (`x32` the inputs in f32).
    fn critic_f32(&self, w: &[f32], x32: &[f32], ws: &mut Workspace<f32>) -> f64 {
        let m = self.len();
        let y = self.spec.forward(w, x32, m, ws);
        let mut sum = 0.0;
        for (b, t) in self.targets.iter().enumerate() {
            sum += self.penalty.value(b, y[self.penalty.at(b)] as f64, *t);
        }
        sum / m as f64
    }

    fn inputs_f32(&self, s: &mut MatchScratch) {
        if s.x32.len() != self.inputs.len() {
            s.x32 = self.inputs.iter().map(|&v| v as f32).collect();
        }
    }
}

/// Buffers of [`MatchLoss`]: both precisions' workspaces and the f32 copies.
#[derive(Default)]
pub struct MatchScratch {
    ws: Workspace<f64>,
    ws32: Workspace<f32>,
    w32: Vec<f32>,
    x32: Vec<f32>,
    /// [`POINTS`] f32 points of one critic, built in one pass over its line and η.
    points: Vec<f32>,
}

/// Points of a row built per pass over a critic's line and η in f32 grids: each pass reads
/// 16 bytes per parameter from L2, where the work per point is a few instructions. Measured on
/// SB3's twin critics (2 × 67 329 parameters): 2 points a pass beat 1 and 4 (four points'
/// buffers no longer fit in L2 beside the line, η and the forward).
const POINTS: usize = 2;

/// L(w) is summed critic by critic in index order, coefficient · (0 + L₁ + L₂ + …): the same
/// bits on any thread, and for one critic with coefficient 1 the bits of the plain mean.
impl ParamLoss for MatchLoss<'_> {
    type Scratch = MatchScratch;

    fn work(&self) -> f64 {
        // each critic's forward over the batch
        (self.len() * self.spec.n_params()) as f64
    }

    fn eval(&self, w: &[f64], s: &mut MatchScratch) -> f64 {
        let mut total = 0.0;
        for wi in w.chunks_exact(w.len() / self.critics) {
            total += if self.f32 {
                self.inputs_f32(s);
                s.w32.clear();
                s.w32.extend(wi.iter().map(|&v| v as f32));
                self.critic_f32(&s.w32, &s.x32, &mut s.ws32)
            } else {
                self.critic_f64(wi, &mut s.ws)
            };
        }
        self.coefficient * total
    }

    /// Critic by critic over the row: one critic's line and η (2 × 0.5 MiB for SB3's) stay in
    /// L2 across the row's points, where a point at a time read both critics' (2 MiB, from L3:
    /// a quarter of a grid). Each point's total still adds its critics in index order, so its
    /// bits are those of `eval`. In f32 the point is built in f32 straight away: the same
    /// rounding of the same f64 sum as eq. 2.8's point cast afterwards.
    fn eval_row(
        &self,
        line: &[f64],
        eta: &[f64],
        betas: &[f64],
        w: &mut [f64],
        s: &mut MatchScratch,
        tick: &(dyn Fn() + Sync),
    ) -> Vec<f64> {
        let p = line.len() / self.critics;
        let mut total = vec![0.0; betas.len()];
        if self.f32 {
            self.inputs_f32(s);
        }
        for (c, (l, e)) in line.chunks_exact(p).zip(eta.chunks_exact(p)).enumerate() {
            let last = c + 1 == self.critics;
            if self.f32 {
                for (t, b) in total.chunks_mut(POINTS).zip(betas.chunks(POINTS)) {
                    points_f32(l, e, b, &mut s.points);
                    for (t, wi) in t.iter_mut().zip(s.points.chunks_exact(p)) {
                        *t += self.critic_f32(wi, &s.x32, &mut s.ws32);
                        if last {
                            tick();
                        }
                    }
                }
                continue;
            }
            for (t, &b) in total.iter_mut().zip(betas) {
                line_point(l, e, b, &mut w[..p]);
                *t += self.critic_f64(&w[..p], &mut s.ws);
                if last {
                    tick();
                }
            }
        }
        total.iter().map(|t| self.coefficient * t).collect()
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
