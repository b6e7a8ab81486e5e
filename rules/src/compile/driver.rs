//! The compiler's driver: its phases in order over the merged declarations.

use std::sync::Arc;

use crate::ast::{self, Item};
use crate::diagnostics::{Diagnostic, Span};
use crate::expr::{Node, Op, Ty};
use crate::limits::MAX_EXPR_NODES;
use crate::params::ParamDecl;
use crate::suggest::closest;

use super::*;

impl<'a> Compiler<'a> {
    pub(super) fn run(&mut self) -> Option<Compiled> {
        let merged = self.merge();
        let items = &merged.items;

        let (have_agents, have_model) = self.declare_agents_and_model(items);
        let root = self.root_file();
        let root_span = Some(Span::new(root, 0..0));
        if !have_agents {
            self.err(
                Diagnostic::error("the rule set names no agents", root_span.clone())
                    .with_note("add a line such as `agents left, right`"),
            );
        }
        if !have_model {
            self.err(
                Diagnostic::error("the rule set names no model", root_span.clone())
                    .with_note("add a line such as `model foil`"),
            );
        }

        self.declare_names(items);
        let events = self.events(items, &root_span);
        let terms = self.terms(items);
        let (start_actions, end_after, priority) = self.singletons(items, &events, &root_span);

        // The state machine last: its rules name the events, timers and parameters above.
        let (states, instances, causes, initial) = self.states(items, &events);

        if self.nodes > MAX_EXPR_NODES && !self.node_budget_reported {
            self.err(Diagnostic::error(
                format!("the rule set's expressions expand to more than {MAX_EXPR_NODES} nodes"),
                root_span,
            ));
        }
        let param_names: Arc<[String]> = self.params.iter().map(|p| p.name.clone()).collect();
        Some(Compiled {
            sources: Arc::new(Vec::new()),
            root_name: self
                .loaded
                .sources
                .get(root)
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            hash: [0; 32],
            agents: self.agents.clone(),
            model: self.model.clone(),
            model_file: self.model_file.take(),
            params: self.params.clone(),
            param_names,
            points: self.points.clone(),
            events,
            timers: self.timers.clone(),
            terms,
            states,
            instances,
            causes,
            priority,
            start_actions,
            end_after,
            contacts_per_step: items
                .iter()
                .any(|(_, i)| matches!(i, Item::Contacts { per_step: true, .. })),
            start: self.start_decl(items),
            initial: initial?,
            prev_exprs: std::mem::take(&mut self.prev_exprs),
            prev_offsets: std::mem::take(&mut self.prev_offsets),
            prev_len: self.prev_len,
            vars: self.vars.clone(),
            draws: self.draws,
            reads_order: self.reads_order,
            warnings: Vec::new(),
            contact_warnings: Vec::new(),
        })
    }

    /// `agents` and `model`: the fencers' names and the model the points are checked against;
    /// whether each was given.
    fn declare_agents_and_model(&mut self, items: &[(usize, &'a Item)]) -> (bool, bool) {
        let mut have_agents = false;
        let mut have_model = false;
        for (_, item) in items {
            match item {
                Item::Agents { names, .. } => {
                    have_agents = true;
                    if names[0].name == names[1].name {
                        self.err(
                            Diagnostic::error(
                                "the two agents need different names",
                                Some(names[1].span.clone()),
                            )
                            .with_label(format!("`{}` again", names[1].name)),
                        );
                    }
                    self.agents = [names[0].name.clone(), names[1].name.clone()];
                }
                Item::Model(m) => {
                    have_model = true;
                    self.model = m.name.name.clone();
                    if m.path {
                        self.read_model_file(&m.name);
                        continue;
                    }
                    // Without a vocabulary (a caller that only parses and runs the referee), the
                    // model's names are not checked and an unknown model is not worth a warning.
                    let Some(vocab) = self.vocab else { continue };
                    self.parts = vocab.model(&m.name.name).cloned().map(Arc::new);
                    if self.parts.is_none() {
                        let mut d = Diagnostic::warning(
                            format!(
                                "model `{}` is not one piste builds; point names are not checked",
                                m.name.name
                            ),
                            Some(m.name.span.clone()),
                        );
                        // A near miss of a shipped name is a typo; anything else may be meant
                        // as a model of the user's own.
                        if let Some(s) = closest(&m.name.name, vocab.model_names()) {
                            d = d.with_label(format!("did you mean `{s}`?"));
                        } else {
                            d = d.with_note(
                                "a model file of your own is named by its path, in quotes: `model \"my_sport.xml\"`",
                            );
                        }
                        self.warnings.push(d);
                    }
                }
                _ => {}
            }
        }
        (have_agents, have_model)
    }

    /// Every declared name into its namespace, then the clashes between namespaces.
    fn declare_names(&mut self, items: &[(usize, &'a Item)]) {
        for (_, item) in items {
            match item {
                Item::Param { name, value, .. } => {
                    self.param_index
                        .insert(name.name.clone(), self.params.len());
                    self.params.push(ParamDecl {
                        name: name.name.clone(),
                        default: *value,
                        span: name.span.clone(),
                        counts_steps: false,
                    });
                }
                Item::Let { name, expr } => {
                    self.let_index.insert(name.name.clone(), self.lets.len());
                    self.lets.push((name.clone(), expr));
                }
                Item::Timer(name) => {
                    self.timer_index
                        .insert(name.name.clone(), self.timers.len());
                    self.timers.push(name.name.clone());
                }
                Item::Event { name, .. } => {
                    self.event_index
                        .insert(name.name.clone(), self.event_index.len());
                }
                Item::Var {
                    name, flag, init, ..
                } => {
                    self.var_index.insert(name.name.clone(), self.vars.len());
                    self.vars.push(VarDecl {
                        name: name.name.clone(),
                        flag: *flag,
                        init: *init,
                        span: name.span.clone(),
                    });
                }
                _ => {}
            }
        }
        self.let_cache = vec![None; self.lets.len()];
        self.let_active = vec![false; self.lets.len()];
        self.check_name_clashes(items);
    }

    /// The events: conditions compiled, contacts resolved, each alternative of `a | b` a child event.
    fn events(&mut self, items: &[(usize, &'a Item)], root_span: &Option<Span>) -> Vec<EventDecl> {
        let mut events: Vec<EventDecl> = Vec::new();
        let mut alternatives: Vec<EventDecl> = Vec::new();
        let declared_events = self.event_index.len();
        for (_, item) in items {
            if let Item::Event { name, body } = item {
                let id = events.len();
                let kind = match body {
                    ast::EventBody::Condition(e) => {
                        let env = ExprEnv {
                            ctx: Ctx::Measured,
                            me_ok: true,
                            me_why: "",
                        };
                        let node = self.expr_of(e, &env, Ty::Bool, "an event condition");
                        let node = node.unwrap_or(Node {
                            ty: Ty::Bool,
                            op: Op::Const(0.0),
                        });
                        let uses_measure = node.uses_measure(&self.prev_exprs);
                        EventKind::Condition(Condition {
                            node,
                            uses_measure,
                            text: self.text_of(&e.span),
                        })
                    }
                    ast::EventBody::Contacts(alts) if alts.len() == 1 => self.contact(&alts[0]),
                    ast::EventBody::Contacts(alts) => {
                        let mut ids = Vec::new();
                        for (k, alt) in alts.iter().enumerate() {
                            let child = declared_events + alternatives.len();
                            ids.push(EventId(child as u16));
                            let kind = self.contact(alt);
                            alternatives.push(EventDecl {
                                name: format!("{}.{}", name.name, k + 1),
                                kind,
                                parent: Some(EventId(id as u16)),
                                span: Some(alt.span.clone()),
                            });
                        }
                        EventKind::AnyOf(ids)
                    }
                };
                events.push(EventDecl {
                    name: name.name.clone(),
                    kind,
                    parent: None,
                    span: Some(name.span.clone()),
                });
            }
        }
        events.extend(alternatives);
        if events.len() > usize::from(u16::MAX) {
            self.err(Diagnostic::error("too many events", root_span.clone()));
        }
        events
    }

    /// Every `let` (checked even where unused), then the shaped reward terms.
    fn terms(&mut self, items: &[(usize, &'a Item)]) -> Vec<RewardTermDecl> {
        for i in 0..self.lets.len() {
            self.let_node(i, None);
        }
        let mut terms = Vec::new();
        for (_, item) in items {
            if let Item::Term {
                penalty,
                name,
                weight,
                expr,
                span,
            } = item
            {
                let env = ExprEnv {
                    ctx: Ctx::Measured,
                    me_ok: true,
                    me_why: "",
                };
                let node = self.expr_of(expr, &env, Ty::Num, "a reward term");
                let weight_index = match self.param_index.get(&weight.name) {
                    Some(&i) => i,
                    None => {
                        self.unknown_param(weight);
                        0
                    }
                };
                terms.push(RewardTermDecl {
                    name: name.name.clone(),
                    weight: weight.name.clone(),
                    penalty: *penalty,
                    text: self.text_of(&expr.span),
                    weight_index,
                    expr: node.unwrap_or(Node {
                        ty: Ty::Num,
                        op: Op::Const(0.0),
                    }),
                    span: span.clone(),
                });
            }
        }
        terms
    }

    /// `start turn` and `start velocity noise`; a turn range that is reversed or wider than a full
    /// turn is refused at its place.
    fn start_decl(&mut self, items: &[(usize, &'a Item)]) -> crate::StartDecl {
        let mut start = crate::StartDecl::default();
        for (_, item) in items {
            match item {
                Item::StartTurn { lo, hi, span } => {
                    let (Some(lo), Some(hi)) = (self.turn_bound(lo), self.turn_bound(hi)) else {
                        continue;
                    };
                    let defaults = |b: &crate::Bound| match b {
                        crate::Bound::Degrees(d) => *d,
                        crate::Bound::Param(n) => self.params[self.param_index[n]].default,
                    };
                    if let Some(problem) = crate::turn_range_problem(defaults(&lo), defaults(&hi)) {
                        self.err(Diagnostic::error(problem, Some(span.clone())));
                    } else {
                        start.turn_degrees = Some([lo, hi]);
                    }
                }
                Item::StartNoise { normal, .. } => {
                    start.velocity_noise = if *normal {
                        crate::NoiseKind::Normal
                    } else {
                        crate::NoiseKind::Uniform
                    };
                }
                _ => {}
            }
        }
        start
    }

    /// A turn bound: its degrees, or a declared parameter (an unknown one is reported).
    fn turn_bound(&mut self, b: &ast::TurnBound) -> Option<crate::Bound> {
        match b {
            ast::TurnBound::Degrees(d) => Some(crate::Bound::Degrees(*d)),
            ast::TurnBound::Param(id) if self.param_index.contains_key(&id.name) => {
                Some(crate::Bound::Param(id.name.clone()))
            }
            ast::TurnBound::Param(id) => {
                self.unknown_param(id);
                None
            }
        }
    }

    /// The singletons: `at start`, `end after` and `priority`.
    fn singletons(
        &mut self,
        items: &[(usize, &'a Item)],
        events: &[EventDecl],
        root_span: &Option<Span>,
    ) -> (Vec<Effect>, StepLength, Vec<Source>) {
        let mut start_actions = Vec::new();
        let mut end_after = StepLength::Steps(0);
        let mut priority_item = None;
        for (_, item) in items {
            match item {
                Item::Start { actions, .. } => {
                    start_actions =
                        self.actions(actions, false, "`at start` happens before any player acts");
                }
                Item::End { after, .. } => end_after = self.duration(after),
                Item::Priority { names, span } => priority_item = Some((names, span)),
                _ => {}
            }
        }
        let priority = self.priority(priority_item, events, root_span.clone());
        (start_actions, end_after, priority)
    }
}
