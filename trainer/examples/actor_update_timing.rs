//! Times one update of the device's focal-point actor (9 → 256 → 256 → 3) at batch 200 on
//! the calling thread: forward, backward and an Adam step — first for a plain squared
//! loss on the mean (the figure `DESIGN.md` §1 quotes), then for the real PPO actor step
//! (tanh-Gaussian log-prob, clipped surrogate, entropy, global gradient clipping, Adam).
//!
//! `cargo run --release -p tessera-trainer --example actor_update_timing`

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::Distribution;
use tessera_trainer::algos::common::{clip_grad_norm, clipped_policy_loss};
use tessera_trainer::nets::actor::{Actor, ActorConfig};

const BATCH: usize = 200;
const REPEATS: usize = 300;

/// Median wall time of `REPEATS` calls of `step` after 20 warm-up calls, in ms.
fn median_ms(mut step: impl FnMut()) -> f64 {
    for _ in 0..20 {
        step();
    }
    let mut times: Vec<f64> = (0..REPEATS)
        .map(|_| {
            let t = Instant::now();
            step();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[REPEATS / 2]
}

fn main() {
    let device = Device::flex().autodiff();
    device.seed(0);
    let obs = Tensor::<2>::random([BATCH, 9], Distribution::Uniform(-1.0, 1.0), &device);
    let target = Tensor::<2>::random([BATCH, 3], Distribution::Uniform(-1.0, 1.0), &device);
    let pre_tanh = Tensor::<2>::random([BATCH, 3], Distribution::Normal(0.0, 1.0), &device);
    let old_log_prob = Tensor::<1>::random([BATCH], Distribution::Normal(-3.0, 0.1), &device);
    let advantages = Tensor::<1>::random([BATCH], Distribution::Normal(0.0, 1.0), &device);

    let mut actor: Actor = ActorConfig::focal_point(0.3).init(&device);
    let mut adam = AdamConfig::new().with_epsilon(1e-5).init();
    let plain = median_ms(|| {
        let loss = (actor.mean(obs.clone()) - target.clone()).square().mean();
        let grads = GradientsParams::from_grads(loss.backward(), &actor);
        actor = adam.step(2e-4, actor.clone(), grads);
    });

    let mut adam = AdamConfig::new().with_epsilon(1e-5).init();
    let ppo = median_ms(|| {
        let pg = clipped_policy_loss(
            actor.log_prob(obs.clone(), pre_tanh.clone()),
            old_log_prob.clone(),
            advantages.clone(),
            0.2,
        );
        let loss = pg.loss - actor.entropy().mul_scalar(1e-4);
        let mut grads = GradientsParams::from_grads(loss.backward(), &actor);
        clip_grad_norm(&actor, &mut grads, 0.5);
        actor = adam.step(2e-4, actor.clone(), grads);
    });
    println!("9→256→256→3 at batch {BATCH}, median of {REPEATS}, one thread:");
    println!("  squared loss on μ, forward + backward + Adam: {plain:.2} ms");
    println!("  PPO actor step (log-prob, clipped loss, entropy, grad clip, Adam): {ppo:.2} ms");
}
