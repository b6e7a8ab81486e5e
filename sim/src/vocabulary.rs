//! The rule language's vocabulary, read off the models this crate builds: one player's geoms (and a
//! model file's bodies and sites), the arena's geoms, and which of them MuJoCo can report touching. `piste rules check` and every engine
//! build check rule files against it, so the names live in the MJCF alone.

use std::sync::OnceLock;

use mujoco_rs::prelude::*;
use piste_rules::{ModelParts, ModelProblem, Vocabulary};

use crate::events::can_collide;
use crate::layout::ObservationKind;
use crate::model::{PREFIXES, SPORT_MODELS, SportModel};
use crate::model_file;

/// The vocabulary of every model in `SPORT_MODELS`, built once per process (it compiles each model),
/// with the reader of the model files a rule file names by their path. A model that fails to build
/// is left out, so a rule file naming it gets the "not one piste builds" warning; building the match
/// then reports the model's own error.
pub fn vocabulary() -> &'static Vocabulary {
    static V: OnceLock<Vocabulary> = OnceLock::new();
    V.get_or_init(|| {
        let mut v = Vocabulary::new().with_model_files(read_model_file);
        for sport in SPORT_MODELS {
            if let Ok(model) = SportModel::load(sport) {
                v = v.with_model(sport, parts(&model));
            }
        }
        v
    })
}

/// A model file's parts, or every way it fails to compile or breaks the naming scheme.
fn read_model_file(xml: &str) -> Result<ModelParts, Vec<ModelProblem>> {
    let mj = MjModel::from_xml_string(xml)
        .map_err(|e| vec![model_file::compile_problem(&e.to_string())])?;
    let problems = model_file::problems(&mj, xml);
    if !problems.is_empty() {
        return Err(problems);
    }
    let model = SportModel::from_model_file("", "", xml.to_string()).map_err(|e| {
        vec![ModelProblem {
            message: e.to_string(),
            line: None,
        }]
    })?;
    Ok(parts(&model))
}

/// One model's parts: the left player's geoms stand for either player's (the players are one
/// definition placed twice, or a model file's two players with the same parts), and a contact counts
/// when either player's part can touch the other's target (a few of foil's pairs are one-sided). A
/// model file's bodies and sites are points too, read by the same naming scheme; fencing's points
/// stay its geoms.
pub fn parts(model: &SportModel) -> ModelParts {
    let m = &*model.mj;
    let ngeom = m.ffi().ngeom as usize;
    let name = |g: usize| m.id_to_name(MjtObjBase::mjOBJ_GEOM, g).map(str::to_string);
    let mut left = Vec::new();
    let mut right = Vec::new();
    let mut arena = Vec::new();
    for g in 0..ngeom {
        let Some(n) = name(g) else { continue };
        if let Some(part) = n.strip_prefix(PREFIXES[0]) {
            left.push((g, part.to_string()));
        } else if let Some(part) = n.strip_prefix(PREFIXES[1]) {
            right.push((g, part.to_string()));
        } else if !n.contains('/') {
            arena.push((g, n));
        }
    }
    let mut fencer_contacts = Vec::new();
    let mut arena_contacts = Vec::new();
    let twin = |g: usize, of: &[(usize, String)], name: &str| {
        of.iter().find(|(_, n)| n == name).map_or(g, |(h, _)| *h)
    };
    for (g1, part) in &left {
        for (g2, target) in &right {
            let (r1, l2) = (twin(*g1, &right, part), twin(*g2, &left, target));
            if can_collide(m, *g1, *g2) || can_collide(m, r1, l2) {
                fencer_contacts.push([part.clone(), target.clone()]);
            }
        }
        for (g2, a) in &arena {
            if can_collide(m, *g1, *g2) {
                arena_contacts.push([part.clone(), a.clone()]);
            }
        }
    }
    let model_file = matches!(model.layout.observation, ObservationKind::ModelFile { .. });
    let player_names = |kind: MjtObjBase, count: i64| -> Vec<String> {
        if !model_file {
            return Vec::new();
        }
        (0..count as usize)
            .filter_map(|i| m.id_to_name(kind, i))
            .filter_map(|n| n.strip_prefix(PREFIXES[0]).map(str::to_string))
            .collect()
    };
    ModelParts {
        fencer: left.into_iter().map(|(_, n)| n).collect(),
        arena: arena.into_iter().map(|(_, n)| n).collect(),
        fencer_contacts,
        arena_contacts,
        bodies: player_names(MjtObjBase::mjOBJ_BODY, m.ffi().nbody),
        sites: player_names(MjtObjBase::mjOBJ_SITE, m.ffi().nsite),
    }
}
