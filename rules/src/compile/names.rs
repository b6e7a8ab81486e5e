//! Names and scopes: clashes between namespaces, parameters, timers and fencers (`self`,
//! `opponent`, an agent's name), each unknown one reported with a suggestion.

use std::collections::HashMap;

use crate::agent::Agent;
use crate::ast::{self, AgentRefKind, Item, Who};
use crate::diagnostics::{Diagnostic, Span};
use crate::expr::FencerRef;
use crate::suggest::closest;

use super::builtins::*;
use super::diag::*;
use super::*;

impl<'a> Compiler<'a> {
    pub(super) fn check_name_clashes(&mut self, items: &[(usize, &'a Item)]) {
        // Events and timers are both triggers (`on NAME`); parameters, lets, timers, agents and the
        // built-in names are all bare names in expressions.
        let mut spaces: HashMap<String, (&'static str, Span)> = HashMap::new();
        for (i, a) in self.agents.clone().iter().enumerate() {
            if !a.is_empty() {
                let span = items
                    .iter()
                    .find_map(|(_, it)| match it {
                        Item::Agents { names, .. } => Some(names[i].span.clone()),
                        _ => None,
                    })
                    .expect("agents were declared");
                spaces.insert(a.clone(), ("agent", span));
            }
        }
        for (_, item) in items {
            let (kind, id) = match item {
                Item::Param { name, .. } => ("parameter", name),
                Item::Let { name, .. } => ("let", name),
                Item::Timer(name) => ("timer", name),
                Item::Event { name, .. } => ("event", name),
                Item::Var { name, .. } => ("variable", name),
                _ => continue,
            };
            // A variable is read as `NAME(WHO)`, the form of a function call.
            if kind == "variable" && function(&id.name).is_some() {
                self.err(Diagnostic::error(
                    format!(
                        "`{}` is a built-in function and cannot be a variable",
                        id.name
                    ),
                    Some(id.span.clone()),
                ));
                continue;
            }
            if is_builtin_name(&id.name) && kind != "event" {
                self.err(Diagnostic::error(
                    format!("`{}` is a built-in name and cannot be a {kind}", id.name),
                    Some(id.span.clone()),
                ));
                continue;
            }
            if let Some((other, other_span)) = spaces.get(&id.name) {
                let note = format!("the {other} is declared at {}", self.where_(other_span));
                self.err(
                    Diagnostic::error(
                        format!(
                            "`{}` is both {} and {}",
                            id.name,
                            article(other),
                            article(kind)
                        ),
                        Some(id.span.clone()),
                    )
                    .with_note(note),
                );
                continue;
            }
            spaces.insert(id.name.clone(), (kind, id.span.clone()));
        }
    }

    pub(super) fn unknown_param(&mut self, id: &ast::Ident) {
        let mut d = Diagnostic::error(
            format!("unknown parameter `{}`", id.name),
            Some(id.span.clone()),
        );
        if let Some(s) = closest(&id.name, self.param_index.keys().map(String::as_str)) {
            d = d.with_label(format!("did you mean `{s}`?"));
        }
        self.err(d);
    }

    pub(super) fn timer(&mut self, id: &ast::Ident) -> usize {
        match self.timer_index.get(&id.name) {
            Some(&t) => t,
            None => {
                let mut d = Diagnostic::error(
                    format!("unknown timer `{}`", id.name),
                    Some(id.span.clone()),
                );
                if let Some(s) = closest(&id.name, self.timer_index.keys().map(String::as_str)) {
                    d = d.with_label(format!("did you mean `{s}`?"));
                } else if self.timers.is_empty() {
                    d = d.with_note(format!("declare it with `timer {}`", id.name));
                }
                self.err(d);
                0
            }
        }
    }

    pub(super) fn aref(&mut self, r: &ast::AgentRef, me_ok: bool, me_why: &str) -> FencerRef {
        match &r.kind {
            AgentRefKind::SelfAgent | AgentRefKind::Opponent => {
                if !me_ok {
                    let word = if r.kind == AgentRefKind::SelfAgent {
                        "self"
                    } else {
                        "opponent"
                    };
                    self.err(
                        Diagnostic::error(
                            format!("`{word}` means no player here"),
                            Some(r.span.clone()),
                        )
                        .with_note(me_why.to_string())
                        .with_note(format!(
                            "name a player instead: `{}` or `{}`",
                            self.agents[0], self.agents[1]
                        )),
                    );
                }
                self.me_used = true;
                if r.kind == AgentRefKind::SelfAgent {
                    FencerRef::Me
                } else {
                    FencerRef::Other
                }
            }
            AgentRefKind::Named(n) => match self.agents.iter().position(|a| a == n) {
                Some(i) => FencerRef::Fixed(Agent::from_index(i).expect("two agents")),
                None => {
                    let mut d =
                        Diagnostic::error(format!("unknown player `{n}`"), Some(r.span.clone()));
                    // `slef` is as likely a typo of the keyword as `lefft` is of a fencer's name.
                    let words = ["self", "opponent"].into_iter();
                    if let Some(s) = closest(n, words.chain(self.agents.iter().map(String::as_str)))
                    {
                        d = d.with_label(format!("did you mean `{s}`?"));
                    } else {
                        d = d.with_note(format!(
                            "the players are `self`, `opponent`, `{}` and `{}`",
                            self.agents[0], self.agents[1]
                        ));
                    }
                    self.err(d);
                    FencerRef::Fixed(Agent::Left)
                }
            },
        }
    }

    pub(super) fn who(&mut self, w: &Who, me_ok: bool, me_why: &str) -> Whom {
        match w {
            Who::Both(_) => Whom::Both,
            Who::Agent(r) => Whom::One(self.aref(r, me_ok, me_why)),
        }
    }
}
