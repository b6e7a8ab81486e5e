//! Physics-only access to a sport's arena: raw controls for both fencers, joint states in the canonical
//! order, no referee. Model authors and the physics oracle use it; a `Match` is built on top of it.

use std::sync::Arc;

use mujoco_rs::mujoco_c::{mj_forward, mj_resetData, mj_step1, mj_step2};
use mujoco_rs::prelude::*;

use crate::layout::NJ;
use crate::model::SportModel;

/// Physics steps per env step: one env step is 5 x 0.01 s = 0.05 s.
pub const FRAME_SKIP: usize = 5;

/// One arena's physics state.
pub struct Arena {
    model: Arc<SportModel>,
    data: MjData<Arc<MjModel>>,
}

impl std::fmt::Debug for Arena {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Arena")
            .field("sport", &self.model.sport)
            .finish_non_exhaustive()
    }
}

impl Arena {
    /// A fresh arena in the model's initial state (every joint at 0).
    pub fn new(model: Arc<SportModel>) -> Arena {
        let data = MjData::new(model.mj.clone());
        let mut arena = Arena { model, data };
        arena.reset();
        arena
    }

    pub fn model(&self) -> &Arc<SportModel> {
        &self.model
    }

    /// Back to the initial state; the solver's warm start is cleared too.
    pub fn reset(&mut self) {
        // SAFETY: model and data belong together (the data was made from this model).
        unsafe {
            mj_resetData(self.model.mj.ffi(), self.data.ffi_mut());
            mj_forward(self.model.mj.ffi(), self.data.ffi_mut());
        }
    }

    /// Sets both fencers' controls (clamped to each motor's range, as MuJoCo does) and runs one physics step.
    /// The caller has checked that the values are finite.
    pub fn set_controls(&mut self, controls: [&[f64]; 2]) {
        let ctrl = self.data.ctrl_mut();
        for (agent, values) in controls.iter().enumerate() {
            let ids = &self.model.layout.fencers[agent];
            for i in 0..NJ {
                let [lo, hi] = ids.ctrl_range[i];
                ctrl[ids.motor[i]] = values[i].clamp(lo, hi);
            }
        }
    }

    /// One physics step (0.01 s) with the controls in place. MuJoCo's step is split in two: the
    /// second half (actuation, constraints, integration) runs first, then the first half of the next
    /// step (kinematics, collision, velocities) on the new state. The sequence is the same as repeated
    /// `mj_step`, but after each call positions, contacts and body velocities describe the state the
    /// step ended in, so events, rewards and observations need no extra forward pass.
    pub fn physics_step(&mut self) {
        // SAFETY: model and data belong together; every state change (reset, set_joint_state) ends
        // with a forward pass, so the first half is always current when the second half runs.
        unsafe {
            mj_step2(self.model.mj.ffi(), self.data.ffi_mut());
            mj_step1(self.model.mj.ffi(), self.data.ffi_mut());
        }
    }

    /// One env step: the controls held for `FRAME_SKIP` physics steps. Panics if a slice is shorter than 10.
    pub fn step_controls(&mut self, left: &[f64], right: &[f64]) {
        self.set_controls([left, right]);
        for _ in 0..FRAME_SKIP {
            self.physics_step();
        }
    }

    /// A fencer's joint positions in the canonical order.
    pub fn joint_positions(&self, agent: usize) -> [f64; NJ] {
        let q = self.data.qpos();
        self.model.layout.fencers[agent].qpos.map(|a| q[a])
    }

    /// A fencer's joint velocities in the canonical order.
    pub fn joint_velocities(&self, agent: usize) -> [f64; NJ] {
        let v = self.data.qvel();
        self.model.layout.fencers[agent].dof.map(|a| v[a])
    }

    /// Sets a fencer's joint positions and velocities (canonical order). The solver's warm start is kept,
    /// so restarting from a recorded state continues as the engine's own previous step would.
    pub fn set_joint_state(&mut self, agent: usize, positions: &[f64; NJ], velocities: &[f64; NJ]) {
        let ids = self.model.layout.fencers[agent].clone();
        let q = self.data.qpos_mut();
        for i in 0..NJ {
            q[ids.qpos[i]] = positions[i];
        }
        let v = self.data.qvel_mut();
        for i in 0..NJ {
            v[ids.dof[i]] = velocities[i];
        }
        // SAFETY: model and data belong together. mj_forward leaves qacc_warmstart untouched.
        unsafe { mj_forward(self.model.mj.ffi(), self.data.ffi_mut()) }
    }

    /// Recomputes everything derived from the state (after writing qpos, qvel or the like directly).
    pub fn forward(&mut self) {
        // SAFETY: model and data belong together.
        unsafe { mj_forward(self.model.mj.ffi(), self.data.ffi_mut()) }
    }

    pub fn data(&self) -> &MjData<Arc<MjModel>> {
        &self.data
    }

    pub fn data_mut(&mut self) -> &mut MjData<Arc<MjModel>> {
        &mut self.data
    }
}
