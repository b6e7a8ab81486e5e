//! piste's shared-memory transport: the engine as its own process (`piste-engine`), serving
//! learners through iceoryx2 zero-copy publish-subscribe in lockstep. Payload layouts are declared
//! once in [`protocol`]; [`server`] hosts a `Batch`; [`client`] is the learner's side, used by the
//! Python bindings. See docs/shm.md.

pub mod client;
pub mod error;
pub mod meta;
pub mod names;
pub mod pages;
pub mod protocol;
pub mod server;

pub use client::{Client, Side};
pub use error::IpcError;
pub use meta::Meta;
pub use protocol::{ErrorCode, ResultLayout};
pub use server::{OnLearnerDeath, Server, ServerArgs, Stop};
