//! The built-in functions and names, in one table each: name, arity and the context that may read
//! them (the bodies, the match state, or either); `call` type-checks each function's arguments.

use crate::ast::{self, ExprKind};
use crate::diagnostics::{Diagnostic, Span};
use crate::expr::{Len, MathFn, Node, Op, Red, Ty};
use crate::limits::MAX_PREV_LIST;
use crate::suggest::closest;

use super::*;

/// What a built-in reads, and so where it may be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Reads {
    /// Only its arguments: anywhere.
    Any,
    /// The bodies or the actions: event conditions, reward terms and `let`s.
    Bodies,
    /// The match state (scores, timers, records): guards and match rewards.
    Match,
}

/// The expressions that may read the match state (and draw `random()`, `coin()`), as the
/// diagnostics list them: every expression compiled in `Ctx::Referee`.
pub(super) const MATCH_READERS: &str =
    "guards, `when` conditions, the values of `add` and `set`, timer durations and match rewards";

/// Which built-in function.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Fun {
    Exp,
    Abs,
    Sqrt,
    Log,
    Clip,
    Min,
    Max,
    Sum,
    Mean,
    Dist,
    X,
    Y,
    Z,
    Action,
    Prev,
    Score,
    Running,
    Expired,
    Remaining,
    Recorded,
    Random,
    Coin,
    First,
}

/// A built-in function: its name, its fewest and most arguments (`usize::MAX`: any number), and what
/// it reads. Argument types are checked per function in `call`.
#[derive(Debug)]
pub(super) struct Builtin {
    pub(super) name: &'static str,
    pub(super) fun: Fun,
    pub(super) arity: (usize, usize),
    pub(super) reads: Reads,
}

const fn f(name: &'static str, fun: Fun, arity: (usize, usize), reads: Reads) -> Builtin {
    Builtin {
        name,
        fun,
        arity,
        reads,
    }
}

const ANY: usize = usize::MAX;

/// Every built-in function (also the candidates of a "did you mean").
pub(super) const FUNCTIONS: &[Builtin] = &[
    f("exp", Fun::Exp, (1, 1), Reads::Any),
    f("abs", Fun::Abs, (1, 1), Reads::Any),
    f("sqrt", Fun::Sqrt, (1, 1), Reads::Any),
    f("log", Fun::Log, (1, 1), Reads::Any),
    f("clip", Fun::Clip, (3, 3), Reads::Any),
    f("min", Fun::Min, (1, ANY), Reads::Any),
    f("max", Fun::Max, (1, ANY), Reads::Any),
    f("sum", Fun::Sum, (1, ANY), Reads::Any),
    f("mean", Fun::Mean, (1, ANY), Reads::Any),
    f("dist", Fun::Dist, (2, 2), Reads::Bodies),
    f("x", Fun::X, (1, 1), Reads::Bodies),
    f("y", Fun::Y, (1, 1), Reads::Bodies),
    f("z", Fun::Z, (1, 1), Reads::Bodies),
    f("action", Fun::Action, (1, 2), Reads::Bodies),
    f("prev", Fun::Prev, (1, 1), Reads::Bodies),
    f("score", Fun::Score, (1, 1), Reads::Match),
    f("running", Fun::Running, (1, 1), Reads::Match),
    f("expired", Fun::Expired, (1, 1), Reads::Match),
    f("remaining", Fun::Remaining, (1, 1), Reads::Match),
    f("recorded", Fun::Recorded, (1, 1), Reads::Match),
    f("random", Fun::Random, (0, 0), Reads::Match),
    f("coin", Fun::Coin, (0, 0), Reads::Match),
    f("first", Fun::First, (1, 1), Reads::Match),
];

/// The built-in function of that name.
pub(super) fn function(name: &str) -> Option<&'static Builtin> {
    FUNCTIONS.iter().find(|b| b.name == name)
}

/// Names an expression may use without declaring them, and what each reads.
pub(super) const NAMES: &[(&str, Reads)] = &[("step", Reads::Any), ("since_entry", Reads::Match)];

/// Whether `name` is a built-in name (`step`, `since_entry`).
pub(super) fn is_builtin_name(name: &str) -> bool {
    NAMES.iter().any(|(n, _)| *n == name)
}

impl<'a> Compiler<'a> {
    pub(super) fn call(
        &mut self,
        name: &ast::Ident,
        args: &[ast::Expr],
        span: &Span,
        env: &ExprEnv,
    ) -> Option<Node> {
        if let Some(read) = self.var_read(name, args, span, env) {
            return read;
        }
        let f = name.name.as_str();
        let Some(b) = function(f) else {
            let mut d =
                Diagnostic::error(format!("unknown function `{f}`"), Some(name.span.clone()));
            if let Some(s) = closest(f, self.callables()) {
                d = d.with_label(format!("did you mean `{s}`?"));
            }
            self.err(d);
            return None;
        };
        match (b.reads, env.ctx) {
            (Reads::Bodies, Ctx::Referee) => {
                self.no_bodies(span, &format!("`{f}`"));
                return None;
            }
            (Reads::Match, Ctx::Measured) => {
                self.err(Diagnostic::error(
                    format!("`{f}` reads the match state, which only {MATCH_READERS} can read"),
                    Some(span.clone()),
                ));
                return None;
            }
            _ => {}
        }
        let (lo, hi) = b.arity;
        if args.len() < lo || args.len() > hi {
            let want = if lo == 0 && hi == 0 {
                "no".to_string()
            } else if lo == hi {
                format!("{lo}")
            } else if hi == usize::MAX {
                format!("at least {lo}")
            } else {
                format!("{lo} or {hi}")
            };
            self.err(Diagnostic::error(
                format!(
                    "`{f}` takes {want} argument{}, found {}",
                    if hi == 1 && lo == 1 { "" } else { "s" },
                    args.len()
                ),
                Some(span.clone()),
            ));
            return None;
        }
        match b.fun {
            Fun::Exp | Fun::Abs | Fun::Sqrt | Fun::Log => {
                let x = self.expr(&args[0], env)?;
                let g = match b.fun {
                    Fun::Exp => MathFn::Exp,
                    Fun::Abs => MathFn::Abs,
                    Fun::Sqrt => MathFn::Sqrt,
                    _ => MathFn::Log,
                };
                match x.ty {
                    Ty::Num | Ty::Nums(_) => Some(Node {
                        ty: x.ty,
                        op: Op::MathFn(g, Box::new(x)),
                    }),
                    t => self.type_err(
                        &args[0].span,
                        format!("`{f}` needs a number, found {}", t.describe()),
                    ),
                }
            }
            Fun::Clip => {
                let x = self.expr(&args[0], env);
                let lo = self.expr(&args[1], env);
                let hi = self.expr(&args[2], env);
                let (x, lo, hi) = (x?, lo?, hi?);
                if !matches!(x.ty, Ty::Num | Ty::Nums(_)) {
                    return self.type_err(
                        &args[0].span,
                        format!("`clip` limits a number, found {}", x.ty.describe()),
                    );
                }
                if lo.ty != Ty::Num || hi.ty != Ty::Num {
                    return self.type_err(span, "`clip`'s bounds must be numbers".to_string());
                }
                Some(Node {
                    ty: x.ty,
                    op: Op::Clip(Box::new(x), Box::new(lo), Box::new(hi)),
                })
            }
            Fun::Min | Fun::Max | Fun::Sum | Fun::Mean => {
                let mut nodes = Vec::new();
                let mut ok = true;
                for a in args {
                    match self.expr(a, env) {
                        Some(n) => nodes.push((n, a.span.clone())),
                        None => ok = false,
                    }
                }
                if !ok {
                    return None;
                }
                let all_points = nodes
                    .iter()
                    .all(|(n, _)| matches!(n.ty, Ty::Point | Ty::Points(_)));
                if b.fun == Fun::Mean && all_points {
                    return Some(Node {
                        ty: Ty::Point,
                        op: Op::Centroid(nodes.into_iter().map(|(n, _)| n).collect()),
                    });
                }
                for (n, sp) in &nodes {
                    if !matches!(n.ty, Ty::Num | Ty::Nums(_)) {
                        let hint = if matches!(n.ty, Ty::Point | Ty::Points(_)) {
                            "; `mean` of points only gives their centre"
                        } else {
                            ""
                        };
                        return self.type_err(
                            sp,
                            format!(
                                "`{f}` takes numbers or lists of numbers, found {}{hint}",
                                n.ty.describe()
                            ),
                        );
                    }
                }
                let red = match b.fun {
                    Fun::Min => Red::Min,
                    Fun::Max => Red::Max,
                    Fun::Sum => Red::Sum,
                    _ => Red::Mean,
                };
                Some(Node {
                    ty: Ty::Num,
                    op: Op::Reduce(red, nodes.into_iter().map(|(n, _)| n).collect()),
                })
            }
            Fun::Dist => {
                let a = self.expr(&args[0], env);
                let b = self.expr(&args[1], env);
                let (a, b) = (a?, b?);
                let ty = match (a.ty, b.ty) {
                    (Ty::Point, Ty::Point) => Ty::Num,
                    (Ty::Point, Ty::Points(n)) | (Ty::Points(n), Ty::Point) => {
                        Ty::Nums(Len::Fixed(n))
                    }
                    (Ty::Points(n), Ty::Points(m)) if n == m => Ty::Nums(Len::Fixed(n)),
                    (Ty::Points(_), Ty::Points(_)) => {
                        return self.type_err(
                            span,
                            "`dist` between two point sets needs sets of the same size".to_string(),
                        );
                    }
                    (x, y) => {
                        let bad = if matches!(x, Ty::Point | Ty::Points(_)) {
                            y
                        } else {
                            x
                        };
                        return self.type_err(
                            span,
                            format!("`dist` measures between points, found {}", bad.describe()),
                        );
                    }
                };
                Some(Node {
                    ty,
                    op: Op::Dist(Box::new(a), Box::new(b)),
                })
            }
            Fun::X | Fun::Y | Fun::Z => {
                let p = self.expr(&args[0], env)?;
                let axis = match b.fun {
                    Fun::X => 0,
                    Fun::Y => 1,
                    _ => 2,
                };
                let ty = match p.ty {
                    Ty::Point => Ty::Num,
                    Ty::Points(n) => Ty::Nums(Len::Fixed(n)),
                    t => {
                        return self.type_err(
                            &args[0].span,
                            format!("`{f}` takes a point, found {}", t.describe()),
                        );
                    }
                };
                Some(Node {
                    ty,
                    op: Op::Coord(axis, Box::new(p)),
                })
            }
            Fun::Action => {
                let a = self.agent_arg(&args[0], env)?;
                if args.len() == 1 {
                    return Some(Node {
                        ty: Ty::Nums(Len::Dynamic),
                        op: Op::Action(a),
                    });
                }
                match &args[1].kind {
                    ExprKind::Number(v) if *v >= 0.0 && v.fract() == 0.0 && *v < 1e6 => {
                        Some(Node { ty: Ty::Num, op: Op::ActionAt(a, *v as usize) })
                    }
                    _ => self.type_err(&args[1].span, "`action`'s index must be a whole number written out (0 for the first control)".to_string()),
                }
            }
            Fun::Prev => {
                let x = self.expr(&args[0], env)?;
                // A list keeps one value per element: as many as a point set has, or, for a list
                // only the engine knows the length of (a fencer's actions), up to a fixed capacity.
                let width = match x.ty {
                    Ty::Num => 1,
                    Ty::Nums(Len::Fixed(n)) => n,
                    Ty::Nums(Len::Dynamic) => MAX_PREV_LIST,
                    t => {
                        return self.type_err(
                            &args[0].span,
                            format!(
                                "`prev` remembers a number or a list of numbers, found {}",
                                t.describe()
                            ),
                        );
                    }
                };
                let ty = x.ty;
                let slot = self.prev_exprs.len();
                self.prev_exprs.push(x);
                self.prev_offsets.push(self.prev_len);
                self.prev_len += width;
                Some(Node {
                    ty,
                    op: Op::Prev(slot),
                })
            }
            Fun::Random | Fun::Coin => {
                self.draws = true;
                Some(if b.fun == Fun::Random {
                    Node {
                        ty: Ty::Num,
                        op: Op::Random,
                    }
                } else {
                    Node {
                        ty: Ty::Bool,
                        op: Op::Coin,
                    }
                })
            }
            Fun::First => {
                let a = self.agent_arg(&args[0], env)?;
                if !self.order_ok {
                    self.err(
                        Diagnostic::error(
                            "`first` compares when the two players' instances of the rule's event happened, so only an `on EVENT` rule can read it",
                            Some(span.clone()),
                        )
                        .with_note("use it in the guard or the actions of a rule such as `on touch by opponent if first(self) ...`"),
                    );
                    return None;
                }
                self.reads_order = true;
                Some(Node {
                    ty: Ty::Bool,
                    op: Op::First(a),
                })
            }
            Fun::Score | Fun::Recorded => {
                let a = self.agent_arg(&args[0], env)?;
                if b.fun == Fun::Score {
                    Some(Node {
                        ty: Ty::Num,
                        op: Op::Score(a),
                    })
                } else {
                    Some(Node {
                        ty: Ty::Bool,
                        op: Op::Recorded(a),
                    })
                }
            }
            Fun::Running | Fun::Expired | Fun::Remaining => {
                let t = match &args[0].kind {
                    ExprKind::Name(n) => {
                        let id = ast::Ident {
                            name: n.clone(),
                            span: args[0].span.clone(),
                        };
                        self.timer(&id)
                    }
                    _ => {
                        return self.type_err(&args[0].span, format!("`{f}` takes a timer's name"));
                    }
                };
                Some(match b.fun {
                    Fun::Running => Node {
                        ty: Ty::Bool,
                        op: Op::Running(t),
                    },
                    Fun::Expired => Node {
                        ty: Ty::Bool,
                        op: Op::Expired(t),
                    },
                    _ => Node {
                        ty: Ty::Num,
                        op: Op::Remaining(t),
                    },
                })
            }
        }
    }
}
