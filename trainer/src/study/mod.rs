//! The paper's experiments (§IV): [`plan`] (the run list of a preset: jobs, table rows),
//! [`state`] (where each job's folder stands, `sweep.json`, the settings check),
//! [`runner`] (`tessera-train sweep`: shards, subprocesses, session logs) and [`report`]
//! (`tessera-train report`: reading the job folders, tables, figures). Imports
//! [`crate::run_dir`] and [`crate::args`], never the CLI or the other subcommands: every
//! job runs them as a subprocess of the same binary.
//!
//! A [`plan::Plan`] holds the *jobs* (a training run, or an evaluation of the reference methods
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

pub mod plan;
pub mod report;
pub mod runner;
pub mod state;
