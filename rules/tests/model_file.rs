//! `model "PATH"`: the model file is read relative to the folder of the rule file that names it, its
//! text joins the rule set's hash (a named model's files hash as before), the engine's reader gives
//! its parts (checked as a named model's are) or its problems (errors at the `model` line, each with
//! the model file's line), and a file that cannot be read is an error there too.

use std::path::PathBuf;

use piste_rules::{ModelParts, ModelProblem, RuleSet, Vocabulary};
use sha2::{Digest, Sha256};

const RULES: &str = "agents left, right\nmodel \"ring.xml\"\n\
    event out = when x(self.torso) > 1\ntimer clock\npriority out > clock\n\
    at start do start clock 10\n\
    initial state bout { on out by both -> draw\n on out -> lost(self)\n on clock -> draw }\n\
    terminal state lost(self) { winner opponent\n cause out\n outcome win\n reward both 0 }\n\
    terminal state draw { winner none\n cause time\n outcome draw\n reward both 0 }\n";

fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("piste-rules-model-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A reader that takes any text for a model of one player part, `torso`, except one holding `BAD`.
fn vocab() -> Vocabulary {
    Vocabulary::new().with_model_files(|xml: &str| {
        if let Some(at) = xml.find("BAD") {
            return Err(vec![ModelProblem {
                message: "body `BAD` is wrong".to_string(),
                line: Some(xml[..at].matches('\n').count() + 1),
            }]);
        }
        Ok(ModelParts {
            fencer: vec!["torso".to_string()],
            ..ModelParts::default()
        })
    })
}

#[test]
fn the_file_is_read_beside_the_rule_file_and_hashed_with_it() {
    let dir = folder("hash");
    let rules = dir.join("sport.rules");
    std::fs::write(&rules, RULES).unwrap();
    std::fs::write(dir.join("ring.xml"), "<mujoco/>\n").unwrap();
    let r = RuleSet::from_file_in(&rules, &vocab()).unwrap();
    let file = r.model_file().unwrap();
    assert_eq!(
        (file.path.clone(), file.text.as_str()),
        (dir.join("ring.xml"), "<mujoco/>\n")
    );
    assert_eq!((r.model(), file.bodies().as_str()), ("ring.xml", "ring"));
    let mut h = Sha256::new();
    for text in [RULES, "<mujoco/>\n"] {
        h.update((text.len() as u64).to_le_bytes());
        h.update(text.as_bytes());
    }
    let want: [u8; 32] = h.finalize().into();
    assert_eq!(r.source_hash(), want);
    // A named model: the rule file's text alone, as before model files existed.
    let named = RULES.replace("\"ring.xml\"", "sumo");
    let r = RuleSet::from_str(&named, "named.rules").unwrap();
    assert!(r.model_file().is_none());
    let mut h = Sha256::new();
    h.update((named.len() as u64).to_le_bytes());
    h.update(named.as_bytes());
    let want: [u8; 32] = h.finalize().into();
    assert_eq!(r.source_hash(), want);
}

#[test]
fn an_included_file_s_model_path_is_relative_to_that_file() {
    let dir = folder("include");
    std::fs::create_dir_all(dir.join("base")).unwrap();
    std::fs::write(dir.join("base/sport.rules"), RULES).unwrap();
    std::fs::write(dir.join("base/ring.xml"), "<mujoco/>").unwrap();
    let variant = dir.join("variant.rules");
    std::fs::write(&variant, "include \"base/sport.rules\"\n").unwrap();
    let r = RuleSet::from_file_in(&variant, &vocab()).unwrap();
    assert_eq!(
        r.model_file().unwrap().path,
        dir.join("base").join("ring.xml")
    );
}

#[test]
fn the_parts_of_the_file_check_the_rule_file_s_names() {
    let dir = folder("parts");
    let rules = dir.join("sport.rules");
    std::fs::write(&rules, RULES.replace("x(self.torso)", "x(self.torsoo)")).unwrap();
    std::fs::write(dir.join("ring.xml"), "<mujoco/>").unwrap();
    let text = RuleSet::from_file_in(&rules, &vocab())
        .unwrap_err()
        .to_string();
    assert!(text.contains("unknown point `torsoo`"), "{text}");
    assert!(text.contains("did you mean `torso`?"), "{text}");
}

#[test]
fn the_reader_s_problems_are_errors_at_the_model_line_with_the_file_s_line() {
    let dir = folder("problems");
    let rules = dir.join("sport.rules");
    std::fs::write(&rules, RULES).unwrap();
    std::fs::write(
        dir.join("ring.xml"),
        "<mujoco>\n  <body name=\"BAD\"/>\n</mujoco>\n",
    )
    .unwrap();
    let text = RuleSet::from_file_in(&rules, &vocab())
        .unwrap_err()
        .to_string();
    assert!(
        text.contains("error: model file `ring.xml`: body `BAD` is wrong"),
        "{text}"
    );
    assert!(text.contains("sport.rules:2:7"), "{text}");
    assert!(text.contains("2 | model \"ring.xml\""), "{text}");
    assert!(
        text.contains("^^^^^^^^^^ the model file named here"),
        "{text}"
    );
    assert!(
        text.contains(&format!("at {}:2", dir.join("ring.xml").display())),
        "{text}"
    );
}

#[test]
fn a_file_that_cannot_be_read_is_an_error_at_the_model_line() {
    let dir = folder("unreadable");
    let rules = dir.join("sport.rules");
    std::fs::write(&rules, RULES).unwrap();
    let text = RuleSet::from_file(&rules).unwrap_err().to_string();
    assert!(text.contains("cannot read model file `ring.xml`"), "{text}");
    assert!(text.contains("sport.rules:2:7"), "{text}");
    std::fs::create_dir_all(dir.join("ring.xml")).unwrap();
    let text = RuleSet::from_file(&rules).unwrap_err().to_string();
    assert!(
        text.contains("cannot read model file `ring.xml`: it is a directory"),
        "{text}"
    );
}
