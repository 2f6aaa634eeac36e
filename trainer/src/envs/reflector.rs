//! The reflector environment: N copies of the firmware-sim world stepped together, as a
//! [`VecEnv`] of N environments × L segment agents.
//!
//! One tick of one environment is the control loop's (`tessera_firmware_sim::control_loop::run`):
//! the simulator's world tick and the controller's own state machine, with the learned
//! outputs coming from the algorithm instead of an image:
//!
//! 1. the world tick, [`Room::advance`]: users move (0.3 m in a random direction every 2
//!    ticks, tick 0 excluded), their tracer links follow, localization draws the fixes
//!    (true position plus N(0, σ²) per horizontal axis);
//! 2. the device's [`ControlState`] holds the fixes (`hold_fixes`) — agents only ever see
//!    fixes, the physics only ever sees the true positions;
//! 3. when the allocation is due (every T ticks) it is *asked of the algorithm*
//!    ([`HighLevel::allocate`], batched over the environments) with the global state and
//!    the compatibility matrix of the held positions, visibility looked up at the
//!    fixes ([`Room::visibility`]) as in the control loop, and handed to the device
//!    (`ControlState::allocate`);
//! 4. the agents observe `StateView::observation` (their user relative to the focal
//!    point after the geometric move, with the image's g) and act `Δf_l ∈ [-δmax, δmax]³`;
//!    the device moves the focal points and aims every tile
//!    (`ControlState::move_focal_points`, `aim_tiles`);
//! 5. the tracer scores the true positions (in parallel over the environments, rayon);
//!    the reward of segment l is its assigned user's RSSI (or, with
//!    [`LowLevelArgs::segment_reward`], the power of its own tiles at that user),
//!    path-loss compensated and normalized ([`reward`]).
//!
//! Simplification: the servos are ideal during training (the tiles reach the commanded
//! angles within the tick); evaluation (`cli eval`) runs the control loop with servo
//! slew and PWM quantisation. With [`EnvConfig::installation`] every episode is traced
//! in a new room as built (`reflector/as_built.rs`).
//!
//! Episodes last the scenario's `episode_ticks` (100) and end as time-limit truncations;
//! every environment then re-samples its users (`sample_users` with `World::is_free`) and
//! its focal points from N(μ, σ²·I) of the scenario (`focal_init_mean`,
//! `focal_init_variance_m2`) clipped to each segment's box. Episode j of environment e
//! draws from an RNG seeded by `(reset seed, e, j)`, so runs are reproducible.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rayon::prelude::*;
use tessera_controller::{ControlState, Networks, StateView};
use tessera_firmware_sim::rt::{Environment, PowerReport, World};
use tessera_firmware_sim::world::{Localizer, Room, Tolerances};
use tessera_shared::TileAngles;
use tessera_shared::compat::CompatMatrix;
use tessera_shared::geometry::{Vec3, vec3};
use tessera_shared::limits::MAX_SEGMENTS;
use tessera_shared::obs::{ENTITY_FEATURES, GlobalState, LOW_LEVEL_OBS_LEN};
use tessera_shared::scenario::{Scenario, Segment};

use super::{EnvSpec, EpisodeStats, VecEnv, VecStep};
use crate::seeds::episode_seed;
use as_built::EpisodeRoom;

/// Reward normalization: a segment's shaped reward is
/// `(RSSI_dBm + 10·n·log10(d) − (REWARD_CENTRE_DBM + 10·n·log10(REWARD_REF_DISTANCE_M))) / REWARD_SCALE_DB`,
/// so for a user at the reference distance, −70 dBm maps to 0 and every 10 dB to 1.
pub const REWARD_CENTRE_DBM: f64 = -70.0;
/// dB per unit of normalized reward.
pub const REWARD_SCALE_DB: f64 = 10.0;
/// Distance at which the path-loss compensation is 0 dB, metres.
pub const REWARD_REF_DISTANCE_M: f64 = 5.0;
/// Distances below this are clamped before the logarithm, metres.
const MIN_DISTANCE_M: f64 = 0.1;
/// Floor of a segment's own power in its reward ([`LowLevelArgs::segment_reward`]), dBm:
/// a segment that sends nothing to its user scores as if it sent this.
pub const SEGMENT_POWER_FLOOR_DBM: f64 = -120.0;
/// Features the critic reads per entity when it sees the allocation
/// ([`LowLevelArgs::critic_sees_allocation`]): the 8 of the global state, then 3 more.
pub const CRITIC_ALLOCATION_FEATURES: usize = ENTITY_FEATURES + 3;

/// The low level's settings beyond PPO: the action's form, the reward and the critic's
/// input. Defaults are the paper's method.
#[derive(clap::Args, Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LowLevelArgs {
    /// g: the geometric move toward the user per tick and axis, metres, added to the
    /// policy's `tanh(μ)·δmax` (a residual action around it; stored in the image). 0 is
    /// the paper's action. The servos (600°/s, 0.1 s ticks: 60° per tick against a ±29.9°
    /// range) reach any aim within one tick, so g may be as large as the room.
    #[arg(long, default_value_t = 0.0)]
    pub tracking_step_m: f32,
    /// Each segment's reward is its own reflected power at its user (floored at −120 dBm,
    /// path-loss compensated with the same n) instead of the user's total RSSI.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub segment_reward: bool,
    /// The centralized critic also reads the allocation: each segment row gets its
    /// user's offset from its focal point (in units of δmax, squashed to (−1, 1)), each
    /// user row the fraction of segments serving it.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub critic_sees_allocation: bool,
}

impl LowLevelArgs {
    /// Features per entity of the critic's state.
    pub fn critic_features(&self) -> usize {
        if self.critic_sees_allocation { CRITIC_ALLOCATION_FEATURES } else { ENTITY_FEATURES }
    }
}

/// The normalized reward of a segment whose user receives `rssi_dbm` at `distance_m`
/// from the segment centroid, path-loss exponent `n` (0 = plain RSSI).
pub fn reward(rssi_dbm: f64, distance_m: f64, n: f64) -> f32 {
    let pl = |d: f64| 10.0 * n * d.max(MIN_DISTANCE_M).log10();
    let centre = REWARD_CENTRE_DBM + pl(REWARD_REF_DISTANCE_M);
    ((rssi_dbm + pl(distance_m) - centre) / REWARD_SCALE_DB) as f32
}

/// The device's learned outputs as the environment has them for one environment: the
/// allocation the high level decided (phase 2) or the agents' actions (phase 3).
struct Decided<'a> {
    allocation: Option<&'a [u8]>,
    moves: &'a [f32],
}

impl Networks for Decided<'_> {
    fn allocate(&mut self, _view: &StateView<'_>) -> Option<[u8; MAX_SEGMENTS]> {
        let mut b = [0; MAX_SEGMENTS];
        for (slot, k) in b.iter_mut().zip(self.allocation?) {
            *slot = *k;
        }
        Some(b)
    }

    fn focal_moves(&mut self, _view: &StateView<'_>, moves: &mut [Option<[f32; 3]>]) {
        for (m, a) in moves.iter_mut().zip(self.moves.chunks_exact(3)) {
            *m = Some([a[0], a[1], a[2]]);
        }
    }
}

/// Writes the critic's state: the global state's rows, each followed — when the critic
/// sees the allocation (`features` = [`CRITIC_ALLOCATION_FEATURES`]) — by a user's share
/// of the segments, or a segment's user offset from its focal point in units of δmax
/// squashed by `v / (1 + |v|)`.
pub fn write_critic_state(
    view: &StateView<'_>,
    allocation: &[u8],
    features: usize,
    out: &mut [f32],
) {
    let state = view.global_state();
    if features == ENTITY_FEATURES {
        write_state(&state, out);
        return;
    }
    let (k_n, l_n) = (state.users, state.segments);
    for (e, (chunk, row)) in out.chunks_mut(features).zip(state.rows()).enumerate() {
        chunk[..ENTITY_FEATURES].copy_from_slice(row);
        let extra = &mut chunk[ENTITY_FEATURES..];
        extra.fill(0.0);
        if e < k_n {
            let served = allocation.iter().filter(|&&k| usize::from(k) == e).count();
            extra[0] = served as f32 / l_n.max(1) as f32;
        } else {
            let obs = view.observation(e - k_n);
            for (x, v) in extra.iter_mut().zip(&obs[0..3]) {
                *x = v / (1.0 + v.abs());
            }
        }
    }
}

/// The scenario's segments, in order.
pub fn segments(scenario: &Scenario) -> Vec<Segment> {
    (0..scenario.segment_count()).filter_map(|l| scenario.segment(l)).collect()
}

/// One allocation decision asked of the algorithm.
#[derive(Clone, Debug)]
pub struct AllocationRequest {
    /// The global state of the observed positions.
    pub state: GlobalState,
    /// The compatibility matrix of the observed positions.
    pub compat: CompatMatrix,
}

/// The high level seen from the environment: it chooses the allocations (every T ticks,
/// for all environments at once — they step in lockstep) and hears the rewards.
pub trait HighLevel {
    /// Writes the allocation of environment i into `out[i]` (`out[i][l]` = user of l).
    fn allocate(&mut self, requests: &[AllocationRequest], out: &mut [Vec<u8>]);
    /// The system reward of every environment this tick: the mean over *users* of the
    /// normalized plain RSSI, `mean_k (RSSI_k − REWARD_CENTRE_DBM) / REWARD_SCALE_DB` (the
    /// paper's R_sys aggregates all users; a per-segment mean would reward serving one
    /// user with every segment and starving the others).
    fn record(&mut self, system_rewards: &[f32]);
    /// Every environment has just finished an episode.
    fn episodes_ended(&mut self) {}
    /// Restarts the high level's own randomness (at every checkpoint boundary, so that a
    /// resumed run draws what the uninterrupted one did).
    fn reseed(&mut self, seed: u64);
}

/// Settings of a [`ReflectorEnv`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvConfig {
    /// N.
    pub num_envs: usize,
    /// Path-loss exponent n of the reward (0..=4).
    pub reward_exponent: f32,
    /// Localization error σ per horizontal axis, metres.
    pub loc_sigma_m: f32,
    /// The action's form, the reward and the critic's input.
    pub low_level: LowLevelArgs,
    /// Train in rooms as built: every episode draws its installation from these
    /// tolerances (`as_built.rs`); `None` trains in the nominal room.
    pub installation: Option<Tolerances>,
}

struct Slot {
    /// This episode's room as built (`None` in the nominal room).
    built: Option<EpisodeRoom>,
    room: Room,
    device: ControlState,
    angles: Vec<TileAngles>,
    tick: u32,
    episode: u64,
    episodic_return: f64,
    rssi_sum: f64,
}

/// N reflector worlds × L segment agents (see the module docs), with the high level `H`
/// deciding the allocations.
pub struct ReflectorEnv<H> {
    inner: Inner,
    slots: Vec<Slot>,
    reports: Vec<PowerReport>,
    /// The high level.
    pub high_level: H,
}

/// The environment's fixed parts (shared by the parallel per-environment work).
struct Inner {
    world: World,
    segments: Vec<Segment>,
    config: EnvConfig,
    localizer: Localizer,
    seed: u64,
}

impl<H: HighLevel> ReflectorEnv<H> {
    /// N environments over `world` (which fixes the scenario and the tile model).
    pub fn new(world: World, config: EnvConfig, high_level: H) -> Self {
        let segments = segments(world.scenario());
        let localizer = Localizer::new(config.loc_sigma_m, 0.0);
        let slots = (0..config.num_envs)
            .map(|_| Slot {
                built: None,
                room: Room::new(&world, 0, localizer).expect("sample_users places users"),
                device: ControlState::new(world.scenario(), config.low_level.tracking_step_m),
                angles: world.rest_angles(),
                tick: 0,
                episode: 0,
                episodic_return: 0.0,
                rssi_sum: 0.0,
            })
            .collect();
        Self {
            reports: vec![PowerReport::default(); config.num_envs],
            inner: Inner { localizer, world, segments, config, seed: 0 },
            slots,
            high_level,
        }
    }

    /// The traced world.
    pub fn world(&self) -> &World {
        &self.inner.world
    }

    /// Asks the high level for the allocations of the environments in `due` (the
    /// device's phase 2, batched).
    fn allocate(&mut self, due: &[usize]) {
        if due.is_empty() {
            return;
        }
        let world = &self.inner.world;
        let s = world.scenario();
        let requests: Vec<AllocationRequest> = due
            .par_iter()
            .map(|&e| {
                let view = self.slots[e].device.view(s);
                AllocationRequest { state: view.global_state(), compat: view.compat() }
            })
            .collect();
        let mut out = vec![Vec::new(); due.len()];
        self.high_level.allocate(&requests, &mut out);
        for (&e, b) in due.iter().zip(out) {
            assert_eq!(b.len(), self.inner.segments.len(), "one user per segment");
            let slot = &mut self.slots[e];
            let mut decided = Decided { allocation: Some(&b), moves: &[] };
            slot.device.allocate(s, slot.tick, &mut decided);
        }
    }

    fn write_observations(&self, obs: &mut [f32], states: &mut [f32]) {
        let s = self.inner.world.scenario();
        let l_n = self.inner.segments.len();
        let state_dim = self.spec().state_dim;
        let features = self.inner.config.low_level.critic_features();
        for (e, slot) in self.slots.iter().enumerate() {
            let view = slot.device.view(s);
            for l in 0..l_n {
                let at = (e * l_n + l) * LOW_LEVEL_OBS_LEN;
                obs[at..at + LOW_LEVEL_OBS_LEN].copy_from_slice(&view.observation(l));
            }
            let out = &mut states[e * state_dim..(e + 1) * state_dim];
            write_critic_state(&view, slot.device.frame().allocation(), features, out);
        }
    }
}

impl Slot {
    /// The world this slot's episode is traced in: its room as built, or the nominal one.
    fn world<'a>(&'a self, nominal: &'a World) -> &'a World {
        self.built.as_ref().map_or(nominal, |b| &b.world)
    }
}

impl Inner {
    fn begin_episode(&self, slot: &mut Slot, env: usize) {
        let s = self.world.scenario();
        let seed = episode_seed(self.seed, env, slot.episode);
        slot.built = self.config.installation.map(|t| EpisodeRoom::draw(&self.world, s, &t, seed));
        slot.room = Room::new(slot.world(&self.world), seed, self.localizer)
            .expect("sample_users places users");
        let sigma = s.control.focal_init_variance_m2.max(0.0).sqrt();
        let mean = vec3(s.control.focal_init_mean);
        let rng = slot.room.users_rng();
        let focal: Vec<Vec3> = self
            .segments
            .iter()
            .map(|_| {
                let mut draw = || sigma * rng.sample::<f32, _>(StandardNormal);
                mean + Vec3::new(draw(), draw(), draw())
            })
            .collect();
        slot.device = ControlState::new(s, self.config.low_level.tracking_step_m);
        slot.device.set_focal_points(&focal);
        slot.tick = 0;
        slot.episodic_return = 0.0;
        slot.rssi_sum = 0.0;
    }

    /// The world tick for `slot.tick` ([`Room::advance`]) and the device's phase 1 on its
    /// fixes; true when the allocation is due (the visibility is then looked up at the
    /// fixes, as the control loop does).
    fn sense(&self, slot: &mut Slot) -> bool {
        let s = self.world.scenario();
        let world = slot.built.as_ref().map_or(&self.world, |b| &b.world);
        slot.room.advance(world, slot.tick).expect("move_users keeps users traceable");
        let due = slot.device.hold_fixes(s, slot.tick, slot.room.fix());
        if due {
            slot.device.set_visibility(slot.room.visibility(world));
        }
        due
    }
}

/// The flat critic input: the meaningful rows of `state`, concatenated.
pub fn write_state(state: &GlobalState, out: &mut [f32]) {
    for (chunk, row) in out.chunks_mut(ENTITY_FEATURES).zip(state.rows()) {
        chunk.copy_from_slice(row);
    }
}

impl<H: HighLevel> VecEnv for ReflectorEnv<H> {
    fn spec(&self) -> EnvSpec {
        let s = self.inner.world.scenario();
        EnvSpec {
            num_envs: self.inner.config.num_envs,
            num_agents: self.inner.segments.len(),
            obs_dim: LOW_LEVEL_OBS_LEN,
            action_dim: 3,
            state_dim: (s.user_count() + self.inner.segments.len())
                * self.inner.config.low_level.critic_features(),
            action_bound: s.control.max_focal_step_m,
        }
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32], states: &mut [f32]) {
        self.inner.seed = seed;
        let inner = &self.inner;
        self.slots.par_iter_mut().enumerate().for_each(|(e, slot)| {
            slot.episode = 0;
            inner.begin_episode(slot, e);
            inner.sense(slot);
        });
        let due: Vec<usize> = (0..self.slots.len()).collect();
        self.allocate(&due);
        self.write_observations(obs, states);
    }

    fn step(&mut self, actions: &[f32], out: &mut VecStep) {
        let spec = self.spec();
        let inner = &self.inner;
        let (world, segments) = (&inner.world, &inner.segments);
        let s = world.scenario();
        let (l_n, k_n) = (spec.num_agents, s.user_count());
        let episode_ticks = u32::from(s.control.episode_ticks.max(1));
        let n_exp = f64::from(inner.config.reward_exponent);
        let segment_reward = inner.config.low_level.segment_reward;
        let features = inner.config.low_level.critic_features();
        out.episodes.clear();

        // Act (the device's phases 3 and 4): move the focal points, aim the tiles.
        self.slots.par_iter_mut().enumerate().for_each(|(e, slot)| {
            let moves = &actions[e * l_n * 3..(e + 1) * l_n * 3];
            slot.device.move_focal_points(s, &mut Decided { allocation: None, moves });
            slot.device.aim_tiles(s);
            slot.angles.copy_from_slice(slot.device.frame().angles());
            if let Some(built) = &mut slot.built {
                built.hold(&mut slot.angles);
            }
        });

        // Score the true positions (each room as built in its own world).
        if inner.config.installation.is_some() {
            self.slots.par_iter().zip(&mut self.reports).for_each(|(slot, report)| {
                slot.world(world)
                    .received_power(slot.room.links(), &slot.angles, report)
                    .expect("one angle pair per tile, finite angles");
            });
        } else {
            let environments: Vec<Environment<'_>> = self
                .slots
                .iter()
                .map(|s| Environment { links: s.room.links(), angles: &s.angles })
                .collect();
            world
                .received_power_batch(&environments, &mut self.reports)
                .expect("one report per environment, finite angles");
        }

        let mut system = vec![0.0f32; self.slots.len()];
        for (e, (slot, report)) in self.slots.iter_mut().zip(&self.reports).enumerate() {
            let mut sum = 0.0;
            let users = slot.room.users();
            for (l, seg) in segments.iter().enumerate() {
                let k = usize::from(slot.device.frame().allocation()[l]).min(k_n - 1);
                let d = f64::from((users[k] - seg.centroid).norm());
                let rssi = if segment_reward {
                    report.segment_power_dbm(k, l).max(SEGMENT_POWER_FLOOR_DBM)
                } else {
                    report.power_dbm[k]
                };
                let r = reward(rssi, d, n_exp);
                out.rewards[e * l_n + l] = r;
                sum += r;
            }
            slot.episodic_return += f64::from(sum / l_n as f32);
            let mean_rssi = report.power_dbm[..k_n].iter().sum::<f64>() / k_n as f64;
            slot.rssi_sum += mean_rssi;
            system[e] = reward(mean_rssi, REWARD_REF_DISTANCE_M, 0.0);
        }
        self.high_level.record(&system);

        // Advance; finished episodes restart.
        let state_dim = spec.state_dim;
        let mut ended = false;
        for (e, slot) in self.slots.iter_mut().enumerate() {
            slot.tick += 1;
            let done = slot.tick >= episode_ticks;
            out.terminated[e] = false;
            out.truncated[e] = done;
            if done {
                ended = true;
                let final_state = &mut out.final_states[e * state_dim..(e + 1) * state_dim];
                let view = slot.device.view(s);
                write_critic_state(&view, slot.device.frame().allocation(), features, final_state);
                out.episodes.push(EpisodeStats {
                    env: e,
                    episodic_return: slot.episodic_return,
                    length: slot.tick as usize,
                    mean_rssi_dbm: Some(slot.rssi_sum / f64::from(slot.tick)),
                });
            }
        }
        if ended {
            self.high_level.episodes_ended();
        }
        let due: Vec<bool> = self
            .slots
            .par_iter_mut()
            .enumerate()
            .map(|(e, slot)| {
                if slot.tick >= episode_ticks {
                    slot.episode += 1;
                    inner.begin_episode(slot, e);
                }
                inner.sense(slot)
            })
            .collect();
        let due: Vec<usize> = due.iter().enumerate().filter(|(_, d)| **d).map(|(e, _)| e).collect();
        self.allocate(&due);
        self.write_observations(&mut out.obs, &mut out.states);
    }

    /// The heuristic's aim as every segment's action ([`StateView::on_user_action`]): the
    /// move that puts its focal point on its user's held position, as far as δmax allows
    /// (zero when the geometric move already does).
    fn demonstration(&self, actions: &mut [f32]) -> bool {
        let s = self.inner.world.scenario();
        let l_n = self.inner.segments.len();
        for (slot, out) in self.slots.iter().zip(actions.chunks_exact_mut(3 * l_n)) {
            let view = slot.device.view(s);
            for (l, a) in out.chunks_exact_mut(3).enumerate() {
                a.copy_from_slice(&view.on_user_action(l));
            }
        }
        true
    }
}

/// A high level that draws every allocation uniformly at random (the `random` method,
/// and the env's tests).
pub struct RandomAllocation {
    rng: StdRng,
}

impl RandomAllocation {
    /// Seeded.
    pub fn new(seed: u64) -> Self {
        Self { rng: StdRng::seed_from_u64(seed) }
    }
}

impl HighLevel for RandomAllocation {
    fn reseed(&mut self, seed: u64) {
        self.rng = StdRng::seed_from_u64(seed);
    }

    fn allocate(&mut self, requests: &[AllocationRequest], out: &mut [Vec<u8>]) {
        for (r, b) in requests.iter().zip(out) {
            let k = r.state.users.max(1);
            *b = (0..r.state.segments).map(|_| self.rng.random_range(0..k) as u8).collect();
        }
    }

    fn record(&mut self, _system_rewards: &[f32]) {}
}

mod as_built;
#[cfg(test)]
mod tests;
