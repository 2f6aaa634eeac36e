//! `tessera-train`'s command line: the clap types of the top level ([`Cli`], [`Command`]),
//! parsing (with `train --config` expanded) and dispatch to the subcommands, each in its
//! own module:
//!
//! - [`crate::train`]: `train --scenario S --method M` trains into
//!   `runs/{scenario}__{method}__{seed}` (the layout is [`crate::run_dir`]'s);
//! - [`crate::eval`]: the evaluation protocol for a trained run and the reference methods;
//! - [`crate::export`]: the flash image of a trained run (f32, or `--int8`);
//! - [`crate::bench`]: environment steps/s and the update time of one iteration;
//! - [`crate::study`]: `sweep` (the paper's experiments) and `report` (their tables and
//!   figures).
//!
//! The top of the crate: nothing imports this module.

use clap::{Parser, Subcommand};

use crate::args::{BenchArgs, EvalArgs, ExportArgs, TrainArgs, expand_config};

/// The command line.
#[derive(Parser, Debug)]
#[command(name = "tessera-train", version, about = "Train, evaluate and export Tessera policies")]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Train a method on a scenario.
    Train(Box<TrainArgs>),
    /// Run the evaluation protocol.
    Eval(EvalArgs),
    /// Write the flash image of a trained run.
    Export(ExportArgs),
    /// Environment steps/s; an iteration's rollout and update, the update's FLOP rate
    /// against this machine's GEMM rate.
    Bench(Box<BenchArgs>),
    /// Run a preset's experiments (resumable, shardable).
    Sweep(crate::study::runner::SweepArgs),
    /// `RESULTS.md` and `results.json` from a sweep's outputs.
    Report(crate::study::report::ReportArgs),
}

/// Parses `argv`, expanding `train --config FILE` into flags placed before the command
/// line's own (so those override the file; see [`expand_config`]).
pub fn parse(argv: Vec<String>) -> anyhow::Result<Cli> {
    let mut argv = argv;
    if argv.get(1).map(String::as_str) == Some("train") {
        expand_config(&mut argv, 2)?;
    }
    use clap::{CommandFactory, FromArgMatches};
    let matches = Cli::command().args_override_self(true).try_get_matches_from(argv)?;
    Ok(Cli::from_arg_matches(&matches)?)
}

/// Runs the parsed command; returns what to print.
pub fn execute(cli: Cli) -> anyhow::Result<String> {
    match cli.command {
        Command::Train(args) => {
            let out = crate::train::train(&args)?;
            Ok(format!("trained {} into {}\n", args.method.name(), out.display()))
        }
        Command::Eval(args) => {
            let summaries = crate::eval::eval(&args)?;
            let mut s = String::new();
            for r in &summaries {
                s.push_str(&format!(
                    "{:<10} seed {}  {:>8.2} ± {:>5.2} dBm\n",
                    r.method, r.seed, r.mean_rssi_dbm, r.std_rssi_dbm
                ));
            }
            Ok(s)
        }
        Command::Export(args) => Ok(format!("wrote {}\n", crate::export::export(&args)?.display())),
        Command::Bench(args) => crate::bench::bench(&args),
        Command::Sweep(args) => crate::study::runner::sweep(&args, &std::env::current_exe()?),
        Command::Report(args) => crate::study::report::report(&args),
    }
}

#[cfg(test)]
mod tests {
    use std::fs;

    use super::*;
    use crate::algos::central_ppo::{CentralArgs, CentralFrame};
    use crate::args::TrainMethod;
    use crate::run_dir::{args_toml, load_run_args};

    fn train_args(argv: &[&str]) -> TrainArgs {
        let argv = ["tessera-train", "train"].iter().chain(argv).map(|s| s.to_string()).collect();
        match parse(argv).expect("parse").command {
            Command::Train(a) => *a,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn config_file_settings_apply_and_flags_override_them() {
        let dir = std::env::temp_dir().join(format!("tessera-cli-config-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let file = dir.join("run.toml");
        fs::write(
            &file,
            "episodes = 800\nupdate_epochs = 10\nmethod = \"no-compat\"\nclip_vloss = false\n",
        )
        .unwrap();
        let f = file.display().to_string();
        let a = train_args(&["--config", &f, "--episodes", "64"]);
        assert_eq!((a.episodes, a.ppo.update_epochs, a.method), (64, 10, TrainMethod::NoCompat));
        assert!(!a.ppo.clip_vloss);
        // args.toml round-trips every setting.
        fs::write(dir.join("args.toml"), args_toml(&a).unwrap()).unwrap();
        let b = load_run_args(&dir).unwrap();
        assert_eq!(
            (b.episodes, b.method, b.ppo.update_epochs, b.ppo.clip_vloss),
            (64, a.method, 10, false)
        );
        assert_eq!(b.ppo, a.ppo);
        assert_eq!(b.allocator, a.allocator);
        let _ = fs::remove_dir_all(&dir);
        assert!(
            parse(vec![
                "tessera-train".into(),
                "train".into(),
                "--config".into(),
                "/nonexistent.toml".into()
            ])
            .is_err()
        );
    }

    #[test]
    fn a_method_table_applies_to_its_method_only() {
        let dir = std::env::temp_dir().join(format!("tessera-cli-tables-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let file = dir.join("run.toml");
        let text = "learning_rate = 0.0006\nupdate_epochs = 10\n\n[no-allocator]\n\
                    learning_rate = 0.0002\ncentral_frame = \"relative-compat\"\n";
        fs::write(&file, text).unwrap();
        let f = file.display().to_string();
        let hierarchical = train_args(&["--config", &f]);
        assert_eq!(hierarchical.ppo.learning_rate, 6e-4);
        assert_eq!(hierarchical.central, CentralArgs::default());
        for method in [&["--method", "no-allocator"][..], &["--method=no-allocator"]] {
            let central = train_args(&[&["--config", f.as_str()][..], method].concat());
            assert_eq!((central.ppo.learning_rate, central.ppo.update_epochs), (2e-4, 10));
            assert_eq!(central.central.central_frame, CentralFrame::RelativeCompat);
        }
        // The command line still overrides the table.
        let a =
            train_args(&["--config", &f, "--method", "no-allocator", "--learning-rate", "1e-3"]);
        assert_eq!(a.ppo.learning_rate, 1e-3);
        // The file's own method selects the table too; a table naming no method is refused.
        fs::write(&file, format!("method = \"no-allocator\"\n{text}")).unwrap();
        assert_eq!(train_args(&["--config", &f]).ppo.learning_rate, 2e-4);
        fs::write(&file, "[no-alocator]\nlearning_rate = 0.0002\n").unwrap();
        let argv = ["tessera-train", "train", "--config", &f].map(String::from).to_vec();
        let err = format!("{:#}", parse(argv).unwrap_err());
        assert!(err.contains("`[no-alocator]`: tables name the method"), "{err}");
        // A scenario's sub-table applies to that method on that scenario only, over the
        // method's table; the scenario is the command line's, else the file's.
        let text = "scenario = \"conference-4ue\"\n[no-allocator]\nimitation_iterations = 5\n\
                    learning_rate = 0.0002\n[no-allocator.conference-2ue]\n\
                    imitation_iterations = 100\n";
        fs::write(&file, text).unwrap();
        let run = |extra: &[&str]| {
            let a = train_args(
                &[&["--config", f.as_str(), "--method", "no-allocator"][..], extra].concat(),
            );
            (a.ppo.imitation_iterations, a.ppo.learning_rate)
        };
        assert_eq!(run(&[]), (5, 2e-4), "the file's scenario has no sub-table");
        assert_eq!(run(&["--scenario", "conference-2ue"]), (100, 2e-4));
        assert_eq!(run(&["--scenario=conference-2ue"]), (100, 2e-4));
        assert_eq!(
            train_args(&["--config", &f, "--scenario", "conference-2ue"]).ppo.imitation_iterations,
            0
        );
        let _ = fs::remove_dir_all(&dir);
    }
}
