//! The agent order of `when` rules: in a plain state, a `when` rule that mentions `self` is tried
//! for the left fencer, then for the right, and the first that satisfies it is taken. Where both
//! could satisfy it on one step and what it does depends on the fencer, the order decides; `rules
//! check` warns there (a warning: the file is valid, and its exit code stays 0).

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
            .with_label(format!("both fencers may satisfy this, and `{effect}` depends on which"))
            .with_note(
                "make the condition exclusive (e.g. `and score(self) > score(opponent)`, or `recorded(self)`), or settle a tie in a rule before this one",
            ),
        );
    }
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
/// `recorded(self)` (one fencer at most is recorded) or a strict comparison of a quantity with its
/// mirror image (`score(self) > score(opponent)`).
fn exclusive(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Binary(BinOp::And, a, b) => exclusive(a) || exclusive(b),
        ExprKind::Binary(BinOp::Lt | BinOp::Gt, a, b) => mirrored(a, b),
        ExprKind::Call { name, args } if name.name == "recorded" => {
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
