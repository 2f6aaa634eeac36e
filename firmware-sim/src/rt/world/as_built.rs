//! The room as built, as the tracer traces it: where each tile really hangs and how its
//! mount is turned, where the access point really stands and where its sectors really
//! point, and how far each wall's permittivity is from its P.2040 value.
//!
//! The nominal scenario ([`World::scenario`](super::World::scenario)) stays the model
//! the device aims with ([`World::focus_angles`](super::World::focus_angles)); an
//! [`AsBuilt`] is the truth the tracer scores. [`AsBuilt::nominal`] is the scenario
//! itself, and a world built from it traces exactly what [`World::new`](super::World::new)
//! does, bit for bit.

use glam::{DMat3, DVec3};
use tessera_shared::{Scenario, TileAngles};

use super::{TileFrame, dvec};
use crate::rt::SceneError;

/// Where one tile really is: its centre and the rotation of its mount (its panel's
/// mounting error), world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TileMount {
    /// Centre of the tile, metres.
    pub centre: DVec3,
    /// Rotation of the mount applied to the tile's frame; `None` is the nominal mount
    /// (no rotation, and no arithmetic).
    pub rotation: Option<DMat3>,
}

impl TileMount {
    /// The tile's frame at servo angles `angles` on this mount: the nominal frame of
    /// [`TileFrame::new`] turned by the mount's rotation.
    pub fn frame(&self, angles: TileAngles) -> TileFrame {
        let frame = TileFrame::new(angles);
        match &self.rotation {
            None => frame,
            Some(r) => TileFrame { x: *r * frame.x, y: *r * frame.y, normal: *r * frame.normal },
        }
    }
}

/// The traced geometry of the room as built.
#[derive(Clone, Debug, PartialEq)]
pub struct AsBuilt {
    /// One mount per tile, global numbering.
    pub tiles: Vec<TileMount>,
    /// The access point's position, metres.
    pub access_point: DVec3,
    /// Each sector's boresight target, metres (the AP's error moves and turns it).
    pub sector_look_at: Vec<DVec3>,
    /// Each wall's permittivity scale (1 = its P.2040 value), scenario order.
    pub wall_permittivity_scale: Vec<f64>,
}

impl AsBuilt {
    /// The room exactly as the scenario describes it.
    pub fn nominal(scenario: &Scenario) -> Self {
        Self {
            tiles: (0..scenario.tile_count())
                .filter_map(|i| scenario.tile(i))
                .map(|t| TileMount { centre: dvec(&t.centre), rotation: None })
                .collect(),
            access_point: dvec(&scenario.access_point()),
            sector_look_at: scenario
                .access_point
                .sectors
                .iter()
                .map(|s| DVec3::from_array(s.look_at.map(f64::from)))
                .collect(),
            wall_permittivity_scale: vec![1.0; scenario.walls.len()],
        }
    }

    /// Why this geometry does not fit `scenario` (a list of the wrong length), if so.
    pub fn check_counts(&self, scenario: &Scenario) -> Result<(), SceneError> {
        let counts = [
            ("tiles", scenario.tile_count(), self.tiles.len()),
            ("sectors", scenario.access_point.sectors.len(), self.sector_look_at.len()),
            ("walls", scenario.walls.len(), self.wall_permittivity_scale.len()),
        ];
        match counts.into_iter().find(|(_, want, got)| want != got) {
            Some((what, expected, got)) => Err(SceneError::AsBuiltMismatch { what, expected, got }),
            None => Ok(()),
        }
    }
}
