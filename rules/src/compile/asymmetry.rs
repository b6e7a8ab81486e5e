//! The agent order of plain states' rules: a `when` rule that mentions `self` is tried for the left
//! fencer, then for the right, and the first that satisfies it is taken; an event both fencers have
//! on one step is offered for the left one first. Where both could match on one step and what the
//! rule does depends on the fencer, the order decides; `rules check` warns there (a warning: the
//! file is valid, and its exit code stays 0).

use std::collections::HashMap;

use crate::ast::{self, Action, AgentRefKind, BinOp, Expr, ExprKind, Who};
use crate::diagnostics::Diagnostic;

use super::*;

impl<'a> Compiler<'a> {
    /// Called for each `when` rule of a plain state that is tried for each fencer in turn.
    pub(super) fn check_when_order(&mut self, r: &ast::Rule, s: &ast::StateDecl) {
        let ast::Trigger::When(cond) = &r.trigger else {
            return;
        };
        let Some(effect) = fencer_effect(r) else {
            return; // the same for either fencer: the order decides nothing
        };
        if exclusive(cond) || r.guard.as_ref().is_some_and(exclusive) {
            return; // at most one fencer satisfies it on a step
        }
        let [left, right] = self.agents.clone();
        self.warnings.push(
            Diagnostic::warning(
                format!(
                    "this `when` rule of state `{}` is tried for `{left}` before `{right}`: on a step where both satisfy it, `{left}` is taken",
                    s.name.name
                ),
                Some(cond.span.clone()),
            )
            .with_label(format!("both players may satisfy this, and `{effect}` depends on which"))
            .with_note(
                "make the condition exclusive (e.g. `and score(self) > score(opponent)`, or `recorded(self)`), or settle a tie in a rule before this one",
            ),
        );
    }
}

impl<'a> Compiler<'a> {
    /// Called for each `on EVENT` rule of a plain state without `by`. On a step where both fencers
    /// have the event, the left one's is offered first; where the rule then leaves the state and
    /// what it does depends on the fencer, the right one's meets the state it entered. If no rule
    /// there takes it (and no `by both` rule here decides such a step), the left fencer is always
    /// the one the rule is about: warn.
    pub(super) fn check_event_order(
        &mut self,
        r: &ast::Rule,
        s: &ast::StateDecl,
        by_name: &HashMap<&str, usize>,
        decls: &[(usize, &ast::StateDecl)],
    ) {
        let ast::Trigger::On { source, by: None } = &r.trigger else {
            return;
        };
        let Some(effect) = fencer_effect(r) else {
            return;
        };
        if r.guard.as_ref().is_some_and(exclusive) {
            return;
        }
        let settled_here = s.rules.iter().any(|x| {
            x.guard.is_none()
                && matches!(&x.trigger, ast::Trigger::On { source: e, by: Some(Who::Both(_)) } if e.name == source.name)
        });
        // Without a target the state stays, and the same rule meets the other fencer's event.
        let Some(target) = &r.target else { return };
        let Some(&next) = by_name.get(target.state.name.as_str()) else {
            return; // an unknown state, reported already
        };
        let next = decls[next].1;
        if settled_here || takes_the_other(next, &source.name, target.arg.as_ref()) {
            return;
        }
        let [left, right] = self.agents.clone();
        let ev = &source.name;
        self.warnings.push(
            Diagnostic::warning(
                format!(
                    "this `on {ev}` rule of state `{}` takes `{left}`'s `{ev}` before `{right}`'s: on a step where both have it, `{right}`'s meets no rule in `{}`",
                    s.name.name, next.name.name
                ),
                Some(source.span.clone()),
            )
            .with_label(format!("both players may have this, and `{effect}` depends on which"))
            .with_note(format!(
                "decide such a step first, with a rule `on {ev} by both ...` in this state, or take the other player's `{ev}` in `{}`",
                next.name.name
            )),
        );
    }
}

/// Whether `next`, entered for `arg` by an event's fencer, has a rule that can take the same event
/// of the other fencer.
fn takes_the_other(next: &ast::StateDecl, event: &str, arg: Option<&ast::AgentRef>) -> bool {
    next.rules.iter().any(|x| {
        let ast::Trigger::On { source, by } = &x.trigger else {
            return false;
        };
        if source.name != event {
            return false;
        }
        match by {
            None => true,
            Some(Who::Both(_)) => false,
            Some(Who::Agent(b)) => match (&b.kind, arg.map(|a| &a.kind)) {
                // Entered for the event's fencer: the other one is the state's opponent.
                (AgentRefKind::Opponent, Some(AgentRefKind::SelfAgent))
                | (AgentRefKind::SelfAgent, Some(AgentRefKind::Opponent)) => true,
                (AgentRefKind::SelfAgent | AgentRefKind::Opponent, _) => false,
                (AgentRefKind::Named(_), _) => true,
            },
        }
    })
}

/// The first part of the rule whose effect depends on which fencer is `self`, as written.
fn fencer_effect(r: &ast::Rule) -> Option<String> {
    if let Some(t) = &r.target
        && let Some(a) = &t.arg
        && relative(&a.kind)
    {
        let who = if a.kind == AgentRefKind::SelfAgent {
            "self"
        } else {
            "opponent"
        };
        return Some(format!("-> {}({who})", t.state.name));
    }
    for a in &r.actions {
        let (word, depends) = match a {
            Action::Score { who, .. } => ("score", who_relative(who)),
            Action::Record { who, .. } => {
                ("record", who.as_ref().is_some_and(|w| relative(&w.kind)))
            }
            Action::Var { op, who, value, .. } => (
                op.word(),
                who_relative(who) || value.as_ref().is_some_and(mentions_self),
            ),
            Action::Start {
                duration: ast::Duration::Expr(e),
                ..
            } => ("start", mentions_self(e)),
            Action::Start { .. } | Action::Stop { .. } | Action::OnGuard(_) => continue,
        };
        if depends {
            return Some(word.to_string());
        }
    }
    None
}

fn relative(k: &AgentRefKind) -> bool {
    matches!(k, AgentRefKind::SelfAgent | AgentRefKind::Opponent)
}

fn who_relative(w: &Who) -> bool {
    matches!(w, Who::Agent(a) if relative(&a.kind))
}

fn mentions_self(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Agent(k) => relative(k),
        ExprKind::Point(g) => relative(&g.owner.kind),
        ExprKind::Call { args, .. } => args.iter().any(mentions_self),
        ExprKind::Unary(_, x) => mentions_self(x),
        ExprKind::Binary(_, a, b) => mentions_self(a) || mentions_self(b),
        ExprKind::Cond { cond, then, other } => {
            mentions_self(cond) || mentions_self(then) || mentions_self(other)
        }
        ExprKind::Number(_) | ExprKind::Name(_) => false,
    }
}

/// Whether at most one fencer can satisfy the condition on a step: one of its conjuncts is
/// `recorded(self)` (one fencer at most is recorded), `first(self)` (one at most had the event
/// first) or a strict comparison of a quantity with its mirror image (`score(self) >
/// score(opponent)`).
fn exclusive(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Binary(BinOp::And, a, b) => exclusive(a) || exclusive(b),
        ExprKind::Binary(BinOp::Lt | BinOp::Gt, a, b) => mirrored(a, b),
        // One fencer at most is recorded, and one at most had the event first.
        ExprKind::Call { name, args } if name.name == "recorded" || name.name == "first" => {
            args.len() == 1 && matches!(&args[0].kind, ExprKind::Agent(k) if relative(k))
        }
        _ => false,
    }
}

fn swap(k: &AgentRefKind) -> AgentRefKind {
    match k {
        AgentRefKind::SelfAgent => AgentRefKind::Opponent,
        AgentRefKind::Opponent => AgentRefKind::SelfAgent,
        named => named.clone(),
    }
}

/// Whether `b` is `a` with `self` and `opponent` exchanged.
fn mirrored(a: &Expr, b: &Expr) -> bool {
    match (&a.kind, &b.kind) {
        (ExprKind::Number(x), ExprKind::Number(y)) => x == y,
        (ExprKind::Name(x), ExprKind::Name(y)) => x == y,
        (ExprKind::Agent(x), ExprKind::Agent(y)) => swap(x) == *y,
        (ExprKind::Point(x), ExprKind::Point(y)) => {
            swap(&x.owner.kind) == y.owner.kind
                && x.names.len() == y.names.len()
                && x.names.iter().zip(&y.names).all(|(p, q)| p.name == q.name)
        }
        (ExprKind::Call { name: f, args: x }, ExprKind::Call { name: g, args: y }) => {
            f.name == g.name && x.len() == y.len() && x.iter().zip(y).all(|(p, q)| mirrored(p, q))
        }
        (ExprKind::Unary(o, x), ExprKind::Unary(p, y)) => o == p && mirrored(x, y),
        (ExprKind::Binary(o, x1, x2), ExprKind::Binary(p, y1, y2)) => {
            o == p && mirrored(x1, y1) && mirrored(x2, y2)
        }
        (
            ExprKind::Cond {
                cond: c1,
                then: t1,
                other: o1,
            },
            ExprKind::Cond {
                cond: c2,
                then: t2,
                other: o2,
            },
        ) => mirrored(c1, c2) && mirrored(t1, t2) && mirrored(o1, o2),
        _ => false,
    }
}
