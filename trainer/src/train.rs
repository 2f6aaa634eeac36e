//! `tessera-train train`: trains a method on a scenario into its run folder
//! ([`crate::run_dir`]'s layout): `args.toml`, `metrics.csv` (one row per iteration, with a
//! progress bar), `checkpoint/` every `--checkpoint-every` iterations, then
//! `policy.tsrf`, `curve.png` and [`TRAINED_MARKER`]. `--resume` continues from
//! `checkpoint/` (metrics rows after it are dropped and recomputed; the continuation is
//! identical to an uninterrupted run).

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use burn::prelude::*;
use indicatif::{ProgressBar, ProgressStyle};
use tessera_shared::Scenario;
use tessera_shared::image::Quantization;

use crate::algos::allocator_q::QAllocator;
use crate::algos::central_ppo::{self, CentralEnv, CentralExpert, SystemRewardTap};
use crate::algos::mappo;
use crate::algos::ppo::{Learner, PpoArgs};
use crate::args::{TrainArgs, TrainMethod, tracked_scenario, world_for};
use crate::checkpoint;
use crate::envs::VecEnv;
use crate::envs::reflector::{
    EnvConfig, REWARD_CENTRE_DBM, REWARD_SCALE_DB, RandomAllocation, ReflectorEnv,
};
use crate::metrics::{Column, Metrics, MetricsCsv};
use crate::nets::critic::Critic;
use crate::plot::training_curve;
use crate::run_dir::{
    CHECKPOINT_TRAIN_SECONDS, TRAINED_MARKER, args_toml, fresh_allocator, load_run, read_seconds,
    write_atomic_checkpoint, write_seconds,
};

/// `train`: returns the run folder.
pub fn train(args: &TrainArgs) -> anyhow::Result<PathBuf> {
    crate::validate::check_train_args(args)?;
    let scenario = tracked_scenario(&args.scenario, args.loc_sigma, args.track_fixes)?;
    let out = args.out_dir(&scenario);
    let episode_ticks = u64::from(scenario.control.episode_ticks.max(1));
    if let Some(key) = &args.signing.signing_key {
        // Before training, not after it: the image is signed at the end.
        tessera_firmware_sim::keys::read_signing_key(key)?;
    }
    let mut ppo = args.ppo.clone();
    ppo.total_timesteps = args.episodes * episode_ticks;
    if ppo.num_iterations() == 0 {
        bail!(
            "--episodes {} is less than one iteration ({} episodes)",
            args.episodes,
            ppo.batch_size() as u64 / episode_ticks
        );
    }
    let ckpt = out.join("checkpoint");
    if args.resume {
        if !ckpt.exists() {
            bail!("--resume: no checkpoint in {}", out.display());
        }
    } else {
        fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
        fs::write(out.join("args.toml"), args_toml(args)?)?;
    }
    let world = world_for(&scenario, args.tile_model)?;
    let device = Device::flex().autodiff();
    let env_cfg = EnvConfig {
        num_envs: ppo.num_envs,
        reward_exponent: args.reward_exponent,
        loc_sigma_m: args.loc_sigma.unwrap_or(scenario.localization.sigma_m),
        low_level: args.effective_low_level(),
        installation: (!args.installation.is_ideal()).then(|| args.installation.tolerances()),
    };
    let (hidden, log_std, every) = (args.critic_hidden, args.init_log_std, args.checkpoint_every);
    let features = env_cfg.low_level.critic_features();
    let low_level = || mappo::learner(&scenario, hidden, features, log_std, &device, ppo.seed);
    let wall = match args.method {
        TrainMethod::Random => {
            let env = ReflectorEnv::new(world, env_cfg, RandomAllocation::new(0));
            train_with(
                args,
                &ppo,
                &scenario,
                &out,
                low_level(),
                env,
                &|_, _| Ok(()),
                |env, l, log, at| mappo::train(&ppo, env, l, &device, every, log, at),
            )?
        }
        TrainMethod::Allocator | TrainMethod::NoCompat => {
            let mut high = fresh_allocator(args, &scenario, &device);
            if args.resume {
                high = high.load(&ckpt).map_err(|e| anyhow::anyhow!("resume: {e}"))?;
            }
            let env = ReflectorEnv::new(world, env_cfg, high);
            let save = |env: &ReflectorEnv<QAllocator>, dir: &Path| {
                env.high_level.save(dir).map_err(|e| anyhow::anyhow!("{e}"))
            };
            train_with(args, &ppo, &scenario, &out, low_level(), env, &save, |env, l, log, at| {
                mappo::train(&ppo, env, l, &device, every, log, at)
            })?
        }
        TrainMethod::NoAllocator => {
            let central = args.central;
            let learner =
                central_ppo::learner(&scenario, &central, hidden, log_std, &device, ppo.seed);
            let inner = ReflectorEnv::new(world, env_cfg, SystemRewardTap::default());
            let mut env = CentralEnv::new(inner, central);
            if central.central_expert == CentralExpert::SlotMap && ppo.imitation_iterations > 0 {
                choose_slot_map(&mut env, ppo.seed, &out, args.quiet)?;
            }
            train_with(
                args,
                &ppo,
                &scenario,
                &out,
                learner,
                env,
                &|_, _| Ok(()),
                |env, l, log, at| central_ppo::train(&ppo, env, l, &device, every, log, at),
            )?
        }
    };
    let trained = load_run(&out, &Device::flex().autodiff())?;
    if matches!(args.method, TrainMethod::Allocator | TrainMethod::NoCompat) {
        let image = trained.signed_image(Quantization::F32, &args.signing)?;
        fs::write(out.join("policy.tsrf"), image)?;
    }
    training_curve(&out.join("metrics.csv"), &out.join("curve.png"), episode_ticks)?;
    write_seconds(&out.join(TRAINED_MARKER), wall)?;
    Ok(out)
}

/// Episodes per environment each slot map acts for in [`choose_slot_map`].
const SLOT_MAP_TRIAL_EPISODES: usize = 2;
/// Mixed into the training seed for the slot-map trials' rooms.
const SLOT_MAP_TRIAL_STREAM: u64 = 0x5107_3a9e;

/// Chooses the slot-map expert of `env` on trial rollouts from `seed`
/// ([`CentralEnv::choose_slot_map`]) and records it in `out/slot_map.json`: the map, its
/// mean system reward and that reward as a mean RSSI (dBm). Deterministic, so a resumed run
/// chooses the same map.
fn choose_slot_map(env: &mut CentralEnv, seed: u64, out: &Path, quiet: bool) -> anyhow::Result<()> {
    let (map, reward) =
        env.choose_slot_map(seed ^ SLOT_MAP_TRIAL_STREAM, SLOT_MAP_TRIAL_EPISODES)?;
    let rssi_dbm = REWARD_CENTRE_DBM + REWARD_SCALE_DB * reward;
    if !quiet {
        eprintln!(
            "slot-map expert: segments follow slots {map:?} ({rssi_dbm:.2} dBm on its trials)"
        );
    }
    let record = serde_json::json!({
        "map": map,
        "trial_episodes": SLOT_MAP_TRIAL_EPISODES,
        "mean_system_reward": reward,
        "mean_rssi_dbm": rssi_dbm,
    });
    fs::write(out.join("slot_map.json"), serde_json::to_string_pretty(&record)? + "\n")?;
    Ok(())
}

/// What [`train_with`] hands the algorithm: the per-iteration logger and the
/// checkpoint-boundary callback.
type Log<'a> = &'a mut dyn FnMut(&Metrics, &[crate::envs::EpisodeStats]);
type Boundary<'a, C, E> = &'a mut dyn FnMut(&Learner<C>, &E);

/// Runs `algorithm` from `fresh` (or from the checkpoint with `--resume`) with the
/// metrics CSV, the progress bar and atomic checkpoints (`save_env` adds the environment's
/// own learned state, e.g. the allocator). Returns the run's training seconds over every
/// attempt.
#[allow(clippy::too_many_arguments)]
fn train_with<E: VecEnv, C: Critic>(
    args: &TrainArgs,
    ppo: &PpoArgs,
    scenario: &Scenario,
    out: &Path,
    fresh: Learner<C>,
    mut env: E,
    save_env: &dyn Fn(&E, &Path) -> anyhow::Result<()>,
    algorithm: impl FnOnce(&mut E, Learner<C>, Log<'_>, Boundary<'_, C, E>) -> Learner<C>,
) -> anyhow::Result<f64> {
    let ckpt = out.join("checkpoint");
    let mut learner = fresh;
    let metrics_path = out.join("metrics.csv");
    let start = Instant::now();
    // Seconds spent before this attempt (0 for checkpoints written before they were kept).
    let mut earlier_s = 0.0;
    if args.resume {
        learner = checkpoint::load(learner, &ckpt).map_err(|e| anyhow::anyhow!("resume: {e}"))?;
        earlier_s = read_seconds(&ckpt.join(CHECKPOINT_TRAIN_SECONDS)).unwrap_or(0.0);
        // Keep the metric rows up to the checkpoint.
        let text = fs::read_to_string(&metrics_path).unwrap_or_default();
        let csv = MetricsCsv::parse(&text);
        let mut kept = vec![csv.resumed_header()];
        kept.extend(
            csv.rows()
                .filter(|row| {
                    row.get::<u64>(Column::GlobalStep).is_some_and(|s| s <= learner.global_step)
                })
                .map(|row| row.line().to_string()),
        );
        fs::write(&metrics_path, kept.join("\n") + "\n")?;
    } else {
        fs::write(&metrics_path, Metrics::csv_header() + "\n")?;
    }
    let mut csv = fs::OpenOptions::new().append(true).open(&metrics_path)?;
    let iterations = ppo.num_iterations();
    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(iterations) };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} it  {msg}  (eta {eta})",
        )
        .expect("template")
        .progress_chars("=> "),
    );
    bar.set_position(learner.iteration);
    let episode_ticks = u64::from(scenario.control.episode_ticks.max(1));
    let mut io_error = None;
    let mut ckpt_error = None;
    let _ = algorithm(
        &mut env,
        learner,
        &mut |m, _| {
            if let Err(e) = writeln!(csv, "{}", m.csv_row()) {
                io_error.get_or_insert(e);
            }
            bar.inc(1);
            bar.set_message(format!(
                "ep {:>5}  return {:>8.2}  rssi {:>7.2} dBm  {:>5.0} steps/s",
                m.global_step / episode_ticks,
                m.episodic_return.unwrap_or(f64::NAN),
                m.mean_rssi_dbm.unwrap_or(f64::NAN),
                m.sps
            ));
        },
        &mut |l, env| {
            let train_s = earlier_s + start.elapsed().as_secs_f64();
            if let Err(e) = write_atomic_checkpoint(out, l, save_env, env, train_s) {
                ckpt_error.get_or_insert(e);
            }
            if args.quiet {
                eprintln!("checkpoint at iteration {} / {iterations}", l.iteration);
            }
        },
    );
    bar.finish();
    if let Some(e) = io_error {
        return Err(e.into());
    }
    if let Some(e) = ckpt_error {
        return Err(e);
    }
    Ok(earlier_s + start.elapsed().as_secs_f64())
}
