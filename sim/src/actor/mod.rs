//! Checkpoint opponents: the deterministic actor network of a stable-baselines3 checkpoint, exported
//! once into a piste actor file (`piste.export_actor`) and evaluated here, in Rust, so
//! self-play costs no Python per step. The file format is documented in docs/checkpoints.md; this
//! module is its reader and must stay in step with `bindings/python/piste/players/actor.py`, its writer.
//!
//! Weights are stored as float32 (exactly torch's parameters). Files of format version 2 and 4 are
//! evaluated in float32, all envs of a share at once, one matrix product per layer; files of version 1
//! keep the float64 evaluation they were recorded with, so a match against one plays the same
//! controls as before. Both are one generic evaluator (`eval`) run in either type. Either way the
//! engine's actions equal SB3's float32 `predict(deterministic=True)` within 1e-5. Version 4 (what
//! the exporter writes) is version 2 plus the policy's action distribution, which a sampled player
//! draws from (`distribution`); version 3 is the options (DAC) file of `options`.
//!
//! - `format`: the bytes: magic, versions, caps, the bounds-checked reader, the shared sections.
//! - `network`: one network (versions 1, 2, 4): its layers, output mapping and evaluation.
//! - `eval`: the evaluator, generic over float32 and float64.
//! - `distribution`: version 4's action distributions and their sampler.
//! - `options`: options files (version 3), a DAC policy's networks and its option choice.
//! - `policy`: both as opponents the engine plays (`crate::opponent::Policy`).

mod distribution;
mod eval;
mod format;
mod network;
mod options;
mod policy;

pub use distribution::{Distribution, NoDistribution, standard_normals};
pub use format::{FORMAT_VERSION, SUFFIX, has_magic, is_options_file};
pub use network::{Actor, Op, Output};
pub use options::{Choice, OptionsActor};
pub use policy::{ActorPolicy, OptionsPolicy};
