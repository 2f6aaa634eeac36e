//! A run folder's layout: `args.toml` (every setting of `train`, reusable with
//! `--config`), the checkpoint folder (replaced atomically, with the training seconds
//! spent to reach it), the seconds files and [`TRAINED_MARKER`]; reading a run back
//! ([`load_run_args`], [`load_run`] into a [`TrainedRun`]: its networks, image and
//! commanders); `eval/eval.json`'s summaries ([`summary`]). The bottom of the
//! subcommands: it imports none of them.

pub mod summary;

use std::fs;
use std::path::Path;

use anyhow::{Context, bail};
use burn::prelude::*;
use tessera_firmware_sim::control_loop::Commander;
use tessera_shared::Scenario;
use tessera_shared::image::{ImageOptions, NetworkWeights, Quantization, write_image};

use crate::algos::allocator_q::QAllocator;
use crate::algos::central_ppo;
use crate::algos::mappo;
use crate::algos::ppo::Learner;
use crate::args::{ImageSigningArgs, TrainArgs, TrainMethod, config_flags, tracked_scenario};
use crate::checkpoint;
use crate::commander::{Allocation, CentralCommander, TrainedCommander};
use crate::nets::critic::{Critic, EntityCritic, MlpCritic};

/// The first line of every `args.toml`.
const ARGS_TOML_HEADER: &str = "# tessera-train train settings (reusable with --config)\n";

/// Every effective setting of `train` as TOML (what `--config` reads back): [`TrainArgs`]
/// serialized, under a one-line comment.
pub fn args_toml(args: &TrainArgs) -> anyhow::Result<String> {
    Ok(format!("{ARGS_TOML_HEADER}{}", toml::to_string(args)?))
}

/// Reads a run's `args.toml` back into [`TrainArgs`].
pub fn load_run_args(run: &Path) -> anyhow::Result<TrainArgs> {
    let path = run.join("args.toml");
    let text =
        fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    TrainArgs::parse_flags(config_flags(&text, None, None)?)
}

/// Everything a finished (or checkpointed) run holds.
pub struct TrainedRun {
    /// Its settings.
    pub args: TrainArgs,
    /// Its scenario.
    pub scenario: Scenario,
    /// The trained networks.
    pub policy: TrainedPolicy,
}

/// The networks of a run, by method family.
pub enum TrainedPolicy {
    /// `allocator`, `no-compat`, `random`: per-segment actors (+ the learned allocator).
    Hierarchical {
        /// The low level.
        learner: Box<Learner<EntityCritic>>,
        /// The allocator (`allocator`, `no-compat`).
        allocator: Option<Box<QAllocator>>,
    },
    /// `no-allocator`: the single central actor and its critic.
    Central {
        /// The central learner.
        learner: Box<Learner<MlpCritic>>,
    },
}

/// A fresh allocator of `args`' settings for `scenario`.
pub(crate) fn fresh_allocator(
    args: &TrainArgs,
    scenario: &Scenario,
    device: &Device,
) -> QAllocator {
    QAllocator::new(
        args.allocator.clone(),
        args.method == TrainMethod::Allocator,
        args.ppo.gamma,
        scenario.user_count(),
        scenario.segment_count(),
        device,
    )
}

fn load_checkpoint<C: Critic>(template: Learner<C>, dir: &Path) -> anyhow::Result<Learner<C>> {
    checkpoint::load(template, dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))
}

/// Loads `run/checkpoint` onto `device`.
pub fn load_run(run: &Path, device: &Device) -> anyhow::Result<TrainedRun> {
    let args = load_run_args(run)?;
    let scenario = tracked_scenario(&args.scenario, args.loc_sigma, args.track_fixes)?;
    let dir = run.join("checkpoint");
    let (hidden, log_std, seed) = (args.critic_hidden, args.init_log_std, args.ppo.seed);
    let policy = match args.method {
        TrainMethod::NoAllocator => {
            let central = &args.central;
            let template = central_ppo::learner(&scenario, central, hidden, log_std, device, seed);
            TrainedPolicy::Central { learner: Box::new(load_checkpoint(template, &dir)?) }
        }
        method => {
            let features = args.effective_low_level().critic_features();
            let template = mappo::learner(&scenario, hidden, features, log_std, device, seed);
            let learner = Box::new(load_checkpoint(template, &dir)?);
            let allocator = match method {
                TrainMethod::Random => None,
                _ => Some(Box::new(
                    fresh_allocator(&args, &scenario, device)
                        .load(&dir)
                        .map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?,
                )),
            };
            TrainedPolicy::Hierarchical { learner, allocator }
        }
    };
    Ok(TrainedRun { args, scenario, policy })
}

impl TrainedRun {
    /// The image weights and options (`compat_prior` for `allocator`, α = α(t) at the end).
    ///
    /// # Errors
    /// For `no-allocator`, whose central actor has no place in the image, and for
    /// `random`, which learned no allocator (an image would carry an untrained one, so the
    /// device would not run what was trained).
    pub fn image(&self, quantization: Quantization) -> anyhow::Result<Vec<u8>> {
        self.signed_image(quantization, &ImageSigningArgs::default())
    }

    /// [`TrainedRun::image`], signed with `signing.signing_key` (read from its file) and
    /// carrying `signing.security_counter`.
    ///
    /// # Errors
    /// As [`TrainedRun::image`], and when the key file cannot be read.
    pub fn signed_image(
        &self,
        quantization: Quantization,
        signing: &ImageSigningArgs,
    ) -> anyhow::Result<Vec<u8>> {
        let TrainedPolicy::Hierarchical { learner, allocator } = &self.policy else {
            bail!(
                "`no-allocator` has no flash image: the device runs one 9-input policy per \
                 segment, this method one central actor (evaluate it with `eval --run`)"
            );
        };
        let Some(allocator) = allocator else {
            bail!(
                "`random` has no flash image: it learned no allocator (its allocations are \
                 uniform draws the device does not make), so an image would carry an \
                 untrained one (evaluate it with `eval --run`)"
            );
        };
        let weights = NetworkWeights {
            allocator: allocator.net.valid().export(),
            policies: learner.actors.iter().map(|a| a.valid().export()).collect(),
        };
        let alpha = allocator.alpha();
        let key = signing
            .signing_key
            .as_deref()
            .map(tessera_firmware_sim::keys::read_signing_key)
            .transpose()?;
        let options = ImageOptions {
            quantization,
            compat_prior: self.args.method == TrainMethod::Allocator,
            compat_alpha: alpha,
            tracking_step_m: self.args.low_level.tracking_step_m,
            security_counter: signing.security_counter,
            signing_key: key.as_ref(),
        };
        write_image(&self.scenario, &weights, &options).map_err(|e| anyhow::anyhow!("image: {e}"))
    }

    /// The trainer-side commander of this run (burn networks, deterministic).
    pub fn commander(&self, eval_seed: u64) -> Box<dyn Commander> {
        match &self.policy {
            TrainedPolicy::Hierarchical { learner, allocator } => {
                Box::new(self.trained_commander(allocator.as_deref(), learner, eval_seed))
            }
            TrainedPolicy::Central { learner } => {
                let actor = learner.actors[0].valid();
                let central = self.args.central;
                Box::new(CentralCommander::new(&self.scenario, actor, central, &Device::flex()))
            }
        }
    }

    /// The commander of a hierarchical run (`None` for `no-allocator`).
    pub fn hierarchical_commander(&self, eval_seed: u64) -> Option<TrainedCommander> {
        let (allocator, learner) = self.hierarchical()?;
        Some(self.trained_commander(allocator, learner, eval_seed))
    }

    fn trained_commander(
        &self,
        allocator: Option<&QAllocator>,
        learner: &Learner<EntityCritic>,
        eval_seed: u64,
    ) -> TrainedCommander {
        let actors = learner.actors.iter().map(|a| a.valid()).collect();
        let allocation = match allocator {
            Some(a) => Allocation::Learned { net: Box::new(a.net.valid()), prior: a.prior() },
            None => TrainedCommander::random_allocation(eval_seed),
        };
        let name = self.args.method.name();
        let g = self.args.low_level.tracking_step_m;
        TrainedCommander::new(name, &self.scenario, actors, allocation, g, &Device::flex())
    }

    /// The allocator and the per-segment actors (`None` for `no-allocator`).
    pub fn hierarchical(&self) -> Option<(Option<&QAllocator>, &Learner<EntityCritic>)> {
        match &self.policy {
            TrainedPolicy::Hierarchical { learner, allocator } => {
                Some((allocator.as_deref(), learner))
            }
            TrainedPolicy::Central { .. } => None,
        }
    }
}

/// The file of a checkpoint holding the training seconds spent to reach it, over every
/// attempt (so a resumed run's total counts a killed attempt up to its last checkpoint).
pub(crate) const CHECKPOINT_TRAIN_SECONDS: &str = "train_s.txt";

/// Writes `seconds` to `path` as the shortest decimal that reads back to the same `f64`:
/// never rounded, so a resumed run adds every attempt's time without loss (however short
/// an attempt was) and the report's train wall times are the measured ones.
pub fn write_seconds(path: &Path, seconds: f64) -> std::io::Result<()> {
    fs::write(path, format!("{seconds}\n"))
}

/// Reads a file written by [`write_seconds`] (`None` when it is missing or not a number).
pub fn read_seconds(path: &Path) -> Option<f64> {
    fs::read_to_string(path).ok()?.trim().parse().ok()
}

/// Replaces `out/checkpoint` atomically by `learner`'s checkpoint, `save_env`'s files
/// and the training seconds `train_s`.
pub(crate) fn write_atomic_checkpoint<C: Critic, E>(
    out: &Path,
    learner: &Learner<C>,
    save_env: &dyn Fn(&E, &Path) -> anyhow::Result<()>,
    env: &E,
    train_s: f64,
) -> anyhow::Result<()> {
    tessera_firmware_sim::atomic_write::replace_dir(&out.join("checkpoint"), |tmp| {
        checkpoint::save(learner, tmp).map_err(|e| anyhow::anyhow!("checkpoint: {e}"))?;
        save_env(env, tmp)?;
        write_seconds(&tmp.join(CHECKPOINT_TRAIN_SECONDS), train_s)?;
        Ok(())
    })
}

/// The file `train` writes last: the training wall time in seconds, summed over every
/// attempt of a resumed run (a killed attempt up to its last checkpoint). Its presence
/// means the run is complete (`policy.tsrf` — none for `no-allocator` — and `curve.png` are written).
pub const TRAINED_MARKER: &str = "wall_time_s.txt";

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    use tessera_firmware_sim::rt::TileModel;

    use crate::algos::allocator_q::{AllocatorArgs, CompatSchedule};
    use crate::algos::central_ppo::{CentralArgs, CentralExpert, CentralFrame};
    use crate::algos::ppo::PpoArgs;
    use crate::envs::reflector::LowLevelArgs;

    fn temp(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("tessera-run-dir-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Every field of `train`'s settings at a value other than its default. The literals
    /// name every field, so a new setting does not compile here until it is given one.
    fn every_setting_changed() -> TrainArgs {
        TrainArgs {
            scenario: "conference-4ue".into(),
            method: TrainMethod::NoAllocator,
            episodes: 64,
            reward_exponent: 3.5,
            loc_sigma: Some(0.3),
            track_fixes: true,
            tile_model: TileModel::GeometricOptics,
            installation: tessera_firmware_sim::world::InstallationPreset::Hobby,
            critic_hidden: 96,
            init_log_std: -1.25,
            out: Some(PathBuf::from("runs/somewhere else")),
            config: Some(PathBuf::from("base.toml")),
            checkpoint_every: 3,
            resume: true,
            quiet: true,
            ppo: PpoArgs {
                seed: 7,
                total_timesteps: 1234,
                learning_rate: 6e-4,
                num_envs: 3,
                num_steps: 17,
                anneal_lr: true,
                gamma: 0.95,
                gae_lambda: 0.8,
                num_minibatches: 4,
                update_epochs: 10,
                norm_adv: false,
                clip_coef: 0.3,
                clip_vloss: false,
                ent_coef: 1e-3,
                vf_coef: 0.5,
                max_grad_norm: 0.75,
                target_kl: Some(0.02),
                reward_scale: 0.1,
                imitation_iterations: 100,
                imitation_coef: 10.0,
                fused_update: true,
            },
            allocator: AllocatorArgs {
                allocator_lr: 3e-4,
                allocator_epochs: 2,
                proposal_coef: 0.25,
                epsilon_start: 0.5,
                epsilon_end: 0.05,
                epsilon_decay_episodes: 500,
                compat_threshold_episodes: 800,
                compat_schedule: CompatSchedule::Linear,
                proposal_samples: 16,
            },
            low_level: LowLevelArgs {
                tracking_step_m: 20.0,
                segment_reward: true,
                critic_sees_allocation: true,
            },
            central: CentralArgs {
                central_frame: CentralFrame::RelativeCompat,
                central_step_m: 1.5,
                central_expert: CentralExpert::SlotMap,
                central_sort_margin_m: 0.75,
            },
            signing: ImageSigningArgs {
                signing_key: Some(PathBuf::from("signing.key")),
                security_counter: 9,
            },
        }
    }

    #[test]
    fn args_toml_round_trips_every_setting() {
        let defaults = TrainArgs::parse_flags([]).unwrap();
        let args = every_setting_changed();
        let dir = temp("round-trip");
        fs::write(dir.join("args.toml"), args_toml(&args).unwrap()).unwrap();
        let back = load_run_args(&dir).unwrap();
        // What a run does not record: how this invocation was started, the key, and the
        // step count `train` derives from `--episodes`.
        let expected = TrainArgs {
            config: defaults.config.clone(),
            resume: defaults.resume,
            quiet: defaults.quiet,
            signing: defaults.signing.clone(),
            ppo: PpoArgs { total_timesteps: defaults.ppo.total_timesteps, ..args.ppo.clone() },
            ..args.clone()
        };
        assert_eq!(back, expected);
        // Every recorded field really differs from its default (else the check is void).
        let (a, d) =
            (toml::Table::try_from(&expected).unwrap(), toml::Table::try_from(&defaults).unwrap());
        for (key, value) in &a {
            assert_ne!(d.get(key), Some(value), "`{key}` is at its default");
        }
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn enums_are_written_by_their_command_line_names() {
        use clap::ValueEnum;
        fn check<T: ValueEnum + serde::Serialize>() {
            for v in T::value_variants() {
                let name = v.to_possible_value().unwrap().get_name().to_string();
                assert_eq!(toml::Value::try_from(v).unwrap(), toml::Value::String(name));
            }
        }
        check::<TrainMethod>();
        check::<CompatSchedule>();
        check::<CentralFrame>();
        let mut args = TrainArgs::parse_flags([]).unwrap();
        for model in TileModel::value_variants() {
            args.tile_model = *model;
            let table: toml::Table = args_toml(&args).unwrap().parse().unwrap();
            assert_eq!(table["tile_model"].as_str(), Some(model.to_string().as_str()));
        }
    }

    /// `args.toml` files written by the hand-kept writer this one replaced (copies from
    /// `runs/methods/`, three generations of settings) load as before, and the file written
    /// from them holds every flag they held, with the same value.
    #[test]
    fn args_toml_files_of_earlier_runs_still_load() {
        let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/args");
        let mut files: Vec<PathBuf> =
            fs::read_dir(&fixtures).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        assert!(files.len() >= 3, "{files:?}");
        for file in files {
            let old = fs::read_to_string(&file).unwrap();
            let dir = temp("earlier");
            fs::write(dir.join("args.toml"), &old).unwrap();
            let args = load_run_args(&dir).unwrap();
            let new = args_toml(&args).unwrap();
            fs::write(dir.join("args.toml"), &new).unwrap();
            assert_eq!(load_run_args(&dir).unwrap(), args, "{}", file.display());
            let new_flags = config_flags(&new, None, None).unwrap();
            for flag in config_flags(&old, None, None).unwrap() {
                assert!(new_flags.contains(&flag), "{}: {flag} not in\n{new}", file.display());
            }
            let _ = fs::remove_dir_all(&dir);
        }
    }

    #[test]
    fn seconds_files_read_back_exactly() {
        let dir = std::env::temp_dir().join(format!("tessera-cli-seconds-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("train_s.txt");
        // A fast iteration (well below the 0.05 s a one-decimal file would round away), a
        // sum with no short decimal form, and a long run.
        for s in [0.012_345_678_901_234_567, 0.1 + 0.2, 1e-9, 679.180_442_935_001, 1e6 / 7.0] {
            write_seconds(&path, s).unwrap();
            assert_eq!(read_seconds(&path), Some(s), "{:?}", fs::read_to_string(&path));
        }
        fs::write(&path, "not a number\n").unwrap();
        assert_eq!(read_seconds(&path), None);
        assert_eq!(read_seconds(&dir.join("missing.txt")), None);
        let _ = fs::remove_dir_all(&dir);
    }
}
