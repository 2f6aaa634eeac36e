//! Antennas: the isotropic element and the 3GPP TR 38.901 element pattern (Table
//! 7.3-1: 8 dBi peak, 65° half-power beamwidth, 30 dB front-to-back), mounted with a
//! boresight towards a look-at point; an access-point sector with its own power.
//!
//! The antenna frame: x′ is the boresight, z′ is world +z made orthogonal to x′ (world
//! +x when the boresight is vertical), y′ = z′ × x′. The pattern's zenith θ″ is measured
//! from z′ and its azimuth φ″ from x′ towards y′, the convention of TR 38.901 and of
//! Sionna RT's `look_at` orientation (no roll).

use glam::DVec3;
use tessera_shared::scenario::AntennaPattern;

/// TR 38.901 element: maximum directional gain, dBi.
pub const TR38901_PEAK_GAIN_DBI: f64 = 8.0;
/// TR 38.901 element: half-power beamwidth in both planes, degrees.
pub const TR38901_BEAMWIDTH_DEG: f64 = 65.0;
/// TR 38.901 element: side-lobe and front-to-back attenuation limit, dB.
pub const TR38901_ATTENUATION_LIMIT_DB: f64 = 30.0;

/// Gain of the TR 38.901 element, dBi, at zenith `zenith_rad` (θ″, π/2 on the horizon of
/// the antenna frame) and azimuth `azimuth_rad` (φ″, 0 on boresight).
pub fn tr38901_gain_dbi(zenith_rad: f64, azimuth_rad: f64) -> f64 {
    let vertical = 12.0 * ((zenith_rad.to_degrees() - 90.0) / TR38901_BEAMWIDTH_DEG).powi(2);
    let horizontal = 12.0 * (azimuth_rad.to_degrees() / TR38901_BEAMWIDTH_DEG).powi(2);
    let a_v = vertical.min(TR38901_ATTENUATION_LIMIT_DB);
    let a_h = horizontal.min(TR38901_ATTENUATION_LIMIT_DB);
    TR38901_PEAK_GAIN_DBI - (a_v + a_h).min(TR38901_ATTENUATION_LIMIT_DB)
}

/// One access-point sector: position, power, pattern and orientation, world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectorAntenna {
    /// Phase centre, metres.
    pub position: DVec3,
    /// Transmit power, mW.
    pub power_mw: f64,
    /// Element pattern.
    pub pattern: AntennaPattern,
    boresight: DVec3,
    side: DVec3,
    up: DVec3,
}

impl SectorAntenna {
    /// A sector at `position` (metres) aiming at `look_at` (metres) with `power_dbm`,
    /// or `None` when the look-at point coincides with the position or is not finite.
    pub fn new(
        position: DVec3,
        look_at: DVec3,
        power_dbm: f64,
        pattern: AntennaPattern,
    ) -> Option<Self> {
        let boresight = (look_at - position).try_normalize()?;
        let reference = if boresight.z.abs() > 1.0 - 1e-9 { DVec3::X } else { DVec3::Z };
        let up = (reference - boresight * reference.dot(boresight)).try_normalize()?;
        let side = up.cross(boresight);
        Some(Self {
            position,
            power_mw: 10f64.powf(power_dbm / 10.0),
            pattern,
            boresight,
            side,
            up,
        })
    }

    /// Unit boresight direction, world frame.
    pub fn boresight(&self) -> DVec3 {
        self.boresight
    }

    /// Gain towards world direction `direction` (need not be unit), dBi. A zero or
    /// non-finite direction gets the pattern's lowest gain.
    pub fn gain_dbi(&self, direction: DVec3) -> f64 {
        match self.pattern {
            AntennaPattern::Isotropic => 0.0,
            AntennaPattern::Tr38901 => {
                let Some(d) = direction.try_normalize() else {
                    return TR38901_PEAK_GAIN_DBI - TR38901_ATTENUATION_LIMIT_DB;
                };
                let zenith = d.dot(self.up).clamp(-1.0, 1.0).acos();
                let azimuth = d.dot(self.side).atan2(d.dot(self.boresight));
                tr38901_gain_dbi(zenith, azimuth)
            }
        }
    }

    /// Linear power gain towards `direction`.
    pub fn gain(&self, direction: DVec3) -> f64 {
        10f64.powf(self.gain_dbi(direction) / 10.0)
    }

    /// Radiated power towards `direction` relative to an isotropic 1 mW source, i.e.
    /// P_t · G, mW.
    pub fn eirp_mw(&self, direction: DVec3) -> f64 {
        self.power_mw * self.gain(direction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sector() -> SectorAntenna {
        SectorAntenna::new(DVec3::ZERO, DVec3::new(3.0, 4.0, 0.0), 5.0, AntennaPattern::Tr38901)
            .unwrap()
    }

    #[test]
    fn tr38901_peak_is_8_dbi_on_boresight() {
        let s = sector();
        assert!((s.gain_dbi(DVec3::new(3.0, 4.0, 0.0)) - 8.0).abs() < 1e-12);
        assert!((tr38901_gain_dbi(core::f64::consts::FRAC_PI_2, 0.0) - 8.0).abs() < 1e-12);
    }

    #[test]
    fn tr38901_is_3_db_down_at_half_the_beamwidth_in_both_planes() {
        let s = sector();
        let b = s.boresight();
        let half = 32.5f64.to_radians();
        // Horizontal plane: rotate the boresight about z by 32.5°.
        let h = DVec3::new(
            b.x * half.cos() - b.y * half.sin(),
            b.x * half.sin() + b.y * half.cos(),
            0.0,
        );
        assert!((s.gain_dbi(h) - 5.0).abs() < 1e-9, "{}", s.gain_dbi(h));
        // Vertical plane: tilt up by 32.5°.
        let v = b * half.cos() + DVec3::Z * half.sin();
        assert!((s.gain_dbi(v) - 5.0).abs() < 1e-9, "{}", s.gain_dbi(v));
    }

    #[test]
    fn tr38901_back_lobe_is_30_db_below_peak() {
        let s = sector();
        assert!((s.gain_dbi(-s.boresight()) - (8.0 - 30.0)).abs() < 1e-9);
        assert!((s.gain_dbi(DVec3::ZERO) - (8.0 - 30.0)).abs() < 1e-9);
    }

    #[test]
    fn isotropic_and_power() {
        let s = SectorAntenna::new(DVec3::ZERO, DVec3::Z, 10.0, AntennaPattern::Isotropic).unwrap();
        assert_eq!(s.gain_dbi(DVec3::X), 0.0);
        assert!((s.eirp_mw(DVec3::X) - 10.0).abs() < 1e-12);
        assert!(
            SectorAntenna::new(DVec3::ONE, DVec3::ONE, 0.0, AntennaPattern::Isotropic).is_none()
        );
    }
}
