//! The device state machine: boot from an image (or fall back), then one [`step`] per
//! tick — hold user fixes, allocate every T ticks, move the focal points, aim every
//! tile. The exact step order is the contract in `docs/NETWORKS.md`, "Device step".
//!
//! [`step`]: Controller::step

use tessera_shared::compat::{CompatMatrix, VisibilityMask};
use tessera_shared::focus::tile_angles;
use tessera_shared::geometry::{Aabb, Vec3, vec3};
use tessera_shared::image::{Image, ImageError, Quantization, VerifyingKey};
use tessera_shared::limits::{MAX_SEGMENTS, MAX_USERS};
use tessera_shared::obs::{GlobalState, low_level_observation};
use tessera_shared::scenario::{Scenario, ScenarioError};
use tessera_shared::steering::{aim_point, next_focal_point};
use tessera_shared::tracking::UserTracks;

use crate::allocator::{CompatPrior, Scratch, allocator_forward, decide};
use crate::policy::policy_action;
use crate::servo::{PulseConfig, ServoFrame};

/// User positions of one tick, metres (world frame). `None`, non-finite or outside the
/// scenario's user region means "no fix": the controller holds that user's last valid
/// position.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Fix {
    /// Position of user k, or `None` when there is no fix for it this tick.
    pub users: [Option<Vec3>; MAX_USERS],
}

impl Fix {
    /// A fix with every user missing.
    pub const NONE: Self = Self { users: [None; MAX_USERS] };

    /// A fix from the first `MAX_USERS` positions of `positions`.
    pub fn from_positions(positions: &[Vec3]) -> Self {
        let mut f = Self::NONE;
        for (slot, p) in f.users.iter_mut().zip(positions) {
            *slot = Some(*p);
        }
        f
    }
}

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

/// What the controller needs to know of one segment, cached at boot.
#[derive(Clone, Debug)]
struct SegmentState {
    centroid: Vec3,
    focal_box: Aabb,
    first_tile: usize,
    end_tile: usize,
}

/// The device controller. Owns all of its working memory (no allocator); borrows the
/// scenario it was booted for and reads the image in place from flash.
#[derive(Clone, Debug)]
pub struct Controller<'a> {
    scenario: &'a Scenario,
    image: Option<Image<&'static [u8]>>,
    outcome: BootOutcome,
    visibility: VisibilityMask,
    segments: heapless::Vec<SegmentState, MAX_SEGMENTS>,
    tracks: UserTracks,
    last_allocation: Option<u32>,
    fallback_step_m: Option<f32>,
    frame: ServoFrame,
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
            visibility: VisibilityMask::all_visible(),
            segments: heapless::Vec::new(),
            tracks: UserTracks::new(scenario),
            last_allocation: None,
            fallback_step_m: None,
            frame: ServoFrame::empty(),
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
        c.init_layout();
        let outcome = c.outcome;
        (c, outcome)
    }

    /// Caches segments and servo limits, puts users at the region centre (tracked with
    /// the scenario's localization σ, [`UserTracks`]) and focal
    /// points at the clipped initial mean, and commands rest angles.
    fn init_layout(&mut self) {
        let s = self.scenario;
        self.tracks = UserTracks::new(s);
        let init = vec3(s.control.focal_init_mean);
        let mut tile_end = 0;
        for a in 0..s.arrays.len() {
            let tiles = s.array_geometry(a).map_or(0, |g| g.tile_count());
            tile_end += tiles;
            if let Some(limits) = s.servo_limits(a) {
                let _ = self.frame.arrays.push((tile_end, limits));
            }
        }
        self.frame.tiles = s.tile_count();
        for l in 0..s.segment_count() {
            let Some(seg) = s.segment(l) else { continue };
            if let Some(f) = self.frame.focal_points.get_mut(l) {
                *f = seg.focal_box.clamp_point(&init);
            }
            for i in seg.tiles.clone() {
                if let Some(a) = self.frame.angles.get_mut(i) {
                    *a = seg.limits.rest();
                }
            }
            let _ = self.segments.push(SegmentState {
                centroid: seg.centroid,
                focal_box: seg.focal_box,
                first_tile: seg.tiles.start,
                end_tile: seg.tiles.end,
            });
        }
        self.frame.segments = self.segments.len();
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
        self.visibility = visibility;
    }

    /// How the fallback moves a focal point toward its user: `None` (the default) puts it
    /// on the user every tick; `Some(g)` moves it at most g metres per tick and axis
    /// (`tessera_shared::steering::next_focal_point` with no learned action) — the
    /// simulator's `heuristic-step` reference with g = δmax.
    pub fn set_fallback_step(&mut self, step_m: Option<f32>) {
        self.fallback_step_m = step_m;
    }

    /// The pulse ranges of the servos (default 1000–2000 µs on both axes).
    pub fn set_pulse_config(&mut self, config: PulseConfig) {
        self.frame.pulse_config = config;
    }

    /// The last frame (rest angles before the first step).
    pub fn frame(&self) -> &ServoFrame {
        &self.frame
    }

    /// The user positions the controller currently holds, metres.
    pub fn users(&self) -> &[Vec3] {
        self.tracks.positions(self.scenario.user_count())
    }

    /// One control tick at `tick` (any monotonic counter; a new allocation is due on
    /// the first step and whenever `tick − last allocation tick ≥ T`, wrapping).
    /// Bounded work, no panics, every angle inside its tile's limits, every focal point
    /// inside its box.
    pub fn step(&mut self, tick: u32, fix: &Fix) -> &ServoFrame {
        if matches!(self.outcome, BootOutcome::InvalidScenario(_)) {
            return &self.frame;
        }
        self.hold_fixes(fix);
        let period = u32::from(self.scenario.control.allocation_period_ticks.max(1));
        if self.last_allocation.is_none_or(|t| tick.wrapping_sub(t) >= period) {
            self.allocate();
            self.last_allocation = Some(tick);
        }
        self.move_focal_points();
        self.aim_tiles();
        &self.frame
    }

    fn hold_fixes(&mut self, fix: &Fix) {
        self.tracks.hold(self.scenario, &fix.users);
    }

    fn allocate(&mut self) {
        let users = self.tracks.positions(self.scenario.user_count());
        let compat = || CompatMatrix::compute(self.scenario, users, &self.visibility);
        self.frame.allocation = match &self.image {
            None => compat().greedy_allocation(),
            Some(img) => {
                let mut centroids = [Vec3::zeros(); MAX_SEGMENTS];
                for (c, seg) in centroids.iter_mut().zip(&self.segments) {
                    *c = seg.centroid;
                }
                let state = GlobalState::encode(
                    &self.scenario.normalization,
                    users,
                    centroids.get(..self.segments.len()).unwrap_or_default(),
                    self.frame.focal_points(),
                );
                let out = allocator_forward(&img.allocator(), &state, &mut self.scratch);
                let h = img.header();
                let matrix = h.compat_prior.then(compat);
                decide(
                    &out,
                    matrix.as_ref().map(|matrix| CompatPrior { matrix, alpha: h.compat_alpha }),
                )
            }
        };
    }

    fn move_focal_points(&mut self) {
        let norm = &self.scenario.normalization;
        let step_m = self.scenario.control.max_focal_step_m;
        let focal = self.frame.focal_points.iter_mut().zip(&self.frame.allocation);
        for (l, (seg, (f, &k))) in self.segments.iter().zip(focal).enumerate() {
            let user = self
                .tracks
                .positions(MAX_USERS)
                .get(usize::from(k))
                .copied()
                .unwrap_or(seg.centroid);
            *f = match self.image.as_ref().and_then(|img| Some((img.header(), img.policy(l)?))) {
                None => match self.fallback_step_m {
                    None => seg.focal_box.clamp_point(&user),
                    Some(g) => aim_point(f, &user, g, &seg.focal_box),
                },
                Some((header, net)) => {
                    let aim = aim_point(f, &user, header.tracking_step_m, &seg.focal_box);
                    let obs = low_level_observation(norm, &user, &seg.centroid, &aim, step_m);
                    let delta = policy_action(&net, &obs, step_m, &mut self.scratch);
                    next_focal_point(&aim, delta, &seg.focal_box)
                }
            };
        }
    }

    fn aim_tiles(&mut self) {
        let s = self.scenario;
        let ap = s.access_point();
        for (seg, focal) in self.segments.iter().zip(&self.frame.focal_points) {
            for i in seg.first_tile..seg.end_tile {
                let (Some(tile), Some(out)) = (s.tile(i), self.frame.angles.get_mut(i)) else {
                    continue;
                };
                *out = tile_angles(&tile.centre, &ap, focal, &tile.limits);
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
