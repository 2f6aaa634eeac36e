//! Reading a job's folder: its evaluation summaries, training curve, episodes and wall
//! times (`JobOutput`), and an evaluation's ticks CSV.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use anyhow::Context;
use tessera_shared::Scenario;

use crate::metrics::{Column, MetricsCsv};
use crate::run_dir::summary::EvalSummary;
use crate::run_dir::{TRAINED_MARKER, load_run_args, read_seconds};
use crate::study::plan::Job;
use crate::study::report::results::{Stats, pooled};
use crate::study::state::{JobState, job_state};

/// What one job's folder holds.
#[derive(Clone, Debug, Default)]
pub(super) struct JobOutput {
    pub(super) finished: bool,
    pub(super) evals: BTreeMap<String, Stats>,
    pub(super) configured_episodes: Option<u64>,
    pub(super) trained_episodes: Option<u64>,
    pub(super) curve: Vec<(f64, f64)>,
    pub(super) train_s: f64,
    pub(super) eval_s: f64,
}

fn read_eval(path: &Path) -> anyhow::Result<BTreeMap<String, Stats>> {
    let text =
        fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let summaries: Vec<EvalSummary> = serde_json::from_str(&text)
        .with_context(|| format!("{}: an entry without method / mean / std", path.display()))?;
    let mut by_method: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for s in summaries {
        if s.mean_rssi_dbm.is_nan() || s.std_rssi_dbm.is_nan() {
            anyhow::bail!("{}: an entry without method / mean / std", path.display());
        }
        by_method.entry(s.method).or_default().push((s.mean_rssi_dbm, s.std_rssi_dbm));
    }
    Ok(by_method.into_iter().filter_map(|(m, v)| pooled(&v).map(|s| (m, s))).collect())
}

/// `(episode, episodic return)` of a metrics CSV.
fn read_curve(path: &Path, episode_ticks: f64) -> Vec<(f64, f64)> {
    let text = fs::read_to_string(path).unwrap_or_default();
    MetricsCsv::parse(&text)
        .rows()
        .filter_map(|row| {
            let step = row.get::<f64>(Column::GlobalStep)?;
            let ret = row.get::<f64>(Column::EpisodicReturn)?;
            Some((step / episode_ticks, ret))
        })
        .collect()
}

pub(super) fn read_output(job: &Job, dir: &Path) -> anyhow::Result<JobOutput> {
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
            let step = MetricsCsv::parse(&t)
                .rows()
                .filter_map(|r| r.get::<f64>(Column::GlobalStep))
                .last()?;
            Some((step / ticks).round() as u64)
        });
    }
    if o.finished {
        o.evals = read_eval(&dir.join("eval").join("eval.json"))?;
    }
    Ok(o)
}

/// `rssi[tick][user]` from an eval ticks CSV (`rssi_{k}_dbm` columns).
pub(super) fn read_ticks(path: &Path) -> Option<Vec<Vec<f64>>> {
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
