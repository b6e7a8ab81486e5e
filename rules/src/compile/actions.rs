//! What a rule does when it fires: durations (steps or a step-counting parameter) and actions.

use crate::ast::{self, Duration};
use crate::diagnostics::Diagnostic;
use crate::limits::MAX_STEPS;

use super::*;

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
                    Effect::Start(t, self.duration(duration))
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
