#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod atomic_write;
pub mod bench;
pub mod control_loop;
pub mod deploy;
pub mod flags;
pub mod flash;
pub mod keys;
pub mod main_job;
pub mod probe;
pub mod report;
pub mod rt;
pub mod scene_export;
pub mod session;
pub mod summary;
pub mod tolerance_study;
pub mod world;
