//! The room around the device, one tick at a time — the one world tick that
//! `tessera-sim run` (the control loop) and the trainer's environment both step:
//!
//! 1. users move (`mobility`: a step in a random direction every few ticks, tick 0
//!    excluded) and their tracer links follow;
//! 2. localization draws each user's fix: the true position plus N(0, σ²) per horizontal
//!    axis, missing with the dropout probability ([`Localizer`]);
//! 3. the visibility the device would look up is taken at the fixes it received: each
//!    user's last valid fix that the tracer can place (never the true position once a
//!    fix has arrived).
//!
//! Randomness: placement and motion draw from one RNG seeded with the room's seed, the
//! localization error from another, so every method run with one seed sees the same
//! users on the same trajectories.

use rand::SeedableRng;
use rand::rngs::StdRng;
use tessera_controller::Fix;
use tessera_shared::Vec3;
use tessera_shared::compat::VisibilityMask;
use tessera_shared::limits::MAX_USERS;

use super::{Localizer, move_users, sample_users};
use crate::rt::{UserLink, UserPositionError, World};

/// Salt that separates the localization RNG stream from the users' stream.
const LOCALIZATION_STREAM: u64 = 0x6c6f_6361_6c69_7a65;

/// The users of one run: where they truly are, what the tracer knows of them there, and
/// what the device has been told.
#[derive(Debug)]
pub struct Room {
    users: Vec<Vec3>,
    links: Vec<UserLink>,
    users_rng: StdRng,
    loc_rng: StdRng,
    localizer: Localizer,
    fix: Fix,
    observed: Vec<Vec3>,
    /// Which segments see each held fix ([`World::segments_visible`]).
    observed_segments: Vec<u16>,
}

impl Room {
    /// The scenario's users placed at random in `world`'s free space (`seed` fixes the
    /// placement, the motion and the localization error), localized by `localizer`.
    pub fn new(world: &World, seed: u64, localizer: Localizer) -> Result<Self, UserPositionError> {
        let s = world.scenario();
        let mut users_rng = StdRng::seed_from_u64(seed);
        let users = sample_users(&mut users_rng, &s.users, |p| world.is_free(p));
        let links: Vec<UserLink> = users.iter().map(|u| world.link(u)).collect::<Result<_, _>>()?;
        Ok(Self {
            observed: users.clone(),
            observed_segments: links.iter().map(UserLink::segments_visible).collect(),
            users,
            links,
            users_rng,
            loc_rng: StdRng::seed_from_u64(seed ^ LOCALIZATION_STREAM),
            localizer,
            fix: Fix::NONE,
        })
    }

    /// One tick at `tick`: users move, links follow, fixes are drawn, the device's
    /// visibility follows the valid fixes.
    pub fn advance(&mut self, world: &World, tick: u32) -> Result<(), UserPositionError> {
        let s = world.scenario();
        let before = self.users.clone();
        let (users, rng) = (&mut self.users, &mut self.users_rng);
        move_users(rng, tick, &s.mobility, &s.users, users, |p| world.is_free(p));
        for ((link, u), b) in self.links.iter_mut().zip(&self.users).zip(&before) {
            if u != b {
                world.relink(link, u)?;
            }
        }
        self.fix = Fix::NONE;
        for (f, u) in self.fix.users.iter_mut().zip(&self.users).take(MAX_USERS) {
            *f = self.localizer.fix(&mut self.loc_rng, u);
        }
        let observed = self.observed_segments.iter_mut().zip(&mut self.observed);
        let truth = self.links.iter().zip(&self.users);
        for (((seen, held), new), (true_link, user)) in observed.zip(&self.fix.users).zip(truth) {
            let Some(p) = new.filter(|p| p != held) else { continue };
            // An exact fix (σ = 0) is where the true link already is: the same trace.
            let visible = if p == *user {
                Ok(true_link.segments_visible())
            } else {
                world.segments_visible(&p)
            };
            if let Ok(visible) = visible {
                *seen = visible;
                *held = p;
            }
        }
        Ok(())
    }

    /// The true user positions, metres.
    pub fn users(&self) -> &[Vec3] {
        &self.users
    }

    /// The tracer's links at the true positions (what the physics scores).
    pub fn links(&self) -> &[UserLink] {
        &self.links
    }

    /// This tick's fixes (what the device receives).
    pub fn fix(&self) -> &Fix {
        &self.fix
    }

    /// Visibility of each user's last valid fix from each segment (the installer's
    /// survey the device looks up).
    pub fn visibility(&self, world: &World) -> VisibilityMask {
        world.visibility_of(&self.observed_segments)
    }

    /// The users' RNG stream (placement and motion), for draws that belong to the same
    /// episode (the trainer's random initial focal points).
    pub fn users_rng(&mut self) -> &mut StdRng {
        &mut self.users_rng
    }
}

#[cfg(test)]
mod tests {
    use tessera_shared::{Preset, Scenario};

    use super::*;
    use crate::rt::{TileModel, TracerOptions};

    /// The device's visibility is the trace's at its held fixes on every tick, with and
    /// without localization error (exact fixes copy the true links' instead).
    #[test]
    fn the_held_visibility_is_the_trace_at_the_held_fixes() {
        let scenario = Scenario::preset(Preset::Conference2Ue);
        let options = TracerOptions::with_tile_model(TileModel::GeometricOptics);
        let world = World::new(&scenario, options).unwrap();
        for sigma_m in [0.0, 0.5] {
            let mut room = Room::new(&world, 7, Localizer::new(sigma_m, 0.2)).unwrap();
            let mut changed = 0;
            for tick in 1..40 {
                let before = room.observed.clone();
                room.advance(&world, tick).unwrap();
                changed += usize::from(room.observed != before);
                let links: Vec<UserLink> =
                    room.observed.iter().map(|held| world.link(held).unwrap()).collect();
                assert_eq!(
                    room.visibility(&world),
                    world.visibility(&links),
                    "σ = {sigma_m}, tick {tick}"
                );
            }
            assert!(changed >= 10, "σ = {sigma_m}: the fixes moved on {changed} ticks");
        }
    }
}
