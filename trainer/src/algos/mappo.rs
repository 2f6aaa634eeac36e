//! Low-level MAPPO on the reflector world: L focal-point actors (9 → 256 → 256 → 3,
//! tanh-squashed Gaussian over Δf) and the centralized [`EntityCritic`] on the global
//! state, trained by [`ppo::train_until`] — the same clipped surrogate, GAE and value loss
//! as every PPO here. The high level (who serves whom, every T ticks) lives inside the
//! [`ReflectorEnv`]: the learned allocator ([`QAllocator`](super::allocator_q::QAllocator))
//! for `allocator` / `no-compat`, uniform draws for `random`.
//!
//! [`train`] cuts the run into checkpoint intervals. At the start of every interval the
//! environments restart from `seed ^ iteration` (ppo) and the high level is reseeded from
//! `(seed, iteration)`; with `num_steps` a multiple of the episode length every interval
//! starts at an episode boundary, so an interrupted run resumed from its last checkpoint
//! continues exactly as the uninterrupted one.

use burn::prelude::*;

use super::ppo::{self, Learner, PpoArgs};
use crate::envs::EpisodeStats;
use crate::envs::reflector::{HighLevel, ReflectorEnv};
use crate::metrics::Metrics;
use crate::nets::actor::ActorConfig;
use crate::nets::critic::{EntityCritic, EntityCriticConfig};
use crate::nets::encoder::EncoderConfig;
use crate::seeds;
use tessera_shared::Scenario;

/// The low-level learner of `scenario`: one focal-point actor per segment (initial
/// log-std `init_log_std` of the pre-tanh Gaussian) and the entity critic with a value MLP
/// `critic_hidden` wide over `critic_features` per entity (8, or
/// [`CRITIC_ALLOCATION_FEATURES`](crate::envs::reflector::CRITIC_ALLOCATION_FEATURES) when it sees
/// the allocation); initialised from `device.seed(seed)`.
pub fn learner(
    scenario: &Scenario,
    critic_hidden: usize,
    critic_features: usize,
    init_log_std: f32,
    device: &Device,
    seed: u64,
) -> Learner<EntityCritic> {
    device.seed(seed);
    let actor =
        ActorConfig { init_log_std, ..ActorConfig::focal_point(scenario.control.max_focal_step_m) };
    let actors = (0..scenario.segment_count()).map(|_| actor.init(device)).collect();
    let base = EntityCriticConfig::new(scenario.user_count(), scenario.segment_count());
    let critic = EntityCriticConfig {
        hidden: critic_hidden,
        encoder: EncoderConfig { features: critic_features, ..base.encoder },
        ..base
    };
    Learner::new(actors, critic.init(device))
}

/// Trains from `learner.iteration` to the end of the run in checkpoint intervals
/// ([`ppo::train_in_intervals`]), reseeding the high level at every interval start;
/// `boundary` gets the learner and the environment (whose high level a checkpoint keeps).
///
/// # Panics
/// If `args.num_steps` is not a multiple of the episode length (intervals must start at
/// episode boundaries).
pub fn train<H: HighLevel>(
    args: &PpoArgs,
    env: &mut ReflectorEnv<H>,
    learner: Learner<EntityCritic>,
    device: &Device,
    interval: u64,
    log: impl FnMut(&Metrics, &[EpisodeStats]),
    boundary: impl FnMut(&Learner<EntityCritic>, &ReflectorEnv<H>),
) -> Learner<EntityCritic> {
    let episode = usize::from(env.world().scenario().control.episode_ticks.max(1));
    ppo::train_in_intervals(
        args,
        env,
        learner,
        device,
        (interval, episode),
        |env, iteration| env.high_level.reseed(seeds::interval_seed(args.seed, iteration)),
        log,
        boundary,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::reflector::{EnvConfig, RandomAllocation};
    use crate::nets::tensor_to_vec;
    use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};
    use tessera_shared::obs::ENTITY_FEATURES;
    use tessera_shared::scenario::Preset;

    fn args(fused_update: bool) -> PpoArgs {
        PpoArgs {
            total_timesteps: 2 * 100 * 2,
            num_envs: 2,
            num_steps: 100,
            num_minibatches: 2,
            update_epochs: 1,
            fused_update,
            ..PpoArgs::default()
        }
    }

    fn env() -> ReflectorEnv<RandomAllocation> {
        let s = Scenario::preset(Preset::Conference2Ue);
        let world =
            World::new(&s, TracerOptions::with_tile_model(TileModel::GeometricOptics)).unwrap();
        let cfg = EnvConfig {
            num_envs: 2,
            reward_exponent: 2.0,
            loc_sigma_m: 0.0,
            low_level: Default::default(),
            installation: None,
        };
        ReflectorEnv::new(world, cfg, RandomAllocation::new(0))
    }

    /// Trains `start` up to `total_iterations`, one checkpoint interval per iteration, the
    /// critic stepped by the fused update or burn's.
    fn run(
        start: Learner<EntityCritic>,
        (total_iterations, fused_update): (u64, bool),
        device: &Device,
    ) -> (Learner<EntityCritic>, Vec<f64>) {
        let args = PpoArgs { total_timesteps: 200 * total_iterations, ..args(fused_update) };
        let mut returns = Vec::new();
        let mut boundaries = 0;
        let start_iteration = start.iteration;
        let l = train(
            &args,
            &mut env(),
            start,
            device,
            1,
            |m, _| returns.push(m.episodic_return.expect("an episode per iteration")),
            |_, _| boundaries += 1,
        );
        assert_eq!(boundaries, total_iterations - start_iteration);
        (l, returns)
    }

    /// Trains 2 iterations whole, and 1 + 1 with a checkpoint round trip in between;
    /// returns the whole run's per-iteration returns and the critic's values on a probe.
    fn resumes_exactly(fused_update: bool) -> (Vec<f64>, Vec<f32>) {
        use crate::nets::critic::Critic;
        let _rng = crate::nets::burn_rng_lock();
        let device = Device::flex().autodiff();
        let s = Scenario::preset(Preset::Conference2Ue);
        // The networks are initialised once (burn's init RNG is shared by parallel tests).
        let start = learner(&s, 32, ENTITY_FEATURES, 0.0, &device, 3);
        let (full, full_returns) = run(start.clone(), (2, fused_update), &device);
        assert!(full_returns.iter().all(|r| r.is_finite()));
        assert_eq!(full.fused_critic.is_some(), fused_update);
        assert_eq!(full.fused_actors.is_some(), fused_update);

        // "Killed" after the first interval, resumed from its checkpoint on disk.
        let (first, mut returns) = run(start.clone(), (1, fused_update), &device);
        let dir = std::env::temp_dir()
            .join(format!("tessera-mappo-resume-{}-{fused_update}", std::process::id()));
        crate::checkpoint::save(&first, &dir).expect("save");
        let loaded = crate::checkpoint::load(start, &dir).expect("load");
        assert_eq!(loaded.fused_critic.is_some(), fused_update);
        assert_eq!(loaded.fused_actors.is_some(), fused_update);
        let (resumed, rest) = run(loaded, (2, fused_update), &device);
        returns.extend(rest);
        assert_eq!(full_returns, returns);
        let probe = || Tensor::<2>::from_data([[0.1f32; 9]], &device);
        assert_eq!(
            tensor_to_vec(full.actors[0].mean(probe())),
            tensor_to_vec(resumed.actors[0].mean(probe()))
        );
        let states = || Tensor::<2>::from_data([[0.2f32; 6 * ENTITY_FEATURES]], &device);
        let values = tensor_to_vec(full.critic.values(states()));
        assert_eq!(values, tensor_to_vec(resumed.critic.values(states())));
        let _ = std::fs::remove_dir_all(&dir); // after use: burnpack reads lazily
        (full_returns, values)
    }

    #[test]
    fn mappo_on_the_reflector_resumes_exactly_from_a_checkpoint() {
        resumes_exactly(false);
    }

    #[test]
    fn the_fused_update_resumes_exactly_and_trains_as_burns_does() {
        let (fused_returns, fused_values) = resumes_exactly(true);
        let (burn_returns, burn_values) = resumes_exactly(false);
        // The first rollout precedes any update; after it the two critics differ by
        // rounding only (parity at 1e-5 per step), so the second rollout barely moves.
        assert_eq!(fused_returns[0], burn_returns[0]);
        assert!((fused_returns[1] - burn_returns[1]).abs() < 1e-4 * burn_returns[1].abs());
        for (f, b) in fused_values.iter().zip(&burn_values) {
            assert!(
                (f - b).abs() < 1e-4 * b.abs().max(1.0),
                "{fused_values:?} against {burn_values:?}"
            );
        }
        assert_ne!(fused_values, burn_values, "the fused update really ran");
    }
}
