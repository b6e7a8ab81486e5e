//! The text `piste rules check` prints for a rule set that compiles.

use std::fmt::Write as _;

use crate::ruleset::{EventKind, RuleSet, Source, StepLength};

fn fmt_num(v: f64) -> String {
    format!("{v}")
}

fn names(rules: &RuleSet, ids: &[crate::PointId]) -> String {
    let n: Vec<&str> = ids
        .iter()
        .map(|p| rules.points()[usize::from(p.0)].as_str())
        .collect();
    if n.len() == 1 {
        n[0].to_string()
    } else {
        format!("{{{}}}", n.join(", "))
    }
}

/// Describes an event kind in the language's own words.
pub fn describe_event(rules: &RuleSet, kind: &EventKind) -> String {
    match kind {
        EventKind::Contact {
            parts,
            targets,
            height_between,
        } => {
            let mut s = format!(
                "contact self.{} -> opponent.{}",
                names(rules, parts),
                names(rules, targets)
            );
            if let Some((lo, hi)) = height_between {
                let p = rules.points();
                let _ = write!(
                    s,
                    " height between opponent.{} and opponent.{}",
                    p[usize::from(lo.0)],
                    p[usize::from(hi.0)]
                );
            }
            s
        }
        EventKind::Condition(c) => format!("when {}", c.text()),
        EventKind::AnyOf(ids) => {
            let alts: Vec<&str> = ids
                .iter()
                .map(|i| rules.events()[usize::from(i.0)].name.as_str())
                .collect();
            format!("any of {}", alts.join(" | "))
        }
        EventKind::ArenaContact { parts, arena } => {
            let a = if arena.len() == 1 {
                arena[0].clone()
            } else {
                format!("{{{}}}", arena.join(", "))
            };
            format!("contact self.{} -> arena.{a}", names(rules, parts))
        }
    }
}

pub fn summary(rules: &RuleSet) -> String {
    let c = &rules.c;
    let mut s = String::new();
    let hash: String = c.hash.iter().map(|b| format!("{b:02x}")).collect();
    let _ = writeln!(s, "{}: ok", c.root_name);
    match &c.model_file {
        // The file read, as the source hash covers it (a model piste builds is one line, as before).
        Some(f) => {
            let _ = writeln!(
                s,
                "model: {} (the model file {}, {} bytes)",
                c.model,
                f.path.display(),
                f.text.len()
            );
        }
        None => {
            let _ = writeln!(s, "model: {}", c.model);
        }
    }
    if c.contacts_per_step {
        let _ = writeln!(s, "contacts: read once per step, after its last substep");
    }
    if let Some([lo, hi]) = &c.start.turn_degrees {
        let bound = |b: &crate::Bound| match b {
            crate::Bound::Degrees(d) => d.to_string(),
            crate::Bound::Param(n) => n.clone(),
        };
        let _ = writeln!(
            s,
            "start: turned about the centre by U({}, {}) degrees per episode",
            bound(lo),
            bound(hi)
        );
    }
    if c.start.velocity_noise == crate::NoiseKind::Normal {
        let _ = writeln!(s, "start: velocity noise N(0, random_init)");
    }
    let _ = writeln!(s, "agents: {}, {}", c.agents[0], c.agents[1]);
    let files: Vec<&str> = c.sources.iter().map(|f| f.name.as_str()).collect();
    let _ = writeln!(s, "files: {}", files.join(", "));
    let _ = writeln!(s, "source hash: {hash}");

    let _ = writeln!(
        s,
        "\nevents ({}):",
        c.events.iter().filter(|e| e.parent.is_none()).count()
    );
    let width = c.events.iter().map(|e| e.name.len()).max().unwrap_or(0);
    for e in &c.events {
        let indent = if e.parent.is_some() { "    " } else { "  " };
        let _ = writeln!(
            s,
            "{indent}{:width$}  {}",
            e.name,
            describe_event(rules, &e.kind)
        );
    }

    let _ = writeln!(s, "\ntimers ({}):", c.timers.len());
    for t in &c.timers {
        let _ = writeln!(s, "  {t}");
    }
    let order: Vec<String> = c
        .priority
        .iter()
        .map(|p| match p {
            Source::Event(e) => c.events[usize::from(e.0)].name.clone(),
            Source::Timer(t) => format!("{} (timer)", c.timers[*t]),
        })
        .collect();
    let _ = writeln!(s, "\npriority on one step: {}", order.join(" > "));

    if !c.vars.is_empty() {
        let _ = writeln!(
            s,
            "\nvariables of each player ({}), reset at every episode's start:",
            c.vars.len()
        );
        for v in &c.vars {
            if v.flag {
                let _ = writeln!(s, "  flag {}(self)", v.name);
            } else {
                let _ = writeln!(s, "  var {}(self) = {}", v.name, fmt_num(v.init));
            }
        }
    }
    if c.draws {
        let _ = writeln!(
            s,
            "\ndraws: random()/coin() from the episode's own stream (seeded by the match's seed)"
        );
    }

    // The count is of the lines listed below; unused states of an included file say so.
    let used = c.states.iter().filter(|st| st.reachable).count();
    let unused = c.states.len() - used;
    if unused == 0 {
        let _ = writeln!(s, "\nstates ({used}):");
    } else {
        let _ = writeln!(
            s,
            "\nstates ({}: {used} used, {unused} unused):",
            c.states.len()
        );
    }
    let initial = &c.instances[usize::from(c.initial.0)];
    for (i, st) in c.states.iter().enumerate() {
        let name = if st.per_fencer {
            format!("{}(self)", st.name)
        } else {
            st.name.clone()
        };
        let mut tags = Vec::new();
        if initial.decl == i {
            tags.push("initial".to_string());
        }
        if st.terminal {
            tags.push("terminal".to_string());
            let w = match st.winner {
                None => "none".to_string(),
                Some(crate::expr::FencerRef::Me) => "self".to_string(),
                Some(crate::expr::FencerRef::Other) => "opponent".to_string(),
                Some(crate::expr::FencerRef::Fixed(a)) => c.agents[a.index()].clone(),
            };
            tags.push(format!("winner {w}"));
            if let Some(cause) = st.cause {
                tags.push(format!("cause {}", c.causes[usize::from(cause.0)]));
            }
            if let Some(o) = st.outcome {
                tags.push(match o {
                    crate::ruleset::COutcome::Win => "outcome win".to_string(),
                    crate::ruleset::COutcome::Draw => "outcome draw".to_string(),
                    crate::ruleset::COutcome::Timeout => "outcome timeout".to_string(),
                    crate::ruleset::COutcome::Foul(crate::ruleset::Whom::Both) => {
                        "outcome foul by both".to_string()
                    }
                    crate::ruleset::COutcome::Foul(crate::ruleset::Whom::One(a)) => format!(
                        "outcome foul by {}",
                        match a {
                            crate::expr::FencerRef::Me => "self",
                            crate::expr::FencerRef::Other => "opponent",
                            crate::expr::FencerRef::Fixed(f) => c.agents[f.index()].as_str(),
                        }
                    ),
                });
            }
        }
        if !st.reachable {
            tags.push("unused (from an included file)".to_string());
        }
        let _ = writeln!(s, "  {name:20} {}", tags.join(", "));
    }
    let end = match c.end_after {
        StepLength::Steps(n) => format!("{n} step{}", if n == 1 { "" } else { "s" }),
        StepLength::Param(p) => format!(
            "{} = {} step{}",
            c.params[p].name,
            fmt_num(c.params[p].default),
            if c.params[p].default == 1.0 { "" } else { "s" }
        ),
    };
    let _ = writeln!(s, "episode end: the first decisive step + {end}");

    let _ = writeln!(s, "\nparameters ({}):", c.params.len());
    let width = c.params.iter().map(|p| p.name.len()).max().unwrap_or(0);
    for p in &c.params {
        let unit = if p.counts_steps { "  (steps)" } else { "" };
        let _ = writeln!(s, "  {:width$} = {}{unit}", p.name, fmt_num(p.default));
    }

    let _ = writeln!(s, "\nreward terms ({}):", c.terms.len());
    for t in &c.terms {
        let sign = if t.penalty { "-" } else { "+" };
        let w = c.params[t.weight_index].default;
        let _ = writeln!(
            s,
            "  {sign} {} * {}  ({} = {})",
            t.weight,
            t.name,
            t.weight,
            fmt_num(w)
        );
        let _ = writeln!(s, "      {} = {}", t.name, t.text);
    }
    s
}
