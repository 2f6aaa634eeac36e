//! ITU-R P.2040 building materials: ε' = a·f^b, σ = c·f^d with f in GHz, each valid
//! over a frequency range (the table Sionna RT ships; DESIGN.md §4).

use core::fmt;

use serde::{Deserialize, Serialize};

/// A building material of ITU-R P.2040-1 Table 3. The file form is kebab-case
/// (`"ceiling-board"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Material {
    /// Concrete, 1–100 GHz.
    Concrete,
    /// Plasterboard, 1–100 GHz.
    Plasterboard,
    /// Wood, 0.001–100 GHz.
    Wood,
    /// Glass, 0.1–100 GHz.
    Glass,
    /// Ceiling board, 1–100 GHz.
    CeilingBoard,
    /// Floorboard, 50–100 GHz.
    Floorboard,
    /// Marble, 1–60 GHz.
    Marble,
    /// Metal (ε' = 1, σ = 10⁷ S/m), 1–100 GHz.
    Metal,
}

/// The ITU-R P.2040 coefficients of one material and where they hold.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ItuCoefficients {
    /// ε' = a·f^b.
    pub a: f32,
    /// ε' = a·f^b.
    pub b: f32,
    /// σ = c·f^d, S/m.
    pub c: f32,
    /// σ = c·f^d.
    pub d: f32,
    /// Lowest frequency the fit holds at, GHz.
    pub min_ghz: f32,
    /// Highest frequency the fit holds at, GHz.
    pub max_ghz: f32,
}

/// A material asked for outside its fitted frequency range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutOfRange {
    /// The material.
    pub material: Material,
    /// The frequency asked for, GHz.
    pub frequency_ghz: f32,
}

impl fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = self.material.coefficients();
        write!(
            f,
            "material `{}` is defined for {}–{} GHz only, not {} GHz",
            self.material.name(),
            c.min_ghz,
            c.max_ghz,
            self.frequency_ghz
        )
    }
}

impl core::error::Error for OutOfRange {}

impl Material {
    /// Every material, in table order.
    pub const ALL: [Material; 8] = [
        Material::Concrete,
        Material::Plasterboard,
        Material::Wood,
        Material::Glass,
        Material::CeilingBoard,
        Material::Floorboard,
        Material::Marble,
        Material::Metal,
    ];

    /// The file-form name (`"ceiling-board"`).
    pub fn name(self) -> &'static str {
        match self {
            Material::Concrete => "concrete",
            Material::Plasterboard => "plasterboard",
            Material::Wood => "wood",
            Material::Glass => "glass",
            Material::CeilingBoard => "ceiling-board",
            Material::Floorboard => "floorboard",
            Material::Marble => "marble",
            Material::Metal => "metal",
        }
    }

    /// The radio-material name Sionna RT / Mitsuba scenes use (`"itu_ceiling_board"`).
    pub fn itu_radio_material(self) -> &'static str {
        match self {
            Material::Concrete => "itu_concrete",
            Material::Plasterboard => "itu_plasterboard",
            Material::Wood => "itu_wood",
            Material::Glass => "itu_glass",
            Material::CeilingBoard => "itu_ceiling_board",
            Material::Floorboard => "itu_floorboard",
            Material::Marble => "itu_marble",
            Material::Metal => "itu_metal",
        }
    }

    /// The P.2040 coefficients and validity range.
    pub const fn coefficients(self) -> ItuCoefficients {
        let (a, b, c, d, min_ghz, max_ghz) = match self {
            Material::Concrete => (5.24, 0.0, 0.0462, 0.7822, 1.0, 100.0),
            Material::Plasterboard => (2.73, 0.0, 0.0085, 0.9395, 1.0, 100.0),
            Material::Wood => (1.99, 0.0, 0.0047, 1.0718, 0.001, 100.0),
            Material::Glass => (6.31, 0.0, 0.0036, 1.3394, 0.1, 100.0),
            Material::CeilingBoard => (1.48, 0.0, 0.0011, 1.0750, 1.0, 100.0),
            Material::Floorboard => (3.66, 0.0, 0.0044, 1.3515, 50.0, 100.0),
            Material::Marble => (7.074, 0.0, 0.0055, 0.9262, 1.0, 60.0),
            Material::Metal => (1.0, 0.0, 1e7, 0.0, 1.0, 100.0),
        };
        ItuCoefficients { a, b, c, d, min_ghz, max_ghz }
    }

    /// (ε' relative permittivity, σ conductivity in S/m) at `frequency_ghz`, or an
    /// error naming the material and its range when the fit does not hold there.
    pub fn properties(self, frequency_ghz: f32) -> Result<(f32, f32), OutOfRange> {
        let c = self.coefficients();
        if !(frequency_ghz >= c.min_ghz && frequency_ghz <= c.max_ghz) {
            return Err(OutOfRange { material: self, frequency_ghz });
        }
        Ok((c.a * libm::powf(frequency_ghz, c.b), c.c * libm::powf(frequency_ghz, c.d)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_at_60_ghz_match_the_design_table() {
        let cases = [
            (Material::Concrete, 5.24, 1.14),
            (Material::Plasterboard, 2.73, 0.398),
            (Material::Wood, 1.99, 0.378),
            (Material::Glass, 6.31, 0.867),
            (Material::CeilingBoard, 1.48, 0.090),
            (Material::Floorboard, 3.66, 1.11),
            (Material::Marble, 7.074, 0.244),
        ];
        for (m, eps, sigma) in cases {
            let (e, s) = m.properties(60.0).unwrap();
            assert!((e - eps).abs() < 1e-4, "{m:?}");
            assert!((s - sigma).abs() / sigma < 0.01, "{m:?}: {s} vs {sigma}");
        }
    }

    #[test]
    fn out_of_range_names_material_and_range() {
        let e = Material::Floorboard.properties(28.0).unwrap_err();
        assert_eq!(e.material, Material::Floorboard);
        let mut buf = heapless::String::<96>::new();
        core::fmt::write(&mut buf, format_args!("{e}")).unwrap();
        assert!(buf.contains("floorboard") && buf.contains("50–100 GHz"), "{buf}");
        assert!(Material::Marble.properties(60.5).is_err());
        assert!(Material::Concrete.properties(f32::NAN).is_err());
    }
}
