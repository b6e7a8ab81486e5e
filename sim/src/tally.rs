//! Outcomes counted from the left fencer's view: the table `piste simulate` prints (and, later,
//! evaluations). Outcomes are classified from the referee's verdict, never from reward signs.

use piste_rules::{Agent, RuleSet};

use crate::r#match::Outcome;

/// How one episode ended, from left's view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Category {
    Win,
    Lose,
    Draw,
    FoulByLeft,
    FoulByRight,
    FoulByBoth,
    Timeout,
    /// The physics diverged; the episode ended outside the rules.
    Fault,
}

impl Category {
    pub const ALL: [Category; 8] = [
        Category::Win,
        Category::Lose,
        Category::Draw,
        Category::FoulByLeft,
        Category::FoulByRight,
        Category::FoulByBoth,
        Category::Timeout,
        Category::Fault,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Category::Win => "win",
            Category::Lose => "lose",
            Category::Draw => "draw",
            Category::FoulByLeft => "foul_by_left",
            Category::FoulByRight => "foul_by_right",
            Category::FoulByBoth => "foul_by_both",
            Category::Timeout => "timeout",
            Category::Fault => "physics_fault",
        }
    }
}

/// The category of a finished episode. A winner decides it; with none, the cause does: a cause
/// named like `foul` is a foul by the fencer the terminal state belongs to (by both when it belongs
/// to neither), `timeout` is a timeout, anything else is a draw.
pub fn classify(rules: &RuleSet, o: &Outcome) -> Category {
    if o.truncated() {
        return Category::Timeout;
    }
    if o.fault.is_some() {
        return Category::Fault;
    }
    let v = &o.verdict;
    match v.winner {
        Some(Agent::Left) => return Category::Win,
        Some(Agent::Right) => return Category::Lose,
        None => {}
    }
    let cause = v.cause.map(|c| rules.cause_name(c)).unwrap_or("");
    if cause.contains("timeout") || cause.contains("time_limit") {
        Category::Timeout
    } else if cause.contains("foul") {
        match rules.state_owner(v.state) {
            Some(Agent::Left) => Category::FoulByLeft,
            Some(Agent::Right) => Category::FoulByRight,
            None => Category::FoulByBoth,
        }
    } else {
        Category::Draw
    }
}

/// Counts of each category and the episodes' lengths.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    pub counts: [u64; 8],
    pub total_steps: u64,
}

impl Tally {
    pub fn add(&mut self, c: Category, steps: u32) {
        self.counts[Category::ALL.iter().position(|x| *x == c).expect("listed")] += 1;
        self.total_steps += u64::from(steps);
    }

    pub fn episodes(&self) -> u64 {
        self.counts.iter().sum()
    }

    pub fn count(&self, c: Category) -> u64 {
        self.counts[Category::ALL.iter().position(|x| *x == c).expect("listed")]
    }

    pub fn mean_length(&self) -> f64 {
        self.total_steps as f64 / self.episodes().max(1) as f64
    }

    /// The table, one row per category with count and share, then the mean episode length.
    pub fn table(&self) -> String {
        let n = self.episodes().max(1) as f64;
        let mut s = format!("{:<15} {:>8} {:>8}\n", "outcome", "count", "share");
        for c in Category::ALL {
            if c == Category::Fault && self.count(c) == 0 {
                continue;
            }
            s.push_str(&format!("{:<15} {:>8} {:>7.1}%\n", c.name(), self.count(c), 100.0 * self.count(c) as f64 / n));
        }
        s.push_str(&format!("{:<15} {:>8.1} steps\n", "mean length", self.mean_length()));
        s
    }

    pub fn to_json(&self) -> serde_json::Value {
        let mut counts = serde_json::Map::new();
        for c in Category::ALL {
            counts.insert(c.name().to_string(), self.count(c).into());
        }
        serde_json::json!({ "counts": counts, "mean_length": self.mean_length() })
    }
}
