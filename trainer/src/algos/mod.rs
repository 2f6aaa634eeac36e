//! Training algorithms, one file per algorithm whose loop differs (CleanRL style).
//!
//! - [`common`]: GAE, advantage normalisation, the clipped losses, explained variance,
//!   global gradient-norm clipping — the shared pieces, each called by name.
//! - [`ppo`]: PPO for continuous actions over a [`VecEnv`](crate::envs::VecEnv) with one
//!   actor per agent and one critic on the global state: PPO when there is one agent,
//!   MAPPO (CTDE) when there are several.

pub mod common;
pub mod ppo;
