//! What the referee reads from the physics each step. The engine implements it; the referee
//! alone (`piste rules run`) has none, and its shaped terms are then 0.

use crate::PointId;
use crate::agent::Agent;

/// The bodies as the engine measures them after a step's physics.
pub trait Measure {
    /// World position of fencer `owner`'s point `p` (x across the piste, y along it, z up).
    fn point(&self, owner: Agent, p: PointId) -> [f64; 3];
    /// The controls that fencer applied this step (clamped), 10 for foil.
    fn action(&self, agent: Agent) -> &[f64];
}
