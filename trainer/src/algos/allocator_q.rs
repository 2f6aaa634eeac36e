//! Amortized Q-learning for the high-level allocator (ALMA-style, paper §III-B).
//!
//! Every T ticks, for every environment at once:
//!
//! 1. one attention pass of the [`Allocator`] over the global state gives the proposal
//!    logits and the Q head; the candidates are all K^L allocations when K^L ≤ 256 (as on
//!    the device), else the proposal's mode, its single-segment changes and
//!    `proposal_samples` draws from the proposal;
//! 2. the greedy choice is `argmax_b Q_H(s, b) + α(t)·Σ_l C[b_l, l]` with C the
//!    compatibility matrix of the observed positions; with probability ε(t) a uniformly
//!    random allocation is taken instead (ε-greedy);
//! 3. the choice collects the discounted return of the next T ticks
//!    `R = Σ_{j<T} γ^j r̄_{t+j}` (r̄ = the system reward: mean over users of the
//!    normalized RSSI, see [`HighLevel::record`]);
//! 4. when the episodes end (all environments in lockstep), `allocator_epochs` Adam steps
//!    on the episodes' transitions minimise `(Q_H(s, b) − R)² + proposal_coef · (−log π_H(b*|s))`,
//!    b* the greedy choice: Q regresses on the T-tick return, the proposal is trained
//!    toward the chosen allocations. The transitions are then dropped (on-policy: a
//!    checkpoint at an episode boundary loses nothing).
//!
//! α(t) = 1 while fewer than `compat_threshold_episodes` episodes have been played, 0 after
//! (`no-compat`: α ≡ 0). The value stored in the image is α at the end of training.

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::Int;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::path::Path;

use super::common::{clip_grad_norm, scalar};
use crate::checkpoint::CheckpointError;
use crate::envs::reflector::{AllocationRequest, HighLevel, write_state};
use crate::nets::allocator::{Allocator, AllocatorConfig, AllocatorHeads};
use crate::nets::tensor_to_vec;
use tessera_shared::allocation::{
    Allocation as SharedAllocation, BestCandidate, Candidates, enumerable_count, proposal_mode,
};
use tessera_shared::compat::CompatMatrix;
use tessera_shared::limits::MAX_SEGMENTS;
use tessera_shared::obs::ENTITY_FEATURES;

/// How α(t) of the compatibility prior falls over training.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CompatSchedule {
    /// 1 before the threshold, 0 after (the paper's).
    Step,
    /// Linear from 1 at episode 0 to 0 at the threshold.
    Linear,
}

impl CompatSchedule {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Step => "step",
            Self::Linear => "linear",
        }
    }
}

/// The allocator's hyper-parameters.
#[derive(clap::Args, Clone, Debug, PartialEq, serde::Serialize)]
pub struct AllocatorArgs {
    /// Adam learning rate of the allocator.
    #[arg(long, default_value_t = 1e-3)]
    pub allocator_lr: f64,
    /// Adam steps on each batch of finished episodes.
    #[arg(long, default_value_t = 4)]
    pub allocator_epochs: usize,
    /// Weight of the proposal's cross-entropy toward the greedy choices.
    #[arg(long, default_value_t = 0.1)]
    pub proposal_coef: f32,
    /// ε at the start of training.
    #[arg(long, default_value_t = 0.3)]
    pub epsilon_start: f32,
    /// ε after `epsilon_decay_episodes`.
    #[arg(long, default_value_t = 0.02)]
    pub epsilon_end: f32,
    /// Episodes over which ε decays linearly.
    #[arg(long, default_value_t = 1000)]
    pub epsilon_decay_episodes: u64,
    /// The compatibility prior's schedule reaches α = 0 at this many episodes.
    #[arg(long, default_value_t = 1600)]
    pub compat_threshold_episodes: u64,
    /// α(t): `step` (the paper's: 1 before the threshold, 0 after) or `linear` (from 1
    /// down to 0 at the threshold).
    #[arg(long, value_enum, default_value_t = CompatSchedule::Step)]
    pub compat_schedule: CompatSchedule,
    /// Proposal draws added to the candidates when K^L > 256.
    #[arg(long, default_value_t = 32)]
    pub proposal_samples: usize,
}

impl Default for AllocatorArgs {
    fn default() -> Self {
        <Self as clap::FromArgMatches>::from_arg_matches(
            &<Self as clap::Args>::augment_args(clap::Command::new("alloc"))
                .get_matches_from(["alloc"]),
        )
        .expect("defaults parse")
    }
}

/// Every allocation of L segments to K users in the device's order
/// (`tessera_shared::allocation`: index `Σ_l b_l K^l`), or `None` when K^L is too large.
pub fn enumerate_allocations(users: usize, segments: usize) -> Option<Vec<Vec<u8>>> {
    enumerable_count(users, segments)?;
    Some(device_order(users, segments, [0; MAX_SEGMENTS]))
}

fn device_order(users: usize, segments: usize, base: SharedAllocation) -> Vec<Vec<u8>> {
    Candidates::new(users, segments, base).map(|b| b[..segments].to_vec()).collect()
}

/// The candidates the device scores for one state (`tessera_shared::allocation::Candidates`
/// with the proposal's mode as the base): all allocations when K^L ≤ 256, else the mode
/// and its single-segment changes.
pub fn device_candidates(logits: &[f32], users: usize, segments: usize) -> Vec<Vec<u8>> {
    let rows = logits.chunks_exact(users.max(1)).take(segments);
    device_order(users, segments, proposal_mode(rows))
}

/// `[states][candidates][L]` as an Int tensor.
pub fn allocation_tensor(allocs: &[Vec<Vec<u8>>], device: &Device) -> Tensor<3, Int> {
    let (b, c, l) = (allocs.len(), allocs[0].len(), allocs[0][0].len());
    let flat: Vec<i64> = allocs.iter().flatten().flatten().map(|&x| i64::from(x)).collect();
    Tensor::from_data(TensorData::new(flat, [b, c, l]), device)
}

/// The states of `requests` as the allocator's `[batch, K + L, 8]` input.
pub fn entity_tensor(requests: &[AllocationRequest], device: &Device) -> Tensor<3> {
    let e = requests[0].state.users + requests[0].state.segments;
    let mut flat = vec![0.0; requests.len() * e * ENTITY_FEATURES];
    for (r, chunk) in requests.iter().zip(flat.chunks_mut(e * ENTITY_FEATURES)) {
        write_state(&r.state, chunk);
    }
    Tensor::from_data(TensorData::new(flat, [requests.len(), e, ENTITY_FEATURES]), device)
}

/// The greedy decision for every request, the device's rule (`docs/NETWORKS.md`
/// "Decision"): argmax over `candidates[i]` of `Q_H + α Σ_l C[b_l, l]`, from `heads` of
/// the same batch; with the prior (`prior`), among the candidates that meet its coverage
/// rule ([`CompatMatrix::coverage_floor`]) when any does.
pub fn greedy(
    heads: &AllocatorHeads,
    candidates: &[Vec<Vec<u8>>],
    compat: &[&CompatMatrix],
    prior: Option<f32>,
    device: &Device,
) -> Vec<Vec<u8>> {
    let q = tensor_to_vec(heads.q_values(allocation_tensor(candidates, device)));
    let c_n = candidates[0].len();
    candidates
        .iter()
        .enumerate()
        .map(|(i, cands)| {
            let floor = prior.map(|_| compat[i].coverage_floor());
            let mut best = BestCandidate::new();
            for (c, b) in cands.iter().enumerate() {
                let q = q[i * c_n + c];
                match (prior, floor) {
                    (Some(alpha), Some(floor)) => best.consider(
                        c,
                        q + alpha * compat[i].allocation_score(b),
                        compat[i].coverage(b).meets(&floor),
                    ),
                    _ => best.consider(c, q, true),
                }
            }
            cands[best.best().unwrap_or(0)].clone()
        })
        .collect()
}

struct Pending {
    state: Vec<f32>,
    chosen: Vec<u8>,
    greedy: Vec<u8>,
    ret: f32,
    discount: f32,
}

/// The learning high level: an [`Allocator`] trained by amortized Q-learning.
pub struct QAllocator {
    /// The network (on the autodiff device).
    pub net: Allocator,
    optim: ModuleOptimizer,
    args: AllocatorArgs,
    device: Device,
    compat_prior: bool,
    gamma: f32,
    users: usize,
    segments: usize,
    rng: StdRng,
    pending: Vec<Option<Pending>>,
    finished: Vec<Pending>,
    /// Episodes played (all environments).
    pub episodes: u64,
    /// Q loss of the last update.
    pub last_q_loss: f32,
}

impl QAllocator {
    /// A fresh allocator for K users and L segments; `compat_prior` false is `no-compat`.
    pub fn new(
        args: AllocatorArgs,
        compat_prior: bool,
        gamma: f32,
        users: usize,
        segments: usize,
        device: &Device,
    ) -> Self {
        Self {
            net: AllocatorConfig::device().init(device),
            optim: AdamConfig::new().with_epsilon(1e-5).init(),
            args,
            device: device.clone(),
            compat_prior,
            gamma,
            users,
            segments,
            rng: StdRng::seed_from_u64(0),
            pending: Vec::new(),
            finished: Vec::new(),
            episodes: 0,
            last_q_loss: f32::NAN,
        }
    }

    /// α(t) now (0 without the prior): the schedule of [`AllocatorArgs::compat_schedule`].
    pub fn alpha(&self) -> f32 {
        let threshold = self.args.compat_threshold_episodes;
        match (self.compat_prior, self.args.compat_schedule) {
            (false, _) => 0.0,
            (true, CompatSchedule::Step) => f32::from(u8::from(self.episodes < threshold)),
            (true, CompatSchedule::Linear) => {
                (1.0 - self.episodes as f32 / threshold.max(1) as f32).max(0.0)
            }
        }
    }

    /// The prior as the decision uses it: `Some(α)` when the prior is on.
    pub fn prior(&self) -> Option<f32> {
        self.compat_prior.then(|| self.alpha())
    }

    /// ε(t) now.
    pub fn epsilon(&self) -> f32 {
        let a = &self.args;
        let frac = (self.episodes as f32 / a.epsilon_decay_episodes.max(1) as f32).min(1.0);
        a.epsilon_start + frac * (a.epsilon_end - a.epsilon_start)
    }

    fn close_pending(&mut self) {
        let done: Vec<Pending> = self.pending.iter_mut().filter_map(Option::take).collect();
        self.finished.extend(done);
    }

    fn update(&mut self) {
        if self.finished.is_empty() {
            return;
        }
        let b = self.finished.len();
        let e = self.users + self.segments;
        let states: Vec<f32> = self.finished.iter().flat_map(|p| p.state.iter().copied()).collect();
        let chosen: Vec<Vec<Vec<u8>>> =
            self.finished.iter().map(|p| vec![p.chosen.clone()]).collect();
        let greedy: Vec<Vec<Vec<u8>>> =
            self.finished.iter().map(|p| vec![p.greedy.clone()]).collect();
        let returns: Vec<f32> = self.finished.iter().map(|p| p.ret).collect();
        let dev = self.device.clone();
        for _ in 0..self.args.allocator_epochs {
            let x = Tensor::<3>::from_data(
                TensorData::new(states.clone(), [b, e, ENTITY_FEATURES]),
                &dev,
            );
            let heads = self.net.forward(x, self.users);
            let q = heads.q_values(allocation_tensor(&chosen, &dev)).reshape([b]);
            let target = Tensor::<1>::from_data(TensorData::new(returns.clone(), [b]), &dev);
            let q_loss = (q - target).powi_scalar(2).mean();
            let ce = heads.proposal_log_prob(allocation_tensor(&greedy, &dev)).mean().neg();
            let loss = q_loss.clone() + ce.mul_scalar(self.args.proposal_coef);
            let mut grads = loss.backward();
            let mut g = GradientsParams::from_module(&mut grads, &self.net);
            clip_grad_norm(&self.net, &mut g, 1.0);
            self.net = self.optim.step(self.args.allocator_lr, self.net.clone(), g);
            self.last_q_loss = scalar(q_loss);
        }
        self.finished.clear();
    }

    /// Writes the network and its Adam state into `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), CheckpointError> {
        std::fs::create_dir_all(dir)?;
        self.net.clone().save_file(dir.join("allocator.bpk"))?;
        self.optim.save(dir.join("allocator.optim.bpk"))?;
        std::fs::write(dir.join("allocator.txt"), format!("{}\n", self.episodes))?;
        Ok(())
    }

    /// Reads what [`QAllocator::save`] wrote.
    pub fn load(mut self, dir: &Path) -> Result<Self, CheckpointError> {
        self.net = self.net.try_load_file(dir.join("allocator.bpk"))?;
        self.optim = self.optim.load(dir.join("allocator.optim.bpk"))?;
        let text = std::fs::read_to_string(dir.join("allocator.txt"))?;
        self.episodes = text.trim().parse().map_err(|_| CheckpointError::Progress(text))?;
        Ok(self)
    }
}

impl HighLevel for QAllocator {
    fn reseed(&mut self, seed: u64) {
        self.rng = StdRng::seed_from_u64(seed);
    }

    fn allocate(&mut self, requests: &[AllocationRequest], out: &mut [Vec<u8>]) {
        self.close_pending();
        let infer = self.device.clone().without_autodiff();
        let net = self.net.valid();
        let heads = net.forward(entity_tensor(requests, &infer), self.users);
        let logits = tensor_to_vec(heads.proposal_logits.clone());
        let (k, l) = (self.users, self.segments);
        let candidates: Vec<Vec<Vec<u8>>> = (0..requests.len())
            .map(|i| {
                let lg = &logits[i * l * k..(i + 1) * l * k];
                let mut c = device_candidates(lg, k, l);
                if enumerable_count(k, l).is_none() {
                    for _ in 0..self.args.proposal_samples {
                        c.push(
                            (0..l)
                                .map(|s| sample_softmax(&mut self.rng, &lg[s * k..(s + 1) * k]))
                                .collect(),
                        );
                    }
                }
                c
            })
            .collect();
        let compat: Vec<&CompatMatrix> = requests.iter().map(|r| &r.compat).collect();
        let greedy = greedy(&heads, &candidates, &compat, self.prior(), &infer);
        let eps = self.epsilon();
        self.pending.resize_with(requests.len(), || None);
        for (i, (g, slot)) in greedy.into_iter().zip(out.iter_mut()).enumerate() {
            let chosen = if self.rng.random::<f32>() < eps {
                (0..l).map(|_| self.rng.random_range(0..k) as u8).collect()
            } else {
                g.clone()
            };
            let mut state = vec![0.0; (k + l) * ENTITY_FEATURES];
            write_state(&requests[i].state, &mut state);
            self.pending[i] =
                Some(Pending { state, chosen: chosen.clone(), greedy: g, ret: 0.0, discount: 1.0 });
            *slot = chosen;
        }
    }

    fn record(&mut self, system_rewards: &[f32]) {
        for (p, r) in self.pending.iter_mut().zip(system_rewards) {
            if let Some(p) = p {
                p.ret += p.discount * r;
                p.discount *= self.gamma;
            }
        }
    }

    fn episodes_ended(&mut self) {
        self.close_pending();
        self.update();
        self.episodes += self.pending.len() as u64;
    }
}

fn sample_softmax(rng: &mut StdRng, logits: &[f32]) -> u8 {
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let w: Vec<f32> = logits.iter().map(|x| (x - m).exp()).collect();
    let mut u = rng.random::<f32>() * w.iter().sum::<f32>();
    for (k, x) in w.iter().enumerate() {
        if u < *x {
            return k as u8;
        }
        u -= x;
    }
    (logits.len() - 1) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_are_the_devices_in_its_order() {
        let _rng = crate::nets::burn_rng_lock();
        let all = enumerate_allocations(2, 3).expect("8 ≤ 256");
        assert_eq!(all.len(), 8);
        assert_eq!((all[1].clone(), all[2].clone()), (vec![1, 0, 0], vec![0, 1, 0]));
        assert!(enumerate_allocations(8, 4).is_none());
        // K^L = 4096 > 256: the mode (largest logit, lowest index on ties), then every
        // single-segment change.
        let mut logits = vec![0.0f32; 4 * 8];
        logits[3] = 1.0;
        logits[8 + 5] = f32::NAN;
        let c = device_candidates(&logits, 8, 4);
        assert_eq!(c.len(), 1 + 4 * 7);
        assert_eq!(c[0], [3, 0, 0, 0]);
        assert_eq!(c[1], [0, 0, 0, 0]);
    }
}
