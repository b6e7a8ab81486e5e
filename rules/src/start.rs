//! What a rule file says about an episode's start beyond the model's own pose: a turn of the whole
//! start about the vertical axis through the centre, and the kind of the start noise on velocities.
//! The engine draws both, once per episode, from its start-noise stream; a file that declares
//! neither draws nothing more, so its digests stay what they were.

/// The distribution of the engine's start noise of half-width or deviation `random_init` r.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NoiseKind {
    /// U(-r, r), the default.
    #[default]
    Uniform,
    /// N(0, r): r is the standard deviation.
    Normal,
}

/// A rule file's start declarations (docs/rules.md, "The start").
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StartDecl {
    /// `start turn uniform(lo, hi)`: the start is turned by an angle in degrees drawn from U(lo, hi).
    pub turn_degrees: Option<[Bound; 2]>,
    /// `start velocity noise normal|uniform`: the noise on joint velocities (positions always take
    /// U(-r, r)).
    pub velocity_noise: NoiseKind,
}

/// A bound of the turn's range: degrees, or the value of a parameter (by name), read when a match is
/// built from the parameters with their overrides.
#[derive(Debug, Clone, PartialEq)]
pub enum Bound {
    Degrees(f64),
    Param(String),
}

impl Bound {
    /// The bound's degrees under `params` (a parameter the rules declare is always there).
    pub fn degrees(&self, params: &crate::Params) -> f64 {
        match self {
            Bound::Degrees(d) => *d,
            Bound::Param(name) => params.get(name).unwrap_or(f64::NAN),
        }
    }
}

/// Why a turn range is refused: reversed, not finite, or wider than `MAX_TURN_RANGE`.
pub fn turn_range_problem(lo: f64, hi: f64) -> Option<String> {
    (!(lo.is_finite() && hi.is_finite() && lo <= hi && hi - lo <= MAX_TURN_RANGE)).then(|| {
        format!(
            "the start's turn is drawn from U({lo}, {hi}) degrees: the first bound must be at most the second, at most {MAX_TURN_RANGE} apart"
        )
    })
}

/// The widest turn range a file may declare, in degrees: one full turn.
pub const MAX_TURN_RANGE: f64 = 360.0;
