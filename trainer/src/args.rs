//! The settings of every `tessera-train` subcommand (`TrainArgs`, `EvalArgs`,
//! `ExportArgs`, `BenchArgs`; clap derive, one doc comment per flag), the `train --config`
//! file format (top-level keys, method tables, scenario sub-tables) and the scenario and
//! tracer world a setting names. Below every subcommand and [`crate::run_dir`]: it imports
//! none of them.

use std::fs;
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, FromArgMatches, ValueEnum};
use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};
use tessera_firmware_sim::world::{AsBuiltRoom, InstallationArgs, InstallationPreset};
use tessera_shared::Scenario;

use crate::algos::allocator_q::AllocatorArgs;
use crate::algos::central_ppo::CentralArgs;
use crate::algos::ppo::PpoArgs;
use crate::envs::reflector::LowLevelArgs;

/// The learned methods (serialized by their command-line names).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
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

/// Serializes a clap value enum by its command-line name (for types of other crates,
/// such as [`TileModel`], that have no `serde` derive).
fn value_name<T: ValueEnum, S: serde::Serializer>(
    value: &T,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    let name =
        value.to_possible_value().ok_or_else(|| serde::ser::Error::custom("a skipped value"))?;
    serializer.serialize_str(name.get_name())
}

/// `train`'s settings. Every flag can also come from `--config FILE.toml`
/// (`key = value` with the flag's name); flags given on the command line win.
///
/// Serialized (`serde`), it is a run's `args.toml`: every training setting under its
/// flag's name (`_` for `-`), enums by their command-line names; `--config`, `--resume`,
/// `--quiet` and the signing settings are not settings of the run and are left out.
#[derive(Args, Clone, Debug, PartialEq, serde::Serialize)]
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loc_sigma: Option<f32>,
    /// The device knows σ: the run's scenario declares `localization.sigma_m = σ`, so the
    /// controller (and training's device state) track the fixes with the Kalman gain of
    /// `tessera_shared::tracking` instead of holding the last one. Deploy such a policy
    /// with a scenario that declares the same σ.
    #[arg(long, default_value_t = false, action = clap::ArgAction::Set)]
    pub track_fixes: bool,
    /// Tile model of the training tracer.
    #[arg(long, value_enum, default_value_t = TileModel::PhysicalOptics)]
    #[serde(serialize_with = "value_name")]
    pub tile_model: TileModel,
    /// Train in rooms as built: every episode of every environment draws a new
    /// installation from this tolerance model (servo offsets, gains and backlash, panel
    /// poses, AP, walls; docs/TOLERANCES.md), for a policy robust by construction.
    /// `ideal` trains in the room exactly as modelled.
    #[arg(long, value_enum, default_value_t = InstallationPreset::Ideal)]
    #[serde(serialize_with = "value_name", skip_serializing_if = "InstallationPreset::is_ideal")]
    pub installation: InstallationPreset,
    /// Hidden width of the centralized critic's value MLP.
    #[arg(long, default_value_t = 128)]
    pub critic_hidden: usize,
    /// Initial log-std of the actors' pre-tanh Gaussian (0: σ = 1).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub init_log_std: f32,
    /// Output folder (default `runs/{scenario}__{method}__{seed}`).
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub out: Option<PathBuf>,
    /// TOML file with any of these flags (`episodes = 800`); flags override it. A table
    /// named after a method (`[no-allocator]`) holds settings for that method only.
    #[arg(long)]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// Checkpoint every this many iterations.
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: u64,
    /// Continue from `OUT/checkpoint`.
    #[arg(long, default_value_t = false)]
    #[serde(skip)]
    pub resume: bool,
    /// No progress bar (logs a line per checkpoint instead).
    #[arg(long, default_value_t = false)]
    #[serde(skip)]
    pub quiet: bool,
    /// PPO (low level).
    #[command(flatten)]
    #[serde(flatten)]
    pub ppo: PpoArgs,
    /// Allocator (high level).
    #[command(flatten)]
    #[serde(flatten)]
    pub allocator: AllocatorArgs,
    /// Low level: action form, reward, critic input.
    #[command(flatten)]
    #[serde(flatten)]
    pub low_level: LowLevelArgs,
    /// `no-allocator`: the central agent's input and step.
    #[command(flatten)]
    #[serde(flatten)]
    pub central: CentralArgs,
    /// Signing of the `policy.tsrf` written at the end (as `export`'s; not written to
    /// `args.toml`: the key is not a training setting).
    #[command(flatten)]
    #[serde(skip)]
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
    /// Reference methods to add: heuristic, heuristic-step, oracle, oracle-allocation, static,
    /// none (comma separated).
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
    /// The room as built every method is evaluated in (the device aims with the model).
    #[command(flatten)]
    pub installation: InstallationArgs,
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
#[derive(Args, Clone, Debug, Default, PartialEq)]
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
    /// Training iterations to time (after one untimed warm-up iteration).
    #[arg(long, default_value_t = 3)]
    pub iterations: usize,
    /// Print the measurements as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// PPO settings of the timed iterations (default: the paper's 40 epochs × 1 minibatch).
    #[command(flatten)]
    pub ppo: PpoArgs,
}

impl TrainArgs {
    /// Parses `train`'s flags (without `train` itself; a `--config FILE` among them is
    /// expanded as on the command line, see [`expand_config`]): how `args.toml` and the
    /// sweep's job commands are read back.
    pub fn parse_flags(flags: impl IntoIterator<Item = String>) -> anyhow::Result<TrainArgs> {
        let mut argv = vec!["train".to_string()];
        argv.extend(flags);
        expand_config(&mut argv, 1)?;
        let command = TrainArgs::augment_args(clap::Command::new("train"))
            .bin_name("tessera-train train")
            .args_override_self(true);
        Ok(TrainArgs::from_arg_matches(&command.try_get_matches_from(argv)?)?)
    }
}

/// Expands the `--config FILE` (or `--config=FILE`) of a `train` command line `argv`
/// into the file's settings as `--key=value` flags inserted at `argv[at]`, before the
/// command line's own flags (which therefore override the file; see [`config_flags`] for
/// the file's method tables). `argv[at..]` are `train`'s flags.
pub fn expand_config(argv: &mut Vec<String>, at: usize) -> anyhow::Result<()> {
    let Some(i) = argv.iter().position(|a| a == "--config" || a.starts_with("--config=")) else {
        return Ok(());
    };
    let path = match argv[i].split_once('=') {
        Some((_, p)) => p.to_string(),
        None => argv.get(i + 1).cloned().context("--config needs a file")?,
    };
    let text = fs::read_to_string(&path).with_context(|| format!("cannot read {path}"))?;
    let method = command_line_value(&argv[at..], "--method");
    let scenario = command_line_value(&argv[at..], "--scenario");
    let flags = config_flags(&text, method.as_deref(), scenario.as_deref())
        .with_context(|| format!("in {path}"))?;
    argv.splice(at..at, flags);
    Ok(())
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
pub fn config_flags(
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

/// The tracer world of `scenario` with tile model `model`.
pub(crate) fn world_for(scenario: &Scenario, model: TileModel) -> anyhow::Result<World> {
    as_built_world_for(&AsBuiltRoom::ideal(scenario), scenario, model)
}

/// The tracer world of `scenario` as built (`room`) with tile model `model`.
pub(crate) fn as_built_world_for(
    room: &AsBuiltRoom,
    scenario: &Scenario,
    model: TileModel,
) -> anyhow::Result<World> {
    room.world(scenario, TracerOptions::with_tile_model(model))
        .map_err(|e| anyhow::anyhow!("scenario `{}`: {e}", scenario.name.as_str()))
}

/// The scenario preset or TOML file `name`.
pub(crate) fn load_scenario(name: &str) -> anyhow::Result<Scenario> {
    Scenario::from_name_or_path(name).map_err(|e| anyhow::anyhow!("scenario `{name}`: {e}"))
}

/// `name`'s scenario; with `track_fixes` it declares `loc_sigma` (when given) as its
/// localization σ, which switches the device's fix tracking on.
pub(crate) fn tracked_scenario(
    name: &str,
    loc_sigma: Option<f32>,
    track_fixes: bool,
) -> anyhow::Result<Scenario> {
    let mut scenario = load_scenario(name)?;
    if let (true, Some(sigma)) = (track_fixes, loc_sigma) {
        scenario.localization.sigma_m = sigma;
        scenario.validate().map_err(|e| anyhow::anyhow!("--loc-sigma {sigma}: {e}"))?;
    }
    Ok(scenario)
}
