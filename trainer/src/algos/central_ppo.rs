//! `no-allocator`: the paper's centralized baseline — one PPO agent that reads the whole
//! global state and moves all 3L focal coordinates at once for the system reward, with no
//! allocation and no per-segment decomposition.
//!
//! The world, the users, localization and the scoring are those of [`ReflectorEnv`];
//! [`CentralEnv`] only changes who acts and what is rewarded:
//!
//! - observation = [`CentralArgs::central_frame`]: the paper's global state (`(K + L) · 8`
//!   values: every held user fix, every segment centroid and focal point, normalized), or
//!   the same information relative to the focal points ([`CentralFrame::Relative`]); the
//!   critic reads the same vector;
//! - action = `[Δf_1 … Δf_L]` (3L values in `[−s, s]`, s = [`CentralArgs::step_m`]),
//!   applied exactly as the segment agents' actions are;
//! - reward = the system reward, `mean_k (RSSI_k + 70 dBm) / 10 dB` — the paper's "average
//!   RSSI across all users".
//!
//! The actor is the focal-point actor widened to `input → 256 → 256 → 3L`, the critic an
//! MLP on the same input; [`ppo::train_in_intervals`] trains them. This policy cannot go
//! into a flash image (the image holds one 9-input policy per segment); `eval` runs it with
//! [`CentralCommander`](crate::commander::CentralCommander).

use core::cmp::Ordering::Equal;

use burn::prelude::*;

use super::ppo::{self, Learner, PpoArgs};
use crate::envs::reflector::{AllocationRequest, HighLevel, ReflectorEnv};
use crate::envs::{EnvSpec, EpisodeStats, VecEnv, VecStep};
use crate::metrics::Metrics;
use crate::nets::actor::ActorConfig;
use crate::nets::critic::{MlpCritic, MlpCriticConfig};
use tessera_shared::Scenario;
use tessera_shared::compat::CompatMatrix;
use tessera_shared::geometry::Vec3;
use tessera_shared::limits::MAX_USERS;
use tessera_shared::obs::{ENTITY_FEATURES, offset_in_steps};

/// What the central agent reads.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CentralFrame {
    /// The paper's: the normalized global state, `(K + L) · 8` values.
    #[default]
    Global,
    /// Beyond the paper: the same positions in the frame the agent acts in. Per segment,
    /// every user's offset from its focal point in units of the step s (clipped to
    /// ±[`OFFSET_BOUND`](tessera_shared::obs::OFFSET_BOUND)), then its normalized centroid and focal point; then every user
    /// normalized: `L · (3K + 6) + 3K` values.
    Relative,
    /// Beyond the paper: [`Relative`](Self::Relative) with the compatibility C[k, l]
    /// after each user's offset (the prior the allocator reads, refreshed every T ticks
    /// like the allocator's): `L · (4K + 6) + 3K` values.
    RelativeCompat,
    /// Beyond the paper: [`Relative`](Self::Relative) with the users listed in order of
    /// their x coordinate (then y), not in the order they were placed: the same slot
    /// then holds a user in the same part of the room, so "segment l follows slot j" is
    /// one linear map. `L · (3K + 6) + 3K` values.
    RelativeSorted,
}

impl CentralFrame {
    /// The name on the command line and in `args.toml`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Global => "global",
            Self::Relative => "relative",
            Self::RelativeCompat => "relative-compat",
            Self::RelativeSorted => "relative-sorted",
        }
    }
}

/// The central agent's input and action bound. Defaults are the paper's baseline.
#[derive(clap::Args, Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct CentralArgs {
    /// What the `no-allocator` agent reads: the normalized global state (`global`, the
    /// paper's), every user's offset from every focal point (`relative`), those offsets
    /// with the compatibility of each user and segment (`relative-compat`), or with the
    /// users listed by position (`relative-sorted`).
    #[arg(long, value_enum, default_value_t)]
    pub central_frame: CentralFrame,
    /// Bound s of the `no-allocator` agent's focal move per tick and axis, metres; 0 is
    /// the scenario's δmax (the paper's).
    #[arg(long, default_value_t = 0.0)]
    pub central_step_m: f32,
}

impl CentralArgs {
    /// The step bound s on `scenario`, metres.
    pub fn step_m(&self, scenario: &Scenario) -> f32 {
        if self.central_step_m > 0.0 {
            self.central_step_m
        } else {
            scenario.control.max_focal_step_m
        }
    }

    /// The width of the agent's input on `scenario`.
    pub fn input_dim(&self, scenario: &Scenario) -> usize {
        let (k, l) = (scenario.user_count(), scenario.segment_count());
        match self.central_frame {
            CentralFrame::Global => (k + l) * ENTITY_FEATURES,
            CentralFrame::Relative | CentralFrame::RelativeSorted => l * (3 * k + 6) + 3 * k,
            CentralFrame::RelativeCompat => l * (4 * k + 6) + 3 * k,
        }
    }

    /// Writes the agent's input from the flat global state `global` (K user rows, then L
    /// segment rows, [`ENTITY_FEATURES`] each, as [`write_state`](crate::envs::reflector::write_state)
    /// lays them) and the compatibility `compat` (read by `relative-compat` only) into
    /// `out` (`input_dim` values). Offsets are recovered in metres from the normalization;
    /// every value is finite and bounded.
    pub fn write_input(
        &self,
        scenario: &Scenario,
        global: &[f32],
        compat: &CompatMatrix,
        out: &mut [f32],
    ) {
        if self.central_frame == CentralFrame::Global {
            out.copy_from_slice(global);
            return;
        }
        let k = scenario.user_count().min(MAX_USERS);
        let (step, scale) = (self.step_m(scenario), scenario.normalization.scale);
        let with_compat = self.central_frame == CentralFrame::RelativeCompat;
        let row = |i: usize| &global[i * ENTITY_FEATURES..(i + 1) * ENTITY_FEATURES];
        // A user's offset from a focal point in metres, from their normalized rows.
        let offset = |u: &[f32], f: &[f32]| Vec3::from_fn(|a, _| (u[2 + a] - f[5 + a]) * scale[a]);
        let mut order = [0usize; MAX_USERS];
        for (i, o) in order.iter_mut().enumerate() {
            *o = i;
        }
        let order = &mut order[..k];
        if self.central_frame == CentralFrame::RelativeSorted {
            order.sort_by(|&a, &b| row(a)[2..4].partial_cmp(&row(b)[2..4]).unwrap_or(Equal));
        }
        let segments = global.len() / ENTITY_FEATURES - k;
        let mut o = out.iter_mut();
        for l in 0..segments {
            let seg = row(k + l);
            for &ki in order.iter() {
                let user_from_focal = offset(row(ki), seg);
                for v in offset_in_steps(&user_from_focal, &Vec3::zeros(), step) {
                    *o.next().expect("input_dim values") = v;
                }
                if with_compat {
                    let c = compat.values.get(ki).and_then(|row| row.get(l)).copied();
                    *o.next().expect("input_dim values") =
                        c.filter(|c| c.is_finite()).unwrap_or(0.0);
                }
            }
            for v in &seg[2..8] {
                *o.next().expect("input_dim values") = *v;
            }
        }
        for &ki in order.iter() {
            for v in &row(ki)[2..5] {
                *o.next().expect("input_dim values") = *v;
            }
        }
    }
}

/// The heuristic's move from the flat global state `global` (laid out as for
/// [`CentralArgs::write_input`]) and the compatibility `compat`: the compatibility-greedy
/// allocation ([`CompatMatrix::greedy_allocation`]), then every segment's focal point
/// toward its user's held fix, at most `step_m` per axis. Writes `[L][3]` metres into `out`;
/// this is the expert of the imitation warm start.
pub fn heuristic_move(
    scenario: &Scenario,
    global: &[f32],
    compat: &CompatMatrix,
    step_m: f32,
    out: &mut [f32],
) {
    let k = scenario.user_count().min(MAX_USERS);
    let scale = scenario.normalization.scale;
    let row = |i: usize| &global[i * ENTITY_FEATURES..(i + 1) * ENTITY_FEATURES];
    let b = compat.greedy_allocation();
    for (l, mv) in out.chunks_exact_mut(3).enumerate() {
        let (user, seg) = (row(usize::from(b[l]).min(k - 1)), row(k + l));
        for (a, m) in mv.iter_mut().enumerate() {
            *m = ((user[2 + a] - seg[5 + a]) * scale[a]).clamp(-step_m, step_m);
        }
    }
}

/// The central learner of `scenario`: one actor `input → 256 → 256 → 3L` with bound s
/// (initial log-std `init_log_std`) and an MLP critic `critic_hidden` wide on the same
/// input; initialised from `device.seed(seed)`.
pub fn learner(
    scenario: &Scenario,
    central: &CentralArgs,
    critic_hidden: usize,
    init_log_std: f32,
    device: &Device,
    seed: u64,
) -> Learner<MlpCritic> {
    device.seed(seed);
    let input = central.input_dim(scenario);
    let actor = ActorConfig {
        obs_dim: input,
        action_dim: 3 * scenario.segment_count(),
        init_log_std,
        ..ActorConfig::focal_point(central.step_m(scenario))
    };
    let critic = MlpCriticConfig { state_dim: input, hidden: critic_hidden, agents: 1 };
    Learner::new(vec![actor.init(device)], critic.init(device))
}

/// The inner environment's high level for the central agent: nobody allocates (every
/// segment is nominally user 0's, which only the unused segment observations read); the
/// system reward of the last tick and each environment's compatibility of the last
/// allocation tick (every T ticks, all environments in lockstep) are kept for
/// [`CentralEnv`].
#[derive(Clone, Debug, Default)]
pub struct SystemRewardTap {
    last: Vec<f32>,
    compat: Vec<CompatMatrix>,
}

impl HighLevel for SystemRewardTap {
    fn allocate(&mut self, requests: &[AllocationRequest], out: &mut [Vec<u8>]) {
        self.compat.clear();
        for (r, b) in requests.iter().zip(out) {
            *b = vec![0; r.state.segments];
            self.compat.push(r.compat);
        }
    }

    fn record(&mut self, system_rewards: &[f32]) {
        self.last.clear();
        self.last.extend_from_slice(system_rewards);
    }

    fn reseed(&mut self, _seed: u64) {}
}

/// N reflector worlds × one central agent (see the module docs).
pub struct CentralEnv {
    inner: ReflectorEnv<SystemRewardTap>,
    central: CentralArgs,
    inner_obs: Vec<f32>,
    inner_states: Vec<f32>,
    inner_step: VecStep,
    returns: Vec<f64>,
}

impl CentralEnv {
    /// The central view of `inner` (whose high level only taps the system reward, and
    /// whose critic state is the paper's global state), read through `central`.
    pub fn new(inner: ReflectorEnv<SystemRewardTap>, central: CentralArgs) -> Self {
        let spec = inner.spec();
        Self {
            inner_obs: vec![0.0; spec.num_envs * spec.num_agents * spec.obs_dim],
            inner_states: vec![0.0; spec.num_envs * spec.state_dim],
            inner_step: VecStep::new(&spec),
            returns: vec![0.0; spec.num_envs],
            inner,
            central,
        }
    }

    /// Writes every environment's agent input from the inner flat global states and each
    /// environment's compatibility in `compat`.
    fn write_inputs(&self, global: &[f32], compat: &[CompatMatrix], out: &mut [f32]) {
        let scenario = self.inner.world().scenario();
        let (from, to) = (self.inner.spec().state_dim, self.central.input_dim(scenario));
        let envs = global.chunks_exact(from).zip(out.chunks_exact_mut(to)).zip(compat);
        for ((g, o), c) in envs {
            self.central.write_input(scenario, g, c, o);
        }
    }
}

impl VecEnv for CentralEnv {
    fn spec(&self) -> EnvSpec {
        let inner = self.inner.spec();
        let scenario = self.inner.world().scenario();
        let input = self.central.input_dim(scenario);
        EnvSpec {
            num_envs: inner.num_envs,
            num_agents: 1,
            obs_dim: input,
            action_dim: 3 * inner.num_agents,
            state_dim: input,
            action_bound: self.central.step_m(scenario),
        }
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32], states: &mut [f32]) {
        let mut global = core::mem::take(&mut self.inner_states);
        self.inner.reset(seed, &mut self.inner_obs, &mut global);
        self.write_inputs(&global, &self.inner.high_level.compat, states);
        self.inner_states = global;
        obs.copy_from_slice(states);
        self.returns.fill(0.0);
    }

    fn step(&mut self, actions: &[f32], out: &mut VecStep) {
        // `[N][1][3L]` is the inner `[N][L][3]`, segment by segment. An episode's last
        // state reads the compatibility from before the next episode's first allocation.
        let last_compat = self.inner.high_level.compat.clone();
        self.inner.step(actions, &mut self.inner_step);
        let step = &self.inner_step;
        let system = &self.inner.high_level.last;
        out.rewards.copy_from_slice(system);
        for (ret, r) in self.returns.iter_mut().zip(system) {
            *ret += f64::from(*r);
        }
        self.write_inputs(&step.states, &self.inner.high_level.compat, &mut out.states);
        self.write_inputs(&step.final_states, &last_compat, &mut out.final_states);
        out.obs.copy_from_slice(&out.states);
        out.terminated.copy_from_slice(&step.terminated);
        out.truncated.copy_from_slice(&step.truncated);
        out.episodes.clear();
        for e in &step.episodes {
            let episodic_return = core::mem::take(&mut self.returns[e.env]);
            out.episodes.push(EpisodeStats { episodic_return, ..*e });
        }
        self.inner_states.copy_from_slice(&self.inner_step.states);
    }

    /// The heuristic's move ([`heuristic_move`]) in every environment, bounded by the
    /// agent's step.
    fn demonstration(&self, actions: &mut [f32]) -> bool {
        let scenario = self.inner.world().scenario();
        let (state_dim, step) = (self.inner.spec().state_dim, self.central.step_m(scenario));
        let envs = self.inner_states.chunks_exact(state_dim).zip(&self.inner.high_level.compat);
        let moves = actions.chunks_exact_mut(3 * scenario.segment_count());
        for ((global, compat), out) in envs.zip(moves) {
            heuristic_move(scenario, global, compat, step, out);
        }
        true
    }
}

/// Trains from `learner.iteration` to the end of the run in checkpoint intervals
/// ([`ppo::train_in_intervals`]; the environment holds no randomness of its own to reseed).
pub fn train(
    args: &PpoArgs,
    env: &mut CentralEnv,
    learner: Learner<MlpCritic>,
    device: &Device,
    interval: u64,
    log: impl FnMut(&Metrics, &[EpisodeStats]),
    boundary: impl FnMut(&Learner<MlpCritic>, &CentralEnv),
) -> Learner<MlpCritic> {
    let episode = usize::from(env.inner.world().scenario().control.episode_ticks.max(1));
    ppo::train_in_intervals(
        args,
        env,
        learner,
        device,
        (interval, episode),
        |_, _| {},
        log,
        boundary,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::reflector::{EnvConfig, REWARD_CENTRE_DBM, REWARD_SCALE_DB, write_state};
    use crate::nets::tensor_to_vec;
    use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};
    use tessera_shared::compat::VisibilityMask;
    use tessera_shared::geometry::Vec3;
    use tessera_shared::obs::{GlobalState, OFFSET_BOUND};
    use tessera_shared::scenario::Preset;

    fn env(num_envs: usize) -> CentralEnv {
        env_with(num_envs, CentralArgs::default())
    }

    fn env_with(num_envs: usize, central: CentralArgs) -> CentralEnv {
        let s = Scenario::preset(Preset::Conference2Ue);
        let world =
            World::new(&s, TracerOptions::with_tile_model(TileModel::GeometricOptics)).unwrap();
        let cfg = EnvConfig {
            num_envs,
            reward_exponent: 2.0,
            loc_sigma_m: 0.0,
            low_level: Default::default(),
        };
        CentralEnv::new(ReflectorEnv::new(world, cfg, SystemRewardTap::default()), central)
    }

    #[test]
    fn the_relative_frame_reads_every_user_from_every_focal_point_in_steps() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let central = CentralArgs { central_frame: CentralFrame::Relative, central_step_m: 0.5 };
        assert_eq!(central.step_m(&s), 0.5);
        assert_eq!(CentralArgs::default().step_m(&s), s.control.max_focal_step_m);
        let n = &s.normalization;
        let segments = crate::envs::reflector::segments(&s);
        let centroids: Vec<Vec3> = segments.iter().map(|g| g.centroid).collect();
        let users = [Vec3::new(1.0, -6.0, 1.5), Vec3::new(-2.0, -5.0, 1.5)];
        let mut focal = vec![Vec3::new(0.0, -6.0, 1.5); 4];
        focal[3] = Vec3::new(-50.0, -5.0, 1.5);
        let state = GlobalState::encode(n, &users, &centroids, &focal);
        let mut global = vec![0.0; 6 * ENTITY_FEATURES];
        write_state(&state, &mut global);
        let mut input = vec![f32::NAN; central.input_dim(&s)];
        assert_eq!(input.len(), 4 * (3 * 2 + 6) + 3 * 2);
        let compat = CompatMatrix::compute(&s, &users, &VisibilityMask::all_visible());
        central.write_input(&s, &global, &compat, &mut input);
        // Segment 0: user 0 is 1 m away in x (2 steps), user 1 −2 m in x and 1 m in y.
        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-4);
        assert!(close(&input[0..6], &[2.0, 0.0, 0.0, -4.0, 2.0, 0.0]), "{:?}", &input[0..6]);
        assert_eq!(&input[6..9], &n.apply(&centroids[0]));
        assert_eq!(&input[9..12], &n.apply(&focal[0]));
        // A focal point beyond the room: the offsets saturate at the bound.
        assert_eq!(input[36], OFFSET_BOUND);
        // The users, normalized, close the input; every value is finite.
        assert_eq!(&input[48..51], &n.apply(&users[0]));
        assert!(input.iter().all(|v| v.is_finite()));
        // The paper's frame is the global state itself.
        let mut paper = vec![0.0; CentralArgs::default().input_dim(&s)];
        CentralArgs::default().write_input(&s, &global, &compat, &mut paper);
        assert_eq!(paper, global);
        // With the compatibility: C[k, l] follows each user's offset.
        let with_c = CentralArgs { central_frame: CentralFrame::RelativeCompat, ..central };
        let mut input = vec![f32::NAN; with_c.input_dim(&s)];
        assert_eq!(input.len(), 4 * (4 * 2 + 6) + 3 * 2);
        with_c.write_input(&s, &global, &compat, &mut input);
        assert!(close(&input[0..3], &[2.0, 0.0, 0.0]) && close(&input[4..7], &[-4.0, 2.0, 0.0]));
        assert_eq!([input[3], input[7]], [compat.values[0][0], compat.values[1][0]]);
        assert_eq!(input[14 + 3], compat.values[0][1], "segment 1's first user");
        assert!(compat.values[0][0] != compat.values[1][0], "the check tells users apart");
        // Sorted: user 1 (x = −2 m) comes before user 0 (x = 1 m), in the offsets and in
        // the user rows; the input is otherwise the relative one.
        let sorted = CentralArgs { central_frame: CentralFrame::RelativeSorted, ..central };
        let mut by_x = vec![f32::NAN; sorted.input_dim(&s)];
        sorted.write_input(&s, &global, &compat, &mut by_x);
        let mut plain = vec![f32::NAN; central.input_dim(&s)];
        central.write_input(&s, &global, &compat, &mut plain);
        assert_eq!((&by_x[0..3], &by_x[3..6]), (&plain[3..6], &plain[0..3]));
        assert_eq!(&by_x[6..12], &plain[6..12]);
        assert_eq!((&by_x[48..51], &by_x[51..54]), (&plain[51..54], &plain[48..51]));
    }

    #[test]
    fn the_expert_moves_each_focal_point_toward_its_greedy_user_within_the_step() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let segments = crate::envs::reflector::segments(&s);
        let centroids: Vec<Vec3> = segments.iter().map(|g| g.centroid).collect();
        let users = [Vec3::new(1.0, -6.0, 1.5), Vec3::new(-2.0, -4.0, 1.2)];
        let focal = vec![Vec3::new(0.5, -5.0, 1.5); 4];
        let mut global = vec![0.0; 6 * ENTITY_FEATURES];
        write_state(
            &GlobalState::encode(&s.normalization, &users, &centroids, &focal),
            &mut global,
        );
        let compat = CompatMatrix::compute(&s, &users, &VisibilityMask::all_visible());
        let b = compat.greedy_allocation();
        assert!(b[..4].contains(&0) && b[..4].contains(&1), "greedy serves both users");
        let mut moves = vec![f32::NAN; 12];
        heuristic_move(&s, &global, &compat, 1.0, &mut moves);
        for l in 0..4 {
            let to_user = users[usize::from(b[l])] - focal[l];
            for a in 0..3 {
                let want = to_user[a].clamp(-1.0, 1.0);
                assert!((moves[3 * l + a] - want).abs() < 1e-4, "segment {l} axis {a}");
            }
        }
        // A user 2.5 m away in x is reached at the bound, the others exactly.
        assert!(moves.iter().any(|m| (m.abs() - 1.0).abs() < 1e-6));
        // In the environment, the expert's move is the same rule on the current state.
        let central =
            CentralArgs { central_frame: CentralFrame::RelativeSorted, central_step_m: 1.5 };
        let mut env = env_with(2, central);
        let spec = env.spec();
        let (mut obs, mut states) = (vec![0.0; 2 * spec.obs_dim], vec![0.0; 2 * spec.state_dim]);
        env.reset(5, &mut obs, &mut states);
        let mut out = VecStep::new(&spec);
        let mut demo = vec![0.0; 24];
        let size = |d: &[f32]| d.iter().map(|m| m.abs()).sum::<f32>();
        assert!(env.demonstration(&mut demo));
        let first = size(&demo);
        for _ in 0..3 {
            assert!(env.demonstration(&mut demo));
            let scenario = env.inner.world().scenario().clone();
            let g = env.inner.spec().state_dim;
            for e in 0..2 {
                let mut want = vec![0.0; 12];
                let global = &env.inner_states[e * g..(e + 1) * g];
                heuristic_move(&scenario, global, &env.inner.high_level.compat[e], 1.5, &mut want);
                assert_eq!(&demo[e * 12..(e + 1) * 12], &want[..]);
            }
            assert!(demo.iter().all(|m| m.abs() <= 1.5) && demo.iter().any(|m| *m != 0.0));
            let actions = demo.clone();
            env.step(&actions, &mut out);
        }
        // Following the expert brings the focal points to the users: the moves shrink.
        assert!(env.demonstration(&mut demo));
        assert!(size(&demo) < 0.5 * first, "{first} → {demo:?}");
    }

    #[test]
    fn the_relative_central_env_acts_with_its_step_and_bootstraps_from_the_same_frame() {
        let central =
            CentralArgs { central_frame: CentralFrame::RelativeCompat, central_step_m: 1.5 };
        let mut env = env_with(1, central);
        let spec = env.spec();
        assert_eq!((spec.obs_dim, spec.state_dim, spec.action_bound), (62, 62, 1.5));
        let (mut obs, mut states) = (vec![0.0; 62], vec![0.0; 62]);
        env.reset(2, &mut obs, &mut states);
        assert_eq!(obs, states);
        let s = env.inner.world().scenario().clone();
        let frame = |global: &[f32], compat: &CompatMatrix| {
            let mut o = vec![0.0; 62];
            central.write_input(&s, global, compat, &mut o);
            o
        };
        let mut out = VecStep::new(&spec);
        let mut actions = vec![0.0; 12];
        actions[0] = 1.5;
        let mut before = env.inner.high_level.compat[0];
        for t in 0..100 {
            before = env.inner.high_level.compat[0];
            env.step(&actions, &mut out);
            let now = env.inner.high_level.compat[0];
            assert_eq!(out.obs, frame(&env.inner_step.states, &now), "tick {t}");
            assert_eq!(out.obs, out.states);
        }
        assert!(out.truncated[0]);
        // The bootstrap state of the ended episode is in the agent's frame too, with the
        // compatibility it was acting on, and is not the next episode's first state.
        assert_eq!(out.final_states, frame(&env.inner_step.final_states, &before));
        assert_ne!(before, env.inner.high_level.compat[0], "a new episode, new users");
        assert_ne!(out.final_states, out.states);
    }

    #[test]
    fn the_central_agent_sees_the_global_state_acts_on_every_segment_and_earns_the_system_reward() {
        let mut env = env(2);
        let spec = env.spec();
        assert_eq!((spec.num_agents, spec.obs_dim, spec.action_dim), (1, 6 * 8, 12));
        let mut obs = vec![0.0; 2 * spec.obs_dim];
        let mut states = vec![0.0; 2 * spec.state_dim];
        env.reset(5, &mut obs, &mut states);
        assert_eq!(obs, states);
        let focal = |states: &[f32], l: usize| states[(2 + l) * 8 + 5..(2 + l) * 8 + 8].to_vec();
        let before: Vec<Vec<f32>> = (0..4).map(|l| focal(&states, l)).collect();

        // Segment 2 moves +δmax in x, the others stay: only its focal row changes.
        let mut actions = vec![0.0; 2 * 12];
        actions[2 * 3] = spec.action_bound;
        let mut out = VecStep::new(&spec);
        env.step(&actions, &mut out);
        for l in 0..4 {
            let after = focal(&out.states[..spec.state_dim], l);
            assert_eq!(after != before[l], l == 2, "segment {l}: {before:?} → {after:?}");
        }
        assert_eq!(out.obs, out.states);
        // The reward is the system reward of that tick: mean over users of the plain RSSI.
        for (r, system) in out.rewards.iter().zip(&env.inner.high_level.last) {
            assert_eq!(r, system);
        }
    }

    #[test]
    fn episodes_report_the_sum_of_system_rewards() {
        let mut env = env(1);
        let spec = env.spec();
        let (mut obs, mut states) = (vec![0.0; spec.obs_dim], vec![0.0; spec.state_dim]);
        env.reset(1, &mut obs, &mut states);
        let mut out = VecStep::new(&spec);
        let mut sum = 0.0;
        for t in 0..100 {
            env.step(&[0.0; 12], &mut out);
            sum += f64::from(out.rewards[0]);
            assert_eq!(out.episodes.len(), usize::from(t == 99));
        }
        assert!((out.episodes[0].episodic_return - sum).abs() < 1e-9);
        assert!(out.truncated[0] && !out.terminated[0]);
        // Each reward is the plain RSSI of its tick (no path-loss compensation, whatever
        // n): de-normalized, their mean is the episode's mean RSSI over ticks and users,
        // which the environment records from the tracer's powers.
        let rssi_dbm = out.episodes[0].mean_rssi_dbm.expect("reflector episodes record RSSI");
        let from_rewards = sum / 100.0 * REWARD_SCALE_DB + REWARD_CENTRE_DBM;
        assert!((from_rewards - rssi_dbm).abs() < 1e-3, "{from_rewards} vs {rssi_dbm} dBm");
    }

    #[test]
    fn central_training_resumes_exactly_from_a_checkpoint() {
        let device = Device::flex().autodiff();
        let s = Scenario::preset(Preset::Conference2Ue);
        let start = learner(&s, &CentralArgs::default(), 32, 0.0, &device, 3);
        let args = |iterations: u64| PpoArgs {
            total_timesteps: 200 * iterations,
            num_envs: 2,
            num_steps: 100,
            num_minibatches: 2,
            update_epochs: 1,
            ..PpoArgs::default()
        };
        let run = |l: Learner<MlpCritic>, iterations: u64| {
            let mut returns = Vec::new();
            let l = train(
                &args(iterations),
                &mut env(2),
                l,
                &device,
                1,
                |m, _| returns.push(m.episodic_return.expect("an episode per iteration")),
                |_, _| {},
            );
            (l, returns)
        };
        let (full, full_returns) = run(start.clone(), 2);
        let (first, mut returns) = run(start.clone(), 1);
        let dir =
            std::env::temp_dir().join(format!("tessera-central-resume-{}", std::process::id()));
        crate::checkpoint::save(&first, &dir).expect("save");
        let loaded = crate::checkpoint::load(start, &dir).expect("load");
        let (resumed, rest) = run(loaded, 2);
        returns.extend(rest);
        assert_eq!(full_returns, returns);
        let probe = || Tensor::<2>::from_data([[0.1f32; 48]], &device);
        assert_eq!(
            tensor_to_vec(full.actors[0].mean(probe())),
            tensor_to_vec(resumed.actors[0].mean(probe()))
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
