//! What the tracer is asked to do: the tile reflection model and the tracing options.

use core::fmt;

use clap::ValueEnum;

/// How tiles reflect. On the command line (`--tile-model`) and in reports it is spelled
/// `po` or `go` (its [`ValueEnum`] names, also its [`Display`](fmt::Display)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, ValueEnum)]
pub enum TileModel {
    /// Physical optics over the hexagon (DESIGN.md §4): diffraction-limited beams,
    /// side lobes. The default.
    #[default]
    #[value(name = "po")]
    PhysicalOptics,
    /// Geometric optics: image-source Friis when the specular point is on the tile,
    /// else nothing (the model of an exact image-method solver such as Sionna RT).
    #[value(name = "go")]
    GeometricOptics,
}

impl fmt::Display for TileModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.to_possible_value() {
            Some(v) => f.pad(v.get_name()),
            None => fmt::Debug::fmt(self, f),
        }
    }
}

/// Options of the tracer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracerOptions {
    /// Tile reflection model.
    pub tile_model: TileModel,
    /// Highest number of wall reflections per path (0 = direct path only; at most
    /// [`MAX_REFLECTION_ORDER`](crate::rt::path::MAX_REFLECTION_ORDER)).
    pub reflection_order: usize,
    /// ψ_tol of the PO subdivision rule, radians.
    pub phase_tolerance_rad: f64,
    /// Cap on the PO subdivision n (reached only within centimetres of a tile).
    pub max_subdivisions: usize,
    /// Also trace the tile paths with one wall reflection beside the tile,
    /// AP → wall → tile → user and AP → tile → wall → user
    /// ([`wall_leg`](crate::rt::wall_leg)). On by default for GO; off by default for PO,
    /// where they cost ≈ 10× the evaluation time and move the focused power by ≈ 0.1 dB
    /// (firmware-sim/README.md, "Wall–tile paths").
    pub wall_tile_paths: bool,
}

impl Default for TracerOptions {
    fn default() -> Self {
        Self {
            tile_model: TileModel::PhysicalOptics,
            reflection_order: 2,
            phase_tolerance_rad: 0.1,
            max_subdivisions: 32,
            wall_tile_paths: false,
        }
    }
}

impl TracerOptions {
    /// The default options of tile model `tile_model` (wall–tile paths on for GO only).
    pub fn with_tile_model(tile_model: TileModel) -> Self {
        let wall_tile_paths = tile_model == TileModel::GeometricOptics;
        Self { tile_model, wall_tile_paths, ..Self::default() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_models_are_spelled_po_and_go() {
        for (model, name) in [(TileModel::PhysicalOptics, "po"), (TileModel::GeometricOptics, "go")]
        {
            assert_eq!(model.to_string(), name);
            assert_eq!(TileModel::from_str(name, false), Ok(model));
        }
        assert!(TileModel::from_str("physical-optics", false).is_err());
    }
}
