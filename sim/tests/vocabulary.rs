//! The rule language's vocabulary comes from the models: the fencer's and the arena's part names are
//! the MJCF's, and the snapshot the rules crate's tests check against is this crate's vocabulary.
//! `UPDATE_EXPECT=1 cargo test -p piste-sim --test vocabulary` rewrites the snapshot.

use std::path::PathBuf;

use piste_sim::vocabulary;

/// Every `name="..."` of a `<geom` element in an MJCF template, in file order, `{p}` removed.
fn geom_names(xml: &str) -> Vec<String> {
    xml.split("<geom")
        .skip(1)
        .filter_map(|g| {
            g.split('>')
                .next()?
                .split("name=\"")
                .nth(1)?
                .split('"')
                .next()
                .map(|n| n.replace("{p}", ""))
        })
        .collect()
}

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
}

#[test]
fn the_fencer_and_arena_parts_are_the_mjcf_geoms() {
    let fencer = geom_names(&std::fs::read_to_string(models_dir().join("fencer.xml")).unwrap());
    let arena = geom_names(&std::fs::read_to_string(models_dir().join("arena.xml")).unwrap());
    assert!(fencer.contains(&"sword_tip".to_string()) && arena.contains(&"floor".to_string()));
    let v = vocabulary();
    assert_eq!(
        v.model_names().collect::<Vec<_>>(),
        ["epee", "foil", "sabre", "sumo"]
    );
    for name in ["foil", "epee", "sabre"] {
        let parts = v.model(name).unwrap();
        let (mut got, mut want) = (parts.fencer.clone(), fencer.clone());
        got.sort();
        want.sort();
        assert_eq!(got, want, "{name}: fencer parts");
        let (mut got, mut want) = (parts.arena.clone(), arena.clone());
        got.sort();
        want.sort();
        assert_eq!(got, want, "{name}: arena parts");
    }
}

#[test]
fn contacts_follow_each_sport_s_pairs() {
    let v = vocabulary();
    let (foil, epee, sabre) = (
        v.model("foil").unwrap(),
        v.model("epee").unwrap(),
        v.model("sabre").unwrap(),
    );
    // Foil's tip reaches the torso only; épée's the whole body; sabre's edge cuts too.
    assert!(foil.can_touch("sword_tip", "shoulder_pan") && !foil.can_touch("sword_tip", "hat"));
    assert!(!foil.can_touch("sword_tip", "x_slide") && epee.can_touch("sword_tip", "x_slide"));
    assert!(epee.can_touch("sword_tip", "hat") && !epee.can_touch("sword_blade", "hat"));
    assert!(sabre.can_touch("sword_blade", "hat"));
    // A lunging tip reaches the floor.
    assert!(foil.can_touch_arena("sword_tip", "floor"));
}

#[test]
fn the_rules_crate_s_snapshot_is_this_vocabulary() {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../rules/tests/fixtures/models.json");
    let got = vocabulary().to_json();
    if std::env::var_os("UPDATE_EXPECT").is_some() {
        std::fs::write(&path, &got).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        want == got,
        "{} differs from the models' vocabulary; run with UPDATE_EXPECT=1",
        path.display()
    );
}
