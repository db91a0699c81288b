//! The off-policy learners' replay buffer (SAC, TD3), with what they share of their settings:
//! the networks' dtype and where reference batches come from.

use nn::Scalar;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

fn c<T: Scalar>(v: f64) -> T {
    <T as Scalar>::from_f64(v)
}

/// Floating-point type of the networks and the replay buffer (the plant always runs in f64).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dtype {
    F32,
    F64,
}

/// Where reference batches come from (SPEC §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceSource {
    /// a deterministic rollout of the policy at that point (thesis §3.4.1)
    Rollout,
    /// the replay buffer at that point (thesis §3.2.3)
    Replay,
}

/// A batch of transitions, row-major: obs and next_obs [B, n_obs], actions and next_noise (the
/// ε drawn for a′ at s′) [B, m], rewards and dones [B].
#[derive(Clone, Copy, Debug)]
pub struct Transitions<'a, T> {
    pub obs: &'a [T],
    pub actions: &'a [T],
    pub rewards: &'a [T],
    pub next_obs: &'a [T],
    pub dones: &'a [T],
    pub next_noise: &'a [T],
}

/// Circular replay buffer of (s, a, r, s′, done) in the network dtype; `done` is termination
/// only, a time-limit truncation stores done = 0 (SB3's `handle_timeout_termination`).
pub struct ReplayBuffer<T> {
    n_obs: usize,
    n_act: usize,
    cap: usize,
    len: usize,
    pos: usize,
    obs: Vec<T>,
    actions: Vec<T>,
    rewards: Vec<T>,
    next_obs: Vec<T>,
    dones: Vec<T>,
}

/// A gathered minibatch, row-major, with the standard-normal draws of its step: `eps` for the
/// policy on s (SAC's sample; TD3 has none) and `next_noise` for a′ on s′ (SAC's sample, TD3's
/// target smoothing).
#[derive(Default)]
pub struct Batch<T> {
    pub obs: Vec<T>,
    pub actions: Vec<T>,
    pub rewards: Vec<T>,
    pub next_obs: Vec<T>,
    pub dones: Vec<T>,
    pub eps: Vec<T>,
    pub next_noise: Vec<T>,
}

impl<T> Batch<T> {
    pub fn transitions(&self) -> Transitions<'_, T> {
        Transitions {
            obs: &self.obs,
            actions: &self.actions,
            rewards: &self.rewards,
            next_obs: &self.next_obs,
            dones: &self.dones,
            next_noise: &self.next_noise,
        }
    }
}

impl<T: Scalar> ReplayBuffer<T> {
    pub fn new(cap: usize, n_obs: usize, n_act: usize) -> Self {
        // grown as transitions arrive, so a 10⁶ buffer on a 10⁴-step run costs 10⁴ rows
        Self {
            n_obs,
            n_act,
            cap,
            len: 0,
            pos: 0,
            obs: vec![],
            actions: vec![],
            rewards: vec![],
            next_obs: vec![],
            dones: vec![],
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn push(&mut self, s: &[f64], a: &[f64], r: f64, s2: &[f64], done: bool) {
        let (n, m, i) = (self.n_obs, self.n_act, self.pos);
        let put = |v: &mut Vec<T>, w: usize, x: &[f64]| {
            if v.len() < (i + 1) * w {
                v.resize((i + 1) * w, T::zero());
            }
            for (d, &x) in v[i * w..(i + 1) * w].iter_mut().zip(x) {
                *d = c(x);
            }
        };
        put(&mut self.obs, n, s);
        put(&mut self.actions, m, a);
        put(&mut self.rewards, 1, &[r]);
        put(&mut self.next_obs, n, s2);
        put(&mut self.dones, 1, &[if done { 1.0 } else { 0.0 }]);
        self.pos = (self.pos + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }

    /// Transition `i`'s parts (in storage order, i < len).
    pub fn obs(&self, i: usize) -> &[T] {
        &self.obs[i * self.n_obs..(i + 1) * self.n_obs]
    }
    pub fn action(&self, i: usize) -> &[T] {
        &self.actions[i * self.n_act..(i + 1) * self.n_act]
    }
    pub fn reward(&self, i: usize) -> T {
        self.rewards[i]
    }
    pub fn next_obs(&self, i: usize) -> &[T] {
        &self.next_obs[i * self.n_obs..(i + 1) * self.n_obs]
    }
    pub fn done(&self, i: usize) -> T {
        self.dones[i]
    }

    /// Rows `idx` into `b`.
    pub fn gather(&self, idx: &[usize], b: &mut Batch<T>) {
        let (n, m) = (self.n_obs, self.n_act);
        let rows = |src: &[T], w: usize, out: &mut Vec<T>| {
            out.clear();
            for &i in idx {
                out.extend_from_slice(&src[i * w..(i + 1) * w]);
            }
        };
        rows(&self.obs, n, &mut b.obs);
        rows(&self.actions, m, &mut b.actions);
        rows(&self.rewards, 1, &mut b.rewards);
        rows(&self.next_obs, n, &mut b.next_obs);
        rows(&self.dones, 1, &mut b.dones);
    }
}

/// The rows of a reference batch (SPEC §4) into `b`: `size` transitions drawn by `pick` from
/// the replay buffer, or from a deterministic rollout of the policy `act` (state → action in
/// [−1, 1]) from the plant's initial state, in the rollout's order. Returns how many.
pub fn reference_rows<T: Scalar>(
    source: ReferenceSource,
    size: usize,
    plant: &plants::Plant,
    buf: &ReplayBuffer<T>,
    pick: &mut ChaCha8Rng,
    mut act: impl FnMut(&[f64], &mut [f64]),
    b: &mut Batch<T>,
) -> usize {
    let (n, m) = (plant.state_dim(), plant.action_dim());
    match source {
        ReferenceSource::Replay => {
            let k = size.min(buf.len());
            let idx = rand::seq::index::sample(pick, buf.len(), k).into_vec();
            buf.gather(&idx, b);
            k
        }
        ReferenceSource::Rollout => {
            let mut roll = ReplayBuffer::<T>::new(plant.max_steps(), n, m);
            let (mut x, mut a) = (plant.initial_state(), vec![0.0; m]);
            let bound = plant.action_bound();
            for _ in 0..plant.max_steps() {
                act(&x, &mut a);
                let s = x.clone();
                let u: Vec<f64> = a.iter().map(|v| v * bound).collect();
                let o = plant.step(&mut x, &u);
                roll.push(&s, &a, -o.cost, &x, o.failed);
                if o.failed || !x.iter().all(|v| v.is_finite()) {
                    break;
                }
            }
            let k = size.min(roll.len());
            let mut idx = rand::seq::index::sample(pick, roll.len(), k).into_vec();
            idx.sort_unstable();
            roll.gather(&idx, b);
            k
        }
    }
}
