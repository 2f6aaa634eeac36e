//! The loss study behind `docs/TOLERANCES.md` (`tessera-sim tolerances`): what each
//! installation error costs, alone and as the `machined` and `hobby` tolerance models,
//! for the heuristic, the shipped policy and the oracle, in both conference rooms.
//!
//! Every cell is one evaluation-protocol run (300 ticks, PO tracer, moving users, servo
//! dynamics) of one method in one room as built (one installation draw) on one
//! evaluation seed. The cells go into `tolerances.json` as they finish, so a killed study
//! resumes where it stopped; the Markdown, the figures and the README block are rendered
//! from that file alone ([`render`]), so a test can check the committed ones byte for
//! byte.

mod figure;
mod render;

use std::collections::BTreeSet;
use std::path::Path;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tessera_shared::Scenario;

pub use render::{COMMAND, figure_name, figure_svg, readme_block, render, render_files};

use crate::control_loop::{Method, RunConfig, commander_for, run};
use crate::rt::{TileModel, TracerOptions, World};
use crate::session::shipped_policy;
use crate::world::{ErrorKind, Installation, InstallationPreset, TileServoErrors};

/// The scenarios the study covers.
pub const SCENARIOS: [&str; 2] = ["conference-2ue", "conference-4ue"];
/// The methods it compares (the shipped policy image, booted as the device would).
pub const METHODS: [Method; 3] = [Method::Heuristic, Method::Policy, Method::Oracle];
/// The room where the oracle is measured on fewer rows ([`planned`]).
const COSTLY_ORACLE_SCENARIO: &str = "conference-4ue";

/// Whether the study runs `method` on `row` in `scenario`: every method everywhere, except
/// the oracle in conference-4ue (22 s a run there, three times the heuristic and the
/// policy together), which is measured on the ideal room, the tolerance models and the
/// tile offset only.
pub fn planned(scenario: &str, method: Method, row: Row) -> bool {
    let costly = method == Method::Oracle && scenario == COSTLY_ORACLE_SCENARIO;
    !costly || matches!(row, Row::Ideal | Row::Preset(_) | Row::Alone(ErrorKind::TileOffset, _))
}
/// Evaluation seeds (users and their paths).
pub const EVAL_SEEDS: [u64; 3] = [0, 1, 2];
/// Installation draws.
pub const INSTALLATION_SEEDS: [u64; 3] = [1, 2, 3];
/// The study's file of finished cells, under the output folder.
pub const CELLS_FILE: &str = "tolerances.json";

/// The sizes each error is studied at, in [`ErrorKind::size_label`]'s unit.
pub fn study_sizes(kind: ErrorKind) -> &'static [f64] {
    match kind {
        ErrorKind::TileOffset => &[0.1, 0.25, 0.5, 1.0, 2.0],
        ErrorKind::ServoGain => &[2.0, 5.0, 10.0],
        ErrorKind::Backlash => &[0.5, 1.0, 2.0],
        ErrorKind::PanelRotation => &[0.25, 0.5, 1.0],
        ErrorKind::PanelTranslation => &[1.0, 2.0, 5.0],
        ErrorKind::ApPosition => &[5.0, 10.0, 20.0],
        ErrorKind::ApBoresight => &[2.0, 5.0, 10.0],
        ErrorKind::Materials => &[10.0, 20.0, 30.0],
    }
}

/// What a row of the study installs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Row {
    /// The room as modelled (the reference every loss is taken against).
    Ideal,
    /// One error kind alone at one size.
    Alone(ErrorKind, f64),
    /// A tolerance model as a whole.
    Preset(InstallationPreset),
}

impl Row {
    /// Every row, in the study's order: ideal, each kind at each size, the presets.
    pub fn all() -> Vec<Row> {
        let mut rows = vec![Row::Ideal];
        for kind in ErrorKind::ALL {
            rows.extend(study_sizes(kind).iter().map(|&s| Row::Alone(kind, s)));
        }
        rows.extend([InstallationPreset::Machined, InstallationPreset::Hobby].map(Row::Preset));
        rows
    }

    /// The order the study runs rows in (lowest first): the reference, the tolerance
    /// models, the tile offset the rest is compared with, then the other errors.
    fn priority(self) -> usize {
        match self {
            Row::Ideal => 0,
            Row::Preset(InstallationPreset::Hobby) => 1,
            Row::Preset(_) => 2,
            Row::Alone(ErrorKind::TileOffset, _) => 3,
            Row::Alone(..) => 4,
        }
    }

    /// `error` and `size` of this row's cells.
    fn key(self) -> (String, f64) {
        match self {
            Row::Ideal => ("ideal".into(), 0.0),
            Row::Alone(kind, size) => (kind.name().into(), size),
            Row::Preset(p) => (p.name().into(), 0.0),
        }
    }

    /// The installation draws of this row (the ideal room has one, drawn from nothing).
    fn draws(self) -> &'static [u64] {
        if self == Row::Ideal { &[0] } else { &INSTALLATION_SEEDS }
    }

    /// The installation of this row's draw `seed` in `scenario`.
    fn installation(self, scenario: &Scenario, seed: u64) -> Installation {
        match self {
            Row::Ideal => Installation::ideal(scenario),
            Row::Alone(kind, size) => kind.tolerances(size).draw(scenario, seed),
            Row::Preset(p) => p.tolerances().draw(scenario, seed),
        }
    }
}

/// One row's loss for one method in one room: mean over installation draws of (ideal
/// mean − the draw's mean), each mean over the evaluation seeds, dB, and the sample std
/// between draws.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Loss {
    /// Mean loss, dB (positive: worse than the ideal room).
    pub mean_db: f64,
    /// Sample standard deviation between installation draws, dB (0 with one draw).
    pub spread_db: f64,
}

/// One finished run of the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Scenario name.
    pub scenario: String,
    /// Method name.
    pub method: String,
    /// `ideal`, a tolerance model's name, or an error kind's ([`ErrorKind::name`]).
    pub error: String,
    /// The error's size in its unit (0 for `ideal` and the tolerance models).
    pub size: f64,
    /// The installation draw (0 for `ideal`).
    pub installation_seed: u64,
    /// The evaluation seed.
    pub eval_seed: u64,
    /// Mean RSSI over ticks and users, dBm.
    pub mean_rssi_dbm: f64,
}

impl Cell {
    fn key(&self) -> (String, String, String, u64, u64, u64) {
        let s = &self.scenario;
        let (m, e) = (&self.method, &self.error);
        (
            s.clone(),
            m.clone(),
            e.clone(),
            self.size.to_bits(),
            self.installation_seed,
            self.eval_seed,
        )
    }
}

/// The study's file: its protocol and every finished cell.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Cells {
    /// Finished runs, in the order they finished.
    pub cells: Vec<Cell>,
}

impl Cells {
    /// Reads `path` (an empty study when it does not exist).
    pub fn load(path: &Path) -> anyhow::Result<Cells> {
        match std::fs::read_to_string(path) {
            Ok(text) => serde_json::from_str(&text)
                .with_context(|| format!("{}: not a tolerance study file", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Cells::default()),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }

    /// Writes the file whole or not at all.
    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        let text = serde_json::to_string_pretty(self)? + "\n";
        crate::atomic_write::write_file(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }
}

/// One room of the study: a scenario, a row and an installation draw, its traced world
/// and its servos; every method on every evaluation seed runs in it.
struct Group<'a> {
    scenario: &'a Scenario,
    row: Row,
    installation_seed: u64,
    world: World,
    servo_errors: Option<Vec<TileServoErrors>>,
}

impl<'a> Group<'a> {
    /// The room of `row`'s draw `installation_seed` in `scenario`.
    fn new(scenario: &'a Scenario, row: Row, installation_seed: u64) -> anyhow::Result<Self> {
        let installation = row.installation(scenario, installation_seed);
        let options = TracerOptions::with_tile_model(TileModel::PhysicalOptics);
        Ok(Self {
            world: installation.world(scenario, options)?,
            servo_errors: installation.servo_model_errors(),
            scenario,
            row,
            installation_seed,
        })
    }

    /// Runs `method` in this room on `eval_seed` and returns its cell.
    fn run_cell(&self, method: Method, eval_seed: u64) -> anyhow::Result<Cell> {
        let image = match method {
            Method::Policy => Some(shipped_image(self.scenario)?),
            _ => None,
        };
        let (mut commander, _) = commander_for(method, self.scenario, image, None);
        let mut config = RunConfig::evaluation(&self.world, eval_seed);
        config.servo_errors.clone_from(&self.servo_errors);
        let result = run(&self.world, commander.as_mut(), &config)?;
        let (error, size) = self.row.key();
        Ok(Cell {
            scenario: self.scenario.name.to_string(),
            method: method.name().into(),
            error,
            size,
            installation_seed: self.installation_seed,
            eval_seed,
            mean_rssi_dbm: result.mean_std_dbm().0,
        })
    }
}

/// The shipped policy image of `scenario`, read once per process.
fn shipped_image(scenario: &Scenario) -> anyhow::Result<&'static [u8]> {
    use std::collections::HashMap;
    use std::sync::Mutex;
    static IMAGES: Mutex<Option<HashMap<String, &'static [u8]>>> = Mutex::new(None);
    let mut images = IMAGES.lock().unwrap_or_else(|e| e.into_inner());
    let images = images.get_or_insert_with(HashMap::new);
    let name = scenario.name.to_string();
    if let Some(bytes) = images.get(&name) {
        return Ok(bytes);
    }
    let path = shipped_policy(&name);
    let bytes = std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    images.insert(name, bytes);
    Ok(bytes)
}

/// Recomputes one cell of the study exactly as the study ran it (what a test compares
/// with the committed file).
pub fn recompute(cell: &Cell) -> anyhow::Result<Cell> {
    let scenario = Scenario::from_name_or_path(&cell.scenario)?;
    let row = match (cell.error.as_str(), ErrorKind::named(&cell.error)) {
        ("ideal", _) => Row::Ideal,
        (_, Some(kind)) => Row::Alone(kind, cell.size),
        (name, None) => Row::Preset(
            InstallationPreset::named(name)
                .with_context(|| format!("`{name}` is no error kind or tolerance model"))?,
        ),
    };
    let method: Method = cell.method.parse().map_err(|e: String| anyhow::anyhow!(e))?;
    Group::new(&scenario, row, cell.installation_seed)?.run_cell(method, cell.eval_seed)
}

/// `tessera-sim tolerances`: runs every cell not yet in `out/tolerances.json` (saving
/// after each room), then renders `out/TOLERANCES.md` and its figures, and rewrites the
/// `tolerances` block of `readme` when given. With `render_only` it runs nothing.
pub fn execute(out: &Path, readme: Option<&Path>, render_only: bool) -> anyhow::Result<String> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let path = out.join(CELLS_FILE);
    let mut cells = Cells::load(&path)?;
    if !render_only {
        run_pending(&mut cells, &path)?;
    }
    let written = render_files(&cells, out, readme)?;
    Ok(written.iter().map(|p| format!("wrote {}\n", p.display())).collect())
}

/// Runs the cells `cells` lacks, one room at a time (its runs in parallel), saving the
/// file after each room.
fn run_pending(cells: &mut Cells, path: &Path) -> anyhow::Result<()> {
    let scenarios: Vec<Scenario> =
        SCENARIOS.iter().map(|s| Scenario::from_name_or_path(s)).collect::<Result<_, _>>()?;
    let done: BTreeSet<_> = cells.cells.iter().map(Cell::key).collect();
    let mut groups = Vec::new();
    for scenario in &scenarios {
        for row in Row::all() {
            for &installation_seed in row.draws() {
                let pending: Vec<(Method, u64)> = METHODS
                    .iter()
                    .filter(|&&m| planned(&scenario.name, m, row))
                    .flat_map(|&m| EVAL_SEEDS.iter().map(move |&e| (m, e)))
                    .filter(|&(m, e)| {
                        let (error, size) = row.key();
                        let key = (scenario.name.to_string(), m.name().to_string(), error);
                        !done.contains(&(key.0, key.1, key.2, size.to_bits(), installation_seed, e))
                    })
                    .collect();
                if !pending.is_empty() {
                    groups.push((scenario, row, installation_seed, pending));
                }
            }
        }
    }
    groups.sort_by_key(|(_, row, ..)| row.priority());
    let runs: usize = groups.iter().map(|(.., p)| p.len()).sum();
    let bar = ProgressBar::new(runs as u64);
    bar.set_style(
        ProgressStyle::with_template("tolerances [{bar:40}] {pos}/{len} runs, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    for (scenario, row, installation_seed, pending) in groups {
        let group = Group::new(scenario, row, installation_seed)?;
        let finished: Vec<Cell> = pending
            .par_iter()
            .map(|&(method, seed)| {
                let cell = group.run_cell(method, seed);
                bar.inc(1);
                cell
            })
            .collect::<anyhow::Result<_>>()?;
        cells.cells.extend(finished);
        cells.save(path)?;
    }
    bar.finish_and_clear();
    Ok(())
}
