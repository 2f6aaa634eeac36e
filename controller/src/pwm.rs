//! Writing frames to PWM channels through embedded-hal 1.0 [`SetDutyCycle`] (feature
//! `embedded-hal`). Thin by design: the board's HAL sets the 50 Hz period
//! ([`SERVO_PERIOD_US`]); this module only converts pulse widths into duty fractions.

pub use embedded_hal::pwm::{ErrorType, SetDutyCycle};

use crate::servo::{SERVO_PERIOD_US, ServoFrame};

/// The two PWM channels of one tile.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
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

#[cfg(test)]
mod tests {
    use core::convert::Infallible;

    use embedded_hal::pwm::ErrorType;
    use tessera_shared::{Preset, Scenario, Vec3};

    use super::*;
    use crate::{Controller, Fix};

    /// A PWM channel that records its duty, as a board HAL's would be programmed.
    #[derive(Debug, Default)]
    struct Channel {
        duty: u16,
    }

    const MAX_DUTY: u16 = 50_000;

    impl ErrorType for Channel {
        type Error = Infallible;
    }

    impl SetDutyCycle for Channel {
        fn max_duty_cycle(&self) -> u16 {
            MAX_DUTY
        }

        fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Infallible> {
            self.duty = duty;
            Ok(())
        }
    }

    #[test]
    fn frames_become_duty_fractions_of_the_servo_period() {
        let s = Scenario::preset(Preset::Conference2Ue);
        let (mut c, _) = Controller::boot(&[], &s, None);
        let frame = c.step(0, &Fix::from_positions(&[Vec3::new(1.0, 1.0, 1.5)]));
        let mut servos: std::vec::Vec<TileServos<Channel>> = (0..130)
            .map(|_| TileServos { theta: Channel::default(), phi: Channel::default() })
            .collect();
        assert_eq!(write_frame(frame, &mut servos), Ok(126));
        for (i, servo) in servos.iter().enumerate().take(126) {
            let p = frame.command(i).unwrap().pulses;
            let duty = |us: u16| (u32::from(us) * u32::from(MAX_DUTY) / 20_000) as u16;
            assert_eq!((servo.theta.duty, servo.phi.duty), (duty(p.theta_us), duty(p.phi_us)));
        }
        assert_eq!(servos[126].theta.duty, 0, "channels past the last tile are untouched");
        let mut one = Channel::default();
        set_pulse_us(&mut one, u16::MAX).unwrap();
        assert_eq!(one.duty, MAX_DUTY);
    }
}
