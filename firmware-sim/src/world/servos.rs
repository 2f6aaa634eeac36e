//! Servo dynamics: each servo decodes its PWM pulse (1 µs resolution, so the angle is
//! quantized as on real hardware) and moves towards it at a limited slew rate; tiles can
//! be stuck or dead.

use tessera_controller::servo::{PulseConfig, PulseRange, PulseWidths};
use tessera_shared::{ServoLimits, TileAngles};

/// How a standard hobby servo moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoModel {
    /// Largest angular speed, degrees per second (0.1 s / 60° is 600 °/s).
    pub max_slew_deg_per_s: f32,
}

impl Default for ServoModel {
    fn default() -> Self {
        Self { max_slew_deg_per_s: 600.0 }
    }
}

/// The angle a servo turns to for pulse `us` on `range`, which maps `[lo, hi]`
/// (radians) linearly onto its µs span; pulses outside the span go to the end stop.
pub fn decode_pulse(range: PulseRange, us: u16, lo: f32, hi: f32) -> f32 {
    let (a, b) = (f32::from(range.at_min_us()), f32::from(range.at_max_us()));
    let t = if a == b { 0.5 } else { ((f32::from(us) - a) / (b - a)).clamp(0.0, 1.0) };
    lo + t * (hi - lo)
}

/// The angles a tile's servos turn to for `pulses`.
pub fn decode_pulses(
    config: &PulseConfig,
    pulses: PulseWidths,
    limits: &ServoLimits,
) -> TileAngles {
    TileAngles::new(
        decode_pulse(config.theta, pulses.theta_us, limits.theta_min, limits.theta_max),
        decode_pulse(config.phi, pulses.phi_us, limits.phi_min, limits.phi_max),
    )
}

/// A fault of one tile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ServoFault {
    /// Both servos are stuck where they are.
    Stuck,
    /// The tile is gone (reflects nothing); its servos no longer matter.
    Dead,
}

/// Every tile's actual servo state.
#[derive(Clone, Debug, PartialEq)]
pub struct ServoBank {
    model: ServoModel,
    actual: Vec<TileAngles>,
    faults: Vec<Option<ServoFault>>,
}

impl ServoBank {
    /// Servos starting at `start` (e.g. the rest angles), no faults.
    pub fn new(model: ServoModel, start: Vec<TileAngles>) -> Self {
        let faults = vec![None; start.len()];
        Self { model, actual: start, faults }
    }

    /// Sets (or clears) the fault of tile `tile`; out-of-range tiles are ignored.
    pub fn set_fault(&mut self, tile: usize, fault: Option<ServoFault>) {
        if let Some(f) = self.faults.get_mut(tile) {
            *f = fault;
        }
    }

    /// The tiles' actual angles.
    pub fn actual(&self) -> &[TileAngles] {
        &self.actual
    }

    /// Whether tile `tile` reflects (false for dead tiles).
    pub fn is_alive(&self, tile: usize) -> bool {
        self.faults.get(tile).is_some_and(|f| *f != Some(ServoFault::Dead))
    }

    /// Moves every healthy tile towards its target (the decoded pulse) for `dt_s`
    /// seconds: each axis by at most the slew limit, the result clamped to that tile's
    /// `limits` (the mechanical end stops).
    pub fn advance(&mut self, targets: &[TileAngles], limits: &[ServoLimits], dt_s: f32) {
        let max_step = (self.model.max_slew_deg_per_s * dt_s).to_radians().max(0.0);
        for (i, actual) in self.actual.iter_mut().enumerate() {
            let (Some(cmd), Some(lim)) = (targets.get(i), limits.get(i)) else { continue };
            if self.faults[i].is_some() {
                continue;
            }
            let follow = |from: f32, to: f32| from + (to - from).clamp(-max_step, max_step);
            *actual = lim.clamp(TileAngles::new(
                follow(actual.theta, cmd.theta),
                follow(actual.phi, cmd.phi),
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> ServoLimits {
        ServoLimits::symmetric(0.0, 29.9f32.to_radians())
    }

    #[test]
    fn slew_limits_each_tick() {
        let rest = TileAngles::from_degrees(90.0, 0.0);
        let mut bank = ServoBank::new(ServoModel::default(), vec![rest]);
        let cmd = [TileAngles::from_degrees(115.0, -20.0)];
        bank.advance(&cmd, &[limits()], 0.02); // 12° per 20 ms
        let (t, p) = bank.actual()[0].to_degrees();
        assert!((t - 102.0).abs() < 1e-3 && (p + 12.0).abs() < 1e-3, "{t} {p}");
        for _ in 0..5 {
            bank.advance(&cmd, &[limits()], 0.02);
        }
        let (t, p) = bank.actual()[0].to_degrees();
        assert!((t - 115.0).abs() < 1e-3 && (p + 20.0).abs() < 1e-3, "{t} {p}");
    }

    #[test]
    fn pulses_quantize_to_one_microsecond_and_round_trip() {
        let l = limits();
        let config = PulseConfig::default();
        let step = (l.theta_max - l.theta_min) / 1000.0; // 1 µs of a 1000 µs span
        for deg in [60.1f32, 75.3, 90.0, 104.97, 119.9] {
            let a = TileAngles::from_degrees(deg, 3.21);
            let back = decode_pulses(&config, config.pulses(a, &l), &l);
            assert!((back.theta - a.theta).abs() <= 0.5 * step + 1e-6, "{deg}");
            assert!(l.contains(back));
        }
        // A pulse beyond the span drives the servo to its end stop.
        assert_eq!(decode_pulse(PulseRange::DEFAULT, 2500, -1.0, 1.0), 1.0);
    }

    #[test]
    fn faults_freeze_or_kill_a_tile_and_limits_always_hold() {
        let rest = TileAngles::from_degrees(90.0, 0.0);
        let mut bank = ServoBank::new(ServoModel::default(), vec![rest; 3]);
        bank.set_fault(0, Some(ServoFault::Stuck));
        bank.set_fault(1, Some(ServoFault::Dead));
        bank.set_fault(9, Some(ServoFault::Dead));
        let cmd = [TileAngles::from_degrees(170.0, 80.0); 3];
        for _ in 0..10 {
            bank.advance(&cmd, &[limits(); 3], 0.1);
        }
        assert_eq!(bank.actual()[0], rest);
        assert!(!bank.is_alive(1) && bank.is_alive(0) && bank.is_alive(2) && !bank.is_alive(9));
        assert!(limits().contains(bank.actual()[2]));
        assert!((bank.actual()[2].theta - limits().theta_max).abs() < 1e-6);
    }
}
