//! Packed lower-triangular factors (row i holds L[i][0..=i]) shared by the
//! dense GP's Cholesky factor and the lattice GP's Schur-complement factor.

/// Offset of row `i` in the packed storage.
#[inline]
pub(crate) fn row_start(i: usize) -> usize {
    i * (i + 1) / 2
}

/// Solve L z = b in place (L packed lower).
pub(crate) fn forward_solve(l: &[f64], b: &mut [f64]) {
    for i in 0..b.len() {
        let ri = row_start(i);
        let mut s = b[i];
        for k in 0..i {
            s -= l[ri + k] * b[k];
        }
        b[i] = s / l[ri + i];
    }
}

/// Solve Lᵀ x = b in place (L packed lower).
pub(crate) fn back_solve(l: &[f64], b: &mut [f64]) {
    for k in (0..b.len()).rev() {
        let rk = row_start(k);
        b[k] /= l[rk + k];
        let bk = b[k];
        for i in 0..k {
            b[i] -= l[rk + i] * bk;
        }
    }
}
