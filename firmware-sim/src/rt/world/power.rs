//! The per-angles evaluation (DESIGN.md §4, third level): only the tile integrals, no
//! allocation, one [`PowerReport`] per call; batches in parallel with rayon.

use glam::DVec3;
use rayon::prelude::*;
use tessera_shared::TileAngles;
use tessera_shared::geometry::Vec3;
use tessera_shared::limits::{MAX_SEGMENTS, MAX_USERS};

use super::link::{TileSources, UserLink};
use super::pose::TileFrame;
use super::{PowerError, TileModel, UncachedError, World};
use crate::rt::fresnel::{fresnel_reflection, power_reflectance};
use crate::rt::path::friis_gain;
use crate::rt::polarization::{Bounce, unpolarized_power_gain};
use crate::rt::tile_go::{SpecularCone, go_tile_gain, hexagon_contains, specular_point};
use crate::rt::tile_po::{po_plate_channel_over, subdivisions};

/// The fan mask of a hexagon with all six fans in sight.
const FULL_HEXAGON: u8 = 0b11_1111;

/// An end (the AP or a user, world frame, metres) a tile path must see, and the tile's
/// fans that see it.
#[derive(Clone, Copy, Debug)]
struct Sight {
    end: DVec3,
    fans: u8,
}

/// Received powers are floored here, dBm, so they are always finite.
pub const POWER_FLOOR_DBM: f64 = -150.0;

/// Received powers of one evaluation. Fixed-size, so evaluating allocates nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PowerReport {
    /// Users evaluated (K).
    pub users: usize,
    /// Segments of the scenario (L).
    pub segments: usize,
    /// Total received power per user, dBm, floored at [`POWER_FLOOR_DBM`].
    pub power_dbm: [f64; MAX_USERS],
    /// Wall-path part of each user's power (the paths no tile blocks), mW.
    pub wall_power_mw: [f64; MAX_USERS],
    /// Each user's power in the room without its reflector arrays (the `none`
    /// reference, where no tile blocks a wall path), mW.
    pub empty_room_power_mw: [f64; MAX_USERS],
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
            empty_room_power_mw: [0.0; MAX_USERS],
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

    /// Power user `k` receives over the wall paths the tiles leave open, dBm (floored).
    pub fn wall_power_dbm(&self, k: usize) -> f64 {
        mw_to_dbm(self.wall_power_mw.get(k).copied().unwrap_or(0.0))
    }

    /// Power user `k` would receive with the reflector arrays taken away, dBm (floored).
    pub fn empty_room_power_dbm(&self, k: usize) -> f64 {
        mw_to_dbm(self.empty_room_power_mw.get(k).copied().unwrap_or(0.0))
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

impl World {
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
                empty_room_power_mw: 0.0,
                tiles: Vec::new(),
                image_legs: Vec::new(),
                image_leg_cones: Vec::new(),
                image_source_cones: Vec::new(),
                segments_visible: 0,
            };
            self.fill_link(&sources, &mut link, p);
            links.push(link);
        }
        self.evaluate(&sources, &links, angles, out).map_err(UncachedError::Power)
    }

    pub(super) fn evaluate(
        &self,
        sources: &TileSources,
        links: &[UserLink],
        angles: &[TileAngles],
        out: &mut PowerReport,
    ) -> Result<(), PowerError> {
        if links.len() > MAX_USERS {
            return Err(PowerError::TooManyUsers { got: links.len() });
        }
        if angles.len() != sources.tiles.len() {
            return Err(PowerError::AngleCount {
                expected: sources.tiles.len(),
                got: angles.len(),
            });
        }
        let segments = self.segment_count().min(MAX_SEGMENTS);
        *out = PowerReport { users: links.len(), segments, ..PowerReport::default() };
        let metal_eps = self.metal.relative_permittivity;
        let go = self.options.tile_model == TileModel::GeometricOptics;
        for (t, (source, a)) in sources.tiles.iter().zip(angles).enumerate() {
            if !(a.theta.is_finite() && a.phi.is_finite()) || source.segment >= segments {
                continue;
            }
            let frame = source.mount.frame(*a);
            let local = |v: DVec3| frame.to_local(v);
            let src = local(source.to_access_point);
            let lit = source.access_point_visible && src.z > 0.0;
            // The metal's reflectance is formed only when a direct path may need it.
            let mut scale = None;
            let image_sources = source.images.of(&sources.images);
            // Under GO, a pose outside a path's specular cone has nothing on it.
            let may_hit = |cone: &SpecularCone| !go || cone.admits(frame.normal);
            for (k, link) in links.iter().enumerate() {
                let Some(rx) = link.tiles.get(t) else { continue };
                let user = local(rx.to_user);
                let mut mw = 0.0;
                if lit && rx.fans_visible != 0 && may_hit(&rx.cone) {
                    let scale = *scale.get_or_insert_with(|| {
                        let cos_incidence = src.z / source.access_point_distance_m;
                        source.eirp_mw * power_reflectance(metal_eps, cos_incidence)
                    });
                    let n = || rx.subdivisions as usize;
                    let sights = [
                        Sight { end: self.access_point, fans: source.fans_lit },
                        Sight { end: link.position, fans: rx.fans_in_sight },
                    ];
                    mw +=
                        scale * self.tile_gain(&frame, source.mount.centre, src, user, n, &sights);
                }
                // AP → wall → tile → user: the tile lit by the AP's image.
                if rx.fans_in_sight != 0 && !image_sources.is_empty() {
                    let cones = source.images.of(&link.image_source_cones);
                    for (image, _) in image_sources.iter().zip(cones).filter(|(_, c)| may_hit(c)) {
                        let d2 = rx.to_user.length();
                        let d1 = image.leg.image_distance_m;
                        let n = || self.subdivisions(d1, d2);
                        let to_image = local(image.leg.to_image);
                        let sights = [Sight { end: link.position, fans: rx.fans_in_sight }];
                        let gain =
                            self.tile_gain(&frame, source.mount.centre, to_image, user, n, &sights);
                        if gain > 0.0 {
                            let tile = self.tile_bounce(
                                &frame,
                                image.leg.bounce.outgoing,
                                rx.to_user / d2,
                            );
                            mw += image.eirp_mw
                                * unpolarized_power_gain([image.leg.bounce, tile])
                                * gain;
                        }
                    }
                }
                // AP → tile → wall → user: the tile lighting the user's image.
                let legs =
                    rx.images.of(&link.image_legs).iter().zip(rx.images.of(&link.image_leg_cones));
                for (leg, _) in legs.filter(|(_, c)| lit && may_hit(c)) {
                    let n =
                        || self.subdivisions(source.access_point_distance_m, leg.image_distance_m);
                    let sights = [Sight { end: self.access_point, fans: source.fans_lit }];
                    let to_image = local(leg.to_image);
                    let gain =
                        self.tile_gain(&frame, source.mount.centre, src, to_image, n, &sights);
                    if gain > 0.0 {
                        let arriving = -source.to_access_point / source.access_point_distance_m;
                        let tile = self.tile_bounce(&frame, arriving, leg.bounce.incoming);
                        mw += source.eirp_mw * unpolarized_power_gain([tile, leg.bounce]) * gain;
                    }
                }
                out.segment_power_mw[k][source.segment] += mw;
            }
        }
        for (k, link) in links.iter().enumerate() {
            out.wall_power_mw[k] = link.wall_power_mw;
            out.empty_room_power_mw[k] = link.empty_room_power_mw;
            out.power_dbm[k] = mw_to_dbm(out.total_power_mw(k));
        }
        Ok(())
    }

    /// The power gain of the tile at `centre` (world, metres) in `frame` between `source`
    /// and `receiver` (local, metres) under the tile model; `subdivisions` gives PO's n.
    /// Only the fans that see every end of `sights` reflect: PO integrates those, GO keeps
    /// its path when its specular point sees each end, tested exactly by a ray from the
    /// specular point when a tile stands on that end's shadow edge (some fans in sight,
    /// some not).
    fn tile_gain(
        &self,
        frame: &TileFrame,
        centre: DVec3,
        source: DVec3,
        receiver: DVec3,
        subdivisions: impl FnOnce() -> usize,
        sights: &[Sight],
    ) -> f64 {
        let fans = sights.iter().fold(FULL_HEXAGON, |m, s| m & s.fans);
        match self.options.tile_model {
            TileModel::PhysicalOptics => po_plate_channel_over(
                &self.hexagon,
                source,
                receiver,
                self.wavenumber_rad_per_m,
                subdivisions(),
                fans,
            )
            .norm_sqr(),
            TileModel::GeometricOptics if fans == FULL_HEXAGON => {
                go_tile_gain(self.circumradius_m, source, receiver, self.wavelength_m)
            }
            TileModel::GeometricOptics => {
                if sights.iter().any(|s| s.fans == 0) {
                    return 0.0;
                }
                let Some((p, length)) = specular_point(source, receiver) else { return 0.0 };
                if !hexagon_contains(self.circumradius_m, p) {
                    return 0.0;
                }
                let point = centre + frame.x * p.x + frame.y * p.y;
                let seen =
                    |s: &Sight| s.fans == FULL_HEXAGON || self.scene.line_of_sight(point, s.end);
                if sights.iter().all(seen) { friis_gain(self.wavelength_m, length) } else { 0.0 }
            }
        }
    }

    /// PO's subdivision n for a tile `d1_m` from its source and `d2_m` from its receiver.
    fn subdivisions(&self, d1_m: f64, d2_m: f64) -> usize {
        subdivisions(
            self.wavenumber_rad_per_m,
            self.circumradius_m,
            d1_m,
            d2_m,
            self.options.phase_tolerance_rad,
            self.options.max_subdivisions,
        )
    }

    /// The metal tile's reflection of a ray arriving along `incoming` and leaving along
    /// `outgoing` (unit, world frame) with the tile in `frame`.
    fn tile_bounce(&self, frame: &TileFrame, incoming: DVec3, outgoing: DVec3) -> Bounce {
        let cos_incidence = incoming.dot(frame.normal).abs();
        Bounce {
            incoming,
            outgoing,
            normal: frame.normal,
            coefficients: fresnel_reflection(self.metal.relative_permittivity, cos_incidence),
        }
    }
}

#[cfg(test)]
mod tests {
    use tessera_shared::{Preset, Scenario};

    use super::*;
    use crate::rt::world::{TracerOptions, conference_world};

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
    fn cached_and_uncached_agree_and_never_nan() {
        for model in [TileModel::PhysicalOptics, TileModel::GeometricOptics] {
            let w = conference_world(model);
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
        let w = conference_world(TileModel::GeometricOptics);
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
        let w = conference_world(TileModel::PhysicalOptics);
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
}
