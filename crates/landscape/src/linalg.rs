//! The little dense linear algebra the landscapes need: two symmetric eigensolvers (cyclic
//! Jacobi, and Householder tridiagonalisation with implicit QR for large matrices; both
//! sequential and so bit-reproducible), a small linear solve, dot products.

/// Eigen-decomposition of the symmetric `n × n` row-major matrix `a`: eigenvalues sorted in
/// descending order, eigenvectors as the matching columns of the returned `n × n` matrix.
pub fn symmetric_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let scale: f64 = a
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt()
        .max(f64::MIN_POSITIVE);
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        if off.sqrt() <= 1e-15 * scale {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq.abs() <= 1e-300 {
                    continue;
                }
                let (app, aqq) = (a[p * n + p], a[q * n + q]);
                let theta = (aqq - app) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| a[j * n + j].total_cmp(&a[i * n + i]));
    let values = order.iter().map(|&i| a[i * n + i]).collect();
    let mut vectors = vec![0.0; n * n];
    for (col, &i) in order.iter().enumerate() {
        for k in 0..n {
            vectors[k * n + col] = v[k * n + i];
        }
    }
    (values, vectors)
}

/// As [`symmetric_eigen`], by Householder reduction to a tridiagonal T = Qᵀ A Q and implicit
/// symmetric QR steps with Wilkinson's shift on T (Golub & Van Loan §8.3): O(n³) once, where
/// cyclic Jacobi is O(n³) per sweep (a 201 × 201 Gram matrix: 0.25 s by Jacobi). Q is kept
/// transposed, so both phases update contiguous rows.
pub fn tridiagonal_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a = a.to_vec();
    // qt = Qᵀ, its rows the basis vectors
    let mut qt = vec![0.0; n * n];
    for i in 0..n {
        qt[i * n + i] = 1.0;
    }
    let (mut v, mut w) = (vec![0.0; n], vec![0.0; n]);
    // Householder: H_k = I − 2 v vᵀ zeroes row (and column) k beyond k + 1; A ← H A H
    for k in 0..n.saturating_sub(2) {
        let x = &a[k * n + k + 1..(k + 1) * n];
        let xn = norm(x);
        if xn == 0.0 {
            continue;
        }
        let alpha = if x[0] > 0.0 { -xn } else { xn };
        let v = &mut v[k + 1..];
        v.copy_from_slice(x);
        v[0] -= alpha;
        let vn = norm(v);
        if vn == 0.0 {
            continue;
        }
        v.iter_mut().for_each(|e| *e /= vn);
        // p = A v on the trailing block, then w = p − (vᵀp) v: H A H = A − 2 v wᵀ − 2 w vᵀ
        let w = &mut w[k + 1..];
        for (i, wi) in w.iter_mut().enumerate() {
            *wi = dot(&a[(k + 1 + i) * n + k + 1..(k + 2 + i) * n], v);
        }
        let vp = dot(v, w);
        w.iter_mut()
            .zip(v.iter())
            .for_each(|(wi, vi)| *wi -= vp * vi);
        for i in 0..n - k - 1 {
            let row = &mut a[(k + 1 + i) * n + k + 1..(k + 2 + i) * n];
            let (vi, wi) = (v[i], w[i]);
            for ((r, vj), wj) in row.iter_mut().zip(v.iter()).zip(w.iter()) {
                *r -= 2.0 * (vi * wj + wi * vj);
            }
        }
        a[k * n + k + 1] = alpha;
        a[(k + 1) * n + k] = alpha;
        for j in k + 2..n {
            a[k * n + j] = 0.0;
            a[j * n + k] = 0.0;
        }
        // Q ← Q H_k, i.e. Qᵀ ← H_k Qᵀ on rows k + 1..: rows −= 2 v (vᵀ rows)
        let mut u = vec![0.0; n];
        for (i, vi) in v.iter().enumerate() {
            let row = &qt[(k + 1 + i) * n..(k + 2 + i) * n];
            u.iter_mut().zip(row).for_each(|(uj, r)| *uj += vi * r);
        }
        for (i, vi) in v.iter().enumerate() {
            let row = &mut qt[(k + 1 + i) * n..(k + 2 + i) * n];
            row.iter_mut()
                .zip(&u)
                .for_each(|(r, uj)| *r -= 2.0 * vi * uj);
        }
    }
    let mut d: Vec<f64> = (0..n).map(|i| a[i * n + i]).collect();
    let mut e: Vec<f64> = (0..n.saturating_sub(1))
        .map(|i| a[(i + 1) * n + i])
        .collect();
    // column c of Qᵀ, rotated along
    let mut cols: Vec<Vec<f64>> = (0..n)
        .map(|c| (0..n).map(|k| qt[k * n + c]).collect())
        .collect();
    tridiagonal_qr(&mut d, &mut e, &mut cols);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| d[j].total_cmp(&d[i]));
    let values = order.iter().map(|&i| d[i]).collect();
    let mut vectors = vec![0.0; n * n];
    for (col, &i) in order.iter().enumerate() {
        for k in 0..n {
            vectors[k * n + col] = cols[k][i];
        }
    }
    (values, vectors)
}

/// The eigenvalues of the symmetric tridiagonal matrix with diagonal `d` and off-diagonal `e`
/// (descending), and components `comps` of their unit eigenvectors: `rows[r][i]` is component
/// `comps[r]` of eigenvector i. O(n²) per tracked component, where the whole eigenvector matrix
/// costs O(n³): Lanczos needs only the first and last components (quadrature weights, residual
/// bounds).
pub fn tridiagonal_values(d: &[f64], e: &[f64], comps: &[usize]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = d.len();
    let (mut d, mut e) = (d.to_vec(), e[..n.saturating_sub(1)].to_vec());
    let mut z: Vec<Vec<f64>> = comps
        .iter()
        .map(|&c| (0..n).map(|k| f64::from(u8::from(k == c))).collect())
        .collect();
    tridiagonal_qr(&mut d, &mut e, &mut z);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| d[j].total_cmp(&d[i]));
    let rows = z
        .iter()
        .map(|r| order.iter().map(|&i| r[i]).collect())
        .collect();
    (order.iter().map(|&i| d[i]).collect(), rows)
}

/// Implicit symmetric QR with Wilkinson's shift on the tridiagonal (d, e) (Golub & Van Loan
/// §8.3): d ends as the eigenvalues, unsorted. Each rotation R on (k, k + 1), Qᵀ ← R Qᵀ, is
/// applied to entries k, k + 1 of every vector of `z` (each a column of Qᵀ).
fn tridiagonal_qr(d: &mut [f64], e: &mut [f64], z: &mut [Vec<f64>]) {
    let n = d.len();
    // deflate negligible e[i], then sweep a shifted step over the lowest unreduced block
    // [l, m], chasing the bulge down with Givens rotations
    let mut m = n.saturating_sub(1);
    let mut steps = 0;
    while m > 0 && steps < 64 * n {
        for i in 0..m {
            if e[i].abs() <= f64::EPSILON * (d[i].abs() + d[i + 1].abs()) {
                e[i] = 0.0;
            }
        }
        if e[m - 1] == 0.0 {
            m -= 1;
            continue;
        }
        let mut l = m - 1;
        while l > 0 && e[l - 1] != 0.0 {
            l -= 1;
        }
        steps += 1;
        // Wilkinson's shift: the eigenvalue of T's trailing 2 × 2 nearer to d[m]
        let delta = (d[m - 1] - d[m]) / 2.0;
        let sgn = if delta >= 0.0 { 1.0 } else { -1.0 };
        let mu = d[m] - e[m - 1] * e[m - 1] / (delta + sgn * delta.hypot(e[m - 1]));
        let (mut x, mut zz) = (d[l] - mu, e[l]);
        for k in l..m {
            // R = [[c, s], [−s, c]] on (k, k + 1) maps (x, z) to (r, 0); T ← R T Rᵀ
            let r = x.hypot(zz);
            let (c, s) = if r == 0.0 {
                (1.0, 0.0)
            } else {
                (x / r, zz / r)
            };
            if k > l {
                e[k - 1] = r;
            }
            let (dk, ek, dk1) = (d[k], e[k], d[k + 1]);
            d[k] = c * c * dk + 2.0 * c * s * ek + s * s * dk1;
            d[k + 1] = s * s * dk - 2.0 * c * s * ek + c * c * dk1;
            e[k] = c * s * (dk1 - dk) + (c * c - s * s) * ek;
            if k + 1 < m {
                zz = s * e[k + 1];
                e[k + 1] *= c;
            }
            x = e[k];
            for col in z.iter_mut() {
                let (vp, vq) = (col[k], col[k + 1]);
                col[k] = c * vp + s * vq;
                col[k + 1] = -s * vp + c * vq;
            }
        }
    }
}

/// Solve the `n × n` system `a x = b` by Gaussian elimination with partial pivoting; `None` when
/// singular.
pub fn solve(a: &[f64], b: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut m = a.to_vec();
    let mut x = b.to_vec();
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| m[i * n + col].abs().total_cmp(&m[j * n + col].abs()))?;
        if m[piv * n + col].abs() < 1e-300 {
            return None;
        }
        if piv != col {
            for k in 0..n {
                m.swap(piv * n + k, col * n + k);
            }
            x.swap(piv, col);
        }
        for r in col + 1..n {
            let f = m[r * n + col] / m[col * n + col];
            for k in col..n {
                m[r * n + k] -= f * m[col * n + k];
            }
            x[r] -= f * x[col];
        }
    }
    for col in (0..n).rev() {
        let s: f64 = (col + 1..n).map(|k| m[col * n + k] * x[k]).sum();
        x[col] = (x[col] - s) / m[col * n + col];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small LCG in [−0.5, 0.5): the matrices need only be arbitrary, not random.
    fn lcg(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// A dense symmetric n × n matrix of `next()` values.
    fn symmetric(n: usize, next: &mut impl FnMut() -> f64) -> Vec<f64> {
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let x = next();
                a[i * n + j] = x;
                a[j * n + i] = x;
            }
        }
        a
    }

    /// Jacobi on random symmetric matrices of the sizes PCA meets (up to N = 301 snapshots):
    /// V Λ Vᵀ gives A back and VᵀV = I, both to 1e-12 of ‖A‖, the eigenvalues descending.
    #[test]
    fn eigen_reconstructs_and_is_orthonormal() {
        let mut next = lcg(11);
        for n in [2, 3, 10, 40, 120, 301] {
            let a = symmetric(n, &mut next);
            let (vals, v) = symmetric_eigen(&a, n);
            let scale = a.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!(vals.windows(2).all(|w| w[0] >= w[1]), "n = {n}: descending");
            let (mut rec, mut orth) = (0.0f64, 0.0f64);
            for i in 0..n {
                for j in 0..n {
                    let r: f64 = (0..n).map(|k| v[i * n + k] * vals[k] * v[j * n + k]).sum();
                    rec = rec.max((r - a[i * n + j]).abs());
                    let o: f64 = (0..n).map(|k| v[k * n + i] * v[k * n + j]).sum();
                    orth = orth.max((o - if i == j { 1.0 } else { 0.0 }).abs());
                }
            }
            assert!(rec <= 1e-12 * scale, "n = {n}: ‖A − VΛVᵀ‖ {rec:e}");
            assert!(orth <= 1e-12 * n as f64, "n = {n}: ‖VᵀV − I‖ {orth:e}");
        }
    }

    /// ‖A v − λ v‖, ‖VᵀV − I‖ and the eigenvalues against Jacobi's, all relative to ‖A‖.
    fn check_against_jacobi(a: &[f64], n: usize) {
        let (vals, vecs) = tridiagonal_eigen(a, n);
        let (jv, _) = symmetric_eigen(a, n);
        let scale = a.iter().map(|x| x * x).sum::<f64>().sqrt();
        for k in 0..n {
            assert!(
                (vals[k] - jv[k]).abs() <= 1e-12 * scale,
                "λ{k}: {} vs Jacobi {}",
                vals[k],
                jv[k]
            );
            let col: Vec<f64> = (0..n).map(|i| vecs[i * n + k]).collect();
            for i in 0..n {
                let av = dot(&a[i * n..(i + 1) * n], &col);
                assert!(
                    (av - vals[k] * col[i]).abs() <= 1e-12 * scale,
                    "A v{k} ≠ λ v{k} at {i}"
                );
            }
            for j in 0..n {
                let cj: Vec<f64> = (0..n).map(|i| vecs[i * n + j]).collect();
                let want = if j == k { 1.0 } else { 0.0 };
                assert!((dot(&col, &cj) - want).abs() <= 1e-12, "v{k}·v{j}");
            }
        }
    }

    #[test]
    fn tridiagonal_qr_agrees_with_jacobi_and_reconstructs() {
        let mut next = lcg(7);
        // a dense symmetric matrix with eigenvalues of both signs
        let n = 60;
        let a = symmetric(n, &mut next);
        check_against_jacobi(&a, n);
        // a Gram matrix of nearly collinear rows (the PCA case: two large eigenvalues, the rest
        // tiny and clustered)
        let (n, p) = (40, 300);
        let u: Vec<f64> = (0..p).map(|_| next()).collect();
        let w: Vec<f64> = (0..p).map(|_| next()).collect();
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let t = i as f64 / n as f64;
                (0..p)
                    .map(|k| 5.0 * t * u[k] + t.sin() * w[k] + 1e-6 * next())
                    .collect()
            })
            .collect();
        let g: Vec<f64> = (0..n * n)
            .map(|ij| dot(&rows[ij / n], &rows[ij % n]))
            .collect();
        check_against_jacobi(&g, n);
        // already diagonal, with a repeated eigenvalue; 1 × 1 and 2 × 2
        let mut d = vec![0.0; 25];
        for (i, x) in [3.0, 1.0, 3.0, -2.0, 0.0].iter().enumerate() {
            d[i * 5 + i] = *x;
        }
        check_against_jacobi(&d, 5);
        check_against_jacobi(&[4.0], 1);
        check_against_jacobi(&[2.0, 1.0, 1.0, 2.0], 2);
    }

    #[test]
    fn solve_matches_known_solution() {
        let a = [2.0, 1.0, 1.0, 3.0];
        let x = solve(&a, &[3.0, 5.0], 2).unwrap();
        assert!((x[0] - 0.8).abs() < 1e-14 && (x[1] - 1.4).abs() < 1e-14);
        assert!(solve(&[1.0, 2.0, 2.0, 4.0], &[1.0, 1.0], 2).is_none());
    }
}
