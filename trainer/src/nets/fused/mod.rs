//! The critic's training step without a tensor per op: the entity critic's forward and
//! backward pass written out in f32 over reused buffers ([`critic`]), the GEMMs through
//! `gemm` on one thread ([`matmul`]), burn's Adam and gradient clipping over the flat
//! parameter vector ([`adam`]). It computes what the burn networks compute, to
//! rounding (parity tests against burn's autodiff at 1e-5); burn stays the reference and the
//! home of the networks the device runs.

pub mod actor;
pub mod adam;
pub mod critic;
mod dense;
pub mod matmul;
mod ops;
