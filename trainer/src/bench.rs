//! `tessera-train bench`: environment steps/s (random actions), and training iterations of
//! the low-level MAPPO learner split into rollout and update, with the update's useful FLOP
//! rate ([`crate::nets::cost`]) next to this machine's f32 GEMM rate measured in the same
//! run (`gemm`, the kernels under burn's matmul, on all cores).

use std::time::Instant;

use burn::optim::AdamConfig;
use burn::prelude::*;

use crate::algos::allocator_q::{AllocatorArgs, QAllocator};
use crate::algos::mappo;
use crate::algos::ppo::fused_critic::FusedCriticLearner;
use crate::algos::ppo::{PpoArgs, Rollout, critic_step};
use crate::args::{BenchArgs, load_scenario, world_for};
use crate::envs::reflector::{EnvConfig, LowLevelArgs, RandomAllocation, ReflectorEnv};
use crate::metrics::Metrics;
use crate::nets::critic::{Critic, EntityCritic};
use crate::nets::fused::critic::FusedCritic;

/// Side of the square matrices of the GEMM reference.
const GEMM_SIZE: usize = 1024;
/// Rounds of the GEMM reference; the fastest is reported (this machine's rate moves by up
/// to 2× between short rounds when its host is busy).
const GEMM_ROUNDS: usize = 6;
/// Arithmetic per round of a GEMM reference, FLOP (≈ 4 products of `1024³`).
const GEMM_ROUND_FLOP: f64 = 8.0e9;
/// Timed critic gradient steps of each kind (burn's and the fused one).
const CRITIC_STEPS: usize = 5;
/// Width of the focal-point actors' hidden layers: the update's largest products are
/// `[minibatch × 256] · [256 × 256]`.
const HIDDEN_WIDTH: usize = 256;

/// What `bench` measured (`--json` prints it as is).
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    /// Scenario name.
    pub scenario: String,
    /// Tile model of the tracer.
    pub tile_model: String,
    /// Environments stepped together.
    pub envs: usize,
    /// Cores the GEMM reference ran on (`std::thread::available_parallelism`).
    pub cores: usize,
    /// Environment steps/s with random actions (allocation requests included).
    pub env_steps_per_s: f64,
    /// Steps per environment and rollout times environments.
    pub batch: usize,
    /// Passes over each batch.
    pub update_epochs: usize,
    /// Minibatches per pass.
    pub num_minibatches: usize,
    /// Timed iterations (after one untimed warm-up iteration).
    pub iterations: usize,
    /// Mean wall seconds of an iteration.
    pub iteration_s: f64,
    /// Mean wall seconds of an iteration's rollout (policy samples, critic values, env steps,
    /// the high level's allocations and Q updates).
    pub rollout_s: f64,
    /// Mean wall seconds of an iteration's update (advantages and gradient steps).
    pub update_s: f64,
    /// Iterations of a paper-scale run (3,200 episodes of 100 ticks) at this batch.
    pub paper_run_iterations: u64,
    /// `paper_run_iterations × iteration_s`.
    pub paper_run_s: f64,
    /// Useful GFLOP of one iteration's update: the actors' and the critic's dense layers and
    /// attention products, forward and backward, over every gradient step.
    pub update_gflop: f64,
    /// `update_gflop / update_s`.
    pub update_gflops: f64,
    /// f32 GEMM GFLOP/s of one core (`1024³` products, the fastest of a few rounds).
    pub gemm_gflops_one_core: f64,
    /// f32 GEMM GFLOP/s of all cores (gemm's rayon parallelism, the fastest of a few rounds).
    pub gemm_gflops: f64,
    /// `update_gflops / gemm_gflops`.
    pub update_fraction_of_gemm: f64,
    /// f32 GEMM GFLOP/s of all cores at the update's largest product, `[minibatch × 256] ·
    /// [256 × 256]` (the fastest of a few rounds).
    pub gemm_gflops_update_shape: f64,
    /// `update_gflop / gemm_gflops_update_shape`: the update if all its arithmetic ran at
    /// the rate of its largest product, with no other work — what a fused update built on
    /// these kernels can at best approach.
    pub update_at_gemm_rate_s: f64,
    /// `rollout_s + update_at_gemm_rate_s`.
    pub iteration_at_gemm_rate_s: f64,
    /// Mean wall seconds of one critic gradient step at the minibatch size with burn's
    /// autodiff (`algos::ppo::critic_step`, as training runs it), on one thread.
    pub critic_step_burn_s: f64,
    /// The same step on the fused f32 critic (`algos::ppo::fused_critic`), interleaved with
    /// burn's, on one thread.
    pub critic_step_fused_s: f64,
    /// The critic's useful GFLOP per step divided by `critic_step_fused_s`.
    pub critic_step_fused_gflops: f64,
}

impl BenchReport {
    /// The human-readable table.
    pub fn table(&self) -> String {
        let rows = [
            ("environment steps/s (random actions)", format!("{:.0}", self.env_steps_per_s)),
            (
                "schedule",
                format!(
                    "{} steps x {} epochs x {} minibatches",
                    self.batch, self.update_epochs, self.num_minibatches
                ),
            ),
            ("iteration (mean of timed)", format!("{:.2} s", self.iteration_s)),
            ("  rollout", format!("{:.2} s", self.rollout_s)),
            ("  update", format!("{:.2} s", self.update_s)),
            (
                "paper-scale run",
                format!("{} iterations = {:.0} s", self.paper_run_iterations, self.paper_run_s),
            ),
            (
                "update arithmetic",
                format!("{:.1} GFLOP = {:.1} GFLOP/s", self.update_gflop, self.update_gflops),
            ),
            (
                "f32 GEMM (1024³)",
                format!(
                    "{:.1} GFLOP/s on {} cores ({:.1} on one)",
                    self.gemm_gflops, self.cores, self.gemm_gflops_one_core
                ),
            ),
            ("update / GEMM", format!("{:.1} %", 100.0 * self.update_fraction_of_gemm)),
            (
                "f32 GEMM at the update's shape",
                format!(
                    "{:.1} GFLOP/s ([{} x {HIDDEN_WIDTH}] x [{HIDDEN_WIDTH} x {HIDDEN_WIDTH}])",
                    self.gemm_gflops_update_shape,
                    self.batch / self.num_minibatches.max(1)
                ),
            ),
            (
                "  update / iteration at that rate",
                format!(
                    "{:.2} s / {:.2} s",
                    self.update_at_gemm_rate_s, self.iteration_at_gemm_rate_s
                ),
            ),
            (
                "critic gradient step: burn / fused f32",
                format!(
                    "{:.1} ms / {:.1} ms ({:.1}x; fused {:.1} GFLOP/s on one core)",
                    1e3 * self.critic_step_burn_s,
                    1e3 * self.critic_step_fused_s,
                    self.critic_step_burn_s / self.critic_step_fused_s,
                    self.critic_step_fused_gflops
                ),
            ),
        ];
        let mut out = format!(
            "scenario {}  tile model {}  envs {}  ({} timed iterations)\n",
            self.scenario, self.tile_model, self.envs, self.iterations
        );
        for (name, value) in rows {
            out += &format!("{name:<40} {value}\n");
        }
        out
    }
}

/// `bench`: the table, or the JSON report with `--json`.
pub fn bench(args: &BenchArgs) -> anyhow::Result<String> {
    let report = measure(args)?;
    Ok(if args.json { serde_json::to_string_pretty(&report)? + "\n" } else { report.table() })
}

/// Runs the measurements of [`BenchReport`].
pub fn measure(args: &BenchArgs) -> anyhow::Result<BenchReport> {
    crate::validate::check_bench_args(args)?;
    let scenario = load_scenario(&args.scenario)?;
    let world = world_for(&scenario, args.tile_model)?;
    let n = args.ppo.num_envs;
    let cfg = EnvConfig {
        num_envs: n,
        reward_exponent: 2.0,
        loc_sigma_m: 0.0,
        low_level: LowLevelArgs::default(),
        installation: None,
    };
    let env_steps_per_s = env_steps_per_s(
        ReflectorEnv::new(world.clone(), cfg, RandomAllocation::new(0)),
        args.steps,
    );

    let device = Device::flex().autodiff();
    let mut ppo = args.ppo.clone();
    ppo.total_timesteps = ((args.iterations + 1) * ppo.batch_size()) as u64;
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
    let macs = learner.actors.iter().map(|a| a.macs()).sum::<crate::nets::cost::Macs>()
        + learner.critic.macs();
    let critic_gflop = learner.critic.macs().train_flop(ppo.minibatch_size()) as f64 / 1e9;
    let (critic_step_burn_s, critic_step_fused_s) = critic_step_s(&learner.critic, &ppo, &device);
    let gradient_steps = ppo.update_epochs * ppo.num_minibatches;
    let update_gflop = macs.train_flop(ppo.minibatch_size() * gradient_steps) as f64 / 1e9;
    let mut timed: Vec<Metrics> = Vec::new();
    let _ = crate::algos::ppo::train(&ppo, &mut env, learner, &device, |m, _| timed.push(*m));
    let timed = &timed[1..];
    let mean = |f: fn(&Metrics) -> f64| timed.iter().map(f).sum::<f64>() / timed.len() as f64;
    let (rollout_s, update_s) = (mean(|m| m.rollout_s), mean(|m| m.update_s));
    let iteration_s = rollout_s + update_s;

    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let square = [GEMM_SIZE; 3];
    let gemm_gflops_one_core = gemm_gflops(1, square);
    let gemm_gflops_update_shape =
        gemm_gflops(cores, [ppo.minibatch_size(), HIDDEN_WIDTH, HIDDEN_WIDTH]);
    let gemm_gflops = gemm_gflops(cores, square);
    let update_at_gemm_rate_s = update_gflop / gemm_gflops_update_shape;
    let paper_run_iterations = 320_000 / ppo.batch_size() as u64;
    Ok(BenchReport {
        scenario: scenario.name.as_str().to_string(),
        tile_model: args.tile_model.to_string(),
        envs: n,
        cores,
        env_steps_per_s,
        batch: ppo.batch_size(),
        update_epochs: ppo.update_epochs,
        num_minibatches: ppo.num_minibatches,
        iterations: timed.len(),
        iteration_s,
        rollout_s,
        update_s,
        paper_run_iterations,
        paper_run_s: paper_run_iterations as f64 * iteration_s,
        update_gflop,
        update_gflops: update_gflop / update_s,
        gemm_gflops_one_core,
        gemm_gflops,
        update_fraction_of_gemm: update_gflop / update_s / gemm_gflops,
        gemm_gflops_update_shape,
        update_at_gemm_rate_s,
        iteration_at_gemm_rate_s: rollout_s + update_at_gemm_rate_s,
        critic_step_burn_s,
        critic_step_fused_s,
        critic_step_fused_gflops: critic_gflop / critic_step_fused_s,
    })
}

/// Mean wall seconds of one gradient step of `critic` at `ppo`'s minibatch size, burn's
/// then the fused one, interleaved over [`CRITIC_STEPS`] timed rounds after an untimed one,
/// on a fixed synthetic minibatch (states and targets of order 1).
fn critic_step_s(critic: &EntityCritic, ppo: &PpoArgs, device: &Device) -> (f64, f64) {
    let cfg = critic.config();
    let (mb, agents, state_dim) = (ppo.minibatch_size(), cfg.segments, cfg.state_dim());
    let wave = |len: usize, k: usize| -> Vec<f32> {
        (0..len).map(|i| (i * k % 97) as f32 / 48.5 - 1.0).collect()
    };
    let (states, values, returns) =
        (wave(mb * state_dim, 31), wave(mb * agents, 7), wave(mb * agents, 13));
    let rollout = Rollout::for_critic(&states, &values, &returns);
    let inds: Vec<usize> = (0..mb).collect();
    let sizes = (agents, 0, 0, state_dim);
    let mut burn_critic = critic.clone();
    let mut optimizer = AdamConfig::new().with_epsilon(1e-5).init();
    let mut fused = FusedCriticLearner::new(FusedCritic::from_burn(critic));
    let lr = ppo.learning_rate;
    let (mut burn_s, mut fused_s) = (0.0, 0.0);
    for round in 0..=CRITIC_STEPS {
        let t = Instant::now();
        critic_step(ppo, &mut burn_critic, &mut optimizer, &rollout, &inds, sizes, lr, device);
        let burn = t.elapsed().as_secs_f64();
        let t = Instant::now();
        fused.step(ppo, &rollout, &inds, sizes, lr);
        if round > 0 {
            (burn_s, fused_s) = (burn_s + burn, fused_s + t.elapsed().as_secs_f64());
        }
    }
    (burn_s / CRITIC_STEPS as f64, fused_s / CRITIC_STEPS as f64)
}

/// Steps/s of `env` under fixed small actions, over `steps` steps of every environment.
fn env_steps_per_s(mut env: ReflectorEnv<RandomAllocation>, steps: usize) -> f64 {
    use crate::envs::{VecEnv, VecStep};
    let spec = env.spec();
    let n = spec.num_envs;
    let mut obs = vec![0.0; n * spec.num_agents * spec.obs_dim];
    let mut states = vec![0.0; n * spec.state_dim];
    env.reset(0, &mut obs, &mut states);
    let mut out = VecStep::new(&spec);
    let actions: Vec<f32> =
        (0..n * spec.num_agents * spec.action_dim).map(|i| 0.05 * ((i % 7) as f32 - 3.0)).collect();
    let t = Instant::now();
    for _ in 0..steps {
        env.step(&actions, &mut out);
    }
    (steps * n) as f64 / t.elapsed().as_secs_f64()
}

/// f32 GEMM GFLOP/s of `gemm::gemm` (the kernels burn's flex backend calls) on `threads`
/// threads for row-major `[m × k] · [k × n]`: the fastest of [`GEMM_ROUNDS`] rounds of
/// ≈ [`GEMM_ROUND_FLOP`] each after one untimed product, gemm's own rayon parallelism for
/// more than one thread.
fn gemm_gflops(threads: usize, [m, k, n]: [usize; 3]) -> f64 {
    let a: Vec<f32> = (0..m * k).map(|i| ((i % 17) as f32 - 8.0) / 8.0).collect();
    let b: Vec<f32> = (0..k * n).map(|i| ((i % 13) as f32 - 6.0) / 6.0).collect();
    let mut c = vec![0.0f32; m * n];
    let parallelism =
        if threads > 1 { gemm::Parallelism::Rayon(threads) } else { gemm::Parallelism::None };
    let flop = 2.0 * (m * k * n) as f64;
    let repeats = (GEMM_ROUND_FLOP / flop).ceil().max(1.0) as usize;
    let mut product = || {
        // SAFETY: `a` (`m × k`), `b` (`k × n`) and `c` (`m × n`) are live, distinct
        // row-major buffers, so every element the strides (rows `k`, `n`, `n`; columns 1)
        // reach is in bounds and `c` aliases neither.
        #[allow(unsafe_code)]
        unsafe {
            gemm::gemm(
                m,
                n,
                k,
                c.as_mut_ptr(),
                1,
                n as isize,
                false,
                a.as_ptr(),
                1,
                k as isize,
                b.as_ptr(),
                1,
                n as isize,
                0.0f32,
                1.0f32,
                false,
                false,
                false,
                parallelism,
            );
        }
    };
    product();
    let fastest = (0..GEMM_ROUNDS)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..repeats {
                product();
            }
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    flop * repeats as f64 / fastest / 1e9
}
