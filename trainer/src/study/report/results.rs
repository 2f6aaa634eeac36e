//! The report's numbers: seed pooling ([`Stats`]), the flatness verdict of a training
//! curve, and one [`Entry`] per table row as `results.json` holds it (written and read
//! back).

use anyhow::Context;
use serde_json::{Value, json};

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
    /// `training_seeds`) reads as one run at [`default_training_seed`].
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
            None if reward_exponent.is_some() => {
                (vec![default_training_seed()], vec![stats.map(|s| s.mean)], stats.map(|_| 0.0))
            }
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
/// as one run per learned row, at [`default_training_seed`]), their jobs numbered in order of first appearance (the plan's
/// order: a job is created by its first row).
pub fn entries_from_results(results: &Value) -> anyhow::Result<Vec<Entry>> {
    let mut known: Vec<String> = Vec::new();
    let list = results["entries"].as_array().context("results.json has no `entries`")?;
    list.iter().map(|v| Entry::from_json(v, &mut known)).collect()
}
