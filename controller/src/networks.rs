//! The device's two sources of a tick's learned outputs, as [`Networks`]: the image's
//! kernels ([`ImageNetworks`]) or none at all ([`Fallback`], the heuristic). The trainer
//! answers the same trait with its burn networks.

use tessera_shared::image::Image;
use tessera_shared::limits::MAX_SEGMENTS;

use crate::allocator::{CompatPrior, Scratch, allocator_forward, decide};
use crate::control_state::{Networks, StateView};
use crate::policy::policy_action;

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
