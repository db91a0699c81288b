//! Losses with their gradients, and PyTorch's gradient-norm clipping.

use crate::{cst, Scalar};

/// Mean squared error over all elements; writes ∂loss/∂pred into `grad`.
pub fn mse<T: Scalar>(pred: &[T], target: &[T], grad: &mut [T]) -> T {
    assert!(
        pred.len() == target.len() && pred.len() == grad.len(),
        "mse: length mismatch"
    );
    let n = cst::<T>(pred.len() as f64);
    let two_over_n = cst::<T>(2.0) / n;
    let mut sum = T::zero();
    for ((g, &p), &t) in grad.iter_mut().zip(pred).zip(target) {
        let d = p - t;
        sum += d * d;
        *g = two_over_n * d;
    }
    sum / n
}

/// Mean Huber loss (PyTorch `HuberLoss(delta)`); writes ∂loss/∂pred into `grad`.
///
/// Per element 0.5·d² for |d| ≤ delta, else delta·(|d| − 0.5·delta); both branches agree in
/// value and slope at |d| = delta, so which side the boundary goes to does not matter.
pub fn huber<T: Scalar>(pred: &[T], target: &[T], delta: T, grad: &mut [T]) -> T {
    assert!(
        pred.len() == target.len() && pred.len() == grad.len(),
        "huber: length mismatch"
    );
    let n = cst::<T>(pred.len() as f64);
    let half = cst::<T>(0.5);
    let mut sum = T::zero();
    for ((g, &p), &t) in grad.iter_mut().zip(pred).zip(target) {
        let d = p - t;
        if d.abs() <= delta {
            sum += half * d * d;
            *g = d / n;
        } else {
            sum += delta * (d.abs() - half * delta);
            *g = delta * d.signum() / n;
        }
    }
    sum / n
}

/// PyTorch `clip_grad_norm_`: total L2 norm, scaled by max_norm/(norm+1e-6) when that is < 1.
/// Returns the norm before clipping.
pub fn clip_grad_norm<T: Scalar>(grad: &mut [T], max_norm: T) -> T {
    let norm = grad.iter().map(|&g| g * g).sum::<T>().sqrt();
    let coef = max_norm / (norm + cst::<T>(1e-6));
    if coef < T::one() {
        grad.iter_mut().for_each(|g| *g *= coef);
    }
    norm
}

/// [`clip_grad_norm`] with the squared norm summed in 64 interleaved lanes (as vectorised
/// reductions, PyTorch's among them, do) instead of left to right: the compiler can vectorise
/// it, so it is several times faster on long vectors, and it rounds differently from the
/// sequential sum.
pub fn clip_grad_norm_lanes<T: Scalar>(grad: &mut [T], max_norm: T) -> T {
    let mut sq = T::zero();
    crate::kernels::sum_squares(grad, &mut sq);
    let norm = sq.sqrt();
    let coef = max_norm / (norm + cst::<T>(1e-6));
    if coef < T::one() {
        grad.iter_mut().for_each(|g| *g *= coef);
    }
    norm
}
