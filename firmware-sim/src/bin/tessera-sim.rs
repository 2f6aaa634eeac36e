//! `tessera-sim`: the firmware simulator's command line.

use clap::Parser;
use tessera_shared::Scenario;

/// Tessera firmware simulator. Until the control loop lands, it prints the summary of a
/// scenario: arrays, tiles, segments, servo limits and the fingerprint.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    /// Preset name (conference-2ue, conference-4ue, r5, r7, r9, r11) or a scenario TOML file.
    #[arg(long, default_value = "conference-2ue")]
    scenario: String,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let scenario = Scenario::from_name_or_path(&cli.scenario)?;
    print!("{}", tessera_firmware_sim::summary::scenario_summary(&scenario));
    Ok(())
}
