//! Checks Tessera's PPO on Gymnasium's Pendulum-v1, away from our physics: the same
//! `tessera_trainer::algos::ppo::train` that trains the focal-point agents, one agent here.
//!
//! `cargo run --release -p tessera-trainer --example pendulum_ppo` trains for 300k steps
//! with Pendulum-appropriate hyper-parameters (below, each overridable by its flag, e.g.
//! `-- --seed 2 --total-timesteps 500000`) and prints one CSV row per iteration, then the
//! mean return of the last 20 episodes and the first step at which that mean reached −300.

use std::collections::VecDeque;
use std::time::Instant;

use burn::prelude::*;
use clap::Parser;
use tessera_trainer::algos::ppo::{Learner, PpoArgs, train};
use tessera_trainer::envs::VecEnv;
use tessera_trainer::envs::pendulum::{MAX_TORQUE, OBS_DIM, PendulumVec};
use tessera_trainer::metrics::Metrics;
use tessera_trainer::nets::actor::ActorConfig;
use tessera_trainer::nets::critic::MlpCriticConfig;

/// Pendulum-v1 with PPO.
#[derive(Parser, Debug)]
#[command(args_override_self = true)]
struct Cli {
    #[command(flatten)]
    ppo: PpoArgs,
    /// Width of both hidden layers of the actor and the critic.
    #[arg(long, default_value_t = 64)]
    hidden: usize,
    /// Initial log-std of the actor.
    #[arg(long, default_value_t = 0.0)]
    init_log_std: f32,
    /// The solved threshold on the mean return of the last 20 episodes.
    #[arg(long, default_value_t = -300.0)]
    target_return: f64,
}

/// Pendulum-appropriate values, given before the user's flags (which override them).
const PENDULUM_DEFAULTS: [&str; 26] = [
    "--total-timesteps",
    "300000",
    "--num-envs",
    "8",
    "--num-steps",
    "256",
    "--learning-rate",
    "3e-4",
    "--anneal-lr",
    "true",
    "--gamma",
    "0.95",
    "--gae-lambda",
    "0.95",
    "--num-minibatches",
    "32",
    "--update-epochs",
    "10",
    "--ent-coef",
    "0",
    "--clip-vloss",
    "false",
    "--reward-scale",
    "0.1",
    "--max-grad-norm",
    "0.5",
];

fn main() {
    let argv = std::env::args()
        .take(1)
        .chain(PENDULUM_DEFAULTS.iter().map(|s| s.to_string()))
        .chain(std::env::args().skip(1));
    let cli = Cli::parse_from(argv);
    println!("{cli:#?}");

    let device = Device::flex().autodiff();
    device.seed(cli.ppo.seed);
    let mut env = PendulumVec::new(cli.ppo.num_envs);
    let spec = env.spec();
    let actor = ActorConfig {
        obs_dim: OBS_DIM,
        hidden: cli.hidden,
        action_dim: 1,
        action_scale: MAX_TORQUE as f32,
        init_log_std: cli.init_log_std,
        output_gain: 0.01,
    };
    let critic = MlpCriticConfig { state_dim: spec.state_dim, hidden: cli.hidden, agents: 1 };
    let learner = Learner::new(vec![actor.init(&device)], critic.init(&device));

    let mut last20 = VecDeque::with_capacity(20);
    let mut solved_at = None;
    let start = Instant::now();
    println!("{}", Metrics::csv_header());
    let learner = train(&cli.ppo, &mut env, learner, &device, |m, episodes| {
        println!("{}", m.csv_row());
        for e in episodes {
            if last20.len() == 20 {
                last20.pop_front();
            }
            last20.push_back(e.episodic_return);
        }
        let mean = last20.iter().sum::<f64>() / last20.len().max(1) as f64;
        if solved_at.is_none() && last20.len() == 20 && mean >= cli.target_return {
            solved_at = Some(m.global_step);
        }
    });
    let mean = last20.iter().sum::<f64>() / last20.len().max(1) as f64;
    println!(
        "mean return over the last {} episodes: {mean:.1} after {} steps ({:.0} s)",
        last20.len(),
        learner.global_step,
        start.elapsed().as_secs_f64()
    );
    match solved_at {
        Some(step) => {
            println!("the last-20 mean first reached {} at step {step}", cli.target_return)
        }
        None => println!("the last-20 mean never reached {}", cli.target_return),
    }
}
