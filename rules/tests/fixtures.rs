//! Golden tests: every `*.rules` under fixtures/ok must compile, and its summary must match the
//! `.expected` file beside it; every one under fixtures/err must fail, and its rendered diagnostics
//! must match. `UPDATE_EXPECT=1 cargo test -p piste-rules --test fixtures` rewrites the expected files.
//! Files under fixtures/include are only included by others.

use std::path::{Path, PathBuf};

mod common;

use piste_rules::RuleSet;

fn cases(kind: &str) -> Vec<PathBuf> {
    let dir = Path::new("tests/fixtures").join(kind);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "rules"))
        .collect();
    v.sort();
    v
}

/// The text a case produces. Paths are relative to the crate (cargo runs tests there), so the
/// expected files do not depend on where the repository lives.
fn render(path: &Path) -> (bool, String) {
    match RuleSet::from_file_in(path, common::vocabulary()) {
        Ok(r) => {
            let w = r.warnings();
            let mut s = r.summary();
            // The hash line would change with every edit of a fixture; it is tested elsewhere.
            s = s
                .lines()
                .filter(|l| !l.starts_with("source hash:"))
                .collect::<Vec<_>>()
                .join("\n")
                + "\n";
            if !w.warnings.is_empty() {
                s.push('\n');
                s.push_str(&w.to_string());
            }
            (true, s)
        }
        Err(d) => (false, d.to_string()),
    }
}

fn check(kind: &str, want_ok: bool) {
    let update = std::env::var_os("UPDATE_EXPECT").is_some();
    let mut failures = Vec::new();
    let all = cases(kind);
    assert!(!all.is_empty(), "no fixtures under {kind}");
    for case in all {
        let (ok, got) = render(&case);
        let expected_path = case.with_extension("expected");
        if ok != want_ok {
            failures.push(format!(
                "{}: expected {}, got:\n{got}",
                case.display(),
                if want_ok { "success" } else { "errors" }
            ));
            continue;
        }
        if update {
            std::fs::write(&expected_path, &got).unwrap();
            continue;
        }
        match std::fs::read_to_string(&expected_path) {
            Ok(want) if want == got => {}
            Ok(want) => failures.push(format!(
                "{}: output differs\n--- expected\n{want}\n--- got\n{got}",
                case.display()
            )),
            Err(_) => failures.push(format!(
                "{}: no {} (run with UPDATE_EXPECT=1)",
                case.display(),
                expected_path.display()
            )),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn ok_fixtures_compile_and_match_their_summaries() {
    check("ok", true);
}

#[test]
fn err_fixtures_fail_with_the_expected_diagnostics() {
    check("err", false);
}
