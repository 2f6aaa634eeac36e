//! The device state machine: boot from an image (or fall back), then one [`step`] per
//! tick — hold user fixes, allocate every T ticks, move the focal points, aim every
//! tile. The exact step order is the contract in `docs/NETWORKS.md`, "Device step".
//!
//! [`step`]: Controller::step

use tessera_shared::compat::VisibilityMask;
use tessera_shared::geometry::Vec3;
use tessera_shared::image::{Image, ImageError, Quantization, VerifyingKey};
use tessera_shared::scenario::{Scenario, ScenarioError};

use crate::allocator::Scratch;
use crate::control_state::{ControlState, Fix};
use crate::networks::{Fallback, ImageNetworks};
use crate::servo::{PulseConfig, ServoFrame};

/// How the controller came up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BootOutcome {
    /// The image passed every check: the learned policy runs.
    Policy {
        /// Weight encoding of the image.
        quantization: Quantization,
        /// Whether its signature was verified (a key was given).
        signature_verified: bool,
    },
    /// The image was refused for this reason; the heuristic fallback runs
    /// (compatibility-greedy allocation, each focal point on its user).
    Fallback(ImageError),
    /// The scenario itself is invalid: the controller commands no tile.
    InvalidScenario(ScenarioError),
}

/// The device controller. Owns all of its working memory (no allocator); borrows the
/// scenario it was booted for and reads the image in place from flash.
#[derive(Clone, Debug)]
pub struct Controller<'a> {
    scenario: &'a Scenario,
    image: Option<Image<&'static [u8]>>,
    outcome: BootOutcome,
    state: ControlState,
    scratch: Scratch,
}

impl<'a> Controller<'a> {
    /// Boots from `image` (a flash slot; bytes after the image are ignored) for
    /// `scenario`. Never fails: any refused image (including, when `key` is given, an
    /// unsigned or wrongly signed one) selects the fallback mode, and the outcome says
    /// which check failed. Work: one SHA-256 over the image and one pass over its
    /// weights (plus one Ed25519 verification with a key).
    pub fn boot(
        image: &'static [u8],
        scenario: &'a Scenario,
        key: Option<&VerifyingKey>,
    ) -> (Self, BootOutcome) {
        let mut c = Controller {
            scenario,
            image: None,
            outcome: BootOutcome::Fallback(ImageError::BadMagic),
            state: ControlState::empty(),
            scratch: Scratch::new(),
        };
        if let Err(e) = scenario.validate() {
            c.outcome = BootOutcome::InvalidScenario(e);
            let outcome = c.outcome;
            return (c, outcome);
        }
        c.outcome = match checked_image(image, scenario, key) {
            Ok(img) => {
                let outcome = BootOutcome::Policy {
                    quantization: img.header().quantization,
                    signature_verified: key.is_some(),
                };
                c.image = Some(img);
                outcome
            }
            Err(e) => BootOutcome::Fallback(e),
        };
        let g = c.image.as_ref().map_or(0.0, |img| img.header().tracking_step_m);
        c.state = ControlState::new(scenario, g);
        let outcome = c.outcome;
        (c, outcome)
    }

    /// How boot went (the same value [`Controller::boot`] returned).
    pub fn outcome(&self) -> BootOutcome {
        self.outcome
    }

    /// The checked image the policy runs from, or `None` in fallback mode.
    pub fn image(&self) -> Option<&Image<&'static [u8]>> {
        self.image.as_ref()
    }

    /// Which (user, segment) pairs see each other, for the compatibility matrix (the
    /// fallback and the prior). Default: every pair (the device cannot trace rays).
    pub fn set_visibility(&mut self, visibility: VisibilityMask) {
        self.state.set_visibility(visibility);
    }

    /// How the fallback moves a focal point toward its user: `None` (the default) puts it
    /// on the user every tick; `Some(g)` moves it at most g metres per tick and axis
    /// (`tessera_shared::steering::next_focal_point` with no learned action) — the
    /// simulator's `heuristic-step` reference with g = δmax.
    pub fn set_fallback_step(&mut self, step_m: Option<f32>) {
        self.state.set_fallback_step(step_m);
    }

    /// The pulse ranges of the servos (default 1000–2000 µs on both axes).
    pub fn set_pulse_config(&mut self, config: PulseConfig) {
        self.state.set_pulse_config(config);
    }

    /// The last frame (rest angles before the first step).
    pub fn frame(&self) -> &ServoFrame {
        self.state.frame()
    }

    /// The user positions the controller currently holds, metres.
    pub fn users(&self) -> &[Vec3] {
        self.state.users(self.scenario)
    }

    /// One control tick at `tick` (any monotonic counter; a new allocation is due on
    /// the first step and whenever `tick − last allocation tick ≥ T`, wrapping).
    /// Bounded work, no panics, every angle inside its tile's limits, every focal point
    /// inside its box.
    pub fn step(&mut self, tick: u32, fix: &Fix) -> &ServoFrame {
        if matches!(self.outcome, BootOutcome::InvalidScenario(_)) {
            return self.state.frame();
        }
        let max_focal_step_m = self.scenario.control.max_focal_step_m;
        match &self.image {
            None => self.state.step(self.scenario, tick, fix, &mut Fallback),
            Some(image) => {
                let scratch = &mut self.scratch;
                let mut nets = ImageNetworks { image, scratch, max_focal_step_m };
                self.state.step(self.scenario, tick, fix, &mut nets)
            }
        }
    }
}

fn checked_image(
    image: &'static [u8],
    scenario: &Scenario,
    key: Option<&VerifyingKey>,
) -> Result<Image<&'static [u8]>, ImageError> {
    let img = Image::new_checked(image, scenario)?;
    if let Some(key) = key {
        img.verify_signature(key)?;
    }
    Ok(img)
}
