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
//! The imitation warm start's expert ([`CentralExpert`]) is the heuristic's move, or
//! (beyond the paper) a fixed map from segments to the users listed by position, the best
//! of every map that serves all users on trial rollouts ([`CentralEnv::choose_slot_map`]).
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

/// The expert the central agent's imitation warm start pulls toward.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CentralExpert {
    /// The heuristic's move ([`heuristic_move`]): the compatibility-greedy allocation, then
    /// every focal point toward its user.
    #[default]
    Heuristic,
    /// Beyond the paper: segment l always follows the user in slot σ(l) of the users
    /// listed by position (x, then y: [`users_by_position`]), σ the best map that serves
    /// every user on trial rollouts ([`CentralEnv::choose_slot_map`]). In the
    /// `relative-sorted` frame this is one linear map of the input, which the actor can
    /// represent; the greedy allocation is not (it jumps between users as they move).
    SlotMap,
}

impl CentralExpert {
    /// The name on the command line and in `args.toml`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Heuristic => "heuristic",
            Self::SlotMap => "slot-map",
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
    /// The expert of the `no-allocator` imitation warm start (`--imitation-iterations`):
    /// the heuristic's move (`heuristic`), or every segment following a fixed slot of the
    /// users listed by position (`slot-map`, beyond the paper).
    #[arg(long, value_enum, default_value_t)]
    pub central_expert: CentralExpert,
    /// Hysteresis of the users' order by position (`relative-sorted`, `slot-map`), metres:
    /// once an episode has started, two users trade slots only when the one listed first
    /// stands more than this far east (x) of the other ([`UserOrder`]); 0 re-sorts every
    /// tick (beyond the paper either way).
    #[arg(long, default_value_t = 0.0)]
    pub central_sort_margin_m: f32,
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

    /// Brings `order` up to the flat global state `global` (laid out as for
    /// [`Self::write_input`]) with this run's margin ([`UserOrder::update`]).
    pub fn update_order(&self, scenario: &Scenario, global: &[f32], order: &mut UserOrder) {
        let k = scenario.user_count().min(MAX_USERS);
        let x_scale_m = scenario.normalization.scale[0];
        order.update(k, global, self.central_sort_margin_m, x_scale_m);
    }

    /// Writes the agent's input from the flat global state `global` (K user rows, then L
    /// segment rows, [`ENTITY_FEATURES`] each, as [`write_state`](crate::envs::reflector::write_state)
    /// lays them), the compatibility `compat` (read by `relative-compat` only) and the
    /// users' order (read by `relative-sorted` only; [`Self::update_order`] on `global`)
    /// into `out` (`input_dim` values). Offsets are recovered in metres from the
    /// normalization; every value is finite and bounded.
    pub fn write_input(
        &self,
        scenario: &Scenario,
        global: &[f32],
        compat: &CompatMatrix,
        order: &UserOrder,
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
        let placed = UserOrder::default();
        let order =
            if self.central_frame == CentralFrame::RelativeSorted { order } else { &placed };
        let order = &order.users()[..k];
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

/// The first `k` users of the flat global state `global` (laid out as for
/// [`CentralArgs::write_input`]) listed by position: by normalized x, then y. Entries from
/// `k` on are their own index.
pub fn users_by_position(k: usize, global: &[f32]) -> [usize; MAX_USERS] {
    let row = |i: usize| &global[i * ENTITY_FEATURES..(i + 1) * ENTITY_FEATURES];
    let mut order: [usize; MAX_USERS] = core::array::from_fn(|i| i);
    order[..k].sort_by(|&a, &b| row(a)[2..4].partial_cmp(&row(b)[2..4]).unwrap_or(Equal));
    order
}

/// The users of one environment listed by position, kept from tick to tick for the
/// `relative-sorted` frame and the slot-map expert: by x, then y ([`users_by_position`])
/// when an episode starts, and on every tick when there is no margin. With a margin
/// m > 0, two neighbours in the list trade places only when the first stands more than
/// m metres east (x) of the second, so users walking side by side do not swap slots
/// (and their segments) on every small step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UserOrder {
    users: [usize; MAX_USERS],
    started: bool,
}

impl Default for UserOrder {
    /// The users in the order they were placed, sorted afresh on the first update.
    fn default() -> Self {
        Self { users: core::array::from_fn(|i| i), started: false }
    }
}

impl UserOrder {
    /// The user in each slot; entries from the user count on are their own index.
    pub fn users(&self) -> &[usize; MAX_USERS] {
        &self.users
    }

    /// Forgets the order (an episode starts): the next update sorts afresh.
    pub fn restart(&mut self) {
        self.started = false;
    }

    /// Brings the order of the first `k` users up to the flat global state `global`
    /// (laid out as for [`CentralArgs::write_input`]; x normalized by `x_scale_m`
    /// metres) with hysteresis `margin_m` metres (see the type).
    pub fn update(&mut self, k: usize, global: &[f32], margin_m: f32, x_scale_m: f32) {
        if !self.started || margin_m <= 0.0 {
            self.users = users_by_position(k, global);
            self.started = true;
            return;
        }
        let x_m = |i: usize| global[i * ENTITY_FEATURES + 2] * x_scale_m;
        // Each swap removes one pair out of x order, so this ends within k(k−1)/2 swaps.
        let mut swapped = true;
        while swapped {
            swapped = false;
            for j in 1..k {
                if x_m(self.users[j - 1]) > x_m(self.users[j]) + margin_m {
                    self.users.swap(j - 1, j);
                    swapped = true;
                }
            }
        }
    }
}

/// Every focal point of the flat global state `global` toward a user's held fix, at most
/// `step_m` per axis: segment l toward user `user_of(l)`. Writes `[L][3]` metres into `out`.
fn move_toward(
    scenario: &Scenario,
    global: &[f32],
    step_m: f32,
    user_of: impl Fn(usize) -> usize,
    out: &mut [f32],
) {
    let k = scenario.user_count().min(MAX_USERS);
    let scale = scenario.normalization.scale;
    let row = |i: usize| &global[i * ENTITY_FEATURES..(i + 1) * ENTITY_FEATURES];
    for (l, mv) in out.chunks_exact_mut(3).enumerate() {
        let (user, seg) = (row(user_of(l).min(k - 1)), row(k + l));
        for (a, m) in mv.iter_mut().enumerate() {
            *m = ((user[2 + a] - seg[5 + a]) * scale[a]).clamp(-step_m, step_m);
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
    let b = compat.greedy_allocation();
    move_toward(scenario, global, step_m, |l| usize::from(b[l]), out);
}

/// The slot-map expert's move ([`CentralExpert::SlotMap`]): segment l's focal point
/// toward the user in slot `map[l]` of `order` (kept up to `global`), at most `step_m`
/// per axis. Writes `[L][3]` metres into `out`.
pub fn slot_move(
    scenario: &Scenario,
    global: &[f32],
    order: &UserOrder,
    map: &[u8],
    step_m: f32,
    out: &mut [f32],
) {
    move_toward(scenario, global, step_m, |l| order.users()[usize::from(map[l])], out);
}

/// Most slot maps [`slot_maps`] lists before it gives up (6 users on 6 segments: 720).
pub const MAX_SLOT_MAPS: usize = 720;

/// Every map σ from `segments` segments to `users` slots that serves `min(users,
/// segments)` distinct slots (with as many segments as users: the permutations), in
/// lexicographic order of (σ(L−1), …, σ(0)); `None` when there are more than
/// [`MAX_SLOT_MAPS`] (or no users).
pub fn slot_maps(users: usize, segments: usize) -> Option<Vec<Vec<u8>>> {
    if users == 0 {
        return None;
    }
    let served = users.min(segments);
    let total = u32::try_from(segments).ok().and_then(|l| users.checked_pow(l))?;
    let mut maps = Vec::new();
    for code in 0..total {
        let map: Vec<u8> =
            (0..segments).map(|i| ((code / users.pow(i as u32)) % users) as u8).collect();
        let distinct = (0..users as u8).filter(|j| map.contains(j)).count();
        if distinct == served {
            if maps.len() == MAX_SLOT_MAPS {
                return None;
            }
            maps.push(map);
        }
    }
    Some(maps)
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
    /// The slot-map expert's σ (empty until [`Self::choose_slot_map`]).
    slot_map: Vec<u8>,
    /// Each environment's users by position, up to its current state.
    orders: Vec<UserOrder>,
    /// Scratch for the orders of the states episodes ended in (no allocation per step).
    final_orders: Vec<UserOrder>,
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
            slot_map: Vec::new(),
            orders: vec![UserOrder::default(); spec.num_envs],
            final_orders: vec![UserOrder::default(); spec.num_envs],
            inner,
            central,
        }
    }

    /// The slot-map expert's σ: segment l follows slot `σ[l]` of the users listed by
    /// position (empty until [`Self::choose_slot_map`]).
    pub fn slot_map(&self) -> &[u8] {
        &self.slot_map
    }

    /// Chooses the slot-map expert's σ ([`CentralExpert::SlotMap`]): every map of
    /// [`slot_maps`] acts alone for `episodes` episodes in every environment from reset
    /// `seed`, and the one with the highest mean system reward is kept (the first on a
    /// tie). Returns it with its mean reward; the environment is left mid-episode, so
    /// reset it before training. Errors when the scenario has too many maps to try.
    pub fn choose_slot_map(
        &mut self,
        seed: u64,
        episodes: usize,
    ) -> anyhow::Result<(Vec<u8>, f64)> {
        let scenario = self.inner.world().scenario();
        let (k, l) = (scenario.user_count(), scenario.segment_count());
        let ticks = episodes * usize::from(scenario.control.episode_ticks.max(1));
        let Some(maps) = slot_maps(k, l) else {
            anyhow::bail!(
                "the slot-map expert tries every map of {l} segments to {k} users, more than \
                 {MAX_SLOT_MAPS} here: use --central-expert heuristic"
            );
        };
        let spec = self.spec();
        let mut obs = vec![0.0; spec.num_envs * spec.obs_dim];
        let mut states = vec![0.0; spec.num_envs * spec.state_dim];
        let mut actions = vec![0.0; spec.num_envs * spec.action_dim];
        let mut step = VecStep::new(&spec);
        let mut best: Option<(Vec<u8>, f64)> = None;
        for map in maps {
            self.slot_map = map;
            self.reset(seed, &mut obs, &mut states);
            let mut total = 0.0;
            for _ in 0..ticks {
                self.demonstration(&mut actions);
                self.step(&actions, &mut step);
                total += step.rewards.iter().map(|r| f64::from(*r)).sum::<f64>();
            }
            let mean = total / (ticks * spec.num_envs) as f64;
            if best.as_ref().is_none_or(|(_, b)| mean > *b) {
                best = Some((self.slot_map.clone(), mean));
            }
        }
        let best = best.expect("slot_maps lists at least one map");
        self.slot_map.clone_from(&best.0);
        Ok(best)
    }

    /// Writes every environment's agent input from the inner flat global states, each
    /// environment's compatibility in `compat` and its users' order in `orders`.
    fn write_inputs(
        &self,
        global: &[f32],
        compat: &[CompatMatrix],
        orders: &[UserOrder],
        out: &mut [f32],
    ) {
        let scenario = self.inner.world().scenario();
        let (from, to) = (self.inner.spec().state_dim, self.central.input_dim(scenario));
        let envs = global.chunks_exact(from).zip(out.chunks_exact_mut(to)).zip(compat);
        for (((g, o), c), order) in envs.zip(orders) {
            self.central.write_input(scenario, g, c, order, o);
        }
    }

    /// Brings each environment's order in `orders` up to its inner flat global state.
    fn update_orders(&self, global: &[f32], orders: &mut [UserOrder]) {
        let scenario = self.inner.world().scenario();
        let envs = global.chunks_exact(self.inner.spec().state_dim).zip(orders);
        for (g, order) in envs {
            self.central.update_order(scenario, g, order);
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
        let mut orders = core::mem::take(&mut self.orders);
        orders.iter_mut().for_each(UserOrder::restart);
        self.update_orders(&global, &mut orders);
        self.write_inputs(&global, &self.inner.high_level.compat, &orders, states);
        self.orders = orders;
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
        // An episode's last state is read in the order kept through it; the next episode's
        // first state starts a new order.
        let mut final_orders = core::mem::take(&mut self.final_orders);
        final_orders.clone_from(&self.orders);
        self.update_orders(&step.final_states, &mut final_orders);
        self.write_inputs(&step.final_states, &last_compat, &final_orders, &mut out.final_states);
        self.final_orders = final_orders;
        let mut orders = core::mem::take(&mut self.orders);
        for e in &step.episodes {
            orders[e.env].restart();
        }
        self.update_orders(&step.states, &mut orders);
        self.write_inputs(&step.states, &self.inner.high_level.compat, &orders, &mut out.states);
        self.orders = orders;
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

    /// The expert's move in every environment, bounded by the agent's step: the heuristic's
    /// ([`heuristic_move`]) or the slot map's ([`slot_move`]; none before
    /// [`CentralEnv::choose_slot_map`]).
    fn demonstration(&self, actions: &mut [f32]) -> bool {
        if self.central.central_expert == CentralExpert::SlotMap && self.slot_map.is_empty() {
            return false;
        }
        let scenario = self.inner.world().scenario();
        let (state_dim, step) = (self.inner.spec().state_dim, self.central.step_m(scenario));
        let envs = self.inner_states.chunks_exact(state_dim).zip(&self.inner.high_level.compat);
        let moves = actions.chunks_exact_mut(3 * scenario.segment_count());
        for (((global, compat), order), out) in envs.zip(&self.orders).zip(moves) {
            match self.central.central_expert {
                CentralExpert::Heuristic => heuristic_move(scenario, global, compat, step, out),
                CentralExpert::SlotMap => {
                    slot_move(scenario, global, order, &self.slot_map, step, out);
                }
            }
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
mod tests;
