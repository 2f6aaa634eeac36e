//! The run list of a sweep preset ([`Plan`]): its jobs (training runs once per training
//! seed, reference evaluations), every experiment's table rows pointing at them, and the
//! `train` / `eval` command line of each job (see the [`crate::study`] docs).

use std::path::Path;

use anyhow::{Context, bail};
use clap::ValueEnum;
use tessera_firmware_sim::control_loop::Method;
use tessera_firmware_sim::rt::TileModel;
use tessera_shared::{Preset, Scenario};

use crate::args::{TrainArgs, TrainMethod};
use crate::run_dir::args_toml;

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
    TrainArgs::parse_flags([]).expect("`train` parses with its defaults")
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
        TrainArgs::parse_flags(self.train_argv(job, dir, base_config).into_iter().skip(1))
    }

    /// The `args.toml` a fresh run of training `job` in `dir` writes (what a run trained
    /// by hand must hold to be taken as the job).
    pub fn job_args_toml(
        &self,
        job: &Job,
        dir: &Path,
        base_config: Option<&Path>,
    ) -> anyhow::Result<String> {
        args_toml(&self.train_args(job, dir, base_config)?)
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
