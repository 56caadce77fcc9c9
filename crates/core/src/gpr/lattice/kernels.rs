//! Small dense linear-algebra kernels of the lattice GP: scratch buffers, matrix products, the centrosymmetric fold, block-diagonal products and an 8-accumulator dot product.

pub(super) const STACK: usize = 256;

/// Run `f` with a zeroed scratch slice of length `n` (on the stack when small).
#[inline]
pub(super) fn with_buf<R>(n: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    if n <= STACK {
        let mut b = [0.0f64; STACK];
        f(&mut b[..n])
    } else {
        let mut v = vec![0.0; n];
        f(&mut v)
    }
}

/// C (m×n) = A (m×k) · B (k×n), row-major.
pub(super) fn matmul(m: usize, k: usize, n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    c[..m * n].fill(0.0);
    for i in 0..m {
        let ci = &mut c[i * n..(i + 1) * n];
        for p in 0..k {
            let aip = a[i * k + p];
            let bp = &b[p * n..(p + 1) * n];
            for j in 0..n {
                ci[j] += aip * bp[j];
            }
        }
    }
}

/// C (m×n) = Aᵀ · B with A (k×m), B (k×n), row-major.
pub(super) fn matmul_tn(m: usize, k: usize, n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    c[..m * n].fill(0.0);
    for p in 0..k {
        let bp = &b[p * n..(p + 1) * n];
        for i in 0..m {
            let api = a[p * m + i];
            let ci = &mut c[i * n..(i + 1) * n];
            for j in 0..n {
                ci[j] += api * bp[j];
            }
        }
    }
}

/// C (m×n) = A (m×k) · Bᵀ with B (n×k), row-major.
pub(super) fn matmul_nt(m: usize, k: usize, n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    for i in 0..m {
        let ai = &a[i * k..(i + 1) * k];
        for j in 0..n {
            c[i * n + j] = dotv(ai, &b[j * k..(j + 1) * k]);
        }
    }
}

/// Half blocks of a centrosymmetric n×n matrix M: PᵀMP = blockdiag(M_s, M_a), written as
/// M_s (ns×ns) followed by M_a (na×na) into `out`.
pub(super) fn fold_centro(n: usize, k: &[f64], out: &mut [f64]) {
    let m = n / 2;
    let odd = n % 2 == 1;
    let ns = m + odd as usize;
    let na = m;
    let r2 = std::f64::consts::SQRT_2;
    let (sym, rest) = out.split_at_mut(ns * ns);
    let skew = &mut rest[..na * na];
    for a in 0..m {
        for b in 0..m {
            let kab = k[a * n + b];
            let kaj = k[a * n + (n - 1 - b)];
            sym[a * ns + b] = kab + kaj;
            skew[a * na + b] = kab - kaj;
        }
        if odd {
            let v = r2 * k[a * n + m];
            sym[a * ns + m] = v;
            sym[m * ns + a] = v;
        }
    }
    if odd {
        sym[m * ns + m] = k[m * n + m];
    }
}

/// out (n×nc) = Bᵀ X for block-diagonal B (n×n, row-major, zero off the blocks).
pub(super) fn bd_tmul(blocks: &[(usize, usize)], b: &[f64], n: usize, x: &[f64], nc: usize, out: &mut [f64]) {
    out[..n * nc].fill(0.0);
    for &(s, l) in blocks {
        for i in s..s + l {
            let xi = &x[i * nc..(i + 1) * nc];
            for k in s..s + l {
                let bik = b[i * n + k];
                let ok = &mut out[k * nc..(k + 1) * nc];
                for j in 0..nc {
                    ok[j] += bik * xi[j];
                }
            }
        }
    }
}

/// out (nr×n) = X B for block-diagonal B (n×n).
pub(super) fn bd_rmul(x: &[f64], nr: usize, blocks: &[(usize, usize)], b: &[f64], n: usize, out: &mut [f64]) {
    for r in 0..nr {
        let xr = &x[r * n..(r + 1) * n];
        let or = &mut out[r * n..(r + 1) * n];
        or.fill(0.0);
        for &(s, l) in blocks {
            for j in s..s + l {
                let xrj = xr[j];
                let bj = &b[j * n + s..j * n + s + l];
                let oc = &mut or[s..s + l];
                for c in 0..l {
                    oc[c] += xrj * bj[c];
                }
            }
        }
    }
}

/// Dot product with eight independent accumulators: a single running sum is
/// bound by the add latency (and cannot be vectorised, FP addition not being
/// associative); the appends spend most of their time in these.
#[inline]
pub(super) fn dotv(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0f64; 8];
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}
