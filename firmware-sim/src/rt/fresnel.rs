//! Fresnel reflection at a half-space and ITU-R P.2040 single-layer slab transmission,
//! from the complex relative permittivity ε of the material.
//!
//! **Polarization convention.** The tracer sums path powers incoherently for an
//! unpolarized transmitter received on both polarizations. A single interaction is the
//! mean of the TE (perpendicular, s) and TM (parallel, p) power coefficients,
//! |Γ|² = (|Γ_TE|² + |Γ_TM|²)/2 and |T|² = (|T_TE|² + |T_TM|²)/2; a chain of reflections
//! tracks both polarizations through every bounce
//! ([`polarization`](crate::rt::polarization)). The slab transmissions of a direct path
//! through walls multiply their averages (≈ 80 dB per wall here: it never matters).
//! The amplitude coefficients themselves follow the usual e^{+jωt} convention:
//!
//! Γ_TE = (cosθ − √(ε − sin²θ)) / (cosθ + √(ε − sin²θ)),
//! Γ_TM = (ε cosθ − √(ε − sin²θ)) / (ε cosθ + √(ε − sin²θ)),
//!
//! θ the angle of incidence from the surface normal.

use num_complex::Complex64;

/// The two amplitude reflection coefficients of a plane wave hitting a half-space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FresnelCoefficients {
    /// Perpendicular (s, TE) polarization.
    pub te: Complex64,
    /// Parallel (p, TM) polarization.
    pub tm: Complex64,
}

impl FresnelCoefficients {
    /// The unpolarized power reflectance (|Γ_TE|² + |Γ_TM|²)/2, in [0, 1].
    pub fn power_reflectance(&self) -> f64 {
        0.5 * (self.te.norm_sqr() + self.tm.norm_sqr())
    }
}

/// √(ε − sin²θ) with the root whose imaginary part is ≤ 0 (a decaying wave in the
/// lossy medium for e^{+jωt}).
fn normal_wavenumber_ratio(eps: Complex64, cos_incidence: f64) -> Complex64 {
    let sin2 = 1.0 - cos_incidence * cos_incidence;
    (eps - sin2).sqrt()
}

/// Fresnel amplitude coefficients for a wave in air hitting a half-space of relative
/// permittivity `eps`, with `cos_incidence` = cos θ (clamped to [0, 1]).
pub fn fresnel_reflection(eps: Complex64, cos_incidence: f64) -> FresnelCoefficients {
    let c = cos_incidence.clamp(0.0, 1.0);
    let root = normal_wavenumber_ratio(eps, c);
    let te = (c - root) / (c + root);
    let tm = (eps * c - root) / (eps * c + root);
    FresnelCoefficients { te, tm }
}

/// Unpolarized power reflectance of a half-space (see the module doc).
pub fn power_reflectance(eps: Complex64, cos_incidence: f64) -> f64 {
    fresnel_reflection(eps, cos_incidence).power_reflectance()
}

/// Unpolarized power transmittance of a homogeneous slab of thickness `thickness_m`
/// (ITU-R P.2040-1 §3.3, single layer with multiple internal reflections), for a wave of
/// free-space wavenumber `wavenumber_rad_per_m` at `cos_incidence` = cos θ:
///
/// T = (1 − Γ²) e^{−jq} / (1 − Γ² e^{−j2q}),  q = k0 d √(ε − sin²θ),
///
/// per polarization, then averaged in power. The phase reference of the air path is
/// irrelevant to |T|² and omitted.
pub fn slab_power_transmittance(
    eps: Complex64,
    cos_incidence: f64,
    thickness_m: f64,
    wavenumber_rad_per_m: f64,
) -> f64 {
    let c = cos_incidence.clamp(0.0, 1.0);
    let root = normal_wavenumber_ratio(eps, c);
    let q = root * (wavenumber_rad_per_m * thickness_m);
    let j = Complex64::i();
    let one_way = (-j * q).exp();
    let round_trip = one_way * one_way;
    let gamma = fresnel_reflection(eps, c);
    let t = |g: Complex64| {
        let g2 = g * g;
        ((1.0 - g2) * one_way / (1.0 - g2 * round_trip)).norm_sqr()
    };
    let value = 0.5 * (t(gamma.te) + t(gamma.tm));
    if value.is_finite() { value } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::material::{RadioMaterial, complex_permittivity};
    use tessera_shared::material::Material;

    #[test]
    fn normal_incidence_matches_the_closed_form() {
        for m in [Material::Concrete, Material::Plasterboard, Material::Glass, Material::Metal] {
            let eps = RadioMaterial::at_frequency(m, 60.0).unwrap().relative_permittivity;
            let want = ((1.0 - eps.sqrt()) / (1.0 + eps.sqrt())).norm();
            let g = fresnel_reflection(eps, 1.0);
            assert!((g.te.norm() - want).abs() < 1e-12, "{m:?}");
            assert!((g.tm.norm() - want).abs() < 1e-12, "{m:?}");
            assert!((power_reflectance(eps, 1.0) - want * want).abs() < 1e-12);
        }
        // Hand value: ε = 4 → |Γ| = 1/3.
        let g = fresnel_reflection(Complex64::new(4.0, 0.0), 1.0);
        assert!((g.te.norm() - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn tm_has_its_minimum_at_brewsters_angle_for_a_low_loss_material() {
        // ε' = 4, σ tiny: Brewster at atan(2) = 63.435°.
        let eps = complex_permittivity(4.0, 1e-4, 60.0);
        let brewster = 2f64.atan().to_degrees();
        let (mut best_deg, mut best) = (0.0, f64::INFINITY);
        for i in 0..=9000 {
            let deg = i as f64 * 0.01;
            let g = fresnel_reflection(eps, deg.to_radians().cos()).tm.norm();
            if g < best {
                (best_deg, best) = (deg, g);
            }
        }
        assert!((best_deg - brewster).abs() < 0.05, "minimum at {best_deg}°");
        assert!(best < 1e-3, "|Γ_TM| at the minimum = {best}");
        let te = fresnel_reflection(eps, brewster.to_radians().cos()).te.norm();
        assert!(te > 0.5, "TE is not small at Brewster: {te}");
    }

    #[test]
    fn metal_reflects_almost_everything() {
        let eps = RadioMaterial::at_frequency(Material::Metal, 60.0).unwrap().relative_permittivity;
        // ε ≈ 1 − j3·10⁶: TE stays above 0.999; TM loses ≈ 2/(cosθ·|√ε|) (0.5 % at 73°).
        for (c, min) in [(1.0, 0.998), (0.7, 0.996), (0.3, 0.99)] {
            let r = power_reflectance(eps, c);
            assert!(r > min && r <= 1.0, "{c}: {r}");
        }
    }

    #[test]
    fn lossless_half_wave_slab_is_transparent_and_lossy_slab_decays() {
        let k0 = core::f64::consts::TAU / 5e-3;
        let eps = Complex64::new(4.0, 0.0);
        // Half a wavelength inside the slab at normal incidence: λ/(2√ε) = 1.25 mm.
        let t = slab_power_transmittance(eps, 1.0, 1.25e-3, k0);
        assert!((t - 1.0).abs() < 1e-9, "{t}");
        // Quarter wave: the two interface reflections add, T < 1, and R + T = 1.
        let t = slab_power_transmittance(eps, 1.0, 0.625e-3, k0);
        let g2 = (1.0f64 / 3.0).powi(2);
        let r_slab = 4.0 * g2 / (1.0 + g2).powi(2);
        assert!((t - (1.0 - r_slab)).abs() < 1e-9, "{t}");
        // 20 cm of plasterboard at 60 GHz: the internal attenuation alone is ~78 dB.
        let eps = RadioMaterial::at_frequency(Material::Plasterboard, 60.0)
            .unwrap()
            .relative_permittivity;
        let db = -10.0 * slab_power_transmittance(eps, 1.0, 0.2, k0).log10();
        assert!(db > 70.0 && db < 90.0, "{db} dB");
    }
}
