//! The engine's command-line subcommands, `piste simulate` and `piste replay verify`. They return
//! their text and exit code; the `piste` command prints them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use piste_rules::RuleSet;
use piste_rules::cli::CliOutput;

use crate::batch::{Batch, BatchSpec, Controller, EnvInfo, Outputs};
use crate::error::LoadRulesError;
use crate::hash::StateHasher;
use crate::layout::NJ;
use crate::r#match::{Match, MatchSpec};
use crate::observation::OBS_SIZE;
use crate::opponent;
use crate::replay::{self, Recorder, Replay, Verification};
use crate::tally::{Tally, classify};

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
    pub json: bool,
    pub random_init: f64,
    /// Per side (left, right): the player samples its controls from its policy's distribution
    /// (`opponent::resolve_mode`) instead of acting deterministically.
    pub sample: [bool; 2],
}

fn fail(message: impl std::fmt::Display, code: i32) -> CliOutput {
    // Rule-file diagnostics already begin with "error: "; one prefix is enough.
    let message = message.to_string();
    let body = message
        .strip_prefix("error: ")
        .unwrap_or(&message)
        .trim_end();
    CliOutput {
        stdout: String::new(),
        stderr: format!("error: {body}\n"),
        code,
    }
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
fn policy(name: &str, side: &str, sampled: bool) -> Result<(Controller, Option<String>), String> {
    opponent::resolve_mode(name, sampled)
        .map(|(p, why)| (Controller::Policy(p), why))
        .map_err(|e| format!("--{side}: {e}"))
}

/// Plays `episodes` seeded matches (match k seeded by (seed, k)) and prints the outcome table.
pub fn simulate(a: &SimulateArgs) -> CliOutput {
    match run_simulation(a) {
        Ok((report, warnings)) => CliOutput {
            stdout: report,
            stderr: warnings,
            code: 0,
        },
        Err(e) => fail(e, 1),
    }
}

fn run_simulation(a: &SimulateArgs) -> Result<(String, String), String> {
    if a.episodes == 0 {
        return Err("--episodes must be at least 1".into());
    }
    if a.episodes > crate::limits::MAX_EPISODES {
        return Err(format!(
            "--episodes {} is above the limit of {}",
            a.episodes,
            crate::limits::MAX_EPISODES
        ));
    }
    if a.record_count == Some(0) {
        return Err("--record-count must be at least 1".into());
    }
    if a.record_count.is_some() && a.record.is_none() {
        return Err("--record-count needs --record DIR".into());
    }
    // Match k is recorded when this says so; it depends on k only.
    let keep = |k: u64| a.record.is_some() && a.record_count.is_none_or(|n| k < n);
    let (rules, params) = load_rules(&a.rules, &a.sets).map_err(|e| e.to_string())?;
    let ((left, left_why), (right, right_why)) = (
        policy(&a.left, "left", a.sample[0])?,
        policy(&a.right, "right", a.sample[1])?,
    );
    let controllers = [left, right];
    // What each side does: "sampled", or "deterministic" (asked for, or the reason it cannot sample).
    let modes = [(a.sample[0], &left_why), (a.sample[1], &right_why)].map(|(asked, why)| {
        if asked && why.is_none() {
            "sampled"
        } else {
            "deterministic"
        }
    });
    let notes: Vec<String> = [left_why, right_why].into_iter().flatten().collect();
    let spec = MatchSpec::new(rules.clone(), params, a.random_init).map_err(|e| e.to_string())?;
    // Contacts the model never reports, with the rule file's lines (as `rules check` and every engine
    // build say them); the binding's own list covers a model the vocabulary does not describe.
    let contact = rules.contact_warnings();
    let warnings: String = if contact.warnings.is_empty() {
        spec.binding
            .warnings()
            .iter()
            .map(|w| format!("warning: {w}\n"))
            .collect()
    } else {
        contact.to_string()
    };
    let n_envs = a.n_envs.clamp(1, a.episodes as usize);
    let mut batch = Batch::new(BatchSpec {
        spec,
        n_envs,
        threads: a.threads,
        controllers,
        max_episode_steps: None,
        auto_reset: false,
    })
    .map_err(|e| e.to_string())?;
    if let Some(dir) = &a.record {
        std::fs::create_dir_all(dir).map_err(|e| format!("--record {}: {e}", dir.display()))?;
    }
    let n_terms = batch.n_terms();
    let (mut obs, mut final_obs) = (
        vec![0f32; n_envs * 2 * OBS_SIZE],
        vec![0f32; n_envs * 2 * OBS_SIZE],
    );
    let (mut rewards, mut terms) = (vec![0f32; n_envs * 2], vec![0f32; n_envs * 2 * n_terms]);
    let (mut terminated, mut truncated) = (vec![0u8; n_envs], vec![0u8; n_envs]);
    let mut info = vec![EnvInfo::default(); n_envs];
    let mut actions = vec![0f64; n_envs * 2 * NJ];
    // Env i plays matches i, i + n, i + 2n, ...; match k always starts from (seed, k, episode 0).
    let mut playing: Vec<Option<u64>> = (0..n_envs as u64).map(Some).collect();
    let mut next = n_envs as u64;
    let mut recorders: Vec<Option<Recorder>> = vec![None; n_envs];
    for (i, k) in playing.iter().enumerate() {
        let k = k.expect("every env starts a match");
        batch
            .reset_env(
                i,
                a.seed,
                k,
                0,
                &mut obs[i * 2 * OBS_SIZE..(i + 1) * 2 * OBS_SIZE],
            )
            .map_err(|e| e.to_string())?;
        if keep(k) {
            recorders[i] = Some(Recorder::start(
                batch.get(i).expect("env exists"),
                &a.rules.display().to_string(),
                50,
            ));
        }
    }
    let mut results: Vec<Option<(crate::tally::Category, u32, u64)>> =
        vec![None; a.episodes as usize];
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
        batch
            .step(&mut actions, &mut out)
            .map_err(|e| e.to_string())?;
        for i in 0..n_envs {
            let Some(k) = playing[i] else { continue };
            let m = batch.get(i).expect("env exists");
            if let Some(r) = &mut recorders[i] {
                r.record(m);
            }
            if terminated[i] == 0 {
                continue;
            }
            let category = classify(m.outcome());
            results[k as usize] = Some((category, m.step_count(), m.state_hash()));
            plays[k as usize] = m.play_hash();
            if let (Some(dir), Some(r)) = (&a.record, recorders[i].take()) {
                r.finish()
                    .save(&dir.join(format!("match_{k:06}.replay")))
                    .map_err(|e| e.to_string())?;
            }
            if next < a.episodes {
                playing[i] = Some(next);
                batch
                    .reset_env(
                        i,
                        a.seed,
                        next,
                        0,
                        &mut obs[i * 2 * OBS_SIZE..(i + 1) * 2 * OBS_SIZE],
                    )
                    .map_err(|e| e.to_string())?;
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
    let warnings = warnings
        + &notes
            .iter()
            .map(|n| format!("note: {n}\n"))
            .collect::<String>();
    if a.json {
        let mut v = tally.to_json();
        v["episodes"] = a.episodes.into();
        v["seed"] = a.seed.into();
        v["left"] = a.left.clone().into();
        v["right"] = a.right.clone().into();
        v["rules_hash"] = replay::hex(&rules.source_hash()).into();
        v["state_hash"] = format!("{state_hash:016x}").into();
        v["distinct_matches"] = distinct.into();
        v["final_state_hashes"] = finals.into();
        v["modes"] = serde_json::json!({ "left": modes[0], "right": modes[1] });
        v["mode_notes"] = notes.clone().into();
        if a.record.is_some() {
            // The recorded matches, in match order: which file, and how each ended (left's view).
            let recorded: Vec<serde_json::Value> = results
                .iter()
                .enumerate()
                .filter(|(k, _)| keep(*k as u64))
                .filter_map(|(k, r)| r.map(|(category, len, hash)| (k, category, len, hash)))
                .map(|(k, category, len, hash)| {
                    serde_json::json!({
                        "match": k,
                        "file": format!("match_{k:06}.replay"),
                        "category": category.name(),
                        "length": len,
                        "state_hash": format!("{hash:016x}"),
                    })
                })
                .collect();
            v["recorded"] = recorded.into();
        }
        return Ok((format!("{v}\n"), warnings));
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} episodes of {} (seed {}), {} (left) against {} (right), from left's view:",
        a.episodes,
        a.rules.display(),
        a.seed,
        a.left,
        a.right
    );
    s.push_str(&tally.table());
    let _ = writeln!(
        s,
        "distinct matches: {distinct} of {} episodes (distinct final state hashes)",
        a.episodes
    );
    let _ = writeln!(s, "modes: left {}, right {}", modes[0], modes[1]);
    Ok((s, warnings))
}

/// Re-simulates a replay and says "identical" or the first step that differs.
pub fn replay_verify(path: &Path, rules_override: Option<&Path>) -> CliOutput {
    match verify_file(path, rules_override) {
        Ok((Verification::Identical { steps }, _)) => CliOutput {
            stdout: format!("identical ({steps} steps re-simulated)\n"),
            stderr: String::new(),
            code: 0,
        },
        Ok((
            Verification::Differs {
                step,
                expected,
                got,
            },
            _,
        )) => CliOutput {
            stdout: format!(
                "differs at step {step}: recorded state hash {expected:016x}, re-simulated {got:016x}\n"
            ),
            stderr: String::new(),
            code: 1,
        },
        Err(e) => fail(e, 2),
    }
}

/// Loads a replay and its rules (checking the rule file's hash) and re-simulates it.
pub fn verify_file(
    path: &Path,
    rules_override: Option<&Path>,
) -> Result<(Verification, Replay), String> {
    let replay = Replay::load(path).map_err(|e| e.to_string())?;
    let m = match_for(&replay, rules_override, path)?;
    let mut m = m;
    let v = replay::verify(&replay, &mut m).map_err(|e| e.to_string())?;
    Ok((v, replay))
}

/// A match built from a replay's rules and parameters.
pub fn match_for(
    replay: &Replay,
    rules_override: Option<&Path>,
    path: &Path,
) -> Result<Match, String> {
    let h = &replay.header;
    let rules_path = rules_override
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(&h.rules_path));
    // A path the replay names (not the user) is only a claim: the replay's checksum has been checked,
    // but anyone can recompute it. Read only a `.rules` file there, and never quote its lines back.
    let recorded = rules_override.is_none();
    if recorded && rules_path.extension().is_none_or(|e| e != "rules") {
        return Err(format!(
            "{}: the replay names {} as its rule file, which is not a .rules file; pass the rule file it was recorded with (--rules)",
            path.display(),
            rules_path.display()
        ));
    }
    if recorded && !rules_path.is_file() {
        return Err(format!(
            "{}: the rule file the replay names, {}, is not there; pass the rule file it was recorded with (--rules)",
            path.display(),
            rules_path.display()
        ));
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
            format!(
                "{}: the rule file the replay names, {}, does not compile ({} diagnostic(s)); pass the rule file it was recorded with (--rules)",
                path.display(),
                rules_path.display(),
                d.errors.len()
            )
        } else {
            format!("the replay's rules {}: {d}", rules_path.display())
        }
    })?;
    let hash = replay::hex(&rules.source_hash());
    if hash != h.rules_hash {
        return Err(format!(
            "{}: recorded with rules of hash {}, but {} has hash {hash}; pass the rule file it was recorded with (--rules)",
            path.display(),
            h.rules_hash,
            rules_path.display()
        ));
    }
    let params = rules
        .resolve_params(&h.params)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let spec = MatchSpec::new(Arc::new(rules), params, h.random_init).map_err(|e| e.to_string())?;
    if replay::hex(&spec.model.hash) != h.model_hash {
        return Err(format!(
            "{}: recorded on another `{}` model (hash {}); this piste builds {}",
            path.display(),
            h.sport,
            h.model_hash,
            replay::hex(&spec.model.hash)
        ));
    }
    Ok(Match::new(spec))
}
