//! `tessera-sim deploy`: write a policy image into the simulated flash the way the
//! device's updater would, optionally cutting power part-way, and report what boots.

use std::path::Path;

use anyhow::Context;
use tessera_shared::Scenario;
use tessera_shared::image::VerifyingKey;

use crate::flash::{
    BootChoice, BootReport, DeployError, FlashError, FlashLayout, Slots, load_flash_file,
    policy_image_check, save_flash_file,
};

/// What a deploy did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DeployReport {
    /// The slot written.
    pub slot: usize,
    /// False when power was cut before the boot record was flipped.
    pub completed: bool,
    /// What boots afterwards.
    pub boot: BootReport,
}

/// Deploys `image` into the flash file at `flash_path` (created erased when missing),
/// with power cut after `cut_after_bytes` bytes of flash work when given. The flash
/// file is saved in whatever state the deploy left it, as real flash would be.
pub fn deploy_image_file(
    image_path: &Path,
    flash_path: &Path,
    scenario: &Scenario,
    key: Option<&VerifyingKey>,
    layout: FlashLayout,
    cut_after_bytes: Option<usize>,
) -> anyhow::Result<DeployReport> {
    let image = std::fs::read(image_path)
        .with_context(|| format!("cannot read image {}", image_path.display()))?;
    let mut slots = if flash_path.exists() {
        load_flash_file(flash_path, layout)?
    } else {
        Slots::new(layout.erased_flash(), layout)
    };
    let check = policy_image_check(scenario, key);
    // A bad image is refused before the flash is touched, with the reason.
    check(&image).map_err(|e| anyhow::anyhow!("{}: {e}", image_path.display()))?;
    let slot = slots.inactive_slot(&check);
    slots.flash.cut_after_bytes(cut_after_bytes.map(|n| slots.flash.work_done() + n));
    let completed = match slots.deploy(&image, &check) {
        Ok(_) => true,
        Err(DeployError::Flash(FlashError::PowerCut)) => false,
        Err(e) => return Err(e).context("deploy failed"),
    };
    slots.flash.cut_after_bytes(None);
    save_flash_file(flash_path, &slots)?;
    Ok(DeployReport { slot, completed, boot: slots.boot(&check) })
}

/// One line per fact of a boot report, for the terminal.
pub fn describe_boot(boot: &BootReport) -> String {
    let mut out = String::new();
    for r in &boot.rejected {
        out.push_str(&format!("boot: slot {} rejected: {}\n", r.slot, r.reason));
    }
    match &boot.choice {
        BootChoice::Slot { slot, sequence, fell_back, image } => out.push_str(&format!(
            "boot: slot {slot} ({} bytes, record sequence {}){}\n",
            image.len(),
            sequence.map_or("none".into(), |s| s.to_string()),
            if *fell_back { ", fell back from the newer slot" } else { "" }
        )),
        BootChoice::NoValidImage => out.push_str(
            "boot: no valid image in either slot: controller runs its heuristic fallback\n",
        ),
    }
    out
}

/// `tessera-sim deploy`: write a policy image into the inactive slot of a flash file,
/// verify it, flip the boot record, and say what boots.
#[derive(clap::Args, Debug, Clone)]
pub struct DeployArgs {
    /// The policy image (.tsrf) to deploy.
    #[arg(long)]
    pub image: std::path::PathBuf,
    /// The flash file; created fully erased when it does not exist.
    #[arg(long)]
    pub flash: std::path::PathBuf,
    /// Preset name or scenario TOML the image must be for (its fingerprint is checked).
    #[arg(long, default_value = "conference-2ue")]
    pub scenario: String,
    /// Simulate a power cut after this many bytes of flash work (erase + program).
    #[arg(long)]
    pub cut_after_bytes: Option<usize>,
    /// Erase-sector size, bytes.
    #[arg(long, default_value_t = FlashLayout::default().sector_size)]
    pub sector_size: usize,
    /// Sectors per image slot (the default fits the conference-4ue f32 image).
    #[arg(long, default_value_t = FlashLayout::default().slot_sectors)]
    pub slot_sectors: usize,
}

/// Runs `tessera-sim deploy` and returns what to print.
pub fn execute_deploy(args: &DeployArgs) -> anyhow::Result<String> {
    let scenario = Scenario::from_name_or_path(&args.scenario)?;
    let layout = FlashLayout {
        sector_size: args.sector_size.max(1),
        slot_sectors: args.slot_sectors.max(1),
    };
    let r =
        deploy_image_file(&args.image, &args.flash, &scenario, None, layout, args.cut_after_bytes)?;
    let head = if r.completed {
        format!(
            "deployed {} into slot {} of {}\n",
            args.image.display(),
            r.slot,
            args.flash.display()
        )
    } else {
        format!(
            "power cut during the deploy into slot {} of {}: the boot record was not flipped\n",
            r.slot,
            args.flash.display()
        )
    };
    Ok(head + &describe_boot(&r.boot))
}
