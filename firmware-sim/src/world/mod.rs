//! The imperfect world around the radio model: users and their motion, localization
//! error and dropouts (stepped together by [`Room`]), servo dynamics and faults. Each wraps the clean quantity and is
//! opt-in, so the clean path stays readable (smoltcp's `FaultInjector` manner).
//!
//! All randomness comes from a caller-owned seeded RNG, so every run is reproducible.

pub mod localization;
pub mod room;
pub mod servos;
pub mod users;

pub use localization::Localizer;
pub use room::Room;
pub use servos::{ServoBank, ServoFault, ServoModel};
pub use users::{move_users, sample_users};
