//! Vectorised environments as the algorithms see them.
//!
//! A [`VecEnv`] is N environments × A agents stepped together: every agent has its own
//! observation and reward and a continuous action in `[-bound, bound]^action_dim`; every
//! environment has one global state for the centralized critic. One agent is plain PPO
//! (Pendulum, [`pendulum`]); L agents with per-segment rewards is MAPPO on the reflector
//! world ([`reflector`], over the firmware-sim world and the controller's state machine).
//! There the high-level allocation, decided every T ticks, is part of the environment step
//! from the low-level agents' point of view.
//!
//! Buffers are flat, row-major, and owned by the caller, so a step allocates nothing.
//! Finished environments reset themselves inside [`VecEnv::step`].

pub mod pendulum;
pub mod reflector;

/// The sizes of a [`VecEnv`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvSpec {
    /// N: environments stepped together.
    pub num_envs: usize,
    /// A: agents per environment.
    pub num_agents: usize,
    /// Observation width per agent.
    pub obs_dim: usize,
    /// Action width per agent.
    pub action_dim: usize,
    /// Global-state width per environment (the critic's input).
    pub state_dim: usize,
    /// Every action component lies in `[-action_bound, action_bound]`.
    pub action_bound: f32,
}

/// What one step of all environments produced.
#[derive(Clone, Debug, PartialEq)]
pub struct VecStep {
    /// Next observations `[N][A][obs_dim]`; for an environment that finished this step,
    /// the first observation of its next episode.
    pub obs: Vec<f32>,
    /// Next global states `[N][state_dim]`, same convention.
    pub states: Vec<f32>,
    /// Rewards of this step `[N][A]`.
    pub rewards: Vec<f32>,
    /// `[N]`: the episode reached a terminal state (nothing to bootstrap from).
    pub terminated: Vec<bool>,
    /// `[N]`: the episode was cut by its time limit (bootstrap from `final_states`).
    pub truncated: Vec<bool>,
    /// `[N][state_dim]`: the global state a truncated episode ended in (other rows are
    /// left as they were).
    pub final_states: Vec<f32>,
    /// Episodes that finished this step.
    pub episodes: Vec<EpisodeStats>,
}

impl VecStep {
    /// Buffers sized for `spec`.
    pub fn new(spec: &EnvSpec) -> Self {
        let n = spec.num_envs;
        Self {
            obs: vec![0.0; n * spec.num_agents * spec.obs_dim],
            states: vec![0.0; n * spec.state_dim],
            rewards: vec![0.0; n * spec.num_agents],
            terminated: vec![false; n],
            truncated: vec![false; n],
            final_states: vec![0.0; n * spec.state_dim],
            episodes: Vec::with_capacity(n),
        }
    }
}

/// Summary of one finished episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeStats {
    /// Which environment.
    pub env: usize,
    /// Undiscounted sum over steps of the agents' mean reward.
    pub episodic_return: f64,
    /// Steps in the episode.
    pub length: usize,
    /// Mean RSSI over the episode's ticks and users (reflector world only), dBm.
    pub mean_rssi_dbm: Option<f64>,
}

/// N environments × A agents stepped together.
pub trait VecEnv {
    /// The sizes.
    fn spec(&self) -> EnvSpec;

    /// Starts every environment from `seed`; writes observations `[N][A][obs_dim]` and
    /// global states `[N][state_dim]`.
    fn reset(&mut self, seed: u64, obs: &mut [f32], states: &mut [f32]);

    /// Applies `actions` `[N][A][action_dim]` (each component within the bound) and
    /// advances every environment one step, writing into `out`.
    fn step(&mut self, actions: &[f32], out: &mut VecStep);

    /// Writes an expert's actions `[N][A][action_dim]` for the current observations into
    /// `actions` and returns `true`, or returns `false` when the environment has no expert
    /// (the default). PPO's imitation warm start ([`PpoArgs::imitation_iterations`]) reads it.
    ///
    /// [`PpoArgs::imitation_iterations`]: crate::algos::ppo::PpoArgs::imitation_iterations
    fn demonstration(&self, _actions: &mut [f32]) -> bool {
        false
    }
}
