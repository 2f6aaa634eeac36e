//! Servo output: per-tile angles and the pulse widths of standard 50 Hz hobby servos.
//!
//! Each axis maps its angle range linearly onto a pulse range: the lower servo limit
//! gives `at_min_us`, the upper one `at_max_us` (swap them for a servo mounted the
//! other way round). Angles are always inside the limits, so pulses are always inside
//! the range.

use tessera_shared::angles::{ServoLimits, TileAngles};
use tessera_shared::geometry::Vec3;
use tessera_shared::limits::{MAX_ARRAYS, MAX_SEGMENTS, MAX_TILES};
use tessera_shared::scenario::Scenario;

/// Period of a 50 Hz servo signal, µs.
pub const SERVO_PERIOD_US: u16 = 20_000;
/// Default pulse at the lower angle limit, µs.
pub const DEFAULT_MIN_PULSE_US: u16 = 1_000;
/// Default pulse at the upper angle limit, µs.
pub const DEFAULT_MAX_PULSE_US: u16 = 2_000;

/// The pulse range of one servo axis, µs; both ends ≤ [`SERVO_PERIOD_US`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PulseRange {
    at_min_us: u16,
    at_max_us: u16,
}

impl PulseRange {
    /// 1000 µs at the lower limit, 2000 µs at the upper one.
    pub const DEFAULT: Self =
        Self { at_min_us: DEFAULT_MIN_PULSE_US, at_max_us: DEFAULT_MAX_PULSE_US };

    /// A range with `at_min_us` at the lower angle limit and `at_max_us` at the upper
    /// one, or `None` when either exceeds the period.
    pub const fn new(at_min_us: u16, at_max_us: u16) -> Option<Self> {
        if at_min_us <= SERVO_PERIOD_US && at_max_us <= SERVO_PERIOD_US {
            Some(Self { at_min_us, at_max_us })
        } else {
            None
        }
    }

    /// Pulse at the lower angle limit, µs.
    pub const fn at_min_us(&self) -> u16 {
        self.at_min_us
    }

    /// Pulse at the upper angle limit, µs.
    pub const fn at_max_us(&self) -> u16 {
        self.at_max_us
    }

    /// The pulse for `angle` in `[lo, hi]` (radians), rounded to 1 µs; outside or
    /// non-finite input maps to the nearer end or the middle of the range.
    pub fn pulse_us(&self, angle: f32, lo: f32, hi: f32) -> u16 {
        let t = (angle - lo) / (hi - lo);
        let t = if t.is_nan() { 0.5 } else { t.clamp(0.0, 1.0) };
        let (a, b) = (f32::from(self.at_min_us), f32::from(self.at_max_us));
        libm::roundf(a + t * (b - a)) as u16
    }
}

impl Default for PulseRange {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Pulse ranges of both servos of a tile.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PulseConfig {
    /// The θ (elevation) servo.
    pub theta: PulseRange,
    /// The φ (azimuth) servo.
    pub phi: PulseRange,
}

/// Pulse widths of one tile's two servos, µs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PulseWidths {
    /// θ servo, µs.
    pub theta_us: u16,
    /// φ servo, µs.
    pub phi_us: u16,
}

impl PulseConfig {
    /// Pulses for `angles` of a tile with `limits`.
    pub fn pulses(&self, angles: TileAngles, limits: &ServoLimits) -> PulseWidths {
        PulseWidths {
            theta_us: self.theta.pulse_us(angles.theta, limits.theta_min, limits.theta_max),
            phi_us: self.phi.pulse_us(angles.phi, limits.phi_min, limits.phi_max),
        }
    }
}

/// One tile's command: angles (radians) and pulse widths (µs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoCommand {
    /// θ, φ in radians, inside the tile's servo limits.
    pub angles: TileAngles,
    /// The matching pulse widths.
    pub pulses: PulseWidths,
}

/// Everything one tick commands: the angles of every tile (global tile order), the
/// focal points and the allocation behind them. Pulse widths are derived on read.
#[derive(Clone, Debug, PartialEq)]
pub struct ServoFrame {
    pub(crate) angles: [TileAngles; MAX_TILES],
    pub(crate) tiles: usize,
    /// (end of the array's global tile range, its limits), arrays in order.
    pub(crate) arrays: heapless::Vec<(usize, ServoLimits), MAX_ARRAYS>,
    pub(crate) focal_points: [Vec3; MAX_SEGMENTS],
    pub(crate) allocation: [u8; MAX_SEGMENTS],
    pub(crate) segments: usize,
    pub(crate) pulse_config: PulseConfig,
}

impl ServoFrame {
    /// Every tile of `scenario` at rest (θ = 90°, φ = φ0), default pulse ranges, no focal
    /// point or allocation: the frame a commander without a controller fills with
    /// [`ServoFrame::set_angles`].
    pub fn new(scenario: &Scenario) -> Self {
        let mut frame = Self::empty();
        let mut tile_end = 0;
        for a in 0..scenario.arrays.len() {
            tile_end += scenario.array_geometry(a).map_or(0, |g| g.tile_count());
            if let Some(limits) = scenario.servo_limits(a) {
                let _ = frame.arrays.push((tile_end, limits));
            }
        }
        frame.tiles = scenario.tile_count().min(MAX_TILES);
        for i in 0..frame.tiles {
            if let (Some(limits), Some(a)) = (frame.limits(i), frame.angles.get_mut(i)) {
                *a = limits.rest();
            }
        }
        frame
    }

    /// Commands `angles[i]` on tile i, clamped into its servo limits
    /// ([`ServoLimits::clamp`]); tiles past the end of `angles` keep theirs.
    pub fn set_angles(&mut self, angles: &[TileAngles]) {
        for (i, a) in angles.iter().enumerate().take(self.tiles) {
            if let (Some(limits), Some(out)) = (self.limits(i), self.angles.get_mut(i)) {
                *out = limits.clamp(*a);
            }
        }
    }

    /// An empty frame (no tiles).
    pub(crate) const fn empty() -> Self {
        Self {
            angles: [TileAngles::new(0.0, 0.0); MAX_TILES],
            tiles: 0,
            arrays: heapless::Vec::new(),
            focal_points: [Vec3::new(0.0, 0.0, 0.0); MAX_SEGMENTS],
            allocation: [0; MAX_SEGMENTS],
            segments: 0,
            pulse_config: PulseConfig { theta: PulseRange::DEFAULT, phi: PulseRange::DEFAULT },
        }
    }

    /// Number of tiles.
    pub fn len(&self) -> usize {
        self.tiles
    }

    /// True when the frame commands no tile (only after booting an invalid scenario).
    pub fn is_empty(&self) -> bool {
        self.tiles == 0
    }

    /// The angles of every tile, global tile order, radians.
    pub fn angles(&self) -> &[TileAngles] {
        self.angles.get(..self.tiles).unwrap_or_default()
    }

    /// Servo limits of tile `i`.
    pub fn limits(&self, i: usize) -> Option<ServoLimits> {
        (i < self.tiles).then_some(())?;
        self.arrays.iter().find(|(end, _)| i < *end).map(|(_, l)| *l)
    }

    /// Angles and pulse widths of tile `i`, or `None` past the last tile.
    pub fn command(&self, i: usize) -> Option<ServoCommand> {
        let angles = *self.angles().get(i)?;
        let limits = self.limits(i)?;
        Some(ServoCommand { angles, pulses: self.pulse_config.pulses(angles, &limits) })
    }

    /// Every tile's command in global tile order.
    pub fn commands(&self) -> impl Iterator<Item = ServoCommand> + '_ {
        (0..self.tiles).filter_map(|i| self.command(i))
    }

    /// The focal point of every segment, metres, each inside its feasible box.
    pub fn focal_points(&self) -> &[Vec3] {
        self.focal_points.get(..self.segments).unwrap_or_default()
    }

    /// The allocation in force: `allocation()[l]` is the user segment l serves.
    pub fn allocation(&self) -> &[u8] {
        self.allocation.get(..self.segments).unwrap_or_default()
    }

    /// The pulse ranges used for [`ServoFrame::command`].
    pub fn pulse_config(&self) -> PulseConfig {
        self.pulse_config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pulses_map_the_limits_onto_the_range() {
        let r = PulseRange::DEFAULT;
        assert_eq!(r.pulse_us(0.0, 0.0, 1.0), 1000);
        assert_eq!(r.pulse_us(1.0, 0.0, 1.0), 2000);
        assert_eq!(r.pulse_us(0.25, 0.0, 1.0), 1250);
        assert_eq!(r.pulse_us(f32::NAN, 0.0, 1.0), 1500);
        assert_eq!(r.pulse_us(9.0, 0.0, 1.0), 2000);
        let reversed = PulseRange::new(2100, 900).unwrap();
        assert_eq!(reversed.pulse_us(0.0, 0.0, 1.0), 2100);
        assert_eq!(reversed.pulse_us(1.0, 0.0, 1.0), 900);
        assert!(PulseRange::new(500, 20_001).is_none());
        // A degenerate range (lo == hi) gives the middle, never NaN.
        assert_eq!(r.pulse_us(1.0, 1.0, 1.0), 1500);
    }
}
