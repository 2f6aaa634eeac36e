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

use core::fmt;

use glam::{DVec2, DVec3};
use rayon::prelude::*;
use tessera_shared::compat::VisibilityMask;
use tessera_shared::geometry::Vec3;
use tessera_shared::limits::{MAX_SEGMENTS, MAX_USERS};
use tessera_shared::material::Material;
use tessera_shared::scenario::Tile;
use tessera_shared::{Scenario, TileAngles};

use crate::rt::antenna::SectorAntenna;
use crate::rt::direct::direct_path;
use crate::rt::fresnel::power_reflectance;
use crate::rt::image_method::ImageTree;
use crate::rt::material::{RadioMaterial, wavelength_m};
use crate::rt::path::{MAX_REFLECTION_ORDER, WallPath};
use crate::rt::scene::{Scene, SceneError};
use crate::rt::tile_go::go_tile_gain;
use crate::rt::tile_po::{hexagon_local_vertices, po_plate_channel, subdivisions};

/// Received powers are floored here, dBm, so they are always finite.
pub const POWER_FLOOR_DBM: f64 = -150.0;

/// A user closer than this to the access point (metres) is rejected.
const MIN_ACCESS_POINT_DISTANCE_M: f64 = 0.01;

/// How tiles reflect.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TileModel {
    /// Physical optics over the hexagon (DESIGN.md §4): diffraction-limited beams,
    /// side lobes. The default.
    #[default]
    PhysicalOptics,
    /// Geometric optics: image-source Friis when the specular point is on the tile,
    /// else nothing (the model of an exact image-method solver such as Sionna RT).
    GeometricOptics,
}

impl TileModel {
    /// The short name used on the command line: `po` or `go`.
    pub fn name(self) -> &'static str {
        match self {
            TileModel::PhysicalOptics => "po",
            TileModel::GeometricOptics => "go",
        }
    }

    /// The model called `po` or `go`.
    pub fn from_name(name: &str) -> Option<TileModel> {
        match name {
            "po" => Some(TileModel::PhysicalOptics),
            "go" => Some(TileModel::GeometricOptics),
            _ => None,
        }
    }
}

/// Options of the tracer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracerOptions {
    /// Tile reflection model.
    pub tile_model: TileModel,
    /// Highest number of wall reflections per path (0 = direct path only; at most
    /// [`MAX_REFLECTION_ORDER`]).
    pub reflection_order: usize,
    /// ψ_tol of the PO subdivision rule, radians.
    pub phase_tolerance_rad: f64,
    /// Cap on the PO subdivision n (reached only within centimetres of a tile).
    pub max_subdivisions: usize,
}

impl Default for TracerOptions {
    fn default() -> Self {
        Self {
            tile_model: TileModel::PhysicalOptics,
            reflection_order: 2,
            phase_tolerance_rad: 0.1,
            max_subdivisions: 32,
        }
    }
}

impl TracerOptions {
    /// The default options with tile model `tile_model`.
    pub fn with_tile_model(tile_model: TileModel) -> Self {
        Self { tile_model, ..Self::default() }
    }
}

/// Why a user position cannot be traced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UserPositionError {
    /// A coordinate is NaN or infinite.
    NotFinite,
    /// The position lies outside the box bounding the scene's walls.
    OutsideScene,
    /// The position lies inside (or on) a wall box.
    InsideWall {
        /// Index of the wall in the scenario.
        wall: usize,
        /// Its material.
        material: Material,
    },
    /// The position is within a centimetre of the access point.
    AtAccessPoint,
    /// The position is within one circumradius of a tile centre.
    AtTile {
        /// Global index of the tile.
        tile: usize,
    },
}

impl fmt::Display for UserPositionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UserPositionError::NotFinite => f.write_str("user position is not finite"),
            UserPositionError::OutsideScene => f.write_str("user position is outside the scene"),
            UserPositionError::InsideWall { wall, material } => {
                write!(f, "user position is inside wall {wall} ({})", material.name())
            }
            UserPositionError::AtAccessPoint => f.write_str("user position is at the access point"),
            UserPositionError::AtTile { tile } => write!(f, "user position is on tile {tile}"),
        }
    }
}

impl core::error::Error for UserPositionError {}

/// Why an evaluation was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PowerError {
    /// More users than a [`PowerReport`] holds.
    TooManyUsers {
        /// Users given.
        got: usize,
    },
    /// The angle slice does not have one entry per tile.
    AngleCount {
        /// Tiles in the scenario.
        expected: usize,
        /// Angles given.
        got: usize,
    },
    /// A batch's output slice is not as long as its environment slice.
    BatchLength {
        /// Environments.
        environments: usize,
        /// Reports.
        reports: usize,
    },
}

impl fmt::Display for PowerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PowerError::TooManyUsers { got } => {
                write!(f, "{got} users given, at most {MAX_USERS} supported")
            }
            PowerError::AngleCount { expected, got } => {
                write!(f, "{got} tile angles given, the scenario has {expected} tiles")
            }
            PowerError::BatchLength { environments, reports } => {
                write!(f, "{environments} environments but {reports} reports")
            }
        }
    }
}

impl core::error::Error for PowerError {}

/// Static per-tile data: AP → tile geometry and the power radiated towards the tile.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TileSource {
    /// Tile centre, metres.
    centre: DVec3,
    /// Access point − tile centre, metres.
    to_access_point: DVec3,
    /// |to_access_point|, metres.
    access_point_distance_m: f64,
    /// Nothing blocks AP → tile centre.
    access_point_visible: bool,
    /// Σ_sectors P_t·G_t towards the tile centre, mW.
    eirp_mw: f64,
    /// Global segment index.
    segment: usize,
}

/// Per-user, per-tile data.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TileReceiver {
    /// User − tile centre, metres.
    to_user: DVec3,
    /// Nothing blocks tile centre → user (and the AP sees the tile).
    visible: bool,
    /// PO subdivision n for this AP–tile–user triple.
    subdivisions: u16,
}

/// Everything about one user position that does not depend on the tile angles.
#[derive(Clone, Debug, PartialEq)]
pub struct UserLink {
    position: DVec3,
    wall_paths: Vec<WallPath>,
    wall_power_mw: f64,
    tiles: Vec<TileReceiver>,
    segments_visible: u16,
}

impl UserLink {
    /// The user position, world frame, metres.
    pub fn position(&self) -> DVec3 {
        self.position
    }

    /// The direct path (always present, possibly through walls) and every valid wall
    /// reflection.
    pub fn wall_paths(&self) -> &[WallPath] {
        &self.wall_paths
    }

    /// Received power over the wall paths, summed over sectors, mW.
    pub fn wall_power_mw(&self) -> f64 {
        self.wall_power_mw
    }

    /// True when the centre of global tile `tile` sees this user and the AP sees it.
    pub fn tile_visible(&self, tile: usize) -> bool {
        self.tiles.get(tile).is_some_and(|t| t.visible)
    }

    /// The PO subdivision n used for global tile `tile`.
    pub fn tile_subdivisions(&self, tile: usize) -> Option<usize> {
        self.tiles.get(tile).map(|t| t.subdivisions as usize)
    }
}

/// Received powers of one evaluation. Fixed-size, so evaluating allocates nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PowerReport {
    /// Users evaluated (K).
    pub users: usize,
    /// Segments of the scenario (L).
    pub segments: usize,
    /// Total received power per user, dBm, floored at [`POWER_FLOOR_DBM`].
    pub power_dbm: [f64; MAX_USERS],
    /// Wall-path part of each user's power (the no-reflector level), mW.
    pub wall_power_mw: [f64; MAX_USERS],
    /// Tile part of each user's power per segment, mW: `segment_power_mw[k][l]`.
    pub segment_power_mw: [[f64; MAX_SEGMENTS]; MAX_USERS],
}

impl Default for PowerReport {
    fn default() -> Self {
        Self {
            users: 0,
            segments: 0,
            power_dbm: [POWER_FLOOR_DBM; MAX_USERS],
            wall_power_mw: [0.0; MAX_USERS],
            segment_power_mw: [[0.0; MAX_SEGMENTS]; MAX_USERS],
        }
    }
}

/// `mw` in dBm, floored at [`POWER_FLOOR_DBM`] (0, negative or NaN give the floor).
pub fn mw_to_dbm(mw: f64) -> f64 {
    let dbm = 10.0 * mw.log10();
    if dbm.is_nan() { POWER_FLOOR_DBM } else { dbm.max(POWER_FLOOR_DBM) }
}

impl PowerReport {
    /// Total received power of user `k`, mW (0 past the last user).
    pub fn total_power_mw(&self, k: usize) -> f64 {
        if k >= self.users {
            return 0.0;
        }
        self.wall_power_mw[k] + self.segment_power_mw[k][..self.segments].iter().sum::<f64>()
    }

    /// Power user `k` receives through segment `l`'s tiles, dBm (floored).
    pub fn segment_power_dbm(&self, k: usize, l: usize) -> f64 {
        mw_to_dbm(self.segment_power_mw.get(k).and_then(|r| r.get(l)).copied().unwrap_or(0.0))
    }

    /// Power user `k` receives over wall paths alone (no reflectors), dBm (floored).
    pub fn wall_power_dbm(&self, k: usize) -> f64 {
        mw_to_dbm(self.wall_power_mw.get(k).copied().unwrap_or(0.0))
    }

    /// Mean over users of the total power, dBm.
    pub fn mean_power_dbm(&self) -> f64 {
        if self.users == 0 {
            return POWER_FLOOR_DBM;
        }
        self.power_dbm[..self.users].iter().sum::<f64>() / self.users as f64
    }
}

/// One environment of a batch: its users' links and every tile's angles.
#[derive(Clone, Copy, Debug)]
pub struct Environment<'a> {
    /// One link per user.
    pub links: &'a [UserLink],
    /// One angle pair per tile, global numbering.
    pub angles: &'a [TileAngles],
}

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
    layout: Vec<Tile>,
    sources: Vec<TileSource>,
    /// Per segment: its centroid and whether the AP sees it.
    segment_centroids: Vec<(DVec3, bool)>,
}

/// The pose of a tile: its local axes in the world frame, the columns of Rz(φ)·Ry(θ)
/// (the frame of `tessera_shared::geometry::tile_frame`, in f64). The plate is the
/// local z = 0 plane and its normal is local +z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TileFrame {
    /// Local x axis, world frame.
    pub x: DVec3,
    /// Local y axis, world frame.
    pub y: DVec3,
    /// Local z axis (the tile normal), world frame.
    pub normal: DVec3,
}

impl TileFrame {
    /// The frame of a tile at `angles`.
    pub fn new(angles: TileAngles) -> Self {
        let (st, ct) = f64::from(angles.theta).sin_cos();
        let (sp, cp) = f64::from(angles.phi).sin_cos();
        Self {
            x: DVec3::new(cp * ct, sp * ct, -st),
            y: DVec3::new(-sp, cp, 0.0),
            normal: DVec3::new(cp * st, sp * st, ct),
        }
    }

    /// World-frame vector `v` (relative to the tile centre) in local coordinates.
    pub fn to_local(&self, v: DVec3) -> DVec3 {
        DVec3::new(v.dot(self.x), v.dot(self.y), v.dot(self.normal))
    }
}

/// Writes into `out` (one entry per tile of `tiles`) the servo angles that focus every
/// tile of segment l on `focal_points[l]`, or all tiles on `focal_points[0]` when fewer
/// points than segments are given, clamped to the servo limits
/// (`tessera_shared::focus::tile_angles`, AP at `access_point`). Tiles past `out.len()`
/// are left alone; with no focal point `out` is unchanged.
pub fn focus_tile_angles(
    tiles: &[Tile],
    access_point: &Vec3,
    focal_points: &[Vec3],
    out: &mut [TileAngles],
) {
    let Some(first) = focal_points.first() else { return };
    for (t, a) in tiles.iter().zip(out.iter_mut()) {
        let f = focal_points.get(t.segment).unwrap_or(first);
        *a = tessera_shared::focus::tile_angles(&t.centre, access_point, f, &t.limits);
    }
}

fn dvec(v: &Vec3) -> DVec3 {
    DVec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

impl World {
    /// Builds the world of `scenario`: validates it, builds the scene, evaluates the
    /// materials at the scenario frequency and fills the static caches.
    pub fn new(scenario: &Scenario, options: TracerOptions) -> Result<World, SceneError> {
        scenario.validate().map_err(SceneError::InvalidScenario)?;
        if options.reflection_order > MAX_REFLECTION_ORDER {
            return Err(SceneError::ReflectionOrderTooHigh {
                order: options.reflection_order,
                max: MAX_REFLECTION_ORDER,
            });
        }
        let frequency_ghz = f64::from(scenario.frequency_ghz);
        let scene = Scene::new(&scenario.walls, frequency_ghz)?;
        let access_point = dvec(&scenario.access_point());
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
            .enumerate()
            .map(|(i, s)| {
                SectorAntenna::new(
                    access_point,
                    DVec3::from_array(s.look_at.map(f64::from)),
                    f64::from(s.power_dbm),
                    s.pattern,
                )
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
            hexagon: hexagon_local_vertices(circumradius_m),
            layout,
            sources: Vec::new(),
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

    /// The static AP → tile data, computed from scratch.
    fn tile_sources(&self) -> Vec<TileSource> {
        self.layout
            .iter()
            .map(|t| {
                let centre = dvec(&t.centre);
                let to_access_point = self.access_point - centre;
                TileSource {
                    centre,
                    to_access_point,
                    access_point_distance_m: to_access_point.length(),
                    access_point_visible: self.scene.line_of_sight(self.access_point, centre),
                    eirp_mw: self.sectors.iter().map(|s| s.eirp_mw(centre - s.position)).sum(),
                    segment: t.segment,
                }
            })
            .collect()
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
        self.sources.get(tile).is_some_and(|s| s.access_point_visible)
    }

    /// Why `user` cannot be traced, or `Ok` when it can.
    pub fn check_position(&self, user: &Vec3) -> Result<DVec3, UserPositionError> {
        if !(user.x.is_finite() && user.y.is_finite() && user.z.is_finite()) {
            return Err(UserPositionError::NotFinite);
        }
        let p = dvec(user);
        if !self.scene.contains_point(p) {
            return Err(UserPositionError::OutsideScene);
        }
        if let Some(wall) = self.scene.wall_containing(p) {
            let material = self.scenario.walls[wall].material;
            return Err(UserPositionError::InsideWall { wall, material });
        }
        if (p - self.access_point).length() < MIN_ACCESS_POINT_DISTANCE_M {
            return Err(UserPositionError::AtAccessPoint);
        }
        if let Some(tile) =
            self.sources.iter().position(|s| (p - s.centre).length() < self.circumradius_m)
        {
            return Err(UserPositionError::AtTile { tile });
        }
        Ok(p)
    }

    /// True when `user` can be traced (inside the scene, not in a wall or on a tile).
    pub fn is_free(&self, user: &Vec3) -> bool {
        self.check_position(user).is_ok()
    }

    /// The per-position cache of a user at `user` (metres).
    pub fn link(&self, user: &Vec3) -> Result<UserLink, UserPositionError> {
        let mut link = UserLink {
            position: DVec3::ZERO,
            wall_paths: Vec::new(),
            wall_power_mw: 0.0,
            tiles: Vec::with_capacity(self.sources.len()),
            segments_visible: 0,
        };
        self.relink(&mut link, user)?;
        Ok(link)
    }

    /// Recomputes `link` for a user now at `user`, reusing its buffers. On error the
    /// link is left unchanged.
    pub fn relink(&self, link: &mut UserLink, user: &Vec3) -> Result<(), UserPositionError> {
        let p = self.check_position(user)?;
        self.fill_link(&self.sources, link, p);
        Ok(())
    }

    fn fill_link(&self, sources: &[TileSource], link: &mut UserLink, p: DVec3) {
        link.position = p;
        link.wall_paths.clear();
        if let Some(direct) = direct_path(&self.scene, self.wavelength_m, self.access_point, p) {
            link.wall_paths.push(direct);
        }
        self.images.paths_to(&self.scene, self.wavelength_m, p, &mut link.wall_paths);
        link.wall_power_mw = link
            .wall_paths
            .iter()
            .map(|w| {
                let eirp: f64 = self.sectors.iter().map(|s| s.eirp_mw(w.departure)).sum();
                eirp * w.propagation_gain
            })
            .sum();
        link.tiles.clear();
        link.tiles.extend(sources.iter().map(|s| {
            let to_user = p - s.centre;
            let visible = s.access_point_visible && self.scene.line_of_sight(s.centre, p);
            let n = subdivisions(
                self.wavenumber_rad_per_m,
                self.circumradius_m,
                s.access_point_distance_m,
                to_user.length(),
                self.options.phase_tolerance_rad,
                self.options.max_subdivisions,
            );
            TileReceiver { to_user, visible, subdivisions: n as u16 }
        }));
        link.segments_visible = 0;
        for (l, (centroid, ap_sees)) in self.segment_centroids.iter().enumerate() {
            if *ap_sees && self.scene.line_of_sight(*centroid, p) {
                link.segments_visible |= 1 << l;
            }
        }
    }

    /// Which segments see which users: segment l sees user k when the AP sees the
    /// segment centroid and the centroid sees the user (for the compatibility matrix).
    pub fn visibility(&self, links: &[UserLink]) -> VisibilityMask {
        let mut mask = VisibilityMask::none_visible();
        for (k, link) in links.iter().enumerate() {
            for l in 0..self.segment_count() {
                mask.set(k, l, link.segments_visible & (1 << l) != 0);
            }
        }
        mask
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

    /// Received power of every user in `links` with the tiles at `angles` (one per
    /// tile, global numbering), into `out`. Allocation-free.
    pub fn received_power(
        &self,
        links: &[UserLink],
        angles: &[TileAngles],
        out: &mut PowerReport,
    ) -> Result<(), PowerError> {
        self.evaluate(&self.sources, links, angles, out)
    }

    /// [`World::received_power`] for many environments in parallel (rayon), report i
    /// for environment i.
    pub fn received_power_batch(
        &self,
        environments: &[Environment<'_>],
        out: &mut [PowerReport],
    ) -> Result<(), PowerError> {
        if environments.len() != out.len() {
            return Err(PowerError::BatchLength {
                environments: environments.len(),
                reports: out.len(),
            });
        }
        environments
            .par_iter()
            .zip(out.par_iter_mut())
            .try_for_each(|(e, r)| self.received_power(e.links, e.angles, r))
    }

    /// The naive path without any cache: recomputes the AP → tile data and every user's
    /// link, then evaluates. Same result as the cached path; used to measure what the
    /// caches buy and to test that they change nothing.
    pub fn received_power_uncached(
        &self,
        users: &[Vec3],
        angles: &[TileAngles],
        out: &mut PowerReport,
    ) -> Result<(), UncachedError> {
        let sources = self.tile_sources();
        let mut links = Vec::with_capacity(users.len());
        for u in users {
            let p = self.check_position(u).map_err(UncachedError::Position)?;
            let mut link = UserLink {
                position: p,
                wall_paths: Vec::new(),
                wall_power_mw: 0.0,
                tiles: Vec::new(),
                segments_visible: 0,
            };
            self.fill_link(&sources, &mut link, p);
            links.push(link);
        }
        self.evaluate(&sources, &links, angles, out).map_err(UncachedError::Power)
    }

    fn evaluate(
        &self,
        sources: &[TileSource],
        links: &[UserLink],
        angles: &[TileAngles],
        out: &mut PowerReport,
    ) -> Result<(), PowerError> {
        if links.len() > MAX_USERS {
            return Err(PowerError::TooManyUsers { got: links.len() });
        }
        if angles.len() != sources.len() {
            return Err(PowerError::AngleCount { expected: sources.len(), got: angles.len() });
        }
        let segments = self.segment_count().min(MAX_SEGMENTS);
        *out = PowerReport { users: links.len(), segments, ..PowerReport::default() };
        let metal_eps = self.metal.relative_permittivity;
        for (t, (source, a)) in sources.iter().zip(angles).enumerate() {
            if !(source.access_point_visible && a.theta.is_finite() && a.phi.is_finite()) {
                continue;
            }
            let frame = TileFrame::new(*a);
            let local = |v: DVec3| frame.to_local(v);
            let src = local(source.to_access_point);
            if src.z <= 0.0 {
                continue;
            }
            let reflectance = power_reflectance(metal_eps, src.z / source.access_point_distance_m);
            let scale = source.eirp_mw * reflectance;
            for (k, link) in links.iter().enumerate() {
                let Some(rx) = link.tiles.get(t) else { continue };
                if !rx.visible {
                    continue;
                }
                let user = local(rx.to_user);
                let gain = match self.options.tile_model {
                    TileModel::PhysicalOptics => po_plate_channel(
                        &self.hexagon,
                        src,
                        user,
                        self.wavenumber_rad_per_m,
                        rx.subdivisions as usize,
                    )
                    .norm_sqr(),
                    TileModel::GeometricOptics => {
                        go_tile_gain(self.circumradius_m, src, user, self.wavelength_m)
                    }
                };
                if source.segment < segments {
                    out.segment_power_mw[k][source.segment] += scale * gain;
                }
            }
        }
        for (k, link) in links.iter().enumerate() {
            out.wall_power_mw[k] = link.wall_power_mw;
            out.power_dbm[k] = mw_to_dbm(out.total_power_mw(k));
        }
        Ok(())
    }
}

/// Why the uncached evaluation failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UncachedError {
    /// A user position cannot be traced.
    Position(UserPositionError),
    /// The evaluation was refused.
    Power(PowerError),
}

impl fmt::Display for UncachedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UncachedError::Position(e) => e.fmt(f),
            UncachedError::Power(e) => e.fmt(f),
        }
    }
}

impl core::error::Error for UncachedError {}

#[cfg(test)]
mod tests {
    use super::*;
    use tessera_shared::Preset;

    fn world(model: TileModel) -> World {
        World::new(&Scenario::preset(Preset::Conference2Ue), TracerOptions::with_tile_model(model))
            .unwrap()
    }

    #[test]
    fn tile_frame_agrees_with_the_shared_hexagon() {
        let w = world(TileModel::GeometricOptics);
        let tile = w.tiles()[40];
        for a in [tile.limits.rest(), TileAngles::from_degrees(75.0, -20.0)] {
            let frame = TileFrame::new(a);
            assert!((frame.normal - dvec(&a.normal())).length() < 1e-6);
            let world_vertices = tessera_shared::geometry::hexagon_vertices(
                &tile.centre,
                w.scenario().tiles.circumradius_m,
                a,
            );
            for (v, want) in world_vertices.iter().zip(&w.hexagon) {
                let local = frame.to_local(dvec(v) - dvec(&tile.centre));
                assert!((local.truncate() - *want).length() < 1e-6 && local.z.abs() < 1e-6);
            }
        }
    }

    fn any_angle() -> impl proptest::strategy::Strategy<Value = f32> {
        use proptest::prelude::*;
        prop_oneof![-7.0f32..7.0, Just(f32::NAN), Just(f32::INFINITY), proptest::num::f32::ANY]
    }

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config::with_cases(24))]
        #[test]
        fn any_user_and_angles_give_finite_floored_power(
            x in -8.3f32..8.3, y in -8.1f32..10.7, z in -0.2f32..4.2,
            theta in any_angle(), phi in any_angle(), po in proptest::bool::ANY,
        ) {
            let model = if po { TileModel::PhysicalOptics } else { TileModel::GeometricOptics };
            let w = World::new(
                &Scenario::preset(Preset::Conference2Ue),
                TracerOptions { reflection_order: 1, ..TracerOptions::with_tile_model(model) },
            ).unwrap();
            let Ok(link) = w.link(&Vec3::new(x, y, z)) else { return Ok(()) };
            let mut angles = w.rest_angles();
            for (i, a) in angles.iter_mut().enumerate().filter(|(i, _)| i % 3 == 0) {
                *a = TileAngles::new(theta + i as f32 * 0.01, phi);
            }
            let mut r = PowerReport::default();
            w.received_power(core::slice::from_ref(&link), &angles, &mut r).unwrap();
            proptest::prop_assert!(r.power_dbm[0].is_finite() && r.power_dbm[0] >= POWER_FLOOR_DBM);
            proptest::prop_assert!(r.segment_power_mw[0].iter().all(|p| p.is_finite() && *p >= 0.0));
            proptest::prop_assert!(r.wall_power_mw[0].is_finite() && r.wall_power_mw[0] >= 0.0);
        }
    }

    #[test]
    fn worlds_and_links_can_be_shared_across_threads() {
        fn shareable<T: Send + Sync>() {}
        shareable::<World>();
        shareable::<UserLink>();
        shareable::<PowerReport>();
    }

    #[test]
    fn dbm_is_floored_and_finite() {
        assert_eq!(mw_to_dbm(1.0), 0.0);
        assert!((mw_to_dbm(1e-9) + 90.0).abs() < 1e-9);
        for bad in [0.0, -1.0, f64::NAN, 1e-300] {
            assert_eq!(mw_to_dbm(bad), POWER_FLOOR_DBM);
        }
        let r = PowerReport::default();
        assert_eq!(r.mean_power_dbm(), POWER_FLOOR_DBM);
        assert_eq!(r.segment_power_dbm(99, 99), POWER_FLOOR_DBM);
    }

    #[test]
    fn bad_positions_are_clear_errors() {
        let w = world(TileModel::GeometricOptics);
        assert_eq!(
            w.link(&Vec3::new(f32::NAN, 0.0, 1.5)).unwrap_err(),
            UserPositionError::NotFinite
        );
        assert_eq!(
            w.link(&Vec3::new(30.0, 0.0, 1.5)).unwrap_err(),
            UserPositionError::OutsideScene
        );
        // Inside the partition in front of the AP.
        let e = w.link(&Vec3::new(0.0, 7.5, 1.5)).unwrap_err();
        assert!(matches!(
            e,
            UserPositionError::InsideWall { material: Material::Plasterboard, .. }
        ));
        assert!(e.to_string().contains("plasterboard"));
        let t = w.tiles()[5].centre;
        assert_eq!(w.link(&t).unwrap_err(), UserPositionError::AtTile { tile: 5 });
        assert!(w.link(&Vec3::new(1.0, 1.0, 1.5)).is_ok());
    }

    #[test]
    fn cached_and_uncached_agree_and_never_nan() {
        for model in [TileModel::PhysicalOptics, TileModel::GeometricOptics] {
            let w = world(model);
            let users = [Vec3::new(1.0, -1.0, 1.5), Vec3::new(-2.5, 2.0, 1.5)];
            let links: Vec<_> = users.iter().map(|u| w.link(u).unwrap()).collect();
            let angles = w.focus_angles(&users[..1]);
            let (mut a, mut b) = (PowerReport::default(), PowerReport::default());
            w.received_power(&links, &angles, &mut a).unwrap();
            w.received_power_uncached(&users, &angles, &mut b).unwrap();
            assert_eq!(a, b);
            assert!(a.power_dbm[..2].iter().all(|p| p.is_finite() && *p >= POWER_FLOOR_DBM));
            let mut bad = angles.clone();
            bad[3] = TileAngles::new(f32::NAN, 0.0);
            w.received_power(&links, &bad, &mut a).unwrap();
            assert!(a.power_dbm[..2].iter().all(|p| p.is_finite()));
        }
    }

    #[test]
    fn malformed_calls_are_refused() {
        let w = world(TileModel::GeometricOptics);
        let link = w.link(&Vec3::new(1.0, 1.0, 1.5)).unwrap();
        let mut r = PowerReport::default();
        assert_eq!(
            w.received_power(core::slice::from_ref(&link), &[], &mut r),
            Err(PowerError::AngleCount { expected: 126, got: 0 })
        );
        let many = vec![link; MAX_USERS + 1];
        let angles = w.rest_angles();
        assert_eq!(
            w.received_power(&many, &angles, &mut r),
            Err(PowerError::TooManyUsers { got: MAX_USERS + 1 })
        );
        let env = [Environment { links: &many[..1], angles: &angles }];
        assert!(matches!(
            w.received_power_batch(&env, &mut []),
            Err(PowerError::BatchLength { environments: 1, reports: 0 })
        ));
    }

    #[test]
    fn batch_equals_one_by_one() {
        let w = world(TileModel::PhysicalOptics);
        let users = [Vec3::new(0.5, 0.0, 1.5), Vec3::new(-3.0, -4.0, 1.5)];
        let links: Vec<_> = users.iter().map(|u| w.link(u).unwrap()).collect();
        let configs = [w.rest_angles(), w.focus_angles(&users[..1]), w.focus_angles(&users[1..])];
        let envs: Vec<_> =
            configs.iter().map(|a| Environment { links: &links, angles: a }).collect();
        let mut batch = vec![PowerReport::default(); envs.len()];
        w.received_power_batch(&envs, &mut batch).unwrap();
        for (e, b) in envs.iter().zip(&batch) {
            let mut one = PowerReport::default();
            w.received_power(e.links, e.angles, &mut one).unwrap();
            assert_eq!(&one, b);
        }
    }

    #[test]
    fn relink_matches_a_fresh_link() {
        let w = world(TileModel::GeometricOptics);
        let mut link = w.link(&Vec3::new(1.0, 1.0, 1.5)).unwrap();
        let there = Vec3::new(-2.0, -3.0, 1.5);
        w.relink(&mut link, &there).unwrap();
        assert_eq!(link, w.link(&there).unwrap());
        assert!(w.relink(&mut link, &Vec3::new(0.0, 7.5, 1.5)).is_err());
        assert_eq!(link, w.link(&there).unwrap());
    }
}
