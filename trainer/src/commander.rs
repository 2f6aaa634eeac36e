//! The trainer's own deployed behaviour: a `firmware_sim` [`Commander`] that runs the
//! controller's state machine ([`ControlState`], `docs/NETWORKS.md` "Device step") with
//! the burn networks answering deterministically where the image's kernels would (the
//! device's decision rule over the allocator's heads, `tanh(μ)·δmax` per segment). `eval` runs it in the evaluation protocol; the parity
//! test checks the controller reproduces it.
//! [`CentralCommander`] runs the `no-allocator` baseline's single central actor the same
//! way (it has no device image).

use burn::prelude::*;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use tessera_controller::{ControlState, Networks, ServoFrame, StateView};
use tessera_firmware_sim::control_loop::{Command, Commander, TickContext};
use tessera_shared::compat::CompatMatrix;
use tessera_shared::limits::MAX_SEGMENTS;
use tessera_shared::obs::ENTITY_FEATURES;
use tessera_shared::scenario::Scenario;

use crate::algos::allocator_q::{device_candidates, entity_tensor, greedy};
use crate::algos::central_ppo::{CentralArgs, UserOrder};
use crate::envs::reflector::{AllocationRequest, write_state};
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

/// Runs trained networks like the device does: the controller's own state machine
/// ([`ControlState`]) asking the burn networks for the learned outputs.
pub struct TrainedCommander {
    name: String,
    scenario: Scenario,
    state: ControlState,
    nets: TrainedNetworks,
}

/// The learned outputs of a [`TrainedCommander`].
struct TrainedNetworks {
    actors: Vec<Actor>,
    allocation: Allocation,
    low_level: LowLevel,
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
        Self {
            name: name.into(),
            state: ControlState::new(scenario, tracking_step_m),
            scenario: scenario.clone(),
            nets: TrainedNetworks {
                actors,
                allocation,
                low_level: LowLevel::Learned,
                device: device.clone(),
            },
        }
    }

    /// The same commander with the allocation and/or the low level swapped for the
    /// heuristic's, renamed `name` (the two halves of the gap to `heuristic`).
    pub fn hybrid(mut self, name: &str, greedy_allocation: bool, low_level: LowLevel) -> Self {
        self.name = name.into();
        if greedy_allocation {
            self.nets.allocation = Allocation::Greedy;
        }
        self.nets.low_level = low_level;
        self
    }

    /// The same commander deciding with the prior weight `alpha` instead of the image's
    /// (a learned allocator only; others are returned unchanged), renamed `name`.
    pub fn with_alpha(mut self, name: &str, alpha: f32) -> Self {
        self.name = name.into();
        if let Allocation::Learned { prior, .. } = &mut self.nets.allocation {
            *prior = Some(alpha);
        }
        self
    }

    /// A random-allocation commander's RNG for `seed`.
    pub fn random_allocation(seed: u64) -> Allocation {
        Allocation::Random(Box::new(StdRng::seed_from_u64(seed)))
    }
}

/// One allocation as the device stores it.
fn device_allocation(b: &[u8]) -> [u8; MAX_SEGMENTS] {
    let mut out = [0; MAX_SEGMENTS];
    for (o, k) in out.iter_mut().zip(b) {
        *o = *k;
    }
    out
}

impl Networks for TrainedNetworks {
    fn allocate(&mut self, view: &StateView<'_>) -> Option<[u8; MAX_SEGMENTS]> {
        let (k, l) = (view.users().len(), view.segment_count());
        match &mut self.allocation {
            Allocation::Random(rng) => {
                let b: Vec<u8> = (0..l).map(|_| rng.random_range(0..k) as u8).collect();
                Some(device_allocation(&b))
            }
            Allocation::Greedy => None,
            Allocation::Learned { net, prior } => {
                let request =
                    AllocationRequest { state: view.global_state(), compat: view.compat() };
                let requests = [request];
                let heads = net.forward(entity_tensor(&requests, &self.device), k);
                let logits = tensor_to_vec(heads.proposal_logits.clone());
                let candidates = vec![device_candidates(&logits, k, l)];
                let b = greedy(&heads, &candidates, &[&requests[0].compat], *prior, &self.device);
                Some(device_allocation(&b[0]))
            }
        }
    }

    fn focal_moves(&mut self, view: &StateView<'_>, moves: &mut [Option<[f32; 3]>]) {
        if self.low_level == LowLevel::OnUser {
            return;
        }
        for (l, (m, actor)) in moves.iter_mut().zip(&self.actors).enumerate() {
            let obs = view.observation(l);
            let x =
                Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [1, obs.len()]), &self.device);
            let d = tensor_to_vec(actor.deterministic_action(x));
            *m = Some([d[0], d[1], d[2]]);
        }
    }
}

/// Copies a device frame into a command.
fn command_from(frame: &ServoFrame, allocation: bool, out: &mut Command) {
    out.angles.clear();
    out.angles.extend_from_slice(frame.angles());
    out.focal_points.clear();
    out.focal_points.extend_from_slice(frame.focal_points());
    out.allocation.clear();
    if allocation {
        out.allocation.extend_from_slice(frame.allocation());
    }
    out.reflectors = true;
    out.frame = Some(frame.clone());
}

impl Commander for TrainedCommander {
    fn name(&self) -> &str {
        &self.name
    }

    fn command(&mut self, ctx: &TickContext<'_>, out: &mut Command) {
        self.state.set_visibility(ctx.visibility);
        let frame = self.state.step(&self.scenario, ctx.tick, ctx.fix, &mut self.nets);
        command_from(frame, true, out);
    }
}

/// Runs the `no-allocator` actor in the controller's state machine: every tick the device
/// holds the fixes; every T ticks (its allocation phase, which assigns nothing) the
/// compatibility of the held fixes is refreshed, as in training; the actor reads the
/// global state (held fixes, centroids, focal points) through its [`CentralArgs`] frame
/// and moves all L focal points by `tanh(μ)·s` (g = 0).
pub struct CentralCommander {
    scenario: Scenario,
    state: ControlState,
    nets: CentralNetworks,
}

/// The central actor as the device's networks.
struct CentralNetworks {
    actor: Actor,
    central: CentralArgs,
    compat: Option<CompatMatrix>,
    /// The users by position, kept from tick to tick over the whole run.
    order: UserOrder,
    device: Device,
}

impl CentralCommander {
    /// The central `actor` (`central.input_dim → 3L`) on the inference `device`.
    pub fn new(scenario: &Scenario, actor: Actor, central: CentralArgs, device: &Device) -> Self {
        Self {
            state: ControlState::new(scenario, 0.0),
            scenario: scenario.clone(),
            nets: CentralNetworks {
                actor,
                central,
                compat: None,
                order: UserOrder::default(),
                device: device.clone(),
            },
        }
    }
}

impl Networks for CentralNetworks {
    fn allocate(&mut self, view: &StateView<'_>) -> Option<[u8; MAX_SEGMENTS]> {
        self.compat = Some(view.compat());
        Some([0; MAX_SEGMENTS])
    }

    fn focal_moves(&mut self, view: &StateView<'_>, moves: &mut [Option<[f32; 3]>]) {
        let Some(compat) = &self.compat else { return };
        let s = view.scenario();
        let global = view.global_state();
        let mut flat = vec![0.0; global.rows().len() * ENTITY_FEATURES];
        write_state(&global, &mut flat);
        let width = self.central.input_dim(s);
        let mut input = vec![0.0; width];
        self.central.update_order(s, &flat, &mut self.order);
        self.central.write_input(s, &flat, compat, &self.order, &mut input);
        let x = Tensor::<2>::from_data(TensorData::new(input, [1, width]), &self.device);
        let d = tensor_to_vec(self.actor.deterministic_action(x));
        for (m, delta) in moves.iter_mut().zip(d.chunks_exact(3)) {
            *m = Some([delta[0], delta[1], delta[2]]);
        }
    }
}

impl Commander for CentralCommander {
    fn name(&self) -> &str {
        "no-allocator"
    }

    fn command(&mut self, ctx: &TickContext<'_>, out: &mut Command) {
        self.state.set_visibility(ctx.visibility);
        let frame = self.state.step(&self.scenario, ctx.tick, ctx.fix, &mut self.nets);
        command_from(frame, false, out);
    }
}
