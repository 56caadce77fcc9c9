//! The codebook file (docs/sweeps.md): the array (nx × ny, spacing, orientation if known) and its K beams — listed directions, an oversampled DFT grid, or unknown — and the beams' power pattern.
use serde::Deserialize;
use uavbeam_core::array::dirichlet_real;
use uavbeam_core::frames::ArrayMount;

/// The array of a campaign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArraySpec {
    pub nx: usize,
    pub ny: usize,
    /// Element spacing in wavelengths (both axes).
    pub spacing: f64,
}

impl ArraySpec {
    pub fn is_ula(&self) -> bool {
        self.ny == 1
    }

    /// Normalised power gain (peak 1) of the unit-norm steering beam toward
    /// `beam` (direction cosines u, v in the array frame) at the UAV's (u, v):
    /// SPEC §1 with ψ = 2s·u per axis.
    pub fn gain(&self, beam: [f64; 2], at: [f64; 2]) -> f64 {
        let axis = |n: usize, d: f64| {
            if n <= 1 {
                return 1.0;
            }
            let (a, _) = dirichlet_real(n, 2.0 * self.spacing * d);
            (a / n as f64).powi(2)
        };
        axis(self.nx, at[0] - beam[0]) * axis(self.ny, at[1] - beam[1])
    }

    /// Null-to-null half width of the main lobe in u (along x).
    pub fn lobe_u(&self) -> f64 {
        1.0 / (self.nx as f64 * self.spacing)
    }
}

/// What the file says about the beams' directions.
#[derive(Debug, Clone, PartialEq)]
pub enum Directions {
    /// Every beam's (u, v).
    Known(Vec<[f64; 2]>),
    /// To be calibrated from the data (a ULA only).
    Unknown,
}

/// A parsed codebook file.
#[derive(Debug, Clone, PartialEq)]
pub struct Codebook {
    pub array: ArraySpec,
    /// `None`: the orientation is not known and is calibrated.
    pub mount: Option<ArrayMount>,
    pub beams: usize,
    pub directions: Directions,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArray {
    nx: usize,
    ny: usize,
    #[serde(default = "half")]
    spacing_wavelengths: f64,
    yaw_deg: Option<f64>,
    tilt_deg: Option<f64>,
}

fn half() -> f64 {
    0.5
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCodebook {
    beams: usize,
    kind: String,
    u_first: Option<f64>,
    u_last: Option<f64>,
    v_first: Option<f64>,
    v_last: Option<f64>,
    beams_x: Option<usize>,
    beams_y: Option<usize>,
    u: Option<Vec<f64>>,
    v: Option<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    array: RawArray,
    codebook: RawCodebook,
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{file}: {msg}")]
pub struct CodebookError {
    pub file: String,
    pub msg: String,
}

/// `n` values from `a` to `b`, evenly spaced.
fn spaced(a: f64, b: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![a];
    }
    (0..n).map(|k| a + (b - a) * k as f64 / (n - 1) as f64).collect()
}

fn dft(c: &RawCodebook, array: &ArraySpec) -> Result<Vec<[f64; 2]>, String> {
    let range = |first: Option<f64>, last: Option<f64>, n: usize, axis: &str| -> Result<Vec<f64>, String> {
        // Default: the K-point oversampled DFT grid, u_k = −1 + (2k+1)/K.
        let (a, b) = match (first, last) {
            (Some(a), Some(b)) => (a, b),
            (None, None) => (-1.0 + 1.0 / n as f64, 1.0 - 1.0 / n as f64),
            _ => return Err(format!("give both {axis}_first and {axis}_last, or neither")),
        };
        if !(a.abs() <= 1.0 && b.abs() <= 1.0) {
            return Err(format!("{axis}_first/{axis}_last must be direction cosines in [-1, 1]"));
        }
        Ok(spaced(a, b, n))
    };
    if array.is_ula() {
        let us = range(c.u_first, c.u_last, c.beams, "u")?;
        return Ok(us.into_iter().map(|u| [u, 0.0]).collect());
    }
    let (bx, by) = match (c.beams_x, c.beams_y) {
        (Some(x), Some(y)) if x * y == c.beams => (x, y),
        _ => return Err(format!("a UPA's dft-oversampled codebook needs beams_x × beams_y = beams ({})", c.beams)),
    };
    let (us, vs) = (range(c.u_first, c.u_last, bx, "u")?, range(c.v_first, c.v_last, by, "v")?);
    Ok(us.iter().flat_map(|&u| vs.iter().map(move |&v| [u, v])).collect())
}

fn listed(c: &RawCodebook, array: &ArraySpec) -> Result<Vec<[f64; 2]>, String> {
    let u = c.u.as_ref().ok_or("kind = \"directions\" needs u = [...]")?;
    let v = match (&c.v, array.is_ula()) {
        (Some(v), _) => v.clone(),
        (None, true) => vec![0.0; u.len()],
        (None, false) => return Err("a UPA's directions need v = [...]".into()),
    };
    if u.len() != c.beams || v.len() != c.beams {
        return Err(format!("{} u and {} v values for {} beams", u.len(), v.len(), c.beams));
    }
    if let Some(x) = u.iter().chain(&v).find(|x| !(x.is_finite() && x.abs() <= 1.0)) {
        return Err(format!("direction cosine {x} is not in [-1, 1]"));
    }
    Ok(u.iter().zip(&v).map(|(&u, &v)| [u, v]).collect())
}

/// Parse a codebook file's text; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Codebook, CodebookError> {
    let err = |msg: String| CodebookError { file: file.to_string(), msg };
    let raw: RawFile = toml::from_str(text).map_err(|e| err(e.to_string().trim().replace('\n', " ")))?;
    let a = &raw.array;
    if !(1..=1024).contains(&a.nx) || !(1..=1024).contains(&a.ny) || a.nx * a.ny < 2 {
        return Err(err(format!("array {}x{}: nx, ny must be 1…1024 with at least 2 elements", a.nx, a.ny)));
    }
    if !(a.spacing_wavelengths.is_finite() && a.spacing_wavelengths > 0.0 && a.spacing_wavelengths <= 4.0) {
        return Err(err(format!("spacing_wavelengths = {} is not in (0, 4]", a.spacing_wavelengths)));
    }
    let array = ArraySpec { nx: a.nx, ny: a.ny, spacing: a.spacing_wavelengths };
    let mount = match (a.yaw_deg, a.tilt_deg) {
        (Some(y), Some(t)) if y.is_finite() && t.is_finite() => Some(ArrayMount { yaw_deg: y, tilt_deg: t }),
        (None, None) => None,
        _ => return Err(err("give both yaw_deg and tilt_deg (finite), or neither (unknown: calibrated)".into())),
    };
    let c = &raw.codebook;
    if !(2..=4096).contains(&c.beams) {
        return Err(err(format!("beams = {} is not in 2…4096", c.beams)));
    }
    let directions = match c.kind.as_str() {
        "dft-oversampled" => Directions::Known(dft(c, &array).map_err(err)?),
        "directions" => Directions::Known(listed(c, &array).map_err(err)?),
        "unknown" if array.is_ula() => Directions::Unknown,
        "unknown" => return Err(err("kind = \"unknown\" is calibrated for a ULA (ny = 1) only: give a UPA's directions".into())),
        k => return Err(err(format!("kind = {k:?}: expected \"dft-oversampled\", \"directions\" or \"unknown\""))),
    };
    Ok(Codebook { array, mount, beams: c.beams, directions })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dft_ula_default_grid() {
        let c = parse("[array]\nnx = 16\nny = 1\n[codebook]\nbeams = 64\nkind = \"dft-oversampled\"\n", "c.toml").unwrap();
        let Directions::Known(d) = c.directions else { panic!() };
        assert_eq!(d.len(), 64);
        assert!((d[0][0] + 1.0 - 1.0 / 64.0).abs() < 1e-12 && (d[63][0] - 1.0 + 1.0 / 64.0).abs() < 1e-12);
        assert!(c.mount.is_none());
    }

    #[test]
    fn bad_files_are_named() {
        let e = parse("[array]\nnx = 16\nny = 2\n[codebook]\nbeams = 64\nkind = \"unknown\"\n", "x.toml").unwrap_err();
        assert!(e.to_string().starts_with("x.toml: kind = \"unknown\""), "{e}");
        let e = parse("[array]\nnx = 16\n", "y.toml").unwrap_err();
        assert!(e.to_string().starts_with("y.toml: "), "{e}");
        let e = parse("[array]\nnx = 4\nny = 1\n[codebook]\nbeams = 3\nkind = \"directions\"\nu = [0.1, 2.0, 0.3]\n", "z.toml").unwrap_err();
        assert_eq!(e.to_string(), "z.toml: direction cosine 2 is not in [-1, 1]");
    }

    /// The closed-form pattern against the element sum.
    #[test]
    fn gain_matches_element_sum() {
        use num_complex::Complex64;
        let a = ArraySpec { nx: 16, ny: 1, spacing: 0.5 };
        for (b, u) in [(0.1, 0.13), (-0.5, -0.2), (0.7, 0.7)] {
            let s: Complex64 = (0..16).map(|n| Complex64::cis(-std::f64::consts::PI * n as f64 * (u - b))).sum();
            assert!((a.gain([b, 0.0], [u, 0.0]) - s.norm_sqr() / 256.0).abs() < 1e-12);
        }
    }
}
