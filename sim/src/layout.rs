//! Names resolved to ids once, when a model is loaded: the joints, motors and bodies of each player in
//! the canonical order, so the step loop indexes arrays and never looks a name up.
//!
//! A model's layout is what its players see and do: the observation's size and what it holds (its
//! [`ObservationKind`]) and the action's size (one control per motor). Every buffer of a match, a
//! batch, the engine server and the bindings is sized from it when it is built. Fencing's layout is
//! the 60-value observation of `crate::observation` and the 10 joints of [`JOINTS`]. A model file
//! that follows the naming scheme of docs/sports.md (each player's parts under its prefix, its root
//! body `torso`) gets [`Layout::from_model_file`]: every joint and motor of each player in
//! model order, and an observation derived from them ([`ObservationKind::ModelFile`]).

use mujoco_rs::mujoco_c::mjtJoint;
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

/// One player's joints and motors, in the model's canonical order. A fencer has one motor per
/// one-valued joint, so its action size is its joint count; a model file's player lists every
/// coordinate of its joints (a free joint's 7 positions and 6 velocities, a hinge's one), so its
/// positions, velocities and motors may differ in number.
#[derive(Debug, Clone)]
pub struct PlayerIds {
    /// qpos address of each position coordinate, canonical order.
    pub qpos: Vec<usize>,
    /// qvel (dof) address of each velocity coordinate, canonical order.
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

/// What a model file's observation reads of a player besides its joints: its root and where the
/// root's free joint sits in its coordinates (the only values that are in world axes, so the only
/// ones the mirror turns).
#[derive(Debug, Clone)]
pub struct RootPoints {
    /// The root body (`<prefix>torso`).
    pub body: usize,
    /// The index in `PlayerIds::qpos` and in `PlayerIds::dof` where the root's free joint's values
    /// begin (7 positions: x, y, z, then the orientation quaternion w, x, y, z; 6 velocities: linear
    /// in world axes, then angular in the body's own axes), if the root has one.
    pub free: Option<(usize, usize)>,
}

/// What a model's observation holds, with the ids it reads.
#[derive(Debug, Clone)]
pub enum ObservationKind {
    /// Fencing's 60 values (docs/observation.md): own joints, the time feature, and the vectors
    /// between the swords' tips and the targets, per fencer.
    Fencing { points: [FencerPoints; 2] },
    /// A model file's (docs/observation.md, "Model-file sports"): own joint positions, own joint
    /// velocities, the vector from one's root to the opponent's, in the player's own mirrored frame.
    ModelFile { roots: [RootPoints; 2] },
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
    /// Each player's start positions, one per `PlayerIds::qpos` entry, where the start is the model's
    /// own (a model file's `qpos0`: its bodies where the file places them); `None` for the fencer,
    /// whose start pose is every joint at 0.
    pub home: Option<[Vec<f64>; 2]>,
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
            home: None,
            obs_size: crate::observation::FENCING_OBS_SIZE,
        })
    }

    /// Resolves a model file's layout by the naming scheme: each player's joints are the joints
    /// named under its prefix and its motors the actuators named under it, both in model order; its
    /// root is the body `<prefix>torso`. The players must have the same coordinates and motors in
    /// number (the contract's "same parts"), or one policy could not play either side.
    pub fn from_model_file(m: &MjModel) -> Result<Layout, SimError> {
        let ffi = m.ffi();
        let named = |kind: MjtObjBase, i: usize, prefix: &str| {
            m.id_to_name(kind, i).is_some_and(|n| n.starts_with(prefix))
        };
        let player = |prefix: &str| -> Result<(PlayerIds, RootPoints, Vec<f64>), SimError> {
            let body = id(m, MjtObjBase::mjOBJ_BODY, &format!("{prefix}torso"))?;
            let mut ids = PlayerIds {
                qpos: Vec::new(),
                dof: Vec::new(),
                motor: Vec::new(),
                ctrl_range: Vec::new(),
            };
            let mut home = Vec::new();
            let mut free = None;
            for j in 0..ffi.njnt as usize {
                if !named(MjtObjBase::mjOBJ_JOINT, j, prefix) {
                    continue;
                }
                // SAFETY: j < njnt, and the addresses MuJoCo stores index qpos/qpos0 and qvel.
                unsafe {
                    let kind = *ffi.jnt_type.add(j);
                    let (nq, nv) = match kind {
                        k if k == mjtJoint::mjJNT_FREE as i32 => (7, 6),
                        k if k == mjtJoint::mjJNT_BALL as i32 => (4, 3),
                        _ => (1, 1),
                    };
                    if kind == mjtJoint::mjJNT_FREE as i32
                        && *ffi.jnt_bodyid.add(j) as usize == body
                    {
                        free = Some((ids.qpos.len(), ids.dof.len()));
                    }
                    let (qa, va) = (
                        *ffi.jnt_qposadr.add(j) as usize,
                        *ffi.jnt_dofadr.add(j) as usize,
                    );
                    for k in 0..nq {
                        ids.qpos.push(qa + k);
                        home.push(*ffi.qpos0.add(qa + k));
                    }
                    ids.dof.extend(va..va + nv);
                }
            }
            for a in 0..ffi.nu as usize {
                if !named(MjtObjBase::mjOBJ_ACTUATOR, a, prefix) {
                    continue;
                }
                // SAFETY: a < nu.
                unsafe {
                    ids.ctrl_range.push([
                        *ffi.actuator_ctrlrange.add(2 * a),
                        *ffi.actuator_ctrlrange.add(2 * a + 1),
                    ]);
                }
                ids.motor.push(a);
            }
            Ok((ids, RootPoints { body, free }, home))
        };
        let (left, left_root, left_home) = player(PREFIXES[0])?;
        let (right, right_root, right_home) = player(PREFIXES[1])?;
        let sizes = |p: &PlayerIds| (p.qpos.len(), p.dof.len(), p.motor.len());
        if sizes(&left) != sizes(&right) || left_root.free != right_root.free {
            return Err(SimError::UnevenPlayers {
                left: sizes(&left),
                right: sizes(&right),
            });
        }
        let obs_size = left.qpos.len() + left.dof.len() + 3;
        Ok(Layout {
            players: [left, right],
            observation: ObservationKind::ModelFile {
                roots: [left_root, right_root],
            },
            home: Some([left_home, right_home]),
            obs_size,
        })
    }

    /// Position and velocity coordinates of one player (fencing: 10 and 10).
    pub fn joint_sizes(&self) -> (usize, usize) {
        (self.players[0].qpos.len(), self.players[0].dof.len())
    }

    /// Values in one player's observation.
    pub fn obs_size(&self) -> usize {
        self.obs_size
    }

    /// Values in one player's action: its motor count.
    pub fn action_size(&self) -> usize {
        self.players[0].motor.len()
    }

    /// Each of one player's motors' lower and upper control limits, in action order: the range the
    /// engine clamps a control to, and the bounds of a learner's action space (fencing: [-2, 2]
    /// each; sumo: [-1, 1]). The players are the same parts, so the left player's stand for both.
    pub fn action_bounds(&self) -> &[[f64; 2]] {
        &self.players[0].ctrl_range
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
