//! One simulator session, as `tessera-sim run` and `cargo sim` drive it: get the policy
//! image (from a flash file, an image file or the shipped one, deployed into a fresh
//! flash), boot, run each method on the same seed with a progress bar, and write the
//! per-tick CSV, summary JSON and figures.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::Value;
use tessera_controller::BootOutcome;
use tessera_shared::Scenario;
use tessera_shared::scenario::MAX_LENGTH_M;

use crate::control_loop::{Method, RunConfig, RunResult, commander_for, run};
use crate::flags;
use crate::flash::{
    BootChoice, FlashLayout, MAX_FLASH_SIZE, Slots, device_boot, device_image_check,
    load_flash_file, read_file_bounded, save_flash_file,
};
use crate::report::radio_map::plot_radio_map;
use crate::report::rssi_plot::{RssiSeries, plot_rssi_comparison, plot_rssi_per_user};
use crate::report::run_report::{summary_json, write_ticks_csv};
use crate::rt::radio_map::{Resolution, compute_radio_map};
use crate::rt::{TileModel, World};
use crate::world::{InstallationArgs, Origin};

/// The folder of the policy images shipped with the simulator, one `{scenario}.tsrf` per
/// preset that has one (`conference-2ue`, `conference-4ue`; regenerate them with the
/// commands in trainer/README.md, "Shipped policies").
pub const SHIPPED_POLICIES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/policies");

/// Most ticks one `run` may ask for (`--steps`); the per-tick record is held in memory.
pub const MAX_RUN_TICKS: u32 = 100_000;

/// The shipped policy image of scenario `name` (it may not exist: not every scenario
/// ships one).
pub fn shipped_policy(name: &str) -> PathBuf {
    Path::new(SHIPPED_POLICIES).join(format!("{name}.tsrf"))
}

/// Where the `policy` method gets its image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PolicySource {
    /// Boot from an existing flash file (as the device would).
    Flash(PathBuf),
    /// Deploy this image file into a fresh flash file under the output folder, then boot.
    Image(PathBuf),
}

/// How the policy came up: the booted slot, and a sentence for reports.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Boot {
    /// The booted image bytes.
    pub image: Option<&'static [u8]>,
    /// The slot booted.
    pub slot: Option<usize>,
    /// What happened, one line per fact.
    pub description: String,
    /// The public key the device is provisioned with (`--public-key`): the controller
    /// verifies the booted image's signature with it too.
    pub key: Option<tessera_shared::image::VerifyingKey>,
}

/// Boots from `source` for `scenario`, as a device provisioned with `key` (if any)
/// would: a flash file is read as is, in the layout recorded in it; an image file is
/// first deployed into `out_dir/flash.bin` (created fresh, default layout). With a key,
/// unsigned, wrongly signed or tampered images and images below the flash's
/// anti-rollback floor are refused (`--image`) or skipped with the reason (`--flash`).
/// A missing, unreadable or wrongly sized file is an error, and so is a flash with no
/// valid image in either slot (the message lists why each slot was refused).
pub fn boot_policy(
    source: &PolicySource,
    scenario: &Scenario,
    key: Option<&tessera_shared::image::VerifyingKey>,
    out_dir: &Path,
) -> anyhow::Result<Boot> {
    let slots = match source {
        PolicySource::Flash(path) => load_flash_file(path, None)?,
        PolicySource::Image(path) => {
            let image = read_file_bounded(path, MAX_FLASH_SIZE, "image")?;
            let check = device_image_check(scenario, key, 0);
            check(&image).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            let counter = tessera_shared::image::Image::new_checked(&image[..], scenario)
                .map_or(0, |i| i.header().security_counter);
            let floor = if key.is_some() { counter } else { 0 };
            let layout = FlashLayout::default();
            let mut slots = Slots::new(layout.erased_flash(), layout);
            slots
                .deploy_with_floor(&image, &check, floor)
                .context("deploy into the simulated flash")?;
            save_flash_file(&out_dir.join("flash.bin"), &slots)?;
            slots
        }
    };
    let report = device_boot(&slots, scenario, key);
    let description = crate::deploy::describe_boot(&report);
    Ok(match report.choice {
        BootChoice::Slot { slot, image, .. } => Boot {
            image: Some(Box::leak(image.into_boxed_slice())),
            slot: Some(slot),
            description,
            key: key.copied(),
        },
        BootChoice::NoValidImage => {
            let reasons: Vec<String> =
                report.rejected.iter().map(|r| format!("slot {}: {}", r.slot, r.reason)).collect();
            bail!(
                "{} holds no valid policy image for {} ({}); the device would run its heuristic \
                 fallback, which `--method heuristic` simulates",
                source.path().display(),
                scenario.name,
                reasons.join("; ")
            )
        }
    })
}

impl PolicySource {
    /// The file behind the source.
    pub fn path(&self) -> &Path {
        match self {
            PolicySource::Flash(p) | PolicySource::Image(p) => p,
        }
    }
}

/// The result of one method in a session, with its summary.
#[derive(Clone, Debug)]
pub struct MethodRun {
    /// The method.
    pub method: Method,
    /// The run.
    pub result: RunResult,
    /// Its summary JSON (`report::run_report::summary_json`).
    pub summary: Value,
}

fn outcome_text(outcome: Option<BootOutcome>) -> String {
    match outcome {
        Some(BootOutcome::Policy { quantization, signature_verified }) => format!(
            "controller runs the learned policy ({quantization:?} weights{})",
            if signature_verified { ", signature verified" } else { "" }
        ),
        Some(BootOutcome::Fallback(e)) => {
            format!("controller refused the image ({e}) and runs its heuristic fallback")
        }
        Some(BootOutcome::InvalidScenario(e)) => format!("scenario invalid: {e}"),
        None => String::new(),
    }
}

/// The room the methods of a session run in: its traced world, where its installation
/// came from, and the run's set-up (seed, ticks, servos as built).
#[derive(Clone, Copy, Debug)]
pub struct RunSetup<'a> {
    /// The traced world (as built).
    pub world: &'a World,
    /// Where its installation came from (named in every summary).
    pub origin: &'a Origin,
    /// The run's set-up.
    pub config: &'a RunConfig,
}

/// Runs every method in `methods` on the same seed and writes, under `out_dir`,
/// `<method>_ticks.csv`, `<method>_summary.json`, `<method>_rssi.png` (RSSI per user
/// vs tick), `<method>_radiomap.png` (coverage with the final tile angles), and with
/// several methods `comparison.png`.
pub fn run_methods(
    setup: &RunSetup<'_>,
    methods: &[Method],
    boot: Option<&Boot>,
    out_dir: &Path,
    progress: bool,
) -> anyhow::Result<Vec<MethodRun>> {
    let RunSetup { world, origin, config } = *setup;
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let bar = if progress {
        let bar = ProgressBar::new(u64::from(config.ticks) * methods.len() as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix:>10} [{bar:40}] {pos}/{len} ticks {per_sec} eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut runs = Vec::new();
    for &method in methods {
        if method == Method::Policy && boot.is_none() {
            bail!("method `policy` needs an image: pass --image or --flash");
        }
        bar.set_prefix(method.name());
        let image = boot.and_then(|b| b.image);
        let key = boot.and_then(|b| b.key.as_ref());
        let (mut commander, outcome) = commander_for(method, world.scenario(), image, key);
        let mut stepped = ProgressCommander { inner: commander.as_mut(), bar: &bar };
        let result = run(world, &mut stepped, config)?;
        let boot_text = match (method, boot) {
            (Method::Policy, Some(b)) => format!("{}{}", b.description.trim_end(), {
                let o = outcome_text(outcome);
                if o.is_empty() { o } else { format!("; {o}") }
            }),
            _ => String::new(),
        };
        let slot = if method == Method::Policy { boot.and_then(|b| b.slot) } else { None };
        let summary = summary_json(&result, slot, &boot_text, origin);
        let name = method.name();
        write_ticks_csv(&out_dir.join(format!("{name}_ticks.csv")), &result)?;
        let json = serde_json::to_string_pretty(&summary)?;
        std::fs::write(out_dir.join(format!("{name}_summary.json")), json + "\n")?;
        let title = format!("{} — {name}", world.scenario().name);
        plot_rssi_per_user(
            &out_dir.join(format!("{name}_rssi.png")),
            &title,
            &result.rssi_matrix(),
        )?;
        write_radio_map_snapshot(world, &result, &out_dir.join(format!("{name}_radiomap.png")))?;
        runs.push(MethodRun { method, result, summary });
    }
    bar.finish_and_clear();
    if runs.len() > 1 {
        let matrices: Vec<Vec<Vec<f64>>> = runs.iter().map(|r| r.result.rssi_matrix()).collect();
        let series: Vec<RssiSeries<'_>> = runs
            .iter()
            .zip(&matrices)
            .map(|(r, m)| RssiSeries { label: r.result.method.as_str(), rssi_dbm: m })
            .collect();
        let title = format!("{}: RSSI per method (mean over users ± std)", world.scenario().name);
        plot_rssi_comparison(&out_dir.join("comparison.png"), &title, &series)?;
    }
    Ok(runs)
}

/// The grid of the radio-map snapshot after a run: 0.25 m cells, at most 80 × 80 of them
/// (the conference room's 67 × 76 fit; a building over 20 m on a side gets coarser
/// cells), so the snapshot costs about the same in any building the ranges allow.
pub const SNAPSHOT_RESOLUTION: Resolution = Resolution { cell_m: 0.25, max_cells: 6_400 };

/// The coverage at user height with the tiles where the run left them, the users'
/// final positions marked.
fn write_radio_map_snapshot(world: &World, result: &RunResult, path: &Path) -> anyhow::Result<()> {
    let height = f64::from(world.scenario().users.height_m);
    let map = compute_radio_map(world, result.final_angles.as_deref(), height, SNAPSHOT_RESOLUTION);
    let users = result.ticks.last().map(|t| t.users.clone()).unwrap_or_default();
    let title = format!(
        "{}, {}: coverage after tick {}",
        world.scenario().name,
        result.method,
        result.ticks.len().saturating_sub(1)
    );
    plot_radio_map(path, &title, world, &map, &users)
}

/// Advances the progress bar once per tick of the wrapped commander.
struct ProgressCommander<'a, 'b> {
    inner: &'a mut (dyn crate::control_loop::Commander + 'b),
    bar: &'a ProgressBar,
}

impl crate::control_loop::Commander for ProgressCommander<'_, '_> {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn command(
        &mut self,
        ctx: &crate::control_loop::TickContext<'_>,
        out: &mut crate::control_loop::Command,
    ) {
        self.inner.command(ctx, out);
        self.bar.inc(1);
    }
}

/// `tessera-sim run`: run one method (or several with `--compare`) in the control loop
/// against the ray tracer, and write the per-tick CSV, summary JSON and figures.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// Control method: policy, heuristic, heuristic-step, oracle, oracle-allocation,
    /// model-allocation, static or none.
    #[arg(long, default_value = "policy")]
    pub method: Method,
    /// Several methods on the same seeds, drawn in one figure with one table
    /// (e.g. `policy,heuristic,static,none`); overrides --method.
    #[arg(long, value_delimiter = ',')]
    pub compare: Vec<Method>,
    /// Boot the policy from this flash file (see `tessera-sim deploy`).
    #[arg(long, conflicts_with = "image")]
    pub flash: Option<PathBuf>,
    /// Deploy this policy image into a fresh flash file under --out, then boot it.
    /// Default: the shipped conference-2ue policy.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// Provision the device with this Ed25519 public key (`tessera-sim keygen`): boot
    /// only images signed by its key whose security counter is at least the flash's
    /// anti-rollback floor; refused slots are skipped with the reason.
    #[arg(long, value_name = "FILE")]
    pub public_key: Option<PathBuf>,
    /// Preset name (conference-2ue, conference-4ue, r5, r7, r9, r11) or a scenario TOML file.
    #[arg(long, default_value = "conference-2ue")]
    pub scenario: String,
    /// Ticks to run, 1–100,000 (default: the scenario's evaluation length, 300).
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = flags::integer_within(1..=MAX_RUN_TICKS)
    )]
    pub steps: Option<u32>,
    /// Localization error σ per horizontal axis, metres, 0–1000 (default: the scenario's).
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = flags::f32_within(0.0..=MAX_LENGTH_M, " m")
    )]
    pub loc_sigma: Option<f32>,
    /// Probability that a user's fix is missing on a tick, 0–1.
    #[arg(
        long,
        default_value_t = 0.0,
        allow_hyphen_values = true,
        value_parser = flags::f32_within(0.0..=1.0, "")
    )]
    pub dropout: f32,
    /// Seed of the users' placement, motion and localization error.
    #[arg(
        long,
        default_value_t = 0,
        allow_hyphen_values = true,
        value_parser = flags::integer_within(0..=u64::MAX)
    )]
    pub seed: u64,
    /// Tile model of the tracer: po (physical optics) or go (geometric optics).
    #[arg(long, value_enum, default_value_t = TileModel::PhysicalOptics)]
    pub tile_model: TileModel,
    /// Servo slew limit, degrees per second, 0.001–1,000,000.
    #[arg(
        long,
        default_value_t = 600.0,
        allow_hyphen_values = true,
        value_parser = flags::f32_within(1e-3..=1e6, " °/s")
    )]
    pub slew_deg_per_s: f32,
    /// A tile (global index, 0 to the scenario's tile count − 1) whose servos are stuck;
    /// repeatable.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = flags::integer_within(0..=usize::MAX)
    )]
    pub stuck_tile: Vec<usize>,
    /// A tile (global index, 0 to the scenario's tile count − 1) that is gone; repeatable.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = flags::integer_within(0..=usize::MAX)
    )]
    pub dead_tile: Vec<usize>,
    /// The room as built.
    #[command(flatten)]
    pub installation: InstallationArgs,
    /// Output folder.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Print each method's summary as one JSON line on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// What one session ran: how the policy booted (when `policy` ran), each method's run,
/// in the order asked for, and the room as built they ran in.
#[derive(Clone, Debug)]
pub struct Session {
    /// The policy's boot (`None` when `policy` was not among the methods).
    pub boot: Option<Boot>,
    /// Every method's run.
    pub runs: Vec<MethodRun>,
    /// Where the room's installation came from.
    pub installation: Origin,
}

/// Runs `tessera-sim run`'s session: loads `args.scenario`, boots the policy when it is
/// among the methods, runs every method on the same seed and writes their files under
/// `args.out`.
pub fn run_session(args: &RunArgs) -> anyhow::Result<Session> {
    run_scenario_session(&Scenario::from_name_or_path(&args.scenario)?, args)
}

/// [`run_session`] on `scenario` (already loaded; `args.scenario` is not read).
pub fn run_scenario_session(scenario: &Scenario, args: &RunArgs) -> anyhow::Result<Session> {
    use crate::rt::TracerOptions;
    use crate::world::{ServoFault, ServoModel};

    let tiles = scenario.tile_count();
    for (flag, list) in [("--stuck-tile", &args.stuck_tile), ("--dead-tile", &args.dead_tile)] {
        if let Some(t) = list.iter().find(|&&t| t >= tiles) {
            bail!("{flag} {t}: {} has tiles 0–{}", scenario.name, tiles - 1);
        }
    }
    let room = args.installation.resolve(scenario)?;
    let world = room.world(scenario, TracerOptions::with_tile_model(args.tile_model))?;
    let methods: Vec<Method> =
        if args.compare.is_empty() { vec![args.method] } else { args.compare.clone() };
    let needs_policy = methods.contains(&Method::Policy);
    let source = match (&args.flash, &args.image) {
        (Some(f), _) => Some(PolicySource::Flash(f.clone())),
        (None, Some(i)) => Some(PolicySource::Image(i.clone())),
        (None, None) if needs_policy => {
            Some(PolicySource::Image(shipped_policy(scenario.name.as_str())))
        }
        (None, None) => None,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let boot = match (&source, needs_policy) {
        (Some(s), true) => {
            let key = args.public_key.as_deref().map(crate::keys::read_public_key).transpose()?;
            Some(boot_policy(s, scenario, key.as_ref(), &args.out)?)
        }
        _ => None,
    };
    let mut config = RunConfig::evaluation(&world, args.seed);
    if let Some(t) = args.steps {
        config.ticks = t;
    }
    if let Some(s) = args.loc_sigma {
        config.loc_sigma_m = s;
    }
    config.dropout_probability = args.dropout;
    config.servo = ServoModel { max_slew_deg_per_s: args.slew_deg_per_s };
    for &t in &args.stuck_tile {
        config.faults.push((t, ServoFault::Stuck));
    }
    for &t in &args.dead_tile {
        config.faults.push((t, ServoFault::Dead));
    }
    config.servo_errors = room.servo_errors();
    let setup = RunSetup { world: &world, origin: &room.origin, config: &config };
    let runs = run_methods(&setup, &methods, boot.as_ref(), &args.out, !args.json)?;
    Ok(Session { boot, runs, installation: room.origin })
}

impl Session {
    /// What `tessera-sim run` prints: one JSON summary line per method with `json`, else
    /// how the policy booted, the comparison table and where the files went.
    pub fn text(&self, json: bool, out_dir: &Path) -> String {
        if json {
            return self.runs.iter().map(|r| format!("{}\n", r.summary)).collect();
        }
        let mut text = String::new();
        if let Some(b) = &self.boot {
            text.push_str(&b.description);
        }
        if self.installation != Origin::IDEAL {
            let origin = self.installation.describe();
            text.push_str(&format!("room as built: {origin} (the device aims with the model)\n"));
        }
        let refs: Vec<&RunResult> = self.runs.iter().map(|r| &r.result).collect();
        text.push_str(&crate::report::run_report::comparison_table(&refs));
        text.push_str(&format!("files written to {}\n", out_dir.display()));
        text
    }
}

/// Runs `tessera-sim run` and returns what to print.
pub fn execute_run(args: &RunArgs) -> anyhow::Result<String> {
    Ok(run_session(args)?.text(args.json, &args.out))
}
