//! `tessera-train eval`: the evaluation protocol (`firmware_sim::control_loop::run`,
//! servo dynamics included) for a trained run (`--run DIR`, the burn networks, with its
//! `--decompose` and `--compat-alpha` variants) and the reference methods; `eval.json`
//! with the simulator's summary keys, `eval.csv` and one ticks CSV per (method, seed).

use std::fs;
use std::path::PathBuf;

use anyhow::bail;
use burn::prelude::*;
use tessera_firmware_sim::control_loop::{Method, RunConfig, RunResult, commander_for, run};
use tessera_firmware_sim::report::run_report::write_ticks_csv;
use tessera_firmware_sim::rt::World;
use tessera_firmware_sim::world::AsBuiltRoom;

use crate::args::{EvalArgs, as_built_world_for, tracked_scenario};
use crate::commander::LowLevel;
use crate::run_dir::summary::EvalSummary;
use crate::run_dir::{TrainedRun, load_run};

/// Where evaluations run: the traced world (as built), the room's installation and the
/// localization σ override.
#[derive(Clone, Copy, Debug)]
pub struct EvalRoom<'a> {
    /// The traced world.
    pub world: &'a World,
    /// The room as built (the ideal room for the paper's protocol).
    pub room: &'a AsBuiltRoom,
    /// Localization σ, metres (default: the scenario's).
    pub loc_sigma: Option<f32>,
}

/// One evaluation: the result and its summary (the simulator's keys + `seed`).
fn evaluate(
    at: &EvalRoom<'_>,
    commander: &mut dyn tessera_firmware_sim::control_loop::Commander,
    seed: u64,
) -> anyhow::Result<(RunResult, EvalSummary)> {
    let mut cfg = RunConfig::evaluation(at.world, seed);
    if let Some(s) = at.loc_sigma {
        cfg.loc_sigma_m = s;
    }
    cfg.servo_errors = at.room.servo_errors();
    let result = run(at.world, commander, &cfg)?;
    let gain = tessera_shared::tracking::gain_for(at.world.scenario());
    let summary = EvalSummary::new(&result, seed, gain).in_room(&at.room.origin);
    Ok((result, summary))
}

/// Evaluates the trained run's burn networks (deterministic) on `seeds`.
pub fn eval_trained(
    trained: &TrainedRun,
    at: &EvalRoom<'_>,
    seeds: &[u64],
) -> anyhow::Result<Vec<(RunResult, EvalSummary)>> {
    seeds.iter().map(|&seed| evaluate(at, trained.commander(seed).as_mut(), seed)).collect()
}

/// `eval`: writes `eval.json` and one ticks CSV per (method, seed); returns the summaries.
pub fn eval(args: &EvalArgs) -> anyhow::Result<Vec<EvalSummary>> {
    crate::validate::check_eval_args(args)?;
    let device = Device::flex().autodiff();
    let trained = args.run.as_deref().map(|r| load_run(r, &device)).transpose()?;
    let scenario = match &trained {
        Some(t) => t.scenario.clone(),
        None => tracked_scenario(&args.scenario, args.loc_sigma, args.track_fixes)?,
    };
    let room = args.installation.resolve(&scenario)?;
    let world = as_built_world_for(&room, &scenario, args.tile_model)?;
    let at = EvalRoom { world: &world, room: &room, loc_sigma: args.loc_sigma };
    let out = args.out.clone().unwrap_or_else(|| match &args.run {
        Some(r) => r.join("eval"),
        None => PathBuf::from("runs/eval"),
    });
    fs::create_dir_all(&out)?;
    let mut results = Vec::new();
    if let Some(t) = &trained {
        results.extend(eval_trained(t, &at, &args.seeds)?);
        if args.decompose {
            let m = t.args.method.name();
            let hybrids = [
                (format!("{m}+on-user"), false, LowLevel::OnUser),
                (format!("greedy+{m}"), true, LowLevel::Learned),
            ];
            for (name, greedy, low) in hybrids {
                for &seed in &args.seeds {
                    let Some(c) = t.hierarchical_commander(seed) else {
                        bail!("--decompose: `{m}` has no allocation / focal-point split");
                    };
                    let mut c = c.hybrid(&name, greedy, low);
                    results.push(evaluate(&at, &mut c, seed)?);
                }
            }
        }
        if let Some(alpha) = args.compat_alpha {
            let m = t.args.method.name();
            let Some((Some(_), _)) = t.hierarchical() else {
                bail!("--compat-alpha: `{m}` has no learned allocator");
            };
            for &seed in &args.seeds {
                let Some(c) = t.hierarchical_commander(seed) else {
                    bail!("--compat-alpha: `{m}` has no learned allocator");
                };
                let mut c = c.with_alpha(&format!("{m}@alpha{alpha}"), alpha);
                results.push(evaluate(&at, &mut c, seed)?);
            }
        }
    }
    for name in args.compare.iter().filter(|s| !s.is_empty()) {
        let method: Method = name.parse().map_err(|e: String| anyhow::anyhow!(e))?;
        if method == Method::Policy {
            bail!("`policy` needs an image: use `tessera-sim run --image` or `--run` here");
        }
        for &seed in &args.seeds {
            let (mut commander, _) = commander_for(method, &scenario, None, None);
            results.push(evaluate(&at, commander.as_mut(), seed)?);
        }
    }
    let mut summaries = Vec::new();
    for (result, summary) in results {
        let seed = summary.seed;
        write_ticks_csv(&out.join(format!("ticks_{}_{seed}.csv", result.method)), &result)?;
        summaries.push(summary);
    }
    let mut csv =
        String::from("method,seed,mean_rssi_dbm,std_rssi_dbm,angle_violations,focal_violations\n");
    for s in &summaries {
        csv.push_str(&format!(
            "{},{},{:.3},{:.3},{},{}\n",
            s.method,
            s.seed,
            s.mean_rssi_dbm,
            s.std_rssi_dbm,
            s.angle_violations,
            s.focal_violations
        ));
    }
    fs::write(out.join("eval.csv"), &csv)?;
    fs::write(out.join("eval.json"), serde_json::to_string_pretty(&summaries)?)?;
    Ok(summaries)
}
