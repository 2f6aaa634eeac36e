//! The methods `tessera-sim run` knows, by name.

use core::fmt;
use core::str::FromStr;

use tessera_controller::{BootOutcome, Controller};
use tessera_shared::Scenario;
use tessera_shared::image::VerifyingKey;

use super::commander::{Commander, DeviceCommander, RestCommander};
use super::oracle::OracleCommander;

/// A control method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The controller booted from a policy image (learned allocator + focal policies).
    Policy,
    /// The controller's fallback: compatibility-greedy allocation, focal point on user.
    Heuristic,
    /// The same rule limited to δmax per tick and axis (the focal move a learned policy
    /// with the paper's action may make): the fair reference for `policy` at g = 0.
    HeuristicStep,
    /// Full-knowledge search with the tracer (upper bound).
    Oracle,
    /// The heuristic's aim (focal points on the held positions) with the allocation the
    /// tracer finds best at the true positions: what a better allocation alone can add.
    OracleAllocation,
    /// The same aim with the allocation the tracer scores best as if the users stood at
    /// their held positions: the search a device with the tracer on board could run.
    ModelAllocation,
    /// Tiles at rest angles.
    Static,
    /// No reflectors (the NLOS floor).
    None,
}

impl Method {
    /// Every method, in report order.
    pub const ALL: [Method; 8] = [
        Method::Policy,
        Method::Heuristic,
        Method::HeuristicStep,
        Method::Oracle,
        Method::OracleAllocation,
        Method::ModelAllocation,
        Method::Static,
        Method::None,
    ];

    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Policy => "policy",
            Method::Heuristic => "heuristic",
            Method::HeuristicStep => "heuristic-step",
            Method::Oracle => "oracle",
            Method::OracleAllocation => "oracle-allocation",
            Method::ModelAllocation => "model-allocation",
            Method::Static => "static",
            Method::None => "none",
        }
    }

    /// What the method is, in a few words (tables for readers).
    pub fn description(self) -> &'static str {
        match self {
            Method::Policy => "learned allocator + focal-point policies",
            Method::Heuristic => "compatibility-greedy, focal point on user",
            Method::HeuristicStep => "heuristic, focal point moving ≤ δmax per tick",
            Method::Oracle => "full-knowledge search with the tracer",
            Method::OracleAllocation => "tracer-best allocation, focal point on held position",
            Method::ModelAllocation => "allocation best at the held positions, aimed there",
            Method::Static => "tiles at rest",
            Method::None => "no reflector",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL.into_iter().find(|m| m.name() == s).ok_or_else(|| {
            format!(
                "unknown method `{s}` (expected one of: policy, heuristic, heuristic-step, \
                 oracle, oracle-allocation, model-allocation, static, none)"
            )
        })
    }
}

/// The commander for `method`, and for `policy` the controller's boot outcome.
/// `image` is the booted slot's bytes (`policy` only); without one the controller
/// boots into its fallback, which is exactly the `heuristic` method.
pub fn commander_for<'a>(
    method: Method,
    scenario: &'a Scenario,
    image: Option<&'static [u8]>,
    key: Option<&VerifyingKey>,
) -> (Box<dyn Commander + 'a>, Option<BootOutcome>) {
    match method {
        Method::Policy | Method::Heuristic | Method::HeuristicStep => {
            let bytes = if method == Method::Policy { image.unwrap_or(&[]) } else { &[] };
            let (mut controller, outcome) = Controller::boot(bytes, scenario, key);
            if method == Method::HeuristicStep {
                controller.set_fallback_step(Some(scenario.control.max_focal_step_m));
            }
            let report = (method == Method::Policy).then_some(outcome);
            (Box::new(DeviceCommander::new(method.name(), controller)), report)
        }
        Method::Oracle => (Box::new(OracleCommander::new()), None),
        Method::OracleAllocation => {
            (Box::new(OracleCommander::allocation_at_truth(scenario)), None)
        }
        Method::ModelAllocation => (Box::new(OracleCommander::allocation_at_held(scenario)), None),
        Method::Static => (Box::new(RestCommander::STATIC), None),
        Method::None => (Box::new(RestCommander::NONE), None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_is_a_clear_error() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>(), Ok(m));
        }
        let e = "greedy".parse::<Method>().unwrap_err();
        assert!(e.contains("greedy") && e.contains("heuristic"), "{e}");
    }
}
