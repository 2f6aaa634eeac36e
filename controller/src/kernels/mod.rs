//! Inference kernels: pure functions over slices, no allocation, no panics. Shapes are
//! stated per function and are a contract (`contract`): the image's shapes are checked
//! once at boot, so a slice shorter than its shape is a caller's bug that debug builds
//! (every test) stop on; release builds read or write it only as far as it reaches
//! (missing inputs count as 0), so no input can make a kernel panic on the device.
//! Sums run in a fixed order (8 interleaved partial sums, then in lane order), so
//! every build computes bit-identical results.

pub mod activation;
pub mod attention;
pub(crate) mod contract;
pub mod dense;
pub mod layer_norm;
pub mod softmax;
