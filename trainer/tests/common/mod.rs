//! What the trainer's binary tests share: the smallest training a test can run.

/// A one-environment, one-update training on the GO tracer (add `--episodes`, `--method`,
/// `--out` and any other flag the test is about).
pub const TINY_TRAIN: [&str; 6] = [
    "--scenario=conference-2ue",
    "--tile-model=go",
    "--num-envs=1",
    "--num-steps=100",
    "--update-epochs=1",
    "--quiet",
];
