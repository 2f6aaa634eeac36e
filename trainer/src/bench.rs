//! `tessera-train bench`: environment steps/s (random actions) and the time of one
//! training iteration.

use std::time::Instant;

use burn::prelude::*;

use crate::algos::allocator_q::{AllocatorArgs, QAllocator};
use crate::algos::mappo;
use crate::args::{BenchArgs, load_scenario, world_for};
use crate::envs::reflector::{EnvConfig, LowLevelArgs, RandomAllocation, ReflectorEnv};

/// `bench`: returns the report lines.
pub fn bench(args: &BenchArgs) -> anyhow::Result<String> {
    use crate::envs::{VecEnv, VecStep};
    crate::validate::check_bench_args(args)?;
    let scenario = load_scenario(&args.scenario)?;
    let world = world_for(&scenario, args.tile_model)?;
    let n = args.ppo.num_envs;
    let cfg = EnvConfig {
        num_envs: n,
        reward_exponent: 2.0,
        loc_sigma_m: 0.0,
        low_level: LowLevelArgs::default(),
    };
    let mut env = ReflectorEnv::new(world.clone(), cfg, RandomAllocation::new(0));
    let spec = env.spec();
    let mut obs = vec![0.0; n * spec.num_agents * spec.obs_dim];
    let mut states = vec![0.0; n * spec.state_dim];
    env.reset(0, &mut obs, &mut states);
    let mut out = VecStep::new(&spec);
    let actions: Vec<f32> =
        (0..n * spec.num_agents * 3).map(|i| 0.05 * ((i % 7) as f32 - 3.0)).collect();
    let t = Instant::now();
    for _ in 0..args.steps {
        env.step(&actions, &mut out);
    }
    let env_s = t.elapsed().as_secs_f64();
    let sps = (args.steps * n) as f64 / env_s;

    let device = Device::flex().autodiff();
    let mut ppo = args.ppo.clone();
    ppo.total_timesteps = ppo.batch_size() as u64;
    let high = QAllocator::new(
        AllocatorArgs::default(),
        true,
        ppo.gamma,
        scenario.user_count(),
        scenario.segment_count(),
        &device,
    );
    let mut env = ReflectorEnv::new(world, cfg, high);
    let learner = mappo::learner(
        &scenario,
        args.critic_hidden,
        LowLevelArgs::default().critic_features(),
        0.0,
        &device,
        1,
    );
    let t = Instant::now();
    let mut rollout_sps = 0.0;
    let _ = crate::algos::ppo::train(&ppo, &mut env, learner, &device, |m, _| rollout_sps = m.sps);
    let iteration_s = t.elapsed().as_secs_f64();
    let rollout_s = ppo.batch_size() as f64 / sps;
    Ok(format!(
        "scenario {}  tile model {}  envs {n}\n\
         env steps/s (random actions, incl. allocation requests): {sps:.0}\n\
         one iteration ({} steps, {} epochs x {} minibatches, critic hidden {}): {iteration_s:.2} s\n\
         of which updates ≈ {:.2} s (iteration minus {rollout_s:.2} s of env steps)\n\
         iteration throughput: {rollout_sps:.0} steps/s\n",
        scenario.name.as_str(),
        args.tile_model,
        ppo.batch_size(),
        ppo.update_epochs,
        ppo.num_minibatches,
        args.critic_hidden,
        (iteration_s - rollout_s).max(0.0),
    ))
}
