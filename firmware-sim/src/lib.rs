#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod control_loop;
pub mod deploy;
pub mod flash;
pub mod report;
pub mod rt;
pub mod scene_export;
pub mod session;
pub mod summary;
pub mod world;
