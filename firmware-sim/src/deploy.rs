//! `tessera-sim deploy`: write a policy image into the simulated flash the way the
//! device's updater would, optionally cutting power part-way, and report what boots.
//!
//! With a public key provisioned (`--public-key`, see [`crate::keys`]) the device is
//! MCUboot-like: an unsigned, wrongly signed or tampered image is refused, and so is an
//! image whose security counter is below the device's anti-rollback floor (the counter
//! of the newest image a provisioned deploy activated,
//! [`Slots::security_floor`](crate::flash::Slots::security_floor)). A refused image
//! leaves the flash file byte for byte as it was, so the old slot keeps booting.

use std::path::Path;

use anyhow::Context;
use tessera_shared::Scenario;
use tessera_shared::image::{Image, VerifyingKey};

use crate::flash::{
    BootChoice, BootReport, DeployError, FlashError, FlashLayout, LayoutError, MAX_FLASH_SIZE,
    MAX_SECTOR_SIZE, MIN_SECTOR_SIZE, Slots, device_boot, device_image_check, load_flash_file,
    read_file_bounded, save_flash_file,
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
/// with power cut after `cut_after_bytes` bytes of flash work when given. An existing
/// flash file must have been written with `layout` (it records its layout); a refused
/// image or layout leaves it untouched. The flash file is saved in whatever state the
/// deploy left it, as real flash would be.
pub fn deploy_image_file(
    image_path: &Path,
    flash_path: &Path,
    scenario: &Scenario,
    key: Option<&VerifyingKey>,
    layout: FlashLayout,
    cut_after_bytes: Option<usize>,
) -> anyhow::Result<DeployReport> {
    let image = read_file_bounded(image_path, MAX_FLASH_SIZE, "image")?;
    let mut slots = if flash_path.exists() {
        load_flash_file(flash_path, Some(layout))?
    } else {
        Slots::new(layout.erased_flash(), layout)
    };
    let floor = if key.is_some() { slots.security_floor() } else { 0 };
    let check = device_image_check(scenario, key, floor);
    // A bad image is refused before the flash is touched, with the reason.
    check(&image).map_err(|e| anyhow::anyhow!("{}: {e}", image_path.display()))?;
    // A provisioned device moves its floor up to the counter of the image it activates.
    let new_floor = match key {
        Some(_) => Image::new_checked(&image[..], scenario)
            .map(|i| i.header().security_counter)
            .unwrap_or(floor),
        None => floor,
    };
    let slot = slots.inactive_slot(&check);
    slots.flash.cut_after_bytes(cut_after_bytes.map(|n| slots.flash.work_done().saturating_add(n)));
    let completed = match slots.deploy_with_floor(&image, &check, new_floor) {
        Ok(_) => true,
        Err(DeployError::Flash(FlashError::PowerCut)) => false,
        Err(e) => return Err(e).context("deploy failed"),
    };
    slots.flash.cut_after_bytes(None);
    save_flash_file(flash_path, &slots)?;
    Ok(DeployReport { slot, completed, boot: device_boot(&slots, scenario, key) })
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
    /// The flash file; created fully erased when it does not exist. It records the
    /// layout that wrote it: a deploy with other --sector-size / --slot-sectors is
    /// refused, and `run --flash` needs no layout flags.
    #[arg(long)]
    pub flash: std::path::PathBuf,
    /// Preset name or scenario TOML the image must be for (its fingerprint is checked).
    #[arg(long, default_value = "conference-2ue")]
    pub scenario: String,
    /// Provision the device with this Ed25519 public key (`tessera-sim keygen`): only
    /// images signed by its key, with a security counter at least the device's
    /// anti-rollback floor, are deployed and booted.
    #[arg(long, value_name = "FILE")]
    pub public_key: Option<std::path::PathBuf>,
    /// Simulate a power cut after this many bytes of flash work (erase + program).
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = crate::flags::integer_within(0..=usize::MAX)
    )]
    pub cut_after_bytes: Option<usize>,
    /// Erase-sector size, bytes: a power of two, 256–65536.
    #[arg(
        long,
        default_value_t = FlashLayout::default().sector_size,
        allow_hyphen_values = true,
        value_parser = crate::flags::integer_within(0..=usize::MAX)
    )]
    pub sector_size: usize,
    /// Sectors per image slot: at least 1, and the whole flash ((2 + 2 × this) ×
    /// --sector-size bytes) at most 64 MiB (the default fits the conference-4ue f32
    /// image).
    #[arg(
        long,
        default_value_t = FlashLayout::default().slot_sectors,
        allow_hyphen_values = true,
        value_parser = crate::flags::integer_within(0..=usize::MAX)
    )]
    pub slot_sectors: usize,
}

/// The layout `--sector-size` / `--slot-sectors` ask for, or a one-line error naming
/// the flag, its value and the allowed range.
pub fn layout_from_flags(sector_size: usize, slot_sectors: usize) -> anyhow::Result<FlashLayout> {
    FlashLayout::new(sector_size, slot_sectors).map_err(|e| match e {
        LayoutError::SectorSize { value } => anyhow::anyhow!(
            "--sector-size {value}: must be a power of two in {MIN_SECTOR_SIZE}..={MAX_SECTOR_SIZE} \
             (bytes)"
        ),
        LayoutError::SlotSectors { value, max, sector_size } => anyhow::anyhow!(
            "--slot-sectors {value}: must be in 1..={max} with --sector-size {sector_size} (the \
             whole flash, 2 boot-record sectors and 2 slots, is at most {} MiB)",
            MAX_FLASH_SIZE >> 20
        ),
    })
}

/// Runs `tessera-sim deploy` and returns what to print.
pub fn execute_deploy(args: &DeployArgs) -> anyhow::Result<String> {
    let layout = layout_from_flags(args.sector_size, args.slot_sectors)?;
    let scenario = Scenario::from_name_or_path(&args.scenario)?;
    let key = args.public_key.as_deref().map(crate::keys::read_public_key).transpose()?;
    let r = deploy_image_file(
        &args.image,
        &args.flash,
        &scenario,
        key.as_ref(),
        layout,
        args.cut_after_bytes,
    )?;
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
