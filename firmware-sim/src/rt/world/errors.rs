//! Why the tracer refuses a user position or an evaluation.

use core::fmt;

use tessera_shared::limits::MAX_USERS;
use tessera_shared::material::Material;

/// Why a user position cannot be traced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UserPositionError {
    /// A coordinate is NaN or infinite.
    NotFinite,
    /// The position lies outside the box bounding the scene's walls.
    OutsideScene,
    /// The position lies inside (or on) a wall box.
    InsideWall {
        /// Index of the wall in the scenario.
        wall: usize,
        /// Its material.
        material: Material,
    },
    /// The position is within a centimetre of the access point.
    AtAccessPoint,
    /// The position is within one circumradius of a tile centre.
    AtTile {
        /// Global index of the tile.
        tile: usize,
    },
}

impl fmt::Display for UserPositionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UserPositionError::NotFinite => f.write_str("user position is not finite"),
            UserPositionError::OutsideScene => f.write_str("user position is outside the scene"),
            UserPositionError::InsideWall { wall, material } => {
                write!(f, "user position is inside wall {wall} ({})", material.name())
            }
            UserPositionError::AtAccessPoint => f.write_str("user position is at the access point"),
            UserPositionError::AtTile { tile } => write!(f, "user position is on tile {tile}"),
        }
    }
}

impl core::error::Error for UserPositionError {}

/// Why an evaluation was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PowerError {
    /// More users than a [`PowerReport`](super::PowerReport) holds.
    TooManyUsers {
        /// Users given.
        got: usize,
    },
    /// The angle slice does not have one entry per tile.
    AngleCount {
        /// Tiles in the scenario.
        expected: usize,
        /// Angles given.
        got: usize,
    },
    /// A batch's output slice is not as long as its environment slice.
    BatchLength {
        /// Environments.
        environments: usize,
        /// Reports.
        reports: usize,
    },
}

impl fmt::Display for PowerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PowerError::TooManyUsers { got } => {
                write!(f, "{got} users given, at most {MAX_USERS} supported")
            }
            PowerError::AngleCount { expected, got } => {
                write!(f, "{got} tile angles given, the scenario has {expected} tiles")
            }
            PowerError::BatchLength { environments, reports } => {
                write!(f, "{environments} environments but {reports} reports")
            }
        }
    }
}

impl core::error::Error for PowerError {}

/// Why the uncached evaluation failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UncachedError {
    /// A user position cannot be traced.
    Position(UserPositionError),
    /// The evaluation was refused.
    Power(PowerError),
}

impl fmt::Display for UncachedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UncachedError::Position(e) => e.fmt(f),
            UncachedError::Power(e) => e.fmt(f),
        }
    }
}

impl core::error::Error for UncachedError {}
