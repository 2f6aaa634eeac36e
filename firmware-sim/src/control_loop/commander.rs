//! Who decides the tile angles each tick: the device controller (learned policy or its
//! heuristic fallback), the rest pose, no reflector at all, or the full-knowledge
//! oracle (`oracle.rs`). Every commander answers through the same [`Command`].

use tessera_controller::{Controller, Fix, ServoFrame};
use tessera_shared::compat::VisibilityMask;
use tessera_shared::{TileAngles, Vec3};

use crate::rt::{UserLink, World};

/// What a commander sees on one tick. Only the oracle may read `truth` and `links`.
pub struct TickContext<'a> {
    /// Tick number, from 0.
    pub tick: u32,
    /// The localization fixes (what a device would see).
    pub fix: &'a Fix,
    /// Visibility of the fixed positions from each segment (the installer's survey).
    pub visibility: VisibilityMask,
    /// The users' true positions, metres.
    pub truth: &'a [Vec3],
    /// The tracer's links at the true positions.
    pub links: &'a [UserLink],
    /// The traced world.
    pub world: &'a World,
}

/// One tick's decision: every tile's commanded angles (global numbering) and, where the
/// commander has them, the segment focal points and the allocation.
#[derive(Clone, Debug, PartialEq)]
pub struct Command {
    /// Commanded angles, one per tile, radians.
    pub angles: Vec<TileAngles>,
    /// Focal point per segment, metres (empty for commanders without focal points).
    pub focal_points: Vec<Vec3>,
    /// User served by each segment (empty when not applicable).
    pub allocation: Vec<u8>,
    /// False when the reflectors are absent (the `none` reference): only wall paths count.
    pub reflectors: bool,
    /// The controller's frame behind `angles`, for commanders that run one: the control
    /// loop writes it to the servos' PWM channels as the board would. `None`: the loop
    /// writes a frame of `angles` with the controller's default pulse ranges.
    pub frame: Option<ServoFrame>,
}

/// Decides the tile angles every tick.
pub trait Commander {
    /// The method name used in reports (`policy`, `heuristic`, …).
    fn name(&self) -> &str;
    /// Fills `out` for this tick.
    fn command(&mut self, ctx: &TickContext<'_>, out: &mut Command);
}

/// The device controller running in the loop: the learned policy when it booted from a
/// valid image, else its heuristic fallback (the `heuristic` method boots it without an
/// image on purpose, so both share one rule).
pub struct DeviceCommander<'a> {
    name: String,
    controller: Controller<'a>,
}

impl<'a> DeviceCommander<'a> {
    /// Wraps a booted controller under a report name.
    pub fn new(name: &str, controller: Controller<'a>) -> Self {
        Self { name: name.into(), controller }
    }

    /// The controller.
    pub fn controller(&self) -> &Controller<'a> {
        &self.controller
    }
}

impl Commander for DeviceCommander<'_> {
    fn name(&self) -> &str {
        &self.name
    }

    fn command(&mut self, ctx: &TickContext<'_>, out: &mut Command) {
        self.controller.set_visibility(ctx.visibility);
        let frame = self.controller.step(ctx.tick, ctx.fix);
        out.angles.clear();
        out.angles.extend_from_slice(frame.angles());
        out.focal_points.clear();
        out.focal_points.extend_from_slice(frame.focal_points());
        out.allocation.clear();
        out.allocation.extend_from_slice(frame.allocation());
        out.reflectors = true;
        out.frame = Some(frame.clone());
    }
}

/// Every tile at its rest angles (θ = 90°, φ = φ0): the `static` reference, or with
/// the reflectors taken away, the `none` reference (the NLOS floor).
pub struct RestCommander {
    reflectors: bool,
}

impl RestCommander {
    /// Tiles at rest: the `static` reference.
    pub const STATIC: Self = Self { reflectors: true };
    /// No reflector in the room: the `none` reference.
    pub const NONE: Self = Self { reflectors: false };
}

impl Commander for RestCommander {
    fn name(&self) -> &str {
        if self.reflectors { "static" } else { "none" }
    }

    fn command(&mut self, ctx: &TickContext<'_>, out: &mut Command) {
        out.angles = ctx.world.rest_angles();
        out.focal_points.clear();
        out.allocation.clear();
        out.reflectors = self.reflectors;
        out.frame = None;
    }
}
