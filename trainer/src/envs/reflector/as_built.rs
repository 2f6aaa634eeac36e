//! Training in rooms as built (`train --installation MODEL`): every episode of every
//! environment draws a new installation from the tolerance model, so a policy meets many
//! real rooms instead of the one model it aims with. The episode's room has its own
//! traced world (tile mounts, AP, walls) and its own servos (offset, gain and backlash
//! between the device's aim and the tiles' real angles; the servos still reach their
//! aim within the tick, as in the rest of training).

use tessera_firmware_sim::rt::World;
use tessera_firmware_sim::world::{Installation, ServoBank, ServoModel, Tolerances};
use tessera_shared::{Scenario, ServoLimits, TileAngles};

/// Salt that separates an episode's installation draw from its users' stream.
const INSTALLATION_STREAM: u64 = 0x696e_7374_616c_6c21;
/// Draws tried before an episode falls back to the ideal room (a draw can move the AP of
/// a room whose AP stands against a wall into that wall).
const DRAW_ATTEMPTS: u64 = 8;

/// One episode's room as built.
pub(super) struct EpisodeRoom {
    /// Its traced world.
    pub(super) world: World,
    servos: ServoBank,
    limits: Vec<ServoLimits>,
}

impl EpisodeRoom {
    /// The room of the episode seeded `episode_seed` drawn from `tolerances`, traced like
    /// `nominal` (its tile model and options); a draw the tracer refuses is drawn again.
    pub(super) fn draw(
        nominal: &World,
        scenario: &Scenario,
        tolerances: &Tolerances,
        episode_seed: u64,
    ) -> Self {
        let traced = (0..DRAW_ATTEMPTS).find_map(|attempt| {
            let seed = (episode_seed ^ INSTALLATION_STREAM).wrapping_add(attempt);
            let installation = tolerances.draw(scenario, seed);
            installation.world(scenario, *nominal.options()).ok().map(|w| (installation, w))
        });
        let (installation, world) =
            traced.unwrap_or_else(|| (Installation::ideal(scenario), nominal.clone()));
        let limits: Vec<ServoLimits> = world.tiles().iter().map(|t| t.limits).collect();
        let instant = ServoModel { max_slew_deg_per_s: f32::INFINITY };
        let mut servos = ServoBank::new(instant, world.rest_angles());
        if let Some(errors) = installation.servo_model_errors() {
            servos = servos.with_errors(errors, &limits);
        }
        Self { world, servos, limits }
    }

    /// The servos take `aim` (one angle pair per tile); `aim` becomes the tiles' real
    /// angles.
    pub(super) fn hold(&mut self, aim: &mut [TileAngles]) {
        self.servos.advance(aim, &self.limits, 1.0);
        aim.copy_from_slice(self.servos.real());
    }
}
