//! Each fencer's 60 observation values, in its own frame: the right fencer's world vectors are mirrored
//! (x and y negated, a rotation by pi about the vertical), so one policy can play either side; and a
//! model-file player's values, mirrored the same way. The layouts are documented in docs/observation.md. [`write`] writes the observation a model's
//! [`ObservationKind`] names, into rows of the model's `Layout::obs_size`.

use mujoco_rs::mujoco_c::{mj_objectVelocity, mjtObj};
use mujoco_rs::prelude::*;

use crate::layout::{
    FENCER_NJ as NJ, FencerPoints, Layout, ObservationKind, PlayerIds, RootPoints,
};

/// Values per fencer: fencing's observation size.
pub const FENCING_OBS_SIZE: usize = 60;
// Offsets of the blocks, in order.
/// Where the own joint positions begin (10 values, the canonical joint order).
pub const QPOS: usize = 0;
/// Where the own joint velocities begin (10 values, the same order).
pub const QVEL: usize = QPOS + NJ;
/// The time feature: steps taken divided by the rules' `time_limit`.
pub const TIME: usize = QVEL + NJ;
/// Where the vector from the own torso centre to the own sword tip begins (3 values).
pub const TORSO_TO_TIP: usize = TIME + 1;
/// Where the vectors from the own tip to the opponent's three targets begin (9 values).
pub const TIP_TO_OPPONENT: usize = TORSO_TO_TIP + 3;
/// Where the vectors from the opponent's tip to the own three targets begin (9 values).
pub const OPPONENT_TIP_TO_OWN: usize = TIP_TO_OPPONENT + 9;
/// Where the rates of change (per second) of the 18 target vectors begin (18 values).
pub const RATES: usize = OPPONENT_TIP_TO_OWN + 9;
const _: () = assert!(RATES + 18 == FENCING_OBS_SIZE);

/// Writes both players' observations, each `layout.obs_size()` values. The data's kinematics and
/// body velocities must be current (`mj_kinematics`, `mj_comPos`, `mj_comVel` after the last substep).
pub fn write(
    m: &MjModel,
    d: &MjData<std::sync::Arc<MjModel>>,
    layout: &Layout,
    time: f64,
    out: [&mut [f32]; 2],
) {
    match &layout.observation {
        ObservationKind::Fencing { points } => fencing(m, d, &layout.players, points, time, out),
        ObservationKind::ModelFile { roots } => model_file(d, &layout.players, roots, out),
    }
}

/// A model-file player's values: its joint positions, its joint velocities (both in the layout's
/// order), then the vector from its root to the opponent's root. The right player's world-axis values
/// (its root's position and linear velocity, the vector to the opponent) are mirrored (x and y
/// negated) and its root's orientation is given relative to the turned frame, so a player and its
/// mirror image observe the same values; everything else is in the bodies' own frames already.
fn model_file(
    d: &MjData<std::sync::Arc<MjModel>>,
    players: &[PlayerIds; 2],
    roots: &[RootPoints; 2],
    out: [&mut [f32]; 2],
) {
    let (qpos, qvel, xpos) = (d.qpos(), d.qvel(), d.xpos());
    for (agent, obs) in out.into_iter().enumerate() {
        let ids = &players[agent];
        let (nq, nv) = (ids.qpos.len(), ids.dof.len());
        for (o, a) in obs[..nq].iter_mut().zip(&ids.qpos) {
            *o = qpos[*a] as f32;
        }
        for (o, a) in obs[nq..nq + nv].iter_mut().zip(&ids.dof) {
            *o = qvel[*a] as f32;
        }
        let (me, them) = (xpos[roots[agent].body], xpos[roots[1 - agent].body]);
        for k in 0..3 {
            obs[nq + nv + k] = (them[k] - me[k]) as f32;
        }
        if agent == 1 {
            mirror(obs, roots[1].free, nq, nv);
        }
    }
}

/// Turns the right player's world-axis values into its frame, rotated by pi about the vertical.
fn mirror(obs: &mut [f32], free: Option<(usize, usize)>, nq: usize, nv: usize) {
    if let Some((q, v)) = free {
        for k in [q, q + 1, nq + v, nq + v + 1] {
            obs[k] = -obs[k];
        }
        // The orientation seen from the turned frame: conj(r) * q with r = (0, 0, 0, 1), the turn by
        // pi about z, which maps (w, x, y, z) to (z, y, -x, -w).
        let [w, x, y, z] = [obs[q + 3], obs[q + 4], obs[q + 5], obs[q + 6]];
        obs[q + 3..q + 7].copy_from_slice(&[z, y, -x, -w]);
    }
    let rel = nq + nv;
    obs[rel] = -obs[rel];
    obs[rel + 1] = -obs[rel + 1];
}

/// Fencing's 60 values per fencer.
fn fencing(
    m: &MjModel,
    d: &MjData<std::sync::Arc<MjModel>>,
    players: &[PlayerIds; 2],
    points: &[FencerPoints; 2],
    time: f64,
    out: [&mut [f32]; 2],
) {
    let pos = |g: usize| -> [f64; 3] { d.geom_xpos()[g] };
    let vel = |g: usize| -> [f64; 3] {
        let mut res = [0.0f64; 6];
        // SAFETY: g is a geom id of this model; res holds the 6 values mj_objectVelocity writes.
        unsafe {
            mj_objectVelocity(
                m.ffi(),
                d.ffi(),
                mjtObj::mjOBJ_GEOM as i32,
                g as i32,
                &mut res,
                0,
            )
        };
        [res[3], res[4], res[5]]
    };
    let qpos = d.qpos();
    let qvel = d.qvel();
    for (agent, obs) in out.into_iter().enumerate() {
        let (me, them) = (&points[agent], &points[1 - agent]);
        let joints = &players[agent];
        // The right fencer stands rotated by pi about z: its frame maps world (x, y, z) to (-x, -y, z).
        let s = if agent == 0 { 1.0 } else { -1.0 };
        let mut put = |at: usize, v: [f64; 3]| {
            obs[at] = (s * v[0]) as f32;
            obs[at + 1] = (s * v[1]) as f32;
            obs[at + 2] = v[2] as f32;
        };
        let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let (tip, opp_tip) = (pos(me.tip_geom), pos(them.tip_geom));
        let (tip_v, opp_tip_v) = (vel(me.tip_geom), vel(them.tip_geom));
        put(TORSO_TO_TIP, sub(tip, pos(me.torso_geom)));
        for k in 0..3 {
            let (theirs, mine) = (them.target_geoms[k], me.target_geoms[k]);
            put(TIP_TO_OPPONENT + 3 * k, sub(pos(theirs), tip));
            put(OPPONENT_TIP_TO_OWN + 3 * k, sub(pos(mine), opp_tip));
            // Rates are analytic: the difference of the two points' velocities, so no spike after a reset.
            put(RATES + 3 * k, sub(vel(theirs), tip_v));
            put(RATES + 9 + 3 * k, sub(vel(mine), opp_tip_v));
        }
        for i in 0..NJ {
            obs[QPOS + i] = qpos[joints.qpos[i]] as f32;
            obs[QVEL + i] = qvel[joints.dof[i]] as f32;
        }
        obs[TIME] = time as f32;
    }
}
