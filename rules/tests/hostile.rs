//! Hostile input never crashes or hangs: each case runs on a thread with the default 2 MiB stack
//! under a watchdog, and must come back with diagnostics.

use std::sync::mpsc;
use std::time::Duration;

use piste_rules::RuleSet;

/// Compiles `text` on a fresh thread and returns the rendered diagnostics (panics on success, on a
/// panic, or after 60 s).
fn rejects(text: String) -> String {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(move || {
            let r = RuleSet::from_str(&text, "hostile.rules")
                .map(|_| ())
                .map_err(|d| d.to_string());
            let _ = tx.send(r);
        })
        .unwrap();
    match rx.recv_timeout(Duration::from_secs(60)) {
        Ok(Err(d)) => d,
        Ok(Ok(())) => panic!("accepted"),
        Err(e) => panic!("no answer (a panic, a crash or a hang): {e}"),
    }
}

const HEAD: &str = "agents left, right\nmodel foil\n";

#[test]
fn ten_thousand_nested_parentheses() {
    let text = format!(
        "{HEAD}event e = when {}step > 1{}\n",
        "(".repeat(10_000),
        ")".repeat(10_000)
    );
    assert!(rejects(text).contains("nest deeper than 64"));
    let text = format!("{HEAD}{}\n", "{".repeat(10_000));
    assert!(rejects(text).contains("nest deeper"));
}

#[test]
fn a_ten_megabyte_file() {
    let text = format!("{HEAD}# {}\n", "x".repeat(10 << 20));
    assert!(rejects(text.clone()).contains("more than the"));
    let dir = std::env::temp_dir().join(format!("piste-rules-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("big.rules");
    std::fs::write(&path, &text).unwrap();
    let err = RuleSet::from_file(&path).unwrap_err().to_string();
    assert!(err.contains("more than the"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_model_file_past_its_cap_or_not_a_file() {
    let dir = std::env::temp_dir().join(format!("piste-rules-model-cap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rules = dir.join("big.rules");
    std::fs::write(&rules, "agents left, right\nmodel \"big.xml\"\n").unwrap();
    let cap = piste_rules::limits::MAX_MODEL_FILE_BYTES;
    std::fs::write(dir.join("big.xml"), " ".repeat(cap + 1)).unwrap();
    let err = RuleSet::from_file(&rules).unwrap_err().to_string();
    assert!(
        err.contains(&format!("more than the {cap} a model file may have")),
        "{err}"
    );
    std::fs::write(&rules, "agents left, right\nmodel \"/dev/zero\"\n").unwrap();
    let err = RuleSet::from_file(&rules).unwrap_err().to_string();
    assert!(err.contains("it is not a regular file"), "{err}");
    std::fs::write(dir.join("bad.xml"), b"<mujoco>\xff</mujoco>").unwrap();
    std::fs::write(&rules, "agents left, right\nmodel \"bad.xml\"\n").unwrap();
    let err = RuleSet::from_file(&rules).unwrap_err().to_string();
    assert!(err.contains("not valid UTF-8"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn invalid_utf8_and_odd_files() {
    let dir = std::env::temp_dir().join(format!("piste-rules-utf8-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.rules");
    std::fs::write(&path, b"agents left, right\n\xff\xfe model foil\n").unwrap();
    let err = RuleSet::from_file(&path).unwrap_err().to_string();
    assert!(err.contains("not valid UTF-8"), "{err}");
    let err = RuleSet::from_file(&dir).unwrap_err().to_string();
    assert!(err.contains("directory"), "{err}");
    let err = RuleSet::from_file(dir.join("missing.rules"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("cannot read"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_empty_file_and_blank_ones() {
    for text in ["", "\n\n", "# only a comment", "   \t  "] {
        let d = rejects(text.to_string());
        assert!(
            d.contains("names no agents") && d.contains("no initial state"),
            "{d}"
        );
    }
}

#[test]
fn long_operator_chains_and_prefix_runs() {
    let chain = vec!["1"; 100_000].join("+");
    assert!(rejects(format!("{HEAD}event e = when {chain} > 0\n")).contains("nests deeper"));
    let pow = vec!["2"; 100_000].join("^");
    assert!(rejects(format!("{HEAD}event e = when {pow} > 0\n")).contains("nests deeper"));
    let negs = "-".repeat(200_000);
    assert!(rejects(format!("{HEAD}event e = when {negs}1 > 0\n")).contains("nests deeper"));
    let nots = "not ".repeat(100_000);
    assert!(rejects(format!("{HEAD}event e = when {nots} step > 0\n")).contains("nests deeper"));
    let ands = vec!["step > 0"; 50_000].join(" and ");
    assert!(rejects(format!("{HEAD}event e = when {ands}\n")).contains("nests deeper"));
}

#[test]
fn lets_that_double_at_each_step_hit_the_node_cap() {
    let mut text = format!("{HEAD}param w = 1\nlet a0 = x(self.hat)\n");
    for i in 1..60 {
        text.push_str(&format!("let a{i} = a{} + a{}\n", i - 1, i - 1));
    }
    text.push_str("bonus t weight w = a59\n");
    assert!(rejects(text).contains("more than 200000 nodes"));
    let mut text = format!("{HEAD}param w = 1\nlet a0 = x(self.hat)\n");
    for i in 1..2000 {
        text.push_str(&format!("let a{i} = a{} + 1\n", i - 1));
    }
    text.push_str("bonus t weight w = a1999\n");
    // A linear chain grows in size faster than in depth, so either cap may stop it first.
    let d = rejects(text);
    assert!(
        d.contains("deeper than 512") || d.contains("more than 200000 nodes"),
        "{d}"
    );
}

#[test]
fn huge_numbers_names_and_counts() {
    assert!(rejects(format!("{HEAD}param p = 1e999\n")).contains("out of range"));
    assert!(
        rejects(format!(
            "{HEAD}timer t\nat start do start t 99999999999999999999999\n"
        ))
        .contains("out of range")
    );
    assert!(
        rejects(format!("{HEAD}timer t\nat start do start t 4000000000\n")).contains("more than")
    );
    let long = "a".repeat(200_000);
    assert!(rejects(format!("{HEAD}event e = when {long} > 0\n")).contains("unknown name"));
    let many: String = (0..20_000).map(|i| format!("param p{i} = {i}\n")).collect();
    assert!(rejects(format!("{HEAD}{many}")).contains("no initial state"));
    let args = vec!["1"; 100_000].join(", ");
    assert!(
        rejects(format!("{HEAD}event e = when max({args}) > 0\n")).contains("no initial state")
    );
}

#[test]
fn garbage_never_panics() {
    let foil =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/sports/foil.rules")).unwrap();
    // Every prefix cut of a real file (at char boundaries), and a few byte-level manglings.
    let mut n = 0;
    for (i, _) in foil.char_indices().step_by(7) {
        let _ = RuleSet::from_str(&foil[..i], "cut.rules");
        n += 1;
    }
    for junk in [
        "\u{0}", "\u{feff}", "é", "\"", "{", "}", "(", ")", "->", "#", "1e", ".", ",", "|",
    ] {
        for (i, _) in foil.char_indices().step_by(97) {
            let text = format!("{}{junk}{}", &foil[..i], &foil[i..]);
            let _ = RuleSet::from_str(&text, "junk.rules");
            n += 1;
        }
    }
    assert!(n > 100);
}

/// Compiles `text` on a fresh thread with the default 2 MiB stack: Ok on acceptance, the diagnostics
/// on rejection (panics on a panic, a crash or after 60 s).
fn compiles(text: String) -> Result<(), String> {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(move || {
            let r = RuleSet::from_str(&text, "hostile.rules")
                .map(|_| ())
                .map_err(|d| d.to_string());
            let _ = tx.send(r);
        })
        .unwrap();
    rx.recv_timeout(Duration::from_secs(60))
        .expect("no answer (a panic, a crash or a hang)")
}

const SPORT: &str = "event e = contact self.sword_tip -> opponent.target0\n\
    priority e\ninitial state idle { on e -> done }\n\
    terminal state done { winner none cause c reward both 0 }\n";

fn chain(n: usize, link: &str, last: &str) -> String {
    let mut t = format!("{HEAD}{SPORT}let l0 = x(left.sword_tip)\n");
    for i in 1..n {
        t += &format!("let l{i} = l{}{link}\n", i - 1);
    }
    t + last
}

#[test]
fn a_chain_of_six_thousand_lets_is_refused_at_the_depth_cap_not_by_a_crash() {
    // Each link adds a level: the chain is deeper than an expression may be once expanded.
    let d = compiles(chain(6_000, " + 0", "let torso_x = l5999\n")).unwrap_err();
    assert!(
        d.contains("nests deeper than 512") || d.contains("nodes"),
        "{d}"
    );
    // Used from an event condition and a reward term (compiled before and after the `let`s).
    let d = compiles(chain(6_000, " + 0", "event far = when l5999 > 1\n")).unwrap_err();
    assert!(d.contains("deeper") || d.contains("nodes"), "{d}");
    let d = compiles(chain(
        6_000,
        " + 0",
        "param w = 1\nbonus b weight w = l5999\n",
    ))
    .unwrap_err();
    assert!(d.contains("deeper") || d.contains("nodes"), "{d}");
}

#[test]
fn a_chain_of_lets_that_adds_no_depth_is_accepted_however_long() {
    let text = chain(
        10_000,
        "",
        "param w = 1\nbonus b weight w = l9999\nevent far = when l9999 > 1\n",
    );
    compiles(text.replace("priority e\n", "priority e > far\n")).unwrap();
}

#[test]
fn a_cycle_through_six_thousand_lets_is_reported_once() {
    let text = chain(6_000, "", "").replace("let l0 = x(left.sword_tip)", "let l0 = l5999");
    let d = compiles(text).unwrap_err();
    assert!(d.contains("refers to itself"), "{d}");
}

#[test]
fn wide_fan_outs_are_accepted_or_capped() {
    let mut t = format!("{HEAD}{SPORT}");
    for i in 0..5_000 {
        t += &format!("let w{i} = x(left.sword_tip) * {i}\n");
    }
    let args: Vec<String> = (0..5_000).map(|i| format!("w{i}")).collect();
    let wide = format!(
        "{t}param k = 1\nbonus s weight k = sum({})\n",
        args.join(", ")
    );
    compiles(wide).unwrap();
    let long = format!("{t}param k = 1\nbonus s weight k = {}\n", args.join(" + "));
    assert!(compiles(long).unwrap_err().contains("nests deeper than"));
}

#[test]
fn long_chains_of_remainders_and_floor_divisions() {
    // One repetition in the grammar, as `*` and `/` are: the tree's depth cap stops them.
    for op in ["%", "//"] {
        let chain = vec!["7"; 100_000].join(op);
        let d = rejects(format!("{HEAD}event e = when {chain} > 0\n"));
        assert!(d.contains("nests deeper"), "{op}: {d}");
    }
}
