//! Expressions to typed nodes: names, operators and their type rules, the compiled size and depth caps.

use crate::agent::Agent;
use crate::ast::{self, BinOp, ExprKind, UnOp};
use crate::diagnostics::{Diagnostic, Span};
use crate::expr::{FencerRef, Len, Node, Op, Ty};
use crate::limits::MAX_EXPR_NODES;
use crate::suggest::closest;

use super::builtins::*;
use super::*;

impl<'a> Compiler<'a> {
    pub(super) fn expr_of(
        &mut self,
        e: &ast::Expr,
        env: &ExprEnv,
        want: Ty,
        what: &str,
    ) -> Option<Node> {
        let n = self.expr(e, env)?;
        if n.ty != want {
            self.err(
                Diagnostic::error(
                    format!(
                        "{what} must be {}, but this is {}",
                        want.describe(),
                        n.ty.describe()
                    ),
                    Some(e.span.clone()),
                )
                .with_label(n.ty.describe().to_string()),
            );
            return None;
        }
        if depth(&n) > MAX_COMPILED_DEPTH {
            self.err(Diagnostic::error(
                format!("this expression nests deeper than {MAX_COMPILED_DEPTH} levels once its `let`s are expanded"),
                Some(e.span.clone()),
            ));
            return None;
        }
        Some(n)
    }

    pub(super) fn count(&mut self, n: usize) -> bool {
        self.nodes = self.nodes.saturating_add(n);
        self.nodes <= MAX_EXPR_NODES
    }

    pub(super) fn expr(&mut self, e: &ast::Expr, env: &ExprEnv) -> Option<Node> {
        if !self.count(1) {
            if !self.node_budget_reported {
                self.node_budget_reported = true;
                self.err(Diagnostic::error(
                    format!(
                        "the rule set's expressions expand to more than {MAX_EXPR_NODES} nodes"
                    ),
                    Some(e.span.clone()),
                ));
            }
            return None;
        }
        let span = &e.span;
        match &e.kind {
            ExprKind::Number(v) => Some(Node {
                ty: Ty::Num,
                op: Op::Const(*v),
            }),
            ExprKind::Name(n) => self.name(n, span, env),
            ExprKind::Agent(kind) => {
                let r = ast::AgentRef {
                    kind: kind.clone(),
                    span: span.clone(),
                };
                let a = self.aref(&r, env.me_ok, env.me_why);
                Some(Node {
                    ty: Ty::Agent,
                    op: agent_marker(a),
                })
            }
            ExprKind::Point(g) => {
                if env.ctx == Ctx::Referee {
                    self.no_bodies(span, "a point");
                    return None;
                }
                let owner = self.aref(&g.owner, env.me_ok, env.me_why);
                let ids: Vec<u16> = g.names.iter().map(|n| self.point(n)).collect();
                if g.set {
                    Some(Node {
                        ty: Ty::Points(ids.len()),
                        op: Op::PointSet(owner, ids),
                    })
                } else {
                    Some(Node {
                        ty: Ty::Point,
                        op: Op::Point(owner, ids[0]),
                    })
                }
            }
            ExprKind::Unary(op, x) => {
                let x = self.expr(x, env)?;
                match op {
                    UnOp::Neg => match x.ty {
                        Ty::Num | Ty::Nums(_) => Some(Node {
                            ty: x.ty,
                            op: Op::Neg(Box::new(x)),
                        }),
                        t => self
                            .type_err(span, format!("`-` needs a number, found {}", t.describe())),
                    },
                    UnOp::Not => match x.ty {
                        Ty::Bool => Some(Node {
                            ty: Ty::Bool,
                            op: Op::Not(Box::new(x)),
                        }),
                        t => self.type_err(
                            span,
                            format!("`not` needs a truth value, found {}", t.describe()),
                        ),
                    },
                }
            }
            ExprKind::Binary(op, l, r) => {
                if matches!(op, BinOp::Div | BinOp::IntDiv | BinOp::Mod) && constant(r) == Some(0.0)
                {
                    // Caught here rather than as a value that is not finite on the first step
                    // that evaluates it, which may come late in an episode or never in a test.
                    self.err(
                        Diagnostic::error(
                            format!("division by zero: the divisor of `{}` is always 0", op.symbol()),
                            Some(r.span.clone()),
                        )
                        .with_label("this is 0")
                        .with_note("nothing divided by 0 has a value; where a divisor may be 0 on some steps, guard it: `if k != 0 then n % k else 0`"),
                    );
                    return None;
                }
                let l = self.expr(l, env);
                let r = self.expr(r, env);
                let (l, r) = (l?, r?);
                self.binary(*op, l, r, span)
            }
            ExprKind::Call { name, args } => self.call(name, args, span, env),
            ExprKind::Cond { cond, then, other } => self.conditional(cond, then, other, env),
        }
    }

    /// `if C then A else B`: C a truth value; A and B of one type (numbers, lists of one length,
    /// truth values or points), or a number beside a list, broadcast as in arithmetic.
    fn conditional(
        &mut self,
        cond: &ast::Expr,
        then: &ast::Expr,
        other: &ast::Expr,
        env: &ExprEnv,
    ) -> Option<Node> {
        let c = self.expr(cond, env);
        let a = self.expr(then, env);
        let b = self.expr(other, env);
        let (c, a, b) = (c?, a?, b?);
        if c.ty != Ty::Bool {
            return self.type_err(
                &cond.span,
                format!(
                    "the condition after `if` must be a truth value, but this is {}",
                    c.ty.describe()
                ),
            );
        }
        let ty = match (a.ty, b.ty) {
            (x, y) if x == y && !matches!(x, Ty::Agent | Ty::Timer) => x,
            (Ty::Nums(n), Ty::Num) | (Ty::Num, Ty::Nums(n)) => Ty::Nums(n),
            (x, y) => {
                let span = Span::new(then.span.file, then.span.range.start..other.span.range.end);
                return self.type_err(
                    &span,
                    format!(
                        "the branches of `if ... then ... else` must have one type, but `then` gives {} and `else` gives {}",
                        x.describe(),
                        y.describe()
                    ),
                );
            }
        };
        Some(Node {
            ty,
            op: Op::Cond(Box::new(c), Box::new(a), Box::new(b)),
        })
    }

    pub(super) fn name(&mut self, n: &str, span: &Span, env: &ExprEnv) -> Option<Node> {
        match n {
            "step" => {
                return Some(Node {
                    ty: Ty::Num,
                    op: Op::Step,
                });
            }
            "since_entry" => {
                if env.ctx == Ctx::Measured {
                    self.err(
                        Diagnostic::error("`since_entry` is a property of the match state, which only guards can read", Some(span.clone())),
                    );
                    return None;
                }
                return Some(Node {
                    ty: Ty::Num,
                    op: Op::SinceEntry,
                });
            }
            _ => {}
        }
        if let Some(&i) = self.param_index.get(n) {
            return Some(Node {
                ty: Ty::Num,
                op: Op::Param(i),
            });
        }
        if let Some(&i) = self.let_index.get(n) {
            if env.ctx == Ctx::Referee {
                self.err(
                    Diagnostic::error(format!("`{n}` is a `let` over the bodies, which a guard or a match reward cannot see"), Some(span.clone())),
                );
                return None;
            }
            let node = self.let_node(i, Some(span))?;
            if !self.count(size(&node)) {
                return None;
            }
            return Some(node);
        }
        if let Some(&t) = self.timer_index.get(n) {
            return Some(Node {
                ty: Ty::Timer,
                op: Op::Running(t),
            });
        }
        if let Some(i) = self.agents.iter().position(|a| a == n) {
            return Some(Node {
                ty: Ty::Agent,
                op: agent_marker(FencerRef::Fixed(Agent::from_index(i).expect("two agents"))),
            });
        }
        let mut candidates: Vec<&str> = self.param_index.keys().map(String::as_str).collect();
        candidates.extend(self.let_index.keys().map(String::as_str));
        candidates.extend(NAMES.iter().map(|(n, _)| *n));
        let mut d = Diagnostic::error(format!("unknown name `{n}`"), Some(span.clone()));
        if let Some(s) = closest(n, candidates) {
            d = d.with_label(format!("did you mean `{s}`?"));
        } else {
            d = d.with_note("a bare name is a parameter, a `let`, `step` or `since_entry`");
        }
        self.err(d);
        None
    }

    pub(super) fn binary(&mut self, op: BinOp, l: Node, r: Node, span: &Span) -> Option<Node> {
        let sym = op.symbol();
        match op {
            BinOp::And | BinOp::Or => {
                if l.ty != Ty::Bool || r.ty != Ty::Bool {
                    let bad = if l.ty != Ty::Bool { l.ty } else { r.ty };
                    return self.type_err(
                        span,
                        format!("`{sym}` joins truth values, found {}", bad.describe()),
                    );
                }
                Some(Node {
                    ty: Ty::Bool,
                    op: Op::Bin(op, Box::new(l), Box::new(r)),
                })
            }
            BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne => {
                if l.ty != Ty::Num || r.ty != Ty::Num {
                    let bad = if l.ty != Ty::Num { l.ty } else { r.ty };
                    return self.type_err(
                        span,
                        format!("`{sym}` compares numbers, found {}", bad.describe()),
                    );
                }
                Some(Node {
                    ty: Ty::Bool,
                    op: Op::Bin(op, Box::new(l), Box::new(r)),
                })
            }
            _ => {
                let ty = match (l.ty, r.ty) {
                    (Ty::Num, Ty::Num) => Ty::Num,
                    (Ty::Nums(n), Ty::Num) | (Ty::Num, Ty::Nums(n)) => Ty::Nums(n),
                    (Ty::Nums(Len::Fixed(a)), Ty::Nums(Len::Fixed(b))) if a == b => {
                        Ty::Nums(Len::Fixed(a))
                    }
                    // Every list whose length only the engine knows is a fencer's actions (or
                    // their `prev`), and both fencers have the same controls: the lengths agree.
                    (Ty::Nums(Len::Dynamic), Ty::Nums(Len::Dynamic)) => Ty::Nums(Len::Dynamic),
                    (Ty::Nums(_), Ty::Nums(_)) => {
                        return self.type_err(
                            span,
                            format!(
                                "`{sym}` between two lists needs both of the same fixed length"
                            ),
                        );
                    }
                    (Ty::Point | Ty::Points(_), _) | (_, Ty::Point | Ty::Points(_)) => {
                        return self.type_err(
                            span,
                            format!("points have no `{sym}`; use dist(), x(), y() or z()"),
                        );
                    }
                    (a, b) => {
                        let bad = if matches!(a, Ty::Num | Ty::Nums(_)) {
                            b
                        } else {
                            a
                        };
                        return self.type_err(
                            span,
                            format!("`{sym}` needs numbers, found {}", bad.describe()),
                        );
                    }
                };
                Some(Node {
                    ty,
                    op: Op::Bin(op, Box::new(l), Box::new(r)),
                })
            }
        }
    }

    pub(super) fn agent_arg(&mut self, e: &ast::Expr, env: &ExprEnv) -> Option<FencerRef> {
        let n = self.expr(e, env)?;
        match (n.ty, &n.op) {
            (Ty::Agent, Op::Score(a)) => Some(*a),
            (t, _) => self
                .type_err(
                    &e.span,
                    format!(
                        "expected a player (`self`, `opponent` or a name), found {}",
                        t.describe()
                    ),
                )
                .map(|_| FencerRef::Me),
        }
    }
}

/// The value of an expression made of numbers and arithmetic alone (no names, no calls), which is
/// the same on every step; `None` for any other.
pub(super) fn constant(e: &ast::Expr) -> Option<f64> {
    match &e.kind {
        ExprKind::Number(v) => Some(*v),
        ExprKind::Unary(UnOp::Neg, x) => Some(-constant(x)?),
        ExprKind::Binary(
            op @ (BinOp::Add
            | BinOp::Sub
            | BinOp::Mul
            | BinOp::Div
            | BinOp::IntDiv
            | BinOp::Mod
            | BinOp::Pow),
            a,
            b,
        ) => {
            let (a, b) = (constant(a)?, constant(b)?);
            Some(crate::expr::arith(*op, a, b))
        }
        _ => None,
    }
}

/// A fencer as an argument: carried in a `Score` op, read back by `agent_arg`.
pub(super) fn agent_marker(a: FencerRef) -> Op {
    Op::Score(a)
}

pub(super) fn children(n: &Node) -> Vec<&Node> {
    match &n.op {
        Op::Neg(x) | Op::Not(x) | Op::MathFn(_, x) | Op::Coord(_, x) => vec![x],
        Op::Bin(_, a, b) | Op::Dist(a, b) => vec![a, b],
        Op::Clip(a, b, c) | Op::Cond(a, b, c) => vec![a, b, c],
        Op::Reduce(_, v) | Op::Centroid(v) => v.iter().collect(),
        _ => Vec::new(),
    }
}

pub(super) fn depth(n: &Node) -> usize {
    1 + children(n).into_iter().map(depth).max().unwrap_or(0)
}

pub(super) fn size(n: &Node) -> usize {
    1 + children(n).into_iter().map(size).sum::<usize>()
}
