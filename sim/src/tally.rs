//! Outcomes counted from the left fencer's view: the table `piste simulate` prints (and, later,
//! evaluations). Outcomes are classified from the referee's verdict, never from reward signs.

use piste_rules::{Agent, Ending, Fouler};

use crate::contest::Outcome;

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

/// The category of a finished episode, from the ending its terminal state declares (see
/// `piste_rules::Ending`), seen from the left fencer. The engine's step cap counts as a timeout, a
/// physics divergence as `physics_fault`.
pub fn classify(o: &Outcome) -> Category {
    if o.truncated() {
        return Category::Timeout;
    }
    if o.fault.is_some() {
        return Category::Fault;
    }
    Category::of_ending(o.verdict.ending)
}

impl Category {
    /// An ending seen from the left fencer (an undecided match, `None`, counts as a timeout).
    pub fn of_ending(e: Option<Ending>) -> Category {
        match e {
            Some(Ending::Win(Agent::Left)) => Category::Win,
            Some(Ending::Win(Agent::Right)) => Category::Lose,
            Some(Ending::Draw) => Category::Draw,
            Some(Ending::Foul(Fouler::One(Agent::Left))) => Category::FoulByLeft,
            Some(Ending::Foul(Fouler::One(Agent::Right))) => Category::FoulByRight,
            Some(Ending::Foul(Fouler::Both)) => Category::FoulByBoth,
            Some(Ending::Timeout) | None => Category::Timeout,
        }
    }

    /// The categories that `endings` (a rule set's, `RuleSet::endings`) give from the left's view, in
    /// `ALL`'s order.
    pub fn of_endings(endings: &[Ending]) -> Vec<Category> {
        let given: Vec<Category> = endings
            .iter()
            .map(|e| Category::of_ending(Some(*e)))
            .collect();
        Category::ALL
            .into_iter()
            .filter(|c| given.contains(c))
            .collect()
    }

    /// The names of `ALL` from one fencer's view rather than the left's: what Python's `info["outcome"]`
    /// holds (a foul by that fencer is `foul_by_self`).
    pub const SIDE_NAMES: [&'static str; 8] = [
        "win",
        "lose",
        "draw",
        "foul_by_self",
        "foul_by_opponent",
        "foul_by_both",
        "timeout",
        "physics_fault",
    ];

    /// The category with the fencers swapped: the right fencer's view of a left-view category.
    pub fn swapped(self) -> Category {
        match self {
            Category::Win => Category::Lose,
            Category::Lose => Category::Win,
            Category::FoulByLeft => Category::FoulByRight,
            Category::FoulByRight => Category::FoulByLeft,
            c => c,
        }
    }

    /// The category of an `EnvInfo::outcome` code (`None` for -1, undecided).
    pub fn from_code(code: i32) -> Option<Category> {
        usize::try_from(code)
            .ok()
            .and_then(|i| Category::ALL.get(i).copied())
    }

    /// This (left-view) category's name from `side`'s view, one of `SIDE_NAMES`.
    pub fn side_name(self, side: Agent) -> &'static str {
        let c = if side == Agent::Left {
            self
        } else {
            self.swapped()
        };
        Category::SIDE_NAMES[c.code() as usize]
    }

    /// This category's index in `ALL`: the code `EnvInfo::outcome` carries to Python.
    pub fn code(self) -> i32 {
        Category::ALL
            .iter()
            .position(|x| *x == self)
            .expect("listed") as i32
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

    pub fn to_json(&self) -> serde_json::Value {
        let mut counts = serde_json::Map::new();
        for c in Category::ALL {
            counts.insert(c.name().to_string(), self.count(c).into());
        }
        serde_json::json!({ "counts": counts, "mean_length": self.mean_length() })
    }
}
