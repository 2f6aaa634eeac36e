//! The high-level allocator, exactly as `docs/NETWORKS.md` defines it.
//!
//! One pass of the [`EntityEncoder`] over the K user rows and L segment rows gives `h`;
//! from it come the proposal logits `logit_lk`, the per-(segment, user) pair scores `s_lk`
//! and the state value `v`. Together with the learned count table `t` they score *any*
//! allocation `b` without another pass:
//! `Q_H(s, b) = v + (1/L) Σ_l s_{l,b_l} + Σ_k t[n_k(b)]`, `n_k(b)` = segments given to k.

use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;
use burn::tensor::Int;
use burn::tensor::activation::{log_softmax, relu};
use tessera_shared::image::AllocatorWeights;
use tessera_shared::nets::{COUNT_TABLE_LEN, PAIR_HIDDEN};

use super::encoder::{EncoderConfig, EntityEncoder};
use super::{Init, dense, dense_forward, dense_weights, tensor_to_vec};

/// Sizes of an [`Allocator`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AllocatorConfig {
    /// The entity encoder (D = 64, H = 4 on the device).
    pub encoder: EncoderConfig,
    /// Pair hidden width `P`.
    pub pair_hidden: usize,
}

impl AllocatorConfig {
    /// The device contract: D = 64, H = 4, P = 128.
    pub const fn device() -> Self {
        Self { encoder: EncoderConfig::device(), pair_hidden: PAIR_HIDDEN }
    }

    /// Builds the allocator on `device` (burn's default initialisation, count table 0).
    pub fn init(&self, device: &Device) -> Allocator {
        let (d, p) = (self.encoder.width, self.pair_hidden);
        Allocator {
            encoder: self.encoder.init(device),
            ps: dense(d, d, Init::Default, device),
            pu: dense(d, d, Init::Default, device),
            qs: dense(d, p, Init::Default, device),
            qu: dense(d, p, Init::Default, device),
            pair: dense(p, 1, Init::Default, device),
            v0: dense(d, 1, Init::Default, device),
            count_table: Param::from_tensor(Tensor::zeros([COUNT_TABLE_LEN], device)),
        }
    }
}

/// The allocator network: encoder, proposal head, Q head.
#[derive(Module, Debug)]
pub struct Allocator {
    encoder: EntityEncoder,
    ps: Linear,
    pu: Linear,
    qs: Linear,
    qu: Linear,
    pair: Linear,
    v0: Linear,
    count_table: Param<Tensor<1>>,
}

/// Everything one attention pass yields for a batch of states.
#[derive(Clone, Debug)]
pub struct AllocatorHeads {
    /// `logit_lk` `[batch, L, K]`: the proposal `π_H(b|s) = Π_l softmax_k(logit_lk)[b_l]`.
    pub proposal_logits: Tensor<3>,
    /// `s_lk` `[batch, L, K]`.
    pub pair_scores: Tensor<3>,
    /// `v` `[batch]`.
    pub state_value: Tensor<1>,
    /// `t` `[COUNT_TABLE_LEN]`.
    pub count_table: Tensor<1>,
}

impl AllocatorHeads {
    /// `Q_H(s, b)` `[batch, C]` for `C` candidate allocations per state,
    /// `allocations[batch][c][l] = b_l ∈ 0..K`.
    pub fn q_values(&self, allocations: Tensor<3, Int>) -> Tensor<2> {
        let [batch, candidates, segments] = allocations.dims();
        let [.., users] = self.pair_scores.dims();
        let pair = gather_per_segment(self.pair_scores.clone(), allocations.clone())
            .sum_dim(2)
            .reshape([batch, candidates])
            .div_scalar(segments as f32);
        let counts =
            allocations.one_hot::<4>(users).sum_dim(2).reshape([batch * candidates * users]);
        let count = self
            .count_table
            .clone()
            .select(0, counts)
            .reshape([batch, candidates, users])
            .sum_dim(2)
            .reshape([batch, candidates]);
        pair + count + self.state_value.clone().unsqueeze_dim::<2>(1)
    }

    /// `log π_H(b|s) = Σ_l log_softmax_k(logit_lk)[b_l]` `[batch, C]`.
    pub fn proposal_log_prob(&self, allocations: Tensor<3, Int>) -> Tensor<2> {
        let [batch, candidates, _] = allocations.dims();
        gather_per_segment(log_softmax(self.proposal_logits.clone(), 2), allocations)
            .sum_dim(2)
            .reshape([batch, candidates])
    }
}

/// `x[b][l][allocations[b][c][l]]` as `[batch, C, L]` for `x` `[batch, L, K]`.
fn gather_per_segment(x: Tensor<3>, allocations: Tensor<3, Int>) -> Tensor<3> {
    let [batch, candidates, segments] = allocations.dims();
    let [.., users] = x.dims();
    x.unsqueeze_dim::<4>(1)
        .expand([batch, candidates, segments, users])
        .gather(3, allocations.unsqueeze_dim::<4>(3))
        .reshape([batch, candidates, segments])
}

impl Allocator {
    /// One pass over `entities` `[batch, K + L, features]` (users first, as in
    /// `GlobalState::rows`) with `users` = K.
    ///
    /// # Panics
    /// If there is no user or no segment row.
    pub fn forward(&self, entities: Tensor<3>, users: usize) -> AllocatorHeads {
        let [batch, n, _] = entities.dims();
        assert!(users > 0 && users < n, "need at least one user and one segment row");
        let segments = n - users;
        let h = self.encoder.forward(entities);
        let [.., d] = h.dims();
        let hu = h.clone().narrow(1, 0, users);
        let hs = h.clone().narrow(1, users, segments);

        let proposal_logits = dense_forward(&self.ps, hs.clone())
            .matmul(dense_forward(&self.pu, hu.clone()).swap_dims(1, 2))
            .div_scalar((d as f32).sqrt());
        let hidden = relu(
            dense_forward(&self.qs, hs).unsqueeze_dim::<4>(2)
                + dense_forward(&self.qu, hu).unsqueeze_dim::<4>(1),
        );
        let pair_scores = dense_forward(&self.pair, hidden).reshape([batch, segments, users]);
        let state_value = dense_forward(&self.v0, h.mean_dim(1)).reshape([batch]);
        AllocatorHeads {
            proposal_logits,
            pair_scores,
            state_value,
            count_table: self.count_table.val(),
        }
    }

    /// The weights in the image layout, ready for `tessera_shared::image::write_image`.
    pub fn export(&self) -> AllocatorWeights {
        let mut out = AllocatorWeights {
            ps: dense_weights(&self.ps),
            pu: dense_weights(&self.pu),
            qs: dense_weights(&self.qs),
            qu: dense_weights(&self.qu),
            pair: dense_weights(&self.pair),
            v0: dense_weights(&self.v0),
            count_table: tensor_to_vec(self.count_table.val()),
            ..AllocatorWeights::default()
        };
        self.encoder.export_into(&mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;
    use tessera_shared::reference;

    /// Every allocation of `segments` segments to `users` users, `b_0` slowest.
    fn all_allocations(users: usize, segments: usize) -> Vec<Vec<i64>> {
        let mut out = vec![vec![]];
        for _ in 0..segments {
            out = out
                .into_iter()
                .flat_map(|b| (0..users as i64).map(move |k| [b.clone(), vec![k]].concat()))
                .collect();
        }
        out
    }

    /// An allocator whose count table is not all zeros, so its term is tested too.
    fn allocator(device: &Device, seed: u64) -> Allocator {
        device.seed(seed);
        let mut a = AllocatorConfig::device().init(device);
        a.count_table = Param::from_tensor(Tensor::random(
            [COUNT_TABLE_LEN],
            Distribution::Normal(0.0, 1.0),
            device,
        ));
        a
    }

    fn states(device: &Device, batch: usize, entities: usize) -> Tensor<3> {
        Tensor::random([batch, entities, 8], Distribution::Uniform(-1.0, 1.0), device)
    }

    fn allocation_tensor(allocs: &[Vec<i64>], batch: usize, device: &Device) -> Tensor<3, Int> {
        let (c, l) = (allocs.len(), allocs[0].len());
        let flat: Vec<i64> = (0..batch).flat_map(|_| allocs.iter().flatten().copied()).collect();
        Tensor::from_data(TensorData::new(flat, [batch, c, l]), device)
    }

    #[test]
    fn head_shapes() {
        let _rng = crate::nets::burn_rng_lock();
        let d = Device::flex();
        let a = allocator(&d, 1);
        let heads = a.forward(states(&d, 3, 6), 2);
        assert_eq!(heads.proposal_logits.dims(), [3, 4, 2]);
        assert_eq!(heads.pair_scores.dims(), [3, 4, 2]);
        assert_eq!(heads.state_value.dims(), [3]);
        let allocs = all_allocations(2, 4);
        assert_eq!(allocs.len(), 16);
        assert_eq!(heads.q_values(allocation_tensor(&allocs, 3, &d)).dims(), [3, 16]);
    }

    #[test]
    fn q_of_every_allocation_is_the_hand_assembled_formula() {
        let _rng = crate::nets::burn_rng_lock();
        let d = Device::flex();
        let a = allocator(&d, 2);
        let (batch, users, segments) = (2, 3, 4);
        let heads = a.forward(states(&d, batch, users + segments), users);
        let allocs = all_allocations(users, segments);
        let q = tensor_to_vec(heads.q_values(allocation_tensor(&allocs, batch, &d)));
        let s = tensor_to_vec(heads.pair_scores.clone());
        let v = tensor_to_vec(heads.state_value.clone());
        let t = tensor_to_vec(heads.count_table.clone());
        for b in 0..batch {
            for (c, alloc) in allocs.iter().enumerate() {
                let pair: f32 = alloc
                    .iter()
                    .enumerate()
                    .map(|(l, &k)| s[(b * segments + l) * users + k as usize])
                    .sum::<f32>()
                    / segments as f32;
                let count: f32 =
                    (0..users as i64).map(|k| t[alloc.iter().filter(|&&x| x == k).count()]).sum();
                let expected = v[b] + pair + count;
                assert!((q[b * allocs.len() + c] - expected).abs() < 1e-5, "b {b} alloc {alloc:?}");
            }
        }
    }

    #[test]
    fn proposal_is_a_distribution_over_allocations() {
        let _rng = crate::nets::burn_rng_lock();
        let d = Device::flex();
        let a = allocator(&d, 3);
        let heads = a.forward(states(&d, 2, 5), 2);
        let allocs = all_allocations(2, 3);
        let lp = tensor_to_vec(heads.proposal_log_prob(allocation_tensor(&allocs, 2, &d)));
        for row in lp.chunks(allocs.len()) {
            let total: f64 = row.iter().map(|&l| f64::from(l).exp()).sum();
            assert!((total - 1.0).abs() < 1e-5, "{total}");
        }
    }

    #[test]
    fn export_goes_through_the_image_writer_and_parser_unchanged() {
        let _rng = crate::nets::burn_rng_lock();
        use tessera_shared::image::{Image, ImageOptions, NetworkWeights, write_image};
        use tessera_shared::scenario::{Preset, Scenario};
        let d = Device::flex();
        let scenario = Scenario::preset(Preset::Conference2Ue);
        let alloc = allocator(&d, 4).export();
        let policies: Vec<_> = (0..scenario.segment_count())
            .map(|_| crate::nets::actor::ActorConfig::focal_point(0.3).init(&d).export())
            .collect();
        let weights = NetworkWeights { allocator: alloc.clone(), policies: policies.clone() };
        // The writer checks every parameter's size against tessera_shared::nets.
        let bytes = write_image(&scenario, &weights, &ImageOptions::default()).expect("writes");
        let image = Image::new_checked(bytes.as_slice(), &scenario).expect("parses");
        let view = image.allocator();
        // Row-major [out][in]: qs is 128 rows of 64.
        assert_eq!((view.qs.outputs(), view.qs.inputs()), (128, 64));
        assert_eq!(view.qs.weight_at(5, 7), Some(alloc.qs.weight[5 * 64 + 7]));
        assert_eq!(view.embed.weight_at(63, 2), Some(alloc.embed.weight[63 * 8 + 2]));
        assert_eq!(view.ln_beta.get(9), Some(alloc.ln_beta[9]));
        assert_eq!(view.count_table.iter().collect::<Vec<_>>(), alloc.count_table);
        let l = scenario.segment_count() - 1;
        let last = image.policy(l).expect("policy");
        assert_eq!(last.l2.weight_at(200, 13), Some(policies[l].l2.weight[200 * 256 + 13]));
        assert_eq!(last.l3.bias().iter().collect::<Vec<_>>(), policies[l].l3.bias);
    }

    #[test]
    fn exported_weights_reproduce_the_burn_forward_in_f64() {
        let _rng = crate::nets::burn_rng_lock();
        let d = Device::flex();
        let a = allocator(&d, 5);
        let (batch, users, segments) = (3, 2, 4);
        let x = states(&d, batch, users + segments);
        let rows = tensor_to_vec(x.clone());
        let heads = a.forward(x, users);
        let allocs = all_allocations(users, segments);
        let q = tensor_to_vec(heads.q_values(allocation_tensor(&allocs, batch, &d)));
        let logits = tensor_to_vec(heads.proposal_logits);
        let w = a.export();
        for b in 0..batch {
            let entity_rows: Vec<&[f32]> = rows[b * 48..(b + 1) * 48].chunks(8).collect();
            let r = reference::allocator(&w, &entity_rows, users);
            for l in 0..segments {
                for k in 0..users {
                    let got = f64::from(logits[(b * segments + l) * users + k]);
                    assert!(
                        (got - r.logits[l][k]).abs() < 1e-5,
                        "logit {got} vs {}",
                        r.logits[l][k]
                    );
                }
            }
            for (c, alloc) in allocs.iter().enumerate() {
                let alloc: Vec<usize> = alloc.iter().map(|&k| k as usize).collect();
                let expected = r.q(&w, &alloc);
                let got = f64::from(q[b * allocs.len() + c]);
                assert!((got - expected).abs() < 1e-5, "Q {got} vs {expected}");
            }
        }
    }
}
