//! Gymnasium's `Pendulum-v1`, to check the PPO code independently of our physics.
//!
//! Dynamics and reward as in Gymnasium (`gymnasium/envs/classic_control/pendulum.py`):
//! g = 10, m = 1, l = 1, dt = 0.05, |θ̇| ≤ 8, |u| ≤ 2;
//! `reward = −(norm(θ)² + 0.1 θ̇² + 0.001 u²)` from the state *before* the step;
//! `θ̇' = clip(θ̇ + (3g/(2l) sin θ + 3/(m l²) u) dt, ±8)`, `θ' = θ + θ̇' dt`;
//! observation `[cos θ, sin θ, θ̇]`; start θ ~ U[−π, π], θ̇ ~ U[−1, 1]; 200-step episodes
//! (a time limit, so a truncation, never a terminal state).

use core::f64::consts::PI;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::{EnvSpec, EpisodeStats, VecEnv, VecStep};

/// Gravity, m/s².
pub const GRAVITY: f64 = 10.0;
/// Pendulum mass, kg.
pub const MASS: f64 = 1.0;
/// Pendulum length, m.
pub const LENGTH: f64 = 1.0;
/// Time step, s.
pub const DT: f64 = 0.05;
/// Largest angular speed, rad/s.
pub const MAX_SPEED: f64 = 8.0;
/// Largest torque, N·m.
pub const MAX_TORQUE: f64 = 2.0;
/// Episode length (Gymnasium's `TimeLimit`).
pub const EPISODE_STEPS: usize = 200;
/// Observation width `[cos θ, sin θ, θ̇]`.
pub const OBS_DIM: usize = 3;

/// One pendulum: angle θ (rad, 0 = upright) and angular speed θ̇ (rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pendulum {
    /// θ, not wrapped.
    pub theta: f64,
    /// θ̇.
    pub theta_dot: f64,
}

/// `((x + π) mod 2π) − π` with a non-negative modulus, as Gymnasium's `angle_normalize`.
pub fn angle_normalize(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Pendulum {
    /// A random start: θ ~ U[−π, π], θ̇ ~ U[−1, 1].
    pub fn random(rng: &mut StdRng) -> Self {
        Self { theta: rng.random_range(-PI..=PI), theta_dot: rng.random_range(-1.0..=1.0) }
    }

    /// `[cos θ, sin θ, θ̇]`.
    pub fn observation(&self) -> [f32; OBS_DIM] {
        [self.theta.cos() as f32, self.theta.sin() as f32, self.theta_dot as f32]
    }

    /// Applies torque `u` (clipped to ±2) for one time step; returns the reward.
    pub fn step(&mut self, u: f64) -> f64 {
        let u = u.clamp(-MAX_TORQUE, MAX_TORQUE);
        let cost =
            angle_normalize(self.theta).powi(2) + 0.1 * self.theta_dot.powi(2) + 0.001 * u * u;
        let accel =
            3.0 * GRAVITY / (2.0 * LENGTH) * self.theta.sin() + 3.0 / (MASS * LENGTH * LENGTH) * u;
        self.theta_dot = (self.theta_dot + accel * DT).clamp(-MAX_SPEED, MAX_SPEED);
        self.theta += self.theta_dot * DT;
        -cost
    }
}

/// N independent pendulums; one agent each, whose global state is its observation.
#[derive(Debug)]
pub struct PendulumVec {
    envs: Vec<Pendulum>,
    steps: Vec<usize>,
    returns: Vec<f64>,
    rng: StdRng,
}

impl PendulumVec {
    /// `num_envs` pendulums (positions drawn at [`VecEnv::reset`]).
    pub fn new(num_envs: usize) -> Self {
        Self {
            envs: vec![Pendulum { theta: 0.0, theta_dot: 0.0 }; num_envs],
            steps: vec![0; num_envs],
            returns: vec![0.0; num_envs],
            rng: StdRng::seed_from_u64(0),
        }
    }
}

impl VecEnv for PendulumVec {
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            num_envs: self.envs.len(),
            num_agents: 1,
            obs_dim: OBS_DIM,
            action_dim: 1,
            state_dim: OBS_DIM,
            action_bound: MAX_TORQUE as f32,
        }
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32], states: &mut [f32]) {
        self.rng = StdRng::seed_from_u64(seed);
        for (i, env) in self.envs.iter_mut().enumerate() {
            *env = Pendulum::random(&mut self.rng);
            obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&env.observation());
            states[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&env.observation());
        }
        self.steps.fill(0);
        self.returns.fill(0.0);
    }

    fn step(&mut self, actions: &[f32], out: &mut VecStep) {
        out.episodes.clear();
        for (i, env) in self.envs.iter_mut().enumerate() {
            let reward = env.step(actions[i].into());
            self.steps[i] += 1;
            self.returns[i] += reward;
            out.rewards[i] = reward as f32;
            out.terminated[i] = false;
            out.truncated[i] = self.steps[i] == EPISODE_STEPS;
            let rows = i * OBS_DIM..(i + 1) * OBS_DIM;
            if out.truncated[i] {
                out.final_states[rows.clone()].copy_from_slice(&env.observation());
                out.episodes.push(EpisodeStats {
                    env: i,
                    episodic_return: self.returns[i],
                    length: self.steps[i],
                    mean_rssi_dbm: None,
                });
                *env = Pendulum::random(&mut self.rng);
                self.steps[i] = 0;
                self.returns[i] = 0.0;
            }
            out.obs[rows.clone()].copy_from_slice(&env.observation());
            out.states[rows].copy_from_slice(&env.observation());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_step_by_hand() {
        // θ = 1, θ̇ = .5, u = 1.5:
        //   cost = 1 + .1·.25 + .001·2.25 = 1.02725
        //   θ̇' = .5 + (15 sin 1 + 3·1.5)·.05 = .5 + (12.622064772 + 4.5)·.05 = 1.356103239
        //   θ' = 1 + 1.356103239·.05 = 1.067805162
        let mut p = Pendulum { theta: 1.0, theta_dot: 0.5 };
        let r = p.step(1.5);
        assert!((r + 1.02725).abs() < 1e-12, "{r}");
        assert!((p.theta_dot - 1.356_103_239).abs() < 1e-9, "{}", p.theta_dot);
        assert!((p.theta - 1.067_805_162).abs() < 1e-9, "{}", p.theta);
        let o = p.observation();
        assert!((f64::from(o[0]) - 1.067_805_162f64.cos()).abs() < 1e-7);
        assert!((f64::from(o[1]) - 1.067_805_162f64.sin()).abs() < 1e-7);
    }

    #[test]
    fn torque_and_speed_are_clipped_and_the_angle_wrapped_in_the_cost() {
        // θ = π/2 + 2π (normalizes to π/2), θ̇ = 7.9, u = 5 → 2:
        //   cost = (π/2)² + .1·62.41 + .001·4 = 2.467401100 + 6.241 + .004 = 8.712401100
        //   θ̇' = 7.9 + (15·1 + 6)·.05 = 8.95 → 8;  θ' = θ + .4
        let theta = PI / 2.0 + 2.0 * PI;
        let mut p = Pendulum { theta, theta_dot: 7.9 };
        let r = p.step(5.0);
        assert!((r + 8.712_401_100).abs() < 1e-8, "{r}");
        assert_eq!(p.theta_dot, 8.0);
        assert!((p.theta - (theta + 0.4)).abs() < 1e-12);
        assert!(
            (angle_normalize(-PI) + PI).abs() < 1e-12
                && (angle_normalize(3.0 * PI) + PI).abs() < 1e-12
        );
    }

    #[test]
    fn episodes_truncate_after_200_steps_and_restart() {
        let mut env = PendulumVec::new(2);
        let spec = env.spec();
        let mut out = VecStep::new(&spec);
        let (mut obs, mut states) = (vec![0.0; 6], vec![0.0; 6]);
        env.reset(7, &mut obs, &mut states);
        assert!(
            obs.chunks(3)
                .all(|o| (o[0] * o[0] + o[1] * o[1] - 1.0).abs() < 1e-6 && o[2].abs() <= 1.0)
        );
        let mut total = 0.0;
        for t in 1..=EPISODE_STEPS {
            env.step(&[0.0, 2.0], &mut out);
            total += f64::from(out.rewards[0]);
            assert_eq!(out.truncated, vec![t == EPISODE_STEPS; 2]);
            assert!(!out.terminated[0] && out.rewards.iter().all(|&r| r <= 0.0));
        }
        assert_eq!(out.episodes.len(), 2);
        assert_eq!(out.episodes[0].length, EPISODE_STEPS);
        assert!((out.episodes[0].episodic_return - total).abs() < 1e-3);
        // After the restart the speed is a fresh start's, |θ̇| ≤ 1.
        assert!(out.obs[2].abs() <= 1.0 && out.obs[5].abs() <= 1.0);
    }
}
