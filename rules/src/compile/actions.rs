//! What a rule does when it fires: durations (steps or a step-counting parameter) and actions.

use crate::ast::{self, Duration};
use crate::diagnostics::Diagnostic;
use crate::expr::Ty;
use crate::limits::MAX_STEPS;

use super::builtins::is_builtin_name;
use super::types::constant;
use super::*;

/// Whether a computed duration rounds to a step count a timer may have: finite, not negative, at
/// most `MAX_STEPS` (the referee checks the same when it evaluates one).
pub(crate) fn steps_in_range(v: f64) -> bool {
    v.is_finite() && v >= 0.0 && v.round() <= f64::from(MAX_STEPS)
}

impl<'a> Compiler<'a> {
    pub(super) fn duration(&mut self, d: &Duration) -> StepLength {
        match d {
            Duration::Steps(n, span) => {
                if *n > u64::from(MAX_STEPS) {
                    self.err(Diagnostic::error(
                        format!("{n} steps is more than the {MAX_STEPS} a duration may have"),
                        Some(span.clone()),
                    ));
                    return StepLength::Steps(0);
                }
                StepLength::Steps(*n as u32)
            }
            Duration::Param(id) => match self.param_index.get(&id.name).copied() {
                Some(i) => {
                    let p = &mut self.params[i];
                    if !p.counts_steps {
                        p.counts_steps = true;
                        let v = p.default;
                        if v < 0.0 || v.fract() != 0.0 || v > f64::from(MAX_STEPS) {
                            let span = p.span.clone();
                            let name = p.name.clone();
                            self.err(
                                Diagnostic::error(
                                    format!(
                                        "parameter `{name}` counts steps, so its default must be a whole number from 0 to {MAX_STEPS}, not {v}"
                                    ),
                                    Some(span),
                                )
                                .with_note(format!("it is used as a step count at {}", self.where_(&id.span))),
                            );
                        }
                    }
                    StepLength::Param(i)
                }
                None => {
                    self.unknown_param(id);
                    StepLength::Steps(0)
                }
            },
            // A number the parser did not take as a step count: a fraction, or too large.
            Duration::Expr(ast::Expr {
                kind: ast::ExprKind::Number(v),
                span,
                ..
            }) => {
                let message = if v.fract() == 0.0 {
                    format!("{v} steps is more than the {MAX_STEPS} a duration may have")
                } else {
                    format!("a step count is a whole number of steps, not {v}")
                };
                self.err(Diagnostic::error(message, Some(span.clone())));
                StepLength::Steps(0)
            }
            // A step count that must stay constant (`end after`): only a `start` computes one.
            Duration::Expr(e) => {
                self.err(
                    Diagnostic::error(
                        "a step count here is a number or a parameter",
                        Some(e.span.clone()),
                    )
                    .with_label("an expression")
                    .with_note(
                        "the episode's end is fixed when the match is decided; give the value a `param`, or compute a timer's duration in `start TIMER EXPR`",
                    ),
                );
                StepLength::Steps(0)
            }
        }
    }

    /// A `start` action's duration: a step count as `duration` reads it, or an expression of the
    /// match state, evaluated when the timer starts (see `Effect::StartAfter`). A constant one is
    /// checked now.
    fn start_effect(
        &mut self,
        t: usize,
        d: &Duration,
        me_ok: bool,
        me_why: &'static str,
    ) -> Effect {
        let e = match d {
            Duration::Param(id)
                if !self.param_index.contains_key(&id.name) && is_builtin_name(&id.name) =>
            {
                let e = ast::Expr {
                    kind: ast::ExprKind::Name(id.name.clone()),
                    span: id.span.clone(),
                    depth: 1,
                };
                return self.start_expr(t, &e, me_ok, me_why);
            }
            Duration::Expr(e) => e,
            _ => return Effect::Start(t, self.duration(d)),
        };
        if let ast::ExprKind::Number(v) = e.kind
            && v.fract() != 0.0
        {
            // A number written out counts whole steps, as it always did; only a computed value is
            // rounded.
            self.err(
                Diagnostic::error(
                    format!("a timer's duration written as a number must be a whole number of steps from 0 to {MAX_STEPS}, not {v}"),
                    Some(e.span.clone()),
                )
                .with_label("not a whole number of steps")
                .with_note("a computed duration is rounded to whole steps; a number written out is not"),
            );
            return Effect::Start(t, StepLength::Steps(0));
        }
        self.start_expr(t, e, me_ok, me_why)
    }

    fn start_expr(&mut self, t: usize, e: &ast::Expr, me_ok: bool, me_why: &'static str) -> Effect {
        if let Some(v) = constant(e)
            && !steps_in_range(v)
        {
            self.err(
                Diagnostic::error(
                    format!("this timer's duration is out of range: always {v} steps, where a duration is from 0 to {MAX_STEPS}"),
                    Some(e.span.clone()),
                )
                .with_label(format!("always {v}")),
            );
            return Effect::Start(t, StepLength::Steps(0));
        }
        let env = ExprEnv {
            ctx: Ctx::Referee,
            me_ok,
            me_why,
        };
        match self.expr_of(e, &env, Ty::Num, "a timer's duration") {
            Some(node) => Effect::StartAfter(t, node),
            None => Effect::Start(t, StepLength::Steps(0)),
        }
    }

    pub(super) fn actions(
        &mut self,
        actions: &[ast::Action],
        me_ok: bool,
        me_why: &'static str,
    ) -> Vec<Effect> {
        let mut out = Vec::new();
        for a in actions {
            out.push(match a {
                ast::Action::Start {
                    timer, duration, ..
                } => {
                    let t = self.timer(timer);
                    self.start_effect(t, duration, me_ok, me_why)
                }
                ast::Action::Stop { timer, .. } => Effect::Stop(self.timer(timer)),
                ast::Action::Score { who, amount, span } => {
                    if *amount > u64::from(u32::MAX) {
                        self.err(Diagnostic::error(
                            "a score step must fit in 32 bits",
                            Some(span.clone()),
                        ));
                    }
                    Effect::Score(
                        self.who(who, me_ok, me_why),
                        (*amount).min(u64::from(u32::MAX)) as u32,
                    )
                }
                ast::Action::Record { who, .. } => {
                    Effect::Record(who.as_ref().map(|w| self.aref(w, me_ok, me_why)))
                }
                ast::Action::OnGuard(_) => Effect::OnGuard,
                ast::Action::Var {
                    op,
                    var,
                    who,
                    value,
                    span,
                } => match self.var_action(*op, var, who, value.as_ref(), span, me_ok, me_why) {
                    Some(a) => a,
                    None => continue,
                },
            });
        }
        out
    }
}
