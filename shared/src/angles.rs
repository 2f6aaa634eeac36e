//! Tile angles (θ elevation of the normal from +z, φ azimuth from +x), servo limits
//! and clamping. Radians inside; degrees only at the edges.

use core::f32::consts::{PI, TAU};

use crate::vector::Vec3;

/// The orientation of one tile: its normal is (sinθ cosφ, sinθ sinφ, cosθ).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TileAngles {
    /// Polar angle of the normal from world +z, radians.
    pub theta: f32,
    /// Azimuth of the normal from world +x towards +y, radians.
    pub phi: f32,
}

impl TileAngles {
    /// Angles in radians.
    pub const fn new(theta: f32, phi: f32) -> Self {
        Self { theta, phi }
    }

    /// Angles from degrees.
    pub fn from_degrees(theta_deg: f32, phi_deg: f32) -> Self {
        Self::new(theta_deg.to_radians(), phi_deg.to_radians())
    }

    /// (θ, φ) in degrees.
    pub fn to_degrees(self) -> (f32, f32) {
        (self.theta.to_degrees(), self.phi.to_degrees())
    }

    /// The unit normal these angles describe, world frame.
    pub fn normal(self) -> Vec3 {
        let (st, ct) = (libm::sinf(self.theta), libm::cosf(self.theta));
        Vec3::new(st * libm::cosf(self.phi), st * libm::sinf(self.phi), ct)
    }
}

/// Wraps `angle` into (centre − π, centre + π], radians.
pub fn wrap_around(angle: f32, centre: f32) -> f32 {
    let mut d = libm::remainderf(angle - centre, TAU);
    if d <= -PI {
        d += TAU;
    }
    centre + d
}

/// The mechanical range of one tile's two servos, absolute radians. φ limits are
/// around the tile's array rest azimuth φ0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoLimits {
    /// Lowest θ, radians.
    pub theta_min: f32,
    /// Highest θ, radians.
    pub theta_max: f32,
    /// Lowest φ, radians (φ0 + the lower offset).
    pub phi_min: f32,
    /// Highest φ, radians (φ0 + the upper offset).
    pub phi_max: f32,
    /// Rest azimuth φ0 the φ range is centred on, radians; φ is wrapped around it.
    pub rest_phi: f32,
}

impl ServoLimits {
    /// θ ∈ 90° ± `half_range` and φ ∈ `rest_phi` ± `half_range`, radians.
    pub fn symmetric(rest_phi: f32, half_range: f32) -> Self {
        let right = core::f32::consts::FRAC_PI_2;
        Self {
            theta_min: right - half_range,
            theta_max: right + half_range,
            phi_min: rest_phi - half_range,
            phi_max: rest_phi + half_range,
            rest_phi,
        }
    }

    /// True when both angles are inside the range (bounds included).
    pub fn contains(&self, a: TileAngles) -> bool {
        a.theta >= self.theta_min
            && a.theta <= self.theta_max
            && a.phi >= self.phi_min
            && a.phi <= self.phi_max
    }

    /// The rest orientation: θ = 90°, φ = φ0, clamped into the range.
    pub fn rest(&self) -> TileAngles {
        self.clamp(TileAngles::new(core::f32::consts::FRAC_PI_2, self.rest_phi))
    }

    /// Clamps both angles into the range; φ is first wrapped around φ0. A NaN angle
    /// maps to the middle of its range, so the result is always inside the limits.
    pub fn clamp(&self, a: TileAngles) -> TileAngles {
        let clamp_axis = |x: f32, lo: f32, hi: f32| {
            if x.is_nan() { 0.5 * (lo + hi) } else { x.clamp(lo, hi) }
        };
        let phi = if a.phi.is_finite() { wrap_around(a.phi, self.rest_phi) } else { a.phi };
        TileAngles::new(
            clamp_axis(a.theta, self.theta_min, self.theta_max),
            clamp_axis(phi, self.phi_min, self.phi_max),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn east_limits() -> ServoLimits {
        ServoLimits::symmetric((-150f32).to_radians(), 29.9f32.to_radians())
    }

    #[test]
    fn wrap_keeps_phi_near_the_rest_azimuth() {
        let phi0 = (-150f32).to_radians();
        // +170° is -190°, 40° from -150°: wrapped it must come out as -190°.
        let w = wrap_around(170f32.to_radians(), phi0);
        assert!((w.to_degrees() + 190.0).abs() < 1e-3);
        assert!((wrap_around(phi0 + PI, phi0) - (phi0 + PI)).abs() < 1e-6);
    }

    #[test]
    fn clamp_respects_limits_and_handles_nan() {
        let l = east_limits();
        let c = l.clamp(TileAngles::new(f32::NAN, f32::INFINITY));
        assert!(l.contains(c));
        assert!((c.theta - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
        let c = l.clamp(TileAngles::from_degrees(170.0, 175.0));
        assert!((c.theta - l.theta_max).abs() < 1e-6);
        // 175° wraps to -185°, below φ0 - 29.9° = -179.9°: clamps to the lower bound.
        assert!((c.phi - l.phi_min).abs() < 1e-6);
        assert_eq!(l.rest(), TileAngles::new(core::f32::consts::FRAC_PI_2, l.rest_phi));
    }

    #[test]
    fn normal_of_hand_computed_angles() {
        let n = TileAngles::from_degrees(90.0, -150.0).normal();
        assert!((n - Vec3::new(-(3f32.sqrt()) / 2.0, -0.5, 0.0)).norm() < 1e-6);
        let n = TileAngles::from_degrees(0.0, 12.0).normal();
        assert!((n - Vec3::z()).norm() < 1e-6);
    }
}
