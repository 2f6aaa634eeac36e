#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod algos;
pub mod args;
pub mod bench;
pub mod checkpoint;
pub mod cli;
pub mod commander;
pub mod envs;
pub mod eval;
pub mod export;
pub mod metrics;
pub mod nets;
pub mod plot;
pub mod run_dir;
pub mod seeds;
pub mod study;
pub mod train;
pub mod validate;
