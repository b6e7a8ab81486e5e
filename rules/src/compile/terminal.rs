//! What a terminal state declares: its outcome (own, inherited from an include, or from its winner)
//! and its match rewards.

use crate::ast::{self, AgentRefKind, Item, Who};
use crate::diagnostics::{Diagnostic, Span};
use crate::expr::{FencerRef, Node, Ty};

use super::*;

impl<'a> Compiler<'a> {
    /// A terminal state's outcome: its own `outcome` line; else that of the state of the same name in
    /// an included file (a variant that redefines a shipped terminal state keeps its outcome); else
    /// one derived from its winner (a winner: `win`; `winner none`: `draw`), with a warning.
    pub(super) fn outcome(
        &mut self,
        s: &ast::StateDecl,
        file: usize,
        me_why: &'static str,
    ) -> Option<COutcome> {
        if let Some((_, span)) = s.outcomes.get(1) {
            self.err(Diagnostic::error(
                "`outcome` is given twice",
                Some(span.clone()),
            ));
        }
        let winner = s.winners.first().map(|(w, _)| w.is_some());
        // Where an inherited outcome was declared, so that a conflict with this state's winner
        // points at the included file the outcome came from.
        let mut inherited: Option<Span> = None;
        let (kind, span) = match s.outcomes.first() {
            Some((k, span)) => (k.clone(), span.clone()),
            None => match self.included_outcome(&s.name.name, file) {
                Some((k, from)) => {
                    inherited = Some(from);
                    (k, s.name.span.clone())
                }
                None => {
                    let (k, word) = match winner {
                        Some(true) => (ast::OutcomeKind::Win, "win"),
                        _ => (ast::OutcomeKind::Draw, "draw"),
                    };
                    if winner.is_some() {
                        self.warnings.push(
                            Diagnostic::warning(
                                format!("terminal state `{}` declares no outcome; it counts as `outcome {word}`, from its winner", s.name.name),
                                Some(s.name.span.clone()),
                            )
                            .with_note("say it: `outcome win`, `outcome draw`, `outcome foul` or `outcome timeout`"),
                        );
                    }
                    (k, s.name.span.clone())
                }
            },
        };
        let conflict = match (&kind, winner) {
            (ast::OutcomeKind::Win, Some(false)) => Some((
                "`outcome win` needs a winner, but this state says `winner none`",
                "name the winner (`winner self`), or declare `outcome draw`, `outcome foul` or `outcome timeout`",
            )),
            (
                ast::OutcomeKind::Draw | ast::OutcomeKind::Timeout | ast::OutcomeKind::Foul(_),
                Some(true),
            ) => Some((
                "only `outcome win` has a winner; this state names one",
                "write `winner none`, or declare `outcome win`",
            )),
            _ => None,
        };
        if let Some((message, fix)) = conflict {
            let mut d = Diagnostic::error(message, Some(span));
            if let Some(from) = &inherited {
                let file = self
                    .loaded
                    .sources
                    .get(from.file)
                    .map_or("an included file", |f| f.name.as_str());
                let text = self.text_of(from);
                d = d
                    .with_label(format!("`{}`, inherited from {file}", text.trim_end()))
                    .with_note(format!(
                        "this state declares no `outcome`, so it keeps the one `{}` declares at {}",
                        s.name.name,
                        self.where_(from)
                    ));
            }
            self.err(d.with_note(fix));
            return None;
        }
        Some(match kind {
            ast::OutcomeKind::Win => COutcome::Win,
            ast::OutcomeKind::Draw => COutcome::Draw,
            ast::OutcomeKind::Timeout => COutcome::Timeout,
            ast::OutcomeKind::Foul(None) if s.per_fencer => {
                COutcome::Foul(Whom::One(FencerRef::Me))
            }
            ast::OutcomeKind::Foul(None) => COutcome::Foul(Whom::Both),
            ast::OutcomeKind::Foul(Some(w)) => COutcome::Foul(self.who(&w, s.per_fencer, me_why)),
        })
    }

    /// The outcome declared by the latest other file's state named `name`, if any, and where.
    pub(super) fn included_outcome(
        &self,
        name: &str,
        file: usize,
    ) -> Option<(ast::OutcomeKind, Span)> {
        let mut found = None;
        for &f in &self.loaded.order {
            if f == file {
                continue;
            }
            let Some(ast) = self.loaded.asts[f].as_ref() else {
                continue;
            };
            for item in &ast.items {
                if let Item::State(st) = item
                    && st.name.name == name
                    && let Some((k, span)) = st.outcomes.first()
                {
                    found = Some((k.clone(), span.clone()));
                }
            }
        }
        found
    }

    pub(super) fn rewards(
        &mut self,
        s: &ast::StateDecl,
        me_why: &'static str,
    ) -> Option<([Node; 2], bool)> {
        if s.rewards.is_empty() {
            self.err(
                Diagnostic::error(format!("terminal state `{}` pays no match rewards", s.name.name), Some(s.name.span.clone()))
                    .with_note("add a line such as `reward self win_reward, opponent lose_reward` or `reward both 0`"),
            );
            return None;
        }
        let mut slots: [Option<Node>; 2] = [None, None];
        let mut complete = true;
        for r in &s.rewards {
            for (who, e) in &r.shares {
                let env = ExprEnv {
                    ctx: Ctx::Referee,
                    me_ok: s.per_fencer,
                    me_why,
                };
                let node = self.expr_of(e, &env, Ty::Num, "a match reward");
                let span = match who {
                    Who::Both(sp) => sp.clone(),
                    Who::Agent(a) => a.span.clone(),
                };
                let targets: Vec<usize> = match self.who(who, s.per_fencer, me_why) {
                    Whom::Both => vec![0, 1],
                    // Relative to the state's fencer: slot 0 = self, 1 = opponent for per-fencer
                    // states; the referee maps them. For fixed agents the slot is the agent index.
                    Whom::One(FencerRef::Me) => vec![0],
                    Whom::One(FencerRef::Other) => vec![1],
                    Whom::One(FencerRef::Fixed(a)) => vec![a.index()],
                };
                for t in targets {
                    if slots[t].is_some() {
                        self.err(Diagnostic::error(
                            "this player's reward is given twice",
                            Some(span.clone()),
                        ));
                        complete = false;
                    }
                    slots[t] = node.clone();
                }
                if node.is_none() {
                    complete = false;
                }
            }
        }
        // Mixing `self` with fixed names would make slot meaning ambiguous.
        let relative = s.rewards.iter().flat_map(|r| &r.shares).any(|(w, _)| {
            matches!(w, Who::Agent(a) if matches!(a.kind, AgentRefKind::SelfAgent | AgentRefKind::Opponent))
        });
        let fixed =
            s.rewards.iter().flat_map(|r| &r.shares).any(
                |(w, _)| matches!(w, Who::Agent(a) if matches!(a.kind, AgentRefKind::Named(_))),
            );
        if relative && fixed {
            self.err(Diagnostic::error(
                "name the players either as `self`/`opponent` or by name, not both",
                Some(s.rewards[0].span.clone()),
            ));
            return None;
        }
        let [a, b] = slots;
        match (a, b) {
            (Some(a), Some(b)) if complete => Some(([a, b], relative)),
            (a, _) => {
                if complete {
                    let missing = if a.is_none() {
                        "the first player (`self`)"
                    } else {
                        "the second player (`opponent`)"
                    };
                    let missing = if relative || !fixed {
                        missing.to_string()
                    } else {
                        format!(
                            "`{}`",
                            if a.is_none() {
                                &self.agents[0]
                            } else {
                                &self.agents[1]
                            }
                        )
                    };
                    self.err(Diagnostic::error(
                        format!(
                            "terminal state `{}` gives no match reward to {missing}",
                            s.name.name
                        ),
                        Some(s.rewards[0].span.clone()),
                    ));
                }
                None
            }
        }
    }
}
