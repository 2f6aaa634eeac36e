//! Radio materials: the complex relative permittivity ε = ε' − j σ/(ε0 ω) of an ITU-R
//! P.2040 material at the scenario frequency (DESIGN.md §4).

use num_complex::Complex64;
use tessera_shared::material::{Material, OutOfRange};

/// Vacuum permittivity ε0, F/m.
pub const VACUUM_PERMITTIVITY_F_PER_M: f64 = 8.854_187_812_8e-12;

/// Speed of light in vacuum, m/s.
pub const SPEED_OF_LIGHT_M_PER_S: f64 = 299_792_458.0;

/// A material evaluated at one frequency.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadioMaterial {
    /// Which P.2040 material this is.
    pub material: Material,
    /// Complex relative permittivity ε = ε' − j σ/(ε0 ω) (time convention e^{+jωt}).
    pub relative_permittivity: Complex64,
}

impl RadioMaterial {
    /// `material` at `frequency_ghz`, or the error naming the material and its range
    /// when the P.2040 fit does not hold there.
    pub fn at_frequency(material: Material, frequency_ghz: f64) -> Result<Self, OutOfRange> {
        let (eps_real, sigma_s_per_m) = material.properties(frequency_ghz as f32)?;
        Ok(Self {
            material,
            relative_permittivity: complex_permittivity(
                f64::from(eps_real),
                f64::from(sigma_s_per_m),
                frequency_ghz,
            ),
        })
    }
}

/// ε = ε' − j σ/(ε0 ω) for relative permittivity `eps_real`, conductivity
/// `sigma_s_per_m` (S/m) and frequency `frequency_ghz` (GHz).
pub fn complex_permittivity(eps_real: f64, sigma_s_per_m: f64, frequency_ghz: f64) -> Complex64 {
    let omega = core::f64::consts::TAU * frequency_ghz * 1e9;
    Complex64::new(eps_real, -sigma_s_per_m / (VACUUM_PERMITTIVITY_F_PER_M * omega))
}

/// Free-space wavelength at `frequency_ghz`, metres.
pub fn wavelength_m(frequency_ghz: f64) -> f64 {
    SPEED_OF_LIGHT_M_PER_S / (frequency_ghz * 1e9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn concrete_at_60_ghz_matches_the_hand_computed_loss_term() {
        let m = RadioMaterial::at_frequency(Material::Concrete, 60.0).unwrap();
        // σ = 0.0462·60^0.7822 = 1.136 S/m; σ/(ε0·2π·60e9) = 0.3404.
        let sigma = 0.0462 * 60f64.powf(0.7822);
        let want = sigma / (VACUUM_PERMITTIVITY_F_PER_M * core::f64::consts::TAU * 60e9);
        assert!((m.relative_permittivity.re - 5.24).abs() < 1e-5);
        assert!((m.relative_permittivity.im + want).abs() < 1e-5, "{}", m.relative_permittivity);
        assert!((want - 0.3404).abs() < 1e-3);
    }

    #[test]
    fn out_of_range_names_the_material() {
        let e = RadioMaterial::at_frequency(Material::Marble, 70.0).unwrap_err();
        assert_eq!(e.material, Material::Marble);
        assert!(e.to_string().contains("marble"));
    }

    #[test]
    fn wavelength_at_60_ghz_is_five_millimetres() {
        assert!((wavelength_m(60.0) - 4.9965e-3).abs() < 1e-6);
    }
}
