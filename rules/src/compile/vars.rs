//! Per-fencer variables (`var cards(self) = 0`, `flag warned(self)`): the actions that change them
//! and the reads `cards(WHO)` in match-state expressions, each checked against the declaration.

use crate::ast::{self, VarOp, Who};
use crate::diagnostics::{Diagnostic, Span};
use crate::expr::{Node, Op, Ty};
use crate::suggest::closest;

use super::builtins::FUNCTIONS;
use super::*;

impl<'a> Compiler<'a> {
    /// The variable of that name, or an error with a suggestion.
    fn var(&mut self, id: &ast::Ident) -> Option<usize> {
        if let Some(&i) = self.var_index.get(&id.name) {
            return Some(i);
        }
        let mut d = Diagnostic::error(
            format!("unknown variable `{}`", id.name),
            Some(id.span.clone()),
        );
        match closest(&id.name, self.var_index.keys().map(String::as_str)) {
            Some(s) => d = d.with_label(format!("did you mean `{s}`?")),
            None if self.vars.is_empty() => {
                d = d.with_note(format!(
                    "declare it, e.g. `var {}(self) = 0` (a counter) or `flag {}(self)`",
                    id.name, id.name
                ))
            }
            None => {}
        }
        self.err(d);
        None
    }

    /// `add`, `set`, `raise` or `lower`, checked: the variable exists, is a counter for `add`/`set`
    /// (whose value is a number of the match state) and a flag for `raise`/`lower`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn var_action(
        &mut self,
        op: VarOp,
        var: &ast::Ident,
        who: &Who,
        value: Option<&ast::Expr>,
        span: &Span,
        me_ok: bool,
        me_why: &'static str,
    ) -> Option<Effect> {
        let whoc = self.who(who, me_ok, me_why);
        let i = self.var(var)?;
        let flag = self.vars[i].flag;
        let wants_flag = matches!(op, VarOp::Raise | VarOp::Lower);
        if flag != wants_flag {
            let (is, verbs) = if flag {
                ("a flag", "`raise` or `lower` it")
            } else {
                ("a counter", "`add` to it or `set` it to a number")
            };
            let note = format!(
                "`{}` is declared at {}",
                var.name,
                self.where_(&self.vars[i].span)
            );
            self.err(
                Diagnostic::error(
                    format!(
                        "type error: `{}` is {is}, which `{}` cannot change",
                        var.name,
                        op.word()
                    ),
                    Some(span.clone()),
                )
                .with_label(format!("`{}` is {is}: {verbs}", var.name))
                .with_note(note),
            );
            return None;
        }
        let value = match value {
            Some(e) => {
                let env = ExprEnv {
                    ctx: Ctx::Referee,
                    me_ok,
                    me_why,
                };
                Some(self.expr_of(
                    e,
                    &env,
                    Ty::Num,
                    &format!("the value `{}` takes", op.word()),
                )?)
            }
            None => None,
        };
        Some(Effect::Var(op, i, whoc, value))
    }

    /// A read `NAME(WHO)` of a variable, where `NAME` is one (variables are checked before the
    /// built-in functions, whose names they cannot take).
    pub(super) fn var_read(
        &mut self,
        name: &ast::Ident,
        args: &[ast::Expr],
        span: &Span,
        env: &ExprEnv,
    ) -> Option<Option<Node>> {
        let &i = self.var_index.get(&name.name)?;
        if env.ctx == Ctx::Measured {
            self.err(Diagnostic::error(
                format!(
                    "`{}` is a variable of the match state, which only {} can read",
                    name.name,
                    super::builtins::MATCH_READERS
                ),
                Some(span.clone()),
            ));
            return Some(None);
        }
        if args.len() != 1 {
            self.err(
                Diagnostic::error(
                    format!(
                        "variable `{}` takes 1 argument, a player, found {}",
                        name.name,
                        args.len()
                    ),
                    Some(span.clone()),
                )
                .with_label(format!("e.g. `{}(self)`", name.name)),
            );
            return Some(None);
        }
        let Some(a) = self.agent_arg(&args[0], env) else {
            return Some(None);
        };
        let ty = if self.vars[i].flag { Ty::Bool } else { Ty::Num };
        Some(Some(Node {
            ty,
            op: Op::Var(i, a),
        }))
    }

    /// The candidates of a "did you mean" for an unknown function: the built-ins and the variables.
    pub(super) fn callables(&self) -> Vec<&str> {
        FUNCTIONS
            .iter()
            .map(|b| b.name)
            .chain(self.vars.iter().map(|v| v.name.as_str()))
            .collect()
    }
}
