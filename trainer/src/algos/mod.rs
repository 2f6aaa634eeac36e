//! Training algorithms, one file per algorithm whose loop differs (CleanRL style).
//!
//! - [`common`]: GAE, advantage normalisation, the clipped losses, explained variance,
//!   global gradient-norm clipping — the shared pieces, each called by name.
//! - [`ppo`]: PPO for continuous actions over a [`VecEnv`](crate::envs::VecEnv) with one
//!   actor per agent and one critic on the global state: PPO when there is one agent,
//!   MAPPO (CTDE) when there are several.
//! - [`mappo`]: the reflector's low level (L focal-point actors, entity critic) on
//!   [`ppo`], in checkpoint intervals.
//! - [`central_ppo`]: the `no-allocator` baseline — one PPO agent on the global state
//!   moving all 3L focal coordinates for the system reward.
//! - [`allocator_q`]: the high-level allocator's amortized Q-learning with the
//!   compatibility prior.

pub mod allocator_q;
pub mod central_ppo;
pub mod common;
pub mod mappo;
pub mod ppo;
