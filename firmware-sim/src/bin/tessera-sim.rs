//! `tessera-sim`: the firmware simulator's command line. It only parses arguments and
//! calls into the `tessera_firmware_sim` library.

use clap::{Parser, Subcommand};
use tessera_shared::Scenario;

/// Tessera firmware simulator: the simulated 60 GHz room, its reflectors and the
/// device's control loop.
///
/// With no subcommand it prints the default scenario's summary (the control loop that
/// `cargo sim` will run is not built yet).
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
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
    },
    /// Benchmark the ray tracer (PO and GO tiles) on conference-2ue r7: evaluations per
    /// second on one and on all cores, environment steps per second, cached vs uncached.
    Bench {
        /// One JSON line per tile model instead of text.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command.unwrap_or(Command::Summary { scenario: "conference-2ue".into() }) {
        Command::Summary { scenario } => {
            let scenario = Scenario::from_name_or_path(&scenario)?;
            print!("{}", tessera_firmware_sim::summary::scenario_summary(&scenario));
        }
        Command::Run(args) => print!("{}", tessera_firmware_sim::session::execute_run(&args)?),
        Command::Deploy(args) => print!("{}", tessera_firmware_sim::deploy::execute_deploy(&args)?),
        Command::Bench { json } => {
            for r in tessera_firmware_sim::rt::bench::bench_all()? {
                println!("{}", if json { r.to_json() } else { r.to_text() });
            }
        }
    }
    Ok(())
}
