//! PPO's tests: the paper's defaults, a Pendulum smoke run (finite losses, moved
//! networks, determinism for a seed), the imitation warm start and the two-agent MAPPO
//! check with the entity critic.

use rand::SeedableRng;
use rand::rngs::StdRng;

use super::*;
use crate::nets::tensor_to_vec;

#[test]
fn defaults_are_the_papers() {
    let _rng = crate::nets::burn_rng_lock();
    let a = PpoArgs::default();
    assert_eq!((a.learning_rate, a.gamma, a.gae_lambda, a.clip_coef), (2e-4, 0.985, 0.9, 0.2));
    assert_eq!((a.ent_coef, a.vf_coef, a.update_epochs, a.num_steps), (1e-4, 1.0, 40, 200));
    assert_eq!(a.batch_size(), 1600);
}

#[test]
fn smoke_training_moves_the_policy_and_logs_finite_losses() {
    let _rng = crate::nets::burn_rng_lock();
    let device = Device::flex().autodiff();
    let learner = smoke::learner(&device, 1);
    let probe = Tensor::<2>::from_data([[1.0f32, 0.0, 0.5], [0.0, -1.0, -2.0]], &device);
    let before = tensor_to_vec(learner.actors[0].mean(probe.clone()));
    let critic_before = tensor_to_vec(learner.critic.values(probe.clone()));
    let (learner, rows) = smoke::run(learner, &device);
    assert_eq!(rows.len(), 2);
    assert_eq!(rows.iter().map(|m| m.global_step).collect::<Vec<_>>(), [128, 256]);
    assert_eq!(learner.global_step, 256);
    for m in &rows {
        for v in
            [m.policy_loss, m.value_loss, m.entropy, m.approx_kl, m.clipfrac, m.explained_variance]
        {
            assert!(v.is_finite(), "{m:?}");
        }
        assert_eq!(m.episodic_return, None, "no 200-step episode can end within 128 steps");
    }
    let after = tensor_to_vec(learner.actors[0].mean(probe.clone()));
    let critic_after = tensor_to_vec(learner.critic.values(probe));
    assert!(before.iter().zip(&after).any(|(a, b)| (a - b).abs() > 1e-6), "policy unchanged");
    assert!(
        critic_before.iter().zip(&critic_after).any(|(a, b)| (a - b).abs() > 1e-6),
        "critic unchanged"
    );
}

/// Two agents per environment, one step per episode: agent a sees its own target
/// `x_a ~ U[-1, 1]`; agent 0 is rewarded `−(a − x_0)²`, agent 1 `−(a + x_1)²`. The global
/// state is two user rows carrying the targets and two segment rows, as the entity
/// critic reads them. Any mix-up of agents' observations, actions, rewards or values
/// keeps an agent from learning its own mapping.
/// The actor of the [`MatchTargets`] tests: one input, one action in `[−1, 1]`.
const MATCH_ACTOR: crate::nets::actor::ActorConfig = crate::nets::actor::ActorConfig {
    obs_dim: 1,
    hidden: 32,
    action_dim: 1,
    action_scale: 1.0,
    init_log_std: -0.5,
    output_gain: 0.01,
};

/// PPO on [`MatchTargets`]: 8 environments × 16 steps for `iterations` iterations.
fn match_args(iterations: u64) -> PpoArgs {
    PpoArgs {
        total_timesteps: 8 * 16 * iterations,
        num_envs: 8,
        num_steps: 16,
        num_minibatches: 2,
        update_epochs: 4,
        learning_rate: 3e-3,
        ent_coef: 0.0,
        ..PpoArgs::default()
    }
}

struct MatchTargets {
    targets: Vec<f32>,
    rng: StdRng,
    /// An expert acting `gain · x_a` for every agent, if any.
    expert_gain: Option<f32>,
}

impl MatchTargets {
    const ROW: usize = 8;

    fn write(&mut self, obs: &mut [f32], states: &mut [f32]) {
        for (x, o) in self.targets.iter_mut().zip(obs.iter_mut()) {
            *x = self.rng.random_range(-1.0..=1.0);
            *o = *x;
        }
        for (e, state) in states.chunks_mut(4 * Self::ROW).enumerate() {
            state.fill(0.0);
            for k in 0..2 {
                state[k * Self::ROW] = 1.0;
                state[k * Self::ROW + 2] = self.targets[e * 2 + k];
            }
            for l in 0..2 {
                state[(2 + l) * Self::ROW + 1] = 1.0;
                state[(2 + l) * Self::ROW + 2] = l as f32;
            }
        }
    }
}

impl VecEnv for MatchTargets {
    fn spec(&self) -> crate::envs::EnvSpec {
        crate::envs::EnvSpec {
            num_envs: self.targets.len() / 2,
            num_agents: 2,
            obs_dim: 1,
            action_dim: 1,
            state_dim: 4 * Self::ROW,
            action_bound: 1.0,
        }
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32], states: &mut [f32]) {
        self.rng = StdRng::seed_from_u64(seed);
        self.write(obs, states);
    }

    fn step(&mut self, actions: &[f32], out: &mut VecStep) {
        out.episodes.clear();
        for (i, (&a, &x)) in actions.iter().zip(&self.targets).enumerate() {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            out.rewards[i] = -(a - sign * x).powi(2);
        }
        for (e, r) in out.rewards.chunks(2).enumerate() {
            let episodic_return = f64::from(r[0] + r[1]) / 2.0;
            out.episodes.push(EpisodeStats {
                env: e,
                episodic_return,
                length: 1,
                mean_rssi_dbm: None,
            });
        }
        out.terminated.fill(true);
        out.truncated.fill(false);
        let (mut obs, mut states) =
            (core::mem::take(&mut out.obs), core::mem::take(&mut out.states));
        self.write(&mut obs, &mut states);
        (out.obs, out.states) = (obs, states);
    }

    fn demonstration(&self, actions: &mut [f32]) -> bool {
        let Some(gain) = self.expert_gain else { return false };
        for (a, x) in actions.iter_mut().zip(&self.targets) {
            *a = gain * x;
        }
        true
    }
}

#[test]
fn the_imitation_weight_falls_linearly_to_zero_and_stays_there() {
    let _rng = crate::nets::burn_rng_lock();
    let args = PpoArgs { imitation_iterations: 4, imitation_coef: 2.0, ..PpoArgs::default() };
    let w: Vec<f32> = (0..7).map(|i| args.imitation_weight(i)).collect();
    assert_eq!(w, [0.0, 2.0, 1.5, 1.0, 0.5, 0.0, 0.0]);
    assert_eq!(PpoArgs::default().imitation_weight(1), 0.0, "the paper has no warm start");
}

#[test]
fn imitation_makes_the_actors_follow_the_expert_against_the_reward() {
    let _rng = crate::nets::burn_rng_lock();
    use crate::nets::critic::{MlpCritic, MlpCriticConfig};
    let device = Device::flex().autodiff();
    device.seed(3);
    let actor = MATCH_ACTOR;
    let critic = MlpCriticConfig { state_dim: 32, hidden: 32, agents: 2 };
    let learner: Learner<MlpCritic> =
        Learner::new(vec![actor.init(&device), actor.init(&device)], critic.init(&device));
    let args = PpoArgs {
        // Longer than the run: the weight stays ≈ 20 throughout.
        imitation_iterations: 1000,
        imitation_coef: 20.0,
        ..match_args(20)
    };
    // The expert acts −0.5 x; the reward wants +x (agent 0) and −x (agent 1).
    let mut env = MatchTargets {
        targets: vec![0.0; 16],
        rng: StdRng::seed_from_u64(0),
        expert_gain: Some(-0.5),
    };
    let learner = train(&args, &mut env, learner, &device, |_, _| {});
    let probe = Tensor::<2>::from_data([[0.8f32]], &device);
    for (a, actor) in learner.actors.iter().enumerate() {
        let act = tensor_to_vec(actor.deterministic_action(probe.clone()))[0];
        assert!((act + 0.4).abs() < 0.1, "agent {a} acts {act}, the expert −0.4");
    }
}

#[test]
#[should_panic(expected = "imitation needs an environment with an expert")]
fn imitation_without_an_expert_is_refused() {
    let _rng = crate::nets::burn_rng_lock();
    let device = Device::flex().autodiff();
    let args = PpoArgs { imitation_iterations: 1, ..smoke::args() };
    let mut env = crate::envs::pendulum::PendulumVec::new(2);
    train(&args, &mut env, smoke::learner(&device, 1), &device, |_, _| {});
}

#[test]
fn mappo_with_the_entity_critic_trains_each_agent_on_its_own_data() {
    let _rng = crate::nets::burn_rng_lock();
    use crate::nets::critic::EntityCriticConfig;
    use crate::nets::encoder::EncoderConfig;
    let device = Device::flex().autodiff();
    device.seed(8);
    let actor = MATCH_ACTOR;
    let critic = EntityCriticConfig {
        encoder: EncoderConfig { features: 8, width: 16, heads: 2 },
        users: 2,
        segments: 2,
        hidden: 32,
    };
    let learner =
        Learner::new(vec![actor.init(&device), actor.init(&device)], critic.init(&device));
    let args = match_args(40);
    let mut env =
        MatchTargets { targets: vec![0.0; 16], rng: StdRng::seed_from_u64(0), expert_gain: None };
    let mut returns = Vec::new();
    let learner = train(&args, &mut env, learner, &device, |m, _| {
        returns.push(m.episodic_return.expect("every step ends episodes"))
    });
    // Random actions score about −(E[a²] + E[x²]) ≈ −0.6.
    assert!(returns[0] < -0.3, "first iteration {}", returns[0]);
    assert!(*returns.last().expect("rows") > -0.1, "last iteration {returns:?}");
    let probe = Tensor::<2>::from_data([[0.5f32]], &device);
    let a0 = tensor_to_vec(learner.actors[0].deterministic_action(probe.clone()))[0];
    let a1 = tensor_to_vec(learner.actors[1].deterministic_action(probe))[0];
    assert!((a0 - 0.5).abs() < 0.2 && (a1 + 0.5).abs() < 0.2, "a0 {a0}, a1 {a1}");
}

#[test]
fn training_is_deterministic_for_a_seed() {
    let _rng = crate::nets::burn_rng_lock();
    // The same start trained twice (the initialisation is burn's, seeded by the caller
    // through the device's global RNG, which parallel tests share).
    let device = Device::flex().autodiff();
    let start = smoke::learner(&device, 4);
    let (a, rows_a) = smoke::run(start.clone(), &device);
    let (b, rows_b) = smoke::run(start, &device);
    let probe = Tensor::<2>::from_data([[0.6f32, 0.8, 1.0]], &device);
    assert_eq!(
        tensor_to_vec(a.actors[0].mean(probe.clone())),
        tensor_to_vec(b.actors[0].mean(probe))
    );
    let losses =
        |r: &[Metrics]| r.iter().map(|m| (m.policy_loss, m.value_loss)).collect::<Vec<_>>();
    assert_eq!(losses(&rows_a), losses(&rows_b));
}

#[test]
fn the_two_thread_step_is_one_backward_of_the_summed_loss_bit_for_bit() {
    let _rng = crate::nets::burn_rng_lock();
    use crate::nets::critic::EntityCriticConfig;
    use crate::nets::encoder::EncoderConfig;
    use rand::RngExt;
    let device = Device::flex().autodiff();
    device.seed(21);
    let critic = EntityCriticConfig {
        encoder: EncoderConfig { features: 8, width: 16, heads: 2 },
        users: 2,
        segments: 2,
        hidden: 32,
    };
    let start = Learner::new(
        vec![MATCH_ACTOR.init(&device), MATCH_ACTOR.init(&device)],
        critic.init(&device),
    );
    // A rollout of 6 samples × 2 agents with arbitrary contents; imitation on.
    let (samples, agents, state_dim) = (6, 2, critic.state_dim());
    let mut rng = StdRng::seed_from_u64(3);
    let mut draw = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
    let (obs, pre_tanh, demo_u) =
        (draw(samples * agents), draw(samples * agents), draw(samples * agents));
    let (states, values, returns) =
        (draw(samples * state_dim), draw(samples * agents), draw(samples * agents));
    let (logprobs, advantages) = (draw(samples * agents), draw(samples * agents));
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
    let args = PpoArgs { ent_coef: 0.01, vf_coef: 0.5, ..PpoArgs::default() };
    let (mb, sizes, lr, imitation) = ([4usize, 0, 5, 2], (agents, 1, 1, state_dim), 1e-2, 0.5);

    // The step as training runs it: the critic's and the actors' graphs apart.
    let before = start.clone();
    let mut split = start.clone();
    let v_loss = critic_step(
        &args,
        &mut split.critic,
        &mut split.critic_optimizer,
        &rollout,
        &mb,
        sizes,
        lr,
        &device,
    );
    let stats = actors_step(
        &args,
        (&mut split.actors, &mut split.actor_optimizers),
        &rollout,
        &mb,
        sizes,
        (lr, imitation),
        &device,
    );
    assert!(v_loss > 0.0 && stats.clipfracs.len() == agents);

    // One graph: vf · value loss + Σ_a (imitation + surrogate − entropy bonus), one backward.
    let mut joint = start;
    let rows = || mb.iter().copied();
    let t2 = |v: Vec<f32>, cols: usize| tensor2(v, mb.len(), cols, &device);
    let state_rows: Vec<f32> =
        rows().flat_map(|i| states[i * state_dim..(i + 1) * state_dim].to_vec()).collect();
    let pick = |buf: &[f32]| tensor1(agent_rows(buf, rows(), 1, 0, agents), &device);
    let mut loss = value_loss(
        joint.critic.values(t2(state_rows, state_dim)).reshape([mb.len() * agents]),
        pick(&values),
        pick(&returns),
        Some(args.clip_coef),
    )
    .mul_scalar(args.vf_coef);
    for (a, actor) in joint.actors.iter().enumerate() {
        let mb_obs = t2(agent_rows(&obs, rows(), agents, a, 1), 1);
        let target = t2(agent_rows(&demo_u, rows(), agents, a, 1), 1);
        let mse = (actor.mean(mb_obs.clone()).tanh() - target).powi_scalar(2).mean();
        let mut adv = agent_rows(&advantages, rows(), agents, a, 1);
        normalize_advantages(&mut adv);
        let pg = clipped_policy_loss(
            actor.log_prob(mb_obs, t2(agent_rows(&pre_tanh, rows(), agents, a, 1), 1)),
            tensor1(agent_rows(&logprobs, rows(), agents, a, 1), &device),
            tensor1(adv, &device),
            args.clip_coef,
        );
        loss =
            loss + mse.mul_scalar(imitation) + pg.loss - actor.entropy().mul_scalar(args.ent_coef);
    }
    let mut grads = loss.backward();
    for (actor, optim) in joint.actors.iter_mut().zip(&mut joint.actor_optimizers) {
        let mut g = GradientsParams::from_module(&mut grads, &*actor);
        clip_grad_norm(&*actor, &mut g, args.max_grad_norm);
        *actor = optim.step(lr, actor.clone(), g);
    }
    let mut g = GradientsParams::from_module(&mut grads, &joint.critic);
    clip_grad_norm(&joint.critic, &mut g, args.max_grad_norm);
    joint.critic = joint.critic_optimizer.step(lr, joint.critic.clone(), g);

    let probe_obs = Tensor::<2>::from_data([[0.3f32], [-0.7]], &device);
    for (s, j) in split.actors.iter().zip(&joint.actors) {
        assert_eq!(
            tensor_to_vec(s.mean(probe_obs.clone())),
            tensor_to_vec(j.mean(probe_obs.clone()))
        );
        assert_eq!(s.log_std(), j.log_std());
    }
    let probe_states = Tensor::<2>::from_data(
        TensorData::new(states[..2 * state_dim].to_vec(), [2, state_dim]),
        &device,
    );
    let (s, j) = (split.critic.values(probe_states.clone()), joint.critic.values(probe_states));
    assert_eq!(tensor_to_vec(s), tensor_to_vec(j));
    // And the step moved the networks (the comparison is not of two untouched copies).
    let moved = |a: &Actor, b: &Actor| {
        tensor_to_vec(a.mean(probe_obs.clone())) != tensor_to_vec(b.mean(probe_obs.clone()))
    };
    assert!(
        moved(&split.actors[0], &before.actors[0]) && moved(&split.actors[1], &before.actors[1])
    );
}
