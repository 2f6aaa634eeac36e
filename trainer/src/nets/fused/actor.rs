//! [`Actor`](crate::nets::actor::Actor) in plain f32: the mean MLP's forward and backward
//! pass and the state-independent log-std, over one flat parameter vector.
//!
//! Every `Dense` weight is `[in][out]` row-major (burn's `Linear` layout); the parameters
//! are `l1, l2, l3` (weight then bias each) and then `log σ`.

use core::ops::Range;

use burn::nn::Linear;

use super::dense;
use super::ops::{relu, relu_backward, replace_param, resized};
use crate::nets::actor::Actor;
use crate::nets::tensor_to_vec;

/// A focal-point actor's parameters, flat, and its sizes.
#[derive(Clone, Debug, PartialEq)]
pub struct FusedActor {
    /// `[inputs, hidden, outputs]` of the mean MLP.
    widths: [usize; 3],
    /// `(weight, bias)` of the three layers.
    layers: [(Range<usize>, Range<usize>); 3],
    log_std: Range<usize>,
    /// `δmax`.
    pub action_scale: f32,
    /// Every parameter in layer order, then `log σ`.
    pub params: Vec<f32>,
}

/// The activations of a forward pass over a minibatch, kept for the backward pass.
#[derive(Clone, Debug, Default)]
pub struct ActorTape {
    rows: usize,
    /// Observations `[rows][inputs]`.
    obs: Vec<f32>,
    /// The two hidden layers after ReLU `[rows][hidden]`.
    h1: Vec<f32>,
    h2: Vec<f32>,
    /// `μ` `[rows][outputs]`.
    mean: Vec<f32>,
    // Backward scratch `[rows][hidden]`.
    dh2: Vec<f32>,
    dh1: Vec<f32>,
}

/// `[inputs, hidden, outputs]` of `actor`'s mean MLP.
fn widths(actor: &Actor) -> [usize; 3] {
    let [first, _, last] = actor.mean_layers();
    let [inputs, hidden] = first.weight.dims();
    let [_, outputs] = last.weight.dims();
    [inputs, hidden, outputs]
}

impl FusedActor {
    /// A copy of `actor`'s parameters.
    pub fn from_burn(actor: &Actor) -> Self {
        let dense = actor.mean_layers();
        let mut params = Vec::new();
        let mut take = |values: Vec<f32>| {
            params.extend_from_slice(&values);
            params.len() - values.len()..params.len()
        };
        let layers = dense.map(|l| {
            let w = take(tensor_to_vec(l.weight.val()));
            (w, take(tensor_to_vec(l.bias.as_ref().expect("every Dense has a bias").val())))
        });
        let log_std = take(actor.log_std());
        Self { widths: widths(actor), layers, log_std, action_scale: actor.action_scale(), params }
    }

    /// `actor` (of this one's shape) with these parameters; each keeps its id and its
    /// gradient setting.
    ///
    /// # Panics
    /// If `actor` has other sizes.
    pub fn apply_to(&self, mut actor: Actor) -> Actor {
        assert_eq!(widths(&actor), self.widths, "actor sizes differ");
        let values = |range: &Range<usize>| &self.params[range.clone()];
        let set_dense = |layer: &mut Linear, (w, b): &(Range<usize>, Range<usize>)| {
            replace_param(&mut layer.weight, values(w));
            replace_param(layer.bias.as_mut().expect("every Dense has a bias"), values(b));
        };
        let (mean, log_std) = actor.params_mut();
        for (layer, ranges) in
            [&mut mean.l1, &mut mean.l2, &mut mean.l3].into_iter().zip(&self.layers)
        {
            set_dense(layer, ranges);
        }
        replace_param(log_std, values(&self.log_std));
        actor
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// Whether there are none (never, for a real actor).
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// Observation width.
    pub fn inputs(&self) -> usize {
        self.widths[0]
    }

    /// Action width.
    pub fn outputs(&self) -> usize {
        self.widths[2]
    }

    /// `log σ`, one per action component.
    pub fn log_std(&self) -> &[f32] {
        &self.params[self.log_std.clone()]
    }

    /// Where `log σ`'s gradient goes in a gradient vector laid out like the parameters.
    pub fn log_std_range(&self) -> Range<usize> {
        self.log_std.clone()
    }

    /// `μ` `[rows][outputs]` of `obs` `[rows][inputs]`, keeping on `tape` what
    /// [`backward`](Self::backward) needs.
    ///
    /// # Panics
    /// If `obs` is not a whole number of observations.
    pub fn forward<'t>(&self, obs: &[f32], tape: &'t mut ActorTape) -> &'t [f32] {
        let [i, _, o] = self.widths;
        assert!(obs.len().is_multiple_of(i), "observations are not whole rows");
        let rows = obs.len() / i;
        tape.rows = rows;
        resized(&mut tape.obs, rows * i).copy_from_slice(obs);
        let layer = |(w, b): &(Range<usize>, Range<usize>)| {
            (&self.params[w.clone()], &self.params[b.clone()])
        };
        let [l1, l2, l3] = &self.layers;
        relu(dense::forward(&mut tape.h1, &tape.obs, layer(l1), rows));
        relu(dense::forward(&mut tape.h2, &tape.h1, layer(l2), rows));
        dense::forward(&mut tape.mean, &tape.h2, layer(l3), rows);
        &tape.mean[..rows * o]
    }

    /// Adds to `grads` (laid out like the parameters) the gradient of a loss with
    /// `∂loss/∂μ = d_mean` (`[rows][outputs]`, the last forward pass's rows); `log σ`'s
    /// entries are left to the caller.
    ///
    /// # Panics
    /// If `d_mean` or `grads` do not match the last forward pass and the parameters.
    pub fn backward(&self, tape: &mut ActorTape, d_mean: &[f32], grads: &mut [f32]) {
        let [_, h, o] = self.widths;
        let rows = tape.rows;
        assert_eq!(d_mean.len(), rows * o, "one gradient per output of the last forward pass");
        assert_eq!(grads.len(), self.params.len(), "one gradient per parameter");
        let p = &self.params;
        let [(w1, b1), (w2, b2), (w3, b3)] = &self.layers;
        dense::add_param_grads(dense::split_mut(grads, (w3, b3)), &tape.h2, d_mean, rows);
        let dh2 = resized(&mut tape.dh2, rows * h);
        dense::input_grad(dh2, d_mean, &p[w3.clone()], rows, false);
        relu_backward(dh2, &tape.h2);
        dense::add_param_grads(dense::split_mut(grads, (w2, b2)), &tape.h1, dh2, rows);
        let dh1 = resized(&mut tape.dh1, rows * h);
        dense::input_grad(dh1, &tape.dh2, &p[w2.clone()], rows, false);
        relu_backward(dh1, &tape.h1);
        dense::add_param_grads(dense::split_mut(grads, (w1, b1)), &tape.obs, dh1, rows);
    }
}

#[cfg(test)]
mod tests {
    use burn::prelude::*;

    use super::*;
    use crate::nets::actor::ActorConfig;

    #[test]
    fn new_parameters_written_back_are_what_burns_actor_then_computes() {
        let _rng = crate::nets::burn_rng_lock();
        let device = Device::flex().autodiff();
        device.seed(2);
        let config = ActorConfig { hidden: 24, ..ActorConfig::focal_point(0.4) };
        let actor = config.init(&device);
        let mut fused = FusedActor::from_burn(&actor);
        for (i, p) in fused.params.iter_mut().enumerate() {
            *p += 0.01 * ((i % 7) as f32 - 3.0);
        }
        let written = fused.apply_to(actor);
        assert_eq!(FusedActor::from_burn(&written), fused);
        assert_eq!(written.log_std(), fused.log_std());
        let obs: Vec<f32> =
            (0..5 * config.obs_dim).map(|i| ((i % 11) as f32 - 5.0) / 4.0).collect();
        let burn_mean =
            crate::nets::tensor_to_vec(written.mean(Tensor::from_data(
                TensorData::new(obs.clone(), [5, config.obs_dim]),
                &device,
            )));
        let mut tape = ActorTape::default();
        let ours = fused.forward(&obs, &mut tape);
        for (a, b) in ours.iter().zip(&burn_mean) {
            assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "{ours:?} against {burn_mean:?}");
        }
    }
}
