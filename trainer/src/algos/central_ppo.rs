//! `no-allocator`: the paper's centralized baseline — one PPO agent that reads the whole
//! global state and moves all 3L focal coordinates at once for the system reward, with no
//! allocation and no per-segment decomposition.
//!
//! The world, the users, localization and the scoring are those of [`ReflectorEnv`];
//! [`CentralEnv`] only changes who acts and what is rewarded:
//!
//! - observation = the global state (`(K + L) · 8` values: every held user fix, every
//!   segment centroid and focal point, normalized), the same vector the critic reads;
//! - action = `[Δf_1 … Δf_L]` (3L values in `[−δmax, δmax]`), applied exactly as the
//!   segment agents' actions are;
//! - reward = the system reward, `mean_k (RSSI_k + 70 dBm) / 10 dB` — the paper's "average
//!   RSSI across all users".
//!
//! The actor is the focal-point actor widened to `state_dim → 256 → 256 → 3L`, the critic an
//! MLP on the same state; [`ppo::train_in_intervals`] trains them. This policy cannot go
//! into a flash image (the image holds one 9-input policy per segment); `eval` runs it with
//! [`CentralCommander`](crate::commander::CentralCommander).

use burn::prelude::*;

use super::ppo::{self, Learner, PpoArgs};
use crate::env::{AllocationRequest, HighLevel, ReflectorEnv};
use crate::envs::{EnvSpec, EpisodeStats, VecEnv, VecStep};
use crate::metrics::Metrics;
use crate::nets::actor::ActorConfig;
use crate::nets::critic::{MlpCritic, MlpCriticConfig};
use tessera_shared::Scenario;
use tessera_shared::obs::ENTITY_FEATURES;

/// The flat global-state width of `scenario`: `(K + L) · 8`.
pub fn state_dim(scenario: &Scenario) -> usize {
    (scenario.user_count() + scenario.segment_count()) * ENTITY_FEATURES
}

/// The central learner of `scenario`: one actor `state_dim → 256 → 256 → 3L` (initial
/// log-std `init_log_std`) and an MLP critic `critic_hidden` wide; initialised from
/// `device.seed(seed)`.
pub fn learner(
    scenario: &Scenario,
    critic_hidden: usize,
    init_log_std: f32,
    device: &Device,
    seed: u64,
) -> Learner<MlpCritic> {
    device.seed(seed);
    let actor = ActorConfig {
        obs_dim: state_dim(scenario),
        action_dim: 3 * scenario.segment_count(),
        init_log_std,
        ..ActorConfig::focal_point(scenario.control.max_focal_step_m)
    };
    let critic =
        MlpCriticConfig { state_dim: state_dim(scenario), hidden: critic_hidden, agents: 1 };
    Learner::new(vec![actor.init(device)], critic.init(device))
}

/// The inner environment's high level for the central agent: nobody allocates (every
/// segment is nominally user 0's, which only the unused segment observations read), and
/// the system reward of the last tick is kept for [`CentralEnv`].
#[derive(Clone, Debug, Default)]
pub struct SystemRewardTap {
    last: Vec<f32>,
}

impl HighLevel for SystemRewardTap {
    fn allocate(&mut self, requests: &[AllocationRequest], out: &mut [Vec<u8>]) {
        for (r, b) in requests.iter().zip(out) {
            *b = vec![0; r.state.segments];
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
    inner_obs: Vec<f32>,
    inner_step: VecStep,
    returns: Vec<f64>,
}

impl CentralEnv {
    /// The central view of `inner` (whose high level only taps the system reward).
    pub fn new(inner: ReflectorEnv<SystemRewardTap>) -> Self {
        let spec = inner.spec();
        Self {
            inner_obs: vec![0.0; spec.num_envs * spec.num_agents * spec.obs_dim],
            inner_step: VecStep::new(&spec),
            returns: vec![0.0; spec.num_envs],
            inner,
        }
    }
}

impl VecEnv for CentralEnv {
    fn spec(&self) -> EnvSpec {
        let inner = self.inner.spec();
        EnvSpec {
            num_envs: inner.num_envs,
            num_agents: 1,
            obs_dim: inner.state_dim,
            action_dim: 3 * inner.num_agents,
            state_dim: inner.state_dim,
            action_bound: inner.action_bound,
        }
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32], states: &mut [f32]) {
        self.inner.reset(seed, &mut self.inner_obs, states);
        obs.copy_from_slice(states);
        self.returns.fill(0.0);
    }

    fn step(&mut self, actions: &[f32], out: &mut VecStep) {
        // `[N][1][3L]` is the inner `[N][L][3]`, segment by segment.
        self.inner.step(actions, &mut self.inner_step);
        let step = &self.inner_step;
        let system = &self.inner.high_level.last;
        out.rewards.copy_from_slice(system);
        for (ret, r) in self.returns.iter_mut().zip(system) {
            *ret += f64::from(*r);
        }
        out.obs.copy_from_slice(&step.states);
        out.states.copy_from_slice(&step.states);
        out.terminated.copy_from_slice(&step.terminated);
        out.truncated.copy_from_slice(&step.truncated);
        out.final_states.copy_from_slice(&step.final_states);
        out.episodes.clear();
        for e in &step.episodes {
            let episodic_return = core::mem::take(&mut self.returns[e.env]);
            out.episodes.push(EpisodeStats { episodic_return, ..*e });
        }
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
    use crate::env::{EnvConfig, REWARD_CENTRE_DBM, REWARD_SCALE_DB};
    use crate::nets::tensor_to_vec;
    use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};
    use tessera_shared::scenario::Preset;

    fn env(num_envs: usize) -> CentralEnv {
        let s = Scenario::preset(Preset::Conference2Ue);
        let world =
            World::new(&s, TracerOptions::with_tile_model(TileModel::GeometricOptics)).unwrap();
        let cfg = EnvConfig {
            num_envs,
            reward_exponent: 2.0,
            loc_sigma_m: 0.0,
            low_level: Default::default(),
        };
        CentralEnv::new(ReflectorEnv::new(world, cfg, SystemRewardTap::default()))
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
        let start = learner(&s, 32, 0.0, &device, 3);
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
