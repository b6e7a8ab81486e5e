//! Physics-only access to a sport's arena: raw controls for both fencers, joint states in the canonical
//! order, no referee. Model authors and the physics oracle use it; a `Match` is built on top of it.

use std::sync::Arc;

use mujoco_rs::mujoco_c::{mj_forward, mj_resetData, mj_step, mj_step1, mj_step2, mjtIntegrator};
use mujoco_rs::prelude::*;

use crate::model::SportModel;

/// Physics steps per env step: one env step is 5 x 0.01 s = 0.05 s.
pub const FRAME_SKIP: usize = 5;

/// One arena's physics state.
pub struct Arena {
    model: Arc<SportModel>,
    data: MjData<Arc<MjModel>>,
    /// The model integrates by RK4 (read once from its `<option>`).
    rk4: bool,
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
        let rk4 = model.mj.ffi().opt.integrator == mjtIntegrator::mjINT_RK4 as i32;
        let mut arena = Arena { model, data, rk4 };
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

    /// Sets both players' controls (clamped to each motor's range, as MuJoCo does), one value per
    /// motor (`SportModel::action_size`; a longer slice's extra values are not read, a shorter one
    /// sets only its own). The caller has checked that the values are finite.
    pub fn set_controls(&mut self, controls: [&[f64]; 2]) {
        let ctrl = self.data.ctrl_mut();
        for (agent, values) in controls.iter().enumerate() {
            let ids = &self.model.layout.players[agent];
            for ((motor, [lo, hi]), v) in ids.motor.iter().zip(&ids.ctrl_range).zip(*values) {
                ctrl[*motor] = v.clamp(*lo, *hi);
            }
        }
    }

    /// One physics step (0.01 s) with the controls in place, by the integrator the model's `<option>`
    /// sets. After each call positions, contacts and body velocities describe the state the step
    /// ended in, so events, rewards and observations need no extra forward pass.
    ///
    /// Euler and the implicit integrators split MuJoCo's step in two: the second half (actuation,
    /// constraints, integration) runs first, then the first half of the next step (kinematics,
    /// collision, velocities) on the new state, the same sequence as repeated `mj_step` at no extra
    /// cost. RK4 has no second half of its own (`mj_step2` integrates by Euler), so an RK4 model
    /// takes a whole `mj_step` and then the first half on the state it reached.
    pub fn physics_step(&mut self) {
        // SAFETY: model and data belong together; every state change (reset, set_joint_state) ends
        // with a forward pass, so the first half is always current when the second half runs.
        unsafe {
            if self.rk4 {
                mj_step(self.model.mj.ffi(), self.data.ffi_mut());
            } else {
                mj_step2(self.model.mj.ffi(), self.data.ffi_mut());
            }
            mj_step1(self.model.mj.ffi(), self.data.ffi_mut());
        }
    }

    /// One env step: the controls held for `FRAME_SKIP` physics steps.
    pub fn step_controls(&mut self, left: &[f64], right: &[f64]) {
        self.set_controls([left, right]);
        for _ in 0..FRAME_SKIP {
            self.physics_step();
        }
    }

    /// A player's joint positions in the canonical order.
    pub fn joint_positions(&self, agent: usize) -> Vec<f64> {
        let q = self.data.qpos();
        self.model.layout.players[agent]
            .qpos
            .iter()
            .map(|a| q[*a])
            .collect()
    }

    /// A player's joint velocities in the canonical order.
    pub fn joint_velocities(&self, agent: usize) -> Vec<f64> {
        let v = self.data.qvel();
        self.model.layout.players[agent]
            .dof
            .iter()
            .map(|a| v[*a])
            .collect()
    }

    /// Sets a player's joint positions and velocities (canonical order, one value per joint: a
    /// longer slice's extra values are not read). The solver's warm start is kept, so restarting from
    /// a recorded state continues as the engine's own previous step would.
    pub fn set_joint_state(&mut self, agent: usize, positions: &[f64], velocities: &[f64]) {
        let ids = &self.model.layout.players[agent];
        let q = self.data.qpos_mut();
        for (a, x) in ids.qpos.iter().zip(positions) {
            q[*a] = *x;
        }
        let v = self.data.qvel_mut();
        for (a, x) in ids.dof.iter().zip(velocities) {
            v[*a] = *x;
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
