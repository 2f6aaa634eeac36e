//! The study's outputs, rendered from its cells alone: `TOLERANCES.md` (the tolerance
//! models, each error's loss per method and room, the presets as a whole, what an
//! installer must hold), one SVG figure per room, and README's `tolerances` block.

use core::fmt::Write as _;
use std::path::{Path, PathBuf};

use tessera_shared::Scenario;

use super::figure::{Curve, plot_losses};
use super::{
    CELLS_FILE, Cells, EVAL_SEEDS, INSTALLATION_SEEDS, Loss, METHODS, Row, SCENARIOS, planned,
};
use crate::control_loop::Method;
use crate::report::readme::{Block, number, rewrite_blocks};
use crate::world::{ErrorKind, InstallationPreset};

/// The command that regenerates every output.
pub const COMMAND: &str = "cargo sim tolerances --out docs --readme README.md";

/// A loss below this is what an installer may accept, dB.
const ACCEPTABLE_LOSS_DB: f64 = 1.0;

/// A size as a short number: at most three decimals, no trailing zeros.
fn size_text(value: f64) -> String {
    let s = format!("{value:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

impl Cells {
    /// The mean RSSI of `method` in `scenario` over the evaluation seeds of one draw of
    /// `row`, or `None` while a seed is missing.
    fn draw_mean(&self, scenario: &str, method: Method, row: Row, draw: u64) -> Option<f64> {
        let (error, size) = row.key();
        let values: Vec<f64> = EVAL_SEEDS
            .iter()
            .map(|&seed| {
                self.cells
                    .iter()
                    .find(|c| {
                        c.scenario == scenario
                            && c.method == method.name()
                            && c.error == error
                            && c.size == size
                            && c.installation_seed == draw
                            && c.eval_seed == seed
                    })
                    .map(|c| c.mean_rssi_dbm)
            })
            .collect::<Option<_>>()?;
        Some(mean(&values))
    }

    /// The ideal room's mean RSSI of `method` in `scenario`, dBm.
    pub fn ideal_dbm(&self, scenario: &str, method: Method) -> Option<f64> {
        self.draw_mean(scenario, method, Row::Ideal, 0)
    }

    /// `row`'s loss for `method` in `scenario`, or `None` while a cell is missing.
    pub fn loss(&self, scenario: &str, method: Method, row: Row) -> Option<Loss> {
        let ideal = self.ideal_dbm(scenario, method)?;
        let losses: Vec<f64> = row
            .draws()
            .iter()
            .map(|&d| self.draw_mean(scenario, method, row, d).map(|m| ideal - m))
            .collect::<Option<_>>()?;
        let mean_db = mean(&losses);
        let n = losses.len();
        let spread_db = if n < 2 {
            0.0
        } else {
            (losses.iter().map(|l| (l - mean_db).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        };
        Some(Loss { mean_db, spread_db })
    }

    /// The worst loss of `row` over every method and room the study plans it for, or
    /// `None` while incomplete.
    fn worst_loss(&self, row: Row) -> Option<f64> {
        SCENARIOS
            .iter()
            .flat_map(|s| {
                METHODS
                    .into_iter()
                    .filter(move |&m| planned(s, m, row))
                    .map(move |m| self.loss(s, m, row).map(|l| l.mean_db))
            })
            .try_fold(f64::NEG_INFINITY, |w, l| l.map(|l| w.max(l)))
    }

    /// The size of `kind` at which the worst loss reaches [`ACCEPTABLE_LOSS_DB`],
    /// interpolated linearly between the studied sizes (from no loss at size 0):
    /// `Ok(size)`, or `Err(worst loss at the largest size)` when it never does; `None`
    /// while incomplete.
    fn acceptable_size(&self, kind: ErrorKind) -> Option<Result<f64, f64>> {
        let (mut size0, mut loss0) = (0.0, 0.0);
        for &size in super::study_sizes(kind) {
            let loss = self.worst_loss(Row::Alone(kind, size))?;
            if loss >= ACCEPTABLE_LOSS_DB {
                let t = (ACCEPTABLE_LOSS_DB - loss0) / (loss - loss0);
                return Some(Ok(size0 + t.clamp(0.0, 1.0) * (size - size0)));
            }
            (size0, loss0) = (size, loss);
        }
        Some(Err(loss0))
    }
}

fn loss_text(loss: Option<Loss>, planned: bool) -> String {
    match (loss, planned) {
        (Some(l), _) => format!("{} ± {}", number(l.mean_db, 1), number(l.spread_db, 1)),
        (None, true) => "—".into(),
        (None, false) => "not run".into(),
    }
}

fn users(scenario: &str) -> String {
    Scenario::from_name_or_path(scenario)
        .map_or_else(|_| scenario.to_string(), |s| format!("{scenario} ({} users)", s.user_count()))
}

/// The tolerance models' values, one line per error: label, machined, hobby, source.
fn models_table() -> String {
    let sources = [
        "hobby servos are rated and measured at ±1–3° absolute accuracy",
        "a few per cent of travel (one MG996R: 205° for a 180° command)",
        "slack on reversal: ≈ 0.5° metal gear, up to 3° plastic micro servos",
        "a panel hung by hand with a spirit level is a degree or so off",
        "a panel placed with a tape measure",
        "an AP placed to a few centimetres",
        "an AP bracket aimed by eye",
        "measured walls spread ±30 % around ITU-R P.2040's class values",
    ];
    let mut out = String::from(
        "| error | unit | machined | hobby | where the hobby value comes from |\n|---|---|---|---|---|\n",
    );
    for (kind, source) in ErrorKind::ALL.iter().zip(sources) {
        let size = |p| size_text(kind.size_in(p));
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {source} |",
            kind.label(),
            kind.size_label(),
            size(InstallationPreset::Machined),
            size(InstallationPreset::Hobby)
        );
    }
    out
}

/// `TOLERANCES.md`.
pub fn render(cells: &Cells) -> String {
    let mut md = format!(
        "# Tolerances: what the room as built costs\n\n\
         <!-- generated by `{COMMAND}` from docs/{CELLS_FILE}; do not edit -->\n\n\
         The device aims every tile from the nominal scenario; a real room differs from it. \
         Each figure below is the loss against the ideal room (the mean RSSI over ticks and \
         users, dB) of one method when the simulated world is built with installation errors \
         the device cannot see: each error alone at several sizes, and the `machined` and \
         `hobby` tolerance models with every error at once (`--installation machined|hobby`). \
         Protocol: 300 ticks of the evaluation protocol (moving users, servo dynamics), PO \
         tracer, evaluation seeds {seeds}, installation draws {draws}; a loss is the mean over \
         the draws (each the mean over the seeds) ± the sample std between draws. `policy` is \
         the shipped image booted as the device boots it; `oracle` hill-climbs focal points \
         with the tracer of the room as built, yet still aims its tiles from the model. In \
         conference-4ue the oracle (22 s a run, three times the other two together) is run \
         on the ideal room, the tolerance models and the tile offset only (`not run` \
         elsewhere). `—` marks a cell the study has not reached yet.\n\n\
         ## The tolerance models\n\n{models}\n",
        seeds = list(&EVAL_SEEDS),
        draws = list(&INSTALLATION_SEEDS),
        models = models_table(),
    );
    md.push_str("## What an installer must hold\n\n");
    md.push_str(&installer_sentence(cells));
    md.push_str("\n\n");
    for scenario in SCENARIOS {
        let _ = writeln!(md, "## {}\n", users(scenario));
        let ideal: Vec<String> = METHODS
            .iter()
            .map(|&m| match cells.ideal_dbm(scenario, m) {
                Some(v) => format!("{m} {} dBm", number(v, 2)),
                None => format!("{m} —"),
            })
            .collect();
        let _ = writeln!(md, "The ideal room: {}.\n", ideal.join(", "));
        md.push_str(
            "| error | size | heuristic loss (dB) | policy loss (dB) | oracle loss (dB) |\n",
        );
        md.push_str("|---|---|---|---|---|\n");
        for row in Row::all().into_iter().skip(1) {
            let (label, size) = match row {
                Row::Alone(kind, size) => {
                    (format!("{}, {}", kind.label(), kind.size_label()), size_text(size))
                }
                Row::Preset(p) => (format!("**{}** (every error)", p.name()), String::new()),
                Row::Ideal => continue,
            };
            let losses: Vec<String> = METHODS
                .iter()
                .map(|&m| loss_text(cells.loss(scenario, m, row), planned(scenario, m, row)))
                .collect();
            let _ = writeln!(md, "| {label} | {size} | {} |", losses.join(" | "));
        }
        let _ = writeln!(
            md,
            "\n![Loss against each error's size, {scenario}]({})\n",
            figure_name(scenario)
        );
    }
    md
}

fn list(values: &[u64]) -> String {
    let v: Vec<String> = values.iter().map(u64::to_string).collect();
    v.join(", ")
}

/// The sentence on what keeps every loss under 1 dB, and what `hobby` costs.
fn installer_sentence(cells: &Cells) -> String {
    let holds: Vec<String> = ErrorKind::ALL
        .iter()
        .map(|&kind| match cells.acceptable_size(kind) {
            Some(Ok(size)) => hold_text(kind, &rounded(size)),
            Some(Err(worst)) => {
                let largest = super::study_sizes(kind).last().copied().unwrap_or(0.0);
                format!(
                    "{} costs at most {} dB up to the largest size studied ({})",
                    kind.label(),
                    number(worst, 1),
                    hold_text(kind, &size_text(largest))
                )
            }
            None => format!("{} (not measured yet)", kind.label()),
        })
        .collect();
    let mut text = format!(
        "To lose less than {ACCEPTABLE_LOSS_DB} dB with every method in both rooms, an installer \
         must hold each error alone to: {}.",
        holds.join("; ")
    );
    let hobby = Row::Preset(InstallationPreset::Hobby);
    let costs: Vec<String> = SCENARIOS
        .iter()
        .flat_map(|s| {
            METHODS.iter().filter_map(move |&m| {
                cells.loss(s, m, hobby).map(|l| format!("{m} {} dB ({s})", number(l.mean_db, 1)))
            })
        })
        .collect();
    if !costs.is_empty() {
        let _ = write!(text, " An ordinary `hobby` build loses {}.", costs.join(", "));
    }
    text
}

/// `size` to two decimals, without trailing zeros.
fn rounded(size: f64) -> String {
    size_text((size * 100.0).round() / 100.0)
}

/// What holding `kind` to `size` (in its unit) means, in words.
fn hold_text(kind: ErrorKind, size: &str) -> String {
    match kind {
        ErrorKind::TileOffset => format!("servo zero offsets σ ≤ {size}°"),
        ErrorKind::ServoGain => format!("servo gain errors σ ≤ {size} %"),
        ErrorKind::Backlash => format!("backlash ≤ {size}°"),
        ErrorKind::PanelRotation => format!("panel rotation σ ≤ {size}° per axis"),
        ErrorKind::PanelTranslation => format!("panel placement σ ≤ {size} cm per axis"),
        ErrorKind::ApPosition => format!("AP placement σ ≤ {size} cm per axis"),
        ErrorKind::ApBoresight => format!("AP aim σ ≤ {size}° per axis"),
        ErrorKind::Materials => format!("wall permittivity within ±{size} %"),
    }
}

/// The figure of `scenario`, beside `TOLERANCES.md`.
pub fn figure_name(scenario: &str) -> String {
    format!("tolerances-{scenario}.svg")
}

/// README's `tolerances` block, rendered from `cells`.
pub fn readme_block(cells: &Cells) -> Block {
    let body = format!(
        "{} Each error's curve, per method and room, is in \
         [`docs/TOLERANCES.md`](docs/TOLERANCES.md).\n",
        installer_sentence(cells)
    );
    Block { name: "tolerances".into(), command: COMMAND.into(), body }
}

/// The figure of `scenario` as SVG text: each error's loss against its size, per method.
pub fn figure_svg(cells: &Cells, scenario: &str) -> anyhow::Result<String> {
    let curves: Vec<Curve> = ErrorKind::ALL
        .iter()
        .flat_map(|&kind| {
            METHODS.iter().map(move |&method| Curve {
                kind,
                method,
                points: super::study_sizes(kind)
                    .iter()
                    .filter_map(|&size| {
                        cells.loss(scenario, method, Row::Alone(kind, size)).map(|l| (size, l))
                    })
                    .collect(),
            })
        })
        .filter(|c| !c.points.is_empty())
        .collect();
    plot_losses(&users(scenario), &curves)
}

/// Writes `TOLERANCES.md` and the figures under `out` (and README's block into
/// `readme`), all from `cells`; returns the files written.
pub fn render_files(
    cells: &Cells,
    out: &Path,
    readme: Option<&Path>,
) -> anyhow::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let md = out.join("TOLERANCES.md");
    crate::atomic_write::write_file(&md, render(cells).as_bytes())?;
    written.push(md);
    for scenario in SCENARIOS {
        let path = out.join(figure_name(scenario));
        crate::atomic_write::write_file(&path, figure_svg(cells, scenario)?.as_bytes())?;
        written.push(path);
    }
    if let Some(readme) = readme {
        rewrite_blocks(readme, &[readme_block(cells)])?;
        written.push(readme.to_path_buf());
    }
    Ok(written)
}
