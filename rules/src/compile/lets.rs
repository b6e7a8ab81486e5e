//! `let`s: each compiled once, dependencies first, cycles reported, expanded where used.

use crate::ast::{self, ExprKind};
use crate::diagnostics::{Diagnostic, Span};
use crate::expr::Node;

use super::builtins::*;
use super::types::*;
use super::*;

impl<'a> Compiler<'a> {
    pub(super) fn let_node(&mut self, i: usize, use_span: Option<&Span>) -> Option<Node> {
        if let Some(done) = &self.let_cache[i] {
            return done.clone();
        }
        if !self.let_active[i] {
            self.expand_lets_used_by(i);
        }
        if self.let_active[i] {
            let (name, _) = &self.lets[i];
            let span = use_span.cloned().unwrap_or_else(|| name.span.clone());
            self.err(Diagnostic::error(
                format!(
                    "`let {}` refers to itself, directly or through other `let`s",
                    name.name
                ),
                Some(span),
            ));
            return None;
        }
        self.let_active[i] = true;
        let expr = self.lets[i].1;
        let env = ExprEnv {
            ctx: Ctx::Measured,
            me_ok: true,
            me_why: "",
        };
        let mut n = self.expr(expr, &env);
        self.let_active[i] = false;
        // Every `let` used inside was checked already, so this recursion is bounded by the parse-time
        // depth cap plus MAX_COMPILED_DEPTH.
        if let Some(node) = &n {
            let d = depth(node);
            if d > MAX_COMPILED_DEPTH {
                let (name, _) = &self.lets[i];
                let span = name.span.clone();
                self.err(Diagnostic::error(
                    format!("`let {}` nests deeper than {MAX_COMPILED_DEPTH} levels once the `let`s it uses are expanded", name.name),
                    Some(span),
                ));
                n = None;
            }
        }
        self.let_cache[i] = Some(n.clone());
        n
    }

    /// Compiles every `let` that `let i` uses, directly or not, dependencies first, with an explicit
    /// stack: a chain of thousands of `let`s, each using the one before, would otherwise recurse once
    /// per link through `expr` and `let_node` and overflow the stack. Afterwards compiling `let i`
    /// finds each `let` it names already compiled (or on the stack: a cycle, reported there).
    pub(super) fn expand_lets_used_by(&mut self, i: usize) {
        let mut stack: Vec<(usize, Vec<usize>, usize)> = Vec::new();
        let deps = self.lets_named_in(self.lets[i].1);
        self.let_active[i] = true;
        stack.push((i, deps, 0));
        while let Some((j, deps, k)) = stack.last_mut() {
            if let Some(&d) = deps.get(*k) {
                *k += 1;
                if self.let_cache[d].is_none() && !self.let_active[d] {
                    let dd = self.lets_named_in(self.lets[d].1);
                    self.let_active[d] = true;
                    stack.push((d, dd, 0));
                }
                continue;
            }
            let j = *j;
            stack.pop();
            self.let_active[j] = false;
            if j != i {
                self.let_node(j, None);
            }
        }
    }

    /// The `let`s an expression names, in the order the compiler meets them, each once.
    pub(super) fn lets_named_in(&self, e: &ast::Expr) -> Vec<usize> {
        fn walk(c: &Compiler<'_>, e: &ast::Expr, out: &mut Vec<usize>) {
            match &e.kind {
                ExprKind::Name(n) => {
                    if is_builtin_name(n) || c.param_index.contains_key(n) {
                        return;
                    }
                    if let Some(&i) = c.let_index.get(n)
                        && !out.contains(&i)
                    {
                        out.push(i);
                    }
                }
                ExprKind::Unary(_, x) => walk(c, x, out),
                ExprKind::Binary(_, l, r) => {
                    walk(c, l, out);
                    walk(c, r, out);
                }
                ExprKind::Call { args, .. } => args.iter().for_each(|a| walk(c, a, out)),
                ExprKind::Cond { cond, then, other } => {
                    walk(c, cond, out);
                    walk(c, then, out);
                    walk(c, other, out);
                }
                ExprKind::Number(_) | ExprKind::Agent(_) | ExprKind::Point(_) => {}
            }
        }
        // The parser caps an expression's depth (limits::MAX_EXPR_DEPTH), so this walk is shallow.
        let mut out = Vec::new();
        walk(self, e, &mut out);
        out
    }
}
