#![doc = include_str!("../README.md")]
#![no_std]
#![deny(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

pub mod allocation;
pub mod angles;
pub mod compat;
mod exact_len;
pub mod fingerprint;
pub mod focus;
pub mod geometry;
pub mod image;
pub mod limits;
pub mod material;
pub mod nets;
pub mod obs;
#[cfg(feature = "std")]
pub mod reference;
pub mod rng;
pub mod scenario;
pub mod steering;
pub mod tracking;
pub mod vector;

pub use angles::{ServoLimits, TileAngles};
pub use fingerprint::Fingerprint;
pub use geometry::Aabb;
pub use scenario::{Preset, Scenario, ScenarioError};
pub use vector::Vec3;
