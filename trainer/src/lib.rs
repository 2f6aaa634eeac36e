#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod algos;
pub mod checkpoint;
pub mod cli;
pub mod commander;
pub mod envs;
pub mod metrics;
pub mod nets;
pub mod report;
pub mod seeds;
pub mod sweep;
pub mod validate;
