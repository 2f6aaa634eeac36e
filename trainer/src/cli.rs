//! `tessera-train`: `train`, `eval`, `export`, `bench`.
//!
//! - `train --scenario S --method M` trains into `runs/{scenario}__{method}__{seed}`:
//!   `args.toml` (every setting, reusable with `--config`), `metrics.csv`, `curve.png`,
//!   `checkpoint/` every `--checkpoint-every` iterations, `policy.tsrf` at the end.
//!   `--resume` continues from `checkpoint/` (metrics rows after it are dropped and
//!   recomputed; the continuation is identical to an uninterrupted run).
//! - `eval` runs the evaluation protocol (`firmware_sim::control_loop::run`, servo
//!   dynamics included) for a trained run (`--run DIR`, the burn networks) and the
//!   reference methods; JSON + CSV with the simulator's summary keys.
//! - `export --run DIR` writes the flash image (f32, or `--int8`).
//! - `bench` measures environment steps/s and the update time of one iteration.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use burn::prelude::*;
use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::Value;
use tessera_firmware_sim::control_loop::{
    Commander, Method, RunConfig, RunResult, commander_for, run,
};
use tessera_firmware_sim::report::run_report::{summary_json, write_ticks_csv};
use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};
use tessera_shared::Scenario;
use tessera_shared::image::{ImageOptions, NetworkWeights, Quantization, write_image};

use crate::algos::allocator_q::{AllocatorArgs, QAllocator};
#[cfg(test)]
use crate::algos::central_ppo::CentralFrame;
use crate::algos::central_ppo::{self, CentralArgs, CentralEnv, SystemRewardTap};
use crate::algos::mappo;
use crate::algos::ppo::{Learner, PpoArgs};
use crate::checkpoint;
use crate::commander::{Allocation, CentralCommander, LowLevel, TrainedCommander};
use crate::envs::VecEnv;
use crate::envs::reflector::{EnvConfig, LowLevelArgs, RandomAllocation, ReflectorEnv};
use crate::metrics::Metrics;
use crate::nets::critic::{Critic, EntityCritic, MlpCritic};

/// The command line.
#[derive(Parser, Debug)]
#[command(name = "tessera-train", version, about = "Train, evaluate and export Tessera policies")]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Train a method on a scenario.
    Train(Box<TrainArgs>),
    /// Run the evaluation protocol.
    Eval(EvalArgs),
    /// Write the flash image of a trained run.
    Export(ExportArgs),
    /// Environment steps/s and update time per iteration.
    Bench(Box<BenchArgs>),
    /// Run a preset's experiments (resumable, shardable).
    Sweep(crate::sweep::SweepArgs),
    /// `RESULTS.md` and `results.json` from a sweep's outputs.
    Report(crate::report::ReportArgs),
}

/// The learned methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TrainMethod {
    /// HMARL: learned allocator with the compatibility prior + MAPPO focal points.
    Allocator,
    /// The allocator without the prior (α ≡ 0).
    NoCompat,
    /// Uniform random allocation + MAPPO focal points.
    Random,
    /// One centralized PPO agent on the global state moving all 3L focal coordinates
    /// (no allocation, no per-segment agents; no device image).
    NoAllocator,
}

impl TrainMethod {
    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Allocator => "allocator",
            Self::NoCompat => "no-compat",
            Self::Random => "random",
            Self::NoAllocator => "no-allocator",
        }
    }
}

/// `train`'s settings. Every flag can also come from `--config FILE.toml`
/// (`key = value` with the flag's name); flags given on the command line win.
#[derive(Args, Clone, Debug)]
pub struct TrainArgs {
    /// Scenario preset name or TOML path.
    #[arg(long, default_value = "conference-2ue")]
    pub scenario: String,
    /// Method to train.
    #[arg(long, value_enum, default_value_t = TrainMethod::Allocator)]
    pub method: TrainMethod,
    /// Episodes to train for (all environments together; × episode length = steps).
    #[arg(long, default_value_t = 3200)]
    pub episodes: u64,
    /// Path-loss exponent n of the reward (0..=4).
    #[arg(long, default_value_t = 2.0)]
    pub reward_exponent: f32,
    /// Localization σ per horizontal axis, metres (default: the scenario's).
    #[arg(long)]
    pub loc_sigma: Option<f32>,
    /// The device knows σ: the run's scenario declares `localization.sigma_m = σ`, so the
    /// controller (and training's device state) track the fixes with the Kalman gain of
    /// `tessera_shared::tracking` instead of holding the last one. Deploy such a policy
    /// with a scenario that declares the same σ.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub track_fixes: bool,
    /// Tile model of the training tracer.
    #[arg(long, value_enum, default_value_t = TileModel::PhysicalOptics)]
    pub tile_model: TileModel,
    /// Hidden width of the centralized critic's value MLP.
    #[arg(long, default_value_t = 128)]
    pub critic_hidden: usize,
    /// Initial log-std of the actors' pre-tanh Gaussian (0: σ = 1).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub init_log_std: f32,
    /// Output folder (default `runs/{scenario}__{method}__{seed}`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// TOML file with any of these flags (`episodes = 800`); flags override it. A table
    /// named after a method (`[no-allocator]`) holds settings for that method only.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Checkpoint every this many iterations.
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: u64,
    /// Continue from `OUT/checkpoint`.
    #[arg(long, default_value_t = false)]
    pub resume: bool,
    /// No progress bar (logs a line per checkpoint instead).
    #[arg(long, default_value_t = false)]
    pub quiet: bool,
    /// PPO (low level).
    #[command(flatten)]
    pub ppo: PpoArgs,
    /// Allocator (high level).
    #[command(flatten)]
    pub allocator: AllocatorArgs,
    /// Low level: action form, reward, critic input.
    #[command(flatten)]
    pub low_level: LowLevelArgs,
    /// `no-allocator`: the central agent's input and step.
    #[command(flatten)]
    pub central: CentralArgs,
    /// Signing of the `policy.tsrf` written at the end (as `export`'s; not written to
    /// `args.toml`: the key is not a training setting).
    #[command(flatten)]
    pub signing: ImageSigningArgs,
}

impl TrainArgs {
    /// The low-level settings this method trains with: `no-allocator` has no segment
    /// agents and no allocation, so it always takes the paper's action and critic.
    pub fn effective_low_level(&self) -> LowLevelArgs {
        match self.method {
            TrainMethod::NoAllocator => LowLevelArgs::default(),
            _ => self.low_level,
        }
    }

    /// The output folder.
    pub fn out_dir(&self, scenario: &Scenario) -> PathBuf {
        self.out.clone().unwrap_or_else(|| {
            PathBuf::from(format!(
                "runs/{}__{}__{}",
                scenario.name.as_str(),
                self.method.name(),
                self.ppo.seed
            ))
        })
    }
}

/// `eval`'s settings.
#[derive(Args, Clone, Debug)]
pub struct EvalArgs {
    /// A trained run folder (its `args.toml` and `checkpoint/`); adds its method.
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// Scenario (when no `--run`).
    #[arg(long, default_value = "conference-2ue")]
    pub scenario: String,
    /// Reference methods to add: heuristic, oracle, static, none (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "heuristic,static,none")]
    pub compare: Vec<String>,
    /// Evaluation seeds (comma separated).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    pub seeds: Vec<u64>,
    /// Localization σ, metres (default: the scenario's).
    #[arg(long)]
    pub loc_sigma: Option<f32>,
    /// With `--run` of a hierarchical method M: also evaluate the two halves of the
    /// heuristic swapped in — `M+on-user` (M's allocations, every focal point on its user)
    /// and `greedy+M` (the heuristic's greedy allocation, M's focal-point actors).
    #[arg(long, default_value_t = false)]
    pub decompose: bool,
    /// With `--run` of `allocator` / `no-compat`: also evaluate it deciding with the
    /// compatibility prior at this weight α (the image keeps α(t) at the end of training,
    /// 0 after the threshold) as `M@alpha{α}`.
    #[arg(long)]
    pub compat_alpha: Option<f32>,
    /// The reference methods' device knows σ and tracks the fixes (see `train
    /// --track-fixes`; a `--run` keeps its own setting).
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub track_fixes: bool,
    /// Tile model of the evaluation tracer.
    #[arg(long, value_enum, default_value_t = TileModel::PhysicalOptics)]
    pub tile_model: TileModel,
    /// Output folder (default `RUN/eval` or `runs/eval`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `export`'s settings.
#[derive(Args, Clone, Debug)]
pub struct ExportArgs {
    /// A trained run folder.
    #[arg(long)]
    pub run: PathBuf,
    /// Image file (default `RUN/policy.tsrf`, or `RUN/policy-int8.tsrf`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// int8 weight matrices.
    #[arg(long, default_value_t = false)]
    pub int8: bool,
    /// Signing and anti-rollback settings of the image.
    #[command(flatten)]
    pub signing: ImageSigningArgs,
}

/// How an exported image is signed (`export`, and `train` for its `policy.tsrf`).
#[derive(Args, Clone, Debug, Default)]
pub struct ImageSigningArgs {
    /// Sign the image with this Ed25519 key file (`tessera-sim keygen` writes one:
    /// `DIR/signing.key`, 64 hex digits); a device provisioned with the public half
    /// (`tessera-sim deploy|run --public-key`) boots only images it signed.
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// The image's anti-rollback security counter (signed with it): a provisioned device
    /// refuses an image whose counter is below that of the image it activated last.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub security_counter: u32,
}

/// `bench`'s settings.
#[derive(Args, Clone, Debug)]
pub struct BenchArgs {
    /// Scenario preset name or TOML path.
    #[arg(long, default_value = "conference-2ue")]
    pub scenario: String,
    /// Tile model.
    #[arg(long, value_enum, default_value_t = TileModel::PhysicalOptics)]
    pub tile_model: TileModel,
    /// Environment steps (per environment) to time.
    #[arg(long, default_value_t = 200)]
    pub steps: usize,
    /// Hidden width of the critic's value MLP.
    #[arg(long, default_value_t = 128)]
    pub critic_hidden: usize,
    /// PPO settings of the timed iteration.
    #[command(flatten)]
    pub ppo: PpoArgs,
}

/// Parses `argv`, expanding `train --config FILE` into flags placed before the command
/// line's own (so those override the file; see [`config_flags`] for the file's method
/// tables).
pub fn parse(argv: Vec<String>) -> anyhow::Result<Cli> {
    let mut argv = argv;
    if argv.get(1).map(String::as_str) == Some("train")
        && let Some(i) = argv.iter().position(|a| a == "--config" || a.starts_with("--config="))
    {
        let path = match argv[i].split_once('=') {
            Some((_, p)) => p.to_string(),
            None => argv.get(i + 1).cloned().context("--config needs a file")?,
        };
        let text = fs::read_to_string(&path).with_context(|| format!("cannot read {path}"))?;
        let method = command_line_value(&argv[2..], "--method");
        let scenario = command_line_value(&argv[2..], "--scenario");
        let flags = config_flags(&text, method.as_deref(), scenario.as_deref())
            .with_context(|| format!("in {path}"))?;
        argv.splice(2..2, flags);
    }
    use clap::{CommandFactory, FromArgMatches};
    let matches = Cli::command().args_override_self(true).try_get_matches_from(argv)?;
    Ok(Cli::from_arg_matches(&matches)?)
}

/// The last `FLAG V` / `FLAG=V` of `args`.
fn command_line_value(args: &[String], flag: &str) -> Option<String> {
    let mut value = None;
    for (i, a) in args.iter().enumerate() {
        if a == flag {
            value = args.get(i + 1).cloned();
        } else if let Some(v) = a.strip_prefix(flag).and_then(|v| v.strip_prefix('=')) {
            value = Some(v.to_string());
        }
    }
    value
}

/// A `train` config as `--key=value` flags (`_` read as `-`): the top-level `key = value`
/// lines, then the keys of the table named after the run's method (e.g. `[no-allocator]`),
/// which override them for that method only, then the keys of that table's sub-table
/// named after the run's scenario (e.g. `[no-allocator.conference-2ue]`), for that method
/// on that scenario only. The method is `method` (the command line's), else the file's
/// `method`, else `allocator`; the scenario is `scenario`, else the file's. A table naming
/// no method is an error.
fn config_flags(
    text: &str,
    method: Option<&str>,
    scenario: Option<&str>,
) -> anyhow::Result<Vec<String>> {
    let table: toml::Table = text.parse()?;
    let file_value = |key: &str| table.get(key).and_then(toml::Value::as_str);
    let method = method.or(file_value("method")).unwrap_or(TrainMethod::Allocator.name());
    let scenario = scenario.or(file_value("scenario"));
    let mut out = Vec::new();
    let mut method_table = None;
    for (k, v) in &table {
        if let toml::Value::Table(t) = v {
            if TrainMethod::from_str(k, false).is_err() {
                let names: Vec<&str> =
                    TrainMethod::value_variants().iter().map(|m| m.name()).collect();
                bail!("`[{k}]`: tables name the method they apply to ({})", names.join(", "));
            }
            if k == method {
                method_table = Some(t);
            }
            continue;
        }
        push_flag(&mut out, k, v)?;
    }
    let mut scenario_table = None;
    for (k, v) in method_table.into_iter().flatten() {
        if let toml::Value::Table(t) = v {
            if scenario == Some(k.as_str()) {
                scenario_table = Some(t);
            }
            continue;
        }
        push_flag(&mut out, k, v).with_context(|| format!("in [{method}]"))?;
    }
    for (k, v) in scenario_table.into_iter().flatten() {
        let at = || format!("in [{method}.{}]", scenario.unwrap_or_default());
        push_flag(&mut out, k, v).with_context(at)?;
    }
    Ok(out)
}

/// Appends `--key=value` for one scalar config line (`config` and `resume` are skipped).
fn push_flag(out: &mut Vec<String>, k: &str, v: &toml::Value) -> anyhow::Result<()> {
    let key = k.replace('_', "-");
    if key == "config" || key == "resume" {
        return Ok(());
    }
    let value = match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => f.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        other => bail!("`{k}`: unsupported value {other}"),
    };
    out.push(format!("--{key}={value}"));
    Ok(())
}

/// Every effective setting of `train` as TOML (what `--config` reads back).
pub(crate) fn args_toml(args: &TrainArgs) -> anyhow::Result<String> {
    use clap::CommandFactory;
    let cmd = Cli::command();
    let train = cmd.find_subcommand("train").context("train subcommand")?;
    let mut out = String::from("# tessera-train train settings (reusable with --config)\n");
    let dbg = |id: &str| -> Option<String> {
        Some(match id {
            "scenario" => format!("{:?}", args.scenario),
            "method" => format!("{:?}", args.method.name()),
            "episodes" => args.episodes.to_string(),
            "reward_exponent" => args.reward_exponent.to_string(),
            "loc_sigma" => args.loc_sigma?.to_string(),
            "track_fixes" => args.track_fixes.to_string(),
            "tile_model" => format!("{:?}", args.tile_model.to_string()),
            "critic_hidden" => args.critic_hidden.to_string(),
            "init_log_std" => args.init_log_std.to_string(),
            "out" => format!("{:?}", args.out.as_ref()?.display().to_string()),
            "checkpoint_every" => args.checkpoint_every.to_string(),
            _ => return None,
        })
    };
    for arg in train.get_arguments() {
        let id = arg.get_id().as_str();
        if let Some(v) = dbg(id) {
            out.push_str(&format!("{id} = {v}\n"));
        }
    }
    let p = &args.ppo;
    let a = &args.allocator;
    out.push_str(&format!(
        "seed = {}\nlearning_rate = {}\nnum_envs = {}\nnum_steps = {}\nanneal_lr = {}\n\
         gamma = {}\ngae_lambda = {}\nnum_minibatches = {}\nupdate_epochs = {}\nnorm_adv = {}\n\
         clip_coef = {}\nclip_vloss = {}\nent_coef = {}\nvf_coef = {}\nmax_grad_norm = {}\n\
         reward_scale = {}\n",
        p.seed,
        p.learning_rate,
        p.num_envs,
        p.num_steps,
        p.anneal_lr,
        p.gamma,
        p.gae_lambda,
        p.num_minibatches,
        p.update_epochs,
        p.norm_adv,
        p.clip_coef,
        p.clip_vloss,
        p.ent_coef,
        p.vf_coef,
        p.max_grad_norm,
        p.reward_scale
    ));
    if let Some(kl) = p.target_kl {
        out.push_str(&format!("target_kl = {kl}\n"));
    }
    out.push_str(&format!(
        "imitation_iterations = {}\nimitation_coef = {}\n",
        p.imitation_iterations, p.imitation_coef
    ));
    out.push_str(&format!(
        "allocator_lr = {}\nallocator_epochs = {}\nproposal_coef = {}\nepsilon_start = {}\n\
         epsilon_end = {}\nepsilon_decay_episodes = {}\ncompat_threshold_episodes = {}\n\
         compat_schedule = {:?}\nproposal_samples = {}\n",
        a.allocator_lr,
        a.allocator_epochs,
        a.proposal_coef,
        a.epsilon_start,
        a.epsilon_end,
        a.epsilon_decay_episodes,
        a.compat_threshold_episodes,
        a.compat_schedule.name(),
        a.proposal_samples
    ));
    let l = &args.low_level;
    out.push_str(&format!(
        "tracking_step_m = {}\nsegment_reward = {}\ncritic_sees_allocation = {}\n",
        l.tracking_step_m, l.segment_reward, l.critic_sees_allocation
    ));
    let c = &args.central;
    out.push_str(&format!(
        "central_frame = {:?}\ncentral_step_m = {}\n",
        c.central_frame.name(),
        c.central_step_m
    ));
    Ok(out)
}

/// Reads a run's `args.toml` back into [`TrainArgs`].
pub fn load_run_args(run: &Path) -> anyhow::Result<TrainArgs> {
    let path = run.join("args.toml");
    let text =
        fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut argv = vec!["tessera-train".to_string(), "train".to_string()];
    argv.extend(config_flags(&text, None, None)?);
    match parse(argv)?.command {
        Command::Train(a) => Ok(*a),
        _ => unreachable!("parsed as train"),
    }
}

fn world_for(scenario: &Scenario, model: TileModel) -> anyhow::Result<World> {
    World::new(scenario, TracerOptions::with_tile_model(model))
        .map_err(|e| anyhow::anyhow!("scenario `{}`: {e:?}", scenario.name.as_str()))
}

fn load_scenario(name: &str) -> anyhow::Result<Scenario> {
    Scenario::from_name_or_path(name).map_err(|e| anyhow::anyhow!("scenario `{name}`: {e:?}"))
}

/// `name`'s scenario; with `track_fixes` it declares `loc_sigma` (when given) as its
/// localization σ, which switches the device's fix tracking on.
fn tracked_scenario(
    name: &str,
    loc_sigma: Option<f32>,
    track_fixes: bool,
) -> anyhow::Result<Scenario> {
    let mut scenario = load_scenario(name)?;
    if let (true, Some(sigma)) = (track_fixes, loc_sigma) {
        scenario.localization.sigma_m = sigma;
        scenario.validate().map_err(|e| anyhow::anyhow!("--loc-sigma {sigma}: {e:?}"))?;
    }
    Ok(scenario)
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

fn fresh_allocator(args: &TrainArgs, scenario: &Scenario, device: &Device) -> QAllocator {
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
        write_image(&self.scenario, &weights, &options).map_err(|e| anyhow::anyhow!("image: {e:?}"))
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
const CHECKPOINT_TRAIN_SECONDS: &str = "train_s.txt";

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

fn write_atomic_checkpoint<C: Critic, E>(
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
    if ppo.imitation_iterations > 0 && args.method != TrainMethod::NoAllocator {
        bail!(
            "--imitation-iterations needs an expert to imitate; only `no-allocator` has one \
             (the heuristic's move), `{}` does not",
            args.method.name()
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
            let env = CentralEnv::new(inner, central);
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
        let kept: Vec<String> = fs::read_to_string(&metrics_path)
            .unwrap_or_default()
            .lines()
            .enumerate()
            .filter(|(i, line)| {
                *i == 0
                    || line
                        .split(',')
                        .next()
                        .and_then(|s| s.parse::<u64>().ok())
                        .is_some_and(|s| s <= learner.global_step)
            })
            .map(|(_, l)| l.to_string())
            .collect();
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

/// The training curve: episodic return and mean RSSI against episodes.
pub fn training_curve(metrics: &Path, png: &Path, episode_ticks: u64) -> anyhow::Result<()> {
    use plotters::prelude::*;
    use tessera_firmware_sim::report::font;
    let text = fs::read_to_string(metrics)?;
    let mut ret = Vec::new();
    let mut rssi = Vec::new();
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let Some(step) = c.first().and_then(|s| s.parse::<f64>().ok()) else { continue };
        let ep = step / episode_ticks as f64;
        if let Some(r) = c.get(1).and_then(|s| s.parse::<f64>().ok()) {
            ret.push((ep, r));
        }
        if let Some(r) = c.get(2).and_then(|s| s.parse::<f64>().ok()) {
            rssi.push((ep, r));
        }
    }
    if ret.is_empty() {
        bail!("{}: no finished episodes to plot", metrics.display());
    }
    font::register();
    let root = BitMapBackend::new(png, (960, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(360);
    let x_max = ret.last().map_or(1.0, |p| p.0).max(1.0);
    for (area, series, label) in
        [(&top, &ret, "episodic return (normalized reward)"), (&bottom, &rssi, "mean RSSI (dBm)")]
    {
        let lo = series.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let hi = series.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let pad = ((hi - lo) * 0.05).max(0.1);
        let mut chart = ChartBuilder::on(area)
            .caption(label, (font::FAMILY, 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))?;
        chart.configure_mesh().x_desc("episodes").label_style((font::FAMILY, 14)).draw()?;
        chart.draw_series(LineSeries::new(series.iter().copied(), &BLUE))?;
    }
    root.present()?;
    Ok(())
}

/// One evaluation: the result and its summary JSON (the simulator's keys + `seed`).
fn evaluate(
    world: &World,
    commander: &mut dyn tessera_firmware_sim::control_loop::Commander,
    seed: u64,
    loc_sigma: Option<f32>,
) -> anyhow::Result<(RunResult, Value)> {
    let mut cfg = RunConfig::evaluation(world, seed);
    if let Some(s) = loc_sigma {
        cfg.loc_sigma_m = s;
    }
    let result = run(world, commander, &cfg)?;
    let mut summary = summary_json(&result, None, "trainer evaluation");
    summary["seed"] = seed.into();
    summary["fix_tracking_gain"] = tessera_shared::tracking::gain_for(world.scenario()).into();
    Ok((result, summary))
}

/// Evaluates the trained run's burn networks (deterministic) on `seeds`.
pub fn eval_trained(
    trained: &TrainedRun,
    world: &World,
    seeds: &[u64],
    loc_sigma: Option<f32>,
) -> anyhow::Result<Vec<(RunResult, Value)>> {
    seeds
        .iter()
        .map(|&seed| evaluate(world, trained.commander(seed).as_mut(), seed, loc_sigma))
        .collect()
}

/// `eval`: writes `eval.json` and one ticks CSV per (method, seed); returns the JSON.
pub fn eval(args: &EvalArgs) -> anyhow::Result<Value> {
    crate::validate::check_eval_args(args)?;
    let device = Device::flex().autodiff();
    let trained = args.run.as_deref().map(|r| load_run(r, &device)).transpose()?;
    let scenario = match &trained {
        Some(t) => t.scenario.clone(),
        None => tracked_scenario(&args.scenario, args.loc_sigma, args.track_fixes)?,
    };
    let world = world_for(&scenario, args.tile_model)?;
    let out = args.out.clone().unwrap_or_else(|| match &args.run {
        Some(r) => r.join("eval"),
        None => PathBuf::from("runs/eval"),
    });
    fs::create_dir_all(&out)?;
    let mut results = Vec::new();
    if let Some(t) = &trained {
        results.extend(eval_trained(t, &world, &args.seeds, args.loc_sigma)?);
        if args.decompose {
            let m = t.args.method.name();
            let hybrids = [
                (format!("{m}+on-user"), false, LowLevel::OnUser),
                (format!("greedy+{m}"), true, LowLevel::Learned),
            ];
            for (name, greedy, low) in hybrids {
                for &seed in &args.seeds {
                    let Some(c) = t.hierarchical_commander(seed) else {
                        bail!("--decompose: `{m}` has no allocation / focal-point split");
                    };
                    let mut c = c.hybrid(&name, greedy, low);
                    results.push(evaluate(&world, &mut c, seed, args.loc_sigma)?);
                }
            }
        }
        if let Some(alpha) = args.compat_alpha {
            let m = t.args.method.name();
            let Some((Some(_), _)) = t.hierarchical() else {
                bail!("--compat-alpha: `{m}` has no learned allocator");
            };
            for &seed in &args.seeds {
                let Some(c) = t.hierarchical_commander(seed) else {
                    bail!("--compat-alpha: `{m}` has no learned allocator");
                };
                let mut c = c.with_alpha(&format!("{m}@alpha{alpha}"), alpha);
                results.push(evaluate(&world, &mut c, seed, args.loc_sigma)?);
            }
        }
    }
    for name in args.compare.iter().filter(|s| !s.is_empty()) {
        let method: Method = name.parse().map_err(|e: String| anyhow::anyhow!(e))?;
        if method == Method::Policy {
            bail!("`policy` needs an image: use `tessera-sim run --image` or `--run` here");
        }
        for &seed in &args.seeds {
            let (mut commander, _) = commander_for(method, &scenario, None, None);
            results.push(evaluate(&world, commander.as_mut(), seed, args.loc_sigma)?);
        }
    }
    let mut summaries = Vec::new();
    for (result, summary) in &results {
        let seed = summary["seed"].as_u64().unwrap_or(0);
        write_ticks_csv(&out.join(format!("ticks_{}_{seed}.csv", result.method)), result)?;
        summaries.push(summary.clone());
    }
    let mut csv =
        String::from("method,seed,mean_rssi_dbm,std_rssi_dbm,angle_violations,focal_violations\n");
    for s in &summaries {
        csv.push_str(&format!(
            "{},{},{:.3},{:.3},{},{}\n",
            s["method"].as_str().unwrap_or(""),
            s["seed"],
            s["mean_rssi_dbm"].as_f64().unwrap_or(f64::NAN),
            s["std_rssi_dbm"].as_f64().unwrap_or(f64::NAN),
            s["angle_violations"],
            s["focal_violations"]
        ));
    }
    fs::write(out.join("eval.csv"), &csv)?;
    let json = Value::Array(summaries);
    fs::write(out.join("eval.json"), serde_json::to_string_pretty(&json)?)?;
    Ok(json)
}

/// `export`: writes the image, returns its path.
pub fn export(args: &ExportArgs) -> anyhow::Result<PathBuf> {
    let trained = load_run(&args.run, &Device::flex().autodiff())?;
    let q = if args.int8 { Quantization::Int8 } else { Quantization::F32 };
    let path = args.out.clone().unwrap_or_else(|| {
        args.run.join(if args.int8 { "policy-int8.tsrf" } else { "policy.tsrf" })
    });
    fs::write(&path, trained.signed_image(q, &args.signing)?)?;
    Ok(path)
}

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

/// Runs the parsed command; returns what to print.
pub fn execute(cli: Cli) -> anyhow::Result<String> {
    match cli.command {
        Command::Train(args) => {
            let out = train(&args)?;
            Ok(format!("trained {} into {}\n", args.method.name(), out.display()))
        }
        Command::Eval(args) => {
            let json = eval(&args)?;
            let mut s = String::new();
            for r in json.as_array().into_iter().flatten() {
                s.push_str(&format!(
                    "{:<10} seed {:>3}  {:>8.2} ± {:>5.2} dBm\n",
                    r["method"].as_str().unwrap_or(""),
                    r["seed"],
                    r["mean_rssi_dbm"].as_f64().unwrap_or(f64::NAN),
                    r["std_rssi_dbm"].as_f64().unwrap_or(f64::NAN)
                ));
            }
            Ok(s)
        }
        Command::Export(args) => Ok(format!("wrote {}\n", export(&args)?.display())),
        Command::Bench(args) => bench(&args),
        Command::Sweep(args) => crate::sweep::sweep(&args, &std::env::current_exe()?),
        Command::Report(args) => crate::report::report(&args),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn train_args(argv: &[&str]) -> TrainArgs {
        let argv = ["tessera-train", "train"].iter().chain(argv).map(|s| s.to_string()).collect();
        match parse(argv).expect("parse").command {
            Command::Train(a) => *a,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn config_file_settings_apply_and_flags_override_them() {
        let dir = std::env::temp_dir().join(format!("tessera-cli-config-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let file = dir.join("run.toml");
        fs::write(
            &file,
            "episodes = 800\nupdate_epochs = 10\nmethod = \"no-compat\"\nclip_vloss = false\n",
        )
        .unwrap();
        let f = file.display().to_string();
        let a = train_args(&["--config", &f, "--episodes", "64"]);
        assert_eq!((a.episodes, a.ppo.update_epochs, a.method), (64, 10, TrainMethod::NoCompat));
        assert!(!a.ppo.clip_vloss);
        // args.toml round-trips every setting.
        fs::write(dir.join("args.toml"), args_toml(&a).unwrap()).unwrap();
        let b = load_run_args(&dir).unwrap();
        assert_eq!(
            (b.episodes, b.method, b.ppo.update_epochs, b.ppo.clip_vloss),
            (64, a.method, 10, false)
        );
        assert_eq!(b.ppo, a.ppo);
        assert_eq!(b.allocator, a.allocator);
        let _ = fs::remove_dir_all(&dir);
        assert!(
            parse(vec![
                "tessera-train".into(),
                "train".into(),
                "--config".into(),
                "/nonexistent.toml".into()
            ])
            .is_err()
        );
    }

    #[test]
    fn a_method_table_applies_to_its_method_only() {
        let dir = std::env::temp_dir().join(format!("tessera-cli-tables-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let file = dir.join("run.toml");
        let text = "learning_rate = 0.0006\nupdate_epochs = 10\n\n[no-allocator]\n\
                    learning_rate = 0.0002\ncentral_frame = \"relative-compat\"\n";
        fs::write(&file, text).unwrap();
        let f = file.display().to_string();
        let hierarchical = train_args(&["--config", &f]);
        assert_eq!(hierarchical.ppo.learning_rate, 6e-4);
        assert_eq!(hierarchical.central, CentralArgs::default());
        for method in [&["--method", "no-allocator"][..], &["--method=no-allocator"]] {
            let central = train_args(&[&["--config", f.as_str()][..], method].concat());
            assert_eq!((central.ppo.learning_rate, central.ppo.update_epochs), (2e-4, 10));
            assert_eq!(central.central.central_frame, CentralFrame::RelativeCompat);
        }
        // The command line still overrides the table.
        let a =
            train_args(&["--config", &f, "--method", "no-allocator", "--learning-rate", "1e-3"]);
        assert_eq!(a.ppo.learning_rate, 1e-3);
        // The file's own method selects the table too; a table naming no method is refused.
        fs::write(&file, format!("method = \"no-allocator\"\n{text}")).unwrap();
        assert_eq!(train_args(&["--config", &f]).ppo.learning_rate, 2e-4);
        fs::write(&file, "[no-alocator]\nlearning_rate = 0.0002\n").unwrap();
        let argv = ["tessera-train", "train", "--config", &f].map(String::from).to_vec();
        let err = format!("{:#}", parse(argv).unwrap_err());
        assert!(err.contains("`[no-alocator]`: tables name the method"), "{err}");
        // A scenario's sub-table applies to that method on that scenario only, over the
        // method's table; the scenario is the command line's, else the file's.
        let text = "scenario = \"conference-4ue\"\n[no-allocator]\nimitation_iterations = 5\n\
                    learning_rate = 0.0002\n[no-allocator.conference-2ue]\n\
                    imitation_iterations = 100\n";
        fs::write(&file, text).unwrap();
        let run = |extra: &[&str]| {
            let a = train_args(
                &[&["--config", f.as_str(), "--method", "no-allocator"][..], extra].concat(),
            );
            (a.ppo.imitation_iterations, a.ppo.learning_rate)
        };
        assert_eq!(run(&[]), (5, 2e-4), "the file's scenario has no sub-table");
        assert_eq!(run(&["--scenario", "conference-2ue"]), (100, 2e-4));
        assert_eq!(run(&["--scenario=conference-2ue"]), (100, 2e-4));
        assert_eq!(
            train_args(&["--config", &f, "--scenario", "conference-2ue"]).ppo.imitation_iterations,
            0
        );
        let _ = fs::remove_dir_all(&dir);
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
