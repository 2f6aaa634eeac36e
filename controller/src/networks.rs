//! Where a tick's learned outputs come from. [`ControlState`](crate::ControlState) asks a
//! [`Networks`] for the allocation and the focal moves and applies the device rules
//! around them; the device answers with the image's kernels ([`ImageNetworks`]) or not at
//! all ([`Fallback`]), the trainer with its own networks.

use tessera_shared::image::Image;
use tessera_shared::limits::MAX_SEGMENTS;

use crate::allocator::{CompatPrior, Scratch, allocator_forward, decide};
use crate::control_state::StateView;
use crate::policy::policy_action;

/// The learned half of a tick. `None` answers select the fallback rule for that output.
pub trait Networks {
    /// The allocation for the state in `view` (`[l]` = the user of segment l), or `None`
    /// for the compatibility-greedy allocation.
    fn allocate(&mut self, view: &StateView<'_>) -> Option<[u8; MAX_SEGMENTS]>;

    /// Writes segment l's learned move Δf (metres per axis, world frame) into `moves[l]`
    /// for the observations in `view`; entries left `None` follow the fallback rule.
    /// `moves` has one entry per segment.
    fn focal_moves(&mut self, view: &StateView<'_>, moves: &mut [Option<[f32; 3]>]);
}

/// No networks: every output follows the fallback rule (the `heuristic`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Fallback;

impl Networks for Fallback {
    fn allocate(&mut self, _view: &StateView<'_>) -> Option<[u8; MAX_SEGMENTS]> {
        None
    }

    fn focal_moves(&mut self, _view: &StateView<'_>, _moves: &mut [Option<[f32; 3]>]) {}
}

/// A checked image's networks run by the no_std kernels: the allocator with the
/// header's decision (prior and α), each segment's policy acting `tanh(μ)·δmax`.
#[derive(Debug)]
pub struct ImageNetworks<'i> {
    /// The image, read in place.
    pub image: &'i Image<&'static [u8]>,
    /// The kernels' working memory.
    pub scratch: &'i mut Scratch,
    /// δmax, metres (the scenario's `control.max_focal_step_m`).
    pub max_focal_step_m: f32,
}

impl Networks for ImageNetworks<'_> {
    fn allocate(&mut self, view: &StateView<'_>) -> Option<[u8; MAX_SEGMENTS]> {
        let out = allocator_forward(&self.image.allocator(), &view.global_state(), self.scratch);
        let h = self.image.header();
        let matrix = h.compat_prior.then(|| view.compat());
        let prior = matrix.as_ref().map(|matrix| CompatPrior { matrix, alpha: h.compat_alpha });
        Some(decide(&out, prior))
    }

    fn focal_moves(&mut self, view: &StateView<'_>, moves: &mut [Option<[f32; 3]>]) {
        for (l, m) in moves.iter_mut().enumerate() {
            let Some(net) = self.image.policy(l) else { continue };
            let obs = view.observation(l);
            *m = Some(policy_action(&net, &obs, self.max_focal_step_m, self.scratch));
        }
    }
}
