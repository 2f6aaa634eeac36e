//! `tessera-sim bench`: throughput of the tracer on conference-2ue r7 (2 users,
//! 2 × 63 tiles) for each tile model, measured in one run so the ratios are comparable:
//!
//! - evaluations per second on one core ([`World::received_power`], new angles each
//!   time);
//! - evaluations per second on all cores ([`World::received_power_batch`], one
//!   environment per task);
//! - environment steps per second on all cores (the trainer's loop: every step new
//!   focal points → angles → evaluation; every 2 steps the users move and are relinked);
//! - the speed-up of the cached evaluation over the naive uncached one
//!   ([`World::received_power_uncached`]), single core.
//!
//! Build in release (`cargo run --release -p tessera-firmware-sim --bin tessera-sim --
//! bench`); timings of a debug build mean nothing. `bench --room-size` measures what the
//! building's size costs a run instead ([`room_size`]).

pub mod room_size;

use core::time::Duration;
use std::time::Instant;

use rand::rngs::StdRng;
use rand::{Rng, RngExt, SeedableRng};
use rayon::prelude::*;
use tessera_shared::geometry::Vec3;
use tessera_shared::{Preset, Scenario, TileAngles};

use crate::rt::scene::SceneError;
use crate::rt::world::{Environment, PowerReport, TileModel, TracerOptions, UserLink, World};
use crate::world::users::{move_users, sample_users};

/// How long each measurement runs at least.
const MEASURE_FOR: Duration = Duration::from_millis(1500);
/// Distinct angle configurations cycled through by the single-core measurements.
const ANGLE_SETS: usize = 32;

/// The figures of one tile model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BenchResult {
    /// The tile model measured.
    pub tile_model: TileModel,
    /// Evaluations (all users, all tiles) per second on one core.
    pub evals_per_s_per_core: f64,
    /// Evaluations per second with every core (rayon batch).
    pub evals_per_s_all_cores: f64,
    /// Environment steps per second with every core.
    pub env_steps_per_s: f64,
    /// Cached over uncached evaluations per second, one core.
    pub speedup_vs_uncached: f64,
    /// Worker threads of the all-core measurements.
    pub threads: usize,
}

impl BenchResult {
    /// The result as one JSON object with the keys `tile_model`, `evals_per_s_per_core`,
    /// `evals_per_s_all_cores`, `env_steps_per_s`, `speedup_vs_uncached`, `threads`.
    pub fn to_json(&self) -> String {
        serde_json::json!({
            "tile_model": self.tile_model.to_string(),
            "evals_per_s_per_core": self.evals_per_s_per_core,
            "evals_per_s_all_cores": self.evals_per_s_all_cores,
            "env_steps_per_s": self.env_steps_per_s,
            "speedup_vs_uncached": self.speedup_vs_uncached,
            "threads": self.threads,
        })
        .to_string()
    }

    /// One human-readable line.
    pub fn to_text(&self) -> String {
        format!(
            "{:>2}  {:>12.0} evals/s/core  {:>12.0} evals/s ({} threads)  {:>10.0} env steps/s  {:>8.1}× vs uncached",
            self.tile_model,
            self.evals_per_s_per_core,
            self.evals_per_s_all_cores,
            self.threads,
            self.env_steps_per_s,
            self.speedup_vs_uncached
        )
    }
}

/// Calls `f` until [`MEASURE_FOR`] has passed; returns calls-weighted work per second,
/// where each call reports how much work it did.
fn per_second(mut f: impl FnMut() -> usize) -> f64 {
    let start = Instant::now();
    let mut work = 0usize;
    while start.elapsed() < MEASURE_FOR || work == 0 {
        work += f();
    }
    work as f64 / start.elapsed().as_secs_f64()
}

/// One random focal point per segment in the user region at user height.
fn random_focal_points(rng: &mut impl Rng, scenario: &Scenario) -> Vec<Vec3> {
    let r = &scenario.users.region;
    (0..scenario.segment_count())
        .map(|_| {
            Vec3::new(
                rng.random_range(r.x[0]..=r.x[1]),
                rng.random_range(r.y[0]..=r.y[1]),
                scenario.users.height_m,
            )
        })
        .collect()
}

/// One simulated environment of the step measurement.
struct EnvState {
    rng: StdRng,
    users: Vec<Vec3>,
    links: Vec<UserLink>,
    focal_points: Vec<Vec3>,
    angles: Vec<TileAngles>,
    report: PowerReport,
    tick: u32,
}

impl EnvState {
    fn new(world: &World, seed: u64) -> Self {
        let s = world.scenario();
        let mut rng = StdRng::seed_from_u64(seed);
        let users = sample_users(&mut rng, &s.users, |p| world.is_free(p));
        let links = users.iter().filter_map(|u| world.link(u).ok()).collect();
        let focal_points = random_focal_points(&mut rng, s);
        let angles = world.focus_angles(&focal_points);
        Self { rng, users, links, focal_points, angles, report: PowerReport::default(), tick: 0 }
    }

    /// One environment step; returns 1 (the work done).
    fn step(&mut self, world: &World) -> usize {
        let s = world.scenario();
        self.tick += 1;
        let before = self.users.clone();
        move_users(&mut self.rng, self.tick, &s.mobility, &s.users, &mut self.users, |p| {
            world.is_free(p)
        });
        for ((u, old), link) in self.users.iter().zip(&before).zip(&mut self.links) {
            if u != old {
                // Moves are accepted only onto free positions, so relinking succeeds.
                let _ = world.relink(link, u);
            }
        }
        let step = s.control.max_focal_step_m;
        for f in &mut self.focal_points {
            for a in 0..3 {
                f[a] += self.rng.random_range(-step..=step);
            }
        }
        world.focus_angles_into(&self.focal_points, &mut self.angles);
        let _ = world.received_power(&self.links, &self.angles, &mut self.report);
        1
    }
}

/// Runs the benchmark for `tile_model` on conference-2ue.
pub fn bench_tile_model(tile_model: TileModel) -> Result<BenchResult, SceneError> {
    let scenario = Scenario::preset(Preset::Conference2Ue);
    let world = World::new(&scenario, TracerOptions::with_tile_model(tile_model))?;
    let mut rng = StdRng::seed_from_u64(2026);
    let users = sample_users(&mut rng, &scenario.users, |p| world.is_free(p));
    let links: Vec<UserLink> = users.iter().filter_map(|u| world.link(u).ok()).collect();
    let angle_sets: Vec<Vec<TileAngles>> = (0..ANGLE_SETS)
        .map(|_| world.focus_angles(&random_focal_points(&mut rng, &scenario)))
        .collect();
    let mut report = PowerReport::default();

    let mut i = 0;
    let per_core = per_second(|| {
        i = (i + 1) % ANGLE_SETS;
        let _ = world.received_power(&links, &angle_sets[i], &mut report);
        1
    });
    let mut i = 0;
    let uncached = per_second(|| {
        i = (i + 1) % ANGLE_SETS;
        let _ = world.received_power_uncached(&users, &angle_sets[i], &mut report);
        1
    });

    let threads = rayon::current_num_threads();
    let envs: Vec<Environment<'_>> = (0..16 * threads)
        .map(|e| Environment { links: &links, angles: &angle_sets[e % ANGLE_SETS] })
        .collect();
    let mut reports = vec![PowerReport::default(); envs.len()];
    let all_cores = per_second(|| {
        let _ = world.received_power_batch(&envs, &mut reports);
        envs.len()
    });

    let mut states: Vec<EnvState> =
        (0..4 * threads as u64).map(|seed| EnvState::new(&world, seed)).collect();
    let steps_per_call = 10;
    let env_steps = per_second(|| {
        states
            .par_iter_mut()
            .map(|s| (0..steps_per_call).map(|_| s.step(&world)).sum::<usize>())
            .sum()
    });

    Ok(BenchResult {
        tile_model,
        evals_per_s_per_core: per_core,
        evals_per_s_all_cores: all_cores,
        env_steps_per_s: env_steps,
        speedup_vs_uncached: per_core / uncached,
        threads,
    })
}

/// Runs the benchmark for PO and GO, in that order.
pub fn bench_all() -> Result<Vec<BenchResult>, SceneError> {
    [TileModel::PhysicalOptics, TileModel::GeometricOptics]
        .into_iter()
        .map(bench_tile_model)
        .collect()
}
