//! `tessera-sim bench --room-size`: what the building's size costs a run. A
//! [`TICKS`]-tick `run --method heuristic` on conference-2ue and on [`largest_room`]
//! (the same room with its floor and ceiling slabs over the whole ±1000 m square the
//! scenario ranges allow), through the command's own code path
//! ([`run_scenario_session`]: world, users, ticks, CSV, JSON, figures and the radio-map
//! snapshot) with its files in a temporary folder, [`ROUNDS`] rounds interleaved; the
//! median wall time of each and their ratio. The snapshot's grid adapts to the building
//! ([`SNAPSHOT_RESOLUTION`]), so the ratio stays near 1; a fixed 0.25 m grid would trace
//! 8000 × 8000 cells there, 12,000 times the conference room's.

use std::time::Instant;

use tessera_shared::scenario::MAX_LENGTH_M;
use tessera_shared::{Preset, Scenario};

use crate::control_loop::Method;
use crate::main_job::main_job_args;
use crate::session::{RunArgs, SNAPSHOT_RESOLUTION, run_scenario_session};

/// Ticks of each timed run.
pub const TICKS: u32 = 5;
/// Timed runs per room; the median is reported.
pub const ROUNDS: usize = 3;

/// conference-2ue in the largest building the scenario ranges allow: its first two walls
/// (the floor and ceiling slabs) stretched over x, y ∈ [−1000, 1000] m, everything else
/// as in the preset (the radio map then covers 2 km × 2 km).
pub fn largest_room() -> Scenario {
    let mut s = Scenario::preset(Preset::Conference2Ue);
    s.name.clear();
    let _ = s.name.push_str("largest-room");
    for slab in &mut s.walls[..2] {
        (slab.min[0], slab.min[1]) = (-MAX_LENGTH_M, -MAX_LENGTH_M);
        (slab.max[0], slab.max[1]) = (MAX_LENGTH_M, MAX_LENGTH_M);
    }
    s
}

/// One room's figures.
#[derive(Clone, Debug, PartialEq)]
pub struct RoomTiming {
    /// The scenario's name.
    pub scenario: String,
    /// The building's extent along x and y, metres.
    pub building_m: (f64, f64),
    /// The radio-map snapshot's grid: cell edge (metres), columns, rows.
    pub snapshot_grid: (f64, usize, usize),
    /// Median wall time of the run, seconds.
    pub run_s: f64,
}

/// The two rooms' figures.
#[derive(Clone, Debug, PartialEq)]
pub struct RoomSizeBench {
    /// conference-2ue.
    pub preset: RoomTiming,
    /// [`largest_room`].
    pub largest: RoomTiming,
}

impl RoomSizeBench {
    /// The largest room's run time over the preset's.
    pub fn ratio(&self) -> f64 {
        self.largest.run_s / self.preset.run_s
    }

    /// One JSON object: `ticks`, `rounds`, `ratio`, and per room (`preset`, `largest`)
    /// `scenario`, `building_m` [x, y], `snapshot_cells` [columns, rows],
    /// `snapshot_cell_m` and `run_s`.
    pub fn to_json(&self) -> String {
        let room = |r: &RoomTiming| {
            serde_json::json!({
                "scenario": r.scenario,
                "building_m": [r.building_m.0, r.building_m.1],
                "snapshot_cells": [r.snapshot_grid.1, r.snapshot_grid.2],
                "snapshot_cell_m": r.snapshot_grid.0,
                "run_s": r.run_s,
            })
        };
        serde_json::json!({
            "ticks": TICKS,
            "rounds": ROUNDS,
            "preset": room(&self.preset),
            "largest": room(&self.largest),
            "ratio": self.ratio(),
        })
        .to_string()
    }

    /// Three human-readable lines.
    pub fn to_text(&self) -> String {
        let room = |r: &RoomTiming| {
            let (cell, columns, rows) = r.snapshot_grid;
            let (x, y) = r.building_m;
            format!(
                "{:>14}  {x:.1} × {y:.1} m building, snapshot {columns} × {rows} cells of \
                 {cell:.2} m: {:.2} s\n",
                r.scenario, r.run_s
            )
        };
        format!(
            "{TICKS}-tick run --method heuristic, median of {ROUNDS} rounds\n{}{}ratio {:.2}×\n",
            room(&self.preset),
            room(&self.largest),
            self.ratio()
        )
    }
}

/// The arguments of one timed run into `out`.
fn run_args(out: &std::path::Path) -> RunArgs {
    RunArgs {
        method: Method::Heuristic,
        compare: Vec::new(),
        image: None,
        steps: Some(TICKS),
        out: out.to_path_buf(),
        json: true,
        ..main_job_args(tessera_shared::Preset::Conference2Ue.name())
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Times the run on both rooms, [`ROUNDS`] interleaved rounds.
pub fn bench_room_size() -> anyhow::Result<RoomSizeBench> {
    let rooms = [Scenario::preset(Preset::Conference2Ue), largest_room()];
    let mut times = [Vec::new(), Vec::new()];
    for _ in 0..ROUNDS {
        for (room, t) in rooms.iter().zip(&mut times) {
            let dir = tempfile::tempdir()?;
            let start = Instant::now();
            run_scenario_session(room, &run_args(dir.path()))?;
            t.push(start.elapsed().as_secs_f64());
        }
    }
    let [preset, largest] = [0, 1].map(|i| {
        let s = &rooms[i];
        let building_m = s.building().map_or((0.0, 0.0), |b| {
            (f64::from(b.max[0] - b.min[0]), f64::from(b.max[1] - b.min[1]))
        });
        RoomTiming {
            scenario: s.name.to_string(),
            building_m,
            snapshot_grid: SNAPSHOT_RESOLUTION.grid(building_m.0, building_m.1),
            run_s: median(times[i].clone()),
        }
    });
    Ok(RoomSizeBench { preset, largest })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_room_is_valid_and_spans_the_whole_range() {
        let s = largest_room();
        assert_eq!(s.validate(), Ok(()));
        let b = s.building().unwrap();
        assert_eq!((b.min[0], b.min[1], b.max[0], b.max[1]), (-1000.0, -1000.0, 1000.0, 1000.0));
        // The two stretched walls are the horizontal slabs (floor and ceiling).
        for slab in &s.walls[..2] {
            assert!((slab.max[2] - slab.min[2] - 0.2).abs() < 1e-6, "{slab:?}");
        }
        // Same device contract as conference-2ue: its shipped image runs there.
        assert_eq!(s.fingerprint(), Scenario::preset(Preset::Conference2Ue).fingerprint());
    }
}
