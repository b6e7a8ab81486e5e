//! Text to syntax tree: the bracket-depth pre-check, the pest parser, the humanised parse error and
//! the builder that turns pest's pairs into `ast` nodes.

use pest::Parser as _;
use pest::error::{ErrorVariant, InputLocation};
use pest::iterators::Pair;

use crate::ast::*;
use crate::diagnostics::{Diagnostic, Span};
use crate::limits::{MAX_EXPR_DEPTH, MAX_NESTING};

#[derive(pest_derive::Parser)]
#[grammar = "grammar.pest"]
struct RulesParser;

/// Parses one file's text. `file` is its index in the rule set's source list (for spans).
pub fn parse_file(text: &str, file: usize) -> Result<FileAst, Diagnostic> {
    check_nesting(text, file)?;
    let mut pairs = RulesParser::parse(Rule::file, text).map_err(|e| parse_error(text, file, e))?;
    let root = pairs
        .next()
        .expect("the `file` rule always yields one pair");
    let b = Builder { file };
    let mut items = Vec::new();
    for pair in root.into_inner() {
        if pair.as_rule() == Rule::EOI {
            break;
        }
        items.push(b.item(pair)?);
    }
    Ok(FileAst { items })
}

/// Rejects brackets nested deeper than `MAX_NESTING` before pest sees them: pest recurses once per
/// bracket level, so 10,000 nested parentheses would otherwise overflow the stack.
fn check_nesting(text: &str, file: usize) -> Result<(), Diagnostic> {
    let bytes = text.as_bytes();
    let mut depth = 0usize;
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'#' => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'"' => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(Diagnostic::error(
                        format!("brackets nest deeper than {MAX_NESTING} levels"),
                        Some(Span::new(file, i..i + 1)),
                    )
                    .with_label("this bracket is too deep")
                    .with_note("split the expression with `let` definitions"));
                }
            }
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    Ok(())
}

/// The reserved words (the grammar's `keyword` rule), named in parse errors.
const KEYWORDS: &[&str] = &[
    "self", "opponent", "both", "none", "and", "or", "not", "arena", "if", "then", "else",
];

/// A grammar rule in the user's words (tera's `renamed_rules`).
fn describe(rule: Rule) -> Option<&'static str> {
    use self::Rule as R;
    Some(match rule {
        R::EOI => "end of file",
        R::include_decl | R::k_include => "`include`",
        R::agents_decl | R::k_agents => "`agents`",
        R::model_decl | R::k_model => "`model`",
        R::param_decl | R::k_param => "`param`",
        R::event_decl | R::k_event => "`event`",
        R::timer_decl | R::k_timer => "`timer`",
        R::priority_decl | R::k_priority => "`priority`",
        R::start_decl | R::k_at => "`at start`",
        R::end_decl | R::k_end => "`end after`",
        R::start_turn_decl | R::kw_turn => "`start turn`",
        R::turn_bound => "a number or a parameter",
        R::start_noise_decl | R::kw_velocity => "`start velocity noise`",
        R::kw_noise => "`noise`",
        R::kw_uniform => "`uniform`",
        R::kw_normal => "`normal`",
        R::let_decl | R::k_let => "`let`",
        R::term_decl | R::term_sign | R::kw_bonus => "`bonus`",
        R::kw_penalty => "`penalty`",
        R::state_decl | R::k_state => "`state`",
        R::state_flag | R::kw_initial => "`initial`",
        R::kw_terminal => "`terminal`",
        R::k_start => "`start`",
        R::k_after => "`after`",
        R::k_weight => "`weight`",
        R::contact_alt | R::k_contact => "`contact`",
        R::condition | R::k_when => "`when`",
        R::height | R::k_height => "`height`",
        R::k_between => "`between`",
        R::k_and | R::kw_and => "`and`",
        R::kw_or => "`or`",
        R::kw_not => "`not`",
        R::winner_decl | R::k_winner => "`winner`",
        R::cause_decl | R::k_cause => "`cause`",
        R::outcome_decl | R::k_outcome => "`outcome`",
        R::kw_win => "`win`",
        R::kw_draw => "`draw`",
        R::kw_timeout => "`timeout`",
        R::foul_kind | R::kw_foul => "`foul`",
        R::reward_decl | R::k_reward => "`reward`",
        R::on_rule | R::k_on => "`on`",
        R::when_rule => "`when`",
        R::by_clause | R::k_by => "`by`",
        R::guard | R::k_if => "`if`",
        R::contacts_decl | R::k_contacts => "`contacts`",
        R::k_per => "`per`",
        R::kw_step | R::kw_substep => "`step` or `substep`",
        R::k_then => "`then`",
        R::k_else => "`else`",
        R::do_clause | R::k_do => "`do`",
        R::target => "`->`",
        R::act_start => "`start`",
        R::act_stop | R::k_stop => "`stop`",
        R::act_score | R::k_score => "`score`",
        R::act_record | R::k_record => "`record`",
        R::act_on_guard => "`on_guard`",
        R::act_add | R::k_add => "`add`",
        R::act_set | R::k_set => "`set`",
        R::act_raise | R::k_raise => "`raise`",
        R::act_lower | R::k_lower => "`lower`",
        R::var_decl | R::k_var => "`var`",
        R::flag_decl | R::k_flag => "`flag`",
        R::var_ref => "a variable of a player (`cards(self)`)",
        R::var_arg => "a player in brackets after the variable's name (`cards(self)`)",
        R::action_list => "an action",
        R::ident | R::fname => "a name",
        R::agent_ref | R::agent_atom | R::kw_self | R::kw_opponent => {
            "a player (`self`, `opponent` or a name)"
        }
        R::kw_both => "`both`",
        R::kw_none => "`none`",
        R::kw_arena | R::arena_group => "`arena`",
        R::point_group | R::point_ref | R::point_expr => "a point (`self.name`)",
        R::name_set => "a set of names in braces",
        R::state_param => "`(self)`",
        R::reward_share => "a player and its reward",
        R::integer => "a whole number",
        R::number | R::signed_number => "a number",
        R::string => "a quoted path",
        R::expr
        | R::cond_expr
        | R::or_expr
        | R::and_expr
        | R::not_expr
        | R::cmp_expr
        | R::sum_expr
        | R::prod_expr
        | R::neg_expr
        | R::pow_expr
        | R::neg_expr_flat
        | R::paren
        | R::call => "an expression",
        R::cmp_op => "a comparison",
        R::sum_op => "`+` or `-`",
        R::prod_op => "`*` or `/`",
        R::pow_op => "`^`",
        R::neg_op => "`-`",
        _ => return None,
    })
}

/// Converts pest's error into a diagnostic: "expected a, b or c, found `x`".
fn parse_error(text: &str, file: usize, e: pest::error::Error<Rule>) -> Diagnostic {
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((a, _)) => a,
    };
    let found_end = found_end(text, pos);
    let word = &text[pos.min(text.len())..found_end];
    let found = if pos >= text.len() {
        "end of file".to_string()
    } else if KEYWORDS.contains(&word) {
        format!("the keyword `{word}`")
    } else {
        format!("`{word}`")
    };
    let message = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            let mut names: Vec<&str> = Vec::new();
            for r in positives {
                if let Some(d) = describe(*r)
                    && !names.contains(&d)
                {
                    names.push(d);
                }
            }
            // A literal `}` is no named rule, so pest leaves it out; where a state item may come, the
            // block's closing brace may too.
            if positives.iter().any(|r| {
                matches!(
                    r,
                    Rule::on_rule
                        | Rule::when_rule
                        | Rule::winner_decl
                        | Rule::k_winner
                        | Rule::k_on
                )
            }) {
                names.push("`}`");
            }
            match names.len() {
                0 => format!("unexpected {found}"),
                1 => format!("expected {}, found {found}", names[0]),
                n => {
                    let (head, last) = names.split_at(n - 1);
                    format!("expected {} or {}, found {found}", head.join(", "), last[0])
                }
            }
        }
        ErrorVariant::CustomError { message } => message.clone(),
    };
    let d = Diagnostic::error(
        format!("syntax error: {message}"),
        Some(Span::new(file, pos..found_end.max(pos))),
    );
    // An `if` where an operand was expected: a conditional inside another expression.
    let wanted_operand = matches!(&e.variant, ErrorVariant::ParsingError { positives, .. }
        if positives.iter().any(|r| describe(*r) == Some("an expression")));
    if word == "if" && wanted_operand {
        return d.with_note(
            "a conditional inside a condition, a branch or an operand goes in brackets: \
             `(if C then A else B)`",
        );
    }
    if word != "else"
        && matches!(&e.variant, ErrorVariant::ParsingError { positives, .. }
            if positives.contains(&Rule::k_else))
    {
        return d.with_note("every `if C then A` needs its `else B`: a value on every step");
    }
    d
}

/// End of the token starting at `pos`: a whole word, or one character.
fn found_end(text: &str, pos: usize) -> usize {
    if pos >= text.len() {
        return pos;
    }
    let rest = &text[pos..];
    let word: usize = rest
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
        .map(char::len_utf8)
        .sum();
    if word > 0 {
        pos + word.min(64)
    } else {
        pos + rest.chars().next().map_or(0, char::len_utf8)
    }
}

/// Keyword tokens that carry no meaning beyond the grammar's shape; the builder skips them.
fn is_syntax(rule: Rule) -> bool {
    use self::Rule as R;
    matches!(
        rule,
        R::k_include
            | R::k_agents
            | R::k_model
            | R::k_param
            | R::k_event
            | R::k_timer
            | R::k_priority
            | R::k_at
            | R::k_start
            | R::k_end
            | R::k_after
            | R::k_let
            | R::k_weight
            | R::k_contact
            | R::k_height
            | R::k_between
            | R::k_when
            | R::k_state
            | R::k_winner
            | R::k_cause
            | R::k_outcome
            | R::k_reward
            | R::k_on
            | R::k_by
            | R::k_if
            | R::k_then
            | R::k_contacts
            | R::k_per
            | R::k_else
            | R::k_do
            | R::k_stop
            | R::k_score
            | R::k_record
            | R::k_and
            | R::k_var
            | R::k_flag
            | R::k_add
            | R::k_set
            | R::k_raise
            | R::k_lower
            | R::kw_and
            | R::kw_or
    )
}

struct Builder {
    file: usize,
}

type Res<T> = Result<T, Diagnostic>;

fn inner(pair: Pair<'_, Rule>) -> impl Iterator<Item = Pair<'_, Rule>> {
    pair.into_inner().filter(|p| !is_syntax(p.as_rule()))
}

impl Builder {
    fn span(&self, pair: &Pair<'_, Rule>) -> Span {
        let s = pair.as_span();
        Span::new(self.file, s.start()..s.end())
    }

    fn ident(&self, pair: Pair<'_, Rule>) -> Ident {
        Ident {
            name: pair.as_str().to_string(),
            span: self.span(&pair),
        }
    }

    fn item(&self, pair: Pair<'_, Rule>) -> Res<Item> {
        let span = self.span(&pair);
        let rule = pair.as_rule();
        let mut it = inner(pair);
        Ok(match rule {
            Rule::include_decl => {
                let s = it.next().expect("grammar: string");
                let raw = s.as_str();
                Item::Include {
                    path: raw[1..raw.len() - 1].to_string(),
                    span,
                }
            }
            Rule::agents_decl => {
                let a = self.ident(it.next().expect("grammar: ident"));
                let b = self.ident(it.next().expect("grammar: ident"));
                Item::Agents {
                    names: [a, b],
                    span,
                }
            }
            Rule::model_decl => {
                let p = it.next().expect("grammar: string or ident");
                let path = p.as_rule() == Rule::string;
                let mut name = self.ident(p);
                if path {
                    name.name = name.name[1..name.name.len() - 1].to_string();
                }
                Item::Model(ModelRef { name, path })
            }
            Rule::param_decl => {
                let name = self.ident(it.next().expect("grammar: ident"));
                let v = it.next().expect("grammar: number");
                let value_span = self.span(&v);
                let value = self.number(v.as_str(), &value_span)?;
                Item::Param {
                    name,
                    value,
                    value_span,
                }
            }
            Rule::event_decl => {
                let name = self.ident(it.next().expect("grammar: ident"));
                let first = it.next().expect("grammar: event body");
                let body = if first.as_rule() == Rule::condition {
                    let e = inner(first).next().expect("grammar: expr");
                    EventBody::Condition(self.expr(e)?)
                } else {
                    let mut alts = vec![self.contact(first)?];
                    for p in it {
                        alts.push(self.contact(p)?);
                    }
                    EventBody::Contacts(alts)
                };
                Item::Event { name, body }
            }
            Rule::timer_decl => Item::Timer(self.ident(it.next().expect("grammar: ident"))),
            Rule::priority_decl => Item::Priority {
                names: it.map(|p| self.ident(p)).collect(),
                span,
            },
            Rule::start_decl => {
                let actions = self.actions(it.next().expect("grammar: actions"))?;
                Item::Start { actions, span }
            }
            Rule::contacts_decl => Item::Contacts {
                per_step: it.next().expect("grammar: step or substep").as_rule() == Rule::kw_step,
                span,
            },
            Rule::start_turn_decl => {
                let mut bounds = Vec::with_capacity(2);
                for p in it.filter(|p| p.as_rule() == Rule::turn_bound) {
                    let b = p.into_inner().next().expect("grammar: number or name");
                    bounds.push(match b.as_rule() {
                        Rule::signed_number => {
                            crate::ast::TurnBound::Degrees(self.number(b.as_str(), &self.span(&b))?)
                        }
                        _ => crate::ast::TurnBound::Param(self.ident(b)),
                    });
                }
                let [lo, hi]: [crate::ast::TurnBound; 2] =
                    bounds.try_into().expect("grammar: two bounds");
                Item::StartTurn { lo, hi, span }
            }
            Rule::start_noise_decl => Item::StartNoise {
                normal: it.last().expect("grammar: kind").as_rule() == Rule::kw_normal,
                span,
            },
            Rule::end_decl => Item::End {
                after: self.step_count(it.next().expect("grammar: expr"))?,
                span,
            },
            Rule::let_decl => {
                let name = self.ident(it.next().expect("grammar: ident"));
                let expr = self.expr(it.next().expect("grammar: expr"))?;
                Item::Let { name, expr }
            }
            Rule::term_decl => {
                let sign = it.next().expect("grammar: sign");
                let penalty = sign.as_str() == "penalty";
                let name = self.ident(it.next().expect("grammar: ident"));
                let weight = self.ident(it.next().expect("grammar: ident"));
                let expr = self.expr(it.next().expect("grammar: expr"))?;
                Item::Term {
                    penalty,
                    name,
                    weight,
                    expr,
                    span,
                }
            }
            Rule::state_decl => Item::State(self.state(span, it)?),
            Rule::var_decl => {
                let name = self.ident(it.next().expect("grammar: ident"));
                let v = it
                    .find(|p| p.as_rule() == Rule::signed_number)
                    .expect("grammar: number");
                let init = self.number(v.as_str(), &self.span(&v))?;
                Item::Var {
                    name,
                    flag: false,
                    init,
                    span,
                }
            }
            Rule::flag_decl => Item::Var {
                name: self.ident(it.next().expect("grammar: ident")),
                flag: true,
                init: 0.0,
                span,
            },
            other => unreachable!("grammar: unexpected item {other:?}"),
        })
    }

    fn number(&self, text: &str, span: &Span) -> Res<f64> {
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(Diagnostic::error(
                format!("the number `{text}` is out of range"),
                Some(span.clone()),
            )),
        }
    }

    /// A step count (`start`'s duration, `end after`): a whole number and a bare name stay the step
    /// count and the parameter they always were; anything else is an expression, which `start`
    /// evaluates and `end after` refuses.
    fn step_count(&self, pair: Pair<'_, Rule>) -> Res<Duration> {
        let e = self.expr(pair)?;
        Ok(match &e.kind {
            ExprKind::Number(v) if *v >= 0.0 && v.fract() == 0.0 && *v <= 1e18 => {
                Duration::Steps(*v as u64, e.span.clone())
            }
            ExprKind::Name(n) => Duration::Param(Ident {
                name: n.clone(),
                span: e.span.clone(),
            }),
            _ => Duration::Expr(e),
        })
    }

    fn integer(&self, text: &str, span: &Span) -> Res<u64> {
        text.parse::<u64>().map_err(|_| {
            Diagnostic::error(
                format!("the whole number `{text}` is out of range"),
                Some(span.clone()),
            )
        })
    }

    fn agent_ref(&self, pair: Pair<'_, Rule>) -> AgentRef {
        let span = self.span(&pair);
        let p = pair.into_inner().next().expect("grammar: agent");
        let kind = match p.as_rule() {
            Rule::kw_self => AgentRefKind::SelfAgent,
            Rule::kw_opponent => AgentRefKind::Opponent,
            _ => AgentRefKind::Named(p.as_str().to_string()),
        };
        AgentRef { kind, span }
    }

    fn who(&self, pair: Pair<'_, Rule>) -> Who {
        if pair.as_rule() == Rule::kw_both {
            Who::Both(self.span(&pair))
        } else {
            Who::Agent(self.agent_ref(pair))
        }
    }

    fn names(&self, pair: Pair<'_, Rule>) -> (Vec<Ident>, bool) {
        if pair.as_rule() == Rule::name_set {
            (pair.into_inner().map(|p| self.ident(p)).collect(), true)
        } else {
            (vec![self.ident(pair)], false)
        }
    }

    fn point_group(&self, pair: Pair<'_, Rule>) -> PointGroup {
        let span = self.span(&pair);
        let mut it = inner(pair);
        let owner = self.agent_ref(it.next().expect("grammar: owner"));
        let (names, set) = self.names(it.next().expect("grammar: names"));
        PointGroup {
            owner,
            names,
            set,
            span,
        }
    }

    fn point_ref(&self, pair: Pair<'_, Rule>) -> PointRef {
        let mut it = inner(pair);
        let owner = self.agent_ref(it.next().expect("grammar: owner"));
        let name = self.ident(it.next().expect("grammar: name"));
        PointRef { owner, name }
    }

    fn contact(&self, pair: Pair<'_, Rule>) -> Res<ContactAlt> {
        let span = self.span(&pair);
        let mut it = inner(pair);
        let parts = self.point_group(it.next().expect("grammar: parts"));
        let t = it.next().expect("grammar: targets");
        let targets = if t.as_rule() == Rule::arena_group {
            let tspan = self.span(&t);
            let mut ti = inner(t);
            ti.next(); // `arena`
            let (names, _) = self.names(ti.next().expect("grammar: names"));
            ContactTarget::Arena(names, tspan)
        } else {
            ContactTarget::Points(self.point_group(t))
        };
        let height = match it.next() {
            Some(h) => {
                let mut hi = inner(h);
                let lo = self.point_ref(hi.next().expect("grammar: point"));
                let up = self.point_ref(hi.next().expect("grammar: point"));
                Some((lo, up))
            }
            None => None,
        };
        Ok(ContactAlt {
            parts,
            targets,
            height,
            span,
        })
    }

    fn state<'a>(&self, span: Span, it: impl Iterator<Item = Pair<'a, Rule>>) -> Res<StateDecl> {
        let mut decl = StateDecl {
            name: Ident {
                name: String::new(),
                span: span.clone(),
            },
            initial: false,
            terminal: false,
            per_fencer: false,
            winners: Vec::new(),
            causes: Vec::new(),
            outcomes: Vec::new(),
            rewards: Vec::new(),
            rules: Vec::new(),
            span,
        };
        for p in it {
            let pspan = self.span(&p);
            match p.as_rule() {
                Rule::state_flag => match p.into_inner().next().expect("grammar: flag").as_rule() {
                    Rule::kw_initial => decl.initial = true,
                    _ => decl.terminal = true,
                },
                Rule::ident => decl.name = self.ident(p),
                Rule::state_param => decl.per_fencer = true,
                Rule::winner_decl => {
                    let w = inner(p).next().expect("grammar: winner");
                    let who = if w.as_rule() == Rule::kw_none {
                        None
                    } else {
                        Some(self.agent_ref(w))
                    };
                    decl.winners.push((who, pspan));
                }
                Rule::cause_decl => decl
                    .causes
                    .push(self.ident(inner(p).next().expect("grammar: cause"))),
                Rule::outcome_decl => {
                    let k = inner(p).next().expect("grammar: outcome");
                    let kind = match k.as_rule() {
                        Rule::kw_win => OutcomeKind::Win,
                        Rule::kw_draw => OutcomeKind::Draw,
                        Rule::kw_timeout => OutcomeKind::Timeout,
                        _ => OutcomeKind::Foul(
                            inner(k)
                                .find(|x| x.as_rule() != Rule::kw_foul)
                                .map(|w| self.who(w)),
                        ),
                    };
                    decl.outcomes.push((kind, pspan));
                }
                Rule::reward_decl => {
                    let mut shares = Vec::new();
                    for share in inner(p) {
                        let mut si = inner(share);
                        let who = self.who(si.next().expect("grammar: who"));
                        let e = self.expr(si.next().expect("grammar: expr"))?;
                        shares.push((who, e));
                    }
                    decl.rewards.push(RewardDecl {
                        shares,
                        span: pspan,
                    });
                }
                Rule::on_rule | Rule::when_rule => decl.rules.push(self.rule(p)?),
                other => unreachable!("grammar: unexpected state item {other:?}"),
            }
        }
        Ok(decl)
    }

    fn rule(&self, pair: Pair<'_, Rule>) -> Res<crate::ast::Rule> {
        let span = self.span(&pair);
        let is_when = pair.as_rule() == Rule::when_rule;
        let mut it = inner(pair).peekable();
        let trigger = if is_when {
            Trigger::When(self.expr(it.next().expect("grammar: expr"))?)
        } else {
            let source = self.ident(it.next().expect("grammar: source"));
            let by = match it.peek() {
                Some(p) if p.as_rule() == Rule::by_clause => {
                    let p = it.next().expect("peeked");
                    Some(self.who(inner(p).next().expect("grammar: agent or both")))
                }
                _ => None,
            };
            Trigger::On { source, by }
        };
        let mut rule = crate::ast::Rule {
            trigger,
            guard: None,
            actions: Vec::new(),
            target: None,
            span,
        };
        for p in it {
            match p.as_rule() {
                Rule::guard => {
                    rule.guard = Some(self.expr(inner(p).next().expect("grammar: expr"))?)
                }
                Rule::do_clause => {
                    rule.actions = self.actions(inner(p).next().expect("grammar: actions"))?
                }
                Rule::target => {
                    let tspan = self.span(&p);
                    let mut ti = inner(p);
                    let state = self.ident(ti.next().expect("grammar: state"));
                    let arg = ti.next().map(|a| self.agent_ref(a));
                    rule.target = Some(Target {
                        state,
                        arg,
                        span: tspan,
                    });
                }
                other => unreachable!("grammar: unexpected rule part {other:?}"),
            }
        }
        Ok(rule)
    }

    fn actions(&self, pair: Pair<'_, Rule>) -> Res<Vec<Action>> {
        let mut out = Vec::new();
        for p in inner(pair) {
            let span = self.span(&p);
            let rule = p.as_rule();
            if rule == Rule::act_on_guard {
                out.push(Action::OnGuard(span));
                continue;
            }
            let mut it = inner(p);
            out.push(match rule {
                Rule::act_start => {
                    let timer = self.ident(it.next().expect("grammar: timer"));
                    let duration = self.step_count(it.next().expect("grammar: expr"))?;
                    Action::Start {
                        timer,
                        duration,
                        span,
                    }
                }
                Rule::act_stop => Action::Stop {
                    timer: self.ident(it.next().expect("grammar: timer")),
                    span,
                },
                Rule::act_score => {
                    let who = self.who(it.next().expect("grammar: who"));
                    let amount = match it.next() {
                        Some(n) => self.integer(n.as_str(), &self.span(&n))?,
                        None => 1,
                    };
                    Action::Score { who, amount, span }
                }
                Rule::act_record => {
                    let who = it.next().expect("grammar: agent or none");
                    Action::Record {
                        who: (who.as_rule() != Rule::kw_none).then(|| self.agent_ref(who)),
                        span,
                    }
                }
                Rule::act_add | Rule::act_set | Rule::act_raise | Rule::act_lower => {
                    let op = match rule {
                        Rule::act_add => VarOp::Add,
                        Rule::act_set => VarOp::Set,
                        Rule::act_raise => VarOp::Raise,
                        _ => VarOp::Lower,
                    };
                    let mut r = inner(it.next().expect("grammar: variable"));
                    let var = self.ident(r.next().expect("grammar: name"));
                    let arg = inner(r.next().expect("grammar: (who)"))
                        .next()
                        .expect("grammar: who");
                    let who = self.who(arg);
                    let value = match it.next() {
                        Some(e) => Some(self.expr(e)?),
                        None => None,
                    };
                    Action::Var {
                        op,
                        var,
                        who,
                        value,
                        span,
                    }
                }
                other => unreachable!("grammar: unexpected action {other:?}"),
            });
        }
        Ok(out)
    }

    // ---- expressions ----

    fn node(&self, kind: ExprKind, span: Span, depth: usize) -> Res<Expr> {
        if depth > MAX_EXPR_DEPTH {
            return Err(Diagnostic::error(
                format!("the expression nests deeper than {MAX_EXPR_DEPTH} levels"),
                Some(span),
            )
            .with_note("split it with `let` definitions"));
        }
        Ok(Expr { kind, span, depth })
    }

    fn join(&self, a: &Span, b: &Span) -> Span {
        Span::new(
            self.file,
            a.range.start.min(b.range.start)..a.range.end.max(b.range.end),
        )
    }

    fn binary(&self, op: BinOp, l: Expr, r: Expr) -> Res<Expr> {
        let span = self.join(&l.span, &r.span);
        let depth = 1 + l.depth.max(r.depth);
        self.node(ExprKind::Binary(op, Box::new(l), Box::new(r)), span, depth)
    }

    fn unary(&self, op: UnOp, e: Expr, op_span: &Span) -> Res<Expr> {
        let span = self.join(op_span, &e.span);
        let depth = 1 + e.depth;
        self.node(ExprKind::Unary(op, Box::new(e)), span, depth)
    }

    fn expr(&self, pair: Pair<'_, Rule>) -> Res<Expr> {
        let span = self.span(&pair);
        match pair.as_rule() {
            Rule::expr => self.expr(inner(pair).next().expect("grammar: expr")),
            Rule::paren => {
                // Keep the parentheses in the span, so that an operand's text reads as written.
                let mut e = self.expr(inner(pair).next().expect("grammar: expr"))?;
                e.span = span;
                Ok(e)
            }
            Rule::cond_expr => {
                // `if c1 then v1 else if c2 then v2 ... else w`, folded from the right into nested
                // conditionals; each link's span runs from its `if` to the end.
                let parts: Vec<Pair<'_, Rule>> = inner(pair).collect();
                let (links, last) = parts.split_at(parts.len() - 1);
                let mut acc = self.expr(last[0].clone())?;
                // pest's span of the rule may hold the whitespace after it; the last branch's does not.
                let end = acc.span.range.end;
                for link in links.chunks(2).rev() {
                    let cond = self.expr(link[0].clone())?;
                    let then = self.expr(link[1].clone())?;
                    let at = Span::new(self.file, cond.span.range.start..end);
                    let depth = 1 + cond.depth.max(then.depth).max(acc.depth);
                    acc = self.node(
                        ExprKind::Cond {
                            cond: Box::new(cond),
                            then: Box::new(then),
                            other: Box::new(acc),
                        },
                        at,
                        depth,
                    )?;
                }
                // The outermost link's span starts at its `if`, not at its condition.
                acc.span = Span::new(self.file, span.range.start..end);
                Ok(acc)
            }
            Rule::or_expr | Rule::and_expr => {
                let op = if pair.as_rule() == Rule::or_expr {
                    BinOp::Or
                } else {
                    BinOp::And
                };
                let mut it = inner(pair);
                let mut acc = self.expr(it.next().expect("grammar: operand"))?;
                for p in it {
                    let r = self.expr(p)?;
                    acc = self.binary(op, acc, r)?;
                }
                Ok(acc)
            }
            Rule::not_expr | Rule::neg_expr | Rule::neg_expr_flat => {
                let op = if pair.as_rule() == Rule::not_expr {
                    UnOp::Not
                } else {
                    UnOp::Neg
                };
                let parts: Vec<Pair<'_, Rule>> = inner(pair).collect();
                let (ops, last) = parts.split_at(parts.len() - 1);
                let mut acc = self.expr(last[0].clone())?;
                for o in ops.iter().rev() {
                    acc = self.unary(op, acc, &self.span(o))?;
                }
                Ok(acc)
            }
            Rule::cmp_expr => {
                let mut it = inner(pair);
                let l = self.expr(it.next().expect("grammar: operand"))?;
                match it.next() {
                    None => Ok(l),
                    Some(op) => {
                        let op = match op.as_str() {
                            "<" => BinOp::Lt,
                            "<=" => BinOp::Le,
                            ">" => BinOp::Gt,
                            ">=" => BinOp::Ge,
                            "==" => BinOp::Eq,
                            _ => BinOp::Ne,
                        };
                        let r = self.expr(it.next().expect("grammar: operand"))?;
                        self.binary(op, l, r)
                    }
                }
            }
            Rule::sum_expr | Rule::prod_expr => {
                let mut it = inner(pair);
                let mut acc = self.expr(it.next().expect("grammar: operand"))?;
                while let Some(op) = it.next() {
                    let op = match op.as_str() {
                        "+" => BinOp::Add,
                        "-" => BinOp::Sub,
                        "*" => BinOp::Mul,
                        "//" => BinOp::IntDiv,
                        "%" => BinOp::Mod,
                        _ => BinOp::Div,
                    };
                    let r = self.expr(it.next().expect("grammar: operand"))?;
                    acc = self.binary(op, acc, r)?;
                }
                Ok(acc)
            }
            Rule::pow_expr => {
                // Right-associative: a ^ b ^ c = a ^ (b ^ c).
                let mut operands = Vec::new();
                for p in inner(pair) {
                    if p.as_rule() != Rule::pow_op {
                        operands.push(p);
                    }
                }
                let mut acc = self.expr(operands.pop().expect("grammar: operand"))?;
                while let Some(p) = operands.pop() {
                    let l = self.expr(p)?;
                    acc = self.binary(BinOp::Pow, l, acc)?;
                }
                Ok(acc)
            }
            Rule::number => {
                let v = self.number(pair.as_str(), &span)?;
                self.node(ExprKind::Number(v), span, 1)
            }
            Rule::ident => self.node(ExprKind::Name(pair.as_str().to_string()), span, 1),
            Rule::agent_atom => {
                let kind = match pair.into_inner().next().expect("grammar: agent").as_rule() {
                    Rule::kw_self => AgentRefKind::SelfAgent,
                    _ => AgentRefKind::Opponent,
                };
                self.node(ExprKind::Agent(kind), span, 1)
            }
            Rule::point_expr => {
                let g = self.point_group(pair);
                self.node(ExprKind::Point(g), span, 1)
            }
            Rule::call => {
                let mut it = inner(pair);
                let name = self.ident(it.next().expect("grammar: name"));
                let mut args = Vec::new();
                let mut depth = 1;
                for a in it {
                    let e = self.expr(a)?;
                    depth = depth.max(e.depth + 1);
                    args.push(e);
                }
                self.node(ExprKind::Call { name, args }, span, depth)
            }
            other => unreachable!("grammar: unexpected expression {other:?}"),
        }
    }
}
