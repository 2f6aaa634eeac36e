//! The report's numbers: seed pooling ([`Stats`]), the flatness verdict of a training
//! curve, and one [`Entry`] per table row as `results.json` holds it (written and read
//! back).

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::study::plan::{Experiment, Row, default_training_seed};

/// Fraction of the curve's range below which the last-20 % trend counts as flat.
pub const FLAT_FRACTION: f64 = 0.05;
/// Fewest points in the last 20 % for a flatness verdict.
pub const MIN_FLAT_POINTS: usize = 5;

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

/// An `f32` setting as the `f64` of its shortest decimal (`0.1`, not `0.10000000149…`).
fn f32_decimal(x: f32) -> f64 {
    format!("{x}").parse().unwrap_or(f64::NAN)
}

/// `results.json`: the report's entries and the sweep's totals. The fields are in
/// alphabetical order, the order the file has always had (it was written from a
/// `serde_json` map); every key but `entries` may be missing when read.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Results {
    /// Seconds of every job's train and eval subprocesses, summed.
    #[serde(default)]
    pub compute_wall_time_s: Option<f64>,
    /// One per table row, in the plan's row order.
    pub entries: Vec<ResultEntry>,
    /// The plan's evaluation seeds.
    #[serde(default)]
    pub eval_seeds: Option<Vec<u64>>,
    /// `"tessera-train report"`.
    #[serde(default)]
    pub generated_by: String,
    /// The ids of the jobs without results.
    #[serde(default)]
    pub missing_jobs: Vec<String>,
    /// The sweep preset's name.
    #[serde(default)]
    pub preset: Option<String>,
    /// Seconds of the sweep's recorded invocations, summed.
    #[serde(default)]
    pub session_wall_time_s: Option<f64>,
}

/// One `results.json` entry ([`Entry::record`]; read back by [`entries_from_results`]).
/// Fields in alphabetical order, as [`Results`]'; `users`, `aperture`,
/// `missing_training_seeds` and `status` are written for readers and not read back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultEntry {
    /// `r{rows}`.
    #[serde(default)]
    pub aperture: String,
    /// Episodes the training used (training rows).
    #[serde(default)]
    pub episodes: Option<u64>,
    /// Evaluation seeds pooled (`None`: no results).
    #[serde(default)]
    pub eval_seeds: Option<usize>,
    /// The experiment's name.
    pub experiment: String,
    /// Whether the device tracked the fixes.
    #[serde(default)]
    pub fix_tracking: bool,
    /// The one job of an entry from before training seeds were an axis (never written).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub job: Option<String>,
    /// The row's job ids (`None`: an entry with `job` instead).
    #[serde(default)]
    pub jobs: Option<Vec<String>>,
    /// Localization σ, metres.
    pub loc_sigma_m: f64,
    /// Mean RSSI, dBm (`None`: no results).
    #[serde(default)]
    pub mean_rssi_dbm: Option<f64>,
    /// The method's name.
    pub method: String,
    /// The training seeds without results.
    #[serde(default)]
    pub missing_training_seeds: Vec<u64>,
    /// Each training seed's mean RSSI, dBm (`None`: no results).
    #[serde(default)]
    pub per_seed_mean_rssi_dbm: Vec<Option<f64>>,
    /// The reward's path-loss exponent (`None`: a reference method, which trains nothing).
    #[serde(default)]
    pub reward_exponent: Option<f64>,
    /// The scenario's name.
    pub scenario: String,
    /// Sample std between the training seeds' means, dB.
    #[serde(default)]
    pub seed_std_db: Option<f64>,
    /// `ok`, `partial` or `missing`.
    #[serde(default)]
    pub status: String,
    /// Pooled std of the RSSI, dB (`None`: no results).
    #[serde(default)]
    pub std_rssi_dbm: Option<f64>,
    /// The training seeds (`None`: an entry from before training seeds were an axis).
    #[serde(default)]
    pub training_seeds: Option<Vec<u64>>,
    /// Users in the scenario.
    #[serde(default)]
    pub users: usize,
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
    pub(super) fn shown_seed_std(&self) -> Option<f64> {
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

    /// The `results.json` entry.
    pub fn record(&self) -> ResultEntry {
        let r = &self.row;
        ResultEntry {
            aperture: format!("r{}", r.aperture_rows),
            episodes: self.episodes,
            eval_seeds: self.stats.map(|s| s.seeds),
            experiment: r.experiment.name().to_string(),
            fix_tracking: r.track_fixes,
            job: None,
            jobs: Some(self.jobs.clone()),
            loc_sigma_m: f32_decimal(r.loc_sigma_m),
            mean_rssi_dbm: self.stats.map(|s| s.mean),
            method: r.method.clone(),
            missing_training_seeds: self.missing_seeds(),
            per_seed_mean_rssi_dbm: self.per_seed_mean_dbm.clone(),
            reward_exponent: r.reward_exponent.map(f32_decimal),
            scenario: r.scenario.clone(),
            seed_std_db: self.seed_std_db,
            status: self.status().to_string(),
            std_rssi_dbm: self.stats.map(|s| s.std),
            training_seeds: Some(self.training_seeds.clone()),
            users: r.users,
        }
    }

    /// Reads back an entry [`Entry::record`] wrote; `known` lists the job ids seen so far
    /// (results keep the jobs' ids only): the row's jobs are their indices there, new ids
    /// appended. An entry from before training seeds were an axis (a `job` id, no
    /// `training_seeds`) reads as one run at [`default_training_seed`].
    fn from_record(v: &ResultEntry, known: &mut Vec<String>) -> anyhow::Result<Entry> {
        let at = || format!("{} / {} / {}", v.experiment, v.scenario, v.method);
        let experiment = Experiment::from_name(&v.experiment)
            .with_context(|| format!("unknown experiment in {}", at()))?;
        let reward_exponent = v.reward_exponent.map(|n| n as f32);
        let ids: Vec<String> = match (&v.jobs, &v.job) {
            (Some(list), _) => list.clone(),
            (None, Some(job)) => vec![job.clone()],
            (None, None) => anyhow::bail!("`job` in {}", at()),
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
            &v.scenario,
            &v.method,
            reward_exponent,
            v.loc_sigma_m as f32,
            v.fix_tracking,
            jobs,
        )?;
        let stats = match (v.mean_rssi_dbm, v.std_rssi_dbm) {
            (Some(mean), Some(std)) => Some(Stats { mean, std, seeds: v.eval_seeds.unwrap_or(0) }),
            _ => None,
        };
        // Training rows are the ones with a reward exponent.
        let (training_seeds, per_seed_mean_dbm, seed_std_db) = match &v.training_seeds {
            Some(seeds) => (seeds.clone(), v.per_seed_mean_rssi_dbm.clone(), v.seed_std_db),
            None if reward_exponent.is_some() => {
                (vec![default_training_seed()], vec![stats.map(|s| s.mean)], stats.map(|_| 0.0))
            }
            None => (Vec::new(), Vec::new(), None),
        };
        if per_seed_mean_dbm.len() != training_seeds.len() {
            let (seeds, means) = (training_seeds.len(), per_seed_mean_dbm.len());
            anyhow::bail!("{seeds} training seeds but {means} per-seed means in {}", at());
        }
        Ok(Entry {
            row,
            jobs: ids,
            training_seeds,
            per_seed_mean_dbm,
            stats,
            seed_std_db,
            episodes: v.episodes,
        })
    }
}

/// The entries of a `results.json` (one written before training seeds were an axis reads
/// as one run per learned row, at [`default_training_seed`]), their jobs numbered in order of first appearance (the plan's
/// order: a job is created by its first row).
pub fn entries_from_results(results: &Results) -> anyhow::Result<Vec<Entry>> {
    let mut known: Vec<String> = Vec::new();
    results.entries.iter().map(|v| Entry::from_record(v, &mut known)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed `docs/results.json` (written from a `serde_json` map before these
    /// types) reads into [`Results`] and is written back as the map it was: the same text
    /// as the `serde_json::Value` read from it (serde_json's default float parsing may
    /// move a number by one ulp, for both alike).
    #[test]
    fn the_committed_results_json_round_trips() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/results.json");
        let text = std::fs::read_to_string(path).unwrap();
        let results: Results = serde_json::from_str(&text).unwrap();
        assert!(!results.entries.is_empty());
        let map: serde_json::Value = serde_json::from_str(&text).unwrap();
        let written = serde_json::to_string_pretty(&results).unwrap();
        assert_eq!(written, serde_json::to_string_pretty(&map).unwrap());
        let entries = entries_from_results(&results).unwrap();
        let records: Vec<ResultEntry> = entries.iter().map(Entry::record).collect();
        assert_eq!(records, results.entries);
    }
}
