//! `tessera-train report`: `RESULTS.md`, `results.json` and the figures from a sweep's
//! outputs, next to the paper's §IV numbers. Nothing in them is typed by hand: every
//! value comes from the run folders (`sweep` module docs), rows without outputs are
//! listed as missing.
//!
//! A learned method's row has one run per training seed (`sweep --training-seeds`): its
//! RSSI is the mean of the seeds' means (each pooled over evaluation seeds, ticks and
//! users) ± the sample std between training seeds; a row whose seeds have not all run is
//! `partial` (the numbers are over the seeds that have) and lists the missing ones.
//!
//! The README's results tables are generated too: [`readme_blocks`] computes them from a
//! `results.json` alone (so `report --from-json docs/results.json --readme README.md`
//! regenerates them without the run folders, and a test checks README.md against the
//! committed `docs/results.json`).
//!
//! Flatness criterion of a training curve (stated in `RESULTS.md` too): fit a least-squares
//! line to the episodic-return points of the last 20 % of the run's episodes (at least
//! [`MIN_FLAT_POINTS`] points); the curve has flattened when that line changes by less
//! than [`FLAT_FRACTION`] of the curve's whole range (max − min over all points) across
//! the window.

use core::fmt::Write as _;
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use serde_json::{Value, json};
use tessera_firmware_sim::report::rssi_plot::{RssiSeries, plot_rssi_comparison};
use tessera_shared::Scenario;

use crate::cli::{TRAINED_MARKER, load_run_args, read_seconds};
use crate::sweep::{self, Experiment, Job, JobState, Row, job_state, load_plan};
use tessera_firmware_sim::report::readme::{Block, number, rewrite_blocks};

/// `report`'s settings.
#[derive(Args, Clone, Debug)]
pub struct ReportArgs {
    /// The sweep's output folder.
    #[arg(long, default_value = "runs/paper")]
    pub runs: PathBuf,
    /// Where `RESULTS.md`, `results.json` and `figures/` go.
    #[arg(long, default_value = "docs")]
    pub out: PathBuf,
    /// A Markdown file appended to `RESULTS.md` as it is (the hand-written discussion of
    /// the numbers; the tables stay generated).
    #[arg(long)]
    pub notes: Option<PathBuf>,
    /// Also rewrite this Markdown file's results blocks (README.md's `results-methods` and
    /// `results-ablations`) from the `results.json` written.
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
    /// Take the results from this `results.json` instead of a sweep's folders and only
    /// rewrite `--readme`'s blocks (no `RESULTS.md`, figures or JSON are written).
    #[arg(long, value_name = "FILE", requires = "readme")]
    pub from_json: Option<PathBuf>,
}

/// The README block with the methods table.
pub const METHODS_BLOCK: &str = "results-methods";
/// The README block with the ablations table.
pub const ABLATIONS_BLOCK: &str = "results-ablations";
/// The command that rewrites the README's results blocks from the committed results.
pub const README_COMMAND: &str =
    "cargo train report --from-json docs/results.json --readme README.md";

/// The paper's training length, episodes (DESIGN.md §5).
pub const PAPER_EPISODES: u64 = 3200;
/// Fraction of the curve's range below which the last-20 % trend counts as flat.
pub const FLAT_FRACTION: f64 = 0.05;
/// Fewest points in the last 20 % for a flatness verdict.
pub const MIN_FLAT_POINTS: usize = 5;

/// The paper's evaluation RSSI per learned method and user count, dBm (§IV-C).
pub const PAPER_METHODS: [(&str, usize, f64); 6] = [
    ("allocator", 2, -65.23),
    ("allocator", 4, -66.62),
    ("no-allocator", 2, -68.04),
    ("no-allocator", 4, -74.56),
    ("no-compat", 2, -66.63),
    ("no-compat", 4, -70.16),
];
/// The paper's RSSI per aperture (rows per array), dBm (§IV-E).
pub const PAPER_APERTURES: [(u8, f64); 4] = [(5, -66.43), (7, -65.22), (9, -64.85), (11, -64.76)];
/// The paper's loss against σ = 0 per localization σ, dB (§IV-F).
pub const PAPER_LOC_LOSS: [(f32, f64); 6] =
    [(0.1, 0.40), (0.3, 6.15), (0.5, 12.74), (1.0, 13.73), (2.0, 19.29), (3.0, 25.13)];
/// The paper's per-user loss from 2 to 4 users (allocator), dB.
pub const PAPER_PER_USER_LOSS_DB: f64 = 1.39;
/// The paper's band of the reward-exponent runs (max − min), dB.
pub const PAPER_REWARD_BAND_DB: f64 = 0.81;

/// Mean ± std RSSI pooled over evaluation seeds (every seed has the same sample count).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stats {
    /// Mean RSSI, dBm.
    pub mean: f64,
    /// Standard deviation over every (seed, tick, user) sample, dB.
    pub std: f64,
    /// Seeds pooled.
    pub seeds: usize,
}

/// Pools per-seed `(mean, std)` pairs of equal sample counts.
pub fn pooled(per_seed: &[(f64, f64)]) -> Option<Stats> {
    if per_seed.is_empty() {
        return None;
    }
    let n = per_seed.len() as f64;
    let mean = per_seed.iter().map(|p| p.0).sum::<f64>() / n;
    let second = per_seed.iter().map(|(m, s)| s * s + m * m).sum::<f64>() / n;
    Some(Stats { mean, std: (second - mean * mean).max(0.0).sqrt(), seeds: per_seed.len() })
}

/// The flatness verdict of a training curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Flatness {
    /// Fewer than [`MIN_FLAT_POINTS`] points in the last 20 %.
    TooShort,
    /// The trend over the last 20 % (`change`) is below [`FLAT_FRACTION`] × `range`.
    Flat {
        /// Change of the fitted line across the window.
        change: f64,
        /// Max − min of the whole curve.
        range: f64,
    },
    /// Still moving.
    Moving {
        /// Change of the fitted line across the window.
        change: f64,
        /// Max − min of the whole curve.
        range: f64,
    },
}

/// [`Flatness`] of `(episode, return)` points (in episode order).
pub fn flatness(curve: &[(f64, f64)]) -> Flatness {
    let Some(last) = curve.last() else { return Flatness::TooShort };
    let start = curve[0].0 + 0.8 * (last.0 - curve[0].0);
    let window: Vec<(f64, f64)> = curve.iter().copied().filter(|p| p.0 >= start).collect();
    if window.len() < MIN_FLAT_POINTS {
        return Flatness::TooShort;
    }
    let n = window.len() as f64;
    let mx = window.iter().map(|p| p.0).sum::<f64>() / n;
    let my = window.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = window.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = window.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let change = slope * (last.0 - window[0].0);
    let lo = curve.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = curve.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let range = hi - lo;
    if change.abs() < FLAT_FRACTION * range {
        Flatness::Flat { change, range }
    } else {
        Flatness::Moving { change, range }
    }
}

/// What one job's folder holds.
#[derive(Clone, Debug, Default)]
struct JobOutput {
    finished: bool,
    evals: BTreeMap<String, Stats>,
    configured_episodes: Option<u64>,
    trained_episodes: Option<u64>,
    curve: Vec<(f64, f64)>,
    train_s: f64,
    eval_s: f64,
}

fn read_eval(path: &Path) -> anyhow::Result<BTreeMap<String, Stats>> {
    let text =
        fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: Value = serde_json::from_str(&text).with_context(|| path.display().to_string())?;
    let mut by_method: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for s in v.as_array().into_iter().flatten() {
        let (Some(m), Some(mean), Some(std)) =
            (s["method"].as_str(), s["mean_rssi_dbm"].as_f64(), s["std_rssi_dbm"].as_f64())
        else {
            anyhow::bail!("{}: an entry without method / mean / std", path.display());
        };
        by_method.entry(m.to_string()).or_default().push((mean, std));
    }
    Ok(by_method.into_iter().filter_map(|(m, v)| pooled(&v).map(|s| (m, s))).collect())
}

/// `(episode, episodic return)` of a metrics CSV.
fn read_curve(path: &Path, episode_ticks: f64) -> Vec<(f64, f64)> {
    let text = fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let mut c = l.split(',');
            let step = c.next()?.parse::<f64>().ok()?;
            let ret = c.next()?.parse::<f64>().ok()?;
            Some((step / episode_ticks, ret))
        })
        .collect()
}

fn read_output(job: &Job, dir: &Path) -> anyhow::Result<JobOutput> {
    let mut o =
        JobOutput { finished: job_state(job, dir) == JobState::Finished, ..Default::default() };
    if let Ok(text) = fs::read_to_string(dir.join("wall_time.csv")) {
        for l in text.lines().skip(1) {
            let c: Vec<&str> = l.split(',').collect();
            let s = c.get(1).and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
            match c.first() {
                Some(&"train") => o.train_s += s,
                Some(&"eval") => o.eval_s += s,
                _ => {}
            }
        }
    }
    // `train`'s own total counts killed attempts up to their last checkpoint, which the
    // sweep's per-phase record cannot see; it is never less for runs it measured whole.
    if let Some(total) = read_seconds(&dir.join(TRAINED_MARKER)) {
        o.train_s = o.train_s.max(total);
    }
    if let Job::Train { scenario, .. } = job {
        let ticks = Scenario::preset_named(scenario)
            .map_or(1.0, |s| f64::from(s.control.episode_ticks.max(1)));
        if dir.join("args.toml").is_file() {
            o.configured_episodes = Some(load_run_args(dir)?.episodes);
        }
        let metrics = dir.join("metrics.csv");
        o.curve = read_curve(&metrics, ticks);
        o.trained_episodes = fs::read_to_string(&metrics).ok().and_then(|t| {
            let step = t
                .lines()
                .skip(1)
                .filter_map(|l| l.split(',').next()?.parse::<f64>().ok())
                .last()?;
            Some((step / ticks).round() as u64)
        });
    }
    if o.finished {
        o.evals = read_eval(&dir.join("eval").join("eval.json"))?;
    }
    Ok(o)
}

/// One row with its numbers, aggregated over the row's training seeds.
#[derive(Clone, Debug)]
pub struct Entry {
    /// The plan's row.
    pub row: Row,
    /// The folder names of the row's jobs, in [`Row::jobs`] order.
    pub jobs: Vec<String>,
    /// The training seeds of a learned method's runs, in [`Row::jobs`] order (empty for a
    /// reference method, which trains nothing).
    pub training_seeds: Vec<u64>,
    /// Each training seed's mean RSSI, pooled over evaluation seeds, ticks and users, dBm
    /// (`None`: that run has no results yet), in `training_seeds` order.
    pub per_seed_mean_dbm: Vec<Option<f64>>,
    /// Over the jobs with results (`None`: none has): `mean` is the mean of their means,
    /// dBm; `std` the std over every (training seed, evaluation seed, tick, user) sample,
    /// dB; `seeds` the evaluation seeds.
    pub stats: Option<Stats>,
    /// Sample std (n − 1) between the training seeds' means, dB (0 with one seed; `None`:
    /// no results, or a reference method).
    pub seed_std_db: Option<f64>,
    /// Episodes the training used (training rows).
    pub episodes: Option<u64>,
}

/// Sample standard deviation (n − 1) of `values`: 0 for one value, `None` for none.
pub fn sample_std(values: &[f64]) -> Option<f64> {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    match values.len() {
        0 => None,
        1 => Some(0.0),
        _ => Some((values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()),
    }
}

fn f32_value(x: f32) -> Value {
    format!("{x}").parse::<f64>().map_or(Value::Null, Value::from)
}

impl Entry {
    /// The entry of `row` from its jobs' evaluations (`per_job`, in [`Row::jobs`] order;
    /// `None`: no results) and their training seeds (empty: a reference row).
    pub fn aggregate(
        row: Row,
        jobs: Vec<String>,
        training_seeds: Vec<u64>,
        per_job: &[Option<Stats>],
        episodes: Option<u64>,
    ) -> Entry {
        let present: Vec<Stats> = per_job.iter().flatten().copied().collect();
        let pairs: Vec<(f64, f64)> = present.iter().map(|s| (s.mean, s.std)).collect();
        let stats = pooled(&pairs).map(|p| Stats { seeds: present[0].seeds, ..p });
        let learned = !training_seeds.is_empty();
        let means: Vec<f64> = present.iter().map(|s| s.mean).collect();
        Entry {
            row,
            jobs,
            per_seed_mean_dbm: if learned {
                per_job.iter().map(|s| s.map(|s| s.mean)).collect()
            } else {
                Vec::new()
            },
            training_seeds,
            stats,
            seed_std_db: if learned { sample_std(&means) } else { None },
            episodes,
        }
    }

    /// The training seeds whose run has no results yet.
    pub fn missing_seeds(&self) -> Vec<u64> {
        let seeds = self.training_seeds.iter().zip(&self.per_seed_mean_dbm);
        seeds.filter(|(_, m)| m.is_none()).map(|(s, _)| *s).collect()
    }

    /// [`Entry::seed_std_db`] where it says something: with two or more training seeds
    /// that have results (`None` with one, for a reference method, or without results).
    fn shown_seed_std(&self) -> Option<f64> {
        self.seed_std_db.filter(|_| self.per_seed_mean_dbm.iter().flatten().count() > 1)
    }

    /// `ok`, `partial` (some training seeds have no results yet: the numbers are over the
    /// others) or `missing`.
    pub fn status(&self) -> &'static str {
        match (self.stats, self.missing_seeds().is_empty()) {
            (None, _) => "missing",
            (Some(_), false) => "partial",
            (Some(_), true) => "ok",
        }
    }

    /// The `results.json` object.
    pub fn json(&self) -> Value {
        let r = &self.row;
        json!({
            "experiment": r.experiment.name(),
            "method": r.method,
            "scenario": r.scenario,
            "users": r.users,
            "aperture": format!("r{}", r.aperture_rows),
            "reward_exponent": r.reward_exponent.map_or(Value::Null, f32_value),
            "loc_sigma_m": f32_value(r.loc_sigma_m),
            "fix_tracking": r.track_fixes,
            "episodes": self.episodes,
            "mean_rssi_dbm": self.stats.map(|s| s.mean),
            "std_rssi_dbm": self.stats.map(|s| s.std),
            "eval_seeds": self.stats.map(|s| s.seeds),
            "training_seeds": self.training_seeds,
            "per_seed_mean_rssi_dbm": self.per_seed_mean_dbm,
            "seed_std_db": self.seed_std_db,
            "missing_training_seeds": self.missing_seeds(),
            "status": self.status(),
            "jobs": self.jobs,
        })
    }

    /// Reads back an entry [`Entry::json`] wrote; `known` lists the job ids seen so far
    /// (results keep the jobs' ids only): the row's jobs are their indices there, new ids
    /// appended. An entry from before training seeds were an axis (a `job` id, no
    /// `training_seeds`) reads as one run at [`sweep::default_training_seed`].
    fn from_json(v: &Value, known: &mut Vec<String>) -> anyhow::Result<Entry> {
        let text = |k: &str| v[k].as_str().with_context(|| format!("`{k}` in {v}"));
        let experiment = Experiment::from_name(text("experiment")?)
            .with_context(|| format!("unknown experiment in {v}"))?;
        let loc_sigma_m = v["loc_sigma_m"].as_f64().with_context(|| format!("σ in {v}"))? as f32;
        let reward_exponent = v["reward_exponent"].as_f64().map(|n| n as f32);
        let track = v["fix_tracking"].as_bool().unwrap_or(false);
        let ids: Vec<String> = match v["jobs"].as_array() {
            Some(list) => list
                .iter()
                .map(|j| j.as_str().map(String::from).with_context(|| format!("a job in {v}")))
                .collect::<anyhow::Result<_>>()?,
            None => vec![text("job")?.to_string()],
        };
        let jobs = ids
            .iter()
            .map(|id| {
                known.iter().position(|j| j == id).unwrap_or_else(|| {
                    known.push(id.clone());
                    known.len() - 1
                })
            })
            .collect();
        let row = Row::new(
            experiment,
            text("scenario")?,
            text("method")?,
            reward_exponent,
            loc_sigma_m,
            track,
            jobs,
        )?;
        let stats = match (v["mean_rssi_dbm"].as_f64(), v["std_rssi_dbm"].as_f64()) {
            (Some(mean), Some(std)) => {
                let seeds = v["eval_seeds"].as_u64().unwrap_or(0) as usize;
                Some(Stats { mean, std, seeds })
            }
            _ => None,
        };
        // Training rows are the ones with a reward exponent.
        let (training_seeds, per_seed_mean_dbm, seed_std_db) = match v["training_seeds"].as_array()
        {
            Some(seeds) => (
                seeds
                    .iter()
                    .map(|s| s.as_u64().with_context(|| format!("a training seed in {v}")))
                    .collect::<anyhow::Result<Vec<u64>>>()?,
                v["per_seed_mean_rssi_dbm"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .map(Value::as_f64)
                    .collect(),
                v["seed_std_db"].as_f64(),
            ),
            None if reward_exponent.is_some() => (
                vec![sweep::default_training_seed()],
                vec![stats.map(|s| s.mean)],
                stats.map(|_| 0.0),
            ),
            None => (Vec::new(), Vec::new(), None),
        };
        if per_seed_mean_dbm.len() != training_seeds.len() {
            let (seeds, means) = (training_seeds.len(), per_seed_mean_dbm.len());
            anyhow::bail!("{seeds} training seeds but {means} per-seed means in {v}");
        }
        Ok(Entry {
            row,
            jobs: ids,
            training_seeds,
            per_seed_mean_dbm,
            stats,
            seed_std_db,
            episodes: v["episodes"].as_u64(),
        })
    }
}

/// The entries of a `results.json` (one written before training seeds were an axis reads
/// as one run per learned row, at [`sweep::default_training_seed`]), their jobs numbered in order of first appearance (the plan's
/// order: a job is created by its first row).
pub fn entries_from_results(results: &Value) -> anyhow::Result<Vec<Entry>> {
    let mut known: Vec<String> = Vec::new();
    let list = results["entries"].as_array().context("results.json has no `entries`")?;
    list.iter().map(|v| Entry::from_json(v, &mut known)).collect()
}

fn stats_cell(s: Option<Stats>) -> String {
    s.map_or_else(|| "missing".to_string(), |s| format!("{:.2} ± {:.2}", s.mean, s.std))
}

/// A methods-table cell: a learned method's mean over training seeds ± the std between
/// them (the mean alone with one seed), a reference method's mean.
fn seed_mean_cell(e: &Entry) -> String {
    match (e.stats, e.shown_seed_std()) {
        (None, _) => "missing".to_string(),
        (Some(s), Some(between)) => format!("{:.2} ± {between:.2}", s.mean),
        (Some(s), None) => format!("{:.2}", s.mean),
    }
}

/// The training seeds of a row, and which of them have no results (`—`: a reference).
fn training_seeds_cell(e: &Entry) -> String {
    if e.training_seeds.is_empty() {
        return "—".to_string();
    }
    let list = |s: &[u64]| s.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    let missing = e.missing_seeds();
    if missing.is_empty() {
        list(&e.training_seeds)
    } else if missing.len() == e.training_seeds.len() {
        format!("{} (all missing)", list(&e.training_seeds))
    } else {
        format!("{} ({} missing)", list(&e.training_seeds), list(&missing))
    }
}

/// Each training seed's mean, in the row's seed order (`—`: a reference).
fn per_seed_cell(e: &Entry) -> String {
    if e.per_seed_mean_dbm.is_empty() {
        return "—".to_string();
    }
    let cell = |m: &Option<f64>| m.map_or_else(|| "missing".to_string(), |m| format!("{m:.2}"));
    e.per_seed_mean_dbm.iter().map(cell).collect::<Vec<_>>().join(" / ")
}

fn opt_cell(v: Option<f64>, signed: bool) -> String {
    match v {
        Some(v) if signed => format!("{v:+.2}"),
        Some(v) => format!("{v:.2}"),
        None => "—".to_string(),
    }
}

fn episodes_cell(e: Option<u64>) -> String {
    e.map_or_else(|| "—".to_string(), |e| e.to_string())
}

struct Report {
    entries: Vec<Entry>,
}

impl Report {
    fn of(&self, experiment: Experiment) -> impl Iterator<Item = &Entry> {
        self.entries.iter().filter(move |e| e.row.experiment == experiment)
    }

    fn mean(&self, experiment: Experiment, pred: impl Fn(&Row) -> bool) -> Option<f64> {
        self.of(experiment).find(|e| pred(&e.row)).and_then(|e| e.stats).map(|s| s.mean)
    }

    fn methods_table(&self, md: &mut String) {
        let _ = writeln!(md, "## Methods (conference room)\n");
        let _ = writeln!(
            md,
            "A learned method is trained once per training seed; each seed's run is evaluated \
             and its RSSI pooled over evaluation seeds, ticks and users. The RSSI column gives \
             the mean of the seeds' means ± their sample std between training seeds (n − 1; \
             the mean alone with one seed), over the seeds with results; `per seed` lists each seed's \
             mean. Reference methods train nothing: their mean only (`std_rssi_dbm` in \
             `results.json` holds the pooled std over ticks and users of every row).\n"
        );
        let _ = writeln!(
            md,
            "| method | users | episodes | training seeds | RSSI mean ± between-seed std (dBm) | per seed | paper (dBm) | ours − paper (dB) |\n|---|---|---|---|---|---|---|---|"
        );
        let mut users: Vec<usize> = self.of(Experiment::Methods).map(|e| e.row.users).collect();
        users.extend(PAPER_METHODS.iter().map(|p| p.1));
        users.sort_unstable();
        users.dedup();
        for u in users {
            for e in self.of(Experiment::Methods).filter(|e| e.row.users == u) {
                let paper =
                    PAPER_METHODS.iter().find(|p| p.0 == e.row.method && p.1 == u).map(|p| p.2);
                let diff = e.stats.zip(paper).map(|(s, p)| s.mean - p);
                let _ = writeln!(
                    md,
                    "| {} | {u} | {} | {} | {} | {} | {} | {} |",
                    e.row.method,
                    episodes_cell(e.episodes),
                    training_seeds_cell(e),
                    seed_mean_cell(e),
                    per_seed_cell(e),
                    opt_cell(paper, false),
                    opt_cell(diff, true)
                );
            }
            for p in PAPER_METHODS.iter().filter(|p| p.1 == u) {
                if !self.of(Experiment::Methods).any(|e| e.row.method == p.0 && e.row.users == u) {
                    let _ = writeln!(
                        md,
                        "| {} | {u} | — | — | not in this sweep | — | {:.2} | — |",
                        p.0, p.2
                    );
                }
            }
        }
        md.push('\n');
    }

    /// Max − min of the reward-exponent runs' means (`None` until every run has one).
    fn reward_band(&self) -> Option<f64> {
        let reward: Vec<f64> =
            self.of(Experiment::RewardExponent).filter_map(|e| e.stats.map(|s| s.mean)).collect();
        let planned = self.of(Experiment::RewardExponent).count();
        (planned > 0 && reward.len() == planned).then(|| {
            reward.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                - reward.iter().copied().fold(f64::INFINITY, f64::min)
        })
    }

    fn derived_table(&self, md: &mut String) {
        let m = |method: &str, users: usize| {
            self.mean(Experiment::Methods, |r| r.method == method && r.users == users)
        };
        let diff = |a: Option<f64>, b: Option<f64>| a.zip(b).map(|(a, b)| a - b);
        let band = self.reward_band();
        let _ = writeln!(md, "## Scaling and sensitivity\n");
        let _ = writeln!(md, "| quantity | ours (dB) | paper (dB) |\n|---|---|---|");
        let rows = [
            (
                "per-user loss from 2 to 4 users (allocator)",
                diff(m("allocator", 2), m("allocator", 4)),
                Some(PAPER_PER_USER_LOSS_DB),
            ),
            (
                "allocator − no-compat, 2 users",
                diff(m("allocator", 2), m("no-compat", 2)),
                Some(1.40),
            ),
            (
                "allocator − no-compat, 4 users",
                diff(m("allocator", 4), m("no-compat", 4)),
                Some(3.54),
            ),
            (
                "allocator − no-allocator, 2 users",
                diff(m("allocator", 2), m("no-allocator", 2)),
                Some(2.81),
            ),
            (
                "allocator − no-allocator, 4 users",
                diff(m("allocator", 4), m("no-allocator", 4)),
                Some(7.94),
            ),
        ];
        let band_row =
            ("reward exponents n = 0…4: max − min of the means", band, Some(PAPER_REWARD_BAND_DB));
        // (a sweep without the reward-exponent experiment has no band)
        let reward_runs = self.of(Experiment::RewardExponent).next().is_some();
        for (name, ours, paper) in rows.into_iter().chain(reward_runs.then_some(band_row)) {
            let _ =
                writeln!(md, "| {name} | {} | {} |", opt_cell(ours, false), opt_cell(paper, false));
        }
        md.push('\n');
    }

    fn aperture_table(&self, md: &mut String) {
        let refs = ["heuristic", "oracle", "static", "none"];
        let _ = writeln!(md, "## Aperture (allocator, 2 users)\n");
        let _ = writeln!(
            md,
            "| aperture | tiles per array | episodes | allocator (dBm) | paper (dBm) | {} |\n|---|---|---|---|---|{}",
            refs.join(" | "),
            "---|".repeat(refs.len())
        );
        for e in self.of(Experiment::Aperture).filter(|e| e.row.method == "allocator") {
            let paper = PAPER_APERTURES.iter().find(|p| p.0 == e.row.aperture_rows).map(|p| p.1);
            let cells: Vec<String> = refs
                .iter()
                .map(|m| {
                    let found = self
                        .of(Experiment::Aperture)
                        .find(|x| x.row.scenario == e.row.scenario && x.row.method == *m);
                    found.map_or_else(|| "—".to_string(), |x| stats_cell(x.stats))
                })
                .collect();
            let _ = writeln!(
                md,
                "| r{} | {} | {} | {} | {} | {} |",
                e.row.aperture_rows,
                e.row.tiles_per_array,
                episodes_cell(e.episodes),
                stats_cell(e.stats),
                opt_cell(paper, false),
                cells.join(" | ")
            );
        }
        md.push('\n');
    }

    fn reward_table(&self, md: &mut String) {
        let _ = writeln!(md, "## Reward path-loss exponent (allocator, r7, 2 users)\n");
        let _ = writeln!(md, "| n | episodes | RSSI mean ± std (dBm) |\n|---|---|---|");
        for e in self.of(Experiment::RewardExponent) {
            let n = e.row.reward_exponent.map_or_else(|| "—".into(), |n| n.to_string());
            let _ =
                writeln!(md, "| {n} | {} | {} |", episodes_cell(e.episodes), stats_cell(e.stats));
        }
        let _ = writeln!(
            md,
            "\nPaper: every n within −65.23 … −64.42 dBm ({PAPER_REWARD_BAND_DB} dB band).\n"
        );
    }

    /// Mean RSSI of `method` at `sigma` in the localization experiment, with or without
    /// fix tracking (σ = 0 has one row: tracking is the identity there).
    fn localization_mean(&self, method: &str, sigma: f32, tracked: bool) -> Option<f64> {
        self.mean(Experiment::Localization, |r| {
            r.method == method
                && r.loc_sigma_m == sigma
                && (r.track_fixes == tracked || sigma == 0.0)
        })
    }

    /// Loss of `method` at `sigma` against its own σ = 0 run, dB.
    fn localization_loss(&self, method: &str, sigma: f32, tracked: bool) -> Option<f64> {
        let at = |s: f32| self.localization_mean(method, s, tracked);
        at(0.0).zip(at(sigma)).map(|(a, b)| a - b)
    }

    fn localization_table(&self, md: &mut String) {
        let _ =
            writeln!(md, "## Localization error (error-matched training, allocator, 2 users)\n");
        let _ = writeln!(
            md,
            "*held*: the device holds the last fix (the paper's protocol). *tracked*: the \
             device knows σ and tracks the fixes with the steady-state Kalman gain of the \
             users' random walk (`tessera_shared::tracking`, `train/eval --track-fixes`); \
             the allocator is trained with the same tracking. Losses are against the same \
             method at σ = 0.\n"
        );
        let _ = writeln!(
            md,
            "| σ (m) | episodes | allocator, held (dBm) | loss (dB) | paper loss (dB) | allocator, tracked (dBm) | loss (dB) | heuristic, held (dBm) | loss (dB) | heuristic, tracked (dBm) | loss (dB) |\n|---|---|---|---|---|---|---|---|---|---|---|"
        );
        // At σ = 0 tracking is the identity: the tracked columns repeat the held run.
        let find = |method: &str, sigma: f32, tracked: bool| {
            self.of(Experiment::Localization).find(|x| {
                x.row.method == method
                    && x.row.loc_sigma_m == sigma
                    && (x.row.track_fixes == tracked || sigma == 0.0)
            })
        };
        let cell = |e: Option<&Entry>| e.map_or_else(|| "—".to_string(), |x| stats_cell(x.stats));
        for e in self
            .of(Experiment::Localization)
            .filter(|e| e.row.method == "allocator" && !e.row.track_fixes)
        {
            let sigma = e.row.loc_sigma_m;
            let paper = if sigma == 0.0 {
                Some(0.0)
            } else {
                PAPER_LOC_LOSS.iter().find(|p| p.0 == sigma).map(|p| p.1)
            };
            let loss = |m: &str, t: bool| opt_cell(self.localization_loss(m, sigma, t), false);
            let _ = writeln!(
                md,
                "| {sigma} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                episodes_cell(e.episodes),
                stats_cell(e.stats),
                loss("allocator", false),
                opt_cell(paper, false),
                cell(find("allocator", sigma, true)),
                loss("allocator", true),
                cell(find("heuristic", sigma, false)),
                loss("heuristic", false),
                cell(find("heuristic", sigma, true)),
                loss("heuristic", true),
            );
        }
        let _ = writeln!(md, "\n![Localization loss](figures/localization_loss.png)\n");
    }

    /// Loss against σ per method and tracking, next to the paper's.
    fn plot_localization_loss(&self, path: &Path) -> anyhow::Result<()> {
        use plotters::prelude::*;
        use tessera_firmware_sim::report::font;
        let sigmas = sweep::PAPER_LOC_SIGMAS;
        let series = |method: &str, tracked: bool| -> Vec<(f64, f64)> {
            sigmas
                .iter()
                .filter_map(|&s| Some((f64::from(s), self.localization_loss(method, s, tracked)?)))
                .collect()
        };
        type Line = (String, Vec<(f64, f64)>, RGBColor);
        let mut lines: Vec<Line> = vec![
            ("allocator, held".into(), series("allocator", false), RGBColor(31, 119, 180)),
            ("allocator, tracked".into(), series("allocator", true), RGBColor(255, 127, 14)),
            ("heuristic, held".into(), series("heuristic", false), RGBColor(44, 160, 44)),
            ("heuristic, tracked".into(), series("heuristic", true), RGBColor(214, 39, 40)),
        ];
        let paper = core::iter::once((0.0, 0.0))
            .chain(PAPER_LOC_LOSS.iter().map(|p| (f64::from(p.0), p.1)));
        lines.push(("paper (allocator)".into(), paper.collect(), RGBColor(80, 80, 80)));
        let hi = lines.iter().flat_map(|l| l.1.iter().map(|p| p.1)).fold(1.0, f64::max);
        let lo = lines.iter().flat_map(|l| l.1.iter().map(|p| p.1)).fold(0.0, f64::min);
        font::register();
        let root = BitMapBackend::new(path, (960, 600)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Loss against σ = 0 (dB)", (font::FAMILY, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..3.1f64, (lo - 1.0)..(hi + 1.0))?;
        chart
            .configure_mesh()
            .x_desc("localization σ per axis (m)")
            .y_desc("loss (dB)")
            .label_style((font::FAMILY, 14))
            .draw()?;
        for (label, points, color) in &lines {
            let style = ShapeStyle::from(color).stroke_width(2);
            chart
                .draw_series(LineSeries::new(points.iter().copied(), style))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, style.filled())))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((font::FAMILY, 14))
            .draw()?;
        root.present()?;
        Ok(())
    }
}

/// A README methods cell, with the minus sign: a learned method's mean over training
/// seeds ± the std between them (no ± with one seed) and how many seeds have results (`2 of 3 seeds` when some
/// have none), a reference method's mean, `missing` where there is none.
fn readme_seed_cell(e: Option<&Entry>) -> String {
    let Some((e, s)) = e.and_then(|e| Some((e, e.stats?))) else { return "missing".into() };
    if e.training_seeds.is_empty() {
        return number(s.mean, 2);
    }
    let mean = match e.shown_seed_std() {
        Some(between) => format!("{} ± {}", number(s.mean, 2), number(between, 2)),
        None => number(s.mean, 2),
    };
    let (planned, present) = (e.training_seeds.len(), e.per_seed_mean_dbm.iter().flatten().count());
    let noun = if planned == 1 { "seed" } else { "seeds" };
    let count = if present == planned {
        format!("{planned} {noun}")
    } else {
        format!("{present} of {planned} {noun}")
    };
    format!("{mean} ({count})")
}

fn readme_value(v: Option<f64>) -> String {
    v.map_or_else(|| "—".into(), |v| number(v, 2))
}

/// The distinct values of `items`, in first-seen order.
fn distinct<T: PartialEq>(items: impl IntoIterator<Item = T>) -> Vec<T> {
    let mut seen: Vec<T> = Vec::new();
    for i in items {
        if !seen.contains(&i) {
            seen.push(i);
        }
    }
    seen
}

/// [`distinct`] values as cells joined with ` / `.
fn joined<T: PartialEq>(items: impl IntoIterator<Item = T>, cell: impl Fn(&T) -> String) -> String {
    distinct(items).iter().map(cell).collect::<Vec<_>>().join(" / ")
}

impl Report {
    /// README's methods table: each method's RSSI per user count next to the paper's.
    fn readme_methods(&self, results: &Value) -> String {
        let rows: Vec<&Entry> = self.of(Experiment::Methods).collect();
        let mut users: Vec<usize> = rows.iter().map(|e| e.row.users).collect();
        users.sort_unstable();
        users.dedup();
        let mut md = String::from("| method |");
        for u in &users {
            md.push_str(&format!(" {u} users (dBm) |"));
        }
        let paper_users = users.iter().map(usize::to_string).collect::<Vec<_>>().join(" / ");
        md.push_str(&format!(" paper, {paper_users} users (dBm) |\n|---|"));
        md.push_str(&"---|".repeat(users.len() + 1));
        md.push('\n');
        for m in distinct(rows.iter().map(|e| e.row.method.as_str())) {
            md.push_str(&format!("| {m} |"));
            for &u in &users {
                let found = rows.iter().find(|e| e.row.method == m && e.row.users == u);
                md.push_str(&format!(" {} |", readme_seed_cell(found.copied())));
            }
            let paper: Vec<Option<f64>> = users
                .iter()
                .map(|&u| PAPER_METHODS.iter().find(|p| p.0 == m && p.1 == u).map(|p| p.2))
                .collect();
            let cell = if paper.iter().all(Option::is_none) {
                "—".to_string()
            } else {
                paper.iter().map(|&p| readme_value(p)).collect::<Vec<_>>().join(" / ")
            };
            md.push_str(&format!(" {cell} |\n"));
        }
        let episodes = joined(rows.iter().filter_map(|e| e.episodes), u64::to_string);
        let seeds = results["eval_seeds"].as_array().map_or_else(String::new, |s| {
            s.iter().map(Value::to_string).collect::<Vec<_>>().join(", ")
        });
        let training = joined(
            rows.iter().filter(|e| !e.training_seeds.is_empty()).map(|e| &e.training_seeds),
            |s| s.iter().map(u64::to_string).collect::<Vec<_>>().join(", "),
        );
        md.push_str(&format!(
            "\nLearned methods: {episodes} episodes, training seeds {training}. RSSI of a \
             learned method: the mean over its training seeds ± the sample std between them \
             (the mean alone with one seed), each seed's RSSI pooled over evaluation seeds {seeds}, ticks \
             and users; of a reference method (no training): the mean over the same.",
        ));
        let hours = |key: &str| results[key].as_f64().map(|s| number(s / 3600.0, 2));
        if let (Some(session), Some(compute)) =
            (hours("session_wall_time_s"), hours("compute_wall_time_s"))
        {
            md.push_str(&format!(
                " Wall time recorded by the sweep's invocations: {session} h; by the jobs' \
                 train and eval subprocesses, summed: {compute} h."
            ));
        }
        md.push('\n');
        md
    }

    /// README's ablations table: aperture, reward exponent and localization error of the
    /// allocator next to the paper's.
    fn readme_ablations(&self, preset: &str) -> String {
        let allocator = |e: Experiment| -> Vec<&Entry> {
            self.of(e).filter(|x| x.row.method == "allocator").collect()
        };
        let ablations: Vec<&Entry> =
            [Experiment::Aperture, Experiment::RewardExponent, Experiment::Localization]
                .into_iter()
                .flat_map(allocator)
                .collect();
        if ablations.is_empty() {
            return no_ablations(preset);
        }
        let users = joined(ablations.iter().map(|e| e.row.users), usize::to_string);
        let episodes = joined(ablations.iter().filter_map(|e| e.episodes), u64::to_string);
        let mut md = format!(
            "| ablation (allocator, {users} users, {episodes} episodes) | ours | paper |\n|---|---|---|\n"
        );
        let apertures = allocator(Experiment::Aperture);
        let names = apertures.iter().map(|e| format!("r{}", e.row.aperture_rows));
        let heuristic = apertures.iter().map(|e| {
            self.of(Experiment::Aperture)
                .find(|x| x.row.scenario == e.row.scenario && x.row.method == "heuristic")
                .and_then(|x| x.stats)
                .map(|s| s.mean)
        });
        let paper = apertures
            .iter()
            .map(|e| PAPER_APERTURES.iter().find(|p| p.0 == e.row.aperture_rows).map(|p| p.1));
        let cells = |v: &mut dyn Iterator<Item = Option<f64>>| {
            v.map(readme_value).collect::<Vec<_>>().join(" / ")
        };
        let means = |rows: &[&Entry]| cells(&mut rows.iter().map(|e| e.stats.map(|s| s.mean)));
        md.push_str(&format!(
            "| aperture {} (dBm) | {} | {} |\n| heuristic on the same apertures (dBm) | {} | — |\n",
            names.collect::<Vec<_>>().join(" / "),
            means(&apertures),
            cells(&mut paper.into_iter()),
            cells(&mut heuristic.into_iter()),
        ));
        let reward = allocator(Experiment::RewardExponent);
        let exponents = reward
            .iter()
            .map(|e| e.row.reward_exponent.map_or_else(|| "—".to_string(), |n| n.to_string()));
        md.push_str(&format!(
            "| reward exponent n = {} (dBm) | {} | — |\n| reward exponents: band of the means (dB) | {} | {} |\n",
            exponents.collect::<Vec<_>>().join(" / "),
            means(&reward),
            readme_value(self.reward_band()),
            number(PAPER_REWARD_BAND_DB, 2),
        ));
        let sigmas: Vec<f32> = allocator(Experiment::Localization)
            .iter()
            .filter(|e| !e.row.track_fixes && e.row.loc_sigma_m > 0.0)
            .map(|e| e.row.loc_sigma_m)
            .collect();
        let loss = |tracked: bool| {
            cells(&mut sigmas.iter().map(|&s| self.localization_loss("allocator", s, tracked)))
        };
        let paper = sigmas.iter().map(|&s| PAPER_LOC_LOSS.iter().find(|p| p.0 == s).map(|p| p.1));
        md.push_str(&format!(
            "| localization loss against σ = 0, held, σ = {} m (dB) | {} | {} |\n\
             | localization loss, tracked (dB) | {} | — |\n",
            sigmas.iter().map(f32::to_string).collect::<Vec<_>>().join(" / "),
            loss(false),
            cells(&mut paper.into_iter()),
            loss(true),
        ));
        md
    }
}

/// What `RESULTS.md` and the README say in place of the ablation tables when the sweep
/// has none (`--preset methods`).
fn no_ablations(preset: &str) -> String {
    format!(
        "Ablations (aperture, reward exponent, localization error): not part of this sweep \
         (`--preset {preset}`); `--preset paper` runs them.\n"
    )
}

/// README.md's results blocks ([`METHODS_BLOCK`], [`ABLATIONS_BLOCK`]) from the contents
/// of a `results.json`: the README's figures are a function of that file alone.
pub fn readme_blocks(results: &Value) -> anyhow::Result<Vec<Block>> {
    let rep = Report { entries: entries_from_results(results)? };
    let block = |name: &str, body: String| Block {
        name: name.into(),
        command: README_COMMAND.into(),
        body,
    };
    Ok(vec![
        block(METHODS_BLOCK, rep.readme_methods(results)),
        block(ABLATIONS_BLOCK, rep.readme_ablations(results["preset"].as_str().unwrap_or("?"))),
    ])
}

/// Rewrites `readme`'s results blocks from the `results.json` text `json`.
fn rewrite_readme(readme: &Path, json: &str) -> anyhow::Result<()> {
    let results: Value = serde_json::from_str(json).context("results.json")?;
    rewrite_blocks(readme, &readme_blocks(&results)?)
}

fn flatness_cell(f: Flatness) -> String {
    match f {
        Flatness::TooShort => "too short to tell".into(),
        Flatness::Flat { change, range } => {
            format!("flat (trend {change:+.2} of range {range:.2})")
        }
        Flatness::Moving { change, range } => {
            format!("still moving (trend {change:+.2} of range {range:.2})")
        }
    }
}

/// A line chart of several training curves (episodic return against episodes).
fn plot_training(
    path: &Path,
    title: &str,
    curves: &[(String, &[(f64, f64)])],
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    use tessera_firmware_sim::report::font;
    let points = || curves.iter().flat_map(|c| c.1.iter());
    let x_max = points().map(|p| p.0).fold(1.0, f64::max);
    let lo = points().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = points().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let pad = ((hi - lo) * 0.05).max(0.1);
    font::register();
    let root = BitMapBackend::new(path, (960, 540)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (font::FAMILY, 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("episodes")
        .y_desc("episodic return")
        .label_style((font::FAMILY, 14))
        .draw()?;
    for (i, (label, curve)) in curves.iter().enumerate() {
        let c = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(curve.iter().copied(), c.stroke_width(2)))?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((font::FAMILY, 14))
        .draw()?;
    root.present().with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// `rssi[tick][user]` from an eval ticks CSV (`rssi_{k}_dbm` columns).
fn read_ticks(path: &Path) -> Option<Vec<Vec<f64>>> {
    let text = fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    let cols: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| h.starts_with("rssi_") && h.ends_with("_dbm"))
        .map(|(i, _)| i)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .filter_map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            cols.iter().map(|&i| c.get(i)?.parse().ok()).collect()
        })
        .collect();
    (!rows.is_empty() && !cols.is_empty()).then_some(rows)
}

/// The sweep's seed flags as the command line spells them (`--ablation-seeds` only for a
/// plan with ablations).
fn seeds_flags(plan: &sweep::Plan) -> String {
    let list = |s: &[u64]| s.iter().map(u64::to_string).collect::<Vec<_>>().join(",");
    let mut flags = format!(" --training-seeds {}", list(&plan.training_seeds));
    if plan.has_ablations() {
        flags.push_str(&format!(" --ablation-seeds {}", list(&plan.ablation_seeds)));
    }
    flags
}

/// `report`: writes `OUT/RESULTS.md`, `OUT/results.json`, `OUT/figures/*.png` (and with
/// `--readme` that file's results blocks); with `--from-json` only the README's blocks.
pub fn report(args: &ReportArgs) -> anyhow::Result<String> {
    if let (Some(json), Some(readme)) = (&args.from_json, &args.readme) {
        let text =
            fs::read_to_string(json).with_context(|| format!("cannot read {}", json.display()))?;
        rewrite_readme(readme, &text).with_context(|| format!("from {}", json.display()))?;
        return Ok(format!(
            "rewrote the results blocks of {} from {}\n",
            readme.display(),
            json.display()
        ));
    }
    let plan = load_plan(&args.runs)?;
    let mut outputs = Vec::new();
    for job in &plan.jobs {
        outputs.push(read_output(job, &args.runs.join(job.id()))?);
    }
    let entries: Vec<Entry> = plan
        .rows
        .iter()
        .map(|row| {
            let per_job: Vec<Option<Stats>> =
                row.jobs.iter().map(|&j| outputs[j].evals.get(&row.method).copied()).collect();
            // The training length of the runs with results, else of any run.
            let with_results = row.jobs.iter().zip(&per_job).filter(|(_, s)| s.is_some());
            let episodes = with_results
                .map(|(j, _)| j)
                .chain(&row.jobs)
                .find_map(|&j| outputs[j].trained_episodes);
            Entry::aggregate(
                row.clone(),
                row.jobs.iter().map(|&j| plan.jobs[j].id()).collect(),
                row.jobs.iter().filter_map(|&j| plan.jobs[j].seed()).collect(),
                &per_job,
                episodes,
            )
        })
        .collect();
    let rep = Report { entries };
    let figures = args.out.join("figures");
    fs::create_dir_all(&figures).with_context(|| format!("cannot create {}", figures.display()))?;

    let mut md = format!(
        "# Results: the paper's experiments in our simulator\n\n\
         Generated by `tessera-train report --runs {} --out {}` from the outputs of \
         `tessera-train sweep --preset {}{}{}{}` — do not edit by hand. Evaluation: the \
         protocol of DESIGN.md §5 (300 ticks, users move 0.3 m every 2 ticks, servo \
         dynamics), RSSI pooled over evaluation seeds {:?} and over ticks and users. \
         Paper values: §IV of the study.\n\n",
        args.runs.display(),
        args.out.display(),
        plan.preset.name(),
        plan.episodes.map_or_else(String::new, |e| format!(" --episodes {e}")),
        plan.ablation_episodes.map_or_else(String::new, |e| format!(" --ablation-episodes {e}")),
        seeds_flags(&plan),
        plan.eval_seeds
    );
    for e in Experiment::ALL {
        if rep.of(e).next().is_none() {
            continue;
        }
        match e {
            Experiment::Methods => {
                rep.methods_table(&mut md);
                rep.derived_table(&mut md);
            }
            Experiment::Aperture => rep.aperture_table(&mut md),
            Experiment::RewardExponent => rep.reward_table(&mut md),
            Experiment::Localization => {
                rep.localization_table(&mut md);
                rep.plot_localization_loss(&figures.join("localization_loss.png"))?;
            }
        }
    }
    if !plan.has_ablations() {
        let _ = writeln!(md, "## Ablations\n\n{}", no_ablations(plan.preset.name()));
    }

    // Training runs.
    let _ = writeln!(
        md,
        "## Training runs\n\nFlatness: a least-squares line through the episodic-return \
         points of the last 20 % of a run's episodes (at least {MIN_FLAT_POINTS} points); \
         flat when it changes by less than {:.0} % of the curve's range (max − min) across \
         that window. Runs below the paper's {PAPER_EPISODES} episodes are flagged.\n\n\
         | run | episodes trained | paper scale | training curve | train wall (s) | eval wall (s) |\n|---|---|---|---|---|---|",
        FLAT_FRACTION * 100.0
    );
    for (job, o) in plan.jobs.iter().zip(&outputs) {
        if !matches!(job, Job::Train { .. }) {
            continue;
        }
        let scale = match o.trained_episodes {
            Some(e) if e >= PAPER_EPISODES => "yes".to_string(),
            Some(_) => format!("**no: below {PAPER_EPISODES}**"),
            None => "—".to_string(),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {scale} | {} | {:.0} | {:.0} |",
            job.id(),
            episodes_cell(o.trained_episodes),
            flatness_cell(flatness(&o.curve)),
            o.train_s,
            o.eval_s
        );
    }
    md.push('\n');

    // Missing.
    let missing: Vec<(usize, &Job)> =
        plan.jobs.iter().enumerate().filter(|(j, _)| !outputs[*j].finished).collect();
    let _ = writeln!(md, "## Missing runs\n");
    if missing.is_empty() {
        let _ = writeln!(md, "None: every job of the plan finished.\n");
    } else {
        let _ = writeln!(
            md,
            "{} of {} jobs have no results yet (their rows read `missing`):\n\n| job | state | rows |\n|---|---|---|",
            missing.len(),
            plan.jobs.len()
        );
        for (j, job) in &missing {
            let state = job_state(job, &args.runs.join(job.id()));
            let rows: Vec<String> = plan
                .rows
                .iter()
                .filter(|r| r.jobs.contains(j))
                .map(|r| format!("{}/{}", r.experiment.name(), r.method))
                .collect();
            let _ = writeln!(md, "| {} | {state:?} | {} |", job.id(), rows.join(", "));
        }
        md.push('\n');
    }

    // Wall time.
    let compute: f64 = outputs.iter().map(|o| o.train_s + o.eval_s).sum();
    let elapsed = sweep::session_wall_times(&args.runs);
    let session_s: f64 = elapsed.iter().sum();
    let _ = writeln!(
        md,
        "## Wall time\n\nSum over jobs of their subprocesses' wall time (train + eval, every \
         attempt): {compute:.0} s ({:.2} h). Sweep invocations: {}, {session_s:.0} s \
         ({:.2} h) of wall time in total (shards running at the same time each count).\n",
        compute / 3600.0,
        elapsed.len(),
        session_s / 3600.0
    );

    // Figures.
    let _ = writeln!(md, "## Figures\n");
    let seed = plan.eval_seeds.first().copied().unwrap_or(0);
    let mut users: Vec<usize> = rep.of(Experiment::Methods).map(|e| e.row.users).collect();
    users.dedup();
    let mut figs: Vec<(String, String, Vec<&Entry>)> = Vec::new();
    for u in &users {
        let rows: Vec<&Entry> = rep.of(Experiment::Methods).filter(|e| e.row.users == *u).collect();
        // One curve per training run, named by its seed when the row has several.
        let (jobs, outputs) = (&plan.jobs, &outputs);
        let curves: Vec<(String, &[(f64, f64)])> = rows
            .iter()
            .flat_map(|e| {
                let several = e.training_seeds.len() > 1;
                e.row.jobs.iter().filter_map(move |&j| {
                    let seed = jobs[j].seed()?;
                    let label = if several {
                        format!("{} (seed {seed})", e.row.method)
                    } else {
                        e.row.method.clone()
                    };
                    Some((label, outputs[j].curve.as_slice()))
                })
            })
            .filter(|c| !c.1.is_empty())
            .collect();
        let name = format!("training_{u}ue.png");
        if curves.is_empty() {
            let _ = writeln!(md, "- `{name}`: no training curves yet");
        } else {
            plot_training(&figures.join(&name), &format!("Training, {u} users"), &curves)?;
            let _ = writeln!(md, "![training, {u} users](figures/{name})\n");
        }
        figs.push((format!("eval_methods_{u}ue.png"), format!("Evaluation, {u} users"), rows));
    }
    let allocator = |e: Experiment| -> Vec<&Entry> {
        rep.of(e).filter(|x| x.row.method == "allocator").collect()
    };
    figs.push((
        "eval_aperture.png".into(),
        "Aperture (allocator)".into(),
        allocator(Experiment::Aperture),
    ));
    figs.push((
        "eval_reward_exponent.png".into(),
        "Reward exponent (allocator)".into(),
        allocator(Experiment::RewardExponent),
    ));
    let (held, tracked): (Vec<&Entry>, Vec<&Entry>) =
        allocator(Experiment::Localization).into_iter().partition(|e| !e.row.track_fixes);
    figs.push((
        "eval_localization.png".into(),
        "Localization error (allocator, held)".into(),
        held,
    ));
    figs.push((
        "eval_localization_tracked.png".into(),
        "Localization error (allocator, tracked)".into(),
        tracked,
    ));
    for (name, title, rows) in figs {
        if rows.is_empty() {
            continue;
        }
        // A row's ticks are those of its first finished run (its first training seed's).
        let data: Vec<(String, Vec<Vec<f64>>)> = rows
            .iter()
            .filter_map(|e| {
                let job = e.row.jobs.iter().find(|&&j| outputs[j].finished)?;
                let dir = args.runs.join(plan.jobs[*job].id()).join("eval");
                let ticks = read_ticks(&dir.join(format!("ticks_{}_{seed}.csv", e.row.method)))?;
                let label = match e.row.experiment {
                    Experiment::Methods => e.row.method.clone(),
                    Experiment::Aperture => format!("r{}", e.row.aperture_rows),
                    Experiment::RewardExponent => {
                        format!("n = {}", e.row.reward_exponent.unwrap_or(f32::NAN))
                    }
                    Experiment::Localization => format!("σ = {} m", e.row.loc_sigma_m),
                    // (the tracked figure has its own file)
                };
                Some((label, ticks))
            })
            .collect();
        if data.is_empty() {
            let _ = writeln!(md, "- `{name}`: no evaluations yet");
            continue;
        }
        let series: Vec<RssiSeries<'_>> =
            data.iter().map(|(l, t)| RssiSeries { label: l, rssi_dbm: t }).collect();
        plot_rssi_comparison(&figures.join(&name), &format!("{title}, seed {seed}"), &series)?;
        let _ = writeln!(md, "![{title}](figures/{name})\n");
    }
    if let Some(notes) = &args.notes {
        let text = fs::read_to_string(notes)
            .with_context(|| format!("cannot read --notes {}", notes.display()))?;
        let _ = writeln!(md, "\n---\n\n{}", text.trim_end());
    }
    fs::write(args.out.join("RESULTS.md"), &md)?;

    let missing_ids: Vec<String> = missing.iter().map(|(_, j)| j.id()).collect();
    let json = json!({
        "preset": plan.preset.name(),
        "generated_by": "tessera-train report",
        "eval_seeds": plan.eval_seeds,
        "entries": rep.entries.iter().map(Entry::json).collect::<Vec<_>>(),
        "missing_jobs": missing_ids,
        "compute_wall_time_s": compute,
        "session_wall_time_s": session_s,
    });
    let json = serde_json::to_string_pretty(&json)? + "\n";
    fs::write(args.out.join("results.json"), &json)?;
    // From the text written, so the README is what `--from-json` gives for that file.
    if let Some(readme) = &args.readme {
        rewrite_readme(readme, &json)?;
    }
    Ok(format!(
        "{} rows ({} missing), {} of {} jobs finished: wrote {} and {}\n",
        rep.entries.len(),
        rep.entries.iter().filter(|e| e.stats.is_none()).count(),
        plan.jobs.len() - missing.len(),
        plan.jobs.len(),
        args.out.join("RESULTS.md").display(),
        args.out.join("results.json").display()
    ))
}
