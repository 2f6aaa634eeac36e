//! [`EntityCritic`](crate::nets::critic::EntityCritic) in plain f32: the same function,
//! its backward pass by hand, over one flat parameter vector and activation buffers that
//! live from step to step.
//!
//! Rows are `r = b · N + i` (sample b, entity i of N = K users + L segments); every
//! `Dense` weight is `[in][out]` row-major (burn's `Linear` layout), so a layer is
//! `y = x · W + b`. The query, key and value projections are one `[D][3D]` product.

use core::ops::Range;

use burn::nn::Linear;
use tessera_shared::nets::LAYER_NORM_EPS;

use super::dense;
use super::ops::{axpy, dot, fill_rows, relu, relu_backward, replace_param, resized, sum};
use crate::nets::critic::{EntityCritic, EntityCriticConfig};
use crate::nets::tensor_to_vec;

/// Where each parameter sits in [`FusedCritic::params`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    embed_w: Range<usize>,
    embed_b: Range<usize>,
    /// Query, key and value weights `[D][D]` and biases, in that order.
    qkv_w: [Range<usize>; 3],
    qkv_b: [Range<usize>; 3],
    o_w: Range<usize>,
    o_b: Range<usize>,
    ln_gamma: Range<usize>,
    ln_beta: Range<usize>,
    v1_w: Range<usize>,
    v1_b: Range<usize>,
    v2_w: Range<usize>,
    v2_b: Range<usize>,
    v3_w: Range<usize>,
    v3_b: Range<usize>,
    len: usize,
}

impl Layout {
    fn new(cfg: &EntityCriticConfig) -> Self {
        let (f, d, hv) = (cfg.encoder.features, cfg.encoder.width, cfg.hidden);
        let mut next = 0;
        let mut take = |len: usize| {
            next += len;
            next - len..next
        };
        let (embed_w, embed_b) = (take(f * d), take(d));
        let (q_w, q_b) = (take(d * d), take(d));
        let (k_w, k_b) = (take(d * d), take(d));
        let (v_w, v_b) = (take(d * d), take(d));
        let (qkv_w, qkv_b) = ([q_w, k_w, v_w], [q_b, k_b, v_b]);
        let (o_w, o_b) = (take(d * d), take(d));
        let (ln_gamma, ln_beta) = (take(d), take(d));
        let (v1_w, v1_b) = (take(2 * d * hv), take(hv));
        let (v2_w, v2_b) = (take(hv * hv), take(hv));
        let (v3_w, v3_b) = (take(hv), take(1));
        let len = v3_b.end;
        Self {
            embed_w,
            embed_b,
            qkv_w,
            qkv_b,
            o_w,
            o_b,
            ln_gamma,
            ln_beta,
            v1_w,
            v1_b,
            v2_w,
            v2_b,
            v3_w,
            v3_b,
            len,
        }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none (never, for a real critic).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The entity critic's parameters, flat, and its sizes.
#[derive(Clone, Debug, PartialEq)]
pub struct FusedCritic {
    cfg: EntityCriticConfig,
    layout: Layout,
    /// Every parameter in [`Layout`] order.
    pub params: Vec<f32>,
}

/// The activations a forward pass keeps for its backward pass, and the backward pass's
/// scratch; buffers grow to the largest batch seen and are then reused.
#[derive(Clone, Debug, Default)]
pub struct Tape {
    batch: usize,
    /// States `[B·N][F]`.
    x: Vec<f32>,
    /// `ReLU(embed)` `[B·N][D]`.
    e: Vec<f32>,
    /// Queries, keys, values, each `[B·N][D]`.
    qkv: [Vec<f32>; 3],
    /// Attention weights `[B][H][N][N]`.
    p: Vec<f32>,
    /// Heads' outputs, concatenated `[B·N][D]`.
    att: Vec<f32>,
    /// Layer-norm input normalized `[B·N][D]`, and `1/σ` per row.
    xhat: Vec<f32>,
    rstd: Vec<f32>,
    /// Encoder output `[B·N][D]`.
    h: Vec<f32>,
    /// Value-MLP input `[B·L][2D]` and its two hidden layers `[B·L][Hv]`.
    z: Vec<f32>,
    z1: Vec<f32>,
    z2: Vec<f32>,
    /// `V` `[B·L]` (sample-major: `V[b·L + l]`).
    values: Vec<f32>,
    // Backward scratch, the same shapes as the activations they belong to.
    dz: Vec<f32>,
    dz1: Vec<f32>,
    dz2: Vec<f32>,
    /// `∂/∂h`, then `∂/∂y`, then `∂/∂e` (each used up before the next is formed).
    dh: Vec<f32>,
    datt: Vec<f32>,
    dqkv: [Vec<f32>; 3],
}

impl FusedCritic {
    /// A copy of `critic`'s parameters.
    pub fn from_burn(critic: &EntityCritic) -> Self {
        let cfg = &critic.config();
        let layout = Layout::new(cfg);
        let mut params = vec![0.0; layout.len];
        let enc = critic.encoder();
        let copy = |params: &mut [f32], range: &Range<usize>, tensor: Vec<f32>| {
            assert_eq!(range.len(), tensor.len(), "critic and config disagree");
            params[range.clone()].copy_from_slice(&tensor);
        };
        let weight = |l: &Linear| tensor_to_vec(l.weight.val());
        let bias =
            |l: &Linear| tensor_to_vec(l.bias.as_ref().expect("every Dense has a bias").val());
        copy(&mut params, &layout.embed_w, weight(&enc.embed));
        copy(&mut params, &layout.embed_b, bias(&enc.embed));
        for (layer, (w, b)) in
            [&enc.q, &enc.k, &enc.v].into_iter().zip(layout.qkv_w.iter().zip(&layout.qkv_b))
        {
            copy(&mut params, w, weight(layer));
            copy(&mut params, b, bias(layer));
        }
        copy(&mut params, &layout.o_w, weight(&enc.o));
        copy(&mut params, &layout.o_b, bias(&enc.o));
        copy(&mut params, &layout.ln_gamma, tensor_to_vec(enc.ln.gamma.val()));
        let beta = enc.ln.beta.as_ref().expect("layer norm has β").val();
        copy(&mut params, &layout.ln_beta, tensor_to_vec(beta));
        let [v1, v2, v3] = critic.value_layers();
        for (layer, (w, b)) in [v1, v2, v3].into_iter().zip([
            (&layout.v1_w, &layout.v1_b),
            (&layout.v2_w, &layout.v2_b),
            (&layout.v3_w, &layout.v3_b),
        ]) {
            copy(&mut params, w, weight(layer));
            copy(&mut params, b, bias(layer));
        }
        Self { cfg: *cfg, layout, params }
    }

    /// `critic` (the one [`from_burn`](Self::from_burn) read, or one of its shape) with
    /// these parameters; each parameter keeps its id and its gradient setting.
    ///
    /// # Panics
    /// If `critic` does not have this critic's sizes.
    pub fn apply_to(&self, mut critic: EntityCritic) -> EntityCritic {
        assert_eq!(critic.config(), self.cfg, "critic and fused critic differ in sizes");
        let lay = &self.layout;
        let values = |range: &Range<usize>| &self.params[range.clone()];
        let set_dense = |layer: &mut Linear, (w, b): (&Range<usize>, &Range<usize>)| {
            replace_param(&mut layer.weight, values(w));
            replace_param(layer.bias.as_mut().expect("every Dense has a bias"), values(b));
        };
        let enc = &mut critic.encoder;
        set_dense(&mut enc.embed, (&lay.embed_w, &lay.embed_b));
        for (layer, part) in [&mut enc.q, &mut enc.k, &mut enc.v].into_iter().zip(0..3) {
            set_dense(layer, (&lay.qkv_w[part], &lay.qkv_b[part]));
        }
        set_dense(&mut enc.o, (&lay.o_w, &lay.o_b));
        replace_param(&mut enc.ln.gamma, values(&lay.ln_gamma));
        replace_param(enc.ln.beta.as_mut().expect("layer norm has β"), values(&lay.ln_beta));
        let value = &mut critic.value;
        set_dense(&mut value.l1, (&lay.v1_w, &lay.v1_b));
        set_dense(&mut value.l2, (&lay.v2_w, &lay.v2_b));
        set_dense(&mut value.l3, (&lay.v3_w, &lay.v3_b));
        critic
    }

    /// Where each parameter sits.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    fn entities(&self) -> usize {
        self.cfg.users + self.cfg.segments
    }

    /// `V` `[batch·L]` (sample-major) of `states` `[batch][(K + L)·F]`, keeping on `tape`
    /// what [`backward`](Self::backward) needs.
    ///
    /// # Panics
    /// If `states` is not a whole number of states.
    pub fn forward<'t>(&self, states: &[f32], tape: &'t mut Tape) -> &'t [f32] {
        let (n, f, d) = (self.entities(), self.cfg.encoder.features, self.cfg.encoder.width);
        let (l, hv) = (self.cfg.segments, self.cfg.hidden);
        assert!(states.len().is_multiple_of(n * f), "states are not whole rows");
        let batch = states.len() / (n * f);
        let rows = batch * n;
        let p = &self.params;
        let lay = &self.layout;
        tape.batch = batch;
        resized(&mut tape.x, rows * f).copy_from_slice(states);

        let layer = |(w, b): (&Range<usize>, &Range<usize>)| (&p[w.clone()], &p[b.clone()]);

        // Entity embedding.
        relu(dense::forward(&mut tape.e, &tape.x, layer((&lay.embed_w, &lay.embed_b)), rows));

        // Self-attention.
        for (out, wb) in tape.qkv.iter_mut().zip(lay.qkv_w.iter().zip(&lay.qkv_b)) {
            dense::forward(out, &tape.e, layer(wb), rows);
        }
        self.attention_forward(tape);

        // Output projection, residual, layer norm (y is built in `h`, then normalized there).
        let y = resized(&mut tape.h, rows * d);
        fill_rows(y, &p[lay.o_b.clone()]);
        for (y, e) in y.iter_mut().zip(&tape.e) {
            *y += e;
        }
        dense::add_product(y, &tape.att, &p[lay.o_w.clone()], rows);
        let xhat = resized(&mut tape.xhat, rows * d);
        let rstd = resized(&mut tape.rstd, rows);
        let (gamma, beta) = (&p[lay.ln_gamma.clone()], &p[lay.ln_beta.clone()]);
        for ((y, xhat), rstd) in y.chunks_exact_mut(d).zip(xhat.chunks_exact_mut(d)).zip(rstd) {
            let mean = sum(y) / d as f32;
            for (x, &y) in xhat.iter_mut().zip(&*y) {
                *x = y - mean;
            }
            *rstd = 1.0 / (dot(xhat, xhat) / d as f32 + LAYER_NORM_EPS).sqrt();
            for (((y, x), g), b) in y.iter_mut().zip(xhat.iter_mut()).zip(gamma).zip(beta) {
                *x *= *rstd;
                *y = *x * g + b;
            }
        }

        // Segment rows beside the mean over every entity row.
        let z = resized(&mut tape.z, batch * l * 2 * d);
        for (h, z) in tape.h.chunks_exact(n * d).zip(z.chunks_exact_mut(l * 2 * d)) {
            let segment_row = |seg: usize| &h[(self.cfg.users + seg) * d..][..d];
            let (first, rest) = z.split_at_mut(2 * d);
            first[..d].copy_from_slice(segment_row(0));
            let pooled = &mut first[d..];
            pooled.fill(0.0);
            for row in h.chunks_exact(d) {
                axpy(pooled, 1.0 / n as f32, row);
            }
            for (seg, zrow) in rest.chunks_exact_mut(2 * d).enumerate() {
                zrow[..d].copy_from_slice(segment_row(seg + 1));
                zrow[d..].copy_from_slice(&first[d..]);
            }
        }

        // The value MLP.
        let bl = batch * l;
        relu(dense::forward(&mut tape.z1, &tape.z, layer((&lay.v1_w, &lay.v1_b)), bl));
        relu(dense::forward(&mut tape.z2, &tape.z1, layer((&lay.v2_w, &lay.v2_b)), bl));
        let values = resized(&mut tape.values, bl);
        let (w3, b3) = (&p[lay.v3_w.clone()], p[lay.v3_b.start]);
        for (v, z2) in values.iter_mut().zip(tape.z2.chunks_exact(hv)) {
            *v = dot(z2, w3) + b3;
        }
        &tape.values[..bl]
    }

    /// Scaled dot-product attention of every sample's N rows in every head: `tape.p` and
    /// `tape.att` from `tape.qkv`.
    fn attention_forward(&self, tape: &mut Tape) {
        let (n, d, heads) = (self.entities(), self.cfg.encoder.width, self.cfg.encoder.heads);
        let dh = d / heads;
        let scale = 1.0 / (dh as f32).sqrt();
        let batch = tape.batch;
        let p = resized(&mut tape.p, batch * heads * n * n);
        let att = resized(&mut tape.att, batch * n * d);
        let [q, k, v] = tape.qkv.each_ref().map(|m| m[..batch * n * d].chunks_exact(n * d));
        for ((p, att), ((q, k), v)) in
            p.chunks_exact_mut(heads * n * n).zip(att.chunks_exact_mut(n * d)).zip(q.zip(k).zip(v))
        {
            for (h, p) in p.chunks_exact_mut(n * n).enumerate() {
                let cols = h * dh..(h + 1) * dh;
                for ((p, qi), out) in p
                    .chunks_exact_mut(n)
                    .zip(head_rows(q, d, &cols))
                    .zip(att.chunks_exact_mut(d).map(|row| &mut row[cols.clone()]))
                {
                    for (s, kj) in p.iter_mut().zip(head_rows(k, d, &cols)) {
                        *s = dot(qi, kj) * scale;
                    }
                    let max = p.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    let mut sum = 0.0;
                    for s in p.iter_mut() {
                        *s = (*s - max).exp();
                        sum += *s;
                    }
                    out.fill(0.0);
                    for (s, vj) in p.iter_mut().zip(head_rows(v, d, &cols)) {
                        *s /= sum;
                        axpy(out, *s, vj);
                    }
                }
            }
        }
    }

    /// The gradient of a loss with `∂loss/∂V = d_values` (`[batch·L]`, the last
    /// [`forward`](Self::forward)'s order) into `grads` (`[params.len()]`, overwritten).
    ///
    /// # Panics
    /// If `d_values` or `grads` do not match the last forward pass and the parameters.
    pub fn backward(&self, tape: &mut Tape, d_values: &[f32], grads: &mut [f32]) {
        let (n, d) = (self.entities(), self.cfg.encoder.width);
        let (k, l, hv) = (self.cfg.users, self.cfg.segments, self.cfg.hidden);
        let (batch, p, lay) = (tape.batch, &self.params, &self.layout);
        let (rows, bl) = (batch * n, batch * l);
        assert_eq!(d_values.len(), bl, "one gradient per value of the last forward pass");
        assert_eq!(grads.len(), lay.len, "one gradient per parameter");
        grads.fill(0.0);

        // Value head and MLP.
        let dz2 = resized(&mut tape.dz2, bl * hv);
        let w3 = &p[lay.v3_w.clone()];
        for ((dz2, z2), &dv) in dz2.chunks_exact_mut(hv).zip(tape.z2.chunks_exact(hv)).zip(d_values)
        {
            for j in 0..hv {
                dz2[j] = if z2[j] > 0.0 { dv * w3[j] } else { 0.0 };
            }
            axpy(&mut grads[lay.v3_w.clone()], dv, z2);
            grads[lay.v3_b.start] += dv;
        }
        dense::add_param_grads(dense::split_mut(grads, (&lay.v2_w, &lay.v2_b)), &tape.z1, dz2, bl);
        let dz1 = resized(&mut tape.dz1, bl * hv);
        dense::input_grad(dz1, &tape.dz2, &p[lay.v2_w.clone()], bl, false);
        relu_backward(dz1, &tape.z1);
        dense::add_param_grads(dense::split_mut(grads, (&lay.v1_w, &lay.v1_b)), &tape.z, dz1, bl);
        let dz = resized(&mut tape.dz, bl * 2 * d);
        dense::input_grad(dz, &tape.dz1, &p[lay.v1_w.clone()], bl, false);

        // Back through the segment rows and the mean.
        let dh = resized(&mut tape.dh, rows * d);
        let mut dpooled = vec![0.0f32; d];
        for (dh, dz) in dh.chunks_exact_mut(n * d).zip(tape.dz.chunks_exact(l * 2 * d)) {
            dpooled.fill(0.0);
            for dzrow in dz.chunks_exact(2 * d) {
                axpy(&mut dpooled, 1.0 / n as f32, &dzrow[d..]);
            }
            for (i, dhrow) in dh.chunks_exact_mut(d).enumerate() {
                dhrow.copy_from_slice(&dpooled);
                if i >= k {
                    let seg = i - k;
                    axpy(dhrow, 1.0, &dz[seg * 2 * d..seg * 2 * d + d]);
                }
            }
        }

        // Layer norm: dγ, dβ, and ∂/∂y in place of ∂/∂h.
        let gamma = &p[lay.ln_gamma.clone()];
        let (dgamma, dbeta) = grads[lay.ln_gamma.start..lay.ln_beta.end].split_at_mut(d);
        for ((dh, xhat), &rstd) in
            dh.chunks_exact_mut(d).zip(tape.xhat.chunks_exact(d)).zip(&tape.rstd)
        {
            for (((dg, db), &g), &x) in dgamma.iter_mut().zip(dbeta.iter_mut()).zip(&*dh).zip(xhat)
            {
                *dg += g * x;
                *db += g;
            }
            // ∂/∂x̂ = ∂/∂h · γ, in place.
            for (g, gamma) in dh.iter_mut().zip(gamma) {
                *g *= gamma;
            }
            let (mean_g, mean_gx) = (sum(dh) / d as f32, dot(dh, xhat) / d as f32);
            for (g, x) in dh.iter_mut().zip(xhat) {
                *g = rstd * (*g - mean_g - x * mean_gx);
            }
        }

        // Output projection and residual.
        dense::add_param_grads(
            dense::split_mut(grads, (&lay.o_w, &lay.o_b)),
            &tape.att,
            &tape.dh,
            rows,
        );
        let datt = resized(&mut tape.datt, rows * d);
        dense::input_grad(datt, &tape.dh, &p[lay.o_w.clone()], rows, false);
        self.attention_backward(tape);

        // Projections and embedding; `∂/∂e` starts as the residual's `∂/∂y`, in `dh`.
        let de = &mut tape.dh[..rows * d];
        for (dpart, (w, b)) in tape.dqkv.iter().zip(lay.qkv_w.iter().zip(&lay.qkv_b)) {
            let dpart = &dpart[..rows * d];
            dense::add_param_grads(dense::split_mut(grads, (w, b)), &tape.e, dpart, rows);
            dense::input_grad(de, dpart, &p[w.clone()], rows, true);
        }
        relu_backward(de, &tape.e);
        dense::add_param_grads(
            dense::split_mut(grads, (&lay.embed_w, &lay.embed_b)),
            &tape.x,
            de,
            rows,
        );
    }

    /// `tape.dqkv` from `tape.datt` through every head's softmax attention.
    fn attention_backward(&self, tape: &mut Tape) {
        let (n, d, heads) = (self.entities(), self.cfg.encoder.width, self.cfg.encoder.heads);
        let dh = d / heads;
        let scale = 1.0 / (dh as f32).sqrt();
        let len = tape.batch * n * d;
        let [dq, dk, dv] = tape.dqkv.each_mut().map(|buf| {
            let buf = resized(buf, len);
            buf.fill(0.0);
            buf.chunks_exact_mut(n * d)
        });
        let [q, k, v] = tape.qkv.each_ref().map(|m| m[..len].chunks_exact(n * d));
        let mut dp = vec![0.0f32; n];
        for (((p, datt), ((q, k), v)), ((dq, dk), dv)) in tape
            .p
            .chunks_exact(heads * n * n)
            .zip(tape.datt.chunks_exact(n * d))
            .zip(q.zip(k).zip(v))
            .zip(dq.zip(dk).zip(dv))
        {
            for (h, p) in p.chunks_exact(n * n).enumerate() {
                let cols = h * dh..(h + 1) * dh;
                for ((p, da), (qi, dqi)) in p
                    .chunks_exact(n)
                    .zip(head_rows(datt, d, &cols))
                    .zip(head_rows(q, d, &cols).zip(head_rows_mut(dq, d, &cols)))
                {
                    for ((dp, &p), (vj, dvj)) in dp
                        .iter_mut()
                        .zip(p)
                        .zip(head_rows(v, d, &cols).zip(head_rows_mut(dv, d, &cols)))
                    {
                        *dp = dot(da, vj);
                        axpy(dvj, p, da);
                    }
                    let weighted = dot(p, &dp);
                    for ((&p, &dp), (kj, dkj)) in p
                        .iter()
                        .zip(&dp)
                        .zip(head_rows(k, d, &cols).zip(head_rows_mut(dk, d, &cols)))
                    {
                        let ds = p * (dp - weighted) * scale;
                        axpy(dqi, ds, kj);
                        axpy(dkj, ds, qi);
                    }
                }
            }
        }
    }
}

/// The columns `cols` (one head's) of every `d`-wide row of `m`.
fn head_rows<'a>(m: &'a [f32], d: usize, cols: &Range<usize>) -> impl Iterator<Item = &'a [f32]> {
    m.chunks_exact(d).map(move |row| &row[cols.clone()])
}

/// [`head_rows`], writable.
fn head_rows_mut<'a>(
    m: &'a mut [f32],
    d: usize,
    cols: &Range<usize>,
) -> impl Iterator<Item = &'a mut [f32]> {
    m.chunks_exact_mut(d).map(move |row| &mut row[cols.clone()])
}

#[cfg(test)]
mod tests {
    use burn::module::Param;
    use burn::optim::GradientsParams;
    use burn::prelude::*;
    use burn::tensor::Distribution;

    use super::*;
    use crate::nets::critic::Critic;

    /// The largest difference between `a` and `b`, relative to `b`'s largest magnitude.
    fn relative_error(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        let scale = b.iter().fold(0.0f32, |m, x| m.max(x.abs())).max(1e-30);
        a.iter().zip(b).fold(0.0f32, |m, (x, y)| m.max((x - y).abs())) / scale
    }

    /// burn's gradient of `param` in the fused layout of a `[in][out]` weight or a bias.
    fn grad_of<const D: usize>(grads: &GradientsParams, param: &Param<Tensor<D>>) -> Vec<f32> {
        tensor_to_vec(grads.get::<D>(param.id).expect("every parameter has a gradient"))
    }

    #[test]
    fn values_and_every_gradient_match_burns_autodiff() {
        let _rng = crate::nets::burn_rng_lock();
        let device = Device::flex().autodiff();
        device.seed(11);
        // 3 users and 5 segments: N = 8 entities, so no size is the default's by accident.
        let cfg = EntityCriticConfig::new(3, 5);
        let critic = cfg.init(&device);
        let batch = 13;
        let states = Tensor::<2>::random(
            [batch, cfg.state_dim()],
            Distribution::Uniform(-2.0, 2.0),
            &device,
        );
        let weights = Tensor::<2>::random([batch, cfg.segments], Distribution::Default, &device);

        let values = critic.values(states.clone());
        let mut grads = (values.clone() * weights.clone()).sum().backward();
        let grads = GradientsParams::from_module(&mut grads, &critic);

        let fused = FusedCritic::from_burn(&critic);
        let mut tape = Tape::default();
        let fused_values = fused.forward(&tensor_to_vec(states), &mut tape).to_vec();
        let err = relative_error(&fused_values, &tensor_to_vec(values));
        assert!(err < 1e-5, "values differ by {err:e}");
        let mut fused_grads = vec![0.0; fused.layout().len()];
        fused.backward(&mut tape, &tensor_to_vec(weights), &mut fused_grads);

        let lay = fused.layout();
        let enc = critic.encoder();
        fn bias(l: &Linear) -> &Param<Tensor<1>> {
            l.bias.as_ref().expect("bias")
        }
        let [v1, v2, v3] = critic.value_layers();
        let mut checks: Vec<(&str, Vec<f32>, Vec<f32>)> = vec![
            (
                "embed.w",
                fused_grads[lay.embed_w.clone()].to_vec(),
                grad_of(&grads, &enc.embed.weight),
            ),
            (
                "embed.b",
                fused_grads[lay.embed_b.clone()].to_vec(),
                grad_of(&grads, bias(&enc.embed)),
            ),
            ("o.w", fused_grads[lay.o_w.clone()].to_vec(), grad_of(&grads, &enc.o.weight)),
            ("o.b", fused_grads[lay.o_b.clone()].to_vec(), grad_of(&grads, bias(&enc.o))),
            (
                "ln.gamma",
                fused_grads[lay.ln_gamma.clone()].to_vec(),
                grad_of(&grads, &enc.ln.gamma),
            ),
            (
                "ln.beta",
                fused_grads[lay.ln_beta.clone()].to_vec(),
                grad_of(&grads, enc.ln.beta.as_ref().expect("β")),
            ),
        ];
        for (part, (name, layer)) in
            [("q", &enc.q), ("k", &enc.k), ("v", &enc.v)].into_iter().enumerate()
        {
            checks.push((
                name,
                fused_grads[lay.qkv_w[part].clone()].to_vec(),
                grad_of(&grads, &layer.weight),
            ));
            if name != "k" {
                checks.push((
                    name,
                    fused_grads[lay.qkv_b[part].clone()].to_vec(),
                    grad_of(&grads, bias(layer)),
                ));
            }
        }
        // A key bias adds the same `q_i · b` to every score of row i, which the softmax
        // ignores: its gradient is zero up to rounding in both, against the key weights'.
        let key_scale = grad_of(&grads, &enc.k.weight).iter().fold(0.0f32, |m, g| m.max(g.abs()));
        let burn_key_bias = grad_of(&grads, bias(&enc.k));
        let key_bias = fused_grads[lay.qkv_b[1].clone()].iter().chain(&burn_key_bias);
        assert!(key_bias.fold(0.0f32, |m, g| m.max(g.abs())) < 1e-5 * key_scale);
        for (layer, (w, b)) in [v1, v2, v3].into_iter().zip([
            (&lay.v1_w, &lay.v1_b),
            (&lay.v2_w, &lay.v2_b),
            (&lay.v3_w, &lay.v3_b),
        ]) {
            checks.push((
                "value.w",
                fused_grads[w.clone()].to_vec(),
                grad_of(&grads, &layer.weight),
            ));
            checks.push(("value.b", fused_grads[b.clone()].to_vec(), grad_of(&grads, bias(layer))));
        }
        for (name, fused, burn) in checks {
            let err = relative_error(&fused, &burn);
            assert!(err < 1e-5, "{name}: gradients differ by {err:e}");
        }
    }

    #[test]
    fn new_parameters_written_back_are_what_burns_critic_then_computes() {
        let _rng = crate::nets::burn_rng_lock();
        let device = Device::flex().autodiff();
        device.seed(6);
        let cfg = EntityCriticConfig::new(2, 3);
        let critic = cfg.init(&device);
        let mut fused = FusedCritic::from_burn(&critic);
        for (i, p) in fused.params.iter_mut().enumerate() {
            *p += 0.01 * ((i % 5) as f32 - 2.0);
        }
        let written = fused.apply_to(critic);
        assert_eq!(FusedCritic::from_burn(&written), fused);
        let states = Tensor::<2>::random([4, cfg.state_dim()], Distribution::Default, &device);
        let burn_values = tensor_to_vec(written.values(states.clone()));
        let ours = fused.forward(&tensor_to_vec(states), &mut Tape::default()).to_vec();
        assert!(relative_error(&ours, &burn_values) < 1e-5, "{ours:?} against {burn_values:?}");
    }
}
