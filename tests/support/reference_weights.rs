//! The element weights of a beam written out from SPEC §1, element by element — the slow, obvious reference the array and CRB tests check the library's fast paths against.
use num_complex::Complex64;
use std::f64::consts::PI;
use uavbeam_core::array::{Beam, Phases};

/// Unit-norm weights w[ix·ny + iy]: exact phases −π(ix ψu + iy ψv); rounded to
/// k·2π/2^l per element (`Rounded`), or per axis and then added (`PerAxis`).
pub fn reference_weights(nx: usize, ny: usize, b: &Beam) -> Vec<Complex64> {
    let s = 1.0 / ((nx * ny) as f64).sqrt();
    let round = |p: f64, l: u8| {
        let step = 2.0 * PI / 2f64.powi(l as i32);
        (p / step).round() * step
    };
    let mut w = Vec::with_capacity(nx * ny);
    for ix in 0..nx {
        for iy in 0..ny {
            let (px, py) = (-PI * ix as f64 * b.u, -PI * iy as f64 * b.v);
            let p = match b.phases {
                Phases::Exact => px + py,
                Phases::Rounded(l) => round(px + py, l),
                Phases::PerAxis(l) => round(px, l) + round(py, l),
            };
            w.push(Complex64::from_polar(s, p));
        }
    }
    w
}
