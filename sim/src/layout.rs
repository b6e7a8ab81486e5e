//! Names resolved to ids once, when a model is loaded: the joints, motors and bodies of each player in
//! the canonical order, so the step loop indexes arrays and never looks a name up.
//!
//! A model's layout is what its players see and do: the observation's size and what it holds (its
//! [`ObservationKind`]) and the action's size (one control per motor). Every buffer of a match, a
//! batch, the engine server and the bindings is sized from it when it is built. Fencing's layout is
//! the 60-value observation of `crate::observation` and the 10 joints of [`JOINTS`]; a model whose
//! players are other bodies gets a kind of its own here, its sizes derived from its model.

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
/// Joints (and actions) per fencer: fencing's action size.
pub const FENCER_NJ: usize = JOINTS.len();

/// One player's joints and motors, in the model's canonical order: one motor per joint, so the
/// action size is the joint count.
#[derive(Debug, Clone)]
pub struct PlayerIds {
    /// qpos address of each joint, canonical order.
    pub qpos: Vec<usize>,
    /// qvel (dof) address of each joint, canonical order.
    pub dof: Vec<usize>,
    /// Actuator id of each motor, canonical order.
    pub motor: Vec<usize>,
    /// Lower and upper control limits of each motor.
    pub ctrl_range: Vec<[f64; 2]>,
}

/// The points of a fencer that fencing's observation measures.
#[derive(Debug, Clone)]
pub struct FencerPoints {
    /// The body that carries the torso geom (and the reference points).
    pub torso_body: usize,
    /// The torso geom, whose centre the observation measures from.
    pub torso_geom: usize,
    /// The sword's tip geom.
    pub tip_geom: usize,
    /// The reference points in observation order: target1, target2, target0 (the shoulders, then the stomach).
    pub target_geoms: [usize; 3],
}

/// What a model's observation holds, with the ids it reads.
#[derive(Debug, Clone)]
pub enum ObservationKind {
    /// Fencing's 60 values (docs/observation.md): own joints, the time feature, and the vectors
    /// between the swords' tips and the targets, per fencer.
    Fencing { points: [FencerPoints; 2] },
}

/// A point of a player the rules or the observation measure: a geom, a site or a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointRef {
    Geom(usize),
    Site(usize),
    Body(usize),
}

/// The ids of both players and the sizes of what each observes and does.
#[derive(Debug, Clone)]
pub struct Layout {
    /// Each player's joints and motors, in agent order.
    pub players: [PlayerIds; 2],
    /// What the observation holds.
    pub observation: ObservationKind,
    obs_size: usize,
}

impl Layout {
    /// Resolves the fencer model's layout: both fencers' [`JOINTS`] and motors, and the points
    /// fencing's observation measures.
    pub fn resolve(m: &MjModel) -> Result<Layout, SimError> {
        let player = |prefix: &str| -> Result<PlayerIds, SimError> {
            let mut ids = PlayerIds {
                qpos: Vec::with_capacity(JOINTS.len()),
                dof: Vec::with_capacity(JOINTS.len()),
                motor: Vec::with_capacity(JOINTS.len()),
                ctrl_range: Vec::with_capacity(JOINTS.len()),
            };
            let ffi = m.ffi();
            for joint in JOINTS {
                let name = format!("{prefix}{joint}");
                let j = id(m, MjtObjBase::mjOBJ_JOINT, &name)?;
                let a = id(m, MjtObjBase::mjOBJ_ACTUATOR, &name)?;
                // SAFETY: ids come from mj_name2id on this model, so they index its arrays.
                unsafe {
                    ids.qpos.push(*ffi.jnt_qposadr.add(j) as usize);
                    ids.dof.push(*ffi.jnt_dofadr.add(j) as usize);
                    ids.ctrl_range.push([
                        *ffi.actuator_ctrlrange.add(2 * a),
                        *ffi.actuator_ctrlrange.add(2 * a + 1),
                    ]);
                }
                ids.motor.push(a);
            }
            Ok(ids)
        };
        let points = |prefix: &str| -> Result<FencerPoints, SimError> {
            let geom = |name: &str| id(m, MjtObjBase::mjOBJ_GEOM, &format!("{prefix}{name}"));
            Ok(FencerPoints {
                torso_body: id(m, MjtObjBase::mjOBJ_BODY, &format!("{prefix}torso"))?,
                torso_geom: geom("shoulder_pan")?,
                tip_geom: geom("sword_tip")?,
                target_geoms: [geom("target1")?, geom("target2")?, geom("target0")?],
            })
        };
        Ok(Layout {
            players: [player(PREFIXES[0])?, player(PREFIXES[1])?],
            observation: ObservationKind::Fencing {
                points: [points(PREFIXES[0])?, points(PREFIXES[1])?],
            },
            obs_size: crate::observation::FENCING_OBS_SIZE,
        })
    }

    /// Values in one player's observation.
    pub fn obs_size(&self) -> usize {
        self.obs_size
    }

    /// Values in one player's action: its motor count.
    pub fn action_size(&self) -> usize {
        self.players[0].motor.len()
    }

    /// Resolves a player's point by its unprefixed name: a geom, else a site, else a body.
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
