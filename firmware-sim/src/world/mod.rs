//! The imperfect world around the radio model: users and their motion, localization
//! error and dropouts (stepped together by [`Room`]), servo dynamics and faults, and the
//! room as built ([`installation`]: installation errors the device cannot see). Each wraps the clean quantity and is
//! opt-in, so the clean path stays readable (smoltcp's `FaultInjector` manner).
//!
//! All randomness comes from a caller-owned seeded RNG, so every run is reproducible.

pub mod installation;
pub mod localization;
pub mod room;
pub mod servos;
pub mod users;

pub use installation::{
    AsBuiltRoom, ErrorKind, Installation, InstallationArgs, InstallationPreset, InstallationSpec,
    Origin, Tolerances,
};
pub use localization::Localizer;
pub use room::Room;
pub use servos::{ServoBank, ServoError, ServoFault, ServoModel, TileServoErrors};
pub use users::{move_users, sample_users};
