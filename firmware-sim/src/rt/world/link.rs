//! The per-user cache (DESIGN.md §4, second level): which positions can be traced, the
//! wall paths and their power, and per tile the tile → user geometry, visibility and PO
//! subdivision.

use glam::DVec3;
use tessera_shared::compat::VisibilityMask;
use tessera_shared::geometry::Vec3;

use super::{TileMount, World, dvec};
use crate::rt::direct::direct_path;
use crate::rt::path::WallPath;
use crate::rt::tile_go::SpecularCone;
use crate::rt::tile_po::subdivisions;
use crate::rt::wall_leg::{LegDirection, WallLeg, wall_legs};
use crate::rt::world::UserPositionError;

/// A user closer than this to the access point (metres) is rejected.
const MIN_ACCESS_POINT_DISTANCE_M: f64 = 0.01;

/// A run of wall legs in a flat list: `legs[start..start + len]`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub(super) struct LegSpan {
    start: u32,
    len: u32,
}

impl LegSpan {
    /// The span from `start` to the end of `legs`.
    fn to_end<T>(start: usize, legs: &[T]) -> Self {
        Self { start: start as u32, len: (legs.len() - start) as u32 }
    }

    /// The legs of this span in `legs` (empty when out of range).
    pub(super) fn of<'a, T>(&self, legs: &'a [T]) -> &'a [T] {
        let start = self.start as usize;
        legs.get(start..start + self.len as usize).unwrap_or(&[])
    }
}

/// A tile lit by the AP's image in a wall (AP → wall → tile).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct ImageSource {
    /// The AP → wall → tile-centre leg.
    pub(super) leg: WallLeg,
    /// Σ_sectors P_t·G_t towards the wall point, mW.
    pub(super) eirp_mw: f64,
}

/// The static AP → tile data of every tile.
#[derive(Clone, Debug, PartialEq, Default)]
pub(super) struct TileSources {
    /// One per tile, global numbering.
    pub(super) tiles: Vec<TileSource>,
    /// Every tile's image sources; `tiles[t].images` says which are tile t's.
    pub(super) images: Vec<ImageSource>,
}

/// Static per-tile data: AP → tile geometry and the power radiated towards the tile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct TileSource {
    /// Where the tile hangs: its centre (metres) and mount rotation.
    pub(super) mount: TileMount,
    /// Access point − tile centre, metres.
    pub(super) to_access_point: DVec3,
    /// |to_access_point|, metres.
    pub(super) access_point_distance_m: f64,
    /// The AP sees some fan triangle of the tile (`fans_lit != 0`).
    pub(super) access_point_visible: bool,
    /// Bit e: nothing blocks AP → the centroid of fan triangle e (at rest).
    pub(super) fans_lit: u8,
    /// The centroids of the tile's six fan triangles at rest, metres.
    pub(super) fan_centroids: [DVec3; 6],
    /// Σ_sectors P_t·G_t towards the tile centre, mW.
    pub(super) eirp_mw: f64,
    /// Global segment index.
    pub(super) segment: usize,
    /// This tile's [`ImageSource`]s.
    pub(super) images: LegSpan,
}

/// Per-user, per-tile data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct TileReceiver {
    /// User − tile centre, metres.
    pub(super) to_user: DVec3,
    /// Bit e: fan triangle e sees the user and the AP (partial visibility).
    pub(super) fans_visible: u8,
    /// Bit e: nothing blocks the centroid of fan triangle e → user.
    pub(super) fans_in_sight: u8,
    /// PO subdivision n for this AP–tile–user triple.
    pub(super) subdivisions: u16,
    /// The GO specular cone of AP → tile → user.
    pub(super) cone: SpecularCone,
    /// The tile → wall → user legs of this tile in [`UserLink::image_legs`].
    pub(super) images: LegSpan,
}

/// Everything about one user position that does not depend on the tile angles.
#[derive(Clone, Debug, PartialEq)]
pub struct UserLink {
    pub(super) position: DVec3,
    pub(super) wall_paths: Vec<WallPath>,
    pub(super) wall_power_mw: f64,
    pub(super) empty_room_power_mw: f64,
    pub(super) tiles: Vec<TileReceiver>,
    /// Every tile's tile → wall → user legs.
    pub(super) image_legs: Vec<WallLeg>,
    /// The GO specular cone of each of `image_legs` (AP → tile → user's image).
    pub(super) image_leg_cones: Vec<SpecularCone>,
    /// The GO specular cone of each of the world's image sources towards this user
    /// (AP's image → tile → user), in [`TileSources::images`] order.
    pub(super) image_source_cones: Vec<SpecularCone>,
    pub(super) segments_visible: u16,
}

impl UserLink {
    /// The user position, world frame, metres.
    pub fn position(&self) -> DVec3 {
        self.position
    }

    /// The direct path (possibly through walls; absent when a tile blocks it) and every
    /// valid wall reflection (none crosses a wall or a tile).
    pub fn wall_paths(&self) -> &[WallPath] {
        &self.wall_paths
    }

    /// Received power over the wall paths, summed over sectors, mW.
    pub fn wall_power_mw(&self) -> f64 {
        self.wall_power_mw
    }

    /// Received power over the wall paths of the room without its reflector arrays
    /// (no tile blocks a path), summed over sectors, mW: the `none` reference.
    pub fn empty_room_power_mw(&self) -> f64 {
        self.empty_room_power_mw
    }

    /// True when some part of global tile `tile` (one of its six fan triangles) sees
    /// both this user and the AP.
    pub fn tile_visible(&self, tile: usize) -> bool {
        self.tiles.get(tile).is_some_and(|t| t.fans_visible != 0)
    }

    /// The PO subdivision n used for global tile `tile`.
    pub fn tile_subdivisions(&self, tile: usize) -> Option<usize> {
        self.tiles.get(tile).map(|t| t.subdivisions as usize)
    }

    /// Bit l set when segment l sees this user ([`World::segments_visible`]).
    pub fn segments_visible(&self) -> u16 {
        self.segments_visible
    }
}

impl World {
    /// The static AP → tile data, computed from scratch.
    pub(super) fn tile_sources(&self) -> TileSources {
        let mut images = Vec::new();
        let tiles = self
            .layout
            .iter()
            .zip(&self.mounts)
            .map(|(t, mount)| {
                let centre = mount.centre;
                let to_access_point = self.access_point - centre;
                let start = images.len();
                if self.options.wall_tile_paths {
                    let mut legs = Vec::new();
                    wall_legs(
                        &self.scene,
                        &self.plates,
                        self.access_point,
                        centre,
                        LegDirection::TowardsTile,
                        &mut legs,
                    );
                    images.extend(
                        legs.into_iter()
                            .map(|leg| ImageSource { leg, eirp_mw: self.eirp_mw(leg.wall_point) }),
                    );
                }
                let frame = mount.frame(t.limits.rest());
                let fan_centroids: [DVec3; 6] = core::array::from_fn(|e| {
                    let c = (self.hexagon[e] + self.hexagon[(e + 1) % 6]) / 3.0;
                    centre + frame.x * c.x + frame.y * c.y
                });
                let fans_lit = self.fans_in_sight(&fan_centroids, self.access_point);
                TileSource {
                    mount: *mount,
                    to_access_point,
                    access_point_distance_m: to_access_point.length(),
                    access_point_visible: fans_lit != 0,
                    fans_lit,
                    fan_centroids,
                    eirp_mw: self.eirp_mw(centre),
                    segment: t.segment,
                    images: LegSpan::to_end(start, &images),
                }
            })
            .collect();
        TileSources { tiles, images }
    }

    /// Bit e set when nothing blocks `fan_centroids[e]` → `point`.
    fn fans_in_sight(&self, fan_centroids: &[DVec3; 6], point: DVec3) -> u8 {
        let mut fans = 0;
        for (e, c) in fan_centroids.iter().enumerate() {
            if self.scene.line_of_sight(*c, point) {
                fans |= 1 << e;
            }
        }
        fans
    }

    /// Σ_sectors P_t·G_t towards the point `towards` (metres), mW.
    fn eirp_mw(&self, towards: DVec3) -> f64 {
        self.sectors.iter().map(|s| s.eirp_mw(towards - s.position)).sum()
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
        if let Some(tile) = self
            .sources
            .tiles
            .iter()
            .position(|s| (p - s.mount.centre).length() < self.circumradius_m)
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
            empty_room_power_mw: 0.0,
            tiles: Vec::with_capacity(self.sources.tiles.len()),
            image_legs: Vec::new(),
            image_leg_cones: Vec::new(),
            image_source_cones: Vec::new(),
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

    pub(super) fn fill_link(&self, sources: &TileSources, link: &mut UserLink, p: DVec3) {
        link.position = p;
        link.wall_paths.clear();
        if let Some(direct) = direct_path(&self.scene, self.wavelength_m, self.access_point, p) {
            link.wall_paths.push(direct);
        }
        self.images.paths_to(&self.scene, self.wavelength_m, p, &mut link.wall_paths);
        let power_mw = |paths: &[WallPath]| -> f64 {
            paths
                .iter()
                .map(|w| {
                    let eirp: f64 = self.sectors.iter().map(|s| s.eirp_mw(w.departure)).sum();
                    eirp * w.propagation_gain
                })
                .sum()
        };
        link.empty_room_power_mw = power_mw(&link.wall_paths);
        link.wall_paths.retain(|w| !self.plates.blocks_path(self.access_point, w, p));
        link.wall_power_mw = power_mw(&link.wall_paths);
        link.tiles.clear();
        link.image_legs.clear();
        link.image_leg_cones.clear();
        link.image_source_cones.clear();
        for s in &sources.tiles {
            let to_user = p - s.mount.centre;
            let fans_in_sight = self.fans_in_sight(&s.fan_centroids, p);
            let n = subdivisions(
                self.wavenumber_rad_per_m,
                self.circumradius_m,
                s.access_point_distance_m,
                to_user.length(),
                self.options.phase_tolerance_rad,
                self.options.max_subdivisions,
            );
            let start = link.image_legs.len();
            if self.options.wall_tile_paths && s.access_point_visible {
                let (scene, plates) = (&self.scene, &self.plates);
                wall_legs(
                    scene,
                    plates,
                    p,
                    s.mount.centre,
                    LegDirection::FromTile,
                    &mut link.image_legs,
                );
            }
            let r = self.circumradius_m;
            link.image_leg_cones.extend(
                link.image_legs[start..]
                    .iter()
                    .map(|leg| SpecularCone::new(r, s.to_access_point, leg.to_image)),
            );
            link.image_source_cones.extend(
                s.images
                    .of(&sources.images)
                    .iter()
                    .map(|image| SpecularCone::new(r, image.leg.to_image, to_user)),
            );
            link.tiles.push(TileReceiver {
                to_user,
                fans_visible: s.fans_lit & fans_in_sight,
                fans_in_sight,
                subdivisions: n as u16,
                cone: SpecularCone::new(self.circumradius_m, s.to_access_point, to_user),
                images: LegSpan::to_end(start, &link.image_legs),
            });
        }
        link.segments_visible = self.segments_visible_at(p);
    }

    /// Bit l set when the AP sees segment l's centroid and the centroid sees `p`.
    fn segments_visible_at(&self, p: DVec3) -> u16 {
        let mut visible = 0;
        for (l, (centroid, ap_sees)) in self.segment_centroids.iter().enumerate() {
            if *ap_sees && self.scene.line_of_sight(*centroid, p) {
                visible |= 1 << l;
            }
        }
        visible
    }

    /// Which segments see a user at `user` (metres; bit l: segment l), the part of
    /// [`Self::link`] the device's visibility survey reads, without tracing the tiles.
    /// Fails where [`Self::link`] fails.
    pub fn segments_visible(&self, user: &Vec3) -> Result<u16, UserPositionError> {
        Ok(self.segments_visible_at(self.check_position(user)?))
    }

    /// Which segments see which users: segment l sees user k when the AP sees the
    /// segment centroid and the centroid sees the user (for the compatibility matrix).
    pub fn visibility(&self, links: &[UserLink]) -> VisibilityMask {
        let rows: Vec<u16> = links.iter().map(UserLink::segments_visible).collect();
        self.visibility_of(&rows)
    }

    /// [`Self::visibility`] from each user's [`Self::segments_visible`] bits.
    pub fn visibility_of(&self, segments_visible: &[u16]) -> VisibilityMask {
        let mut mask = VisibilityMask::none_visible();
        for (k, visible) in segments_visible.iter().enumerate() {
            for l in 0..self.segment_count() {
                mask.set(k, l, visible & (1 << l) != 0);
            }
        }
        mask
    }
}

#[cfg(test)]
mod tests {
    use tessera_shared::material::Material;

    use super::*;
    use crate::rt::world::{TileModel, conference_world};

    #[test]
    fn bad_positions_are_clear_errors() {
        let w = conference_world(TileModel::GeometricOptics);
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
    fn relink_matches_a_fresh_link() {
        let w = conference_world(TileModel::GeometricOptics);
        let mut link = w.link(&Vec3::new(1.0, 1.0, 1.5)).unwrap();
        let there = Vec3::new(-2.0, -3.0, 1.5);
        w.relink(&mut link, &there).unwrap();
        assert_eq!(link, w.link(&there).unwrap());
        assert!(w.relink(&mut link, &Vec3::new(0.0, 7.5, 1.5)).is_err());
        assert_eq!(link, w.link(&there).unwrap());
    }

    /// The visibility alone is the full link's, and fails where the link fails, across
    /// the room (and beyond it, and inside its partition).
    #[test]
    fn segments_visible_is_the_links_visibility() {
        let w = conference_world(TileModel::GeometricOptics);
        let all = (1u16 << w.segment_count()) - 1;
        let (mut errors, mut partial) = (0, 0);
        for i in -7..=7 {
            for j in -9..=9 {
                let p = Vec3::new(i as f32, j as f32 * 0.9, 1.5);
                let visible = w.segments_visible(&p);
                assert_eq!(visible, w.link(&p).map(|l| l.segments_visible()), "at {p:?}");
                errors += usize::from(visible.is_err());
                partial += usize::from(visible.is_ok_and(|v| v != 0 && v != all));
            }
        }
        assert!(errors > 0 && partial > 0, "{errors} untraceable, {partial} partly visible");
    }
}
