//! `RESULTS.md`'s tables and README.md's results blocks from the report's entries.

use core::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use tessera_firmware_sim::report::readme::{Block, number, rewrite_blocks};

use crate::study::plan::{Experiment, Row};
use crate::study::report::paper::{
    PAPER_APERTURES, PAPER_LOC_LOSS, PAPER_METHODS, PAPER_PER_USER_LOSS_DB, PAPER_REWARD_BAND_DB,
};
use crate::study::report::results::{Entry, Flatness, Results, entries_from_results};

/// The README block with the methods table.
pub const METHODS_BLOCK: &str = "results-methods";
/// The README block with the ablations table.
pub const ABLATIONS_BLOCK: &str = "results-ablations";
/// The command that rewrites the README's results blocks from the committed results.
pub const README_COMMAND: &str =
    "cargo train report --from-json docs/results.json --readme README.md";

/// A table cell of a row: a learned method's mean over training seeds ± the std between
/// them (the mean alone with one seed), a reference method's mean.
fn seed_mean_cell(e: &Entry) -> String {
    match (e.stats, e.shown_seed_std()) {
        (None, _) => "missing".to_string(),
        (Some(s), Some(between)) => format!("{:.2} ± {between:.2}", s.mean),
        (Some(s), None) => format!("{:.2}", s.mean),
    }
}

/// The localization σ of the scaling table's rows, metres: the largest error the paper
/// calls graceful, and the goal of issue 19.
const LOC_COMPARISON_SIGMA_M: f32 = 0.5;

/// How the ablation tables' RSSI cells read (the methods table states it at length).
const SEED_CELLS: &str = "A learned row's RSSI: the mean of its training seeds' means ± the \
     sample std between them (the mean alone with one seed); a reference row's: its mean.";

/// A loss cell: the loss ± its seed spread where there is one, dB.
fn loss_cell(loss: Option<f64>, spread: Option<f64>) -> String {
    match (loss, spread) {
        (Some(l), Some(s)) => format!("{l:.2} ± {s:.2}"),
        (l, _) => opt_cell(l, false),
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

/// Whether a difference `diff` of two means is larger than the `spread` of such a
/// difference between training seeds (both dB).
fn beyond_spread(diff: f64, spread: f64) -> bool {
    diff.abs() > spread
}

fn opt_cell(v: Option<f64>, signed: bool) -> String {
    match v {
        Some(v) if signed => format!("{v:+.2}"),
        Some(v) => format!("{v:.2}"),
        None => "—".to_string(),
    }
}

pub(super) fn episodes_cell(e: Option<u64>) -> String {
    e.map_or_else(|| "—".to_string(), |e| e.to_string())
}

pub(super) struct Report {
    pub(super) entries: Vec<Entry>,
}

impl Report {
    pub(super) fn of(&self, experiment: Experiment) -> impl Iterator<Item = &Entry> {
        self.entries.iter().filter(move |e| e.row.experiment == experiment)
    }

    pub(super) fn mean(&self, experiment: Experiment, pred: impl Fn(&Row) -> bool) -> Option<f64> {
        self.of(experiment).find(|e| pred(&e.row)).and_then(|e| e.stats).map(|s| s.mean)
    }

    pub(super) fn methods_table(&self, md: &mut String) {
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

    /// The between-seed std of the first `experiment` row matching `pred`
    /// ([`Entry::shown_seed_std`]: `None` with fewer than two seeds with results).
    pub(super) fn seed_std(
        &self,
        experiment: Experiment,
        pred: impl Fn(&Row) -> bool,
    ) -> Option<f64> {
        self.of(experiment).find(|e| pred(&e.row)).and_then(Entry::shown_seed_std)
    }

    /// The largest between-seed std of the reward-exponent rows (`None` until every run
    /// shows one).
    fn reward_band_spread(&self) -> Option<f64> {
        let stds: Vec<f64> =
            self.of(Experiment::RewardExponent).filter_map(Entry::shown_seed_std).collect();
        let planned = self.of(Experiment::RewardExponent).count();
        (planned > 0 && stds.len() == planned).then(|| stds.iter().copied().fold(0.0, f64::max))
    }

    pub(super) fn derived_table(&self, md: &mut String) {
        let m = |method: &str, users: usize| {
            let row = |r: &Row| r.method == method && r.users == users;
            (self.mean(Experiment::Methods, row), self.seed_std(Experiment::Methods, row))
        };
        // a − b of two (mean, seed std) rows, with the spread of that difference.
        let diff = |(a, sa): (Option<f64>, Option<f64>), (b, sb): (Option<f64>, Option<f64>)| {
            (a.zip(b).map(|(a, b)| a - b), sa.zip(sb).map(|(sa, sb)| sa.hypot(sb)))
        };
        let _ = writeln!(md, "## Scaling and sensitivity\n");
        let _ = writeln!(
            md,
            "A difference of two rows' means is beyond the spread when it is larger than the \
             std a difference of single training seeds would have, √(s₁² + s₂²) with s the \
             rows' between-seed stds (— with fewer than two seeds per row); the band of the \
             reward exponents against the largest of their stds; a difference with a \
             reference row (which trains nothing) against the learned row's std alone. \
             `same sign` compares with the paper's difference (— where the paper has none).\n"
        );
        let _ = writeln!(
            md,
            "| quantity | ours (dB) | seed spread (dB) | beyond the spread | paper (dB) | same sign as the paper |\n|---|---|---|---|---|---|"
        );
        let aperture = |rows: u8| {
            let row = |r: &Row| r.method == "allocator" && r.aperture_rows == rows;
            (self.mean(Experiment::Aperture, row), self.seed_std(Experiment::Aperture, row))
        };
        let paper_aperture = |rows: u8| PAPER_APERTURES.iter().find(|p| p.0 == rows).map(|p| p.1);
        let sigma = LOC_COMPARISON_SIGMA_M;
        let tracked = |method: &str| {
            let row = |r: &Row| r.method == method && r.loc_sigma_m == sigma && r.track_fixes;
            (self.mean(Experiment::Localization, row), self.seed_std(Experiment::Localization, row))
        };
        let paper = |method: &str, users: usize| {
            PAPER_METHODS.iter().find(|p| p.0 == method && p.1 == users).map(|p| p.2)
        };
        let per_user = (
            "per-user loss from 2 to 4 users (allocator)".to_string(),
            diff(m("allocator", 2), m("allocator", 4)),
            Some(PAPER_PER_USER_LOSS_DB),
        );
        let gaps = [("no-compat", 2), ("no-compat", 4), ("no-allocator", 2), ("no-allocator", 4)]
            .map(|(other, users)| {
                (
                    format!("allocator − {other}, {users} users"),
                    diff(m("allocator", users), m(other, users)),
                    paper("allocator", users).zip(paper(other, users)).map(|(a, b)| a - b),
                )
            });
        let methods = core::iter::once(per_user).chain(gaps);
        let aperture_row = (
            "aperture 99 − 45 tiles per array (allocator, r11 − r5)".to_string(),
            diff(aperture(11), aperture(5)),
            paper_aperture(11).zip(paper_aperture(5)).map(|(a, b)| a - b),
        );
        let band_row = (
            "reward exponents n = 0…4: max − min of the means".to_string(),
            (self.reward_band(), self.reward_band_spread()),
            Some(PAPER_REWARD_BAND_DB),
        );
        let loc_rows = [
            (
                format!("loss at σ = {sigma} m against σ = 0, held (allocator)"),
                (
                    self.localization_loss("allocator", sigma, false),
                    self.localization_loss_spread("allocator", sigma, false),
                ),
                PAPER_LOC_LOSS.iter().find(|p| p.0 == sigma).map(|p| p.1),
            ),
            (
                format!("loss at σ = {sigma} m against σ = 0, tracked (allocator)"),
                (
                    self.localization_loss("allocator", sigma, true),
                    self.localization_loss_spread("allocator", sigma, true),
                ),
                None,
            ),
            (
                format!("allocator − heuristic at σ = {sigma} m, both tracked"),
                // the heuristic trains nothing: the spread is the allocator row's
                diff(tracked("allocator"), (tracked("heuristic").0, Some(0.0))),
                None,
            ),
        ];
        // (a sweep without an ablation has none of its rows)
        let has = |experiment: Experiment| self.of(experiment).next().is_some();
        let rows = methods
            .into_iter()
            .chain(has(Experiment::Aperture).then_some(aperture_row))
            .chain(has(Experiment::RewardExponent).then_some(band_row))
            .chain(loc_rows.into_iter().filter(|_| has(Experiment::Localization)));
        for (name, (ours, spread), paper) in rows {
            let yes_no = |b: Option<bool>| b.map_or("—", |b| if b { "yes" } else { "no" });
            let beyond = ours.zip(spread).map(|(d, s)| beyond_spread(d, s));
            let same_sign = ours.zip(paper).map(|(d, p)| d.signum() == p.signum());
            let _ = writeln!(
                md,
                "| {name} | {} | {} | {} | {} | {} |",
                opt_cell(ours, false),
                opt_cell(spread, false),
                yes_no(beyond),
                opt_cell(paper, false),
                yes_no(same_sign)
            );
        }
        md.push('\n');
    }

    pub(super) fn aperture_table(&self, md: &mut String) {
        let refs = ["heuristic", "oracle", "static", "none"];
        let _ = writeln!(md, "## Aperture (allocator, 2 users)\n");
        let _ = writeln!(md, "{SEED_CELLS}\n");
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
                    found.map_or_else(|| "—".to_string(), seed_mean_cell)
                })
                .collect();
            let _ = writeln!(
                md,
                "| r{} | {} | {} | {} | {} | {} |",
                e.row.aperture_rows,
                e.row.tiles_per_array,
                episodes_cell(e.episodes),
                seed_mean_cell(e),
                opt_cell(paper, false),
                cells.join(" | ")
            );
        }
        md.push('\n');
    }

    pub(super) fn reward_table(&self, md: &mut String) {
        let _ = writeln!(md, "## Reward path-loss exponent (allocator, r7, 2 users)\n");
        let _ = writeln!(md, "{SEED_CELLS}\n");
        let _ = writeln!(
            md,
            "| n | episodes | training seeds | RSSI mean ± between-seed std (dBm) | per seed |\n|---|---|---|---|---|"
        );
        for e in self.of(Experiment::RewardExponent) {
            let n = e.row.reward_exponent.map_or_else(|| "—".into(), |n| n.to_string());
            let _ = writeln!(
                md,
                "| {n} | {} | {} | {} | {} |",
                episodes_cell(e.episodes),
                training_seeds_cell(e),
                seed_mean_cell(e),
                per_seed_cell(e)
            );
        }
        let _ = writeln!(
            md,
            "\nPaper: every n within −65.23 … −64.42 dBm ({PAPER_REWARD_BAND_DB} dB band).\n"
        );
    }

    /// Mean RSSI of `method` at `sigma` in the localization experiment, with or without
    /// fix tracking (σ = 0 has one row: tracking is the identity there).
    pub(super) fn localization_mean(&self, method: &str, sigma: f32, tracked: bool) -> Option<f64> {
        self.mean(Experiment::Localization, |r| {
            r.method == method
                && r.loc_sigma_m == sigma
                && (r.track_fixes == tracked || sigma == 0.0)
        })
    }

    /// Loss of `method` at `sigma` against its own σ = 0 run, dB.
    pub(super) fn localization_loss(&self, method: &str, sigma: f32, tracked: bool) -> Option<f64> {
        let at = |s: f32| self.localization_mean(method, s, tracked);
        at(0.0).zip(at(sigma)).map(|(a, b)| a - b)
    }

    /// The seed spread of [`Self::localization_loss`] at σ > 0, √(s₀² + s_σ²) with s the
    /// two rows' between-seed stds, dB (`None` at σ = 0, for a reference method, or with
    /// fewer than two seeds per row).
    pub(super) fn localization_loss_spread(
        &self,
        method: &str,
        sigma: f32,
        tracked: bool,
    ) -> Option<f64> {
        let at = |s: f32| {
            self.seed_std(Experiment::Localization, |r| {
                r.method == method && r.loc_sigma_m == s && (r.track_fixes == tracked || s == 0.0)
            })
        };
        (sigma > 0.0).then(|| at(0.0).zip(at(sigma)).map(|(a, b)| a.hypot(b))).flatten()
    }

    pub(super) fn localization_table(&self, md: &mut String) {
        let _ =
            writeln!(md, "## Localization error (error-matched training, allocator, 2 users)\n");
        let _ = writeln!(
            md,
            "*held*: the device holds the last fix (the paper's protocol). *tracked*: the \
             device knows σ and tracks the fixes with the steady-state Kalman gain of the \
             users' random walk (`tessera_shared::tracking`, `train/eval --track-fixes`); \
             the allocator is trained with the same tracking. Losses are against the same \
             method at σ = 0, ± their seed spread √(s₀² + s_σ²) where both rows have two \
             or more training seeds. {SEED_CELLS}\n"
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
        let cell = |e: Option<&Entry>| e.map_or_else(|| "—".to_string(), seed_mean_cell);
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
            let loss = |m: &str, t: bool| {
                loss_cell(
                    self.localization_loss(m, sigma, t),
                    self.localization_loss_spread(m, sigma, t),
                )
            };
            let _ = writeln!(
                md,
                "| {sigma} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                episodes_cell(e.episodes),
                seed_mean_cell(e),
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
    fn readme_methods(&self, results: &Results) -> String {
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
        let seeds = results.eval_seeds.as_ref().map_or_else(String::new, |s| {
            s.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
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
        let hours = |s: Option<f64>| s.map(|s| number(s / 3600.0, 2));
        if let (Some(session), Some(compute)) =
            (hours(results.session_wall_time_s), hours(results.compute_wall_time_s))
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
pub(super) fn no_ablations(preset: &str) -> String {
    format!(
        "Ablations (aperture, reward exponent, localization error): not part of this sweep \
         (`--preset {preset}`); `--preset paper` runs them.\n"
    )
}

/// README.md's results blocks ([`METHODS_BLOCK`], [`ABLATIONS_BLOCK`]) from the contents
/// of a `results.json`: the README's figures are a function of that file alone.
pub fn readme_blocks(results: &Results) -> anyhow::Result<Vec<Block>> {
    let rep = Report { entries: entries_from_results(results)? };
    let block = |name: &str, body: String| Block {
        name: name.into(),
        command: README_COMMAND.into(),
        body,
    };
    Ok(vec![
        block(METHODS_BLOCK, rep.readme_methods(results)),
        block(ABLATIONS_BLOCK, rep.readme_ablations(results.preset.as_deref().unwrap_or("?"))),
    ])
}

/// Rewrites `readme`'s results blocks from the `results.json` text `json`.
pub(super) fn rewrite_readme(readme: &Path, json: &str) -> anyhow::Result<()> {
    let results: Results = serde_json::from_str(json).context("results.json")?;
    rewrite_blocks(readme, &readme_blocks(&results)?)
}

pub(super) fn flatness_cell(f: Flatness) -> String {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::report::results::Stats;

    /// A localization row of `method` at `sigma` whose training seeds scored `means`.
    fn row(method: &str, sigma: f32, tracked: bool, means: &[f64]) -> Entry {
        let learned = method == "allocator";
        let n = means.len() as f64;
        let mean = means.iter().sum::<f64>() / n;
        let reward_exponent = learned.then_some(2.0);
        Entry {
            row: Row::new(
                Experiment::Localization,
                "conference-2ue",
                method,
                reward_exponent,
                sigma,
                tracked,
                vec![],
            )
            .unwrap(),
            jobs: vec![],
            training_seeds: if learned { (1..=means.len() as u64).collect() } else { vec![] },
            per_seed_mean_dbm: if learned {
                means.iter().map(|m| Some(*m)).collect()
            } else {
                vec![]
            },
            stats: Some(Stats { mean, std: 5.0, seeds: 3 }),
            seed_std_db: learned
                .then(|| crate::study::report::results::sample_std(means))
                .flatten(),
            episodes: None,
        }
    }

    /// The allocator at σ = 0 (2 seeds) and 0.5 m (3 seeds held, 1 tracked) and the
    /// held heuristic at both.
    fn localization_report() -> Report {
        Report {
            entries: vec![
                row("allocator", 0.0, false, &[-62.0, -64.0]),
                row("allocator", 0.5, false, &[-66.0, -68.0, -70.0]),
                row("allocator", 0.5, true, &[-65.0]),
                row("heuristic", 0.0, false, &[-63.0]),
                row("heuristic", 0.5, false, &[-67.0]),
            ],
        }
    }

    #[test]
    fn the_localization_loss_spread_combines_both_rows_seed_stds() {
        let report = localization_report();
        // Loss 68 − 63 = 5 dB; stds √2 and 2 between seeds: √(2 + 4) = 2.45 dB.
        assert_eq!(report.localization_loss("allocator", 0.5, false), Some(5.0));
        let spread = report.localization_loss_spread("allocator", 0.5, false).unwrap();
        assert!((spread - 6f64.sqrt()).abs() < 1e-12, "{spread}");
        assert_eq!(report.localization_loss_spread("allocator", 0.0, false), None, "σ = 0");
        // One tracked seed, a reference method: no spread to show.
        assert_eq!(report.localization_loss("allocator", 0.5, true), Some(2.0));
        assert_eq!(report.localization_loss_spread("allocator", 0.5, true), None);
        assert_eq!(report.localization_loss("heuristic", 0.5, false), Some(4.0));
        assert_eq!(report.localization_loss_spread("heuristic", 0.5, false), None);
    }

    #[test]
    fn the_localization_table_shows_between_seed_spreads_not_the_pooled_std() {
        let report = localization_report();
        let mut md = String::new();
        report.localization_table(&mut md);
        let line = |sigma: &str| {
            md.lines().find(|l| l.starts_with(&format!("| {sigma} |"))).unwrap().to_string()
        };
        // σ = 0.5: the allocator's mean ± its seeds' std (2) and its loss 5 ± √6; the
        // one tracked seed and the heuristic: means alone, losses without a spread.
        assert_eq!(
            line("0.5"),
            "| 0.5 | — | -68.00 ± 2.00 | 5.00 ± 2.45 | 12.74 | -65.00 | 2.00 | -67.00 | 4.00 | — | — |"
        );
        assert!(line("0").contains("| -63.00 ± 1.41 |"), "{}", line("0"));
        assert!(!md.contains("± 5.00"), "the pooled std (5 dB) is not a seed spread:\n{md}");
    }

    #[test]
    fn the_scaling_table_judges_the_localization_rows_against_their_seed_spreads() {
        let mut report = localization_report();
        report.entries.push(row("allocator", 0.5, true, &[-65.0, -67.0]));
        report.entries.retain(|e| !(e.row.track_fixes && e.training_seeds.len() == 1));
        report.entries.push(row("heuristic", 0.5, true, &[-66.5]));
        let mut md = String::new();
        report.derived_table(&mut md);
        let line = |start: &str| md.lines().find(|l| l.starts_with(start)).unwrap().to_string();
        // Held: loss 5 dB against √6 = 2.45 dB between seeds, the paper's 12.74.
        assert_eq!(
            line("| loss at σ = 0.5 m against σ = 0, held"),
            "| loss at σ = 0.5 m against σ = 0, held (allocator) | 5.00 | 2.45 | yes | 12.74 | yes |"
        );
        // Tracked: −66 against the heuristic's −66.5, within the allocator's own √2.
        assert_eq!(
            line("| allocator − heuristic at σ = 0.5 m"),
            "| allocator − heuristic at σ = 0.5 m, both tracked | 0.50 | 1.41 | no | — | — |"
        );
        assert!(!md.contains("aperture 99"), "no aperture runs, no aperture row:\n{md}");
    }
}
