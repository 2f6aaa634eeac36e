//! `tessera-sim`: the firmware simulator's command line. It only parses arguments and
//! calls into the `tessera_firmware_sim` library.

use clap::{Parser, Subcommand};
use tessera_firmware_sim::rt::TileModel;
use tessera_firmware_sim::world::InstallationArgs;
use tessera_shared::Scenario;

/// Tessera firmware simulator: the simulated 60 GHz room, its reflectors and the
/// device's control loop.
///
/// With no subcommand it runs the main job (what `cargo sim` runs): conference-2ue (or
/// `--scenario conference-4ue`), its shipped policy image deployed into a fresh
/// `out/flash.bin` and booted, 300
/// ticks, compared with the heuristic, static and no-reflector references; the table
/// is printed and CSV, JSON and PNG files are written under `out/`.
#[derive(Parser, Debug)]
#[command(version, about, args_conflicts_with_subcommands = true)]
struct Cli {
    /// Main job only: the scenario whose shipped policy runs (`conference-2ue`,
    /// `conference-4ue`).
    #[arg(long, default_value = tessera_firmware_sim::main_job::MAIN_JOB_SCENARIO)]
    scenario: String,
    /// Main job only: also rewrite this Markdown file's `main-job` block (README.md;
    /// `main-job-{scenario}` for other scenarios) with the table of this run.
    #[arg(long, value_name = "FILE")]
    readme: Option<std::path::PathBuf>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print a scenario's arrays, tiles, segments, servo limits and fingerprint.
    Summary {
        /// Preset name (conference-2ue, conference-4ue, r5, r7, r9, r11) or a scenario TOML file.
        #[arg(long, default_value = "conference-2ue")]
        scenario: String,
        /// Print the scenario as a TOML file instead, to edit and load back with
        /// `--scenario FILE` (e.g. `tessera-sim summary --toml > room.toml`).
        #[arg(long)]
        toml: bool,
    },
    /// Run the control loop: boot the controller (or a reference method), drive the
    /// servos tick by tick against the ray tracer, write CSV, JSON and figures.
    Run(tessera_firmware_sim::session::RunArgs),
    /// Deploy a policy image into a simulated NOR-flash file (power-cut safe).
    Deploy(tessera_firmware_sim::deploy::DeployArgs),
    /// Write an Ed25519 key pair for signed deploys: DIR/signing.key (secret, for
    /// `tessera-train export --signing-key`) and DIR/public.key (for `deploy` / `run
    /// --public-key`), each one line of 64 hex digits. Never overwrites a key.
    Keygen {
        /// Folder to write the two key files into (created when missing).
        #[arg(long)]
        out: std::path::PathBuf,
    },
    /// Draw a coverage heat map at user height (walls, AP, arrays, users, dBm colour bar).
    Radiomap {
        /// Preset name or a scenario TOML file.
        #[arg(long, default_value = "conference-2ue")]
        scenario: String,
        /// Focal point `X,Y[,Z]` (Z defaults to the user height); repeat once per segment,
        /// or give one for all. Without it the tiles are at rest.
        #[arg(long, value_name = "X,Y[,Z]", allow_hyphen_values = true)]
        focus: Vec<String>,
        /// Tile model: po (physical optics) or go (geometric optics).
        #[arg(long, value_enum, default_value_t = TileModel::PhysicalOptics)]
        tile_model: TileModel,
        /// The room as built.
        #[command(flatten)]
        installation: InstallationArgs,
        /// Output file (.png, or .svg).
        #[arg(long, default_value = "radiomap.png")]
        out: std::path::PathBuf,
    },
    /// Write a Mitsuba 3 XML + PLY scene (and devices.json) that Sionna RT can load.
    ExportScene {
        /// Preset name or a scenario TOML file.
        #[arg(long, default_value = "conference-2ue")]
        scenario: String,
        /// Focal points `X,Y[,Z][;X,Y[,Z]…]`, one per segment or one for all; the focal
        /// points are also written as receivers. Without it the tiles are at rest.
        #[arg(long, value_name = "X,Y,Z[;…]", allow_hyphen_values = true)]
        focus: Option<String>,
        /// Output directory.
        #[arg(long)]
        out: std::path::PathBuf,
    },
    /// Ask the tracer one question: each user's power and its per-segment breakdown.
    Power {
        /// Preset name or a scenario TOML file.
        #[arg(long, default_value = "conference-2ue")]
        scenario: String,
        /// User positions X,Y,Z[;X,Y,Z…] (Z defaults to the user height).
        #[arg(long, value_name = "X,Y,Z[;…]", allow_hyphen_values = true)]
        users: String,
        /// Focal points X,Y,Z[;…], one per segment or one for all.
        #[arg(
            long,
            value_name = "X,Y,Z[;…]",
            allow_hyphen_values = true,
            conflicts_with_all = ["rest", "no_reflectors"]
        )]
        focus: Option<String>,
        /// Tiles at rest angles (the default).
        #[arg(long, conflicts_with = "no_reflectors")]
        rest: bool,
        /// No reflectors: wall paths only.
        #[arg(long)]
        no_reflectors: bool,
        /// Tile model: po (physical optics) or go (geometric optics).
        #[arg(long, value_enum, default_value_t = TileModel::PhysicalOptics)]
        tile_model: TileModel,
        /// The room as built.
        #[command(flatten)]
        installation: InstallationArgs,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Write the installation errors of a room as built, drawn from a tolerance model
    /// (`--installation hobby --installation-seed 1`), as a TOML file to edit and pass
    /// back with `--installation FILE` (stdout without --out).
    Installation {
        /// Preset name or a scenario TOML file.
        #[arg(long, default_value = "conference-2ue")]
        scenario: String,
        /// The room as built.
        #[command(flatten)]
        installation: InstallationArgs,
        /// Output file; refuses to overwrite one.
        #[arg(long)]
        out: Option<std::path::PathBuf>,
    },
    /// The loss study: what each installation error (and the machined and hobby
    /// tolerance models) costs the heuristic, the shipped policy and the oracle in both
    /// conference rooms; writes OUT/tolerances.json as runs finish (a killed study
    /// resumes), then OUT/TOLERANCES.md and one SVG figure per room.
    Tolerances {
        /// Output folder.
        #[arg(long, default_value = "docs")]
        out: std::path::PathBuf,
        /// Also rewrite this Markdown file's `tolerances` block (README.md).
        #[arg(long, value_name = "FILE")]
        readme: Option<std::path::PathBuf>,
        /// Run nothing: render the Markdown, figures and block from OUT/tolerances.json.
        #[arg(long)]
        render_only: bool,
    },
    /// Benchmark the ray tracer (PO and GO tiles) on conference-2ue r7: evaluations per
    /// second on one and on all cores, environment steps per second, cached vs uncached.
    Bench {
        /// One JSON line per tile model (with --room-size: one line) instead of text.
        #[arg(long)]
        json: bool,
        /// Instead: time a 5-tick `run --method heuristic` on conference-2ue and in the
        /// largest building the scenario ranges allow (2 km × 2 km), and their ratio.
        #[arg(long)]
        room_size: bool,
    },
}

fn main() -> std::process::ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // A number outside its flag's range is a refused input (exit 1, one line); any
        // other parse error is a malformed command line (clap's message, exit 2).
        Err(e) => match tessera_firmware_sim::flags::refused_value(&e) {
            Some(line) => {
                eprintln!("error: {line}");
                return std::process::ExitCode::FAILURE;
            }
            None => e.exit(),
        },
    };
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let Some(command) = cli.command else {
        let readme = cli.readme.as_deref();
        print!("{}", tessera_firmware_sim::main_job::execute_main_job(&cli.scenario, readme)?);
        return Ok(());
    };
    match command {
        Command::Summary { scenario, toml } => {
            let scenario = Scenario::from_name_or_path(&scenario)?;
            if toml {
                print!("{}", scenario.to_toml());
            } else {
                print!("{}", tessera_firmware_sim::summary::scenario_summary(&scenario));
            }
        }
        Command::Run(args) => print!("{}", tessera_firmware_sim::session::execute_run(&args)?),
        Command::Deploy(args) => print!("{}", tessera_firmware_sim::deploy::execute_deploy(&args)?),
        Command::Keygen { out } => {
            let files = tessera_firmware_sim::keys::generate_key_pair(&out)?;
            println!(
                "wrote {} (secret: signs images, keep it off the device) and {} (provision \
                 the device with it: --public-key)",
                files.signing.display(),
                files.public.display()
            );
        }
        Command::Radiomap { scenario, focus, tile_model, installation, out } => {
            let scenario = Scenario::from_name_or_path(&scenario)?;
            let room = installation.resolve(&scenario)?;
            let focus = focus.join(";");
            tessera_firmware_sim::report::radio_map::radio_map_command(
                &room, &scenario, &focus, tile_model, &out,
            )?;
            println!("wrote {}", out.display());
        }
        Command::ExportScene { scenario, focus, out } => {
            let scenario = Scenario::from_name_or_path(&scenario)?;
            let focus = focus.as_deref().unwrap_or("");
            tessera_firmware_sim::scene_export::export_scene_command(&scenario, focus, &out)?;
            println!("wrote {}", out.join("scene.xml").display());
        }
        Command::Power {
            scenario,
            users,
            focus,
            rest: _,
            no_reflectors,
            tile_model,
            installation,
            json,
        } => {
            use tessera_firmware_sim::probe::{Reflectors, parse_points, probe_power};
            let scenario = Scenario::from_name_or_path(&scenario)?;
            let room = installation.resolve(&scenario)?;
            let h = scenario.users.height_m;
            let reflectors = match (focus, no_reflectors) {
                (Some(f), _) => Reflectors::Focus(parse_points(&f, h)?),
                (None, true) => Reflectors::Absent,
                (None, false) => Reflectors::Rest,
            };
            let users = parse_points(&users, h)?;
            if users.is_empty() {
                anyhow::bail!("--users: give at least one position X,Y[,Z]");
            }
            let probe = probe_power(&room, &scenario, &users, &reflectors, tile_model)?;
            if json {
                println!("{}", probe.to_json());
            } else {
                print!("{}", probe.to_text());
            }
        }
        Command::Installation { scenario, installation, out } => {
            let scenario = Scenario::from_name_or_path(&scenario)?;
            let text = installation.resolve(&scenario)?.installation.to_toml();
            match out {
                Some(path) => {
                    if path.exists() {
                        anyhow::bail!("{} exists; not overwritten", path.display());
                    }
                    tessera_firmware_sim::atomic_write::write_file(&path, text.as_bytes())?;
                    println!("wrote {}", path.display());
                }
                None => print!("{text}"),
            }
        }
        Command::Tolerances { out, readme, render_only } => {
            let text = tessera_firmware_sim::tolerance_study::execute(
                &out,
                readme.as_deref(),
                render_only,
            )?;
            print!("{text}");
        }
        Command::Bench { json, room_size: true } => {
            let r = tessera_firmware_sim::bench::room_size::bench_room_size()?;
            if json {
                println!("{}", r.to_json());
            } else {
                print!("{}", r.to_text());
            }
        }
        Command::Bench { json, room_size: false } => {
            for r in tessera_firmware_sim::bench::bench_all()? {
                println!("{}", if json { r.to_json() } else { r.to_text() });
            }
        }
    }
    Ok(())
}
