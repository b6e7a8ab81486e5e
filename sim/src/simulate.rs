//! Seeded matches between two players (what `piste simulate` runs) and a replay re-simulated (what
//! `piste replay verify` runs), as functions that return typed values: the `piste` command's CLI
//! layer (`bindings/src/cli.rs`) prints them as text or JSON.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use piste_rules::RuleSet;
use serde::Serialize;
use thiserror::Error;

use crate::batch::{Batch, BatchSpec, EnvInfo, Outputs, Player};
use crate::contest::{Drift, Match, MatchSpec};
use crate::error::{LoadRulesError, SimError};
use crate::hash::StateHasher;
use crate::opponent;
use crate::replay::{self, Recorder, Replay, Verification};
use crate::tally::{Category, Tally, classify};

/// `piste simulate`'s arguments.
#[derive(Debug, Clone)]
pub struct SimulateArgs {
    pub rules: PathBuf,
    pub seed: u64,
    pub episodes: u64,
    pub n_envs: usize,
    pub threads: usize,
    pub left: String,
    pub right: String,
    pub sets: Vec<String>,
    pub record: Option<PathBuf>,
    /// Only matches k < N are recorded (None: every match). Which matches are kept depends on k
    /// alone, never on `n_envs` or `threads`.
    pub record_count: Option<u64>,
    pub random_init: f64,
    /// Per side (left, right): the player samples its controls from its policy's distribution
    /// (`opponent::resolve_mode`) instead of acting deterministically.
    pub sample: [bool; 2],
    /// Accumulating start noise per env (off: `None`); matches then depend on the episodes each env
    /// played before, so they cannot be recorded as replays.
    pub drift: Option<Drift>,
    /// Cut every episode after this many steps: a cut match counts by its decided outcome if it was
    /// decided before the cut, else as a timeout (`None`: the rules end every episode).
    pub episode_cap: Option<u32>,
    /// The seed of the rule file's draws (`random()` in guards, rewards, timers), apart from `seed`,
    /// which keeps the start noise and sampled players (`None`: the rule file draws from `seed`).
    pub rules_seed: Option<u64>,
}

/// Why seeded matches could not be played.
#[derive(Debug, Error)]
pub enum SimulateError {
    #[error("--episodes must be at least 1")]
    NoEpisodes,
    #[error("--episodes {got} is above the limit of {limit}")]
    TooManyEpisodes { got: u64, limit: u64 },
    #[error("--record-count must be at least 1")]
    NoRecordCount,
    #[error("--record-count needs --record DIR")]
    RecordCountWithoutFolder,
    #[error(
        "matches with accumulating start noise cannot be recorded: a replay starts from its seed, not from the episodes before it"
    )]
    RecordWithDrift,
    /// The rule file or a `--set` override.
    #[error(transparent)]
    Rules(#[from] LoadRulesError),
    /// A side's player (`side`: "left" or "right") that cannot be played.
    #[error("--{side}: {source}")]
    Player {
        side: &'static str,
        #[source]
        source: SimError,
    },
    /// The folder for the replays could not be made.
    #[error("--record {}: {source}", dir.display())]
    RecordFolder {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The engine refused the match or the batch.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// The matches' results. Serialized, it is `piste simulate --json`'s object: the fields are in the
/// order of their keys (the documented output lists them sorted).
#[derive(Debug, Clone, Serialize)]
pub struct Simulation {
    /// Episodes per category (left's view), keyed by the category's name.
    pub counts: BTreeMap<&'static str, u64>,
    /// How many of the episodes ended in distinct states (deterministic players from a fixed start
    /// play one match again and again).
    pub distinct_matches: usize,
    pub episodes: u64,
    /// Each match's final state hash, less its seed and index (16 hex digits), in match order.
    pub final_state_hashes: Vec<String>,
    pub left: String,
    pub mean_length: f64,
    /// Why a side asked to sample plays deterministically.
    pub mode_notes: Vec<String>,
    pub modes: Modes,
    /// Each match's category (left's view), in match order, when the matches depend on their order
    /// (accumulating start noise); left out otherwise.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub outcomes: Vec<&'static str>,
    /// The names of the categories the rules' terminal states can give (left's view): the table's
    /// rows, with any other category that occurred.
    pub possible: Vec<&'static str>,
    /// The recorded matches, in match order (only when replays were recorded).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recorded: Option<Vec<RecordedMatch>>,
    pub right: String,
    /// The rule file's source hash (hex).
    pub rules_hash: String,
    pub seed: u64,
    /// The digest of every match's state hash, in match order (16 hex digits).
    pub state_hash: String,
    /// The rule file the matches were played under, as given.
    #[serde(skip)]
    pub rules: PathBuf,
    /// The outcome counts and lengths the table shows.
    #[serde(skip)]
    pub tally: Tally,
    /// The rule file's contact warnings (contacts the model never reports), with their lines.
    #[serde(skip)]
    pub rule_warnings: piste_rules::Diagnostics,
    /// The model binding's own warnings, for a model the vocabulary does not describe.
    #[serde(skip)]
    pub binding_warnings: Vec<String>,
}

/// What each side does: "sampled" or "deterministic".
#[derive(Debug, Clone, Serialize)]
pub struct Modes {
    pub left: &'static str,
    pub right: &'static str,
}

/// One recorded match: which file, and how it ended (left's view).
#[derive(Debug, Clone, Serialize)]
pub struct RecordedMatch {
    pub category: &'static str,
    pub file: String,
    pub length: u32,
    #[serde(rename = "match")]
    pub index: u64,
    pub state_hash: String,
}

/// Loads a rule file and applies `--set NAME=VALUE` overrides.
pub fn load_rules(
    path: &Path,
    sets: &[String],
) -> Result<(Arc<RuleSet>, piste_rules::Params), LoadRulesError> {
    let rules = RuleSet::from_file_in(path, crate::vocabulary())?;
    let mut overrides = Vec::new();
    for s in sets {
        overrides.push(
            piste_rules::parse_set(s).map_err(|source| LoadRulesError::Set {
                arg: s.clone(),
                source,
            })?,
        );
    }
    let params = rules
        .resolve_params(&overrides)
        .map_err(LoadRulesError::Params)?;
    Ok((Arc::new(rules), params))
}

/// A side's player, and why it plays deterministically though asked to sample (if it does).
fn policy(
    name: &str,
    side: &'static str,
    sampled: bool,
) -> Result<(Player, Option<String>), SimulateError> {
    opponent::resolve_mode(name, sampled)
        .map(|(p, why)| (Player::Policy(p), why))
        .map_err(|source| SimulateError::Player { side, source })
}

/// Plays `episodes` seeded matches (match k seeded by (seed, k)) and tallies their outcomes.
pub fn simulate(a: &SimulateArgs) -> Result<Simulation, SimulateError> {
    if a.episodes == 0 {
        return Err(SimulateError::NoEpisodes);
    }
    if a.episodes > crate::limits::MAX_EPISODES {
        return Err(SimulateError::TooManyEpisodes {
            got: a.episodes,
            limit: crate::limits::MAX_EPISODES,
        });
    }
    if a.record_count == Some(0) {
        return Err(SimulateError::NoRecordCount);
    }
    if a.record_count.is_some() && a.record.is_none() {
        return Err(SimulateError::RecordCountWithoutFolder);
    }
    if a.drift.is_some() && a.record.is_some() {
        return Err(SimulateError::RecordWithDrift);
    }
    // Match k is recorded when this says so; it depends on k only.
    let keep = |k: u64| a.record.is_some() && a.record_count.is_none_or(|n| k < n);
    let (rules, params) = load_rules(&a.rules, &a.sets)?;
    let ((left, left_why), (right, right_why)) = (
        policy(&a.left, "left", a.sample[0])?,
        policy(&a.right, "right", a.sample[1])?,
    );
    let players = [left, right];
    // What each side does: "sampled", or "deterministic" (asked for, or the reason it cannot sample).
    let modes = [(a.sample[0], &left_why), (a.sample[1], &right_why)].map(|(asked, why)| {
        if asked && why.is_none() {
            "sampled"
        } else {
            "deterministic"
        }
    });
    let notes: Vec<String> = [left_why, right_why].into_iter().flatten().collect();
    let mut builder = MatchSpec::builder(rules.clone(), params)
        .random_init(a.random_init)
        .drift(a.drift);
    if let Some(r) = a.rules_seed {
        builder = builder.rules_seed(r);
    }
    if let Some(cap) = a.episode_cap {
        builder = builder.step_cap(cap);
    }
    let spec = builder.build()?;
    let rule_warnings = rules.contact_warnings();
    let binding_warnings: Vec<String> = spec
        .binding()
        .warnings()
        .iter()
        .map(|w| w.to_string())
        .collect();
    let n_envs = a.n_envs.clamp(1, a.episodes as usize);
    let mut batch = Batch::new(
        BatchSpec::new(spec, players)
            .n_envs(n_envs)
            .threads(a.threads),
    )?;
    if let Some(dir) = &a.record {
        std::fs::create_dir_all(dir).map_err(|source| SimulateError::RecordFolder {
            dir: dir.clone(),
            source,
        })?;
    }
    let n_terms = batch.n_terms();
    let (no, na) = (batch.obs_size(), batch.action_size());
    let (mut obs, mut final_obs) = (vec![0f32; n_envs * 2 * no], vec![0f32; n_envs * 2 * no]);
    let (mut rewards, mut terms) = (vec![0f32; n_envs * 2], vec![0f32; n_envs * 2 * n_terms]);
    let (mut terminated, mut truncated) = (vec![0u8; n_envs], vec![0u8; n_envs]);
    let mut info = vec![EnvInfo::default(); n_envs];
    let mut actions = vec![0f64; n_envs * 2 * na];
    // Env i plays matches i, i + n, i + 2n, ...; match k always starts from (seed, k, episode 0).
    let mut playing: Vec<Option<u64>> = (0..n_envs as u64).map(Some).collect();
    let mut next = n_envs as u64;
    let mut recorders: Vec<Option<Recorder>> = vec![None; n_envs];
    for (i, k) in playing.iter().enumerate() {
        let k = k.expect("every env starts a match");
        batch.reset_env(i, a.seed, k, 0, &mut obs[i * 2 * no..(i + 1) * 2 * no])?;
        if keep(k) {
            recorders[i] = Some(Recorder::start(
                batch.get(i).expect("env exists"),
                &a.rules.display().to_string(),
                50,
            ));
        }
    }
    let mut results: Vec<Option<(Category, u32, u64)>> = vec![None; a.episodes as usize];
    let mut plays: Vec<u64> = vec![0; a.episodes as usize];
    while playing.iter().any(Option::is_some) {
        let mut out = Outputs {
            obs: &mut obs,
            rewards: &mut rewards,
            terminated: &mut terminated,
            truncated: &mut truncated,
            final_obs: &mut final_obs,
            terms: &mut terms,
            info: &mut info,
        };
        batch.step(&mut actions, &mut out)?;
        for i in 0..n_envs {
            let Some(k) = playing[i] else { continue };
            let m = batch.get(i).expect("env exists");
            if let Some(r) = &mut recorders[i] {
                r.record(m);
            }
            if terminated[i] == 0 {
                continue;
            }
            let o = m.outcome();
            let category = if a.episode_cap.is_some() && o.truncated() && o.verdict.decided {
                // Cut after its decisive step, before its extra steps ended: as decided.
                Category::of_ending(o.verdict.ending)
            } else {
                classify(o)
            };
            results[k as usize] = Some((category, m.step_count(), m.state_hash()));
            plays[k as usize] = m.play_hash();
            if let (Some(dir), Some(r)) = (&a.record, recorders[i].take()) {
                r.finish().save(&dir.join(format!("match_{k:06}.replay")))?;
            }
            if next < a.episodes {
                playing[i] = Some(next);
                batch.reset_env(i, a.seed, next, 0, &mut obs[i * 2 * no..(i + 1) * 2 * no])?;
                if keep(next) {
                    recorders[i] = Some(Recorder::start(
                        batch.get(i).expect("env exists"),
                        &a.rules.display().to_string(),
                        50,
                    ));
                }
                next += 1;
            } else {
                playing[i] = None;
            }
        }
    }
    let mut tally = Tally::default();
    let mut digest = StateHasher::default();
    for (category, len, hash) in results.iter().flatten() {
        tally.add(*category, *len);
        std::hash::Hasher::write_u64(&mut digest, *hash);
    }
    let state_hash = std::hash::Hasher::finish(&digest);
    // Matches that ended in the same state (the state hash less the match's seed and index) were the
    // same match: deterministic players from a fixed start replay one match again and again.
    let finals: Vec<String> = plays.iter().map(|h| format!("{h:016x}")).collect();
    let distinct = finals
        .iter()
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let recorded = a.record.is_some().then(|| {
        results
            .iter()
            .enumerate()
            .filter(|(k, _)| keep(*k as u64))
            .filter_map(|(k, r)| {
                r.map(|(category, length, hash)| RecordedMatch {
                    category: category.name(),
                    file: format!("match_{k:06}.replay"),
                    length,
                    index: k as u64,
                    state_hash: format!("{hash:016x}"),
                })
            })
            .collect()
    });
    Ok(Simulation {
        counts: Category::ALL
            .iter()
            .map(|&c| (c.name(), tally.count(c)))
            .collect(),
        distinct_matches: distinct,
        episodes: a.episodes,
        final_state_hashes: finals,
        left: a.left.clone(),
        mean_length: tally.mean_length(),
        mode_notes: notes,
        modes: Modes {
            left: modes[0],
            right: modes[1],
        },
        outcomes: if a.drift.is_some() {
            results
                .iter()
                .map(|r| r.map_or("none", |(c, _, _)| c.name()))
                .collect()
        } else {
            Vec::new()
        },
        recorded,
        right: a.right.clone(),
        rules_hash: replay::hex(&rules.source_hash()),
        seed: a.seed,
        state_hash: format!("{state_hash:016x}"),
        rules: a.rules.clone(),
        tally,
        possible: Category::of_endings(&rules.endings())
            .into_iter()
            .map(Category::name)
            .collect(),
        rule_warnings,
        binding_warnings,
    })
}

/// Why a replay cannot be re-simulated: its rule file or model is not the one it was recorded
/// with, or the file itself is bad. `replay` is the replay's path, `rules` the rule file's.
#[derive(Debug, Error)]
pub enum ReplayMatchError {
    #[error(
        "{}: the replay names {} as its rule file, which is not a .rules file; pass the rule file it was recorded with (--rules)",
        replay.display(), rules.display()
    )]
    NotARuleFile { replay: PathBuf, rules: PathBuf },
    #[error(
        "{}: the rule file the replay names, {}, is not there; pass the rule file it was recorded with (--rules)",
        replay.display(), rules.display()
    )]
    NoRuleFile { replay: PathBuf, rules: PathBuf },
    /// The rule file the replay names has `errors` errors (its lines are not quoted back: the
    /// replay, not the user, chose the path).
    #[error(
        "{}: the rule file the replay names, {}, does not compile ({errors} diagnostic(s)); pass the rule file it was recorded with (--rules)",
        replay.display(), rules.display()
    )]
    RecordedRulesInvalid {
        replay: PathBuf,
        rules: PathBuf,
        errors: usize,
    },
    /// The rule file the user passed does not compile.
    #[error("the replay's rules {}: {source}", rules.display())]
    Rules {
        rules: PathBuf,
        #[source]
        source: piste_rules::Diagnostics,
    },
    #[error(
        "{}: recorded with rules of hash {recorded}, but {} has hash {found}; pass the rule file it was recorded with (--rules)",
        replay.display(), rules.display()
    )]
    RulesHash {
        replay: PathBuf,
        rules: PathBuf,
        recorded: String,
        found: String,
    },
    /// The replay's parameters, refused by its rules.
    #[error("{}: {source}", replay.display())]
    Params {
        replay: PathBuf,
        #[source]
        source: piste_rules::RulesError,
    },
    #[error(
        "{}: recorded on another `{sport}` model (hash {recorded}); this piste builds {built}",
        replay.display()
    )]
    ModelHash {
        replay: PathBuf,
        sport: String,
        recorded: String,
        built: String,
    },
    /// The replay cannot be read, or the engine refused its match.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// Loads a replay and its rules (checking the rule file's hash) and re-simulates it.
pub fn verify_file(
    path: &Path,
    rules_override: Option<&Path>,
) -> Result<(Verification, Replay), ReplayMatchError> {
    let replay = Replay::load(path)?;
    let mut m = match_for(&replay, rules_override, path)?;
    let v = replay::verify(&replay, &mut m)?;
    Ok((v, replay))
}

/// A match built from a replay's rules and parameters.
pub fn match_for(
    replay: &Replay,
    rules_override: Option<&Path>,
    path: &Path,
) -> Result<Match, ReplayMatchError> {
    let h = &replay.header;
    let rules_path = rules_override
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(&h.rules_path));
    // A path the replay names (not the user) is only a claim: the replay's checksum has been checked,
    // but anyone can recompute it. Read only a `.rules` file there, and never quote its lines back.
    let recorded = rules_override.is_none();
    if recorded && rules_path.extension().is_none_or(|e| e != "rules") {
        return Err(ReplayMatchError::NotARuleFile {
            replay: path.to_path_buf(),
            rules: rules_path,
        });
    }
    if recorded && !rules_path.is_file() {
        return Err(ReplayMatchError::NoRuleFile {
            replay: path.to_path_buf(),
            rules: rules_path,
        });
    }
    // A shipped sport edited since the recording: re-simulate with the earlier version piste ships.
    let compiled = match RuleSet::from_file(&rules_path) {
        Ok(r) if replay::hex(&r.source_hash()) == h.rules_hash => Ok(r),
        first => replay::earlier_version(&rules_path, &h.rules_hash)
            .ok_or(())
            .or(first),
    };
    let rules = compiled.map_err(|d| {
        if recorded {
            ReplayMatchError::RecordedRulesInvalid {
                replay: path.to_path_buf(),
                rules: rules_path.clone(),
                errors: d.errors.len(),
            }
        } else {
            ReplayMatchError::Rules {
                rules: rules_path.clone(),
                source: d,
            }
        }
    })?;
    let hash = replay::hex(&rules.source_hash());
    if hash != h.rules_hash {
        return Err(ReplayMatchError::RulesHash {
            replay: path.to_path_buf(),
            rules: rules_path,
            recorded: h.rules_hash.clone(),
            found: hash,
        });
    }
    let params = rules
        .resolve_params(&h.params)
        .map_err(|source| ReplayMatchError::Params {
            replay: path.to_path_buf(),
            source,
        })?;
    let spec =
        MatchSpec::new(Arc::new(rules), params, h.random_init)?.with_rules_seed(h.rules_seed);
    if replay::hex(&spec.model().hash) != h.model_hash {
        return Err(ReplayMatchError::ModelHash {
            replay: path.to_path_buf(),
            sport: h.sport.clone(),
            recorded: h.model_hash.clone(),
            built: replay::hex(&spec.model().hash),
        });
    }
    Ok(Match::new(spec))
}
