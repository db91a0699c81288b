//! Flat-parameter multilayer perceptrons.
//!
//! A network is an [`MlpSpec`] (its shape) plus one flat parameter slice laid out as PyTorch's
//! `nn.Linear` stack: for each layer the weight `[out, in]` row-major, then the bias `[out]`.
//! That flat vector is exactly what a loss landscape perturbs (w_r + αδ + βη, eq. 2.8), and it
//! loads into PyTorch/numpy unchanged. Everything is generic over [`Scalar`] (f32, f64).

use serde::{Deserialize, Serialize};

/// Floating-point type the networks run in.
pub trait Scalar:
    num_traits::Float
    + num_traits::FromPrimitive
    + std::iter::Sum
    + std::ops::AddAssign
    + std::ops::SubAssign
    + std::ops::MulAssign
    + std::fmt::Debug
    + Default
    + Send
    + Sync
    + 'static
{
    fn from_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
}

/// Activation of a layer. `Bipolar` is the bipolar sigmoid (1 − e^{−q})/(1 + e^{−q}) = tanh(q/2)
/// of eq. A.2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    Tanh,
    Relu,
    Identity,
    Bipolar,
}

/// Shape of an MLP. Serialises as the run format's NET object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MlpSpec {
    /// [in, h1, ..., out]
    pub layers: Vec<usize>,
    pub hidden_activation: Activation,
    pub output_activation: Activation,
    /// y = output_scale · output_activation(z)
    pub output_scale: f64,
}

/// Where one layer's parameters sit in the flat vector.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LayerRange {
    pub n_in: usize,
    pub n_out: usize,
    /// weight [n_out, n_in] row-major
    pub weight: std::ops::Range<usize>,
    pub bias: std::ops::Range<usize>,
}

/// Activations kept by [`MlpSpec::forward`] for the vector–Jacobian products. Reused across calls
/// so the hot path does not allocate.
#[derive(Clone, Debug, Default)]
pub struct Workspace<T> {
    _p: std::marker::PhantomData<T>,
}

impl MlpSpec {
    pub fn n_inputs(&self) -> usize;
    pub fn n_outputs(&self) -> usize;
    pub fn n_params(&self) -> usize;
    pub fn layer_ranges(&self) -> Vec<LayerRange>;
    /// PyTorch `nn.Linear` default: weight and bias ~ U(−1/√fan_in, 1/√fan_in).
    pub fn init_pytorch<T: Scalar, R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Vec<T>;
    /// Every parameter ~ U(−bound, bound).
    pub fn init_uniform<T: Scalar, R: rand::Rng + ?Sized>(&self, rng: &mut R, bound: f64) -> Vec<T>;
    /// Batched forward: `x` is [batch, n_inputs] row-major; returns [batch, n_outputs]
    /// (a slice into `ws`). Keeps what [`Self::vjp`] needs in `ws`.
    pub fn forward<'w, T: Scalar>(&self, params: &[T], x: &[T], batch: usize, ws: &'w mut Workspace<T>) -> &'w [T];
    /// Vector–Jacobian product of the last `forward` held in `ws` with `grad_out`
    /// ([batch, n_outputs]): writes (overwrites) ∂/∂params into `grad_params` (len n_params)
    /// and ∂/∂x into `grad_x` ([batch, n_inputs]) when given.
    pub fn vjp<T: Scalar>(&self, params: &[T], ws: &mut Workspace<T>, grad_out: &[T], grad_params: Option<&mut [T]>, grad_x: Option<&mut [T]>);
}

/// Mean squared error over all elements; writes ∂loss/∂pred into `grad`.
pub fn mse<T: Scalar>(pred: &[T], target: &[T], grad: &mut [T]) -> T;
/// Mean Huber loss (PyTorch `HuberLoss(delta)`); writes ∂loss/∂pred into `grad`.
pub fn huber<T: Scalar>(pred: &[T], target: &[T], delta: T, grad: &mut [T]) -> T;
/// PyTorch `clip_grad_norm_`: total L2 norm, scaled by max_norm/(norm+1e-6) when that is < 1.
/// Returns the norm before clipping.
pub fn clip_grad_norm<T: Scalar>(grad: &mut [T], max_norm: T) -> T;

/// Plain SGD: p ← p − lr·g.
#[derive(Clone, Debug)]
pub struct Sgd<T> { pub lr: T }
impl<T: Scalar> Sgd<T> { pub fn step(&self, params: &mut [T], grad: &[T]); }

/// Adam with PyTorch semantics (no weight decay, no amsgrad).
#[derive(Clone, Debug)]
pub struct Adam<T> { pub lr: T, pub beta1: T, pub beta2: T, pub eps: T, pub m: Vec<T>, pub v: Vec<T>, pub t: u64 }
impl<T: Scalar> Adam<T> {
    /// PyTorch defaults betas (0.9, 0.999), eps 1e-8.
    pub fn new(n_params: usize, lr: T) -> Self;
    pub fn step(&mut self, params: &mut [T], grad: &[T]);
}
