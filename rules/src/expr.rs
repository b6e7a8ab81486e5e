//! Typed, compiled expressions and their evaluation.
//!
//! Expressions are type-checked once, when the rule set compiles, and evaluated without allocating:
//! a list (distances to a point set, a fencer's actions) is never materialised; list-valued nodes are
//! read element by element by the reductions (`sum`, `mean`, `min`, `max`) that consume them.

use crate::agent::Agent;
use crate::ast::BinOp;
use crate::measure::Measure;
use crate::timer::TimerState;

/// Length of a list-valued expression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Len {
    /// Known when the rules compile (a point set).
    Fixed(usize),
    /// Known only from the engine (a fencer's actions).
    Dynamic,
}

/// The type of an expression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    /// A number.
    Num,
    /// A truth value.
    Bool,
    /// A point in the world (x across the piste, y along it, z up).
    Point,
    /// A list of numbers.
    Nums(Len),
    /// A list of points.
    Points(usize),
    /// A fencer (only as a function argument).
    Agent,
    /// A timer (only as a function argument).
    Timer,
}

impl Ty {
    /// The type in a sentence.
    pub fn describe(self) -> &'static str {
        match self {
            Ty::Num => "a number",
            Ty::Bool => "a truth value",
            Ty::Point => "a point",
            Ty::Nums(_) => "a list of numbers",
            Ty::Points(_) => "a set of points",
            Ty::Agent => "a player",
            Ty::Timer => "a timer",
        }
    }
}

/// A fencer as an expression names it: relative to the fencer the rule is about, or by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FencerRef {
    /// `self`.
    Me,
    /// `opponent`.
    Other,
    /// A fixed fencer.
    Fixed(Agent),
}

impl FencerRef {
    /// The fencer meant when the rule is about `me` (`Left` where a rule is about no fencer; the
    /// validator rejects `self` there, so that default is never observed).
    pub fn resolve(self, me: Option<Agent>) -> Agent {
        match self {
            FencerRef::Me => me.unwrap_or(Agent::Left),
            FencerRef::Other => me.unwrap_or(Agent::Left).opponent(),
            FencerRef::Fixed(a) => a,
        }
    }
}

/// One-argument numeric functions (applied element-wise to lists).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MathFn {
    Exp,
    Abs,
    Sqrt,
    Log,
}

/// Reductions over numbers and lists of numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Red {
    Sum,
    Mean,
    Min,
    Max,
}

/// World axis of a coordinate.
pub type Axis = usize;

/// A compiled node with its type.
#[derive(Debug, Clone)]
pub struct Node {
    /// Its type.
    pub ty: Ty,
    /// What it computes.
    pub op: Op,
}

/// What a node computes.
#[derive(Debug, Clone)]
pub enum Op {
    Const(f64),
    Param(usize),
    Step,
    SinceEntry,
    Score(FencerRef),
    Running(usize),
    Expired(usize),
    Remaining(usize),
    Recorded(FencerRef),
    Neg(Box<Node>),
    Not(Box<Node>),
    Bin(BinOp, Box<Node>, Box<Node>),
    MathFn(MathFn, Box<Node>),
    Clip(Box<Node>, Box<Node>, Box<Node>),
    Reduce(Red, Vec<Node>),
    Centroid(Vec<Node>),
    Point(FencerRef, u16),
    PointSet(FencerRef, Vec<u16>),
    Dist(Box<Node>, Box<Node>),
    Coord(Axis, Box<Node>),
    Action(FencerRef),
    ActionAt(FencerRef, usize),
    /// `prev(X)`: X's value at the previous step, by slot (a list's element-wise).
    Prev(usize),
    /// A per-fencer variable (by index) of a fencer.
    Var(usize, FencerRef),
    /// `random()`: the next draw of the episode's stream, uniform in [0, 1).
    Random,
    /// `coin()`: the next draw is below one half.
    Coin,
    /// `first(WHO)`: WHO's instance of the rule's event happened earlier in the step than the
    /// other fencer's (or the other had none); level times are neither's.
    First(FencerRef),
    /// `if C then A else B`: only the branch taken is evaluated (its draws made, its comparisons
    /// checked), so `if d > 0 then 1 / d else 0` never divides by zero.
    Cond(Box<Node>, Box<Node>, Box<Node>),
}

/// Everything an expression may read.
pub struct EvalContext<'a> {
    /// Parameter values, by index.
    pub params: &'a [f64],
    /// The step being processed (from 1).
    pub step: u32,
    /// Steps since the current state was entered.
    pub since_entry: u32,
    /// The fencer the rule is about.
    pub me: Option<Agent>,
    /// Touches scored.
    pub scores: [u32; 2],
    /// Timers.
    pub timers: &'a [TimerState],
    /// The fencer last recorded by `record`.
    pub recorded: Option<Agent>,
    /// The bodies, where the engine measures them.
    pub measure: Option<&'a dyn Measure>,
    /// `prev` memory of `me` (one value per slot), and whether it holds the previous step.
    pub prev: &'a [f64],
    /// Whether `prev` holds values of the previous step.
    pub prev_valid: bool,
    /// The expressions inside each `prev(...)`, by slot.
    pub prev_exprs: &'a [Node],
    /// Where each slot's values start in `prev`.
    pub prev_offsets: &'a [usize],
    /// The per-fencer variables, by agent index then variable index.
    pub vars: [&'a [f64]; 2],
    /// The key of this episode's draw stream and the number of draws made so far in it; the
    /// referee reads the count back after an evaluation that may have drawn.
    pub draw_key: u64,
    pub draws: std::cell::Cell<u64>,
    /// When, within the step, each fencer's instance of the event being offered happened
    /// (`Event::substep`; 255: it did not), for `first(...)`.
    pub offered: [u8; 2],
    /// Set when a comparison met a non-finite operand (NaN or infinity): a condition over such a
    /// value is an error of the rule file, not a silent `false`.
    pub non_finite: std::cell::Cell<bool>,
}

impl EvalContext<'_> {
    fn agent(&self, a: FencerRef) -> Agent {
        a.resolve(self.me)
    }

    /// The next draw of the episode's stream, uniform in [0, 1). Draw `n` of the stream keyed `k`
    /// is a hash of (k, n) (a counter-based generator), so the referee's whole random state is the
    /// count of draws: a snapshot, a hash or a replay holds it exactly.
    fn draw(&self) -> f64 {
        let n = self.draws.get();
        self.draws.set(n.wrapping_add(1));
        let u = mix64(self.draw_key ^ mix64(n));
        // The top 53 bits: every double in [0, 1) a multiple of 2^-53, equally likely.
        (u >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    fn prev_slot(&self, slot: usize) -> Option<(usize, &Node)> {
        Some((*self.prev_offsets.get(slot)?, self.prev_exprs.get(slot)?))
    }
}

/// splitmix64's finaliser: a bijection of u64 that spreads nearby inputs over the whole range.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

pub(crate) fn arith(op: BinOp, a: f64, b: f64) -> f64 {
    match op {
        BinOp::Add => a + b,
        BinOp::Sub => a - b,
        BinOp::Mul => a * b,
        BinOp::Div => a / b,
        BinOp::IntDiv => floor_div_mod(a, b).0,
        BinOp::Mod => floor_div_mod(a, b).1,
        BinOp::Pow => a.powf(b),
        _ => f64::NAN,
    }
}

/// `a // b` and `a % b` as Python computes them for floats: the quotient rounded down and the
/// remainder with the divisor's sign, consistent with each other (`a == (a // b) * b + a % b` up to
/// rounding), both from the exact `fmod`. A divisor of 0 gives NaN for both, which the referee
/// reports as a value that is not finite, as it does for `1 / 0`.
pub(crate) fn floor_div_mod(a: f64, b: f64) -> (f64, f64) {
    if b == 0.0 {
        return (f64::NAN, f64::NAN);
    }
    let mut m = a % b;
    let mut div = (a - m) / b;
    if m != 0.0 {
        if (b < 0.0) != (m < 0.0) {
            m += b;
            div -= 1.0;
        }
    } else {
        m = 0.0f64.copysign(b);
    }
    let q = if div != 0.0 {
        let f = div.floor();
        if div - f > 0.5 { f + 1.0 } else { f }
    } else {
        0.0f64.copysign(a / b)
    };
    (q, m)
}

fn f1(f: MathFn, x: f64) -> f64 {
    match f {
        MathFn::Exp => x.exp(),
        MathFn::Abs => x.abs(),
        MathFn::Sqrt => x.sqrt(),
        MathFn::Log => x.ln(),
    }
}

/// `clip(x, lo, hi)`: `x` limited to `[lo, hi]`; NaN stays NaN (f64::clamp panics on lo > hi).
fn clip(x: f64, lo: f64, hi: f64) -> f64 {
    if x.is_nan() { x } else { x.max(lo).min(hi) }
}

/// The branch of a conditional that its condition picks.
fn branch<'n>(c: &Node, a: &'n Node, b: &'n Node, cx: &EvalContext<'_>) -> &'n Node {
    if c.truth(cx) { a } else { b }
}

impl Node {
    /// The value of a `Num` (or `Bool`, as 1 or 0) node.
    pub fn num(&self, cx: &EvalContext<'_>) -> f64 {
        match &self.op {
            Op::Const(v) => *v,
            Op::Param(i) => cx.params.get(*i).copied().unwrap_or(0.0),
            Op::Step => f64::from(cx.step),
            Op::SinceEntry => f64::from(cx.since_entry),
            Op::Score(a) => f64::from(cx.scores[cx.agent(*a).index()]),
            Op::Remaining(t) => f64::from(cx.timers.get(*t).map_or(0, |s| s.remaining(cx.step))),
            Op::Neg(x) => -x.num(cx),
            Op::Bin(op, l, r) if self.ty == Ty::Num => arith(*op, l.num(cx), r.num(cx)),
            Op::MathFn(f, x) => f1(*f, x.num(cx)),
            Op::Clip(x, lo, hi) => clip(x.num(cx), lo.num(cx), hi.num(cx)),
            Op::Reduce(red, args) => reduce(*red, args, cx),
            Op::Dist(a, b) => dist(a.point(cx), b.point(cx)),
            Op::Coord(axis, p) => p.point(cx)[*axis],
            Op::ActionAt(a, i) => cx
                .measure
                .and_then(|m| m.action(cx.agent(*a)).get(*i).copied())
                .unwrap_or(0.0),
            Op::Prev(slot) => match cx.prev_slot(*slot) {
                Some((off, _)) if cx.prev_valid => cx.prev.get(off).copied().unwrap_or(0.0),
                // No previous step: the quantity's current value, so differences start at 0.
                Some((_, e)) => e.num(cx),
                None => 0.0,
            },
            Op::Var(i, a) => cx.vars[cx.agent(*a).index()]
                .get(*i)
                .copied()
                .unwrap_or(0.0),
            Op::Random => cx.draw(),
            Op::Cond(c, a, b) => branch(c, a, b, cx).num(cx),
            _ if self.ty == Ty::Bool => f64::from(u8::from(self.truth(cx))),
            _ => f64::NAN,
        }
    }

    /// The value of a `Bool` node. Both sides of `and`/`or` are evaluated (no short cut), so that
    /// every evaluation costs the same and reads the same memory.
    pub fn truth(&self, cx: &EvalContext<'_>) -> bool {
        match &self.op {
            Op::Not(x) => !x.truth(cx),
            Op::Running(t) => cx.timers.get(*t).is_some_and(TimerState::running),
            Op::Expired(t) => cx.timers.get(*t).is_some_and(|s| s.expired),
            Op::Recorded(a) => cx.recorded == Some(cx.agent(*a)),
            Op::Var(i, a) => cx.vars[cx.agent(*a).index()]
                .get(*i)
                .is_some_and(|v| *v != 0.0),
            Op::Coin => cx.draw() < 0.5,
            Op::First(a) => {
                let i = cx.agent(*a).index();
                cx.offered[i] < cx.offered[1 - i]
            }
            Op::Cond(c, a, b) => branch(c, a, b, cx).truth(cx),
            Op::Bin(op, l, r) => match op {
                BinOp::And => {
                    let (a, b) = (l.truth(cx), r.truth(cx));
                    a && b
                }
                BinOp::Or => {
                    let (a, b) = (l.truth(cx), r.truth(cx));
                    a || b
                }
                BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne => {
                    let (a, b) = (l.num(cx), r.num(cx));
                    if !(a.is_finite() && b.is_finite()) {
                        cx.non_finite.set(true);
                    }
                    match op {
                        BinOp::Lt => a < b,
                        BinOp::Le => a <= b,
                        BinOp::Gt => a > b,
                        BinOp::Ge => a >= b,
                        BinOp::Eq => a == b,
                        _ => a != b,
                    }
                }
                _ => false,
            },
            _ => false,
        }
    }

    /// The value of a `Point` node.
    pub fn point(&self, cx: &EvalContext<'_>) -> [f64; 3] {
        match &self.op {
            Op::Point(a, p) => cx
                .measure
                .map_or([0.0; 3], |m| m.point(cx.agent(*a), crate::PointId(*p))),
            Op::Centroid(args) => {
                let mut sum = [0.0; 3];
                let mut n = 0usize;
                for arg in args {
                    match arg.ty {
                        Ty::Points(k) => {
                            for i in 0..k {
                                let p = arg.point_at(i, cx);
                                add3(&mut sum, p);
                            }
                            n += k;
                        }
                        _ => {
                            add3(&mut sum, arg.point(cx));
                            n += 1;
                        }
                    }
                }
                let n = n.max(1) as f64;
                [sum[0] / n, sum[1] / n, sum[2] / n]
            }
            Op::Cond(c, a, b) => branch(c, a, b, cx).point(cx),
            _ => [0.0; 3],
        }
    }

    /// Element `i` of a `Points` node.
    pub fn point_at(&self, i: usize, cx: &EvalContext<'_>) -> [f64; 3] {
        match &self.op {
            Op::PointSet(a, ps) => match (cx.measure, ps.get(i)) {
                (Some(m), Some(p)) => m.point(cx.agent(*a), crate::PointId(*p)),
                _ => [0.0; 3],
            },
            Op::Cond(c, a, b) => branch(c, a, b, cx).point_at(i, cx),
            _ => [0.0; 3],
        }
    }

    /// Length of a list node (1 for a scalar).
    pub fn len(&self, cx: &EvalContext<'_>) -> usize {
        match self.ty {
            Ty::Nums(Len::Fixed(n)) | Ty::Points(n) => n,
            Ty::Nums(Len::Dynamic) => self.dynamic_len(cx),
            _ => 1,
        }
    }

    fn dynamic_len(&self, cx: &EvalContext<'_>) -> usize {
        match &self.op {
            Op::Action(a) => cx.measure.map_or(0, |m| m.action(cx.agent(*a)).len()),
            Op::Neg(x) | Op::MathFn(_, x) | Op::Coord(_, x) => x.len(cx),
            Op::Clip(x, _, _) => x.len(cx),
            Op::Prev(slot) => cx.prev_slot(*slot).map_or(0, |(_, e)| e.len(cx)),
            // Both branches' lists are a fencer's controls (or a number, broadcast): one length,
            // whichever branch is taken.
            Op::Bin(_, l, r) | Op::Cond(_, l, r) => {
                if matches!(l.ty, Ty::Nums(Len::Dynamic)) {
                    l.len(cx)
                } else {
                    r.len(cx)
                }
            }
            _ => 0,
        }
    }

    /// Element `i` of a `Nums` node; a scalar node gives its value for every `i` (broadcasting).
    pub fn elem(&self, i: usize, cx: &EvalContext<'_>) -> f64 {
        if !matches!(self.ty, Ty::Nums(_)) {
            return self.num(cx);
        }
        match &self.op {
            Op::Neg(x) => -x.elem(i, cx),
            Op::Bin(op, l, r) => arith(*op, l.elem(i, cx), r.elem(i, cx)),
            Op::MathFn(f, x) => f1(*f, x.elem(i, cx)),
            Op::Clip(x, lo, hi) => clip(x.elem(i, cx), lo.num(cx), hi.num(cx)),
            Op::Action(a) => cx
                .measure
                .and_then(|m| m.action(cx.agent(*a)).get(i).copied())
                .unwrap_or(0.0),
            Op::Coord(axis, p) => p.point_at(i, cx)[*axis],
            Op::Cond(c, a, b) => branch(c, a, b, cx).elem(i, cx),
            Op::Prev(slot) => match cx.prev_slot(*slot) {
                Some((off, e)) if cx.prev_valid && i < prev_width(e.ty) => {
                    cx.prev.get(off + i).copied().unwrap_or(0.0)
                }
                // No previous step (or an element past the memory's capacity): the current value.
                Some((_, e)) => e.elem(i, cx),
                None => 0.0,
            },
            Op::Dist(a, b) => {
                let pa = if a.ty == Ty::Point {
                    a.point(cx)
                } else {
                    a.point_at(i, cx)
                };
                let pb = if b.ty == Ty::Point {
                    b.point(cx)
                } else {
                    b.point_at(i, cx)
                };
                dist(pa, pb)
            }
            _ => f64::NAN,
        }
    }
}

/// How many values `prev` keeps of an expression of this type.
pub(crate) fn prev_width(ty: Ty) -> usize {
    match ty {
        Ty::Nums(Len::Fixed(n)) => n,
        Ty::Nums(Len::Dynamic) => crate::limits::MAX_PREV_LIST,
        _ => 1,
    }
}

fn add3(sum: &mut [f64; 3], p: [f64; 3]) {
    sum[0] += p[0];
    sum[1] += p[1];
    sum[2] += p[2];
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    (dx * dx + dy * dy + dz * dz).sqrt()
}

/// A reduction over all elements of all arguments, in order. `min`/`max` propagate NaN (a NaN
/// anywhere is a bug in the measurement and should show), `mean` of nothing is NaN.
fn reduce(red: Red, args: &[Node], cx: &EvalContext<'_>) -> f64 {
    let mut acc = match red {
        Red::Sum | Red::Mean => 0.0,
        Red::Min => f64::INFINITY,
        Red::Max => f64::NEG_INFINITY,
    };
    let mut n = 0usize;
    for arg in args {
        let len = if matches!(arg.ty, Ty::Nums(_)) {
            arg.len(cx)
        } else {
            1
        };
        for i in 0..len {
            let v = arg.elem(i, cx);
            n += 1;
            acc = match red {
                Red::Sum | Red::Mean => acc + v,
                Red::Min => {
                    if v.is_nan() || acc.is_nan() {
                        f64::NAN
                    } else {
                        acc.min(v)
                    }
                }
                Red::Max => {
                    if v.is_nan() || acc.is_nan() {
                        f64::NAN
                    } else {
                        acc.max(v)
                    }
                }
            };
        }
    }
    match red {
        Red::Mean => acc / n as f64,
        _ if n == 0 => f64::NAN,
        _ => acc,
    }
}

impl Node {
    /// Whether evaluating this node reads the bodies (points or actions).
    pub fn uses_measure(&self, prev_exprs: &[Node]) -> bool {
        let mut found = false;
        self.visit(&mut |n| {
            if matches!(
                n.op,
                Op::Point(..) | Op::PointSet(..) | Op::Action(_) | Op::ActionAt(..)
            ) {
                found = true;
            }
            if let Op::Prev(s) = n.op
                && prev_exprs
                    .get(s)
                    .is_some_and(|e| e.uses_measure(prev_exprs))
            {
                found = true;
            }
        });
        found
    }

    fn visit(&self, f: &mut dyn FnMut(&Node)) {
        f(self);
        match &self.op {
            Op::Neg(x) | Op::Not(x) | Op::MathFn(_, x) | Op::Coord(_, x) => x.visit(f),
            Op::Bin(_, a, b) | Op::Dist(a, b) => {
                a.visit(f);
                b.visit(f);
            }
            Op::Clip(a, b, c) | Op::Cond(a, b, c) => {
                a.visit(f);
                b.visit(f);
                c.visit(f);
            }
            Op::Reduce(_, args) | Op::Centroid(args) => args.iter().for_each(|a| a.visit(f)),
            _ => {}
        }
    }
}
