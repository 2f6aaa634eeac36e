//! The trainer's own deployed behaviour: a `firmware_sim` [`Commander`] that runs the
//! burn networks deterministically, step for step what the controller does with an image
//! of them (`docs/NETWORKS.md` "Device step": hold fixes, allocate every T ticks by the
//! device's decision rule, move the focal points by `tessera_shared::steering` with
//! `tanh(μ)·δmax`, aim every tile). `eval` runs it in the evaluation protocol; the parity
//! test checks the controller reproduces it.
//! [`CentralCommander`] runs the `no-allocator` baseline's single central actor the same
//! way (it has no device image).

use burn::prelude::*;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use tessera_firmware_sim::control_loop::{Command, Commander, TickContext};
use tessera_shared::compat::CompatMatrix;
use tessera_shared::obs::ENTITY_FEATURES;
use tessera_shared::scenario::{Scenario, Segment};

use crate::algos::allocator_q::{device_candidates, entity_tensor, greedy};
use crate::algos::central_ppo::CentralArgs;
use crate::env::{AllocationRequest, DeviceState, segments, write_state};
use crate::nets::actor::Actor;
use crate::nets::allocator::Allocator;
use crate::nets::tensor_to_vec;

/// Who allocates in a [`TrainedCommander`].
pub enum Allocation {
    /// The learned allocator with the image's compatibility prior (`Some(α)`; `None`:
    /// no prior).
    Learned {
        /// The network (inference copy).
        net: Box<Allocator>,
        /// α of the decision's prior, when the prior is on.
        prior: Option<f32>,
    },
    /// Uniform random allocations (the `random` method), seeded.
    Random(Box<StdRng>),
    /// The heuristic's compatibility-greedy allocation (for `eval --decompose`).
    Greedy,
}

/// How a [`TrainedCommander`] moves the focal points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LowLevel {
    /// The learned actors: `tanh(μ)·δmax` after the geometric move
    /// (`tessera_shared::steering`).
    Learned,
    /// The heuristic's: every focal point on its user's held position, clipped to its box
    /// (for `eval --decompose`).
    OnUser,
}

/// Runs trained networks like the device does.
pub struct TrainedCommander {
    name: String,
    scenario: Scenario,
    segments: Vec<Segment>,
    actors: Vec<Actor>,
    allocation: Allocation,
    low_level: LowLevel,
    state: DeviceState,
    device: Device,
}

impl TrainedCommander {
    /// `actors` (one per segment) and `allocation` on the inference `device`, moving the
    /// focal points with tracking step `tracking_step_m` (the image's g).
    pub fn new(
        name: &str,
        scenario: &Scenario,
        actors: Vec<Actor>,
        allocation: Allocation,
        tracking_step_m: f32,
        device: &Device,
    ) -> Self {
        let focal_init = DeviceState::device_focal_init(scenario);
        Self {
            name: name.into(),
            segments: segments(scenario),
            state: DeviceState::new(scenario, focal_init, tracking_step_m),
            scenario: scenario.clone(),
            actors,
            allocation,
            low_level: LowLevel::Learned,
            device: device.clone(),
        }
    }

    /// The same commander with the allocation and/or the low level swapped for the
    /// heuristic's, renamed `name` (the two halves of the gap to `heuristic`).
    pub fn hybrid(mut self, name: &str, greedy_allocation: bool, low_level: LowLevel) -> Self {
        self.name = name.into();
        if greedy_allocation {
            self.allocation = Allocation::Greedy;
        }
        self.low_level = low_level;
        self
    }

    /// The same commander deciding with the prior weight `alpha` instead of the image's
    /// (a learned allocator only; others are returned unchanged), renamed `name`.
    pub fn with_alpha(mut self, name: &str, alpha: f32) -> Self {
        self.name = name.into();
        if let Allocation::Learned { prior, .. } = &mut self.allocation {
            *prior = Some(alpha);
        }
        self
    }

    /// A random-allocation commander's RNG for `seed`.
    pub fn random_allocation(seed: u64) -> Allocation {
        Allocation::Random(Box::new(StdRng::seed_from_u64(seed)))
    }

    fn allocate(&mut self, compat: CompatMatrix) {
        let (k, l) = (self.scenario.user_count(), self.segments.len());
        self.state.allocation = match &mut self.allocation {
            Allocation::Random(rng) => (0..l).map(|_| rng.random_range(0..k) as u8).collect(),
            Allocation::Greedy => compat.greedy_allocation()[..l].to_vec(),
            Allocation::Learned { net, prior } => {
                let request = AllocationRequest {
                    state: self.state.global_state(&self.scenario, &self.segments),
                    compat,
                };
                let requests = [request];
                let heads = net.forward(entity_tensor(&requests, &self.device), k);
                let logits = tensor_to_vec(heads.proposal_logits.clone());
                let candidates = vec![device_candidates(&logits, k, l)];
                let mut b =
                    greedy(&heads, &candidates, &[&requests[0].compat], *prior, &self.device);
                b.remove(0)
            }
        };
    }
}

impl Commander for TrainedCommander {
    fn name(&self) -> &str {
        &self.name
    }

    fn command(&mut self, ctx: &TickContext<'_>, out: &mut Command) {
        self.state.hold_fixes(&self.scenario, ctx.fix);
        if self.state.take_allocation_due(&self.scenario, ctx.tick) {
            self.allocate(CompatMatrix::compute(
                &self.scenario,
                &self.state.users,
                &ctx.visibility,
            ));
        }
        for (l, actor) in self.actors.iter().enumerate() {
            if self.low_level == LowLevel::OnUser {
                let user = self.state.user_of(&self.segments, l);
                self.state.focal_points[l] = self.segments[l].focal_box.clamp_point(&user);
                continue;
            }
            let obs = self.state.observation(&self.scenario, &self.segments, l);
            let x =
                Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [1, obs.len()]), &self.device);
            let d = tensor_to_vec(actor.deterministic_action(x));
            self.state.move_focal_point(&self.segments, l, [d[0], d[1], d[2]]);
        }
        out.angles = ctx.world.rest_angles();
        self.state.aim(ctx.world, &mut out.angles);
        out.focal_points.clone_from(&self.state.focal_points);
        out.allocation.clone_from(&self.state.allocation);
        out.reflectors = true;
    }
}

/// Runs the `no-allocator` actor: every tick it holds the fixes like the device, reads the
/// global state (held fixes, centroids, focal points; the compatibility of the held fixes,
/// refreshed every T ticks as in training) through its [`CentralArgs`] frame and moves all
/// L focal points by `tanh(μ)·s`; no allocation is made.
pub struct CentralCommander {
    scenario: Scenario,
    segments: Vec<Segment>,
    actor: Actor,
    central: CentralArgs,
    state: DeviceState,
    compat: Option<CompatMatrix>,
    device: Device,
}

impl CentralCommander {
    /// The central `actor` (`central.input_dim → 3L`) on the inference `device`.
    pub fn new(scenario: &Scenario, actor: Actor, central: CentralArgs, device: &Device) -> Self {
        Self {
            segments: segments(scenario),
            state: DeviceState::new(scenario, DeviceState::device_focal_init(scenario), 0.0),
            scenario: scenario.clone(),
            actor,
            central,
            compat: None,
            device: device.clone(),
        }
    }
}

impl Commander for CentralCommander {
    fn name(&self) -> &str {
        "no-allocator"
    }

    fn command(&mut self, ctx: &TickContext<'_>, out: &mut Command) {
        self.state.hold_fixes(&self.scenario, ctx.fix);
        if self.state.take_allocation_due(&self.scenario, ctx.tick) {
            let users = &self.state.users;
            self.compat = Some(CompatMatrix::compute(&self.scenario, users, &ctx.visibility));
        }
        let compat = self.compat.as_ref().expect("computed on the first tick");
        let global = self.state.global_state(&self.scenario, &self.segments);
        let mut flat = vec![0.0; global.rows().len() * ENTITY_FEATURES];
        write_state(&global, &mut flat);
        let width = self.central.input_dim(&self.scenario);
        let mut input = vec![0.0; width];
        self.central.write_input(&self.scenario, &flat, compat, &mut input);
        let x = Tensor::<2>::from_data(TensorData::new(input, [1, width]), &self.device);
        let d = tensor_to_vec(self.actor.deterministic_action(x));
        for (l, delta) in d.chunks_exact(3).enumerate().take(self.segments.len()) {
            self.state.move_focal_point(&self.segments, l, [delta[0], delta[1], delta[2]]);
        }
        out.angles = ctx.world.rest_angles();
        self.state.aim(ctx.world, &mut out.angles);
        out.focal_points.clone_from(&self.state.focal_points);
        out.allocation.clear();
        out.reflectors = true;
    }
}
