//! The control loop: tick by tick, users move, localization produces fixes, a
//! [`Commander`] decides the tile angles, the PWM pulses drive slew-limited servos, and
//! the ray tracer scores the power the users get from the tiles' *real* angles (the
//! servos' positions through their as-built offset, gain and backlash).
//! Every tick checks the device invariants and counts violations (which must stay 0).
//!
//! The users, their fixes and the device's visibility come from the one world tick,
//! [`Room::advance`], that training steps too: every method run with the same seed sees
//! the same users on the same trajectories.

pub mod commander;
pub mod method;
pub mod oracle;

use anyhow::Context;
use tessera_controller::ServoFrame;
use tessera_shared::{ServoLimits, TileAngles, Vec3};

pub use commander::{Command, Commander, DeviceCommander, RestCommander, TickContext};
pub use method::{Method, commander_for};
pub use oracle::OracleCommander;

use crate::rt::{PowerReport, World};
use crate::world::{Localizer, Room, ServoBank, ServoFault, ServoModel, TileServoErrors};
/// Angle given to a dead tile: the tracer skips non-finite angles, so it reflects nothing.
const DEAD_TILE: TileAngles = TileAngles::new(f32::NAN, f32::NAN);

/// How one run is set up.
#[derive(Clone, Debug, PartialEq)]
pub struct RunConfig {
    /// Ticks to run.
    pub ticks: u32,
    /// Tick period, seconds (the servos' slew budget per tick).
    pub tick_s: f32,
    /// Seed of the users' placement/motion and of the localization error.
    pub seed: u64,
    /// Localization error σ per horizontal axis, metres.
    pub loc_sigma_m: f32,
    /// Probability that a user's fix is missing on a tick.
    pub dropout_probability: f32,
    /// Servo dynamics.
    pub servo: ServoModel,
    /// Faulty tiles (global index) and their fault.
    pub faults: Vec<(usize, ServoFault)>,
    /// The servos as built (one entry per tile: offset, gain, backlash); `None` for
    /// ideal servos.
    pub servo_errors: Option<Vec<TileServoErrors>>,
}

impl RunConfig {
    /// The evaluation protocol of `world`'s scenario: its evaluation length, 100 ms
    /// ticks, its localization σ, no dropouts, no faults.
    pub fn evaluation(world: &World, seed: u64) -> Self {
        let s = world.scenario();
        Self {
            ticks: u32::from(s.control.evaluation_ticks),
            tick_s: 0.1,
            seed,
            loc_sigma_m: s.localization.sigma_m,
            dropout_probability: 0.0,
            servo: ServoModel::default(),
            faults: Vec::new(),
            servo_errors: None,
        }
    }
}

/// What happened on one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct TickRecord {
    /// Tick number.
    pub tick: u32,
    /// True user positions, metres.
    pub users: Vec<Vec3>,
    /// Received power per user, dBm.
    pub rssi_dbm: Vec<f64>,
    /// The allocation in force (empty when the method has none).
    pub allocation: Vec<u8>,
    /// Focal points (empty when the method has none), metres.
    pub focal_points: Vec<Vec3>,
}

/// The invariant counters of a run; all must be 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Violations {
    /// (tick, tile) pairs whose commanded or actual angles were outside the limits,
    /// or whose command was missing.
    pub angle: u64,
    /// (tick, segment) pairs whose focal point was outside its feasible box.
    pub focal: u64,
}

/// A finished run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// Method name.
    pub method: String,
    /// One record per tick.
    pub ticks: Vec<TickRecord>,
    /// Invariant counters.
    pub violations: Violations,
    /// The tiles' actual angles after the last tick (dead tiles NaN), radians; `None`
    /// when the method has no reflectors.
    pub final_angles: Option<Vec<TileAngles>>,
}

impl RunResult {
    /// `rssi[tick][user]`, dBm.
    pub fn rssi_matrix(&self) -> Vec<Vec<f64>> {
        self.ticks.iter().map(|t| t.rssi_dbm.clone()).collect()
    }

    /// Mean and standard deviation over every (tick, user) sample, dBm.
    pub fn mean_std_dbm(&self) -> (f64, f64) {
        let all: Vec<f64> = self.ticks.iter().flat_map(|t| t.rssi_dbm.iter().copied()).collect();
        let n = all.len().max(1) as f64;
        let mean = all.iter().sum::<f64>() / n;
        let var = all.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        (mean, var.sqrt())
    }

    /// Fraction of ticks on which every user has at least one segment in the allocation
    /// (`None` for methods without one: `static`, `none`, `no-allocator`).
    pub fn all_users_served_fraction(&self) -> Option<f64> {
        let with_allocation: Vec<&TickRecord> =
            self.ticks.iter().filter(|t| !t.allocation.is_empty()).collect();
        if with_allocation.is_empty() {
            return None;
        }
        let served = with_allocation
            .iter()
            .filter(|t| {
                (0..t.users.len()).all(|k| t.allocation.iter().any(|&b| usize::from(b) == k))
            })
            .count();
        Some(served as f64 / with_allocation.len() as f64)
    }

    /// Mean RSSI of each user over the run, dBm.
    pub fn per_user_mean_dbm(&self) -> Vec<f64> {
        let users = self.ticks.first().map_or(0, |t| t.rssi_dbm.len());
        let n = self.ticks.len().max(1) as f64;
        (0..users).map(|k| self.ticks.iter().map(|t| t.rssi_dbm[k]).sum::<f64>() / n).collect()
    }
}

fn limits_per_tile(world: &World) -> Vec<ServoLimits> {
    world.tiles().iter().map(|t| t.limits).collect()
}

/// Runs `commander` in `world` for `config.ticks` ticks.
pub fn run(
    world: &World,
    commander: &mut dyn Commander,
    config: &RunConfig,
) -> anyhow::Result<RunResult> {
    let scenario = world.scenario();
    let limits = limits_per_tile(world);
    let localizer = Localizer::new(config.loc_sigma_m, config.dropout_probability);
    let mut room = Room::new(world, config.seed, localizer).context("initial user position")?;
    let mut servos = ServoBank::new(config.servo, world.rest_angles());
    if let Some(errors) = &config.servo_errors {
        servos = servos.with_errors(errors.clone(), &limits);
    }
    for &(tile, fault) in &config.faults {
        servos.set_fault(tile, Some(fault));
    }
    let mut command = Command {
        angles: Vec::new(),
        focal_points: Vec::new(),
        allocation: Vec::new(),
        reflectors: true,
        frame: None,
    };
    let mut angles_frame = ServoFrame::new(scenario);
    let mut effective = world.rest_angles();
    let mut report = PowerReport::default();
    let mut violations = Violations::default();
    let mut records = Vec::with_capacity(config.ticks as usize);
    for tick in 0..config.ticks {
        room.advance(world, tick).context("moved user position")?;
        let ctx = TickContext {
            tick,
            fix: room.fix(),
            visibility: room.visibility(world),
            truth: room.users(),
            links: room.links(),
            world,
        };
        commander.command(&ctx, &mut command);

        // Device invariants on what was commanded.
        for (i, lim) in limits.iter().enumerate() {
            let ok = command.angles.get(i).is_some_and(|a| lim.contains(*a));
            violations.angle += u64::from(!ok);
        }
        for (l, f) in command.focal_points.iter().enumerate() {
            let inside = scenario.segment(l).is_some_and(|s| s.focal_box.contains(f));
            violations.focal += u64::from(!inside);
        }
        // PWM out, servos in: the device's frame (or, for commanders without a
        // controller, a frame of their angles) is written to the servos' channels, and
        // they turn to what their pulses decode to.
        let frame = match &command.frame {
            Some(frame) => frame,
            None => {
                angles_frame.set_angles(&command.angles);
                &angles_frame
            }
        };
        servos.drive(frame, &limits, config.tick_s);
        let real = servos.real();
        for (i, (e, a)) in effective.iter_mut().zip(servos.actual()).enumerate() {
            violations.angle += u64::from(!limits[i].contains(*a));
            *e = if servos.is_alive(i) { real[i] } else { DEAD_TILE };
        }
        world.received_power(room.links(), &effective, &mut report)?;
        let rssi_dbm = (0..room.users().len())
            .map(|k| {
                if command.reflectors {
                    report.power_dbm[k]
                } else {
                    report.empty_room_power_dbm(k)
                }
            })
            .collect();
        records.push(TickRecord {
            tick,
            users: room.users().to_vec(),
            rssi_dbm,
            allocation: command.allocation.clone(),
            focal_points: command.focal_points.clone(),
        });
    }
    let final_angles = command.reflectors.then_some(effective);
    Ok(RunResult { method: commander.name().to_string(), ticks: records, violations, final_angles })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(users: usize, allocation: &[u8]) -> TickRecord {
        TickRecord {
            tick: 0,
            users: vec![Vec3::zeros(); users],
            rssi_dbm: vec![-70.0; users],
            allocation: allocation.to_vec(),
            focal_points: Vec::new(),
        }
    }

    #[test]
    fn served_fraction_counts_ticks_where_every_user_has_a_segment() {
        let run = |ticks| RunResult {
            method: "m".into(),
            ticks,
            violations: Violations::default(),
            final_angles: None,
        };
        let r = run(vec![tick(3, &[0, 1, 2, 2]), tick(3, &[0, 0, 1, 1]), tick(3, &[2, 1, 0, 0])]);
        assert_eq!(r.all_users_served_fraction(), Some(2.0 / 3.0));
        // Methods without an allocation have no such fraction.
        assert_eq!(run(vec![tick(2, &[]), tick(2, &[])]).all_users_served_fraction(), None);
    }
}
