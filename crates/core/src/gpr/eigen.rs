//! Allocation-free symmetric eigen-decomposition for small dense matrices.
//!
//! Householder tridiagonalisation followed by the implicit QL algorithm (EISPACK
//! `tred2`/`tql2`, as in the public-domain JAMA package). Works in caller-provided
//! buffers so the lattice GP can re-decompose its 17×17 factors at every optimiser
//! evaluation without touching the allocator. Tested against nalgebra's `SymmetricEigen`.

// Index loops are the clearest way to write these small dense linear-algebra kernels.
#![allow(clippy::needless_range_loop)]

use super::GprError;

/// Decompose the symmetric `n×n` row-major matrix stored in `v` in place.
///
/// On return `v` holds the orthonormal eigenvectors as **columns** (`v[i*n + k]` is
/// component `i` of eigenvector `k`) and `d[k]` the matching eigenvalue (unsorted).
/// `e` is scratch of length `n`. Only the lower triangle of the input is read. Entries must
/// be below ~1e150 in magnitude (rotations use `sqrt(p² + q²)` instead of `hypot`, which is
/// 10% of the lattice fit time; kernel matrices are bounded by their size).
pub fn sym_eigen(n: usize, v: &mut [f64], d: &mut [f64], e: &mut [f64]) -> Result<(), GprError> {
    if v.len() < n * n || d.len() < n || e.len() < n {
        return Err(GprError::LengthMismatch {
            what: "eigen buffers",
            expected: n * n,
            got: v.len(),
        });
    }
    if n == 0 {
        return Ok(());
    }
    if v[..n * n].iter().any(|x| !x.is_finite()) {
        return Err(GprError::NonFinite("matrix for eigen-decomposition"));
    }
    // Symmetrise from the lower triangle (JAMA's tred2 reads both).
    for i in 0..n {
        for j in 0..i {
            v[j * n + i] = v[i * n + j];
        }
    }
    tred2(n, v, d, e);
    tql2(n, v, d, e)
}

#[inline(always)]
fn ix(n: usize, i: usize, j: usize) -> usize {
    i * n + j
}

fn tred2(n: usize, v: &mut [f64], d: &mut [f64], e: &mut [f64]) {
    for j in 0..n {
        d[j] = v[ix(n, n - 1, j)];
    }
    for i in (1..n).rev() {
        let mut scale = 0.0;
        let mut h = 0.0;
        for dk in d.iter().take(i) {
            scale += dk.abs();
        }
        if scale == 0.0 {
            e[i] = d[i - 1];
            for j in 0..i {
                d[j] = v[ix(n, i - 1, j)];
                v[ix(n, i, j)] = 0.0;
                v[ix(n, j, i)] = 0.0;
            }
        } else {
            for dk in d.iter_mut().take(i) {
                *dk /= scale;
                h += *dk * *dk;
            }
            let mut f = d[i - 1];
            let mut g = h.sqrt();
            if f > 0.0 {
                g = -g;
            }
            e[i] = scale * g;
            h -= f * g;
            d[i - 1] = f - g;
            for ej in e.iter_mut().take(i) {
                *ej = 0.0;
            }
            for j in 0..i {
                f = d[j];
                v[ix(n, j, i)] = f;
                g = e[j] + v[ix(n, j, j)] * f;
                for k in (j + 1)..i {
                    g += v[ix(n, k, j)] * d[k];
                    e[k] += v[ix(n, k, j)] * f;
                }
                e[j] = g;
            }
            f = 0.0;
            for j in 0..i {
                e[j] /= h;
                f += e[j] * d[j];
            }
            let hh = f / (h + h);
            for j in 0..i {
                e[j] -= hh * d[j];
            }
            for j in 0..i {
                f = d[j];
                g = e[j];
                for k in j..i {
                    v[ix(n, k, j)] -= f * e[k] + g * d[k];
                }
                d[j] = v[ix(n, i - 1, j)];
                v[ix(n, i, j)] = 0.0;
            }
        }
        d[i] = h;
    }
    // Accumulate transformations.
    for i in 0..n - 1 {
        v[ix(n, n - 1, i)] = v[ix(n, i, i)];
        v[ix(n, i, i)] = 1.0;
        let h = d[i + 1];
        if h != 0.0 {
            for k in 0..=i {
                d[k] = v[ix(n, k, i + 1)] / h;
            }
            for j in 0..=i {
                let mut g = 0.0;
                for k in 0..=i {
                    g += v[ix(n, k, i + 1)] * v[ix(n, k, j)];
                }
                for k in 0..=i {
                    v[ix(n, k, j)] -= g * d[k];
                }
            }
        }
        for k in 0..=i {
            v[ix(n, k, i + 1)] = 0.0;
        }
    }
    for j in 0..n {
        d[j] = v[ix(n, n - 1, j)];
        v[ix(n, n - 1, j)] = 0.0;
    }
    v[ix(n, n - 1, n - 1)] = 1.0;
    e[0] = 0.0;
}

fn tql2(n: usize, v: &mut [f64], d: &mut [f64], e: &mut [f64]) -> Result<(), GprError> {
    for i in 1..n {
        e[i - 1] = e[i];
    }
    e[n - 1] = 0.0;
    let mut f = 0.0;
    let mut tst1: f64 = 0.0;
    let eps = f64::EPSILON;
    for l in 0..n {
        tst1 = tst1.max(d[l].abs() + e[l].abs());
        let mut m = l;
        while m < n - 1 {
            if e[m].abs() <= eps * tst1 {
                break;
            }
            m += 1;
        }
        if m > l {
            let mut iter = 0;
            loop {
                iter += 1;
                if iter > 60 {
                    return Err(GprError::EigenNoConvergence);
                }
                let mut g = d[l];
                let mut p = (d[l + 1] - g) / (2.0 * e[l]);
                let mut r = (p * p + 1.0).sqrt();
                if p < 0.0 {
                    r = -r;
                }
                d[l] = e[l] / (p + r);
                d[l + 1] = e[l] * (p + r);
                let dl1 = d[l + 1];
                let mut h = g - d[l];
                for di in d.iter_mut().take(n).skip(l + 2) {
                    *di -= h;
                }
                f += h;
                p = d[m];
                let mut c = 1.0;
                let mut c2 = c;
                let mut c3 = c;
                let el1 = e[l + 1];
                let mut s = 0.0;
                let mut s2 = 0.0;
                for i in (l..m).rev() {
                    c3 = c2;
                    c2 = c;
                    s2 = s;
                    g = c * e[i];
                    h = c * p;
                    r = (p * p + e[i] * e[i]).sqrt();
                    e[i + 1] = s * r;
                    s = e[i] / r;
                    c = p / r;
                    p = c * d[i] - s * g;
                    d[i + 1] = h + s * (c * g + s * d[i]);
                    for k in 0..n {
                        let a = ix(n, k, i);
                        let hk = v[a + 1];
                        v[a + 1] = s * v[a] + c * hk;
                        v[a] = c * v[a] - s * hk;
                    }
                }
                p = -s * s2 * c3 * el1 * e[l] / dl1;
                e[l] = s * p;
                d[l] = c * p;
                if e[l].abs() <= eps * tst1 {
                    break;
                }
            }
        }
        d[l] += f;
        e[l] = 0.0;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn check(n: usize, a: &[f64]) {
        let mut v = a.to_vec();
        let mut d = vec![0.0; n];
        let mut e = vec![0.0; n];
        sym_eigen(n, &mut v, &mut d, &mut e).unwrap();
        // A Q = Q Λ and QᵀQ = I.
        let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
        for k in 0..n {
            for i in 0..n {
                let mut aq = 0.0;
                for j in 0..n {
                    aq += a[i * n + j] * v[j * n + k];
                }
                assert!((aq - d[k] * v[i * n + k]).abs() < 1e-12 * scale * n as f64);
            }
            for l in 0..n {
                let mut dot = 0.0;
                for i in 0..n {
                    dot += v[i * n + k] * v[i * n + l];
                }
                let want = if k == l { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-12 * n as f64);
            }
        }
        // Eigenvalues agree with nalgebra.
        let m = nalgebra::DMatrix::from_row_slice(n, n, a);
        let mut ours = d.clone();
        ours.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let mut theirs: Vec<f64> = nalgebra::SymmetricEigen::new(m)
            .eigenvalues
            .iter()
            .copied()
            .collect();
        theirs.sort_by(|x, y| x.partial_cmp(y).unwrap());
        for (x, y) in ours.iter().zip(&theirs) {
            assert!((x - y).abs() < 1e-12 * scale * n as f64, "{x} vs {y}");
        }
    }

    #[test]
    fn random_symmetric_matrices() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for n in [1usize, 2, 3, 5, 8, 9, 17, 33] {
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..=i {
                    let x: f64 = rng.random_range(-1.0..1.0);
                    a[i * n + j] = x;
                    a[j * n + i] = x;
                }
            }
            check(n, &a);
        }
    }

    #[test]
    fn gaussian_toeplitz_and_degenerate() {
        for &(n, r) in &[(17usize, 0.2f64), (17, 0.05), (9, 1.5), (4, 0.0)] {
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    let d = (i as f64 - j as f64) * r;
                    a[i * n + j] = (-0.5 * d * d).exp();
                }
            }
            check(n, &a);
        }
        let id: Vec<f64> = (0..25)
            .map(|k| if k % 6 == 0 { 2.0 } else { 0.0 })
            .collect();
        check(5, &id);
    }

    #[test]
    fn rejects_bad_input() {
        let mut v = vec![f64::NAN; 4];
        let mut d = vec![0.0; 2];
        let mut e = vec![0.0; 2];
        assert!(sym_eigen(2, &mut v, &mut d, &mut e).is_err());
        assert!(sym_eigen(3, &mut v, &mut d, &mut e).is_err());
    }
}
