//! `tessera-train sweep`: runs a shard's unfinished jobs of a [`Plan`], each as `train`
//! and `eval` subprocesses of the same binary in its own folder, `--jobs` at a time, and
//! records every invocation's wall time in its session file.

use core::fmt::Write as _;
use core::str::FromStr;
use core::sync::atomic::{AtomicUsize, Ordering};
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command as Process, Stdio};
use std::sync::Mutex;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, bail};
use clap::Args;
use serde_json::json;

use crate::study::plan::{Job, Plan, PlanOptions, SweepPreset};
use crate::study::state::{
    FINISHED, JobState, SESSIONS_DIR, SESSIONS_HEADER, SWEEP_JSON, check_settings, job_state,
    write_atomic,
};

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

/// The wall time left, seconds, for `left` training jobs at the mean wall time of the
/// `done` ones (`done_s` in all), `parallel` at a time; `None` before the first finishes.
fn time_left_s(done: usize, done_s: f64, left: usize, parallel: usize) -> Option<f64> {
    (done > 0).then(|| done_s / done as f64 * left as f64 / parallel.max(1) as f64)
}

/// What a job of [`Progress`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum JobKind {
    /// Evaluated reference methods only.
    Reference,
    /// A training job: trained from scratch, or only finished a run begun before (its
    /// wall time is part of a run's, so it does not enter the estimate).
    Training { from_scratch: bool },
}

/// Training jobs finished by one invocation, and those of them timed from scratch.
#[derive(Debug, Default)]
struct Tally {
    done: usize,
    from_scratch: usize,
    from_scratch_s: f64,
}

/// The progress of one invocation's job list: the line printed after each job.
struct Progress {
    jobs: usize,
    training_jobs: usize,
    parallel: usize,
    trained: Mutex<Tally>,
}

impl Progress {
    /// Records the `ran`-th finished job (`kind`; `wall_s`: its wall time) and returns
    /// `[ran/jobs, ≈ T h left]`, the time left at the mean wall time of the training jobs
    /// run from scratch.
    fn record(&self, ran: usize, kind: JobKind, wall_s: f64) -> String {
        let mut trained = self.trained.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if let JobKind::Training { from_scratch } = kind {
            trained.done += 1;
            if from_scratch {
                trained.from_scratch += 1;
                trained.from_scratch_s += wall_s;
            }
        }
        let left = self.training_jobs.saturating_sub(trained.done);
        match time_left_s(trained.from_scratch, trained.from_scratch_s, left, self.parallel) {
            Some(s) => format!("[{ran}/{}, ≈ {:.1} h left]", self.jobs, s / 3600.0),
            None => format!("[{ran}/{}]", self.jobs),
        }
    }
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
    let trains = |j: &usize| matches!(plan.jobs[*j], Job::Train { .. });
    let progress = Progress {
        jobs: todo.len(),
        training_jobs: todo.iter().filter(|j| trains(j)).count(),
        parallel: args.jobs.max(1),
        trained: Mutex::new(Tally::default()),
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.jobs.max(1)).build()?;
    let results: Vec<(usize, anyhow::Result<()>)> = pool.install(|| {
        use rayon::prelude::*;
        todo.par_iter()
            .map(|&j| {
                let job = &plan.jobs[j];
                let dir = args.out.join(job.id());
                let state = job_state(job, &dir);
                eprintln!("start  {} ({state:?})", job.id());
                let kind = if trains(&j) {
                    JobKind::Training { from_scratch: state == JobState::Fresh }
                } else {
                    JobKind::Reference
                };
                let t = Instant::now();
                let r = run_job(&plan, job, &dir, exe, base);
                let verdict = if r.is_ok() { "done" } else { "FAILED" };
                let wall_s = t.elapsed().as_secs_f64();
                let ran = finished.fetch_add(1, Ordering::SeqCst) + 1;
                let line = progress.record(ran, kind, wall_s);
                eprintln!("{verdict:<6} {} in {wall_s:.0} s {line}", job.id());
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_time_left_is_the_mean_training_job_over_the_parallel_slots() {
        assert_eq!(time_left_s(0, 0.0, 10, 2), None);
        // Two jobs of 600 and 900 s: 750 s each for 6 more, two at a time.
        assert_eq!(time_left_s(2, 1500.0, 6, 2), Some(2250.0));
        assert_eq!(time_left_s(3, 900.0, 0, 2), Some(0.0));
        let progress = Progress {
            jobs: 5,
            training_jobs: 4,
            parallel: 1,
            trained: Mutex::new(Tally::default()),
        };
        let (fresh, resumed) =
            (JobKind::Training { from_scratch: true }, JobKind::Training { from_scratch: false });
        // A reference job (no training) and a resumed run's last stretch give no estimate.
        assert_eq!(progress.record(1, JobKind::Reference, 2.0), "[1/5]");
        assert_eq!(progress.record(2, resumed, 60.0), "[2/5]");
        // 3 training jobs left at the one full run's 1,800 s.
        assert_eq!(progress.record(3, fresh, 1800.0), "[3/5, ≈ 1.0 h left]");
        assert_eq!(progress.record(4, resumed, 10.0), "[4/5, ≈ 0.5 h left]");
        assert_eq!(progress.record(5, fresh, 5400.0), "[5/5, ≈ 0.0 h left]");
    }
}
