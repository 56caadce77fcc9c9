//! Position update from the estimated direction (SPEC §5, paper (pos_est)
//! corrected): the direction (û, v̂, ŵ = √(1−û²−v̂²)) in the array frame,
//! rotated to ENU, scaled to the height difference Δh of the latest fix:
//! p̂ = Δh · r̂ / r̂_z.
use crate::frames::ArrayFrame;
use nalgebra::Vector3;
use serde::Serialize;

/// Why an estimate was not turned into a position (the prediction stands).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rejection {
    /// û² + v̂² ≥ 1: no real direction.
    NotPhysical,
    /// The direction is below the minimum elevation above the horizon.
    BelowHorizon,
    /// The estimate left the span of the candidate set.
    OutsideSpan,
    /// The UAV is not above the array (Δh too small to scale by).
    NoHeight,
}

impl Rejection {
    pub fn as_str(&self) -> &'static str {
        match self {
            Rejection::NotPhysical => "not-physical",
            Rejection::BelowHorizon => "below-horizon",
            Rejection::OutsideSpan => "outside-span",
            Rejection::NoHeight => "no-height",
        }
    }
}

/// Unit direction in the array frame from spatial angles (w ≥ 0: the array
/// sees only its front half-space).
pub fn direction_from_uv(u: f64, v: f64) -> Result<Vector3<f64>, Rejection> {
    let s = u * u + v * v;
    // (NaN compares false: rejected too.)
    if s.is_nan() || s >= 1.0 {
        return Err(Rejection::NotPhysical);
    }
    Ok(Vector3::new(u, v, (1.0 - s).sqrt()))
}

/// p̂ = Δh · r̂ / r̂_z, with r̂ the ENU direction of (û, v̂).
pub fn position_from_uv(
    uv: [f64; 2],
    frame: &ArrayFrame,
    dh: f64,
    min_elevation_rad: f64,
) -> Result<Vector3<f64>, Rejection> {
    let r = frame.array_to_enu(&direction_from_uv(uv[0], uv[1])?);
    if r.z <= min_elevation_rad.sin().max(1e-6) {
        return Err(Rejection::BelowHorizon);
    }
    if dh <= 1e-3 {
        return Err(Rejection::NoHeight);
    }
    Ok(r * (dh / r.z))
}

/// Check the span, then convert (the full rejection logic in one place).
pub fn update_position(
    uv: [f64; 2],
    span: Option<[[f64; 2]; 2]>,
    frame: &ArrayFrame,
    dh: f64,
    min_elevation_rad: f64,
) -> Result<Vector3<f64>, Rejection> {
    if let Some([lo, hi]) = span {
        let tol = 1e-12;
        if uv[0] < lo[0] - tol || uv[0] > hi[0] + tol || uv[1] < lo[1] - tol || uv[1] > hi[1] + tol {
            return Err(Rejection::OutsideSpan);
        }
    }
    position_from_uv(uv, frame, dh, min_elevation_rad)
}
