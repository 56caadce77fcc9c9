//! The physical GS-side response h ∈ C^{NxNy} (SPEC §9 ground reflection, diffuse multipath, blockage, element errors): h = g ⊙ (b·√(K/(K+1))·√e·a_g(u, v) + Γ·√e_img·e^{−jφ}·a_g(u_img, v_img) + √(1/(K+1))·z).
//!
//! - **Line of sight**: a_g(u, v) toward the true (u, v) in the physical
//!   frame, through the element pattern (power e = `FieldOfView::element_gain`
//!   of its direction), attenuated by the blockage amplitude b.
//! - **Ground bounce** (two-ray model over flat ground at the site's
//!   altitude): the ENU origin is the configured array element, which
//!   stands `gs_array_height_m` above the ground, so the ground plane is
//!   z = −h and the specular ray arrives from the UAV's image
//!   (x, y, −2h − z). Amplitude Γ = 10^(`ground_reflection_db`/20) relative
//!   to the unblocked LoS, phase −2πΔ/λ of its extra path Δ = |image − array|
//!   − |UAV − array| at the carrier [`CARRIER_HZ`] (the reflection
//!   coefficient's own phase, ≈ π at grazing incidence, is not modelled: it
//!   only shifts where the fades fall along the flight). It arrives through
//!   the element pattern of the image direction, which lies below the
//!   horizon: a zenith-facing array has it behind its plane (element gain 0)
//!   and does not see the bounce at all; an array tilted toward the horizon
//!   sees it once the image is in front of its plane. Not blocked.
//! - **Diffuse multipath**: Rician with factor K: the LoS is scaled by
//!   √(K/(K+1)) and z ~ CN(0, I) is added with power 1/(K+1) per element,
//!   drawn per block and spatially white (independent across elements: the
//!   scatterers are taken as arriving from everywhere; a real diffuse field
//!   is correlated over a few elements, which this over-spreads). Not
//!   blocked, not shaped by the element pattern.
//! - g: the element errors ([`super::array_errors`]) multiply everything,
//!   being in the receive chain.
//!
//! The UAV side is unchanged (the same UAV coupling for every path).
use crate::array::{ula_response, Upa};
use crate::fov::FieldOfView;
use nalgebra::Vector3;
use num_complex::Complex64;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// The carrier the ground bounce's phase is computed at (Hz): 28 GHz,
/// the mmWave band the paper's arrays are sized for.
pub const CARRIER_HZ: f64 = 28.0e9;
const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// The carrier wavelength λ (m).
pub fn wavelength_m() -> f64 {
    SPEED_OF_LIGHT_M_S / CARRIER_HZ
}

/// The UAV's image in the ground plane z = −`height_m` (ENU about the
/// configured array element).
pub fn ground_image(pos_enu: &Vector3<f64>, height_m: f64) -> Vector3<f64> {
    Vector3::new(pos_enu.x, pos_enu.y, -2.0 * height_m - pos_enu.z)
}

/// One specular path: its direction (u, v) in the physical array frame and
/// its complex amplitude relative to the unblocked LoS.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub u: f64,
    pub v: f64,
    pub amplitude: Complex64,
}

/// The ground bounce seen by the array: `los_array` and `image_array` are
/// the vectors from the true array to the UAV and to its image, in the
/// physical frame; `gamma` the amplitude ratio. `None` when the array does
/// not see the image (behind its plane) or there is no direction.
pub fn ground_ray(los_array: &Vector3<f64>, image_array: &Vector3<f64>, gamma: f64, fov: &FieldOfView) -> Option<Ray> {
    let e = fov.element_gain(image_array);
    let r = image_array.norm();
    if e <= 0.0 || r.is_nan() || r <= 0.0 {
        return None;
    }
    let extra = r - los_array.norm();
    let phase = -2.0 * PI * extra / wavelength_m();
    Some(Ray { u: image_array.x / r, v: image_array.y / r, amplitude: Complex64::from_polar(gamma * e.sqrt(), phase) })
}

/// What the response is made of for one block (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paths {
    /// The LoS ray: true (u, v) and amplitude b·√(K/(K+1))·√e.
    pub los: Ray,
    pub ground: Option<Ray>,
    /// Diffuse power per element 1/(K+1), 0 for none.
    pub diffuse_power: f64,
}

/// Write h = g ⊙ (Σ rays + diffuse) into `h` (flat ix·Ny + iy), diffuse
/// drawn from `rng` (two standard normals per element, in element order).
pub fn physical_response<R: Rng + ?Sized>(upa: &Upa, gains: &[Complex64], paths: &Paths, rng: &mut R, h: &mut Vec<Complex64>) {
    h.clear();
    add_ray(upa, &paths.los, h);
    if let Some(g) = &paths.ground {
        add_ray(upa, g, h);
    }
    if paths.diffuse_power > 0.0 {
        let s = (paths.diffuse_power / 2.0).sqrt();
        for x in h.iter_mut() {
            let re: f64 = StandardNormal.sample(rng);
            let im: f64 = StandardNormal.sample(rng);
            *x += Complex64::new(s * re, s * im);
        }
    }
    for (x, g) in h.iter_mut().zip(gains) {
        *x *= g;
    }
}

/// h += amplitude · a_x(u) ⊗ a_y(v) (h empty: set it).
fn add_ray(upa: &Upa, ray: &Ray, h: &mut Vec<Complex64>) {
    let ax = ula_response(upa.nx, ray.u);
    let ay = ula_response(upa.ny, ray.v);
    let fresh = h.is_empty();
    if fresh {
        h.resize(upa.len(), Complex64::new(0.0, 0.0));
    }
    for (ix, x) in ax.iter().enumerate() {
        let c = x * ray.amplitude;
        for (iy, y) in ay.iter().enumerate() {
            h[ix * upa.ny + iy] += c * y;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// The two-ray response against the closed form: element n sees
    /// e^{−jπ(ix u + iy v)}(1 + Γ e^{−jφ} e^{−jπ(ix Δu + iy Δv)}), so its
    /// magnitude is |1 + Γ e^{−j(φ + π(ix Δu + iy Δv))}|; the image is the
    /// mirrored point seen from the array.
    #[test]
    fn two_ray_response_matches_the_closed_form() {
        let upa = Upa::new(4, 6);
        let h_gs = 25.0;
        let p = Vector3::new(400.0, 30.0, 35.0);
        let img = ground_image(&p, h_gs);
        assert_eq!(img, Vector3::new(400.0, 30.0, -85.0));
        // An array facing east with its boresight 10° above the horizon.
        let r = crate::frames::ArrayMount::from_boresight(90.0, 10.0).rot_enu_to_array();
        let (los, im) = (r * p, r * img);
        let gamma = 10f64.powf(-6.0 / 20.0);
        let ray = ground_ray(&los, &im, gamma, &FieldOfView::default()).expect("a 10° array sees the bounce");
        let extra = (img.norm() - p.norm()) / wavelength_m();
        assert!((ray.amplitude.norm() - gamma).abs() < 1e-15);
        assert!((ray.amplitude.arg() - crate::frames::wrap_pi(-2.0 * PI * extra)).abs() < 1e-6);
        let (u, v) = (los.x / los.norm(), los.y / los.norm());
        let paths = Paths { los: Ray { u, v, amplitude: Complex64::new(1.0, 0.0) }, ground: Some(ray), diffuse_power: 0.0 };
        let mut h = Vec::new();
        physical_response(&upa, &vec![Complex64::new(1.0, 0.0); upa.len()], &paths, &mut ChaCha8Rng::seed_from_u64(0), &mut h);
        let (du, dv) = (ray.u - u, ray.v - v);
        for ix in 0..upa.nx {
            for iy in 0..upa.ny {
                let ph = ray.amplitude.arg() - PI * (ix as f64 * du + iy as f64 * dv);
                let want = (1.0 + gamma * ph.cos()).hypot(gamma * ph.sin());
                assert!((h[ix * upa.ny + iy].norm() - want).abs() < 1e-12);
            }
        }
        // A zenith array has the image behind its plane.
        let z = Vector3::new(0.0, 0.0, 1.0);
        assert!(ground_ray(&p, &img, gamma, &FieldOfView::default()).is_none());
        assert!(img.dot(&z) < 0.0);
    }

    /// Diffuse power per element and element gains applied last.
    #[test]
    fn diffuse_is_white_with_the_stated_power() {
        let upa = Upa::new(32, 32);
        let paths = Paths { los: Ray { u: 0.1, v: 0.2, amplitude: Complex64::new(0.0, 0.0) }, ground: None, diffuse_power: 0.25 };
        let mut gains = vec![Complex64::new(1.0, 0.0); upa.len()];
        gains[7] = Complex64::new(0.0, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut p, mut c, mut h) = (0.0, Complex64::new(0.0, 0.0), Vec::new());
        let blocks = 200;
        for _ in 0..blocks {
            physical_response(&upa, &gains, &paths, &mut rng, &mut h);
            assert_eq!(h[7], Complex64::new(0.0, 0.0));
            p += h.iter().map(|x| x.norm_sqr()).sum::<f64>() / (upa.len() - 1) as f64;
            c += h[0] * h[1].conj();
        }
        let p = p / blocks as f64;
        let n = (blocks * (upa.len() - 1)) as f64;
        assert!((p - 0.25).abs() < 5.0 * 0.25 / n.sqrt(), "{p}");
        assert!((c / blocks as f64).norm() < 5.0 * 0.25 / (blocks as f64).sqrt(), "neighbours uncorrelated");
    }
}
