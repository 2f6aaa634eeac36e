//! `tessera-train report`: `RESULTS.md`, `results.json` and the figures from a sweep's
//! outputs, next to the paper's §IV numbers. Nothing in them is typed by hand: every
//! value comes from the run folders ([`crate::study`] docs), rows without outputs are
//! listed as missing.
//!
//! A learned method's row has one run per training seed (`sweep --training-seeds`): its
//! RSSI is the mean of the seeds' means (each pooled over evaluation seeds, ticks and
//! users) ± the sample std between training seeds; a row whose seeds have not all run is
//! `partial` (the numbers are over the seeds that have) and lists the missing ones.
//!
//! The README's results tables are generated too: [`tables::readme_blocks`] computes them from a
//! `results.json` alone (so `report --from-json docs/results.json --readme README.md`
//! regenerates them without the run folders, and a test checks README.md against the
//! committed `docs/results.json`).
//!
//! Flatness criterion of a training curve (stated in `RESULTS.md` too): fit a least-squares
//! line to the episodic-return points of the last 20 % of the run's episodes (at least
//! [`MIN_FLAT_POINTS`] points); the curve has flattened when that line changes by less
//! than [`FLAT_FRACTION`] of the curve's whole range (max − min over all points) across
//! the window.
//!
//! [`read`] reads the job folders, [`paper`] holds the paper's numbers, [`results`] aggregates them into `results.json`'s
//! entries, [`tables`] writes `RESULTS.md`'s and the README's tables, [`figures`] the
//! PNG figures.

pub mod figures;
pub mod paper;
pub mod read;
pub mod results;
pub mod tables;

use core::fmt::Write as _;
use std::fs;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use tessera_firmware_sim::report::rssi_plot::{RssiSeries, plot_rssi_comparison};

use crate::study::plan::{Experiment, Job, Plan};
use crate::study::state::{job_state, load_plan, session_wall_times};
use figures::plot_training;
use paper::PAPER_EPISODES;
use read::{read_output, read_ticks};
use results::{Entry, FLAT_FRACTION, MIN_FLAT_POINTS, Results, Stats, flatness};
use tables::{Report, episodes_cell, flatness_cell, no_ablations, rewrite_readme};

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

/// The sweep's seed flags as the command line spells them (`--ablation-seeds` only for a
/// plan with ablations).
fn seeds_flags(plan: &Plan) -> String {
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
                let mut users: Vec<usize> = rep.of(e).map(|r| r.row.users).collect();
                users.dedup();
                for u in users {
                    let name = format!("methods_{u}ue.png");
                    if rep.plot_methods(u, &figures.join(&name))? {
                        let _ = writeln!(md, "![Methods, {u} users](figures/{name})\n");
                    }
                }
                rep.derived_table(&mut md);
            }
            Experiment::Aperture => {
                rep.aperture_table(&mut md);
                if rep.plot_aperture(&figures.join("aperture.png"))? {
                    let _ = writeln!(md, "![Aperture](figures/aperture.png)\n");
                }
            }
            Experiment::RewardExponent => {
                rep.reward_table(&mut md);
                if rep.plot_reward_exponent(&figures.join("reward_exponent.png"))? {
                    let _ = writeln!(md, "![Reward exponent](figures/reward_exponent.png)\n");
                }
            }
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
    let elapsed = session_wall_times(&args.runs);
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
        // One group of curves per row: its training runs, one per seed.
        let (jobs, outputs) = (&plan.jobs, &outputs);
        let curves: Vec<figures::SeedCurves<'_>> = rows
            .iter()
            .map(|e| {
                let runs = e.row.jobs.iter().filter(|&&j| jobs[j].seed().is_some());
                let runs = runs.map(|&j| outputs[j].curve.as_slice()).filter(|c| !c.is_empty());
                (e.row.method.clone(), runs.collect::<Vec<_>>())
            })
            .filter(|(_, runs)| !runs.is_empty())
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
    let results = Results {
        compute_wall_time_s: Some(compute),
        entries: rep.entries.iter().map(Entry::record).collect(),
        eval_seeds: Some(plan.eval_seeds.clone()),
        generated_by: "tessera-train report".to_string(),
        missing_jobs: missing_ids,
        preset: Some(plan.preset.name().to_string()),
        session_wall_time_s: Some(session_s),
    };
    let json = serde_json::to_string_pretty(&results)? + "\n";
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
