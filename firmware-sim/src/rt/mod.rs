//! The deterministic 60 GHz ray tracer of the room (DESIGN.md §4), parry-style: one
//! file per concept and per path kind, small result values, `None` for a blocked path,
//! units in the names, tile integrals in the tile's own frame.
//!
//! - [`scene`]: wall boxes → slabs, faces and a parry3d BVH;
//! - [`material`], [`fresnel`]: ITU-R P.2040 permittivities, Fresnel reflection and slab
//!   transmission (polarization convention: unpolarized TE/TM power average);
//! - [`antenna`]: isotropic and TR 38.901 elements, AP sectors;
//! - [`path`], [`direct`], [`image_method`]: wall paths; [`polarization`]: the exact
//!   unpolarized power of a chain of reflections;
//! - [`tile_po`], [`tile_go`]: tile paths by physical or geometric optics;
//!   [`wall_leg`]: tile paths with a wall reflection beside the tile; [`tile_plates`]:
//!   the tiles as obstacles;
//! - [`world`]: the caches and the API the simulator and the trainer call
//!   ([`World::new`], [`World::link`], [`World::received_power`],
//!   [`World::received_power_batch`], [`World::visibility`]);
//! - [`radio_map`]: coverage on a grid.
//!
//! The `power` what-if query and the `bench` measurement are CLI features and sit beside
//! the CLI (`crate::probe`, `crate::bench`).
//!
//! Polarization is tracked through chains of reflections ([`polarization`]); tiles
//! block wall paths at their rest pose ([`tile_plates`]) but not each other's legs;
//! there is no diffraction and no diffuse scattering.

pub mod antenna;
pub mod direct;
pub mod fresnel;
pub mod image_method;
pub mod material;
pub mod path;
pub mod polarization;
pub mod radio_map;
pub mod scene;
pub mod tile_go;
pub mod tile_plates;
pub mod tile_po;
pub mod trig;
pub mod wall_leg;
pub mod world;

pub use path::WallPath;
pub use scene::{Scene, SceneError};
pub use world::{
    Environment, POWER_FLOOR_DBM, PowerError, PowerReport, TileFrame, TileModel, TracerOptions,
    UserLink, UserPositionError, World,
};
