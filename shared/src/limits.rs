//! Compile-time capacities. Every buffer in the device crates is sized by these, so a
//! scenario that passes [`Scenario::validate`](crate::Scenario::validate) fits them.

/// Most users (K) a scenario may have.
pub const MAX_USERS: usize = 8;
/// Most reflector segments (L) over all arrays.
pub const MAX_SEGMENTS: usize = 8;
/// Most reflector arrays.
pub const MAX_ARRAYS: usize = 4;
/// Most tiles over all arrays.
pub const MAX_TILES: usize = 512;
/// Most wall boxes in a scene.
pub const MAX_WALLS: usize = 64;
/// Most access-point sectors.
pub const MAX_SECTORS: usize = 4;
/// Most entities (users + segments) in the high-level global state.
pub const MAX_ENTITIES: usize = MAX_USERS + MAX_SEGMENTS;
