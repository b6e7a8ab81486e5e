//! The compiled rule set: what the engine and the referee read. Built by compile.rs; immutable and
//! shared (an `Arc`) between every referee made from it.

use std::path::Path;
use std::sync::Arc;

use crate::agent::Agent;
use crate::diagnostics::{Diagnostics, SourceFile, Span};
use crate::error::RulesError;
use crate::expr::{FencerRef, Node};
use crate::outcome::{Ending, Fouler};
use crate::params::{ParamDecl, Params, check_value};
use crate::source::{Root, load};
use crate::suggest::closest;
use crate::vocabulary::Vocabulary;

/// Index into `RuleSet::points`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct PointId(pub u16);
/// Index into `RuleSet::events`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct EventId(pub u16);
/// Index into `RuleSet::reward_terms`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TermId(pub u16);
/// A state of the match (a per-fencer state has one id per fencer).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct StateId(pub u16);
/// Why a terminal state was reached (`touch`, `foul`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct CauseId(pub u16);

/// A boolean condition over the measured bodies, compiled; evaluated by the referee.
#[derive(Clone)]
pub struct Condition {
    pub(crate) node: Node,
    pub(crate) uses_measure: bool,
    pub(crate) text: String,
}

impl Condition {
    /// The condition as written in the rule file.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Whether it reads the bodies (points, actions). One that does not (a condition on `step`) is
    /// also evaluated when the referee runs alone.
    pub fn uses_measure(&self) -> bool {
        self.uses_measure
    }
}

impl std::fmt::Debug for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Condition({})", self.text)
    }
}

/// What makes an event fire. The engine detects `Contact` (and, where it has such geoms,
/// `ArenaContact`) events and reports them; the referee evaluates `Condition`s itself and derives
/// `AnyOf` events from their alternatives. An engine ignores the kinds it does not know.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum EventKind {
    /// Fires for fencer A when a physics contact joins one of A's `parts` (own geoms, e.g.
    /// sword_tip) with one of the opponent's `targets` (opponent geoms); if `height_between` is
    /// Some((lo, hi)) the contact point's world z must lie between the z of the opponent's points lo
    /// and hi (either order). The engine checks contacts after every physics substep.
    Contact {
        parts: Vec<PointId>,
        targets: Vec<PointId>,
        height_between: Option<(PointId, PointId)>,
    },
    /// Fires for fencer A at the end of a step when the boolean expression, evaluated with self = A,
    /// holds. Evaluated by the referee.
    Condition(Condition),
    /// An event written as several contact patterns joined by `|`: it fires when any alternative
    /// does. Each alternative is a `Contact` event of its own (named `NAME.1`, `NAME.2`, ...) whose
    /// `parent` is this event; the engine reports the alternatives, the referee maps them here.
    AnyOf(Vec<EventId>),
    /// Fires for fencer A when one of A's `parts` touches one of the arena's geoms named in `arena`
    /// (world geoms, not a fencer's). None of the shipped sports uses it.
    ArenaContact {
        parts: Vec<PointId>,
        arena: Vec<String>,
    },
}

/// An event as compiled.
#[derive(Debug, Clone)]
pub struct EventDecl {
    /// Its name (`touch`; an alternative of a `|` event is `touch.1`, `touch.2`, ...).
    pub name: String,
    /// What makes it fire.
    pub kind: EventKind,
    /// For an alternative of a `|` event: the event it stands for.
    pub parent: Option<EventId>,
    /// Where it was declared.
    pub span: Option<Span>,
}

/// A shaped reward term.
#[derive(Debug, Clone)]
pub struct RewardTermDecl {
    /// Its name (`agent_near`).
    pub name: String,
    /// The parameter that weighs it (`w_agent_near`); 0 switches the term off.
    pub weight: String,
    /// Whether it is a penalty: its weighted value is `-weight * value`, else `+weight * value`.
    pub penalty: bool,
    /// The expression as written.
    pub text: String,
    pub(crate) weight_index: usize,
    pub(crate) expr: Node,
    /// Where it was declared.
    pub span: Span,
}

/// A step count in an action or in `end after`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StepLength {
    Steps(u32),
    Param(usize),
}

/// Who an action or a reward speaks of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Whom {
    Both,
    One(FencerRef),
}

/// An action, compiled.
#[derive(Debug, Clone)]
pub(crate) enum Effect {
    Start(usize, StepLength),
    /// `start TIMER EXPR`: the expression is evaluated once, when the action runs, and rounded to
    /// whole steps (checked finite, not negative, at most `MAX_STEPS`).
    StartAfter(usize, Node),
    Stop(usize),
    Score(Whom, u32),
    /// `record WHO`; None: `record none`, which clears it.
    Record(Option<FencerRef>),
    OnGuard,
    /// `add`, `set`, `raise` or `lower` a per-fencer variable (by index), with `add`'s and `set`'s
    /// value (evaluated for the rule's fencer when the action runs).
    Var(crate::ast::VarOp, usize, Whom, Option<Node>),
}

/// A per-fencer match variable: a counter (`var cards(self) = 0`) or a flag (`flag warned(self)`).
/// Each fencer has its own; both start at `init` at every reset and keep their values across the
/// touches of a bout (an `on_guard` does not reset them), as the score does.
#[derive(Debug, Clone, PartialEq)]
pub struct VarDecl {
    /// Its name (`cards`).
    pub name: String,
    /// A flag (a truth value) rather than a counter.
    pub flag: bool,
    /// The value at the episode's start (a flag's is 0: false).
    pub init: f64,
    /// Where it was declared.
    pub span: Span,
}

/// What a step applies, in priority order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Source {
    Event(EventId),
    Timer(usize),
}

/// The state a transition enters.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TargetState {
    pub decl: usize,
    pub arg: Option<FencerRef>,
}

/// A transition, compiled.
#[derive(Debug, Clone)]
pub(crate) struct Transition {
    /// `on SOURCE [by WHO]`; `None` for `when`.
    pub source: Option<Source>,
    pub by: Option<FencerRef>,
    /// `by both`: only for a step on which the event fired for both fencers, offered once.
    pub both: bool,
    /// The `when` condition.
    pub when: Option<Node>,
    pub guard: Option<Node>,
    pub actions: Vec<Effect>,
    pub target: Option<TargetState>,
    /// For a `when` rule of a plain state that mentions `self`: tried for each fencer in turn.
    pub for_each: bool,
    /// The `when` condition and the guard as written, for the message of a fault in them.
    pub when_text: String,
    pub guard_text: String,
}

/// A state block, compiled (a per-fencer block stands for two states).
#[derive(Debug, Clone)]
pub(crate) struct CState {
    pub name: String,
    pub per_fencer: bool,
    pub terminal: bool,
    pub reachable: bool,
    pub from_include: bool,
    /// The first `StateId` of this block (the `Left` instance of a per-fencer block).
    pub base: u16,
    pub winner: Option<FencerRef>,
    pub cause: Option<CauseId>,
    /// The declared (or inherited, or derived) outcome of a terminal state.
    pub outcome: Option<COutcome>,
    /// Match reward of each fencer (evaluated when paid, on the last step).
    pub rewards: Option<[Node; 2]>,
    /// Whether `rewards` are [self, opponent] (written with `self`/`opponent`) rather than by agent index.
    pub rewards_relative: bool,
    pub rules: Vec<Transition>,
    pub span: Span,
}

/// A terminal state's outcome, compiled (`self` resolved per instance when the verdict is made).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum COutcome {
    Win,
    Draw,
    Timeout,
    Foul(Whom),
}

/// One state instance.
#[derive(Debug, Clone)]
pub(crate) struct StateInst {
    pub name: String,
    pub decl: usize,
    pub owner: Option<Agent>,
}

/// Everything compiled.
#[derive(Debug)]
pub(crate) struct Compiled {
    pub sources: Arc<Vec<SourceFile>>,
    pub root_name: String,
    pub hash: [u8; 32],
    pub agents: [String; 2],
    pub model: String,
    pub model_file: Option<ModelFile>,
    pub params: Vec<ParamDecl>,
    pub param_names: Arc<[String]>,
    pub points: Vec<String>,
    pub events: Vec<EventDecl>,
    pub timers: Vec<String>,
    pub terms: Vec<RewardTermDecl>,
    pub states: Vec<CState>,
    pub instances: Vec<StateInst>,
    pub causes: Vec<String>,
    pub priority: Vec<Source>,
    pub start_actions: Vec<Effect>,
    pub end_after: StepLength,
    /// `contacts per step`: the engine reads contacts once per step, after its last substep.
    pub contacts_per_step: bool,
    /// `start turn` and `start velocity noise`.
    pub start: crate::StartDecl,
    pub initial: StateId,
    pub prev_exprs: Vec<Node>,
    /// Where each `prev` slot's memory starts (a list keeps one value per element).
    pub prev_offsets: Vec<usize>,
    /// The `prev` memory's size in values.
    pub prev_len: usize,
    pub vars: Vec<VarDecl>,
    /// Whether any expression draws (`random()`, `coin()`): only then is the draw stream part of
    /// the referee's state hash, so that files without draws keep their digests.
    pub draws: bool,
    /// Whether any expression reads the order of a step's events (`first(...)`): only then are the
    /// step's event times part of the referee's state hash.
    pub reads_order: bool,
    pub warnings: Vec<crate::diagnostics::Diagnostic>,
    /// The warnings about contacts the model never reports (also in `warnings`).
    pub contact_warnings: Vec<crate::diagnostics::Diagnostic>,
}

/// The model file a `model "PATH"` line names, as it was read when the rule file was loaded: the
/// engine builds the match from this text, and the rule set's hash covers it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelFile {
    /// Where it was read: the path as written, joined to the folder of the rule file that names it.
    pub path: std::path::PathBuf,
    /// Its text (MJCF).
    pub text: String,
}

impl Compiled {
    /// How a match that stops in state instance `inst` ended, as its terminal state declares it
    /// (None for a state that is not terminal or declares no outcome).
    pub(crate) fn ending_of(&self, inst: &StateInst) -> Option<Ending> {
        let decl = &self.states[inst.decl];
        let winner = decl.winner.map(|w| w.resolve(inst.owner));
        decl.outcome.filter(|_| decl.terminal).map(|o| match o {
            COutcome::Win => winner.map_or(Ending::Draw, Ending::Win),
            COutcome::Draw => Ending::Draw,
            COutcome::Timeout => Ending::Timeout,
            COutcome::Foul(Whom::Both) => Ending::Foul(Fouler::Both),
            COutcome::Foul(Whom::One(a)) => Ending::Foul(Fouler::One(a.resolve(inst.owner))),
        })
    }
}

impl ModelFile {
    /// The name of the players' bodies: the file's name without its extension (`pushers` for
    /// `pushers.xml`), what an actor file records as its player's `model`.
    pub fn bodies(&self) -> String {
        self.path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }
}

/// A compiled rule file with its includes. Cheap to clone (shared).
#[derive(Debug, Clone)]
pub struct RuleSet {
    pub(crate) c: Arc<Compiled>,
}

impl RuleSet {
    /// Loads, parses, validates and compiles a rule file; includes resolve relative to the including
    /// file. On failure, every problem found. Names of the model's parts are not checked here (no
    /// model is known to this crate); `from_file_in` checks them.
    pub fn from_file(path: impl AsRef<Path>) -> Result<RuleSet, Diagnostics> {
        crate::compile::compile(load(Root::File(path.as_ref())), None)
    }

    /// `from_file`, checking every point, arena part and contact against the model the file names,
    /// as the engine that builds it describes it (piste-sim's `vocabulary()`).
    pub fn from_file_in(
        path: impl AsRef<Path>,
        vocab: &Vocabulary,
    ) -> Result<RuleSet, Diagnostics> {
        crate::compile::compile(load(Root::File(path.as_ref())), Some(vocab))
    }

    /// `from_str`, checked against `vocab` as `from_file_in` is.
    pub fn from_str_in(
        source: &str,
        file_name: &str,
        vocab: &Vocabulary,
    ) -> Result<RuleSet, Diagnostics> {
        crate::compile::compile(
            load(Root::Text {
                text: source,
                name: file_name,
            }),
            Some(vocab),
        )
    }

    /// The same for text in memory; `file_name` is shown in diagnostics and is where includes resolve
    /// from (relative to its folder).
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(source: &str, file_name: &str) -> Result<RuleSet, Diagnostics> {
        crate::compile::compile(
            load(Root::Text {
                text: source,
                name: file_name,
            }),
            None,
        )
    }

    /// The name of the rule file (the root of its includes), as it was loaded.
    pub fn root_name(&self) -> &str {
        &self.c.root_name
    }

    /// The agents' names, by `Agent::index`.
    pub fn agent_names(&self) -> [&str; 2] {
        [&self.c.agents[0], &self.c.agents[1]]
    }

    /// The agent of that name.
    pub fn agent_by_name(&self, name: &str) -> Option<Agent> {
        self.c
            .agents
            .iter()
            .position(|a| a == name)
            .and_then(Agent::from_index)
    }

    /// The sport model the file names (`foil`, `epee`, `sabre`, `sumo`), or the path of its model
    /// file as written (`pushers.xml`).
    pub fn model(&self) -> &str {
        &self.c.model
    }

    /// The model file, where the `model` line names one by its path.
    pub fn model_file(&self) -> Option<&ModelFile> {
        self.c.model_file.as_ref()
    }

    /// Whether the engine reads contacts once per step, after its last physics substep
    /// (`contacts per step`), rather than after every substep (the default).
    pub fn contacts_per_step(&self) -> bool {
        self.c.contacts_per_step
    }

    /// The file's start declarations: the turn the engine draws per episode and the kind of its
    /// velocity noise (defaults: no turn, uniform noise).
    pub fn start(&self) -> &crate::StartDecl {
        &self.c.start
    }

    /// SHA-256 over the file and all its includes, in load order, and the model file a `model
    /// "PATH"` line names (see `source::Loaded::hash`).
    pub fn source_hash(&self) -> [u8; 32] {
        self.c.hash
    }

    /// The parameters, in file order.
    pub fn params(&self) -> &[ParamDecl] {
        &self.c.params
    }

    /// Every parameter at its default.
    pub fn default_params(&self) -> Params {
        Params::new(
            self.c.param_names.clone(),
            self.c.params.iter().map(|p| p.default).collect(),
        )
    }

    /// The defaults with `overrides` applied in order (a later one for the same name wins).
    pub fn resolve_params(&self, overrides: &[(String, f64)]) -> Result<Params, RulesError> {
        let mut values: Vec<f64> = self.c.params.iter().map(|p| p.default).collect();
        for (name, value) in overrides {
            let Some(i) = self.c.params.iter().position(|p| &p.name == name) else {
                let suggestion = closest(name, self.c.params.iter().map(|p| p.name.as_str()))
                    .map(str::to_string);
                return Err(RulesError::UnknownParam {
                    name: name.clone(),
                    suggestion,
                });
            };
            check_value(&self.c.params[i], *value)?;
            values[i] = *value;
        }
        Ok(Params::new(self.c.param_names.clone(), values))
    }

    /// Every per-fencer model name (geom or site, without a fencer prefix) any event or expression
    /// refers to; `PointId` indexes this list.
    pub fn points(&self) -> &[String] {
        &self.c.points
    }

    /// The events; `EventId` indexes this list. Declared events come first, in file order; the
    /// alternatives of `|` events follow.
    pub fn events(&self) -> &[EventDecl] {
        &self.c.events
    }

    /// The event of that name.
    pub fn event_by_name(&self, name: &str) -> Option<EventId> {
        self.c
            .events
            .iter()
            .position(|e| e.name == name)
            .map(|i| EventId(i as u16))
    }

    /// The shaped reward terms, in file order; `TermId` indexes this list.
    pub fn reward_terms(&self) -> &[RewardTermDecl] {
        &self.c.terms
    }

    /// The per-fencer variables (`var`, `flag`), in file order.
    pub fn vars(&self) -> &[VarDecl] {
        &self.c.vars
    }

    /// Whether the rules draw random numbers (`random()`, `coin()`); the engine then seeds the
    /// referee's stream (`Referee::seed_draws`) per episode.
    pub fn draws(&self) -> bool {
        self.c.draws
    }

    /// The timers' names, in file order.
    pub fn timers(&self) -> &[String] {
        &self.c.timers
    }

    /// The number of states (a per-fencer state counts twice).
    pub fn state_count(&self) -> usize {
        self.c.instances.len()
    }

    /// A state's name: `idle`, or `hit(left)` for a per-fencer state.
    pub fn state_name(&self, s: StateId) -> &str {
        self.c
            .instances
            .get(usize::from(s.0))
            .map_or("?", |i| i.name.as_str())
    }

    /// The fencer a per-fencer state instance belongs to (`hit(left)`: left); `None` for a plain state.
    pub fn state_owner(&self, s: StateId) -> Option<Agent> {
        self.c.instances.get(usize::from(s.0)).and_then(|i| i.owner)
    }

    /// The state of that name.
    pub fn state_by_name(&self, name: &str) -> Option<StateId> {
        self.c
            .instances
            .iter()
            .position(|i| i.name == name)
            .map(|i| StateId(i as u16))
    }

    /// Whether a state is terminal.
    pub fn is_terminal(&self, s: StateId) -> bool {
        self.c
            .instances
            .get(usize::from(s.0))
            .is_some_and(|i| self.c.states[i.decl].terminal)
    }

    /// The initial state.
    pub fn initial_state(&self) -> StateId {
        self.c.initial
    }

    /// A cause's name.
    pub fn cause_name(&self, c: CauseId) -> &str {
        self.c
            .causes
            .get(usize::from(c.0))
            .map_or("?", String::as_str)
    }

    /// Every cause, by `CauseId`.
    pub fn causes(&self) -> &[String] {
        &self.c.causes
    }

    /// Every ending a reachable terminal state can give, each once, in the order the states are
    /// declared: what a sport's outcome tables show (sumo's have no fouls). A match the engine cuts
    /// at its step cap ends undecided, which is none of these.
    pub fn endings(&self) -> Vec<Ending> {
        let mut out = Vec::new();
        for inst in &self.c.instances {
            if !self.c.states[inst.decl].reachable {
                continue;
            }
            if let Some(e) = self.c.ending_of(inst).filter(|e| !out.contains(e)) {
                out.push(e);
            }
        }
        out
    }

    /// Warnings found while compiling (the rule set is usable).
    pub fn warnings(&self) -> Diagnostics {
        Diagnostics {
            errors: Vec::new(),
            warnings: self.c.warnings.clone(),
            sources: self.c.sources.clone(),
        }
    }

    /// The warnings about contacts the model can never produce (found only with a vocabulary): a rule
    /// file with one plays, but that part of its event never fires. Every engine build reports them.
    pub fn contact_warnings(&self) -> Diagnostics {
        Diagnostics {
            errors: Vec::new(),
            warnings: self.c.contact_warnings.clone(),
            sources: self.c.sources.clone(),
        }
    }

    /// The text `piste rules check` prints.
    pub fn summary(&self) -> String {
        crate::summary::summary(self)
    }
}
