//! The main job (`cargo sim`, `cargo sim --scenario conference-4ue`): the scenario's
//! shipped policy deployed into a fresh flash and booted, 300 ticks of the evaluation
//! protocol next to the reference methods, and its README block (the shipped images'
//! pins).

use std::path::{Path, PathBuf};

use crate::control_loop::Method;
use crate::report::readme::Block;
use crate::rt::TileModel;
use crate::session::{RunArgs, Session, run_session, shipped_policy};
use crate::world::InstallationArgs;

/// The scenario the main job runs when none is named.
pub const MAIN_JOB_SCENARIO: &str = "conference-2ue";

/// The arguments of the main job (`cargo sim`, `cargo sim --scenario NAME`): the
/// scenario (default [`MAIN_JOB_SCENARIO`]), 300 ticks, its shipped policy deployed into a
/// fresh `out/flash.bin` and booted, compared with heuristic, static and none. Without a
/// shipped policy the comparison runs without it (and says so).
pub fn main_job_args(scenario: &str) -> RunArgs {
    let image = shipped_policy(scenario);
    let shipped = image.exists();
    let compare = if shipped {
        vec![Method::Policy, Method::Heuristic, Method::Static, Method::None]
    } else {
        vec![Method::Heuristic, Method::Static, Method::None]
    };
    RunArgs {
        method: Method::Policy,
        compare,
        flash: None,
        image: shipped.then_some(image),
        public_key: None,
        scenario: scenario.into(),
        steps: None,
        loc_sigma: None,
        dropout: 0.0,
        seed: 0,
        tile_model: TileModel::PhysicalOptics,
        slew_deg_per_s: 600.0,
        stuck_tile: Vec::new(),
        dead_tile: Vec::new(),
        installation: InstallationArgs::default(),
        out: PathBuf::from("out"),
        json: false,
    }
}

/// The name of README.md's block holding the main job's table for `scenario` (see
/// [`report::readme`](crate::report::readme)): `main-job` for the default scenario,
/// `main-job-{scenario}` for the others.
pub fn main_job_block_name(scenario: &str) -> String {
    if scenario == MAIN_JOB_SCENARIO { "main-job".into() } else { format!("main-job-{scenario}") }
}

/// The command that rewrites that block from a fresh run of the main job.
pub fn main_job_readme_command(scenario: &str) -> String {
    if scenario == MAIN_JOB_SCENARIO {
        "cargo sim --readme README.md".into()
    } else {
        format!("cargo sim --scenario {scenario} --readme README.md")
    }
}

/// The README block of a main-job session: the table `cargo sim` prints (mean ± std RSSI
/// over ticks and users, invariant violations) as Markdown, and the policy's difference to
/// each reference.
pub fn main_job_block(args: &RunArgs, session: &Session) -> Block {
    use crate::report::readme::{difference, number};
    let ticks = session.runs.first().map_or(0, |r| r.result.ticks.len());
    let mut body = format!(
        "| method (seed {}, {ticks} ticks, {} tracer) | mean ± std RSSI (dBm) | invariant violations |\n\
         |---|---|---|\n",
        args.seed,
        args.tile_model.to_string().to_uppercase()
    );
    for r in &session.runs {
        let (mean, std) = r.result.mean_std_dbm();
        body.push_str(&format!(
            "| {} ({}) | {} ± {} | {} |\n",
            r.method,
            r.method.description(),
            number(mean, 2),
            number(std, 2),
            r.result.violations.angle + r.result.violations.focal
        ));
    }
    if let Some(policy) = session.runs.iter().find(|r| r.method == Method::Policy) {
        let policy = policy.result.mean_std_dbm().0;
        let gaps: Vec<String> = session
            .runs
            .iter()
            .filter(|r| r.method != Method::Policy)
            .map(|r| {
                let gap = policy - r.result.mean_std_dbm().0;
                format!("{} dB against `{}`", difference(gap, 2), r.method)
            })
            .collect();
        body.push_str(&format!(
            "\nThe policy against each reference (difference of the unrounded means): {}.\n",
            gaps.join(", ")
        ));
    }
    Block {
        name: main_job_block_name(&args.scenario),
        command: main_job_readme_command(&args.scenario),
        body,
    }
}

/// One run of the main job.
#[derive(Clone, Debug)]
pub struct MainJob {
    /// What `cargo sim` prints.
    pub text: String,
    /// The methods' runs.
    pub session: Session,
    /// Its README block ([`main_job_block`]).
    pub block: Block,
}

/// Runs the main job of `scenario` with its files under `out`.
pub fn run_main_job(scenario: &str, out: &Path) -> anyhow::Result<MainJob> {
    let args = RunArgs { out: out.to_path_buf(), ..main_job_args(scenario) };
    let mut text = String::new();
    if args.image.is_none() {
        text.push_str(&format!(
            "note: no shipped policy image at {}; comparing the reference methods only\n",
            shipped_policy(scenario).display()
        ));
    }
    let session = run_session(&args)?;
    text.push_str(&session.text(args.json, &args.out));
    let block = main_job_block(&args, &session);
    Ok(MainJob { text, session, block })
}

/// Runs the main job of `scenario` (`cargo sim`, files under `out/`) and returns what to
/// print; with `readme`, also rewrites that Markdown file's block
/// ([`main_job_block_name`]) with this run's table.
pub fn execute_main_job(scenario: &str, readme: Option<&Path>) -> anyhow::Result<String> {
    let MainJob { mut text, block, .. } = run_main_job(scenario, Path::new("out"))?;
    if let Some(path) = readme {
        let name = block.name.clone();
        crate::report::readme::rewrite_blocks(path, &[block])?;
        text.push_str(&format!("rewrote the `{name}` block of {}\n", path.display()));
    }
    Ok(text)
}
