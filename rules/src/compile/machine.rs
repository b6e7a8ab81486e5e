//! The state machine: state instances, the rules of each state, reachability from the initial state
//! and the check that every reachable state can end.

use std::collections::{HashMap, VecDeque};

use crate::agent::Agent;
use crate::ast::{self, AgentRefKind, Item, Trigger};
use crate::diagnostics::{Diagnostic, Span};
use crate::expr::Ty;
use crate::suggest::closest;

use super::*;

impl<'a> Compiler<'a> {
    #[allow(clippy::type_complexity)]
    pub(super) fn states(
        &mut self,
        items: &[(usize, &'a Item)],
        events: &[EventDecl],
    ) -> (Vec<CState>, Vec<StateInst>, Vec<String>, Option<StateId>) {
        let decls: Vec<(usize, &ast::StateDecl)> = items
            .iter()
            .filter_map(|(f, it)| match it {
                Item::State(s) => Some((*f, s)),
                _ => None,
            })
            .collect();
        let by_name: HashMap<&str, usize> = decls
            .iter()
            .enumerate()
            .map(|(i, (_, s))| (s.name.name.as_str(), i))
            .collect();
        let root = self.root_file();
        let file_rank = |f: usize| self.loaded.order.iter().position(|&x| x == f).unwrap_or(0);

        // The initial state: the one from the latest file that declares one.
        let initial_decl = decls
            .iter()
            .enumerate()
            .filter(|(_, (_, s))| s.initial)
            .max_by_key(|(_, (f, _))| file_rank(*f))
            .map(|(i, _)| i);
        if initial_decl.is_none() {
            self.err(
                Diagnostic::error(
                    "the rule set has no initial state",
                    Some(Span::new(root, 0..0)),
                )
                .with_note("mark one state `initial`, e.g. `initial state idle { ... }`"),
            );
        }

        // Instances and their ids.
        let mut states = Vec::new();
        let mut instances = Vec::new();
        let mut causes: Vec<String> = Vec::new();
        for (i, (f, s)) in decls.iter().enumerate() {
            let base = instances.len() as u16;
            if s.per_fencer {
                for a in Agent::BOTH {
                    let an = &self.agents[a.index()];
                    instances.push(StateInst {
                        name: format!("{}({an})", s.name.name),
                        decl: i,
                        owner: Some(a),
                    });
                }
            } else {
                instances.push(StateInst {
                    name: s.name.name.clone(),
                    decl: i,
                    owner: None,
                });
            }
            if s.per_fencer && s.initial && Some(i) == initial_decl {
                self.err(Diagnostic::error(
                    "the initial state cannot be a per-player state",
                    Some(s.name.span.clone()),
                ));
            }
            let cause = s
                .causes
                .first()
                .map(|c| match causes.iter().position(|x| x == &c.name) {
                    Some(k) => CauseId(k as u16),
                    None => {
                        causes.push(c.name.clone());
                        CauseId((causes.len() - 1) as u16)
                    }
                });
            states.push(CState {
                name: s.name.name.clone(),
                per_fencer: s.per_fencer,
                terminal: s.terminal,
                reachable: false,
                from_include: *f != root,
                base,
                winner: None,
                cause,
                outcome: None,
                rewards: None,
                rewards_relative: false,
                rules: Vec::new(),
                span: s.name.span.clone(),
            });
        }
        if instances.len() > usize::from(u16::MAX) {
            self.err(Diagnostic::error(
                "too many states",
                Some(Span::new(root, 0..0)),
            ));
        }

        // Outcomes, rewards and rules of each block.
        let files: Vec<usize> = decls.iter().map(|(f, _)| *f).collect();
        let f_of = |i: usize| &files[i];
        for (i, (_, s)) in decls.iter().enumerate() {
            let me_why_plain =
                "this state is not a per-player state; write it `state NAME(self)` to make it one";
            if s.terminal {
                match s.winners.len() {
                    0 => self.err(
                        Diagnostic::error(
                            format!("terminal state `{}` says no winner", s.name.name),
                            Some(s.name.span.clone()),
                        )
                        .with_note(
                            "add `winner self`, `winner opponent`, `winner none` or `winner NAME`",
                        ),
                    ),
                    1 => {}
                    _ => self.err(Diagnostic::error(
                        "`winner` is given twice",
                        Some(s.winners[1].1.clone()),
                    )),
                }
                if let Some((Some(w), _)) = s.winners.first() {
                    states[i].winner = Some(self.aref(w, s.per_fencer, me_why_plain));
                }
                match s.causes.len() {
                    0 => self.err(
                        Diagnostic::error(
                            format!("terminal state `{}` gives no cause", s.name.name),
                            Some(s.name.span.clone()),
                        )
                        .with_note("add a line such as `cause touch`"),
                    ),
                    1 => {}
                    _ => self.err(Diagnostic::error(
                        "`cause` is given twice",
                        Some(s.causes[1].span.clone()),
                    )),
                }
                states[i].outcome = self.outcome(s, *f_of(i), me_why_plain);
                if let Some((r, relative)) = self.rewards(s, me_why_plain) {
                    states[i].rewards = Some(r);
                    states[i].rewards_relative = relative;
                }
            } else {
                for (_, span) in &s.winners {
                    self.err(Diagnostic::error(
                        "only a terminal state has a winner",
                        Some(span.clone()),
                    ));
                }
                for c in &s.causes {
                    self.err(Diagnostic::error(
                        "only a terminal state has a cause",
                        Some(c.span.clone()),
                    ));
                }
                for (_, span) in &s.outcomes {
                    self.err(Diagnostic::error(
                        "only a terminal state has an outcome",
                        Some(span.clone()),
                    ));
                }
                for r in &s.rewards {
                    self.err(
                        Diagnostic::error("only a terminal state pays match rewards", Some(r.span.clone()))
                            .with_note("mark the state `terminal`, or pay shaped rewards with `bonus`/`penalty` terms"),
                    );
                }
            }
            let mut rules = Vec::new();
            for r in &s.rules {
                if let Some(cr) = self.rule(r, s, &by_name, &decls, events) {
                    rules.push(cr);
                }
            }
            states[i].rules = rules;
        }

        // Reachability from the initial state.
        if let Some(init) = initial_decl {
            let mut queue = VecDeque::from([init]);
            states[init].reachable = true;
            while let Some(i) = queue.pop_front() {
                let targets: Vec<usize> = states[i]
                    .rules
                    .iter()
                    .filter_map(|r| r.target.map(|t| t.decl))
                    .collect();
                for t in targets {
                    if !states[t].reachable {
                        states[t].reachable = true;
                        queue.push_back(t);
                    }
                }
            }
            for st in &states {
                // States of an included file may be left unused by a variant with its own machine.
                if !st.reachable && !st.from_include {
                    self.err(
                        Diagnostic::error(
                            format!("state `{}` can never be entered", st.name),
                            Some(st.span.clone()),
                        )
                        .with_note("no transition from the initial state leads here"),
                    );
                }
            }
        }
        self.check_every_state_can_end(&states);
        let initial = initial_decl.map(|i| StateId(states[i].base));
        (states, instances, causes, initial)
    }

    pub(super) fn rule(
        &mut self,
        r: &ast::Rule,
        s: &ast::StateDecl,
        by_name: &HashMap<&str, usize>,
        decls: &[(usize, &ast::StateDecl)],
        events: &[EventDecl],
    ) -> Option<Transition> {
        let mut cr = Transition {
            source: None,
            by: None,
            both: false,
            when: None,
            guard: None,
            actions: Vec::new(),
            target: None,
            for_each: false,
            when_text: String::new(),
            guard_text: String::new(),
        };
        let (me_ok, me_why): (bool, &'static str) = match &r.trigger {
            Trigger::On { source, by } => {
                let src = if let Some(&e) = self.event_index.get(&source.name) {
                    Some(Source::Event(EventId(e as u16)))
                } else if let Some(&t) = self.timer_index.get(&source.name) {
                    Some(Source::Timer(t))
                } else {
                    let names = events
                        .iter()
                        .filter(|e| e.parent.is_none())
                        .map(|e| e.name.as_str())
                        .chain(self.timers.iter().map(String::as_str));
                    let mut d = Diagnostic::error(
                        format!("unknown event or timer `{}`", source.name),
                        Some(source.span.clone()),
                    );
                    if let Some(sug) = closest(&source.name, names) {
                        d = d.with_label(format!("did you mean `{sug}`?"));
                    }
                    self.err(d);
                    None
                };
                cr.source = src;
                let is_timer = matches!(src, Some(Source::Timer(_)));
                let by_span = by.as_ref().map(|w| match w {
                    ast::Who::Both(sp) => sp.clone(),
                    ast::Who::Agent(a) => a.span.clone(),
                });
                match by {
                    Some(_) if is_timer => self.err(Diagnostic::error(
                        "a timer's expiry belongs to no player; drop `by`",
                        by_span,
                    )),
                    Some(ast::Who::Both(_)) => cr.both = true,
                    Some(ast::Who::Agent(b))
                        if !s.per_fencer && !matches!(b.kind, AgentRefKind::Named(_)) =>
                    {
                        self.err(
                            Diagnostic::error("`by self` or `by opponent` needs a per-player state", Some(b.span.clone()))
                                .with_note("in a plain state `self` already is the player of the event; name a player to filter, or say `by both`"),
                        );
                    }
                    Some(ast::Who::Agent(b)) => cr.by = Some(self.aref(b, true, "")),
                    None => {}
                }
                if s.per_fencer {
                    (true, "")
                } else if cr.both {
                    (
                        false,
                        "an event `by both` belongs to both players, and this state is not a per-player state",
                    )
                } else if is_timer {
                    (
                        false,
                        "a timer's expiry belongs to no player, and this state is not a per-player state",
                    )
                } else {
                    (true, "")
                }
            }
            Trigger::When(_) => (true, ""),
        };
        self.me_used = false;
        // `first(...)` reads the times of the rule's event: only an event's rule has one.
        self.order_ok = matches!(cr.source, Some(Source::Event(_)));
        if let Trigger::When(e) = &r.trigger {
            let env = ExprEnv {
                ctx: Ctx::Referee,
                me_ok,
                me_why,
            };
            cr.when = self.expr_of(e, &env, Ty::Bool, "a `when` condition");
            cr.when_text = self.text_of(&e.span);
        }
        if let Some(g) = &r.guard {
            let env = ExprEnv {
                ctx: Ctx::Referee,
                me_ok,
                me_why,
            };
            cr.guard = self.expr_of(g, &env, Ty::Bool, "a guard");
            cr.guard_text = self.text_of(&g.span);
        }
        cr.actions = self.actions(&r.actions, me_ok, me_why);
        self.order_ok = false;
        if let Some(t) = &r.target {
            match by_name.get(t.state.name.as_str()) {
                None => {
                    self.unknown_target = true;
                    let mut d = Diagnostic::error(
                        format!("unknown state `{}`", t.state.name),
                        Some(t.state.span.clone()),
                    );
                    if let Some(sug) = closest(&t.state.name, by_name.keys().copied()) {
                        d = d.with_label(format!("did you mean `{sug}`?"));
                    }
                    self.err(d);
                }
                Some(&decl) => {
                    let target = decls[decl].1;
                    let arg = match (&t.arg, target.per_fencer) {
                        (Some(a), true) => Some(self.aref(a, me_ok, me_why)),
                        (None, true) => {
                            self.err(
                                Diagnostic::error(
                                    format!(
                                        "state `{}` is per player: say for whom",
                                        target.name.name
                                    ),
                                    Some(t.span.clone()),
                                )
                                .with_label(format!(
                                    "write `{}(self)` or `{}(opponent)`",
                                    target.name.name, target.name.name
                                )),
                            );
                            None
                        }
                        (Some(a), false) => {
                            self.err(Diagnostic::error(
                                format!(
                                    "state `{}` is not per player and takes no player",
                                    target.name.name
                                ),
                                Some(a.span.clone()),
                            ));
                            None
                        }
                        (None, false) => None,
                    };
                    if s.terminal && !target.terminal {
                        self.err(
                            Diagnostic::error(
                                format!("terminal state `{}` cannot lead to the non-terminal state `{}`", s.name.name, target.name.name),
                                Some(t.span.clone()),
                            )
                            .with_note("once decided, a match stays decided; only its outcome may still change"),
                        );
                    }
                    cr.target = Some(TargetState { decl, arg });
                }
            }
        }
        cr.for_each = matches!(r.trigger, Trigger::When(_)) && !s.per_fencer && self.me_used;
        if cr.for_each {
            self.check_when_order(r, s);
        }
        if !s.per_fencer && matches!(cr.source, Some(Source::Event(_))) {
            self.check_event_order(r, s, by_name, decls);
        }
        Some(cr)
    }

    /// A reachable state from which no chain of transitions (on events, timers or `when`s, whichever
    /// may fire) leads to a terminal state would run its episode forever: the engine's step cap would
    /// end it, but the rule file is wrong, so say so. A walk backwards from the terminal states.
    pub(super) fn check_every_state_can_end(&mut self, states: &[CState]) {
        if self.unknown_target {
            return; // the graph has a hole already reported; a dead end here would be its echo
        }
        let mut into: Vec<Vec<usize>> = vec![Vec::new(); states.len()];
        for (i, st) in states.iter().enumerate() {
            for r in &st.rules {
                if let Some(t) = r.target {
                    into[t.decl].push(i);
                }
            }
        }
        let mut can_end: Vec<bool> = states.iter().map(|s| s.terminal).collect();
        let mut queue: VecDeque<usize> = (0..states.len()).filter(|&i| can_end[i]).collect();
        while let Some(t) = queue.pop_front() {
            for &i in &into[t] {
                if !can_end[i] {
                    can_end[i] = true;
                    queue.push_back(i);
                }
            }
        }
        for (i, st) in states.iter().enumerate() {
            if st.reachable && !can_end[i] {
                self.err(
                    Diagnostic::error(format!("state `{}` can never end", st.name), Some(st.span.clone()))
                        .with_label("no transition from here leads to a terminal state")
                        .with_note("an episode that enters it would run until the engine's step cap; add a rule such as `on clock -> timeout`"),
                );
            }
        }
    }
}
