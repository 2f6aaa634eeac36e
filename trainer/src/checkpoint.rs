//! Checkpoints of a [`Learner`]: every network and its Adam state in burn's burnpack
//! format, plus the progress counters, in one directory.
//!
//! Layout: `actor_{a}.bpk`, `actor_{a}.optim.bpk` per agent, `critic.bpk`,
//! `critic.optim.bpk`, `progress.txt` (`iteration global_step`), and with the fused
//! update `actor_{a}.adam.bin` and `critic.adam.bin`: their Adam moments
//! ([`FUSED_ADAM_MAGIC`], the step count as `u32`, the parameter count as `u64`, then both
//! moment vectors as `f32`, all little-endian). Loading needs
//! networks of the same shapes to load into (built from the same configs); parameter ids
//! are restored from the file, so the optimizer state finds its parameters again.

use core::fmt;
use std::fs;
use std::path::Path;

use burn::module::Module;
use burn::store::RecordError;

use crate::algos::ppo::Learner;
use crate::algos::ppo::fused_actors::FusedActorsLearner;
use crate::algos::ppo::fused_critic::FusedCriticLearner;
use crate::nets::critic::Critic;
use crate::nets::fused::actor::FusedActor;
use crate::nets::fused::adam::Adam;

/// Why a checkpoint could not be written or read.
#[derive(Debug)]
pub enum CheckpointError {
    /// Reading or writing a file failed.
    Io(std::io::Error),
    /// A burnpack record failed to save, load or apply (e.g. a shape mismatch).
    Record(RecordError),
    /// `progress.txt` is not two integers.
    Progress(String),
    /// An `*.adam.bin` file is not the fused update's Adam state for its network (or only
    /// some networks have one).
    FusedAdam(String),
    /// The checkpoint holds a different number of actors than the template.
    Agents {
        /// Actors in the template.
        expected: usize,
        /// Actor files found.
        found: usize,
    },
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io(e) => write!(f, "checkpoint I/O: {e}"),
            Self::Record(e) => write!(f, "checkpoint record: {e}"),
            Self::Progress(s) => {
                write!(f, "checkpoint progress.txt is not `iteration global_step`: {s:?}")
            }
            Self::FusedAdam(why) => write!(f, "checkpoint fused Adam state: {why}"),
            Self::Agents { expected, found } => {
                write!(
                    f,
                    "checkpoint has {found} actors, the networks to load into have {expected}"
                )
            }
        }
    }
}

impl core::error::Error for CheckpointError {}

impl From<std::io::Error> for CheckpointError {
    fn from(e: std::io::Error) -> Self {
        Self::Io(e)
    }
}

impl From<RecordError> for CheckpointError {
    fn from(e: RecordError) -> Self {
        Self::Record(e)
    }
}

const PROGRESS: &str = "progress.txt";
const FUSED_ADAM: &str = "critic.adam.bin";

fn actor_adam_file(a: usize) -> String {
    format!("actor_{a}.adam.bin")
}

/// Writes `bytes` to `dir/name`, or removes a stale `dir/name` when there are none.
fn write_or_remove(dir: &Path, name: &str, bytes: Option<Vec<u8>>) -> std::io::Result<()> {
    let path = dir.join(name);
    match bytes {
        Some(bytes) => fs::write(path, bytes),
        None if path.exists() => fs::remove_file(path),
        None => Ok(()),
    }
}
/// The first bytes of `critic.adam.bin` (format version 1).
pub const FUSED_ADAM_MAGIC: &[u8; 8] = b"TSADAM01";

fn fused_adam_bytes(adam: &Adam) -> Vec<u8> {
    let mut out = FUSED_ADAM_MAGIC.to_vec();
    out.extend_from_slice(&(adam.time as u32).to_le_bytes());
    out.extend_from_slice(&(adam.moment_1.len() as u64).to_le_bytes());
    for x in adam.moment_1.iter().chain(&adam.moment_2) {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

/// The Adam state in `bytes` for a critic of `params` parameters.
fn fused_adam_from_bytes(bytes: &[u8], params: usize) -> Result<Adam, CheckpointError> {
    let bad = |why: String| Err(CheckpointError::FusedAdam(why));
    let Some(body) = bytes.strip_prefix(FUSED_ADAM_MAGIC.as_slice()) else {
        return bad("does not start with the format's magic (TSADAM01)".into());
    };
    if body.len() < 12 {
        return bad(format!("truncated header ({} bytes)", bytes.len()));
    }
    let time = u32::from_le_bytes(body[..4].try_into().expect("4 bytes"));
    let len = u64::from_le_bytes(body[4..12].try_into().expect("8 bytes"));
    if len != params as u64 {
        return bad(format!("holds {len} parameters, the critic has {params}"));
    }
    let moments = &body[12..];
    if moments.len() != 8 * params {
        return bad(format!("{} bytes of moments, expected {}", moments.len(), 8 * params));
    }
    let floats: Vec<f32> = moments
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
        .collect();
    let Ok(time) = i32::try_from(time) else {
        return bad(format!("step count {time} out of range"));
    };
    let mut adam = Adam::new(params, 1e-5);
    adam.time = time;
    adam.moment_1.copy_from_slice(&floats[..params]);
    adam.moment_2.copy_from_slice(&floats[params..]);
    Ok(adam)
}

/// Writes `learner` into `dir` (created if missing; existing files are replaced).
pub fn save<C: Critic>(learner: &Learner<C>, dir: &Path) -> Result<(), CheckpointError> {
    fs::create_dir_all(dir)?;
    for (a, (actor, optim)) in learner.actors.iter().zip(&learner.actor_optimizers).enumerate() {
        actor.clone().save_file(dir.join(format!("actor_{a}.bpk")))?;
        optim.save(dir.join(format!("actor_{a}.optim.bpk")))?;
    }
    learner.critic.clone().save_file(dir.join("critic.bpk"))?;
    learner.critic_optimizer.save(dir.join("critic.optim.bpk"))?;
    write_or_remove(
        dir,
        FUSED_ADAM,
        learner.fused_critic.as_ref().map(|f| fused_adam_bytes(&f.adam)),
    )?;
    for a in 0..learner.actors.len() {
        let adam = learner.fused_actors.as_ref().map(|f| fused_adam_bytes(&f.adams[a]));
        write_or_remove(dir, &actor_adam_file(a), adam)?;
    }
    fs::write(dir.join(PROGRESS), format!("{} {}\n", learner.iteration, learner.global_step))?;
    Ok(())
}

/// Reads a checkpoint from `dir` into `template`, a learner whose networks have the
/// checkpoint's shapes (its weights and optimizer state are replaced).
pub fn load<C: Critic>(template: Learner<C>, dir: &Path) -> Result<Learner<C>, CheckpointError> {
    let found = (0..).take_while(|a| dir.join(format!("actor_{a}.bpk")).exists()).count();
    if found != template.actors.len() {
        return Err(CheckpointError::Agents { expected: template.actors.len(), found });
    }
    let progress = fs::read_to_string(dir.join(PROGRESS))?;
    let parsed: Vec<u64> = progress.split_whitespace().filter_map(|s| s.parse().ok()).collect();
    let [iteration, global_step] = parsed[..] else {
        return Err(CheckpointError::Progress(progress));
    };
    let mut actors = Vec::with_capacity(found);
    let mut actor_optimizers = Vec::with_capacity(found);
    for (a, (actor, optim)) in
        template.actors.into_iter().zip(template.actor_optimizers).enumerate()
    {
        actors.push(actor.try_load_file(dir.join(format!("actor_{a}.bpk")))?);
        actor_optimizers.push(optim.load(dir.join(format!("actor_{a}.optim.bpk")))?);
    }
    let critic = template.critic.try_load_file(dir.join("critic.bpk"))?;
    let fused_critic = match (dir.join(FUSED_ADAM).exists(), critic.to_fused()) {
        (true, Some(fused)) => {
            let adam = fused_adam_from_bytes(&fs::read(dir.join(FUSED_ADAM))?, fused.params.len())?;
            Some(FusedCriticLearner::with_adam(fused, adam))
        }
        (true, None) => {
            return Err(CheckpointError::FusedAdam(
                "this kind of critic has no fused update".into(),
            ));
        }
        (false, _) => None,
    };
    let actor_adams = (0..actors.len()).filter(|&a| dir.join(actor_adam_file(a)).exists()).count();
    let fused_actors = if actor_adams == 0 {
        None
    } else if actor_adams < actors.len() {
        return Err(CheckpointError::FusedAdam(format!(
            "{actor_adams} of {} actors have an actor_{{a}}.adam.bin",
            actors.len()
        )));
    } else {
        let fused: Vec<FusedActor> = actors.iter().map(FusedActor::from_burn).collect();
        let adams = fused
            .iter()
            .enumerate()
            .map(|(a, f)| fused_adam_from_bytes(&fs::read(dir.join(actor_adam_file(a)))?, f.len()))
            .collect::<Result<Vec<_>, _>>()?;
        Some(FusedActorsLearner::with_adams(fused, adams))
    };
    Ok(Learner {
        actors,
        actor_optimizers,
        critic,
        critic_optimizer: template.critic_optimizer.load(dir.join("critic.optim.bpk"))?,
        fused_critic,
        fused_actors,
        iteration,
        global_step,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algos::common::clip_grad_norm;
    use crate::algos::ppo::smoke;
    use crate::nets::tensor_to_vec;
    use burn::optim::GradientsParams;
    use burn::prelude::*;

    /// One more Adam step on a fixed loss; returns the updated actor's mean on a probe.
    fn one_more_step<C: Critic>(mut learner: Learner<C>, device: &Device) -> Vec<f32> {
        let probe = Tensor::<2>::from_data([[0.3f32, -0.4, 1.5], [1.0, 0.0, -3.0]], device);
        let loss = learner.actors[0].mean(probe.clone()).square().sum();
        let mut grads = GradientsParams::from_grads(loss.backward(), &learner.actors[0]);
        clip_grad_norm(&learner.actors[0], &mut grads, 10.0);
        let actor = learner.actor_optimizers[0].step(1e-3, learner.actors[0].clone(), grads);
        tensor_to_vec(actor.mean(probe))
    }

    #[test]
    fn round_trip_restores_networks_optimizer_state_and_progress() {
        let _rng = crate::nets::burn_rng_lock();
        let device = Device::flex().autodiff();
        let (trained, _) = smoke::run(smoke::learner(&device, 2), &device);
        let dir = std::env::temp_dir().join(format!("tessera-ckpt-{}", std::process::id()));
        save(&trained, &dir).expect("save");

        // Load into networks initialised differently, with fresh optimizers.
        let loaded = load(smoke::learner(&device, 99), &dir).expect("load");
        assert_eq!(
            (loaded.iteration, loaded.global_step),
            (trained.iteration, trained.global_step)
        );
        let probe = Tensor::<2>::from_data([[0.6f32, 0.8, -1.0]], &device);
        assert_eq!(
            tensor_to_vec(loaded.actors[0].mean(probe.clone())),
            tensor_to_vec(trained.actors[0].mean(probe.clone()))
        );
        assert_eq!(loaded.actors[0].log_std(), trained.actors[0].log_std());
        assert_eq!(
            tensor_to_vec(loaded.critic.values(probe.clone())),
            tensor_to_vec(trained.critic.values(probe))
        );

        // Adam's moments came back too: the next step matches the uninterrupted run's,
        // and differs from what a fresh optimizer would do.
        let continued = one_more_step(trained.clone(), &device);
        assert_eq!(one_more_step(loaded, &device), continued);
        let mut fresh = trained;
        fresh.actor_optimizers = vec![burn::optim::AdamConfig::new().with_epsilon(1e-5).init()];
        assert_ne!(one_more_step(fresh, &device), continued);

        // A template with the wrong number of agents is refused.
        let mut two = smoke::learner(&device, 3);
        two.actors.push(two.actors[0].clone());
        assert!(matches!(load(two, &dir), Err(CheckpointError::Agents { expected: 2, found: 1 })));
        fs::remove_dir_all(&dir).expect("clean up");
    }

    #[test]
    fn the_fused_adam_file_round_trips_and_a_damaged_one_is_refused_with_the_reason() {
        let mut adam = Adam::new(3, 1e-5);
        adam.step(1e-2, &mut [1.0, 2.0, 3.0], &[0.5, -1.0, 1e-9]);
        adam.step(1e-2, &mut [1.0, 2.0, 3.0], &[0.25, 2.0, -3.0]);
        let bytes = fused_adam_bytes(&adam);
        assert_eq!(bytes.len(), 8 + 4 + 8 + 2 * 3 * 4);
        assert_eq!(fused_adam_from_bytes(&bytes, 3).expect("reads back"), adam);
        let why = |bytes: &[u8], params: usize| match fused_adam_from_bytes(bytes, params) {
            Err(CheckpointError::FusedAdam(why)) => why,
            other => panic!("{other:?}"),
        };
        assert!(why(&bytes, 4).contains("holds 3 parameters, the critic has 4"));
        assert!(why(&bytes[..bytes.len() - 1], 3).contains("bytes of moments"));
        assert!(why(&bytes[..10], 3).contains("truncated header"));
        let mut wrong = bytes.clone();
        wrong[0] = b'X';
        assert!(why(&wrong, 3).contains("magic"));
    }
}
