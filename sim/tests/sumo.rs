//! Sumo, the first sport whose model is a model file: the engine loads `sim/models/sumo.xml` as it
//! is and derives its layout from the naming scheme (each ant's 15 positions, 14 velocities and 8
//! motors, the 32-value mirrored observation of docs/observation.md), and `rules/sports/sumo.rules`
//! checks clean against the model's vocabulary.

mod common;

use piste_rules::RuleSet;
use piste_sim::{ObservationKind, SportModel, mjcf, vocabulary};
use sha2::{Digest, Sha256};

const ACT: usize = 8;

#[test]
fn the_sumo_model_is_the_model_file_with_its_layout_read_from_the_names() {
    let path = format!("{}/models/sumo.xml", env!("CARGO_MANIFEST_DIR"));
    let file = std::fs::read_to_string(path).unwrap();
    assert_eq!(mjcf("sumo").unwrap(), file);
    let model = SportModel::load("sumo").unwrap();
    let sha = piste_sim::to_hex(&Sha256::digest(file.as_bytes()));
    assert_eq!(piste_sim::to_hex(&model.hash), sha);
    assert_eq!(model.player.name, "ant");
    assert_eq!(model.player.sha256, sha);
    assert_ne!(model.player, SportModel::load("foil").unwrap().player);
    // A free joint (7 positions, 6 velocities) and 8 hinges; 8 motors.
    assert_eq!(model.layout.joint_sizes(), (15, 14));
    assert_eq!((model.obs_size(), model.action_size()), (15 + 14 + 3, ACT));
    assert!(matches!(
        model.layout.observation,
        ObservationKind::ModelFile { .. }
    ));
    for (agent, prefix) in ["left/", "right/"].iter().enumerate() {
        let ids = &model.layout.players[agent];
        for (k, a) in ids.motor.iter().enumerate() {
            let name = model
                .mj
                .id_to_name(mujoco_rs::prelude::MjtObjBase::mjOBJ_ACTUATOR, *a)
                .unwrap();
            assert!(name.starts_with(prefix), "{name}");
            assert_eq!(ids.ctrl_range[k], [-1.0, 1.0]);
        }
    }
}

#[test]
fn sumo_rules_check_clean_against_the_models_vocabulary() {
    let rules = RuleSet::from_file_in(common::sport_file("sumo"), vocabulary())
        .unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(rules.model(), "sumo");
    let warnings = rules.warnings();
    assert!(warnings.warnings.is_empty(), "{warnings}");
    // A name of the fencer's is not sumo's, and the checker says which model refused it.
    let typo = "agents left, right\nmodel sumo\nevent e = when z(self.sword_tip) < 0\n";
    let dir = std::env::temp_dir().join(format!("piste-sumo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("typo.rules");
    std::fs::write(&file, typo).unwrap();
    let err = RuleSet::from_file_in(&file, vocabulary()).unwrap_err();
    assert!(
        err.to_string().contains("sumo model has no such geom"),
        "{err}"
    );
}

#[test]
fn the_vocabulary_holds_an_ants_parts_and_the_tatami() {
    let parts = vocabulary().model("sumo").unwrap();
    assert!(parts.fencer.iter().any(|p| p == "torso"));
    assert!(!parts.fencer.iter().any(|p| p.contains('/')));
    assert!(parts.arena.iter().any(|p| p == "tatami"));
    assert!(parts.can_touch("front_left_shin", "torso"));
    assert!(parts.can_touch_arena("back_right_shin", "tatami"));
}
