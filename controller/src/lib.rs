#![doc = include_str!("../README.md")]
#![no_std]
#![deny(unsafe_code)]
#![warn(missing_docs)]

#[cfg(test)]
extern crate std;

pub mod allocator;
pub mod control_state;
mod controller;
pub mod kernels;
pub mod networks;
pub mod policy;
#[cfg(feature = "embedded-hal")]
pub mod pwm;
pub mod servo;

pub use allocator::{AllocatorOutput, CompatPrior, Scratch, allocator_forward, decide};
pub use control_state::{ControlState, Fix, Networks, StateView};
pub use controller::{BootOutcome, Controller};
pub use networks::{Fallback, ImageNetworks};
pub use policy::{policy_action, policy_mean};
pub use servo::{PulseConfig, PulseRange, PulseWidths, ServoCommand, ServoFrame};
pub use tessera_shared as shared;
