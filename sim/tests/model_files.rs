//! A rule file can name a model file by its path (`model "x.xml"`, relative to the rule file's
//! folder): it plays as the same model shipped under a name does, its text is in the rule set's
//! hash, and a model file that breaks the naming scheme (docs/sports.md) or does not compile is an
//! error at the `model` line that names the element and its line in the model file. The files are
//! sumo's, copied and edited, so that these tests follow the shipped model.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use piste_rules::{Diagnostics, RuleSet};
use piste_sim::{Match, MatchSpec, vocabulary};

const SUMO_XML: &str = include_str!("../models/sumo.xml");
const SUMO_RULES: &str = include_str!("../../rules/sports/sumo.rules");

/// A fresh folder for one test.
fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("piste-model-files-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Sumo's rule file with its `model` line naming `model_path`, and (unless `xml` is None) the model
/// file written there; returns the rule file's path.
fn sport(dir: &Path, model_path: &str, xml: Option<&str>) -> PathBuf {
    let rules = SUMO_RULES.replace("\nmodel sumo\n", &format!("\nmodel \"{model_path}\"\n"));
    assert_ne!(rules, SUMO_RULES, "sumo.rules has its `model sumo` line");
    let path = dir.join("sport.rules");
    std::fs::write(&path, rules).unwrap();
    if let Some(xml) = xml {
        std::fs::write(dir.join(model_path), xml).unwrap();
    }
    path
}

fn check(rules: &Path) -> Result<RuleSet, Diagnostics> {
    RuleSet::from_file_in(rules, vocabulary())
}

/// Sumo's model text with `from` replaced by `to` (which must occur).
fn edited(from: &str, to: &str) -> String {
    assert!(SUMO_XML.contains(from), "sumo.xml has `{from}`");
    SUMO_XML.replacen(from, to, 1)
}

/// The 1-based line of sumo.xml where `needle` first occurs.
fn line_of(needle: &str) -> usize {
    SUMO_XML[..SUMO_XML.find(needle).unwrap()]
        .matches('\n')
        .count()
        + 1
}

/// The rendered diagnostics of a model file that must fail, checked to point at the `model` line.
fn failing(name: &str, xml: &str) -> String {
    let dir = folder(name);
    let rules = sport(&dir, "ring.xml", Some(xml));
    let d = check(&rules).expect_err("the model file breaks the scheme");
    let text = d.to_string();
    let model_line = SUMO_RULES.lines().position(|l| l == "model sumo").unwrap() + 1;
    assert!(
        text.contains(&format!("sport.rules:{model_line}:7")),
        "{text}"
    );
    assert!(text.contains("model \"ring.xml\""), "{text}");
    assert!(text.contains("^^^^^^^^^^"), "{text}");
    text
}

fn play(spec: MatchSpec, steps: usize) -> Vec<u64> {
    let mut m = Match::new(spec);
    m.reset_episode(3, 0, 0);
    let n = m.spec().model().action_size();
    (0..steps)
        .map(|t| {
            let a: Vec<f64> = (0..n)
                .map(|k| ((t * 7 + k * 3) % 11) as f64 / 5.0 - 1.0)
                .collect();
            let b: Vec<f64> = a.iter().map(|x| -x * 0.5).collect();
            let _ = m.step(&a, &b);
            m.state_hash()
        })
        .collect()
}

#[test]
fn sumo_by_its_path_plays_as_sumo_by_its_name() {
    let dir = folder("same");
    let rules = Arc::new(check(&sport(&dir, "ring.xml", Some(SUMO_XML))).unwrap());
    let file = rules.model_file().expect("a model file");
    assert_eq!(file.path, dir.join("ring.xml"));
    assert_eq!(
        (rules.model(), file.bodies().as_str()),
        ("ring.xml", "ring")
    );
    let shipped = Arc::new(
        RuleSet::from_file_in(
            format!("{}/../rules/sports/sumo.rules", env!("CARGO_MANIFEST_DIR")),
            vocabulary(),
        )
        .unwrap(),
    );
    let spec = |r: &Arc<RuleSet>| MatchSpec::new(r.clone(), r.default_params(), 0.1).unwrap();
    let (a, b) = (spec(&rules), spec(&shipped));
    assert_eq!(a.model().hash, b.model().hash, "the same MJCF text");
    assert_eq!(a.model().obs_size(), b.model().obs_size());
    assert_eq!(a.model().player.sha256, b.model().player.sha256);
    assert_eq!(a.model().player.name, "ring");
    assert_eq!(play(a, 60), play(b, 60));
}

#[test]
fn the_model_file_is_in_the_rule_set_s_hash() {
    let dir = folder("hash");
    let rules = sport(&dir, "ring.xml", Some(SUMO_XML));
    let before = check(&rules).unwrap().source_hash();
    std::fs::write(dir.join("ring.xml"), edited("gear=\"150\"", "gear=\"151\"")).unwrap();
    let after = check(&rules).unwrap();
    assert_ne!(before, after.source_hash());
    // Without a vocabulary (as a replay re-reads its rule file) the file is read and hashed alike.
    assert_eq!(
        RuleSet::from_file(&rules).unwrap().source_hash(),
        after.source_hash()
    );
    let spec = MatchSpec::new(Arc::new(after.clone()), after.default_params(), 0.0).unwrap();
    assert_ne!(
        piste_sim::PlayerModel::model_file("ring", SUMO_XML).sha256,
        spec.model().player.sha256
    );
}

#[test]
fn the_path_resolves_from_the_rule_file_s_folder() {
    let dir = folder("relative");
    std::fs::create_dir_all(dir.join("models")).unwrap();
    let rules = sport(&dir, "models/ring.xml", Some(SUMO_XML));
    // Checked from another working directory's view: the path is the rule file's, not the cwd's.
    assert!(check(&rules).is_ok());
    assert!(!Path::new("models/ring.xml").exists());
}

#[test]
fn a_missing_model_file_is_an_error_at_the_model_line() {
    let dir = folder("missing");
    let rules = sport(&dir, "ring.xml", None);
    let text = check(&rules).unwrap_err().to_string();
    assert!(text.contains("cannot read model file `ring.xml`"), "{text}");
    assert!(
        text.contains(&format!("looked for {}", dir.join("ring.xml").display())),
        "{text}"
    );
    // The engine's builds say the same (no vocabulary needed to read it).
    assert!(
        RuleSet::from_file(&rules)
            .unwrap_err()
            .to_string()
            .contains("cannot read model file")
    );
}

#[test]
fn a_model_that_does_not_compile_is_an_error_with_mujoco_s_line() {
    let xml = edited(
        "<geom name=\"left/torso\" type=\"sphere\" size=\"0.25\"/>",
        "<geom name=\"left/torso\" type=\"sphere\" size=\"0.25\" bogus=\"1\"/>",
    );
    let text = failing("compile", &xml);
    assert!(text.contains("MuJoCo cannot compile it"), "{text}");
    assert!(text.contains("ring.xml:"), "{text}");
}

#[test]
fn a_part_without_its_prefix_is_named_with_its_line() {
    let xml = edited(
        "<body name=\"right/back_left_shin\"",
        "<body name=\"back_left_shin\"",
    );
    let text = failing("prefix", &xml);
    let line = line_of("<body name=\"right/back_left_shin\"");
    assert!(
        text.contains("body `back_left_shin` is part of right but not named `right/...`"),
        "{text}"
    );
    assert!(text.contains(&format!("ring.xml:{line}")), "{text}");
    assert!(
        text.contains("body `left/back_left_shin` has no counterpart `right/back_left_shin`"),
        "{text}"
    );
}

#[test]
fn a_part_without_its_counterpart_is_named() {
    let xml = edited(
        "name=\"right/front_left_aux\"",
        "name=\"right/front_left_spur\"",
    );
    let text = failing("counterpart", &xml);
    assert!(
        text.contains("geom `left/front_left_aux` has no counterpart `right/front_left_aux`"),
        "{text}"
    );
    assert!(
        text.contains("geom `right/front_left_spur` has no counterpart `left/front_left_spur`"),
        "{text}"
    );
}

#[test]
fn a_root_body_not_named_torso_is_named() {
    let xml = edited("<body name=\"left/torso\"", "<body name=\"left/trunk\"");
    let text = failing("root", &xml);
    assert!(
        text.contains("player left has no root body `left/torso`"),
        "{text}"
    );
}

#[test]
fn an_actuator_driving_the_other_player_is_named() {
    let xml = edited(
        "<motor name=\"left/front_left_hip\" class=\"ant\" joint=\"left/front_left_hip\"/>",
        "<motor name=\"left/front_left_hip\" class=\"ant\" joint=\"right/front_left_hip\"/>",
    );
    let text = failing("actuator", &xml);
    assert!(
        text.contains(
            "actuator `left/front_left_hip` drives `right/front_left_thigh`, not a part of left"
        ),
        "{text}"
    );
    let line = line_of("<motor name=\"left/front_left_hip\"");
    assert!(text.contains(&format!("ring.xml:{line}")), "{text}");
}

#[test]
fn a_right_root_that_is_not_the_mirror_is_named() {
    let xml = edited("pos=\"1.15 0 1.25\"", "pos=\"1.2 0 1.25\"");
    let text = failing("mirror", &xml);
    assert!(
        text.contains(
            "body `right/torso` is at 1.2 0 1.25: the mirror of player 0's root is at 1.15 0 1.25"
        ),
        "{text}"
    );
}

#[test]
fn the_shipped_sumo_follows_the_scheme() {
    let dir = folder("shipped");
    assert!(check(&sport(&dir, "ring.xml", Some(SUMO_XML))).is_ok());
}
