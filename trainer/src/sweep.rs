//! `tessera-train sweep`: the paper's experiments (§IV) as one list of independent jobs.
//!
//! A [`Plan`] holds the *jobs* (a training run, or an evaluation of the reference methods
//! that need no training) and the *rows* of every experiment's table, each pointing at
//! the job that produces it. Identical jobs are kept once: e.g. allocator /
//! conference-2ue / default n / σ = 0 is the 2-user row of the methods experiment, the
//! r7 row of the aperture experiment (r7 is the same scenario as conference-2ue), the
//! n = 2 row of the reward experiment and the σ = 0 row of the localization experiment.
//!
//! Training runs are made once per training seed (`--training-seeds`, passed to `train
//! --seed`; the job id ends in `__seed{S}`): the methods experiment at every seed of the
//! list, the ablations at `--ablation-seeds` (default: the first training seed). A row of
//! a learned method then points at one job per seed, and `report` aggregates over them.
//!
//! Every job runs as a subprocess of the same binary (`train`, then `eval`) in its own
//! folder `OUT/{job id}`: `args.toml`, `metrics.csv`, `checkpoint/`, `policy.tsrf`,
//! `wall_time_s.txt`, `eval/eval.json` (+ CSVs), the subprocesses' `train.log` / `eval.log`, `wall_time.csv`
//! (one `phase,seconds,ok` row per subprocess) and, last, `finished`; each invocation's
//! wall time goes to its own file in `OUT/sessions/`. Seconds are written unrounded (the
//! shortest decimal that reads back to the measured `f64`). A killed sweep
//! continues where it stopped: finished jobs are skipped, a run with a checkpoint
//! resumes with `train --resume`, a trained run is only evaluated.
//! `--shard I/N` keeps the jobs whose index in the plan is ≡ I (mod N), so N array tasks
//! of a scheduler run disjoint subsets into one folder; `report` merges them.

use core::fmt::Write as _;
use core::str::FromStr;
use core::sync::atomic::{AtomicUsize, Ordering};
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command as Process, Stdio};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use serde_json::json;
use tessera_firmware_sim::atomic_write;
use tessera_firmware_sim::control_loop::Method;
use tessera_firmware_sim::rt::TileModel;
use tessera_shared::{Preset, Scenario};

use crate::cli::{Command, TRAINED_MARKER, TrainArgs, TrainMethod, load_run_args, parse};

/// `sweep`'s settings.
#[derive(Args, Clone, Debug)]
pub struct SweepArgs {
    /// Which run list.
    #[arg(long, value_enum)]
    pub preset: SweepPreset,
    /// Jobs run in parallel (each a subprocess).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Run only shard I of N (0-based: `0/4` … `3/4`).
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Episodes of every training run (default: the preset's); recorded in each
    /// run's `args.toml`.
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Episodes of the ablations' runs (aperture, reward exponent, localization): each
    /// ablation, its own baseline included, is then trained at this length (its jobs get
    /// `__e{N}` ids); the methods experiment keeps `--episodes`. Default: the same.
    #[arg(long)]
    pub ablation_episodes: Option<u64>,
    /// Training seeds of the methods experiment (comma separated, `train --seed`): each
    /// learned method is trained once per seed (job ids end in `__seed{S}`) and `report`
    /// gives the mean over seeds ± the std between them. Default: the preset's (`paper`
    /// and `methods`: 1,2,3; `smoke`: 1).
    #[arg(long, value_delimiter = ',', value_name = "SEEDS")]
    pub training_seeds: Option<Vec<u64>>,
    /// Training seeds of the ablations (aperture, reward exponent, localization; comma
    /// separated). Default: the first training seed only, since the ablations' runs are
    /// many.
    #[arg(long, value_delimiter = ',', value_name = "SEEDS")]
    pub ablation_seeds: Option<Vec<u64>>,
    /// A `train --config` TOML applied to every training run (the sweep's own settings
    /// — scenario, method, reward exponent, σ, training seed, episodes, output — override
    /// it).
    #[arg(long)]
    pub base_config: Option<PathBuf>,
    /// Print the jobs, their state and their commands; run nothing.
    #[arg(long, default_value_t = false)]
    pub dry_run: bool,
    /// Output folder (one subfolder per job).
    #[arg(long, default_value = "runs/paper")]
    pub out: PathBuf,
}

impl SweepArgs {
    /// The plan settings the command line overrides.
    pub fn plan_options(&self) -> PlanOptions {
        PlanOptions {
            episodes: self.episodes,
            ablation_episodes: self.ablation_episodes,
            training_seeds: self.training_seeds.clone(),
            ablation_seeds: self.ablation_seeds.clone(),
        }
    }
}

/// The run lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SweepPreset {
    /// The paper's §IV: methods (3 training seeds), apertures, reward exponents,
    /// localization error (one training seed).
    Paper,
    /// The paper's methods experiment alone: allocator, no-compat, no-allocator and random
    /// on conference-2ue and conference-4ue at every training seed (default 1,2,3), and
    /// the references (heuristic, heuristic-step, oracle, static, none) once per scenario.
    Methods,
    /// A check of the machinery in seconds: allocator and random on conference-2ue
    /// (GO tracer, 1 environment, 2 episodes, one update epoch) + static and none.
    Smoke,
}

impl SweepPreset {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Methods => "methods",
            Self::Smoke => "smoke",
        }
    }
}

/// One experiment of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Experiment {
    /// Learned methods and references on 2 and 4 users (Fig. 6–8).
    Methods,
    /// Aperture r5…r11 (allocator, 2 users).
    Aperture,
    /// Reward path-loss exponent n = 0…4 (allocator, r7, 2 users).
    RewardExponent,
    /// Localization σ with error-matched training (allocator, 2 users).
    Localization,
}

impl Experiment {
    /// Every experiment, in report order.
    pub const ALL: [Experiment; 4] =
        [Self::Methods, Self::Aperture, Self::RewardExponent, Self::Localization];

    /// The name in reports and `results.json`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Methods => "methods",
            Self::Aperture => "aperture",
            Self::RewardExponent => "reward_exponent",
            Self::Localization => "localization",
        }
    }

    /// The experiment [`name`](Self::name) names.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|e| e.name() == name)
    }
}

/// One unit of work.
#[derive(Clone, Debug, PartialEq)]
pub enum Job {
    /// Train a method, then evaluate it (at its own σ).
    Train {
        /// Scenario preset (canonical name).
        scenario: String,
        /// Method.
        method: TrainMethod,
        /// Reward path-loss exponent n.
        reward_exponent: f32,
        /// Localization σ of training and evaluation, metres.
        loc_sigma_m: f32,
        /// The device tracks the fixes (`train --track-fixes`).
        track_fixes: bool,
        /// `Some(n)`: an ablation run shortened to n episodes (`--ablation-episodes`), a
        /// run of its own (`__e{n}` in its id), so every ablation compares runs of one
        /// length; `None`: [`Plan::episodes`].
        short_run: Option<u64>,
        /// Training seed (`train --seed`; `__seed{S}` in its id).
        seed: u64,
    },
    /// Evaluate reference methods (no training).
    Reference {
        /// Scenario preset (canonical name).
        scenario: String,
        /// Localization σ of the evaluation, metres.
        loc_sigma_m: f32,
        /// The device tracks the fixes (`eval --track-fixes`).
        track_fixes: bool,
        /// The methods, in [`Method::ALL`] order.
        methods: Vec<Method>,
    },
}

impl Job {
    /// The folder name: `{scenario}__{method}__n{n}__sigma{σ}` or
    /// `{scenario}__references__sigma{σ}`, then `__tracked` when the device tracks fixes,
    /// `__e{n}` for a shortened ablation run and, for a training run, `__seed{S}`.
    pub fn id(&self) -> String {
        let mut id = match self {
            Self::Train { scenario, method, reward_exponent, loc_sigma_m, .. } => {
                format!("{scenario}__{}__n{reward_exponent}__sigma{loc_sigma_m}", method.name())
            }
            Self::Reference { scenario, loc_sigma_m, .. } => {
                format!("{scenario}__references__sigma{loc_sigma_m}")
            }
        };
        if self.track_fixes() {
            id.push_str("__tracked");
        }
        if let Self::Train { short_run, seed, .. } = self {
            if let Some(e) = short_run {
                id.push_str(&format!("__e{e}"));
            }
            id.push_str(&format!("__seed{seed}"));
        }
        id
    }

    /// The training seed (`None`: a reference job, which trains nothing).
    pub fn seed(&self) -> Option<u64> {
        match self {
            Self::Train { seed, .. } => Some(*seed),
            Self::Reference { .. } => None,
        }
    }

    /// Whether the device tracks the fixes.
    pub fn track_fixes(&self) -> bool {
        match self {
            Self::Train { track_fixes, .. } | Self::Reference { track_fixes, .. } => *track_fixes,
        }
    }

    /// The scenario preset name.
    pub fn scenario(&self) -> &str {
        match self {
            Self::Train { scenario, .. } | Self::Reference { scenario, .. } => scenario,
        }
    }

    /// The localization σ, metres.
    pub fn loc_sigma_m(&self) -> f32 {
        match self {
            Self::Train { loc_sigma_m, .. } | Self::Reference { loc_sigma_m, .. } => *loc_sigma_m,
        }
    }
}

/// One row of an experiment's table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The experiment.
    pub experiment: Experiment,
    /// Method name (a [`TrainMethod`] or a reference [`Method`]).
    pub method: String,
    /// The scenario as the experiment names it (`r7`, even if the job runs
    /// `conference-2ue`).
    pub scenario: String,
    /// Users K.
    pub users: usize,
    /// Tile rows per array (`r{rows}`).
    pub aperture_rows: u8,
    /// Tiles per array.
    pub tiles_per_array: usize,
    /// Reward exponent n (training runs).
    pub reward_exponent: Option<f32>,
    /// Localization σ, metres.
    pub loc_sigma_m: f32,
    /// The device tracks the fixes.
    pub track_fixes: bool,
    /// Indices of its jobs in [`Plan::jobs`]: one per training seed (in the plan's seed
    /// order) for a learned method, the one reference job for a reference method.
    pub jobs: Vec<usize>,
}

impl Row {
    /// A row of `experiment` on the preset `scenario` (its users and aperture read from the
    /// preset) produced by the jobs `jobs`.
    pub fn new(
        experiment: Experiment,
        scenario: &str,
        method: &str,
        reward_exponent: Option<f32>,
        loc_sigma_m: f32,
        track_fixes: bool,
        jobs: Vec<usize>,
    ) -> anyhow::Result<Row> {
        let s = Scenario::preset_named(scenario).with_context(|| format!("preset `{scenario}`"))?;
        let a = s.arrays.first().context("a scenario without arrays")?;
        Ok(Row {
            experiment,
            method: method.to_string(),
            scenario: scenario.to_string(),
            users: s.user_count(),
            aperture_rows: a.rows,
            tiles_per_array: usize::from(a.rows) * usize::from(a.columns),
            reward_exponent,
            loc_sigma_m,
            track_fixes,
            jobs,
        })
    }
}

/// Jobs, rows and the settings shared by every job.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The preset.
    pub preset: SweepPreset,
    /// Episodes of every training run (`None`: `train`'s default, the paper's 3,200).
    pub episodes: Option<u64>,
    /// Episodes of the ablations' runs (`None`: [`Plan::episodes`]).
    pub ablation_episodes: Option<u64>,
    /// Training seeds of the methods experiment's learned methods.
    pub training_seeds: Vec<u64>,
    /// Training seeds of the ablations' runs.
    pub ablation_seeds: Vec<u64>,
    /// The jobs, each once.
    pub jobs: Vec<Job>,
    /// Every experiment's rows.
    pub rows: Vec<Row>,
    /// Evaluation seeds.
    pub eval_seeds: Vec<u64>,
    /// Tile model of training and evaluation.
    pub tile_model: TileModel,
    /// Extra `train` flags of every run (before the job's own).
    pub train_flags: Vec<String>,
}

/// A preset's settings that the command line may override (`None`: the preset's).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlanOptions {
    /// Episodes of every training run.
    pub episodes: Option<u64>,
    /// Episodes of the ablations' runs.
    pub ablation_episodes: Option<u64>,
    /// Training seeds of the methods experiment.
    pub training_seeds: Option<Vec<u64>>,
    /// Training seeds of the ablations (default: the first training seed).
    pub ablation_seeds: Option<Vec<u64>>,
}

/// The paper's evaluation seeds (the protocol's 300 ticks on each).
const PAPER_EVAL_SEEDS: [u64; 3] = [0, 1, 2];
/// The training seeds of the `paper` and `methods` presets' methods experiment.
pub const PAPER_TRAINING_SEEDS: [u64; 3] = [1, 2, 3];
/// The paper's localization errors, metres.
pub const PAPER_LOC_SIGMAS: [f32; 7] = [0.0, 0.1, 0.3, 0.5, 1.0, 2.0, 3.0];
/// The paper's apertures.
const PAPER_APERTURES: [Preset; 4] = [Preset::R5, Preset::R7, Preset::R9, Preset::R11];

/// The preset name whose scenario equals `name`'s except for its name (the first in
/// [`Preset::ALL`]), so identical rooms train once.
pub fn canonical_scenario(name: &str) -> anyhow::Result<String> {
    let s = Scenario::preset_named(name).with_context(|| format!("`{name}` is not a preset"))?;
    Ok(Preset::ALL
        .into_iter()
        .find(|p| {
            let mut other = Scenario::preset(*p);
            other.name = s.name.clone();
            other == s
        })
        .map_or_else(|| name.to_string(), |p| p.name().to_string()))
}

/// The training seed of a run made without `--seed` (`train`'s default): the seed of
/// every run of a sweep made before training seeds were an axis.
pub fn default_training_seed() -> u64 {
    train_defaults().ppo.seed
}

/// `seeds`, or an error naming `flag` if it is empty or repeats a seed.
fn checked_seeds(seeds: Vec<u64>, flag: &str) -> anyhow::Result<Vec<u64>> {
    if seeds.is_empty() {
        bail!("{flag}: no seed given");
    }
    if let Some(s) = seeds.iter().enumerate().find_map(|(i, s)| seeds[..i].contains(s).then_some(s))
    {
        bail!("{flag}: seed {s} is listed twice");
    }
    Ok(seeds)
}

/// `train`'s defaults.
fn train_defaults() -> TrainArgs {
    match parse(vec!["tessera-train".into(), "train".into()]).map(|c| c.command) {
        Ok(Command::Train(a)) => *a,
        other => unreachable!("`train` parses with its defaults: {other:?}"),
    }
}

impl Plan {
    /// The run list of `preset` with `options` overriding the preset's settings.
    pub fn new(preset: SweepPreset, options: &PlanOptions) -> anyhow::Result<Plan> {
        let default_seeds = match preset {
            SweepPreset::Paper | SweepPreset::Methods => PAPER_TRAINING_SEEDS.to_vec(),
            SweepPreset::Smoke => vec![default_training_seed()],
        };
        let training_seeds = checked_seeds(
            options.training_seeds.clone().unwrap_or(default_seeds),
            "--training-seeds",
        )?;
        let ablation_seeds = checked_seeds(
            options.ablation_seeds.clone().unwrap_or_else(|| training_seeds[..1].to_vec()),
            "--ablation-seeds",
        )?;
        let mut plan = Plan {
            preset,
            episodes: options.episodes,
            ablation_episodes: options.ablation_episodes,
            training_seeds,
            ablation_seeds,
            jobs: Vec::new(),
            rows: Vec::new(),
            eval_seeds: PAPER_EVAL_SEEDS.to_vec(),
            tile_model: TileModel::PhysicalOptics,
            train_flags: Vec::new(),
        };
        let n = train_defaults().reward_exponent;
        let references = [Method::Heuristic, Method::Oracle, Method::Static, Method::None];
        match preset {
            SweepPreset::Paper | SweepPreset::Methods => {
                // heuristic-step: the heuristic at the learned policies' focal step.
                let method_refs: Vec<Method> = Method::ALL
                    .into_iter()
                    .filter(|m| references.contains(m) || *m == Method::HeuristicStep)
                    .collect();
                for s in [Preset::Conference2Ue, Preset::Conference4Ue] {
                    for &m in TrainMethod::value_variants() {
                        plan.add_train(Experiment::Methods, s.name(), m, n, 0.0, false)?;
                    }
                    plan.add_references(Experiment::Methods, s.name(), 0.0, false, &method_refs)?;
                }
            }
            SweepPreset::Smoke => {
                plan.episodes = Some(options.episodes.unwrap_or(2));
                plan.eval_seeds = vec![0];
                plan.tile_model = TileModel::GeometricOptics;
                plan.train_flags = ["--num-envs=1", "--num-steps=100", "--update-epochs=1"]
                    .map(String::from)
                    .to_vec();
                let s = Preset::Conference2Ue.name();
                for m in [TrainMethod::Allocator, TrainMethod::Random] {
                    plan.add_train(Experiment::Methods, s, m, n, 0.0, false)?;
                }
                let rest = [Method::Static, Method::None];
                plan.add_references(Experiment::Methods, s, 0.0, false, &rest)?;
            }
        }
        if preset == SweepPreset::Paper {
            for s in PAPER_APERTURES {
                let (aperture, allocator) = (Experiment::Aperture, TrainMethod::Allocator);
                plan.add_train(aperture, s.name(), allocator, n, 0.0, false)?;
                plan.add_references(aperture, s.name(), 0.0, false, &references)?;
            }
            for e in 0..=4 {
                let r7 = Preset::R7.name();
                plan.add_train(
                    Experiment::RewardExponent,
                    r7,
                    TrainMethod::Allocator,
                    e as f32,
                    0.0,
                    false,
                )?;
            }
            // The paper's protocol (the device holds the last fix), then beyond it: the
            // device tracks the fixes (σ > 0 only; at σ = 0 tracking is the identity).
            for track in [false, true] {
                for sigma in PAPER_LOC_SIGMAS.into_iter().filter(|&s| !track || s > 0.0) {
                    let (loc, s) = (Experiment::Localization, Preset::Conference2Ue.name());
                    plan.add_train(loc, s, TrainMethod::Allocator, n, sigma, track)?;
                    plan.add_references(loc, s, sigma, track, &[Method::Heuristic])?;
                }
            }
        }
        Ok(plan)
    }

    /// Whether the plan has any ablation experiment (`paper`; not `methods` or `smoke`).
    pub fn has_ablations(&self) -> bool {
        self.rows.iter().any(|r| r.experiment != Experiment::Methods)
    }

    fn row(
        &self,
        experiment: Experiment,
        scenario: &str,
        method: &str,
        reward_exponent: Option<f32>,
        jobs: Vec<usize>,
    ) -> anyhow::Result<Row> {
        let first = &self.jobs[jobs[0]];
        let (sigma, track) = (first.loc_sigma_m(), first.track_fixes());
        Row::new(experiment, scenario, method, reward_exponent, sigma, track, jobs)
    }

    /// Adds one training job per seed of `experiment` (those already planned are shared)
    /// and the row that aggregates them.
    fn add_train(
        &mut self,
        experiment: Experiment,
        scenario: &str,
        method: TrainMethod,
        reward_exponent: f32,
        loc_sigma_m: f32,
        track_fixes: bool,
    ) -> anyhow::Result<()> {
        let (short_run, seeds) = match experiment {
            Experiment::Methods => (None, self.training_seeds.clone()),
            _ => (
                self.ablation_episodes.filter(|&e| Some(e) != self.episodes),
                self.ablation_seeds.clone(),
            ),
        };
        let mut jobs = Vec::new();
        for seed in seeds {
            let job = Job::Train {
                scenario: canonical_scenario(scenario)?,
                method,
                reward_exponent,
                loc_sigma_m,
                track_fixes,
                short_run,
                seed,
            };
            jobs.push(match self.jobs.iter().position(|j| *j == job) {
                Some(i) => i,
                None => {
                    self.jobs.push(job);
                    self.jobs.len() - 1
                }
            });
        }
        let row = self.row(experiment, scenario, method.name(), Some(reward_exponent), jobs)?;
        self.rows.push(row);
        Ok(())
    }

    fn add_references(
        &mut self,
        experiment: Experiment,
        scenario: &str,
        loc_sigma_m: f32,
        track_fixes: bool,
        methods: &[Method],
    ) -> anyhow::Result<()> {
        let canonical = canonical_scenario(scenario)?;
        let found = self.jobs.iter().position(|j| {
            matches!(j, Job::Reference { scenario: s, loc_sigma_m: sigma, track_fixes: t, .. }
                if *s == canonical && *sigma == loc_sigma_m && *t == track_fixes)
        });
        let index = match found {
            Some(i) => i,
            None => {
                self.jobs.push(Job::Reference {
                    scenario: canonical,
                    loc_sigma_m,
                    track_fixes,
                    methods: Vec::new(),
                });
                self.jobs.len() - 1
            }
        };
        if let Job::Reference { methods: have, .. } = &mut self.jobs[index] {
            have.extend(methods.iter().filter(|m| !have.contains(m)).collect::<Vec<_>>());
            have.sort_by_key(|m| Method::ALL.iter().position(|x| x == m));
        }
        for m in methods {
            let row = self.row(experiment, scenario, m.name(), None, vec![index])?;
            self.rows.push(row);
        }
        Ok(())
    }

    /// The settings a training `job` run in `dir` trains with ([`train_argv`](Self::train_argv)
    /// parsed, `base_config` applied).
    pub fn train_args(
        &self,
        job: &Job,
        dir: &Path,
        base_config: Option<&Path>,
    ) -> anyhow::Result<TrainArgs> {
        let argv = self.train_argv(job, dir, base_config);
        match parse(core::iter::once("tessera-train".to_string()).chain(argv).collect())?.command {
            Command::Train(a) => Ok(*a),
            other => unreachable!("train argv parsed as {other:?}"),
        }
    }

    /// The `args.toml` a fresh run of training `job` in `dir` writes (what a run trained
    /// by hand must hold to be taken as the job).
    pub fn job_args_toml(
        &self,
        job: &Job,
        dir: &Path,
        base_config: Option<&Path>,
    ) -> anyhow::Result<String> {
        crate::cli::args_toml(&self.train_args(job, dir, base_config)?)
    }

    /// The `train` arguments of a fresh training job (without the program name).
    pub fn train_argv(&self, job: &Job, dir: &Path, base_config: Option<&Path>) -> Vec<String> {
        let Job::Train { scenario, method, reward_exponent, short_run, seed, .. } = job else {
            return Vec::new();
        };
        let (loc_sigma_m, track_fixes) = (job.loc_sigma_m(), job.track_fixes());
        let mut argv = vec!["train".to_string()];
        if let Some(c) = base_config {
            argv.extend(["--config".into(), c.display().to_string()]);
        }
        argv.extend(self.train_flags.iter().cloned());
        argv.push(format!("--tile-model={}", value_name(self.tile_model)));
        argv.extend([
            format!("--scenario={scenario}"),
            format!("--method={}", method.name()),
            format!("--reward-exponent={reward_exponent}"),
            format!("--loc-sigma={loc_sigma_m}"),
            format!("--seed={seed}"),
            format!("--out={}", dir.display()),
            "--quiet".into(),
        ]);
        if let Some(e) = short_run.or(self.episodes) {
            argv.push(format!("--episodes={e}"));
        }
        if track_fixes {
            argv.push("--track-fixes=true".into());
        }
        argv
    }

    /// The `eval` arguments of a job (its folder's `eval/`).
    pub fn eval_argv(&self, job: &Job, dir: &Path) -> Vec<String> {
        let mut argv = vec!["eval".to_string()];
        match job {
            Job::Train { .. } => {
                argv.extend([format!("--run={}", dir.display()), "--compare=".into()]);
            }
            Job::Reference { scenario, methods, .. } => {
                let names: Vec<&str> = methods.iter().map(|m| m.name()).collect();
                argv.extend([
                    format!("--scenario={scenario}"),
                    format!("--compare={}", names.join(",")),
                ]);
                if job.track_fixes() {
                    argv.push("--track-fixes=true".into());
                }
            }
        }
        let seeds: Vec<String> = self.eval_seeds.iter().map(u64::to_string).collect();
        argv.extend([
            format!("--seeds={}", seeds.join(",")),
            format!("--loc-sigma={}", job.loc_sigma_m()),
            format!("--tile-model={}", value_name(self.tile_model)),
            format!("--out={}", dir.join("eval").display()),
        ]);
        argv
    }
}

fn value_name(v: impl ValueEnum) -> String {
    v.to_possible_value().map(|p| p.get_name().to_string()).unwrap_or_default()
}

/// Shard I of N (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || format!("`{s}`: expected I/N with 0 ≤ I < N (e.g. 0/4)");
        let (i, n) = s.split_once('/').ok_or_else(err)?;
        let index = i.trim().parse().map_err(|_| err())?;
        let count = n.trim().parse().map_err(|_| err())?;
        if index >= count {
            return Err(err());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The job indices of this shard among `jobs` (round robin over the plan order).
    pub fn select(self, jobs: usize) -> Vec<usize> {
        (0..jobs).filter(|j| j % self.count == self.index).collect()
    }
}

/// Where a job stands, from the files in its folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JobState {
    /// Nothing usable: train from scratch (or, for references, evaluate).
    Fresh,
    /// A checkpoint: `train --resume`, then evaluate.
    Resume,
    /// Trained (`train`'s last file, [`TRAINED_MARKER`]): evaluate.
    Trained,
    /// `finished`: skip.
    Finished,
}

/// The marker a job's folder gets when everything in it is done.
pub const FINISHED: &str = "finished";

/// `job`'s state in `dir`.
pub fn job_state(job: &Job, dir: &Path) -> JobState {
    if dir.join(FINISHED).is_file() {
        JobState::Finished
    } else if matches!(job, Job::Reference { .. }) {
        JobState::Fresh
    } else if dir.join(TRAINED_MARKER).is_file() {
        JobState::Trained
    } else if dir.join("checkpoint").is_dir() {
        JobState::Resume
    } else {
        JobState::Fresh
    }
}

/// The `sweep.json` of an output folder: what the report rebuilds the plan from.
pub const SWEEP_JSON: &str = "sweep.json";
/// The folder of one small CSV per sweep invocation (`{start time}-shard{I}of{N}-{pid}.csv`:
/// header `started_unix_s,elapsed_s,shard,jobs,ran,failed` and one row). One file each, so
/// shards running at the same time into one folder never write the same file.
pub const SESSIONS_DIR: &str = "sessions";
const SESSIONS_HEADER: &str = "started_unix_s,elapsed_s,shard,jobs,ran,failed";

/// The wall time in seconds of every recorded sweep invocation into `out` (see
/// [`SESSIONS_DIR`]), oldest first; unreadable files are skipped.
pub fn session_wall_times(out: &Path) -> Vec<f64> {
    let Ok(dir) = fs::read_dir(out.join(SESSIONS_DIR)) else { return Vec::new() };
    let mut files: Vec<PathBuf> = dir
        .filter_map(|e| Some(e.ok()?.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    files.sort();
    files
        .iter()
        .filter_map(|p| {
            let text = fs::read_to_string(p).ok()?;
            text.lines().nth(1)?.split(',').nth(1)?.parse().ok()
        })
        .collect()
}

/// The seeds listed under `key` in a `sweep.json` (`None`: not recorded).
fn seeds_in(v: &serde_json::Value, key: &str) -> anyhow::Result<Option<Vec<u64>>> {
    let Some(list) = v.get(key).filter(|l| !l.is_null()) else { return Ok(None) };
    let list = list.as_array().with_context(|| format!("sweep.json: `{key}` is not a list"))?;
    list.iter()
        .map(|s| s.as_u64().with_context(|| format!("sweep.json: `{key}` holds {s}")))
        .collect::<anyhow::Result<Vec<u64>>>()
        .map(Some)
}

/// Reads `OUT/sweep.json` back into its plan (a file without training seeds, from before
/// they were recorded, gets the preset's).
pub fn load_plan(out: &Path) -> anyhow::Result<Plan> {
    let path = out.join(SWEEP_JSON);
    let text =
        fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)?;
    let name = v["preset"].as_str().context("sweep.json: no preset")?;
    let preset = SweepPreset::from_str(name, false).map_err(|e| anyhow::anyhow!(e))?;
    let options = PlanOptions {
        episodes: v["episodes"].as_u64(),
        ablation_episodes: v["ablation_episodes"].as_u64(),
        training_seeds: seeds_in(&v, "training_seeds")?,
        ablation_seeds: seeds_in(&v, "ablation_seeds")?,
    };
    Plan::new(preset, &options)
}

/// This invocation's file in [`SESSIONS_DIR`], rewritten after every job so that a killed
/// sweep still records its wall time up to its last finished job.
struct SessionLog {
    path: PathBuf,
    started_unix_s: u64,
    clock: Instant,
    shard: Shard,
    jobs: usize,
}

impl SessionLog {
    fn open(out: &Path, shard: Shard, jobs: usize) -> anyhow::Result<SessionLog> {
        let dir = out.join(SESSIONS_DIR);
        fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
        let started_unix_s = now.as_secs();
        let name = format!(
            "{started_unix_s}.{:09}-shard{}of{}-{}.csv",
            now.subsec_nanos(),
            shard.index,
            shard.count,
            std::process::id()
        );
        Ok(SessionLog { path: dir.join(name), started_unix_s, clock: Instant::now(), shard, jobs })
    }

    /// Rewrites this invocation's row: elapsed wall time so far, `ran` jobs ended, `failed`.
    fn record(&self, ran: usize, failed: usize) -> anyhow::Result<()> {
        let row = format!(
            "{SESSIONS_HEADER}\n{},{},{}/{},{},{ran},{failed}\n",
            self.started_unix_s,
            self.clock.elapsed().as_secs_f64(),
            self.shard.index,
            self.shard.count,
            self.jobs
        );
        write_atomic(&self.path, &row)
    }
}

/// Writes `text` to `path` atomically ([`atomic_write::write_file`]), so readers and
/// other writers (shards, threads) only ever see a whole file.
fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    atomic_write::write_file(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Settings of a run folder that do not change what it trains: where it is and how it
/// reports progress.
const NOT_TRAINING_SETTINGS: [&str; 5] = ["out", "resume", "quiet", "checkpoint_every", "config"];

/// Every training setting of `args` as a TOML table (σ as training used it: no
/// `--loc-sigma` trains at the scenario's own σ).
fn training_settings(args: &TrainArgs) -> anyhow::Result<toml::Table> {
    let mut a = args.clone();
    a.loc_sigma =
        a.loc_sigma.or(Scenario::preset_named(&a.scenario).map(|s| s.localization.sigma_m));
    let mut table: toml::Table = crate::cli::args_toml(&a)?.parse()?;
    for key in NOT_TRAINING_SETTINGS {
        table.remove(key);
    }
    Ok(table)
}

/// Fails if `dir` holds a training run with other settings than `expected` (every
/// setting of `train` except [`NOT_TRAINING_SETTINGS`]); the error names each one.
fn check_settings(expected: &TrainArgs, dir: &Path) -> anyhow::Result<()> {
    if !dir.join("args.toml").is_file() {
        return Ok(());
    }
    let (have, want) = (training_settings(&load_run_args(dir)?)?, training_settings(expected)?);
    let keys: std::collections::BTreeSet<&String> = have.keys().chain(want.keys()).collect();
    let show = |v: Option<&toml::Value>| v.map_or("unset".to_string(), ToString::to_string);
    let differ: Vec<String> = keys
        .into_iter()
        .filter(|k| have.get(*k) != want.get(*k))
        .map(|k| format!("{k} = {} (the sweep's: {})", show(have.get(k)), show(want.get(k))))
        .collect();
    if !differ.is_empty() {
        bail!(
            "{} holds a run with other settings than this sweep's job ({}): remove it or use \
             another --out",
            dir.display(),
            differ.join(", ")
        );
    }
    Ok(())
}

/// Runs `exe argv` with its output appended to `dir/{phase}.log`; appends its wall
/// time to `dir/wall_time.csv`.
fn run_phase(exe: &Path, argv: &[String], dir: &Path, phase: &str) -> anyhow::Result<()> {
    fs::create_dir_all(dir)?;
    let log =
        fs::OpenOptions::new().create(true).append(true).open(dir.join(format!("{phase}.log")))?;
    let start = Instant::now();
    let status = Process::new(exe)
        .args(argv)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .status()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    let wall = dir.join("wall_time.csv");
    let mut csv = fs::OpenOptions::new().create(true).append(true).open(&wall)?;
    if csv.metadata()?.len() == 0 {
        writeln!(csv, "phase,seconds,ok")?;
    }
    writeln!(csv, "{phase},{},{}", start.elapsed().as_secs_f64(), status.success())?;
    if !status.success() {
        bail!("`{phase}` failed ({status}); see {}", dir.join(format!("{phase}.log")).display());
    }
    Ok(())
}

fn run_job(
    plan: &Plan,
    job: &Job,
    dir: &Path,
    exe: &Path,
    base_config: Option<&Path>,
) -> anyhow::Result<()> {
    let state = job_state(job, dir);
    if state == JobState::Finished {
        return Ok(());
    }
    if let Job::Train { .. } = job {
        let argv = plan.train_argv(job, dir, base_config);
        check_settings(&plan.train_args(job, dir, base_config)?, dir)?;
        match state {
            JobState::Fresh => run_phase(exe, &argv, dir, "train")?,
            JobState::Resume => {
                let args = dir.join("args.toml").display().to_string();
                let resume =
                    ["train", "--config", args.as_str(), "--resume", "--quiet"].map(String::from);
                run_phase(exe, &resume, dir, "train")?;
            }
            JobState::Trained | JobState::Finished => {}
        }
    }
    run_phase(exe, &plan.eval_argv(job, dir), dir, "eval")?;
    let eval = dir.join("eval").join("eval.json");
    if !eval.is_file() {
        bail!("eval wrote no {}", eval.display());
    }
    fs::write(dir.join(FINISHED), job.id() + "\n")?;
    Ok(())
}

/// `sweep`: runs this shard's unfinished jobs with `exe` (this binary); returns a summary.
pub fn sweep(args: &SweepArgs, exe: &Path) -> anyhow::Result<String> {
    let plan = Plan::new(args.preset, &args.plan_options())?;
    let shard = args.shard.unwrap_or(Shard { index: 0, count: 1 });
    let mine = shard.select(plan.jobs.len());
    let base = args.base_config.as_deref();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "preset {} (training seeds {:?}{}): {} jobs ({} training runs), {} table rows; shard \
         {}/{}: {} jobs",
        plan.preset.name(),
        plan.training_seeds,
        if plan.has_ablations() {
            format!(", ablation seeds {:?}", plan.ablation_seeds)
        } else {
            String::new()
        },
        plan.jobs.len(),
        plan.jobs.iter().filter(|j| matches!(j, Job::Train { .. })).count(),
        plan.rows.len(),
        shard.index,
        shard.count,
        mine.len()
    );
    if args.dry_run {
        for &j in &mine {
            let job = &plan.jobs[j];
            let dir = args.out.join(job.id());
            let _ = writeln!(out, "{:>3} {:<48} {:?}", j, job.id(), job_state(job, &dir));
            if matches!(job, Job::Train { .. }) {
                let _ = writeln!(out, "      {}", plan.train_argv(job, &dir, base).join(" "));
            }
            let _ = writeln!(out, "      {}", plan.eval_argv(job, &dir).join(" "));
        }
        return Ok(out);
    }
    fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let description = json!({
        "preset": plan.preset.name(),
        "episodes": plan.episodes,
        "ablation_episodes": plan.ablation_episodes,
        "training_seeds": plan.training_seeds,
        "ablation_seeds": plan.ablation_seeds,
        "base_config": base.map(|p| p.display().to_string()),
        "jobs": plan.jobs.iter().map(Job::id).collect::<Vec<_>>(),
    });
    write_atomic(&args.out.join(SWEEP_JSON), &serde_json::to_string_pretty(&description)?)?;
    let todo: Vec<usize> = mine
        .iter()
        .copied()
        .filter(|&j| {
            job_state(&plan.jobs[j], &args.out.join(plan.jobs[j].id())) != JobState::Finished
        })
        .collect();
    let _ = writeln!(out, "{} already finished, {} to run", mine.len() - todo.len(), todo.len());
    let session = SessionLog::open(&args.out, shard, args.jobs.max(1))?;
    session.record(0, 0)?;
    let finished = AtomicUsize::new(0);
    let failures = AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.jobs.max(1)).build()?;
    let results: Vec<(usize, anyhow::Result<()>)> = pool.install(|| {
        use rayon::prelude::*;
        todo.par_iter()
            .map(|&j| {
                let job = &plan.jobs[j];
                let dir = args.out.join(job.id());
                eprintln!("start  {} ({:?})", job.id(), job_state(job, &dir));
                let t = Instant::now();
                let r = run_job(&plan, job, &dir, exe, base);
                let verdict = if r.is_ok() { "done" } else { "FAILED" };
                eprintln!("{verdict:<6} {} in {:.0} s", job.id(), t.elapsed().as_secs_f64());
                let ran = finished.fetch_add(1, Ordering::SeqCst) + 1;
                let failed = failures.fetch_add(usize::from(r.is_err()), Ordering::SeqCst)
                    + usize::from(r.is_err());
                if let Err(e) = session.record(ran, failed) {
                    eprintln!("cannot update {}: {e:#}", session.path.display());
                }
                (j, r)
            })
            .collect()
    });
    let failed: Vec<String> = results
        .iter()
        .filter_map(|(j, r)| r.as_ref().err().map(|e| format!("{}: {e:#}", plan.jobs[*j].id())))
        .collect();
    session.record(todo.len(), failed.len())?;
    if !failed.is_empty() {
        bail!("{} of {} jobs failed:\n{}", failed.len(), todo.len(), failed.join("\n"));
    }
    let _ = writeln!(
        out,
        "ran {} jobs in {:.0} s into {}",
        todo.len(),
        session.clock.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(out)
}
