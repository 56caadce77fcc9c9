//! Packed lower-triangular factors (row i holds L[i][0..=i]) shared by the dense GP's Cholesky factor and the lattice GP's Schur-complement factor.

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

/// Extend the packed factor `l` of an n×n matrix by one row and column (a
/// bordered Cholesky step). On entry `l` holds the n rows followed by the
/// new column's off-diagonal entries `k12` (n values); `diag` is the new
/// diagonal entry of the matrix. The entries are forward-solved in place
/// (`l12 = L⁻¹ k12`) and the pivot `l22 = √(diag − l12·l12)` appended and
/// returned. If the pivot is not positive (the extended matrix is not
/// positive definite) `l` is restored to its n rows and `None` returned.
pub(crate) fn append_row(l: &mut Vec<f64>, n: usize, diag: f64) -> Option<f64> {
    let start = row_start(n);
    debug_assert_eq!(l.len(), start + n);
    let (factor, row) = l.split_at_mut(start);
    forward_solve(factor, row);
    let l22sq = diag - row.iter().map(|v| v * v).sum::<f64>();
    if !(l22sq > 0.0 && l22sq.is_finite()) {
        l.truncate(start);
        return None;
    }
    let l22 = l22sq.sqrt();
    l.push(l22);
    Some(l22)
}
