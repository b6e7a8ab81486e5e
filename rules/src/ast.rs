//! The syntax tree of one rule file, as written: names are still strings, spans are byte ranges.
//! Meaning (which name is a state, a point or a parameter) is given by validate.rs.

use crate::diagnostics::Span;

/// A name and where it was written.
#[derive(Debug, Clone, PartialEq)]
pub struct Ident {
    /// The name.
    pub name: String,
    /// Where.
    pub span: Span,
}

/// Who a rule speaks of.
#[derive(Debug, Clone, PartialEq)]
pub enum AgentRefKind {
    /// `self`: the fencer the rule is about.
    SelfAgent,
    /// `opponent`: the other one.
    Opponent,
    /// A fencer by its name in `agents` (`left`, `right`).
    Named(String),
}

/// An agent reference and where it was written.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentRef {
    /// Which.
    pub kind: AgentRefKind,
    /// Where.
    pub span: Span,
}

/// A score or reward recipient: one fencer or both.
#[derive(Debug, Clone, PartialEq)]
pub enum Who {
    /// `both`.
    Both(Span),
    /// One fencer.
    Agent(AgentRef),
}

/// A step count: a literal, a parameter's name, or (for a timer's `start`) an expression.
#[derive(Debug, Clone, PartialEq)]
pub enum Duration {
    /// A whole number of steps as written.
    Steps(u64, Span),
    /// A parameter whose value is the step count.
    Param(Ident),
    /// Any other expression, evaluated when the action runs.
    Expr(Expr),
}

/// A top-level declaration.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// `include "path"`.
    Include { path: String, span: Span },
    /// `agents left, right`.
    Agents { names: [Ident; 2], span: Span },
    /// `model foil`, or `model "pushers.xml"` (a model file by its path).
    Model(ModelRef),
    /// `param name = value`.
    Param {
        name: Ident,
        value: f64,
        value_span: Span,
    },
    /// `event name = ...`.
    Event { name: Ident, body: EventBody },
    /// `timer name`.
    Timer(Ident),
    /// `priority a > b > c`.
    Priority { names: Vec<Ident>, span: Span },
    /// `at start do-list`.
    Start { actions: Vec<Action>, span: Span },
    /// `start turn uniform(lo, hi)`: the start's turn, in degrees.
    StartTurn {
        lo: TurnBound,
        hi: TurnBound,
        span: Span,
    },
    /// `start velocity noise normal` (`true`) or `... uniform`.
    StartNoise { normal: bool, span: Span },
    /// `end after N`.
    End { after: Duration, span: Span },
    /// `contacts per step` (`true`) or `contacts per substep`.
    Contacts { per_step: bool, span: Span },
    /// `let name = expr`.
    Let { name: Ident, expr: Expr },
    /// `bonus|penalty name weight w = expr`.
    Term {
        penalty: bool,
        name: Ident,
        weight: Ident,
        expr: Expr,
        span: Span,
    },
    /// `[initial] [terminal] state name[(self)] { ... }`.
    State(StateDecl),
    /// `var name(self) = value` (a counter) or `flag name(self)` (a truth value, false at first).
    Var {
        name: Ident,
        flag: bool,
        init: f64,
        span: Span,
    },
}

impl Item {
    /// The declared name and the namespace it lives in, for duplicate and override checks.
    pub fn key(&self) -> Option<(&'static str, &Ident)> {
        match self {
            Item::Param { name, .. } => Some(("parameter", name)),
            Item::Event { name, .. } => Some(("event", name)),
            Item::Timer(name) => Some(("timer", name)),
            Item::Let { name, .. } => Some(("let", name)),
            Item::Term { name, .. } => Some(("reward term", name)),
            Item::State(s) => Some(("state", &s.name)),
            Item::Var { name, .. } => Some(("variable", name)),
            _ => None,
        }
    }
}

/// What makes an event fire.
#[derive(Debug, Clone, PartialEq)]
pub enum EventBody {
    /// One or more contact patterns joined by `|`; any one fires the event.
    Contacts(Vec<ContactAlt>),
    /// `when expr`.
    Condition(Expr),
}

/// `contact OWNER.parts -> OWNER.targets [height between P and Q]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactAlt {
    /// The fencer's own parts (a tip, a blade).
    pub parts: PointGroup,
    /// What they must touch.
    pub targets: ContactTarget,
    /// The height restriction on the contact point.
    pub height: Option<(PointRef, PointRef)>,
    /// The whole pattern.
    pub span: Span,
}

/// The other side of a contact.
#[derive(Debug, Clone, PartialEq)]
pub enum ContactTarget {
    /// Geoms of a fencer.
    Points(PointGroup),
    /// Geoms of the arena (`arena.{rail_left, rail_right}`).
    Arena(Vec<Ident>, Span),
}

/// What a `model` line names.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelRef {
    /// The name (`foil`) or the path as written, without its quotes; `name.span` covers what was
    /// written (with the quotes, for a path).
    pub name: Ident,
    /// Whether it is a path to a model file (written in quotes) rather than a model piste builds.
    pub path: bool,
}

/// `OWNER.name` or `OWNER.{a, b}`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointGroup {
    /// Whose.
    pub owner: AgentRef,
    /// Which model names.
    pub names: Vec<Ident>,
    /// Whether it was written as a set in braces.
    pub set: bool,
    /// The whole group.
    pub span: Span,
}

/// `OWNER.name`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointRef {
    /// Whose.
    pub owner: AgentRef,
    /// Which model name.
    pub name: Ident,
}

/// A state block.
#[derive(Debug, Clone, PartialEq)]
pub struct StateDecl {
    /// Its name.
    pub name: Ident,
    /// `initial`.
    pub initial: bool,
    /// `terminal`.
    pub terminal: bool,
    /// Written `name(self)`: one instance per fencer.
    pub per_fencer: bool,
    /// `winner ...` lines (`None` inside = `winner none`).
    pub winners: Vec<(Option<AgentRef>, Span)>,
    /// `cause ...` lines.
    pub causes: Vec<Ident>,
    /// `outcome ...` lines.
    pub outcomes: Vec<(OutcomeKind, Span)>,
    /// `reward ...` lines.
    pub rewards: Vec<RewardDecl>,
    /// Transitions, in file order.
    pub rules: Vec<Rule>,
    /// The whole block.
    pub span: Span,
}

/// What an `outcome` line declares.
#[derive(Debug, Clone, PartialEq)]
pub enum OutcomeKind {
    /// `outcome win`: the state's `winner` won.
    Win,
    /// `outcome draw`.
    Draw,
    /// `outcome timeout`.
    Timeout,
    /// `outcome foul`, optionally `by` a fencer or `both`.
    Foul(Option<Who>),
}

/// One `reward` line.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardDecl {
    /// Its shares.
    pub shares: Vec<(Who, Expr)>,
    /// The line.
    pub span: Span,
}

/// What starts a transition.
#[derive(Debug, Clone, PartialEq)]
pub enum Trigger {
    /// `on NAME [by AGENT|both]`: an event or a timer's expiry.
    On { source: Ident, by: Option<Who> },
    /// `when expr`: checked once at the end of each step.
    When(Expr),
}

/// A transition (or, without a target, actions that keep the state).
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    /// What starts it.
    pub trigger: Trigger,
    /// `if expr`.
    pub guard: Option<Expr>,
    /// `do a, b`.
    pub actions: Vec<Action>,
    /// `-> state[(agent)]`.
    pub target: Option<Target>,
    /// The whole rule.
    pub span: Span,
}

/// `-> name[(agent)]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// The state.
    pub state: Ident,
    /// The fencer a per-fencer state is entered for.
    pub arg: Option<AgentRef>,
    /// The whole target.
    pub span: Span,
}

/// An action of a transition or of `at start`.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// `start TIMER DURATION`.
    Start {
        timer: Ident,
        duration: Duration,
        span: Span,
    },
    /// `stop TIMER`.
    Stop { timer: Ident, span: Span },
    /// `score WHO [N]`.
    Score { who: Who, amount: u64, span: Span },
    /// `record AGENT`, or `record none` (`who` None) to clear the record.
    Record { who: Option<AgentRef>, span: Span },
    /// `on_guard`.
    OnGuard(Span),
    /// `add VAR(WHO) EXPR`, `set VAR(WHO) EXPR`, `raise VAR(WHO)`, `lower VAR(WHO)`.
    Var {
        op: VarOp,
        var: Ident,
        who: Who,
        value: Option<Expr>,
        span: Span,
    },
}

/// What an action does to a per-fencer variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarOp {
    /// `add`: a counter plus a number.
    Add,
    /// `set`: a counter to a number.
    Set,
    /// `raise`: a flag to true.
    Raise,
    /// `lower`: a flag to false.
    Lower,
}

impl VarOp {
    /// The action's word.
    pub fn word(self) -> &'static str {
        match self {
            VarOp::Add => "add",
            VarOp::Set => "set",
            VarOp::Raise => "raise",
            VarOp::Lower => "lower",
        }
    }
}

/// Unary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnOp {
    /// `-x`.
    Neg,
    /// `not b`.
    Not,
}

/// Binary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    /// `a // b`: the floor of a / b.
    IntDiv,
    /// `a % b`: the remainder of `//`, with the divisor's sign.
    Mod,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

impl BinOp {
    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::IntDiv => "//",
            BinOp::Mod => "%",
            BinOp::Pow => "^",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::And => "and",
            BinOp::Or => "or",
        }
    }
}

/// An expression node.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    /// What it is.
    pub kind: ExprKind,
    /// Where.
    pub span: Span,
    /// Height of the tree below and including this node (a leaf is 1); capped at parse time.
    pub depth: usize,
}

/// Expression forms.
#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    /// A literal.
    Number(f64),
    /// A bare name: a parameter, a `let`, `step`, a timer (as a function argument), an agent name.
    Name(String),
    /// `self` or `opponent` alone (as a function argument).
    Agent(AgentRefKind),
    /// `OWNER.name` or `OWNER.{a, b}`.
    Point(PointGroup),
    /// `f(args)`.
    Call { name: Ident, args: Vec<Expr> },
    /// `-x`, `not b`.
    Unary(UnOp, Box<Expr>),
    /// `a op b`.
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// `if cond then then else other`.
    Cond {
        cond: Box<Expr>,
        then: Box<Expr>,
        other: Box<Expr>,
    },
}

/// One parsed file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FileAst {
    /// Its declarations in order.
    pub items: Vec<Item>,
}

/// A bound of `start turn uniform(lo, hi)`: a number of degrees or a parameter's name.
#[derive(Debug, Clone, PartialEq)]
pub enum TurnBound {
    Degrees(f64),
    Param(Ident),
}
