//! Servo dynamics: each servo is an embedded-hal PWM channel ([`PwmChannel`]) that the
//! controller's frame is written to (`tessera_controller::pwm::write_frame`, as on the
//! board); it decodes the pulse it received (1 µs resolution, so the angle is quantized
//! as on real hardware) and moves towards it at a limited slew rate; tiles can be stuck
//! or dead.

use core::convert::Infallible;

use tessera_controller::pwm::{ErrorType, SetDutyCycle, TileServos, write_frame};
use tessera_controller::servo::{
    PulseConfig, PulseRange, PulseWidths, SERVO_PERIOD_US, ServoFrame,
};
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

/// One simulated 50 Hz PWM channel with 1 µs resolution (its full duty is the
/// [`SERVO_PERIOD_US`] period): it holds the duty last written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PwmChannel {
    duty: u16,
}

impl PwmChannel {
    /// The pulse width the channel outputs, µs.
    pub fn pulse_us(&self) -> u16 {
        self.duty
    }
}

impl ErrorType for PwmChannel {
    type Error = Infallible;
}

impl SetDutyCycle for PwmChannel {
    fn max_duty_cycle(&self) -> u16 {
        SERVO_PERIOD_US
    }

    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Infallible> {
        self.duty = duty.min(SERVO_PERIOD_US);
        Ok(())
    }
}

/// How one servo's output shaft differs from its command (the room as built).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ServoError {
    /// Zero offset: added to the shaft's angle, radians.
    pub offset_rad: f32,
    /// Gain error: the shaft turns (1 + gain_error) times the commanded angle from the
    /// centre of its range, a fraction.
    pub gain_error: f32,
    /// Backlash: the dead band the horn travels through on reversal, radians (the shaft
    /// lags the gear train by up to half of it either way).
    pub backlash_rad: f32,
}

impl ServoError {
    /// The shaft's new lagging position for a gear train at `gear` (radians): it stays
    /// where it was while within half the dead band, else it is dragged along.
    fn drag(&self, shaft: f32, gear: f32) -> f32 {
        let half = 0.5 * self.backlash_rad.max(0.0);
        shaft.clamp(gear - half, gear + half)
    }

    /// The tile's real angle for a shaft at `shaft` on a servo whose range is centred on
    /// `centre` (radians).
    fn output(&self, shaft: f32, centre: f32) -> f32 {
        centre + (1.0 + self.gain_error) * (shaft - centre) + self.offset_rad
    }
}

/// The errors of one tile's two servos.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TileServoErrors {
    /// The θ (elevation) servo.
    pub theta: ServoError,
    /// The φ (azimuth) servo.
    pub phi: ServoError,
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
    /// Where each servo's gear train stands, in command coordinates (inside the limits).
    actual: Vec<TileAngles>,
    /// The room as built: each tile's servo errors, its shafts (lagging `actual` by the
    /// backlash) and the tile's real angles; `None` for ideal servos.
    as_built: Option<AsBuiltServos>,
    faults: Vec<Option<ServoFault>>,
    channels: Vec<TileServos<PwmChannel>>,
    targets: Vec<TileAngles>,
}

/// The as-built side of a [`ServoBank`].
#[derive(Clone, Debug, PartialEq)]
struct AsBuiltServos {
    errors: Vec<TileServoErrors>,
    shafts: Vec<TileAngles>,
    real: Vec<TileAngles>,
}

impl ServoBank {
    /// Servos starting at `start` (e.g. the rest angles), no faults, ideal.
    pub fn new(model: ServoModel, start: Vec<TileAngles>) -> Self {
        let faults = vec![None; start.len()];
        let channel = || TileServos { theta: PwmChannel::default(), phi: PwmChannel::default() };
        let channels = (0..start.len()).map(|_| channel()).collect();
        Self { model, targets: start.clone(), actual: start, as_built: None, faults, channels }
    }

    /// The same servos with each tile's errors `errors` (one per tile; the room as
    /// built). The shafts start on their gear trains; `limits` centres the gain error.
    pub fn with_errors(mut self, errors: Vec<TileServoErrors>, limits: &[ServoLimits]) -> Self {
        let shafts = self.actual.clone();
        let mut as_built = AsBuiltServos { errors, real: shafts.clone(), shafts };
        as_built.follow(&self.actual, limits);
        self.as_built = Some(as_built);
        self
    }

    /// One tick of the servos: `frame` is written to their PWM channels
    /// (`tessera_controller::pwm::write_frame`), each tile turns toward the angles its
    /// channels' pulses decode to under the frame's pulse ranges for `dt_s` seconds
    /// ([`ServoBank::advance`]). Tiles the frame does not command keep their target.
    pub fn drive(&mut self, frame: &ServoFrame, limits: &[ServoLimits], dt_s: f32) {
        let Ok(written) = write_frame(frame, &mut self.channels);
        let config = frame.pulse_config();
        for (i, (target, lim)) in self.targets.iter_mut().zip(limits).enumerate().take(written) {
            if let Some(pulses) = self
                .channels
                .get(i)
                .map(|c| PulseWidths { theta_us: c.theta.pulse_us(), phi_us: c.phi.pulse_us() })
            {
                *target = decode_pulses(&config, pulses, lim);
            }
        }
        let targets = core::mem::take(&mut self.targets);
        self.advance(&targets, limits, dt_s);
        self.targets = targets;
    }

    /// Sets (or clears) the fault of tile `tile`; out-of-range tiles are ignored.
    pub fn set_fault(&mut self, tile: usize, fault: Option<ServoFault>) {
        if let Some(f) = self.faults.get_mut(tile) {
            *f = fault;
        }
    }

    /// The pulses tile `tile`'s channels output now, µs.
    pub fn received(&self, tile: usize) -> Option<PulseWidths> {
        let c = self.channels.get(tile)?;
        Some(PulseWidths { theta_us: c.theta.pulse_us(), phi_us: c.phi.pulse_us() })
    }

    /// Where each tile's servos stand in command coordinates (inside the limits): what
    /// the device's commands moved them to.
    pub fn actual(&self) -> &[TileAngles] {
        &self.actual
    }

    /// The tiles' real angles: [`ServoBank::actual`] through each servo's backlash, gain
    /// and zero offset (the same angles for ideal servos). The tracer scores these.
    pub fn real(&self) -> &[TileAngles] {
        self.as_built.as_ref().map_or(&self.actual, |a| &a.real)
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
        if let Some(a) = &mut self.as_built {
            a.follow(&self.actual, limits);
        }
    }
}

impl AsBuiltServos {
    /// Drags every shaft after its gear train at `gears` and forms the real angles.
    fn follow(&mut self, gears: &[TileAngles], limits: &[ServoLimits]) {
        let tiles = self.errors.iter().zip(&mut self.shafts).zip(&mut self.real);
        for (((e, shaft), real), (gear, lim)) in tiles.zip(gears.iter().zip(limits)) {
            shaft.theta = e.theta.drag(shaft.theta, gear.theta);
            shaft.phi = e.phi.drag(shaft.phi, gear.phi);
            let centre_theta = 0.5 * (lim.theta_min + lim.theta_max);
            let centre_phi = 0.5 * (lim.phi_min + lim.phi_max);
            *real = TileAngles::new(
                e.theta.output(shaft.theta, centre_theta),
                e.phi.output(shaft.phi, centre_phi),
            );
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
    fn the_servos_turn_to_what_the_controllers_pulses_say() {
        use tessera_controller::{Controller, Fix};
        use tessera_shared::{Preset, Scenario, Vec3};
        // A board with reversed and widened pulse ranges: the servos must decode the
        // pulses the controller wrote under the controller's own ranges.
        let s = Scenario::preset(Preset::Conference2Ue);
        let (mut c, _) = Controller::boot(&[], &s, None);
        let theta = PulseRange::new(2100, 900).unwrap();
        let phi = PulseRange::new(600, 2400).unwrap();
        c.set_pulse_config(PulseConfig { theta, phi });
        let frame = c.step(0, &Fix::from_positions(&[Vec3::new(1.0, 1.0, 1.5)])).clone();
        let limits: Vec<ServoLimits> = (0..frame.len()).map(|i| frame.limits(i).unwrap()).collect();
        let rest: Vec<TileAngles> = limits.iter().map(|l| l.rest()).collect();
        let mut bank = ServoBank::new(ServoModel { max_slew_deg_per_s: 1e9 }, rest);
        bank.drive(&frame, &limits, 0.1);
        for (i, lim) in limits.iter().enumerate() {
            let cmd = frame.command(i).unwrap();
            assert_eq!(bank.received(i), Some(cmd.pulses), "tile {i}");
            let got = bank.actual()[i];
            let us = |span: f32, range: PulseRange| {
                span / f32::from(range.at_min_us().abs_diff(range.at_max_us()))
            };
            let (dt, dp) =
                (us(lim.theta_max - lim.theta_min, theta), us(lim.phi_max - lim.phi_min, phi));
            assert!((got.theta - cmd.angles.theta).abs() <= 0.5 * dt + 1e-6, "tile {i}");
            assert!((got.phi - cmd.angles.phi).abs() <= 0.5 * dp + 1e-6, "tile {i}");
        }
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
