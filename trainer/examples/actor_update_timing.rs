//! Times one update of the device's focal-point actor (9 → 256 → 256 → 3) at batch 200 on
//! the calling thread: forward, backward and an Adam step — first for a plain squared
//! loss on the mean (the figure `DESIGN.md` §1 quotes), then for the real PPO actor step
//! (tanh-Gaussian log-prob, clipped surrogate, entropy, global gradient clipping, Adam);
//! then one full-batch MAPPO gradient step at the paper's sizes (L = 4 such actors and the
//! entity critic over K + L = 6 entities, 200 steps × 8 envs = 1600 samples), of which
//! an iteration with the default 40 epochs × 1 minibatch does 40.
//!
//! `cargo run --release -p tessera-trainer --example actor_update_timing`

use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::Distribution;
use tessera_trainer::algos::common::{clip_grad_norm, clipped_policy_loss, value_loss};
use tessera_trainer::nets::actor::{Actor, ActorConfig};
use tessera_trainer::nets::critic::{Critic, EntityCriticConfig};

const BATCH: usize = 200;
const REPEATS: usize = 300;

/// Median wall time of `repeats` calls of `step` after a few warm-up calls, in ms.
fn median_ms(repeats: usize, mut step: impl FnMut()) -> f64 {
    for _ in 0..repeats.div_ceil(10) {
        step();
    }
    let mut times: Vec<f64> = (0..repeats)
        .map(|_| {
            let t = Instant::now();
            step();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[repeats / 2]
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
    let plain = median_ms(REPEATS, || {
        let loss = (actor.mean(obs.clone()) - target.clone()).square().mean();
        let grads = GradientsParams::from_grads(loss.backward(), &actor);
        actor = adam.step(2e-4, actor.clone(), grads);
    });

    let mut adam = AdamConfig::new().with_epsilon(1e-5).init();
    let ppo = median_ms(REPEATS, || {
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
    // Paper-size MAPPO step: 4 actors + entity critic, batch 1600, one backward pass.
    let (segments, big) = (4, 1600);
    let critic_cfg = EntityCriticConfig::new(2, segments);
    let mut critic = critic_cfg.init(&device);
    let mut actors: Vec<Actor> =
        (0..segments).map(|_| ActorConfig::focal_point(0.3).init(&device)).collect();
    let mut adams: Vec<_> =
        (0..=segments).map(|_| AdamConfig::new().with_epsilon(1e-5).init()).collect();
    let big_obs = Tensor::<2>::random([big, 9], Distribution::Uniform(-1.0, 1.0), &device);
    let big_u = Tensor::<2>::random([big, 3], Distribution::Normal(0.0, 1.0), &device);
    let big_old = Tensor::<1>::random([big], Distribution::Normal(-3.0, 0.1), &device);
    let big_adv = Tensor::<1>::random([big], Distribution::Normal(0.0, 1.0), &device);
    let states = Tensor::<2>::random(
        [big, critic_cfg.state_dim()],
        Distribution::Uniform(-1.0, 1.0),
        &device,
    );
    let returns = Tensor::<1>::random([big * segments], Distribution::Normal(0.0, 1.0), &device);
    let critic_only = median_ms(10, || {
        let values = critic.values(states.clone()).reshape([big * segments]);
        let loss = value_loss(values.clone(), values.detach(), returns.clone(), Some(0.2));
        let mut grads = loss.backward();
        let g = GradientsParams::from_module(&mut grads, &critic);
        critic = adams[segments].step(2e-4, critic.clone(), g);
    });
    let mappo = median_ms(10, || {
        let values = critic.values(states.clone()).reshape([big * segments]);
        let mut loss = value_loss(values.clone(), values.detach(), returns.clone(), Some(0.2));
        for actor in &actors {
            let pg = clipped_policy_loss(
                actor.log_prob(big_obs.clone(), big_u.clone()),
                big_old.clone(),
                big_adv.clone(),
                0.2,
            );
            loss = loss + pg.loss - actor.entropy().mul_scalar(1e-4);
        }
        let mut grads = loss.backward();
        for (actor, adam) in actors.iter_mut().zip(&mut adams) {
            let mut g = GradientsParams::from_module(&mut grads, &*actor);
            clip_grad_norm(&*actor, &mut g, 0.5);
            *actor = adam.step(2e-4, actor.clone(), g);
        }
        let mut g = GradientsParams::from_module(&mut grads, &critic);
        clip_grad_norm(&critic, &mut g, 0.5);
        critic = adams[segments].step(2e-4, critic.clone(), g);
    });

    println!("9→256→256→3 at batch {BATCH}, median of {REPEATS}, one thread:");
    println!("  squared loss on μ, forward + backward + Adam: {plain:.2} ms");
    println!("  PPO actor step (log-prob, clipped loss, entropy, grad clip, Adam): {ppo:.2} ms");
    println!("critic only: {critic_only:.1} ms");
    println!(
        "MAPPO step, 4 actors + entity critic (6 entities) at batch {big}: {mappo:.1} ms \
         (× 40 epochs = {:.1} s per iteration)",
        mappo * 40.0 / 1e3
    );
}
