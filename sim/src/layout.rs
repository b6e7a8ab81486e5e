//! Names resolved to ids once, when a model is loaded: the joints, motors and bodies of each fencer in
//! the canonical order, so the step loop indexes arrays and never looks a name up.

use mujoco_rs::prelude::*;

use crate::error::SimError;
use crate::model::PREFIXES;

/// Each fencer's joints (and its motors, one per joint) in the canonical order.
pub const JOINTS: [&str; 10] = [
    "x_slide",
    "y_slide",
    "shoulder_pan",
    "shoulder_lift",
    "shoulder_turn",
    "upper_arm_roll",
    "elbow_flex",
    "forearm_roll",
    "wrist_flex",
    "wrist_roll",
];
/// Joints (and actions) per fencer.
pub const NJ: usize = JOINTS.len();

/// One fencer's ids.
#[derive(Debug, Clone)]
pub struct FencerIds {
    /// qpos address of each joint, canonical order.
    pub qpos: [usize; NJ],
    /// qvel (dof) address of each joint, canonical order.
    pub dof: [usize; NJ],
    /// Actuator id of each motor, canonical order.
    pub motor: [usize; NJ],
    /// Lower and upper control limits of each motor.
    pub ctrl_range: [[f64; 2]; NJ],
    /// The body that carries the torso geom (and the reference points).
    pub torso_body: usize,
    /// The torso geom, whose centre the observation measures from.
    pub torso_geom: usize,
    /// The sword's tip geom.
    pub tip_geom: usize,
    /// The reference points in observation order: target1, target2, target0 (the shoulders, then the stomach).
    pub target_geoms: [usize; 3],
}

/// A point of a fencer the rules or the observation measure: a geom, a site or a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointRef {
    Geom(usize),
    Site(usize),
    Body(usize),
}

/// The ids of both fencers.
#[derive(Debug, Clone)]
pub struct Layout {
    pub fencers: [FencerIds; 2],
}

impl Layout {
    pub fn resolve(m: &MjModel) -> Result<Layout, SimError> {
        let fencer = |prefix: &str| -> Result<FencerIds, SimError> {
            let mut ids = FencerIds {
                qpos: [0; NJ],
                dof: [0; NJ],
                motor: [0; NJ],
                ctrl_range: [[0.0; 2]; NJ],
                torso_body: 0,
                torso_geom: 0,
                tip_geom: 0,
                target_geoms: [0; 3],
            };
            let ffi = m.ffi();
            for (i, joint) in JOINTS.iter().enumerate() {
                let name = format!("{prefix}{joint}");
                let j = id(m, MjtObjBase::mjOBJ_JOINT, &name)?;
                let a = id(m, MjtObjBase::mjOBJ_ACTUATOR, &name)?;
                // SAFETY: ids come from mj_name2id on this model, so they index its arrays.
                unsafe {
                    ids.qpos[i] = *ffi.jnt_qposadr.add(j) as usize;
                    ids.dof[i] = *ffi.jnt_dofadr.add(j) as usize;
                    ids.ctrl_range[i] = [
                        *ffi.actuator_ctrlrange.add(2 * a),
                        *ffi.actuator_ctrlrange.add(2 * a + 1),
                    ];
                }
                ids.motor[i] = a;
            }
            ids.torso_body = id(m, MjtObjBase::mjOBJ_BODY, &format!("{prefix}torso"))?;
            let geom = |name: &str| id(m, MjtObjBase::mjOBJ_GEOM, &format!("{prefix}{name}"));
            ids.torso_geom = geom("shoulder_pan")?;
            ids.tip_geom = geom("sword_tip")?;
            ids.target_geoms = [geom("target1")?, geom("target2")?, geom("target0")?];
            Ok(ids)
        };
        Ok(Layout {
            fencers: [fencer(PREFIXES[0])?, fencer(PREFIXES[1])?],
        })
    }

    /// Resolves a fencer's point by its unprefixed name: a geom, else a site, else a body.
    pub fn point(m: &MjModel, agent: usize, name: &str) -> Option<PointRef> {
        let full = format!("{}{name}", PREFIXES[agent]);
        if let Some(g) = m.name_to_id(MjtObjBase::mjOBJ_GEOM, &full) {
            return Some(PointRef::Geom(g));
        }
        if let Some(s) = m.name_to_id(MjtObjBase::mjOBJ_SITE, &full) {
            return Some(PointRef::Site(s));
        }
        m.name_to_id(MjtObjBase::mjOBJ_BODY, &full)
            .map(PointRef::Body)
    }
}

fn id(m: &MjModel, kind: MjtObjBase, name: &str) -> Result<usize, SimError> {
    m.name_to_id(kind, name)
        .ok_or_else(|| SimError::MissingName {
            kind: format!("{kind:?}"),
            name: name.to_string(),
        })
}
