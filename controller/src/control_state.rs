//! The device rules, once: what the controller keeps between ticks and how one tick
//! changes it (`docs/NETWORKS.md`, "Device step"). [`ControlState::step`] runs a tick's
//! four phases in order — [`hold_fixes`], [`allocate`] when due, [`move_focal_points`],
//! [`aim_tiles`] — asking a [`Networks`] for the learned outputs. The device asks the
//! image's kernels (`crate::networks`, through [`crate::Controller`]); the trainer's
//! environment drives the same phases with its own networks, batched over environments
//! between the phases.
//!
//! Every method takes the scenario the state was made for ([`ControlState::new`]).
//!
//! [`hold_fixes`]: ControlState::hold_fixes
//! [`allocate`]: ControlState::allocate
//! [`move_focal_points`]: ControlState::move_focal_points
//! [`aim_tiles`]: ControlState::aim_tiles

use tessera_shared::compat::{CompatMatrix, VisibilityMask};
use tessera_shared::focus::tile_angles;
use tessera_shared::geometry::{Aabb, Vec3, vec3};
use tessera_shared::limits::{MAX_SEGMENTS, MAX_USERS};
use tessera_shared::obs::{GlobalState, LOW_LEVEL_OBS_LEN, low_level_observation};
use tessera_shared::scenario::Scenario;
use tessera_shared::steering::{aim_point, next_focal_point};
use tessera_shared::tracking::UserTracks;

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

/// The learned half of a tick. `None` answers select the fallback rule for that output.
pub trait Networks {
    /// The allocation for the state in `view` (`[l]` = the user of segment l), or `None`
    /// for the compatibility-greedy allocation.
    fn allocate(&mut self, view: &StateView<'_>) -> Option<[u8; MAX_SEGMENTS]>;

    /// Writes segment l's learned move Δf (metres per axis, world frame) into `moves[l]`
    /// for the observations in `view`; entries left `None` follow the fallback rule.
    /// `moves` has one entry per segment.
    fn focal_moves(&mut self, view: &StateView<'_>, moves: &mut [Option<[f32; 3]>]);
}

/// What the device keeps of one segment.
#[derive(Clone, Debug)]
struct SegmentState {
    centroid: Vec3,
    focal_box: Aabb,
    first_tile: usize,
    end_tile: usize,
}

/// Everything the device keeps between ticks: the held user positions, the allocation and
/// when it was made, the focal points and the last frame. No allocator; sized by
/// `tessera_shared::limits`.
#[derive(Clone, Debug)]
pub struct ControlState {
    segments: heapless::Vec<SegmentState, MAX_SEGMENTS>,
    tracks: UserTracks,
    last_allocation: Option<u32>,
    visibility: VisibilityMask,
    tracking_step_m: f32,
    fallback_step_m: Option<f32>,
    frame: ServoFrame,
}

/// The state the networks read on a tick: held users, segments, focal points.
#[derive(Clone, Copy, Debug)]
pub struct StateView<'s> {
    state: &'s ControlState,
    scenario: &'s Scenario,
}

impl StateView<'_> {
    /// The scenario the device runs.
    pub fn scenario(&self) -> &Scenario {
        self.scenario
    }

    /// Number of segments (L).
    pub fn segment_count(&self) -> usize {
        self.state.segments.len()
    }

    /// The held user positions, metres.
    pub fn users(&self) -> &[Vec3] {
        self.state.users(self.scenario)
    }

    /// The allocator's input: held users, centroids, current focal points.
    pub fn global_state(&self) -> GlobalState {
        self.state.global_state(self.scenario)
    }

    /// The compatibility matrix of the held users with the current visibility.
    pub fn compat(&self) -> CompatMatrix {
        CompatMatrix::compute(self.scenario, self.users(), &self.state.visibility)
    }

    /// Segment l's observation: its user and its focal point after the geometric move
    /// (`tessera_shared::obs::low_level_observation`); zeros past the last segment.
    pub fn observation(&self, l: usize) -> [f32; LOW_LEVEL_OBS_LEN] {
        self.state.observation(self.scenario, l)
    }

    /// The action `Δ` (metres, world frame, each axis within `±δmax`) that moves segment
    /// l's focal point from its geometric move onto its user's held position clipped to
    /// the segment's box, as far as `δmax` allows: the heuristic's aim written as the
    /// low-level policy's action (zero once the geometric move reaches the user; zeros
    /// past the last segment).
    pub fn on_user_action(&self, l: usize) -> [f32; 3] {
        self.state.on_user_action(self.scenario, l)
    }
}

impl ControlState {
    /// The power-up state for `scenario`: users at the region centre (tracked with the
    /// scenario's localization σ and mobility, [`UserTracks`]), focal points at the
    /// clipped initial mean, tiles at rest, every pair visible. `tracking_step_m` is the
    /// geometric move g of the learned focal policies (`tessera_shared::steering`).
    pub fn new(scenario: &Scenario, tracking_step_m: f32) -> Self {
        let mut s = Self::empty();
        s.tracks = UserTracks::new(scenario);
        s.tracking_step_m = tracking_step_m;
        s.frame = ServoFrame::new(scenario);
        let init = vec3(scenario.control.focal_init_mean);
        for l in 0..scenario.segment_count() {
            let Some(seg) = scenario.segment(l) else { continue };
            if let Some(f) = s.frame.focal_points.get_mut(l) {
                *f = seg.focal_box.clamp_point(&init);
            }
            let _ = s.segments.push(SegmentState {
                centroid: seg.centroid,
                focal_box: seg.focal_box,
                first_tile: seg.tiles.start,
                end_tile: seg.tiles.end,
            });
        }
        s.frame.segments = s.segments.len();
        s
    }

    /// No segment, no tile: what an invalid scenario boots to (it commands nothing).
    pub(crate) const fn empty() -> Self {
        Self {
            segments: heapless::Vec::new(),
            tracks: UserTracks::EMPTY,
            last_allocation: None,
            visibility: VisibilityMask::all_visible(),
            tracking_step_m: 0.0,
            fallback_step_m: None,
            frame: ServoFrame::empty(),
        }
    }

    /// Puts segment l's focal point at `points[l]`, clipped to its box (an episode's
    /// random start in training; extra points are ignored, missing ones keep theirs).
    pub fn set_focal_points(&mut self, points: &[Vec3]) {
        let focal = self.frame.focal_points.iter_mut().zip(&self.segments);
        for ((f, seg), p) in focal.zip(points) {
            *f = seg.focal_box.clamp_point(p);
        }
    }

    /// Which (user, segment) pairs see each other, for the compatibility matrix (the
    /// fallback and the prior). Default: every pair (the device cannot trace rays).
    pub fn set_visibility(&mut self, visibility: VisibilityMask) {
        self.visibility = visibility;
    }

    /// How the fallback moves a focal point toward its user: `None` (the default) puts it
    /// on the user every tick; `Some(g)` moves it at most g metres per tick and axis.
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

    /// The held user positions, metres (K of them).
    pub fn users(&self, scenario: &Scenario) -> &[Vec3] {
        self.tracks.positions(scenario.user_count())
    }

    /// What the networks read now.
    pub fn view<'s>(&'s self, scenario: &'s Scenario) -> StateView<'s> {
        StateView { state: self, scenario }
    }

    /// One tick at `tick` (any monotonic counter): [`hold_fixes`](Self::hold_fixes), then
    /// [`allocate`](Self::allocate) when due, [`move_focal_points`](Self::move_focal_points)
    /// and [`aim_tiles`](Self::aim_tiles). Bounded work, no panics, every angle inside
    /// its tile's limits, every focal point inside its box.
    pub fn step(
        &mut self,
        scenario: &Scenario,
        tick: u32,
        fix: &Fix,
        networks: &mut impl Networks,
    ) -> &ServoFrame {
        if self.hold_fixes(scenario, tick, fix) {
            self.allocate(scenario, tick, networks);
        }
        self.move_focal_points(scenario, networks);
        self.aim_tiles(scenario);
        &self.frame
    }

    /// Phase 1: folds the fixes in ([`UserTracks::hold`]: invalid or out-of-region fixes
    /// keep the held position). True when an allocation is due at `tick`: on the first
    /// tick and whenever `tick − last allocation tick ≥ T` (wrapping).
    pub fn hold_fixes(&mut self, scenario: &Scenario, tick: u32, fix: &Fix) -> bool {
        self.tracks.hold(scenario, &fix.users);
        let period = u32::from(scenario.control.allocation_period_ticks.max(1));
        self.last_allocation.is_none_or(|t| tick.wrapping_sub(t) >= period)
    }

    /// Phase 2: the allocation the networks decide, or the fallback's
    /// compatibility-greedy one; marks `tick` as the last allocation.
    pub fn allocate(&mut self, scenario: &Scenario, tick: u32, networks: &mut impl Networks) {
        let view = self.view(scenario);
        let decided = networks.allocate(&view);
        self.frame.allocation = decided.unwrap_or_else(|| view.compat().greedy_allocation());
        self.last_allocation = Some(tick);
    }

    /// Phase 3: each segment's focal point moves. With a learned move Δf from the
    /// networks: the geometric move toward its user, then Δf
    /// (`tessera_shared::steering`). Without: the fallback — onto its user, or at most
    /// the fallback step toward it. Always inside the segment's box.
    pub fn move_focal_points(&mut self, scenario: &Scenario, networks: &mut impl Networks) {
        let mut moves = [None; MAX_SEGMENTS];
        let l_n = self.segments.len();
        networks.focal_moves(&self.view(scenario), moves.get_mut(..l_n).unwrap_or_default());
        for (l, delta) in moves.iter().enumerate().take(l_n) {
            let (Some(seg), Some(user)) = (self.segments.get(l), self.user_of(scenario, l)) else {
                continue;
            };
            let Some(f) = self.frame.focal_points.get_mut(l) else { continue };
            *f = match (delta, self.fallback_step_m) {
                (Some(d), _) => next_focal_point(
                    &aim_point(f, &user, self.tracking_step_m, &seg.focal_box),
                    *d,
                    &seg.focal_box,
                ),
                (None, None) => seg.focal_box.clamp_point(&user),
                (None, Some(g)) => aim_point(f, &user, g, &seg.focal_box),
            };
        }
    }

    /// Phase 4: every tile aimed at its segment's focal point
    /// (`tessera_shared::focus::tile_angles`, inside its servo limits).
    pub fn aim_tiles(&mut self, scenario: &Scenario) {
        let ap = scenario.access_point();
        for (seg, focal) in self.segments.iter().zip(&self.frame.focal_points) {
            for i in seg.first_tile..seg.end_tile {
                let (Some(tile), Some(out)) = (scenario.tile(i), self.frame.angles.get_mut(i))
                else {
                    continue;
                };
                *out = tile_angles(&tile.centre, &ap, focal, &tile.limits);
            }
        }
    }

    fn global_state(&self, scenario: &Scenario) -> GlobalState {
        let mut centroids = [Vec3::zeros(); MAX_SEGMENTS];
        for (c, seg) in centroids.iter_mut().zip(&self.segments) {
            *c = seg.centroid;
        }
        GlobalState::encode(
            &scenario.normalization,
            self.users(scenario),
            centroids.get(..self.segments.len()).unwrap_or_default(),
            self.frame.focal_points(),
        )
    }

    /// The held position of segment l's user (its centroid when the allocation points
    /// past the last user); `None` past the last segment.
    fn user_of(&self, scenario: &Scenario, l: usize) -> Option<Vec3> {
        let seg = self.segments.get(l)?;
        let k = usize::from(*self.frame.allocation.get(l)?);
        Some(self.users(scenario).get(k).copied().unwrap_or(seg.centroid))
    }

    fn observation(&self, scenario: &Scenario, l: usize) -> [f32; LOW_LEVEL_OBS_LEN] {
        let (Some(seg), Some(user), Some(f)) =
            (self.segments.get(l), self.user_of(scenario, l), self.frame.focal_points.get(l))
        else {
            return [0.0; LOW_LEVEL_OBS_LEN];
        };
        let aim = aim_point(f, &user, self.tracking_step_m, &seg.focal_box);
        let step_m = scenario.control.max_focal_step_m;
        low_level_observation(&scenario.normalization, &user, &seg.centroid, &aim, step_m)
    }

    fn on_user_action(&self, scenario: &Scenario, l: usize) -> [f32; 3] {
        let (Some(seg), Some(user), Some(f)) =
            (self.segments.get(l), self.user_of(scenario, l), self.frame.focal_points.get(l))
        else {
            return [0.0; 3];
        };
        let aim = aim_point(f, &user, self.tracking_step_m, &seg.focal_box);
        let target = seg.focal_box.clamp_point(&user);
        // NaN.max(0.0) is 0.0, so the bounds below are always ordered.
        let step_m = scenario.control.max_focal_step_m.max(0.0);
        core::array::from_fn(|a| {
            let d = target[a] - aim[a];
            if d.is_finite() { d.clamp(-step_m, step_m) } else { 0.0 }
        })
    }
}
