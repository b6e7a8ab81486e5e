//! Hard caps on hostile input. Each one has a test in tests/hostile.rs that an input just past it is
//! rejected with a diagnostic rather than a crash, a hang or an unbounded allocation.

/// Largest rule file read, in bytes. Real sports are a few kilobytes; a megabyte leaves room for
/// generated files while keeping parse time and memory small.
pub const MAX_FILE_BYTES: usize = 1 << 20;

/// Largest total of all files of one rule set (the file and its includes), in bytes.
pub const MAX_TOTAL_BYTES: usize = 4 << 20;

/// Largest model file a `model "PATH"` line may name, in bytes. The shipped sumo model is 8 kB;
/// the cap stops a rule file from making the checker read a huge file.
pub const MAX_MODEL_FILE_BYTES: usize = 4 << 20;

/// Most files one rule set may load through `include` (each file counts once).
pub const MAX_FILES: usize = 64;

/// Deepest chain of nested includes.
pub const MAX_INCLUDE_DEPTH: usize = 16;

/// Deepest nesting of brackets `(`, `[`, `{` in a file. The PEG parser recurses once per bracket; this
/// cap keeps it far from the stack's end on any thread.
pub const MAX_NESTING: usize = 64;

/// Deepest expression tree after folding operator chains and expanding `let`s; the evaluator and the
/// tree's destructor recurse over it.
pub const MAX_EXPR_DEPTH: usize = 200;

/// Most expression nodes of a whole rule set after expanding `let`s: stops a chain of `let`s that each
/// use the previous one twice from growing exponentially.
pub const MAX_EXPR_NODES: usize = 200_000;

/// Largest timer duration or extra-step count, in steps (about 579 days of simulated time at 0.05 s).
pub const MAX_STEPS: u32 = 1_000_000_000;

/// Longest scripted run of `piste rules run`, in steps.
pub const MAX_RUN_STEPS: u32 = 10_000_000;

/// Largest events file `piste rules run` reads, in bytes.
pub const MAX_EVENTS_FILE_BYTES: u64 = 64 << 20;

/// The most elements `prev` remembers of a list whose length only the engine knows (a fencer's
/// actions, 10 in the shipped models); elements past it read their current value.
pub const MAX_PREV_LIST: usize = 64;
