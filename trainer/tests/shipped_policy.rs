//! The policies shipped as `firmware-sim/policies/{conference-2ue,conference-4ue}.tsrf`
//! (the defaults of `cargo sim [--scenario NAME]` and `tessera-sim run --method policy`):
//! each parses, matches its scenario (fingerprint, sizes), boots as a policy, and on the
//! main job's protocol scores exactly what README.md's `main-job` / `main-job-conference-4ue`
//! block says, to 0.01 dB.
//!
//! That block is the one place the shipped image's figures are pinned: the test runs the
//! main job (the code `cargo sim` runs, its files in a temporary folder) and compares the
//! block it would write with README.md's. After retraining or replacing the image (or any
//! change to the simulator, the controller or the image format that moves a figure),
//! regenerate the pin and commit README.md:
//!
//! ```sh
//! cargo sim --readme README.md
//! cargo sim --scenario conference-4ue --readme README.md
//! ```
//!
//! Regenerate the image itself with the command in `trainer/README.md` ("Shipped policy").

use tessera_controller::{BootOutcome, Controller};
use tessera_firmware_sim::control_loop::Method;
use tessera_firmware_sim::main_job::{main_job_args, run_main_job};
use tessera_firmware_sim::report::readme::check_blocks;
use tessera_firmware_sim::session::shipped_policy;
use tessera_shared::image::Image;
use tessera_shared::scenario::{Preset, Scenario};

const README: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md");

#[test]
fn the_shipped_2_user_policy_boots_and_scores_what_the_readme_says() {
    shipped_policy_scores_its_readme_block(Preset::Conference2Ue);
}

#[test]
fn the_shipped_4_user_policy_boots_and_scores_what_the_readme_says() {
    shipped_policy_scores_its_readme_block(Preset::Conference4Ue);
}

fn shipped_policy_scores_its_readme_block(preset: Preset) {
    let scenario = Scenario::preset(preset);
    let name = scenario.name.as_str();
    let bytes: &'static [u8] = Box::leak(
        std::fs::read(shipped_policy(name)).expect("the shipped policy exists").into_boxed_slice(),
    );
    Image::new_checked(bytes, &scenario).expect("parses and matches the scenario fingerprint");
    let (_, outcome) = Controller::boot(bytes, &scenario, None);
    assert!(matches!(outcome, BootOutcome::Policy { .. }), "{outcome:?}");
    assert!(main_job_args(name).compare.contains(&Method::Policy), "the main job runs the policy");

    let out = std::env::temp_dir().join(format!("tessera-main-job-{name}-{}", std::process::id()));
    let job = run_main_job(name, &out).expect("the main job runs");
    let _ = std::fs::remove_dir_all(&out);
    eprintln!("{}", job.text);
    let run = |m: Method| job.session.runs.iter().find(|r| r.method == m).expect("in the job");
    let boot = run(Method::Policy).summary["boot"].as_str().unwrap_or_default();
    assert!(boot.contains("controller runs the learned policy"), "{boot}");
    // What any shipped policy must do, whatever its pinned figures: no invariant
    // violation, and better than leaving the tiles at rest.
    let mean = |m: Method| {
        let violations = run(m).result.violations;
        assert_eq!(violations.angle + violations.focal, 0, "{m}");
        run(m).result.mean_std_dbm().0
    };
    let (policy, rest) = (mean(Method::Policy), mean(Method::Static));
    assert!(policy > rest, "policy {policy:.2} dBm does not beat static {rest:.2} dBm");
    // The pin: the figures a user sees, to 0.01 dB.
    let readme = std::fs::read_to_string(README).expect("README.md");
    let block = job.block.name.clone();
    if let Err(stale) = check_blocks(&readme, &[job.block]) {
        panic!("README.md's `{block}` block (the shipped policy's pin): {stale}");
    }
}
