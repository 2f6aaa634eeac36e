//! The `oracle` references: full knowledge (true user positions, the tracer itself) and
//! search.
//!
//! How `oracle` searches: every T ticks it scores the device's candidate allocations
//! (all K^L when K^L ≤ 256, else the compatibility-greedy one and each single-segment
//! change of it; `tessera_shared::allocation`) with every focal point on its user's true
//! position, and keeps the best mean RSSI (dBm over users). Every tick it then
//! hill-climbs each segment's focal point: it tries ±δmax along x, y and z from the
//! current point and keeps any move that raises the mean. It evaluates commanded angles
//! as if the servos were already there. It is an upper bound for any method that sees
//! only noisy fixes.
//!
//! `oracle-allocation` and `model-allocation` aim like the heuristic, every focal point
//! on its user's held position (the device's tracking of the fixes,
//! `tessera_shared::tracking`), never moved off it. Every T ticks they score each
//! candidate with the focal points where they will aim them: `oracle-allocation` at the
//! users' true positions, `model-allocation` as if the users stood at their held
//! positions (links traced there: what a device with the tracer on board could compute
//! from what it knows). Under localization error they measure what a better allocation
//! alone adds to the heuristic's aim; each is the best candidate for the tick it
//! allocates on, and stands for T ticks while the users move.

use tessera_shared::allocation::Candidates;
use tessera_shared::compat::CompatMatrix;
use tessera_shared::tracking::UserTracks;
use tessera_shared::{Scenario, Vec3};

use super::commander::{Command, Commander, TickContext};
use crate::rt::{PowerReport, UserLink};

/// What an [`OracleCommander`] aims at and where it scores the candidates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Aim {
    /// At the users' true positions, scored there, then hill-climbed every tick
    /// (`oracle`).
    Search,
    /// At the users' held positions, never moved off them, scored at the true positions
    /// (`oracle-allocation`).
    HeldScoredAtTruth,
    /// At the users' held positions, scored as if the users stood there
    /// (`model-allocation`).
    HeldScoredAtHeld,
}

/// The full-knowledge search references.
pub struct OracleCommander {
    name: &'static str,
    aim: Aim,
    tracks: UserTracks,
    held_links: Vec<UserLink>,
    allocation: Vec<u8>,
    offsets: Vec<Vec3>,
    report: PowerReport,
}

impl Default for OracleCommander {
    fn default() -> Self {
        Self::new()
    }
}

impl OracleCommander {
    /// A fresh `oracle`.
    pub fn new() -> Self {
        Self::with_aim("oracle", Aim::Search, UserTracks::EMPTY)
    }

    /// A fresh `oracle-allocation`, holding the fixes with `scenario`'s tracking gain.
    pub fn allocation_at_truth(scenario: &Scenario) -> Self {
        Self::with_aim("oracle-allocation", Aim::HeldScoredAtTruth, UserTracks::new(scenario))
    }

    /// A fresh `model-allocation`, holding the fixes with `scenario`'s tracking gain.
    pub fn allocation_at_held(scenario: &Scenario) -> Self {
        Self::with_aim("model-allocation", Aim::HeldScoredAtHeld, UserTracks::new(scenario))
    }

    fn with_aim(name: &'static str, aim: Aim, tracks: UserTracks) -> Self {
        let (held_links, allocation, offsets, report) = Default::default();
        Self { name, aim, tracks, held_links, allocation, offsets, report }
    }

    /// Where the focal points of this tick aim before their offsets: the true positions
    /// (`oracle`) or the held ones, one per user.
    fn targets<'a>(&'a self, ctx: &'a TickContext<'_>) -> &'a [Vec3] {
        match self.aim {
            Aim::Search => ctx.truth,
            Aim::HeldScoredAtTruth | Aim::HeldScoredAtHeld => {
                self.tracks.positions(ctx.truth.len())
            }
        }
    }

    /// Segment l's focal point `targets[b_l] + offsets[l]`, clipped to its box.
    fn focal_points(
        scenario: &Scenario,
        targets: &[Vec3],
        allocation: &[u8],
        offsets: &[Vec3],
    ) -> Vec<Vec3> {
        allocation
            .iter()
            .zip(offsets)
            .enumerate()
            .map(|(l, (&k, off))| {
                let target = targets.get(k as usize).copied().unwrap_or_else(Vec3::zeros) + off;
                scenario.segment(l).map_or(target, |s| s.focal_box.clamp_point(&target))
            })
            .collect()
    }

    /// Mean RSSI (dBm over users, at their true positions or for `model-allocation` at
    /// the held ones) with segment l focused on `targets[b_l] + offsets[l]`.
    fn score(&mut self, ctx: &TickContext<'_>, allocation: &[u8], offsets: &[Vec3]) -> f64 {
        let focal_points =
            Self::focal_points(ctx.world.scenario(), self.targets(ctx), allocation, offsets);
        let tile_angles = ctx.world.focus_angles(&focal_points);
        let links = if self.aim == Aim::HeldScoredAtHeld { &self.held_links } else { ctx.links };
        match ctx.world.received_power(links, &tile_angles, &mut self.report) {
            Ok(()) => self.report.mean_power_dbm(),
            Err(_) => f64::NEG_INFINITY,
        }
    }

    /// One tick's search of `oracle`: tries ±δmax along x, y and z for each segment's
    /// offset in turn and keeps any move that raises the mean RSSI.
    fn hill_climb(&mut self, ctx: &TickContext<'_>, allocation: &[u8], offsets: &mut Vec<Vec3>) {
        let step = ctx.world.scenario().control.max_focal_step_m;
        let mut current = self.score(ctx, allocation, offsets);
        for seg in 0..allocation.len() {
            for axis in 0..3 {
                for sign in [-1.0f32, 1.0] {
                    let mut trial = offsets.clone();
                    trial[seg][axis] += sign * step;
                    let s = self.score(ctx, allocation, &trial);
                    if s > current {
                        (current, *offsets) = (s, trial);
                    }
                }
            }
        }
    }

    /// Traces the links at the held positions for `model-allocation`'s scores; false
    /// when the tracer cannot place one of them.
    fn trace_held(&mut self, ctx: &TickContext<'_>) -> bool {
        let held = self.tracks.positions(ctx.truth.len());
        match held.iter().map(|p| ctx.world.link(p)).collect() {
            Ok(links) => self.held_links = links,
            Err(_) => self.held_links.clear(),
        }
        !self.held_links.is_empty() || held.is_empty()
    }

    /// The device's candidate set, with the compatibility-greedy allocation at
    /// `positions` (one per user) as the base when K^L is too large to enumerate.
    fn candidates(ctx: &TickContext<'_>, positions: &[Vec3]) -> Vec<Vec<u8>> {
        let l = ctx.world.segment_count();
        let c = CompatMatrix::compute(ctx.world.scenario(), positions, &ctx.visibility);
        Candidates::new(positions.len(), l, c.greedy_allocation())
            .map(|b| b[..l].to_vec())
            .collect()
    }
}

impl Commander for OracleCommander {
    fn name(&self) -> &str {
        self.name
    }

    fn command(&mut self, ctx: &TickContext<'_>, out: &mut Command) {
        let scenario = ctx.world.scenario();
        self.tracks.hold(scenario, &ctx.fix.users);
        let l = ctx.world.segment_count();
        let period = u32::from(scenario.control.allocation_period_ticks.max(1));
        if self.allocation.len() != l || ctx.tick.is_multiple_of(period) {
            let zero = vec![Vec3::zeros(); l];
            let mut best = (f64::NEG_INFINITY, vec![0u8; l]);
            let candidates = match self.aim {
                Aim::Search | Aim::HeldScoredAtTruth => Self::candidates(ctx, ctx.truth),
                Aim::HeldScoredAtHeld => {
                    let traced = self.trace_held(ctx);
                    let held = self.tracks.positions(ctx.truth.len());
                    if traced {
                        Self::candidates(ctx, held)
                    } else {
                        // A held position the tracer cannot place (in a wall box, at the AP):
                        // the heuristic's allocation, which needs no link.
                        let c = CompatMatrix::compute(scenario, held, &ctx.visibility);
                        vec![c.greedy_allocation()[..l].to_vec()]
                    }
                }
            };
            for b in candidates {
                let s = self.score(ctx, &b, &zero);
                if s > best.0 {
                    best = (s, b);
                }
            }
            if best.1 != self.allocation {
                self.offsets = zero;
            }
            self.allocation = best.1;
        }
        let allocation = self.allocation.clone();
        let mut offsets = self.offsets.clone();
        if self.aim == Aim::Search {
            self.hill_climb(ctx, &allocation, &mut offsets);
        }
        out.focal_points = Self::focal_points(scenario, self.targets(ctx), &allocation, &offsets);
        out.angles = ctx.world.focus_angles(&out.focal_points);
        out.allocation = allocation;
        out.reflectors = true;
        self.offsets = offsets;
    }
}
