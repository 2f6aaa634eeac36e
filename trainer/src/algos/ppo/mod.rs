//! PPO for continuous actions, CleanRL's `ppo_continuous_action.py` in Rust — and MAPPO.
//!
//! The environment is a [`VecEnv`] of N environments × A agents. Every agent has its own
//! [`Actor`] (a tanh-squashed Gaussian over its local observation) and its own Adam; one
//! [`Critic`] reads the global state and gives every agent its value. With A = 1 this is
//! PPO; with the L reflector segments it is MAPPO with centralized training and
//! decentralized execution: the same clipped update applied per agent, advantages from the
//! centralized critic.
//!
//! Read [`train`] top to bottom: it is the algorithm, in execution order; a gradient step is
//! [`critic_step`] and [`actors_step`], run at once on two threads (their losses share no
//! parameter, so this is the arithmetic of one backward pass of their sum, bit for bit).

use std::time::Instant;

use burn::optim::ModuleOptimizer;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand::RngExt;
use rand::seq::SliceRandom;
use rand_distr::StandardNormal;

use super::common::{
    clip_grad_norm, clipped_policy_loss, explained_variance, gae, normalize_advantages, scalar,
    value_loss,
};
use crate::envs::{EpisodeStats, VecEnv, VecStep};
use crate::metrics::Metrics;
use crate::nets::actor::Actor;
use crate::nets::critic::Critic;
use crate::nets::fused::actor::FusedActor;
use crate::nets::tensor_to_vec;
use crate::seeds;
use fused_actors::FusedActorsLearner;
use fused_critic::FusedCriticLearner;

/// PPO's hyper-parameters; defaults are the paper's (`DESIGN.md` §5).
#[derive(clap::Args, Clone, Debug, PartialEq, serde::Serialize)]
pub struct PpoArgs {
    // Run.
    /// Seed of the environments, the policy noise and the minibatch order (the caller seeds
    /// the network initialisation with `device.seed(seed)`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    // Algorithm.
    /// Environment steps to train for, counted as steps × environments (3,200 episodes of
    /// 100 ticks by default).
    #[serde(skip)]
    #[arg(long, default_value_t = 320_000)]
    pub total_timesteps: u64,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 2e-4)]
    pub learning_rate: f64,
    /// Environments stepped together (N).
    #[arg(long, default_value_t = 8)]
    pub num_envs: usize,
    /// Steps per environment in each rollout (frames per batch).
    #[arg(long, default_value_t = 200)]
    pub num_steps: usize,
    /// Anneal the learning rate linearly to 0 over the run.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub anneal_lr: bool,
    /// Discount γ.
    #[arg(long, default_value_t = 0.985)]
    pub gamma: f32,
    /// GAE λ.
    #[arg(long, default_value_t = 0.9)]
    pub gae_lambda: f32,
    /// Minibatches per epoch.
    #[arg(long, default_value_t = 1)]
    pub num_minibatches: usize,
    /// Passes over each batch.
    #[arg(long, default_value_t = 40)]
    pub update_epochs: usize,
    /// Normalize advantages per minibatch (and per agent).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub norm_adv: bool,
    /// Surrogate clipping ε.
    #[arg(long, default_value_t = 0.2)]
    pub clip_coef: f32,
    /// Clip the value loss around the rollout's values with the same ε.
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub clip_vloss: bool,
    /// Entropy bonus coefficient.
    #[arg(long, default_value_t = 1e-4)]
    pub ent_coef: f32,
    /// Value loss coefficient.
    #[arg(long, default_value_t = 1.0)]
    pub vf_coef: f32,
    /// Largest global gradient norm of each network's update.
    #[arg(long, default_value_t = 0.5)]
    pub max_grad_norm: f32,
    /// Stop an iteration's epochs early once the approximate KL exceeds this.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_kl: Option<f32>,
    /// Factor applied to every reward before learning (episodic returns are logged raw).
    #[arg(long, default_value_t = 1.0)]
    pub reward_scale: f32,
    /// Step the actors and the centralized entity critic with the fused f32 update
    /// (`nets::fused`: the same losses, clipping and Adam written out over reused buffers,
    /// burn's arithmetic to rounding) instead of burn's autodiff; the Adam moments go in the
    /// checkpoint as `actor_{a}.adam.bin` and `critic.adam.bin`. Needs the entity critic
    /// (not `no-allocator`).
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub fused_update: bool,

    // Warm start (beyond the paper; off by default).
    /// Iterations at the start of the run in which each actor's loss also pulls its mean
    /// toward the environment's demonstration (DAgger: the actor's own states, the
    /// expert's labels; squared error of the action in units of the bound), with a weight
    /// falling linearly from `imitation_coef` to 0. 0 is the paper (no warm start). Only
    /// environments with an expert support it (the segment agents: the heuristic's aim;
    /// `no-allocator`: the heuristic's move or a slot map). More iterations than the run
    /// has keep a pull on the actors to its end.
    #[arg(long, default_value_t = 0)]
    pub imitation_iterations: u64,
    /// Weight of the imitation loss in the first iteration.
    #[arg(long, default_value_t = 1.0)]
    pub imitation_coef: f32,
}

impl Default for PpoArgs {
    fn default() -> Self {
        <Self as clap::FromArgMatches>::from_arg_matches(
            &<Self as clap::Args>::augment_args(clap::Command::new("ppo"))
                .get_matches_from(["ppo"]),
        )
        .expect("defaults parse")
    }
}

impl PpoArgs {
    /// Samples per rollout: `num_envs · num_steps` (per agent).
    pub fn batch_size(&self) -> usize {
        self.num_envs * self.num_steps
    }

    /// `num_envs · num_steps`, saturating instead of overflowing (for range checks).
    pub fn batch_size_checked(&self) -> usize {
        self.num_envs.saturating_mul(self.num_steps)
    }

    /// Samples per gradient step.
    pub fn minibatch_size(&self) -> usize {
        self.batch_size() / self.num_minibatches
    }

    /// Rollout + update iterations in the run.
    pub fn num_iterations(&self) -> u64 {
        self.total_timesteps / self.batch_size() as u64
    }

    /// The imitation loss's weight in 1-based `iteration`: `imitation_coef` falling
    /// linearly to 0 over `imitation_iterations`, then 0.
    pub fn imitation_weight(&self, iteration: u64) -> f32 {
        if iteration == 0 || iteration > self.imitation_iterations {
            return 0.0;
        }
        let left = (self.imitation_iterations - (iteration - 1)) as f32;
        self.imitation_coef * left / self.imitation_iterations as f32
    }
}

/// Everything training changes: the networks, their optimizers and the progress counters
/// (what a checkpoint stores).
#[derive(Clone)]
pub struct Learner<C> {
    /// One actor per agent.
    pub actors: Vec<Actor>,
    /// The critic on the global state.
    pub critic: C,
    /// One Adam per actor.
    pub actor_optimizers: Vec<ModuleOptimizer>,
    /// The critic's Adam (unused while the fused update steps the critic).
    pub critic_optimizer: ModuleOptimizer,
    /// The fused update's copy of the critic and its Adam, once `--fused-update` has
    /// stepped it (the critic above is kept equal to it after every update).
    pub fused_critic: Option<FusedCriticLearner>,
    /// The fused update's copy of the actors and their Adams, likewise.
    pub fused_actors: Option<FusedActorsLearner>,
    /// Iterations completed.
    pub iteration: u64,
    /// Environment steps taken.
    pub global_step: u64,
}

impl<C: Critic> Learner<C> {
    /// Fresh optimizers (Adam, ε = 1e-5) for fresh networks.
    pub fn new(actors: Vec<Actor>, critic: C) -> Self {
        let adam = || AdamConfig::new().with_epsilon(1e-5).init();
        Self {
            actor_optimizers: actors.iter().map(|_| adam()).collect(),
            actors,
            critic,
            critic_optimizer: adam(),
            fused_critic: None,
            fused_actors: None,
            iteration: 0,
            global_step: 0,
        }
    }
}

/// Rows `[rows][agents][width]` of one agent, gathered for the sample indices `rows`.
fn agent_rows(
    buf: &[f32],
    rows: impl Iterator<Item = usize>,
    agents: usize,
    agent: usize,
    width: usize,
) -> Vec<f32> {
    rows.flat_map(|r| {
        let start = (r * agents + agent) * width;
        buf[start..start + width].iter().copied()
    })
    .collect()
}

fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

fn tensor1(data: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = data.len();
    Tensor::from_data(TensorData::new(data, [n]), device)
}

/// Trains `learner` on `env` from its current iteration up to `args.num_iterations()`,
/// calling `log` after every iteration with its metrics and the episodes that finished.
/// `device` is the autodiff device the networks live on; every update runs on the calling
/// thread. The environments are reset from `seed ^ iteration` when the call starts; the
/// policy noise and minibatch order are seeded per iteration.
///
/// # Panics
/// If the environment's sizes disagree with `args` or the learner (number of envs, agents),
/// or `args` asks for imitation from an environment without an expert.
pub fn train<E: VecEnv, C: Critic>(
    args: &PpoArgs,
    env: &mut E,
    learner: Learner<C>,
    device: &Device,
    log: impl FnMut(&Metrics, &[EpisodeStats]),
) -> Learner<C> {
    train_until(args, env, learner, device, args.num_iterations(), log)
}

/// [`train`] that stops after iteration `stop` (at most `args.num_iterations()`), so a run
/// can be cut into checkpoint intervals; the learning-rate schedule still spans the run.
pub fn train_until<E: VecEnv, C: Critic>(
    args: &PpoArgs,
    env: &mut E,
    mut learner: Learner<C>,
    device: &Device,
    stop: u64,
    mut log: impl FnMut(&Metrics, &[EpisodeStats]),
) -> Learner<C> {
    // TRY NOT TO MODIFY: sizes, buffers, seeding.
    let spec = env.spec();
    assert_eq!(spec.num_envs, args.num_envs, "env and args disagree on num_envs");
    assert_eq!(spec.num_agents, learner.actors.len(), "one actor per agent");
    assert!(args.num_minibatches > 0 && args.minibatch_size() > 0, "empty minibatches");
    let (n, agents, obs_dim, act_dim, state_dim) =
        (spec.num_envs, spec.num_agents, spec.obs_dim, spec.action_dim, spec.state_dim);
    let (steps, batch) = (args.num_steps, args.batch_size());
    let infer = device.clone().without_autodiff();

    let mut obs = vec![0.0f32; steps * n * agents * obs_dim];
    let mut states = vec![0.0f32; steps * n * state_dim];
    let mut pre_tanh = vec![0.0f32; steps * n * agents * act_dim];
    let mut logprobs = vec![0.0f32; steps * n * agents];
    let mut rewards = vec![0.0f32; steps * n * agents];
    let mut ends = vec![false; steps * n * agents];
    let mut values = vec![0.0f32; steps * n * agents];
    let mut actions = vec![0.0f32; n * agents * act_dim];
    let imitating = args.imitation_iterations > learner.iteration;
    // The expert's actions in units of the bound, `[steps][N][A][act_dim]`.
    let mut demo_u = vec![0.0f32; if imitating { steps * n * agents * act_dim } else { 0 }];
    let mut out = VecStep::new(&spec);

    let mut next_obs = vec![0.0f32; n * agents * obs_dim];
    let mut next_states = vec![0.0f32; n * state_dim];
    env.reset(args.seed ^ learner.iteration, &mut next_obs, &mut next_states);
    let start = Instant::now();
    let start_step = learner.global_step;

    while learner.iteration < stop.min(args.num_iterations()) {
        learner.iteration += 1;
        let mut rng = seeds::iteration_rng(args.seed, learner.iteration);
        let lr = if args.anneal_lr {
            let frac = 1.0 - (learner.iteration - 1) as f64 / args.num_iterations() as f64;
            frac * args.learning_rate
        } else {
            args.learning_rate
        };

        // ALGO LOGIC: rollout with the current policies (no autodiff).
        let rollout_start = Instant::now();
        let actors: Vec<Actor> = learner.actors.iter().map(|a| a.valid()).collect();
        let critic = learner.critic.valid();
        let mut finished = Vec::new();
        for t in 0..steps {
            obs[t * n * agents * obs_dim..(t + 1) * n * agents * obs_dim]
                .copy_from_slice(&next_obs);
            states[t * n * state_dim..(t + 1) * n * state_dim].copy_from_slice(&next_states);
            for (a, actor) in actors.iter().enumerate() {
                let obs_a =
                    tensor2(agent_rows(&next_obs, 0..n, agents, a, obs_dim), n, obs_dim, &infer);
                let noise: Vec<f32> =
                    (0..n * act_dim).map(|_| rng.sample(StandardNormal)).collect();
                let sample = actor.sample(obs_a, tensor2(noise, n, act_dim, &infer));
                let (u, act, lp) = (
                    tensor_to_vec(sample.pre_tanh),
                    tensor_to_vec(sample.action),
                    tensor_to_vec(sample.log_prob),
                );
                for e in 0..n {
                    let col = e * agents + a;
                    let dst = (t * n * agents + col) * act_dim;
                    pre_tanh[dst..dst + act_dim]
                        .copy_from_slice(&u[e * act_dim..(e + 1) * act_dim]);
                    actions[col * act_dim..(col + 1) * act_dim]
                        .copy_from_slice(&act[e * act_dim..(e + 1) * act_dim]);
                    logprobs[t * n * agents + col] = lp[e];
                }
            }
            let v =
                tensor_to_vec(critic.values(tensor2(next_states.clone(), n, state_dim, &infer)));
            values[t * n * agents..(t + 1) * n * agents].copy_from_slice(&v);
            if args.imitation_weight(learner.iteration) > 0.0 {
                let demo = &mut demo_u[t * n * agents * act_dim..(t + 1) * n * agents * act_dim];
                assert!(env.demonstration(demo), "imitation needs an environment with an expert");
                for u in demo.iter_mut() {
                    *u = (*u / spec.action_bound).clamp(-1.0, 1.0);
                }
            }

            env.step(&actions, &mut out);
            learner.global_step += n as u64;
            // A time limit is not a terminal state: bootstrap from where the episode stopped.
            let final_values = out.truncated.iter().any(|&x| x).then(|| {
                tensor_to_vec(critic.values(tensor2(
                    out.final_states.clone(),
                    n,
                    state_dim,
                    &infer,
                )))
            });
            for e in 0..n {
                for a in 0..agents {
                    let col = e * agents + a;
                    let mut r = out.rewards[col] * args.reward_scale;
                    if let (true, Some(fv)) = (out.truncated[e], &final_values) {
                        r += args.gamma * fv[col];
                    }
                    rewards[t * n * agents + col] = r;
                    ends[t * n * agents + col] = out.terminated[e] || out.truncated[e];
                }
            }
            next_obs.copy_from_slice(&out.obs);
            next_states.copy_from_slice(&out.states);
            finished.extend_from_slice(&out.episodes);
        }

        let rollout_s = rollout_start.elapsed().as_secs_f64();

        // ALGO LOGIC: advantages and value targets.
        let update_start = Instant::now();
        let last_values =
            tensor_to_vec(critic.values(tensor2(next_states.clone(), n, state_dim, &infer)));
        let advantages = gae(&rewards, &values, &ends, &last_values, args.gamma, args.gae_lambda);
        let returns: Vec<f32> = advantages.iter().zip(&values).map(|(a, v)| a + v).collect();

        // ALGO LOGIC: optimize every actor and the critic on the flattened batch
        // (sample i = step · N + env; its agent-a entries sit at column i · A + a).
        let imitation = args.imitation_weight(learner.iteration);
        let mut b_inds: Vec<usize> = (0..batch).collect();
        let (mut policy_loss, mut v_loss, mut entropy, mut approx_kl) = (0.0, 0.0, 0.0, 0.0);
        let mut clipfracs = Vec::new();
        let rollout = Rollout {
            obs: &obs,
            states: &states,
            pre_tanh: &pre_tanh,
            logprobs: &logprobs,
            values: &values,
            advantages: &advantages,
            returns: &returns,
            demo_u: &demo_u,
        };
        let sizes = (agents, obs_dim, act_dim, state_dim);
        if args.fused_update && learner.fused_critic.is_none() {
            let fused = learner.critic.to_fused().expect("--fused-update needs the entity critic");
            learner.fused_critic = Some(FusedCriticLearner::new(fused));
        }
        if args.fused_update && learner.fused_actors.is_none() {
            let fused = learner.actors.iter().map(FusedActor::from_burn).collect();
            learner.fused_actors = Some(FusedActorsLearner::new(fused));
        }
        'epochs: for _epoch in 0..args.update_epochs {
            b_inds.shuffle(&mut rng);
            for mb_inds in b_inds.chunks(args.minibatch_size()) {
                // The critic's and the actors' losses share no parameter, so their graphs
                // are independent: the critic steps on a second thread while the actors
                // step on this one (the same arithmetic as one backward of their sum).
                let (critic, critic_optimizer, fused) =
                    (&mut learner.critic, &mut learner.critic_optimizer, &mut learner.fused_critic);
                let (actors, actor_optimizers, fused_actors) =
                    (&mut learner.actors, &mut learner.actor_optimizers, &mut learner.fused_actors);
                let (critic_loss, actor_stats) = std::thread::scope(|scope| {
                    let critic_step = scope.spawn(|| match fused {
                        Some(fused) => fused.step(args, &rollout, mb_inds, sizes, lr),
                        None => critic_step(
                            args,
                            critic,
                            critic_optimizer,
                            &rollout,
                            mb_inds,
                            sizes,
                            lr,
                            device,
                        ),
                    });
                    let actor_stats = match fused_actors {
                        Some(fused) => fused.step(args, &rollout, mb_inds, sizes, (lr, imitation)),
                        None => actors_step(
                            args,
                            (actors, actor_optimizers),
                            &rollout,
                            mb_inds,
                            sizes,
                            (lr, imitation),
                            device,
                        ),
                    };
                    (critic_step.join().expect("the critic's step does not panic"), actor_stats)
                });
                let per_agent = agents as f32;
                (policy_loss, entropy, approx_kl) = (
                    actor_stats.policy_loss / per_agent,
                    actor_stats.entropy / per_agent,
                    actor_stats.approx_kl / per_agent,
                );
                clipfracs.extend(actor_stats.clipfracs);
                v_loss = critic_loss;
            }
            if args.target_kl.is_some_and(|kl| approx_kl > kl) {
                break 'epochs;
            }
        }

        if let Some(fused) = &learner.fused_critic {
            learner.critic = learner.critic.clone().with_fused(&fused.critic);
        }
        if let Some(fused) = &learner.fused_actors {
            for (actor, fused) in learner.actors.iter_mut().zip(&fused.actors) {
                *actor = fused.apply_to(actor.clone());
            }
        }
        let update_s = update_start.elapsed().as_secs_f64();

        // TRY NOT TO MODIFY: record the iteration.
        let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
        let elapsed = start.elapsed().as_secs_f64().max(1e-9);
        log(
            &Metrics {
                global_step: learner.global_step,
                episodic_return: mean(finished.iter().map(|e| e.episodic_return).collect()),
                mean_rssi_dbm: mean(finished.iter().filter_map(|e| e.mean_rssi_dbm).collect()),
                sps: (learner.global_step - start_step) as f64 / elapsed,
                learning_rate: lr,
                policy_loss: policy_loss.into(),
                value_loss: v_loss.into(),
                entropy: entropy.into(),
                approx_kl: approx_kl.into(),
                clipfrac: f64::from(clipfracs.iter().sum::<f32>()) / clipfracs.len().max(1) as f64,
                explained_variance: explained_variance(&values, &returns),
                rollout_s,
                update_s,
            },
            &finished,
        );
    }
    learner
}

/// One rollout's buffers, flattened as [`train_until`] stores them (sample `i = step · N +
/// env`; its agent-`a` entries at column `i · A + a`).
pub(crate) struct Rollout<'a> {
    pub(crate) obs: &'a [f32],
    pub(crate) states: &'a [f32],
    pub(crate) pre_tanh: &'a [f32],
    pub(crate) logprobs: &'a [f32],
    pub(crate) values: &'a [f32],
    pub(crate) advantages: &'a [f32],
    pub(crate) returns: &'a [f32],
    /// The expert's actions in units of the bound (empty without imitation).
    pub(crate) demo_u: &'a [f32],
}

impl<'a> Rollout<'a> {
    /// A rollout of only what the critic's step reads: states, old values, returns.
    pub(crate) fn for_critic(states: &'a [f32], values: &'a [f32], returns: &'a [f32]) -> Self {
        Self {
            obs: &[],
            states,
            pre_tanh: &[],
            logprobs: &[],
            values,
            advantages: &[],
            returns,
            demo_u: &[],
        }
    }
}

/// `(agents, obs_dim, act_dim, state_dim)`.
pub(crate) type Sizes = (usize, usize, usize, usize);

/// What the actors' step reports (sums over agents; clip fractions per agent).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ActorStats {
    pub(crate) policy_loss: f32,
    pub(crate) entropy: f32,
    pub(crate) approx_kl: f32,
    pub(crate) clipfracs: Vec<f32>,
}

/// One gradient step of the critic on the minibatch `mb_inds`: the (optionally clipped)
/// value loss × `vf_coef`, its gradient clipped to `max_grad_norm`, Adam at `lr`. Returns
/// the value loss.
#[allow(clippy::too_many_arguments)]
pub(crate) fn critic_step<C: Critic>(
    args: &PpoArgs,
    critic: &mut C,
    optimizer: &mut ModuleOptimizer,
    rollout: &Rollout<'_>,
    mb_inds: &[usize],
    (agents, _, _, state_dim): Sizes,
    lr: f64,
    device: &Device,
) -> f32 {
    let mb = mb_inds.len();
    let mb_states = mb_inds
        .iter()
        .flat_map(|&i| rollout.states[i * state_dim..(i + 1) * state_dim].iter().copied());
    let new_values = critic.values(tensor2(mb_states.collect(), mb, state_dim, device));
    let pick =
        |buf: &[f32]| tensor1(agent_rows(buf, mb_inds.iter().copied(), 1, 0, agents), device);
    let value_loss = value_loss(
        new_values.reshape([mb * agents]),
        pick(rollout.values),
        pick(rollout.returns),
        args.clip_vloss.then_some(args.clip_coef),
    );
    let mut grads = value_loss.clone().mul_scalar(args.vf_coef).backward();
    let mut g = GradientsParams::from_module(&mut grads, &*critic);
    clip_grad_norm(&*critic, &mut g, args.max_grad_norm);
    *critic = optimizer.step(lr, critic.clone(), g);
    scalar(value_loss)
}

/// One gradient step of every actor on the minibatch `mb_inds`: the clipped surrogate on
/// its own (per-agent normalized) advantages minus the entropy bonus, plus the imitation
/// loss at weight `imitation` (> 0 only in the warm start); each actor's gradient clipped
/// to `max_grad_norm`, Adam at `lr`.
pub(crate) fn actors_step(
    args: &PpoArgs,
    (actors, optimizers): (&mut [Actor], &mut [ModuleOptimizer]),
    rollout: &Rollout<'_>,
    mb_inds: &[usize],
    (agents, obs_dim, act_dim, _): Sizes,
    (lr, imitation): (f64, f32),
    device: &Device,
) -> ActorStats {
    let mb = mb_inds.len();
    let rows = || mb_inds.iter().copied();
    let mut stats =
        ActorStats { policy_loss: 0.0, entropy: 0.0, approx_kl: 0.0, clipfracs: Vec::new() };
    let mut loss: Option<Tensor<1>> = None;
    for (a, actor) in actors.iter().enumerate() {
        let mb_obs =
            tensor2(agent_rows(rollout.obs, rows(), agents, a, obs_dim), mb, obs_dim, device);
        let mb_u =
            tensor2(agent_rows(rollout.pre_tanh, rows(), agents, a, act_dim), mb, act_dim, device);
        let mut mb_adv = agent_rows(rollout.advantages, rows(), agents, a, 1);
        if args.norm_adv {
            normalize_advantages(&mut mb_adv);
        }
        let mut actor_loss = None;
        if imitation > 0.0 {
            let target = agent_rows(rollout.demo_u, rows(), agents, a, act_dim);
            let target = tensor2(target, mb, act_dim, device);
            let squashed = actor.mean(mb_obs.clone()).tanh();
            actor_loss = Some((squashed - target).powi_scalar(2).mean().mul_scalar(imitation));
        }
        let pg = clipped_policy_loss(
            actor.log_prob(mb_obs, mb_u),
            tensor1(agent_rows(rollout.logprobs, rows(), agents, a, 1), device),
            tensor1(mb_adv, device),
            args.clip_coef,
        );
        let ent = actor.entropy();
        stats.policy_loss += scalar(pg.loss.clone());
        stats.entropy += scalar(ent.clone());
        stats.approx_kl += pg.approx_kl;
        stats.clipfracs.push(pg.clipfrac);
        let term = pg.loss - ent.mul_scalar(args.ent_coef);
        let term = match actor_loss {
            Some(mse) => mse + term,
            None => term,
        };
        loss = Some(match loss {
            Some(l) => l + term,
            None => term,
        });
    }
    let Some(loss) = loss else { return stats };
    let mut grads = loss.backward();
    for (actor, optim) in actors.iter_mut().zip(optimizers.iter_mut()) {
        let mut g = GradientsParams::from_module(&mut grads, &*actor);
        clip_grad_norm(&*actor, &mut g, args.max_grad_norm);
        *actor = optim.step(lr, actor.clone(), g);
    }
    stats
}

/// [`train_until`] in checkpoint intervals of `interval` iterations up to the end of the
/// run: `before_interval(env, iteration)` runs at every interval start (where a caller
/// reseeds its own randomness), `boundary` after every interval (where it checkpoints).
/// With `num_steps` a multiple of `episode_ticks` every interval starts at an episode
/// boundary, so a run resumed from a boundary continues exactly as the uninterrupted one.
///
/// # Panics
/// If `args.num_steps` is not a multiple of `episode_ticks`.
#[allow(clippy::too_many_arguments)]
pub fn train_in_intervals<E: VecEnv, C: Critic>(
    args: &PpoArgs,
    env: &mut E,
    mut learner: Learner<C>,
    device: &Device,
    (interval, episode_ticks): (u64, usize),
    mut before_interval: impl FnMut(&mut E, u64),
    mut log: impl FnMut(&Metrics, &[EpisodeStats]),
    mut boundary: impl FnMut(&Learner<C>, &E),
) -> Learner<C> {
    assert!(
        args.num_steps.is_multiple_of(episode_ticks.max(1)),
        "num_steps must be whole episodes"
    );
    while learner.iteration < args.num_iterations() {
        before_interval(env, learner.iteration);
        let stop = learner.iteration + interval.max(1);
        learner = train_until(args, env, learner, device, stop, &mut log);
        boundary(&learner, env);
    }
    learner
}

pub mod fused_actors;
pub mod fused_critic;

#[cfg(test)]
pub(crate) mod smoke;

#[cfg(test)]
mod tests;
