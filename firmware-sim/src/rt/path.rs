//! The result value of a wall path (direct or specularly reflected), shared by
//! [`direct`](crate::rt::direct) and [`image_method`](crate::rt::image_method).

use glam::DVec3;

/// The highest reflection order the image method supports.
pub const MAX_REFLECTION_ORDER: usize = 3;

/// One propagation path between a transmitter and a receiver that does not involve a
/// tile, world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallPath {
    /// Number of wall reflections; 0 is the direct path.
    pub reflections: usize,
    /// Reflection points in travel order, metres; the first `reflections` are valid.
    pub reflection_points: [DVec3; MAX_REFLECTION_ORDER],
    /// Unfolded path length, metres.
    pub path_length_m: f64,
    /// Unit direction in which the path leaves the transmitter.
    pub departure: DVec3,
    /// Propagation power gain without antennas: (λ/(4πL))² times every reflection's
    /// power reflectance and, for the direct path, every crossed wall's slab
    /// transmittance (dimensionless, linear).
    pub propagation_gain: f64,
    /// Walls the direct path passes through (0 for line of sight and for every
    /// reflected path, which is dropped when blocked).
    pub walls_crossed: usize,
}

/// Free-space (Friis) power gain (λ/(4π·d))² for a path of length `length_m`.
pub fn friis_gain(wavelength_m: f64, length_m: f64) -> f64 {
    let a = wavelength_m / (4.0 * core::f64::consts::PI * length_m);
    a * a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn friis_at_60_ghz_and_10_m_is_88_db() {
        let lambda = crate::rt::material::wavelength_m(60.0);
        let db = -10.0 * friis_gain(lambda, 10.0).log10();
        // 20·log10(4π·10/λ) with λ = 4.99654 mm.
        let want = 20.0 * (4.0 * core::f64::consts::PI * 10.0 / 4.996_540_966_666_667e-3).log10();
        assert!((db - want).abs() < 0.01, "{db} vs {want}");
        assert!((db - 88.0).abs() < 0.03, "{db}");
    }
}
