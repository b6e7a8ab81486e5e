//! `priority`: the order in which one step applies its events and timers; every one must be placed.

use std::collections::HashSet;

use crate::ast;
use crate::diagnostics::{Diagnostic, Span};
use crate::suggest::closest;

use super::*;

impl<'a> Compiler<'a> {
    pub(super) fn priority(
        &mut self,
        item: Option<(&Vec<ast::Ident>, &Span)>,
        events: &[EventDecl],
        root_span: Option<Span>,
    ) -> Vec<Source> {
        let mut all: Vec<(String, Source)> = events
            .iter()
            .enumerate()
            .filter(|(_, e)| e.parent.is_none())
            .map(|(i, e)| (e.name.clone(), Source::Event(EventId(i as u16))))
            .collect();
        all.extend(
            self.timers
                .iter()
                .enumerate()
                .map(|(i, t)| (t.clone(), Source::Timer(i))),
        );
        let Some((names, span)) = item else {
            if all.len() > 1 {
                let list: Vec<String> = all.iter().map(|(n, _)| n.clone()).collect();
                self.err(
                    Diagnostic::error(
                        "the rule set has several events and timers but no `priority`",
                        root_span,
                    )
                    .with_note(format!(
                        "state the order in which one step applies them, e.g. `priority {}`",
                        list.join(" > ")
                    )),
                );
            }
            return all.into_iter().map(|(_, s)| s).collect();
        };
        let mut out = Vec::new();
        let mut seen = HashSet::new();
        for n in names {
            match all.iter().find(|(name, _)| name == &n.name) {
                Some((_, src)) => {
                    if !seen.insert(n.name.clone()) {
                        self.err(Diagnostic::error(
                            format!("`{}` appears twice in `priority`", n.name),
                            Some(n.span.clone()),
                        ));
                    } else {
                        out.push(*src);
                    }
                }
                None => {
                    let mut d = Diagnostic::error(
                        format!("unknown event or timer `{}` in `priority`", n.name),
                        Some(n.span.clone()),
                    );
                    if let Some(s) = closest(&n.name, all.iter().map(|(n, _)| n.as_str())) {
                        d = d.with_label(format!("did you mean `{s}`?"));
                    }
                    self.err(d);
                }
            }
        }
        let missing: Vec<String> = all
            .iter()
            .filter(|(n, _)| !seen.contains(n))
            .map(|(n, _)| format!("`{n}`"))
            .collect();
        // An event a file adds to an included sport whose `priority` it does not restate: the mistake
        // is in that file, so point at the event's declaration, with a note at the included line.
        let mut elsewhere = Vec::new();
        for e in events
            .iter()
            .filter(|e| e.parent.is_none() && !seen.contains(&e.name))
        {
            if let Some(at) = &e.span
                && at.file != span.file
            {
                elsewhere.push((e.name.clone(), at.clone()));
            }
        }
        for (name, at) in &elsewhere {
            let note = format!("the `priority` in effect is at {}", self.where_(span));
            self.err(
                Diagnostic::error(
                    format!("event `{name}` has no place in `priority`"),
                    Some(at.clone()),
                )
                .with_label("declared here")
                .with_note(note)
                .with_note(format!(
                    "restate it in this file with `{name}` in it, e.g. `priority {} > {name}`",
                    names
                        .iter()
                        .map(|n| n.name.as_str())
                        .collect::<Vec<_>>()
                        .join(" > ")
                )),
            );
        }
        let missing: Vec<String> = missing
            .into_iter()
            .filter(|m| !elsewhere.iter().any(|(n, _)| format!("`{n}`") == *m))
            .collect();
        if !missing.is_empty() {
            self.err(
                Diagnostic::error(
                    format!("`priority` leaves out {}", missing.join(", ")),
                    Some(span.clone()),
                )
                .with_note("every event and timer must be placed, so that same-step order is never a guess"),
            );
        }
        out
    }
}
