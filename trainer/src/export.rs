//! `tessera-train export`: the flash image of a trained run (through
//! `tessera-shared`'s writer, [`crate::run_dir::TrainedRun::signed_image`]).

use std::fs;
use std::path::PathBuf;

use burn::prelude::*;
use tessera_shared::image::Quantization;

use crate::args::ExportArgs;
use crate::run_dir::load_run;

/// `export`: writes the image, returns its path.
pub fn export(args: &ExportArgs) -> anyhow::Result<PathBuf> {
    let trained = load_run(&args.run, &Device::flex().autodiff())?;
    let q = if args.int8 { Quantization::Int8 } else { Quantization::F32 };
    let path = args.out.clone().unwrap_or_else(|| {
        args.run.join(if args.int8 { "policy-int8.tsrf" } else { "policy.tsrf" })
    });
    fs::write(&path, trained.signed_image(q, &args.signing)?)?;
    Ok(path)
}
