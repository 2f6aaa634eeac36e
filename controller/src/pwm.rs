//! Writing frames to PWM channels through embedded-hal 1.0 [`SetDutyCycle`] (feature
//! `embedded-hal`). Thin by design: the board's HAL sets the 50 Hz period
//! ([`SERVO_PERIOD_US`]); this module only converts pulse widths into duty fractions.

pub use embedded_hal::pwm::SetDutyCycle;

use crate::servo::{SERVO_PERIOD_US, ServoFrame};

/// The two PWM channels of one tile.
#[derive(Debug)]
pub struct TileServos<P> {
    /// The θ (elevation) servo's channel.
    pub theta: P,
    /// The φ (azimuth) servo's channel.
    pub phi: P,
}

/// Sets `channel` to a pulse of `pulse_us` µs per [`SERVO_PERIOD_US`] period (pulses
/// longer than the period are cut to it), as `pulse_us / 20 000` of its maximum duty.
pub fn set_pulse_us<P: SetDutyCycle>(channel: &mut P, pulse_us: u16) -> Result<(), P::Error> {
    channel.set_duty_cycle_fraction(pulse_us.min(SERVO_PERIOD_US), SERVO_PERIOD_US)
}

/// Writes the frame's pulses to `servos` (tile `i` to `servos[i]`), stopping at the
/// shorter of the two; returns the number of tiles written, or the first channel error.
pub fn write_frame<P: SetDutyCycle>(
    frame: &ServoFrame,
    servos: &mut [TileServos<P>],
) -> Result<usize, P::Error> {
    let mut written = 0;
    for (cmd, servo) in frame.commands().zip(servos.iter_mut()) {
        set_pulse_us(&mut servo.theta, cmd.pulses.theta_us)?;
        set_pulse_us(&mut servo.phi, cmd.pulses.phi_us)?;
        written += 1;
    }
    Ok(written)
}
