//! The traced world of one scenario and its three cache levels (DESIGN.md §4):
//!
//! - [`World::new`] — static per scenario: scene and BVH, materials at the scenario
//!   frequency, the AP's image tree, and per tile the AP visibility, the AP → tile
//!   geometry and the sectors' radiated power towards it;
//! - [`World::link`] — per user position: the wall paths (direct + image method) and
//!   their power, and per tile the tile → user visibility, geometry and PO subdivision;
//! - [`World::received_power`] — per set of tile angles: only the tile integrals, no
//!   allocation; [`World::received_power_batch`] evaluates many environments with rayon.
//!
//! Powers are incoherent sums over paths and tiles (coherent only within a tile), per
//! AP sector: P_k = Σ_sectors P_t · (Σ_wall paths G_t |a_p|² + Σ_tiles G_t |h_tile|²).
//! Users have isotropic antennas. Positions are world-frame metres.
//!
//! Where things are: `options.rs` (tile model, tracer options), `errors.rs` (refused
//! positions and evaluations), `link.rs` (the per-user cache: [`UserLink`], position
//! checks), `power.rs` (the evaluation: [`PowerReport`], [`World::received_power`]) and
//! `pose.rs` (the tile frame and focusing angles), `as_built.rs` (the room as built:
//! tile mounts, AP, materials); everything is re-exported here. This
//! file holds [`World`] itself and its static cache.

use glam::{DVec2, DVec3};
use tessera_shared::geometry::Vec3;
use tessera_shared::material::Material;
use tessera_shared::scenario::Tile;
use tessera_shared::{Scenario, TileAngles};

use crate::rt::antenna::SectorAntenna;
use crate::rt::image_method::ImageTree;
use crate::rt::material::{RadioMaterial, wavelength_m};
use crate::rt::path::MAX_REFLECTION_ORDER;
use crate::rt::scene::{Scene, SceneError};
use crate::rt::tile_plates::TilePlates;
use crate::rt::tile_po::hexagon_local_vertices;

mod as_built;
mod errors;
mod link;
mod options;
mod pose;
mod power;

pub use as_built::{AsBuilt, TileMount};
pub use errors::{PowerError, UncachedError, UserPositionError};
use link::TileSources;
pub use link::UserLink;
pub use options::{TileModel, TracerOptions};
pub use pose::{TileFrame, focus_tile_angles};
pub use power::{Environment, POWER_FLOOR_DBM, PowerReport, mw_to_dbm};

/// The traced world of one scenario.
#[derive(Clone, Debug)]
pub struct World {
    scenario: Scenario,
    options: TracerOptions,
    scene: Scene,
    sectors: Vec<SectorAntenna>,
    access_point: DVec3,
    images: ImageTree,
    wavelength_m: f64,
    wavenumber_rad_per_m: f64,
    metal: RadioMaterial,
    circumradius_m: f64,
    hexagon: [DVec2; 6],
    /// The nominal tile layout (the model the device aims with).
    layout: Vec<Tile>,
    /// Where each tile really hangs (the traced truth; nominal unless built as built).
    mounts: Vec<TileMount>,
    /// The tiles at rest, as obstacles of the wall paths.
    plates: TilePlates,
    sources: TileSources,
    /// Per segment: its centroid and whether the AP sees it.
    segment_centroids: Vec<(DVec3, bool)>,
}

fn dvec(v: &Vec3) -> DVec3 {
    DVec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

impl World {
    /// Builds the world of `scenario` exactly as it describes the room: validates it,
    /// builds the scene, evaluates the materials at the scenario frequency and fills the
    /// static caches.
    pub fn new(scenario: &Scenario, options: TracerOptions) -> Result<World, SceneError> {
        Self::as_built(scenario, &AsBuilt::nominal(scenario), options)
    }

    /// The world of `scenario` as built: the tracer traces `as_built` (tile mounts, the
    /// access point and its sectors, wall permittivities) while [`World::scenario`] and
    /// [`World::focus_angles`] stay the nominal model the device aims with.
    pub fn as_built(
        scenario: &Scenario,
        as_built: &AsBuilt,
        options: TracerOptions,
    ) -> Result<World, SceneError> {
        scenario.validate().map_err(SceneError::InvalidScenario)?;
        as_built.check_counts(scenario)?;
        if options.reflection_order > MAX_REFLECTION_ORDER {
            return Err(SceneError::ReflectionOrderTooHigh {
                order: options.reflection_order,
                max: MAX_REFLECTION_ORDER,
            });
        }
        let frequency_ghz = f64::from(scenario.frequency_ghz);
        let mut scene = Scene::new(&scenario.walls, frequency_ghz)?;
        scene.scale_permittivity(&as_built.wall_permittivity_scale);
        let access_point = as_built.access_point;
        if let Some(wall) = scene.wall_containing(access_point) {
            return Err(SceneError::AccessPointInsideWall { wall });
        }
        if !scene.contains_point(access_point) {
            return Err(SceneError::AccessPointOutsideScene);
        }
        let sectors = scenario
            .access_point
            .sectors
            .iter()
            .zip(&as_built.sector_look_at)
            .enumerate()
            .map(|(i, (s, look_at))| {
                SectorAntenna::new(access_point, *look_at, f64::from(s.power_dbm), s.pattern)
                    .ok_or(SceneError::SectorWithoutBoresight { sector: i })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let metal = RadioMaterial::at_frequency(Material::Metal, frequency_ghz).map_err(|e| {
            let c = e.material.coefficients();
            SceneError::MaterialOutOfRange {
                wall: None,
                material: Material::Metal,
                min_ghz: c.min_ghz,
                max_ghz: c.max_ghz,
                frequency_ghz: e.frequency_ghz,
            }
        })?;
        let images = ImageTree::new(&scene, access_point, options.reflection_order);
        let layout: Vec<Tile> =
            (0..scenario.tile_count()).filter_map(|i| scenario.tile(i)).collect();
        let circumradius_m = f64::from(scenario.tiles.circumradius_m);
        let hexagon = hexagon_local_vertices(circumradius_m);
        let rest_plates =
            layout.iter().zip(&as_built.tiles).map(|(t, m)| (m.centre, m.frame(t.limits.rest())));
        let lambda = wavelength_m(frequency_ghz);
        let mut world = World {
            scenario: scenario.clone(),
            options,
            scene,
            sectors,
            access_point,
            images,
            wavelength_m: lambda,
            wavenumber_rad_per_m: core::f64::consts::TAU / lambda,
            metal,
            circumradius_m,
            hexagon,
            plates: TilePlates::new(rest_plates, &hexagon),
            layout,
            mounts: as_built.tiles.clone(),
            sources: TileSources::default(),
            segment_centroids: Vec::new(),
        };
        world.sources = world.tile_sources();
        world.segment_centroids = (0..scenario.segment_count())
            .filter_map(|l| scenario.segment(l))
            .map(|s| {
                let c = dvec(&s.centroid);
                (c, world.scene.line_of_sight(access_point, c))
            })
            .collect();
        Ok(world)
    }

    /// The scenario this world traces.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The tracer options.
    pub fn options(&self) -> &TracerOptions {
        &self.options
    }

    /// The static scene (walls, faces, BVH).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Where the traced access point stands (as built), world frame, metres.
    pub fn access_point_position(&self) -> DVec3 {
        self.access_point
    }

    /// The access-point sectors.
    pub fn sectors(&self) -> &[SectorAntenna] {
        &self.sectors
    }

    /// Free-space wavelength, metres.
    pub fn wavelength_m(&self) -> f64 {
        self.wavelength_m
    }

    /// Number of tiles (global numbering).
    pub fn tile_count(&self) -> usize {
        self.layout.len()
    }

    /// Number of segments L.
    pub fn segment_count(&self) -> usize {
        self.segment_centroids.len()
    }

    /// The tile layout (centres, segments, limits), global numbering.
    pub fn tiles(&self) -> &[Tile] {
        &self.layout
    }

    /// True when nothing blocks the segment between `a` and `b` (metres).
    pub fn line_of_sight(&self, a: &Vec3, b: &Vec3) -> bool {
        self.scene.line_of_sight(dvec(a), dvec(b))
    }

    /// True when the AP sees the centre of global tile `tile`.
    pub fn access_point_sees_tile(&self, tile: usize) -> bool {
        self.sources.tiles.get(tile).is_some_and(|s| s.access_point_visible)
    }

    /// The rest angles of every tile (θ = 90°, φ = φ0, inside the servo limits).
    pub fn rest_angles(&self) -> Vec<TileAngles> {
        self.layout.iter().map(|t| t.limits.rest()).collect()
    }

    /// Writes into `out` (one entry per tile) the servo angles that focus every tile of
    /// segment l on `focal_points[l]`, or all tiles on `focal_points[0]` (see
    /// [`focus_tile_angles`]).
    pub fn focus_angles_into(&self, focal_points: &[Vec3], out: &mut [TileAngles]) {
        focus_tile_angles(&self.layout, &self.scenario.access_point(), focal_points, out);
    }

    /// The angles of [`World::focus_angles_into`] as a new vector.
    pub fn focus_angles(&self, focal_points: &[Vec3]) -> Vec<TileAngles> {
        let mut out = self.rest_angles();
        self.focus_angles_into(focal_points, &mut out);
        out
    }
}

#[cfg(test)]
fn conference_world(model: TileModel) -> World {
    World::new(
        &Scenario::preset(tessera_shared::Preset::Conference2Ue),
        TracerOptions::with_tile_model(model),
    )
    .unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worlds_and_links_can_be_shared_across_threads() {
        fn shareable<T: Send + Sync>() {}
        shareable::<World>();
        shareable::<UserLink>();
        shareable::<PowerReport>();
    }
}
