//! The true link geometry of one block — arrival direction (u, v) at the array, departure cosine u_a, the UAV precoder's û_a — from the truth, by one rule for every simulated front end.
use crate::frames::{departure_cosine_enu, ArrayFrame, Attitude};
use nalgebra::Vector3;

/// What the UAV's precoder points with (its û_a).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Precoder {
    /// Its own EGI: the position (site ENU) and attitude it believes.
    Egi { pos_enu: Vector3<f64>, attitude: Attitude },
    /// The value the UAV reported (the truth channel's `UA_HAT`).
    Reported(f64),
    /// Unknown: taken as perfectly aligned (û_a = u_a).
    Aligned,
}

/// The geometry a simulated front end needs for a block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkGeometry {
    /// Arrival direction cosines at the GS array.
    pub u: f64,
    pub v: f64,
    /// True departure cosine at the UAV array.
    pub u_a: f64,
    /// The direction the UAV precoder steers to.
    pub u_a_hat: f64,
}

impl LinkGeometry {
    /// The geometry of a UAV at `pos_enu` (site ENU, the array at the
    /// origin) with attitude `attitude`. û_a follows `precoder`; an EGI
    /// estimate that yields no direction counts as aligned. `None` when the
    /// UAV is at the array (no direction exists).
    pub fn from_truth(array: &ArrayFrame, pos_enu: &Vector3<f64>, attitude: &Attitude, precoder: Precoder) -> Option<Self> {
        let (u, v) = array.uv(pos_enu)?;
        Self::with_arrival(u, v, &Vector3::zeros(), pos_enu, attitude, precoder)
    }

    /// The geometry for a known arrival direction (u, v) with the true GS
    /// array at `gs_enu` (site ENU): u_a is the departure toward the true
    /// array, while an EGI precoder aims at the configured site (the
    /// origin), which is all the UAV knows of the GS.
    pub fn with_arrival(u: f64, v: f64, gs_enu: &Vector3<f64>, pos_enu: &Vector3<f64>, attitude: &Attitude, precoder: Precoder) -> Option<Self> {
        let u_a = departure_cosine_enu(gs_enu, pos_enu, attitude)?;
        let u_a_hat = match precoder {
            Precoder::Egi { pos_enu, attitude } => departure_cosine_enu(&Vector3::zeros(), &pos_enu, &attitude).unwrap_or(u_a),
            Precoder::Reported(x) => x,
            Precoder::Aligned => u_a,
        };
        Some(LinkGeometry { u, v, u_a, u_a_hat })
    }
}
