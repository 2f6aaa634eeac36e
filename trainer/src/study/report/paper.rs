//! The paper's §IV numbers the report's tables and figures stand next to ours.

/// The paper's training length, episodes (DESIGN.md §5).
pub const PAPER_EPISODES: u64 = 3200;
/// The paper's evaluation RSSI per learned method and user count, dBm (§IV-C).
pub const PAPER_METHODS: [(&str, usize, f64); 6] = [
    ("allocator", 2, -65.23),
    ("allocator", 4, -66.62),
    ("no-allocator", 2, -68.04),
    ("no-allocator", 4, -74.56),
    ("no-compat", 2, -66.63),
    ("no-compat", 4, -70.16),
];
/// The paper's RSSI per aperture (rows per array), dBm (§IV-E).
pub const PAPER_APERTURES: [(u8, f64); 4] = [(5, -66.43), (7, -65.22), (9, -64.85), (11, -64.76)];
/// The paper's loss against σ = 0 per localization σ, dB (§IV-F).
pub const PAPER_LOC_LOSS: [(f32, f64); 6] =
    [(0.1, 0.40), (0.3, 6.15), (0.5, 12.74), (1.0, 13.73), (2.0, 19.29), (3.0, 25.13)];
/// The paper's per-user loss from 2 to 4 users (allocator), dB.
pub const PAPER_PER_USER_LOSS_DB: f64 = 1.39;
/// The paper's band of the reward-exponent runs (max − min), dB.
pub const PAPER_REWARD_BAND_DB: f64 = 0.81;
