//! The sports' MuJoCo models. Fencing's: one fencer definition placed twice in one arena, with the
//! contact pairs each sport's targets need, generated from the templates in `sim/models/` so the
//! fencer exists once in the source. Sumo's: a model file (`sim/models/sumo.xml`) that follows the
//! naming scheme of a model file (docs/sports.md), embedded as it is. A rule file can also name a
//! model file of its own by its path (`model "pushers.xml"`); the rule set carries its text. The
//! MJCF text is what the model hash covers.

use std::sync::Arc;

use mujoco_rs::prelude::*;
use sha2::{Digest, Sha256};

use crate::error::SimError;
use crate::layout::Layout;

const ARENA: &str = include_str!("../models/arena.xml");
const FENCER: &str = include_str!("../models/fencer.xml");
const MOTORS: &str = include_str!("../models/fencer_motors.xml");
const FOIL_PAIRS: &str = include_str!("../models/foil_pairs.xml");
const SUMO: &str = include_str!("../models/sumo.xml");

/// The fencers' name prefixes in the model, in agent order (left = agent 0, right = agent 1).
pub const PREFIXES: [&str; 2] = ["left/", "right/"];

/// Every fencing motor's control range (`sim/models/arena.xml`, the `fencer` motor class).
pub const FENCING_CONTROL_RANGE: [f64; 2] = [-2.0, 2.0];

/// The models piste ships, by the name a rule file gives.
pub const SPORT_MODELS: [&str; 4] = ["foil", "epee", "sabre", "sumo"];

/// The shipped models that are model files (the naming scheme of docs/sports.md), with the name of
/// their players' bodies: their layout is read from the file by the naming scheme.
const MODEL_FILES: [(&str, &str, &str); 1] = [("sumo", SUMO, "ant")];

/// Geoms of a fencer that an épée tip can touch: the whole body (the guard, `sword_handle`, is not target).
const EPEE_TARGETS: [&str; 16] = [
    "x_slide",
    "y_slide",
    "shoulder_pan",
    "shoulder_lift",
    "shoulder_turn",
    "upper_arm_roll",
    "upper_arm",
    "elbow_flex",
    "forearm_roll",
    "forearm",
    "wrist_flex",
    "hat",
    "l_eye",
    "r_eye",
    "l_eye_pin",
    "r_eye_pin",
];
/// Geoms above a sabreur's waist: torso, arms and head.
const SABRE_TARGETS: [&str; 14] = [
    "shoulder_pan",
    "shoulder_lift",
    "shoulder_turn",
    "upper_arm_roll",
    "upper_arm",
    "elbow_flex",
    "forearm_roll",
    "forearm",
    "wrist_flex",
    "hat",
    "l_eye",
    "r_eye",
    "l_eye_pin",
    "r_eye_pin",
];

/// The model a player's bodies are: what a policy trained on one sport needs to play another. Rule
/// files whose arenas place the same bodies (foil, épée, sabre and their variants all place the
/// fencer) share it, so their players accept each other; an actor file records it (docs/checkpoints.md).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlayerModel {
    /// The bodies' model name (`fencer`).
    pub name: String,
    /// sha256 of the bodies' definition (the fencer's templates), hex.
    pub sha256: String,
}

impl PlayerModel {
    /// The fencer's: every shipped sport's players.
    pub fn fencer() -> PlayerModel {
        let mut h = Sha256::new();
        h.update(FENCER.as_bytes());
        h.update(MOTORS.as_bytes());
        PlayerModel {
            name: "fencer".to_string(),
            sha256: crate::replay::hex(&h.finalize()),
        }
    }

    /// A model file's players: named for their bodies (`ant`), identified by the file's sha256, since
    /// the file holds both the bodies and the arena they were trained in.
    pub fn model_file(bodies: &str, xml: &str) -> PlayerModel {
        PlayerModel {
            name: bodies.to_string(),
            sha256: crate::replay::hex(&Sha256::digest(xml.as_bytes())),
        }
    }
}

/// A compiled sport model, shared by every match that plays it.
#[derive(Debug)]
pub struct SportModel {
    /// The name the rule file gives (`foil`, `epee`, `sabre`, `sumo`).
    pub sport: String,
    /// The generated MJCF text.
    pub xml: String,
    /// sha256 of `xml`.
    pub hash: [u8; 32],
    /// The compiled model; one `MjData` per match refers to it.
    pub mj: Arc<MjModel>,
    /// Ids and addresses resolved once from the model's names.
    pub layout: Layout,
    /// The model the players' bodies are.
    pub player: PlayerModel,
}

impl SportModel {
    /// Values in one player's observation (fencing: 60).
    pub fn obs_size(&self) -> usize {
        self.layout.obs_size()
    }

    /// Values in one player's action, one per motor (fencing: 10).
    pub fn action_size(&self) -> usize {
        self.layout.action_size()
    }

    /// Each motor's lower and upper control limits, in action order (fencing: [-2, 2] each).
    pub fn action_bounds(&self) -> &[[f64; 2]] {
        self.layout.action_bounds()
    }

    /// Builds the named sport's model.
    pub fn load(sport: &str) -> Result<Arc<SportModel>, SimError> {
        Self::from_xml(sport, mjcf(sport)?)
    }

    /// Builds the model a rule set names: a model piste ships by its name, or the model file its
    /// `model "PATH"` line names, from the text the rule set read.
    pub fn for_rules(rules: &piste_rules::RuleSet) -> Result<Arc<SportModel>, SimError> {
        match rules.model_file() {
            Some(file) => Self::from_model_file(rules.model(), &file.bodies(), file.text.clone()),
            None => Self::load(rules.model()),
        }
    }

    /// Compiles a model file that is not one piste ships, held to the naming scheme first:
    /// `sport` is how the rule file names it (its path as written), `bodies` its players' name.
    pub fn from_model_file(
        sport: &str,
        bodies: &str,
        xml: String,
    ) -> Result<Arc<SportModel>, SimError> {
        quiet_mujoco_log();
        let mj = MjModel::from_xml_string(&xml).map_err(|e| SimError::Model {
            sport: sport.to_string(),
            message: e.to_string(),
        })?;
        let problems = crate::model_file::problems(&mj, &xml);
        if !problems.is_empty() {
            return Err(SimError::ModelFile {
                model: sport.to_string(),
                problems: problems.into_iter().map(|p| p.message).collect(),
            });
        }
        let layout = Layout::from_model_file(&mj)?;
        let player = PlayerModel::model_file(bodies, &xml);
        Ok(Self::assemble(sport, xml, mj, layout, player))
    }

    /// Compiles a model text of the sport's shape (for fencing, both fencers with piste's names; for a
    /// model-file sport, a file that follows the naming scheme of docs/sports.md): for model authors trying a variant, and
    /// for the tests that show the physics oracle catches one.
    pub fn from_xml(sport: &str, xml: String) -> Result<Arc<SportModel>, SimError> {
        quiet_mujoco_log();
        let mj = MjModel::from_xml_string(&xml).map_err(|e| SimError::Model {
            sport: sport.to_string(),
            message: e.to_string(),
        })?;
        let (layout, player) = match MODEL_FILES.iter().find(|(name, ..)| *name == sport) {
            Some((_, _, bodies)) => (
                Layout::from_model_file(&mj)?,
                PlayerModel::model_file(bodies, &xml),
            ),
            None => (Layout::resolve(&mj)?, PlayerModel::fencer()),
        };
        Ok(Self::assemble(sport, xml, mj, layout, player))
    }

    fn assemble(
        sport: &str,
        xml: String,
        mj: MjModel,
        layout: Layout,
        player: PlayerModel,
    ) -> Arc<SportModel> {
        let hash = Sha256::digest(xml.as_bytes()).into();
        Arc::new(SportModel {
            sport: sport.to_string(),
            xml,
            hash,
            mj: Arc::new(mj),
            layout,
            player,
        })
    }
}

/// MuJoCo reports warnings (a diverging state, say) by printing them and appending to MUJOCO_LOG.TXT
/// in the working directory. The engine reads the warning counters instead and reports a divergence
/// as the episode's cause, so the messages go to the `log` crate, which drops them unless the host
/// program installs a logger.
fn quiet_mujoco_log() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    // SAFETY: installs MuJoCo's log handler once, before any model is compiled by this process.
    ONCE.call_once(|| unsafe { mujoco_rs::logging::install_logging_hook() });
}

/// The MJCF text of a sport's arena.
pub fn mjcf(sport: &str) -> Result<String, SimError> {
    if let Some((_, xml, _)) = MODEL_FILES.iter().find(|(name, ..)| *name == sport) {
        return Ok(xml.to_string());
    }
    let extra = match sport {
        "foil" => String::new(),
        // Épée: the tip reaches the whole body, so every body geom gets a pair with the opponent's tip.
        "epee" => tip_pairs(&EPEE_TARGETS, &["sword_tip"]),
        // Sabre: point and cutting edge both score above the waist, the head included.
        "sabre" => tip_pairs(&SABRE_TARGETS, &["sword_tip", "sword_blade"]),
        other => {
            return Err(SimError::UnknownModel {
                name: other.to_string(),
                known: SPORT_MODELS.iter().map(|s| s.to_string()).collect(),
            });
        }
    };
    let placements = [
        ("0 -1 0", "1 0 0 0", "0 0 1 1", "blade_left"),
        ("0 1 0", "0 0 0 1", "1 1 0 1", "blade_right"),
    ];
    let mut fencers = String::new();
    let mut motors = String::new();
    for (prefix, (pos, quat, hat, blade)) in PREFIXES.iter().zip(placements) {
        fencers.push_str(
            &FENCER
                .replace("{p}", prefix)
                .replace("{pos}", pos)
                .replace("{quat}", quat)
                .replace("{hat_rgba}", hat)
                .replace("{blade_material}", blade),
        );
        motors.push_str(&MOTORS.replace("{p}", prefix));
    }
    let contacts = format!("{FOIL_PAIRS}{extra}");
    Ok(ARENA
        .replace("{sport}", sport)
        .replace("{fencers}", &fencers)
        .replace("{motors}", &motors)
        .replace("{contacts}", &contacts))
}

/// Pairs between each fencer's weapon parts and the opponent's target geoms that foil lacks.
fn tip_pairs(targets: &[&str], parts: &[&str]) -> String {
    let foil: Vec<(String, String)> = FOIL_PAIRS
        .lines()
        .filter_map(|l| {
            let g1 = l.split("geom1=\"").nth(1)?.split('"').next()?;
            let g2 = l.split("geom2=\"").nth(1)?.split('"').next()?;
            Some((g1.to_string(), g2.to_string()))
        })
        .collect();
    let mut out = String::new();
    for (attacker, defender) in [(0, 1), (1, 0)] {
        for part in parts {
            for target in targets {
                let g1 = format!("{}{part}", PREFIXES[attacker]);
                let g2 = format!("{}{target}", PREFIXES[defender]);
                if !foil
                    .iter()
                    .any(|(a, b)| (a == &g1 && b == &g2) || (a == &g2 && b == &g1))
                {
                    out.push_str(&format!("  <pair geom1=\"{g1}\" geom2=\"{g2}\"/>\n"));
                }
            }
        }
    }
    out
}
