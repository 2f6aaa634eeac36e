//! Inference kernels: pure functions over slices, no allocation, no panics. Shapes are
//! stated per function; a slice shorter than its shape is read or written only as far
//! as it reaches (missing inputs count as 0), so no input can make a kernel panic.
//! Sums run in a fixed order (8 interleaved partial sums, then in lane order), so
//! every build computes bit-identical results.

pub mod activation;
pub mod attention;
pub mod dense;
pub mod layer_norm;
pub mod softmax;
