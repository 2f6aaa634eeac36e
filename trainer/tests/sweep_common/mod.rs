//! What the sweep tests share: a fresh scratch folder and the sweep's default arguments.

use std::fs;
use std::path::{Path, PathBuf};

use tessera_trainer::study::plan::SweepPreset;
use tessera_trainer::study::runner::SweepArgs;

/// A fresh, empty folder for test `name`.
pub fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tessera-sweep-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// `sweep --preset PRESET --out OUT` with every other setting at its default.
pub fn args(preset: SweepPreset, out: &Path) -> SweepArgs {
    SweepArgs {
        preset,
        jobs: 1,
        shard: None,
        episodes: None,
        ablation_episodes: None,
        training_seeds: None,
        ablation_seeds: None,
        base_config: None,
        dry_run: false,
        out: out.to_path_buf(),
    }
}
