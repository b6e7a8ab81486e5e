//! Checking against a model's vocabulary: part names, arena parts and contacts the model can never
//! report, each at the rule file's line; without a vocabulary none of it is checked.

mod common;
use common::*;

use piste_rules::RuleSet;

fn foil_variant(event: &str) -> String {
    format!("include \"{}\"\n{event}\n", sport_path("foil").display())
}

#[test]
fn a_contact_the_model_never_reports_is_a_warning_with_its_line() {
    let text = foil_variant("event touch = contact self.sword_tip -> opponent.{x_slide, hat}");
    let r = RuleSet::from_str_in(&text, "variant.rules", vocabulary()).unwrap();
    let w = r.contact_warnings().to_string();
    assert!(
        w.contains(
            "never reports a contact between `self.sword_tip` and `opponent.{x_slide, hat}`"
        ) && w.contains("--> variant.rules:2:"),
        "{w}"
    );
    // Also among the warnings `rules check` prints.
    assert!(r.warnings().to_string().contains("never reports a contact"));
    // Negative controls: a target the tip reaches, and the same file checked without a vocabulary.
    let ok = foil_variant("event touch = contact self.sword_tip -> opponent.{shoulder_pan, hat}");
    let r = RuleSet::from_str_in(&ok, "variant.rules", vocabulary()).unwrap();
    assert!(r.contact_warnings().to_string().contains("`opponent.hat`"));
    assert!(!r.contact_warnings().to_string().contains("shoulder_pan`"));
    let r = RuleSet::from_str(&text, "variant.rules").unwrap();
    assert!(r.contact_warnings().warnings.is_empty());
}

#[test]
fn an_arena_contact_the_model_never_reports_is_a_warning() {
    let text = foil_variant(
        "event floored = contact self.hat -> arena.floor\npriority touch > out > clock > floored",
    );
    let r = RuleSet::from_str_in(&text, "variant.rules", vocabulary()).unwrap();
    assert!(
        r.contact_warnings()
            .to_string()
            .contains("`self.hat` and `arena.floor`"),
        "{}",
        r.warnings()
    );
    let text = foil_variant(
        "event floored = contact self.sword_tip -> arena.floor\npriority touch > out > clock > floored",
    );
    let r = RuleSet::from_str_in(&text, "variant.rules", vocabulary()).unwrap();
    assert!(
        r.contact_warnings().warnings.is_empty(),
        "{}",
        r.contact_warnings()
    );
}

#[test]
fn an_unknown_arena_part_is_an_error_with_a_suggestion_only_against_a_vocabulary() {
    let text = foil_variant(
        "event floored = contact self.sword_tip -> arena.rail\npriority touch > out > clock > floored",
    );
    let d = RuleSet::from_str_in(&text, "variant.rules", vocabulary())
        .unwrap_err()
        .to_string();
    assert!(
        d.contains("unknown arena part `rail`")
            && d.contains("`rail_left`")
            && d.contains("variant.rules:2:"),
        "{d}"
    );
    assert!(RuleSet::from_str(&text, "variant.rules").is_ok());
}

#[test]
fn a_model_the_vocabulary_lacks_is_a_warning_with_a_suggestion() {
    let text = "agents a, b\nmodel fiol\ninitial state s { on clock -> t }\nterminal state t { winner none  cause c  outcome draw  reward both 0 }\ntimer clock\nat start do start clock 5\n";
    match RuleSet::from_str_in(text, "m.rules", vocabulary()) {
        Ok(r) => assert!(
            r.warnings().to_string().contains("did you mean `foil`?"),
            "{}",
            r.warnings()
        ),
        Err(d) => assert!(d.to_string().contains("did you mean `foil`?"), "{d}"),
    }
}

/// A model whose players have a body and a site besides their geoms, as a model file may.
fn ants() -> piste_rules::Vocabulary {
    let s = |v: &[&str]| v.iter().map(|n| n.to_string()).collect::<Vec<_>>();
    piste_rules::Vocabulary::new().with_model(
        "ants",
        piste_rules::ModelParts {
            fencer: s(&["torso", "shin"]),
            arena: s(&["floor"]),
            fencer_contacts: vec![["shin".into(), "torso".into()]],
            arena_contacts: vec![],
            bodies: s(&["torso", "hip"]),
            sites: s(&["nose"]),
        },
    )
}

fn ants_file(event: &str) -> String {
    format!(
        "agents left, right\nmodel ants\n{event}\ninitial state idle {{ on e -> won(self) }}\n\
         terminal state won(self) {{ winner self cause e outcome win reward self 1, opponent -1 }}\n"
    )
}

#[test]
fn a_model_s_bodies_and_sites_are_points_but_not_contacts() {
    let v = ants();
    let ok = ants_file("event e = when z(self.hip) > z(opponent.nose)");
    RuleSet::from_str_in(&ok, "ants.rules", &v).unwrap_or_else(|d| panic!("{d}"));
    let body_contact = ants_file("event e = contact self.hip -> opponent.torso");
    let err = RuleSet::from_str_in(&body_contact, "ants.rules", &v)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("`hip` is a body of the ants model, not a geom"),
        "{err}"
    );
    let site_contact = ants_file("event e = contact self.shin -> opponent.nose");
    let err = RuleSet::from_str_in(&site_contact, "ants.rules", &v)
        .unwrap_err()
        .to_string();
    assert!(err.contains("`nose` is a site of the ants model"), "{err}");
    // A geom named in a contact is fine; a name of none of the three is unknown, with a guess.
    let geoms = ants_file("event e = contact self.shin -> opponent.torso");
    RuleSet::from_str_in(&geoms, "ants.rules", &v).unwrap_or_else(|d| panic!("{d}"));
    let typo = ants_file("event e = when z(self.hp) > 0");
    let err = RuleSet::from_str_in(&typo, "ants.rules", &v)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("the ants model has no such geom, site or body") && err.contains("`hip`"),
        "{err}"
    );
}
