//! Where a sweep stands on disk: each job's [`JobState`] from the files in its folder,
//! `sweep.json` (what `report` rebuilds the plan from), the per-invocation session files
//! and the check that a job's folder holds a run with the sweep's settings.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::ValueEnum;
use tessera_firmware_sim::atomic_write;
use tessera_shared::Scenario;

use crate::args::TrainArgs;
use crate::run_dir::{TRAINED_MARKER, args_toml, load_run_args};
use crate::study::plan::{Job, Plan, PlanOptions, SweepPreset};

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
pub(super) const SESSIONS_HEADER: &str = "started_unix_s,elapsed_s,shard,jobs,ran,failed";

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

/// Writes `text` to `path` atomically ([`atomic_write::write_file`]), so readers and
/// other writers (shards, threads) only ever see a whole file.
pub(super) fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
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
    let mut table: toml::Table = args_toml(&a)?.parse()?;
    for key in NOT_TRAINING_SETTINGS {
        table.remove(key);
    }
    Ok(table)
}

/// Fails if `dir` holds a training run with other settings than `expected` (every
/// setting of `train` except [`NOT_TRAINING_SETTINGS`]); the error names each one.
pub(super) fn check_settings(expected: &TrainArgs, dir: &Path) -> anyhow::Result<()> {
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
