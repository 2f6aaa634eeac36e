//! The `oracle` reference: full knowledge (true user positions, the tracer itself) and
//! search, an upper bound for any method that sees only noisy fixes.
//!
//! How it searches: every T ticks it scores the device's candidate allocations (all K^L
//! when K^L ≤ 256, else the compatibility-greedy one and each single-segment change of
//! it; `tessera_shared::allocation`) with every
//! focal point on its user's true position, and keeps the best mean RSSI (dBm over
//! users). Every tick it then hill-climbs each segment's focal point: it tries ±δmax
//! along x, y and z from the current point and keeps any move that raises the mean.
//! It evaluates commanded angles as if the servos were already there.

use tessera_shared::Vec3;
use tessera_shared::allocation::Candidates;
use tessera_shared::compat::CompatMatrix;

use super::commander::{Command, Commander, TickContext};
use crate::rt::PowerReport;

/// The full-knowledge search reference.
#[derive(Default)]
pub struct OracleCommander {
    allocation: Vec<u8>,
    offsets: Vec<Vec3>,
    report: PowerReport,
}

impl OracleCommander {
    /// A fresh oracle.
    pub fn new() -> Self {
        Self::default()
    }

    /// Segment l's focal point `truth[b_l] + offsets[l]`, clipped to its box.
    fn focal_points(ctx: &TickContext<'_>, allocation: &[u8], offsets: &[Vec3]) -> Vec<Vec3> {
        let scenario = ctx.world.scenario();
        allocation
            .iter()
            .zip(offsets)
            .enumerate()
            .map(|(l, (&k, off))| {
                let target = ctx.truth.get(k as usize).copied().unwrap_or_else(Vec3::zeros) + off;
                scenario.segment(l).map_or(target, |s| s.focal_box.clamp_point(&target))
            })
            .collect()
    }

    /// Mean RSSI (dBm over users) with segment l focused on `truth[b_l] + offsets[l]`.
    fn score(&mut self, ctx: &TickContext<'_>, allocation: &[u8], offsets: &[Vec3]) -> f64 {
        let focal_points = Self::focal_points(ctx, allocation, offsets);
        let tile_angles = ctx.world.focus_angles(&focal_points);
        match ctx.world.received_power(ctx.links, &tile_angles, &mut self.report) {
            Ok(()) => self.report.mean_power_dbm(),
            Err(_) => f64::NEG_INFINITY,
        }
    }

    /// The device's candidate set, with the compatibility-greedy allocation as the
    /// base when K^L is too large to enumerate.
    fn candidates(ctx: &TickContext<'_>) -> Vec<Vec<u8>> {
        let l = ctx.world.segment_count();
        let c = CompatMatrix::compute(ctx.world.scenario(), ctx.truth, &ctx.visibility);
        Candidates::new(ctx.truth.len(), l, c.greedy_allocation())
            .map(|b| b[..l].to_vec())
            .collect()
    }
}

impl Commander for OracleCommander {
    fn name(&self) -> &str {
        "oracle"
    }

    fn command(&mut self, ctx: &TickContext<'_>, out: &mut Command) {
        let l = ctx.world.segment_count();
        let period = u32::from(ctx.world.scenario().control.allocation_period_ticks.max(1));
        if self.allocation.len() != l || ctx.tick.is_multiple_of(period) {
            let zero = vec![Vec3::zeros(); l];
            let mut best = (f64::NEG_INFINITY, vec![0u8; l]);
            for b in Self::candidates(ctx) {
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
        let step = ctx.world.scenario().control.max_focal_step_m;
        let allocation = self.allocation.clone();
        let mut offsets = self.offsets.clone();
        let mut current = self.score(ctx, &allocation, &offsets);
        for seg in 0..l {
            for axis in 0..3 {
                for sign in [-1.0f32, 1.0] {
                    let mut trial = offsets.clone();
                    trial[seg][axis] += sign * step;
                    let s = self.score(ctx, &allocation, &trial);
                    if s > current {
                        (current, offsets) = (s, trial);
                    }
                }
            }
        }
        out.focal_points = Self::focal_points(ctx, &allocation, &offsets);
        out.angles = ctx.world.focus_angles(&out.focal_points);
        out.allocation = allocation;
        out.reflectors = true;
        self.offsets = offsets;
    }
}
