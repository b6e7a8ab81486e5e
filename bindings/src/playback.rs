//! Replay playback for videos: a replay re-simulated with its hashes checked, handing Python every
//! frame's joint positions and scoring-box board.

use std::path::{Path, PathBuf};

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use piste_sim::{Board, Replay, Scoreboard, Verification, play_replay};

use crate::errors::{raise, to_py};

fn board_dict<'py>(py: Python<'py>, b: &Board) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("step", b.step)?;
    d.set_item("seconds", b.seconds)?;
    d.set_item("state", &b.state)?;
    d.set_item("score", b.score.to_vec())?;
    d.set_item("touch", b.touch.to_vec())?;
    d.set_item("foul", b.foul.to_vec())?;
    d.set_item("decided", b.decided)?;
    d.set_item("winner", b.winner.map(|a| a.index()))?;
    d.set_item("cause", b.cause.as_deref())?;
    d.set_item("done", b.done)?;
    Ok(d)
}

/// Re-simulates the replay at `path` (with its recorded rule file, or `rules`), checking every
/// stored state hash, and returns a dict: `header` (the replay's header as JSON text), `model_xml`,
/// `agents` (the rule file's names, left first; a board's `winner` indexes them), `steps` (the
/// replay's), `qpos` (frames x nq: the reset pose, then the pose after each step) and `boards` (one dict per
/// frame; only the first `max_frames` are kept, though the whole replay is re-simulated and
/// checked). A replay that does not re-simulate identically raises `ReplayError`.
#[pyfunction]
#[pyo3(signature = (path, rules=None, max_frames=None))]
fn replay_playback<'py>(
    py: Python<'py>,
    path: PathBuf,
    rules: Option<PathBuf>,
    max_frames: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let (header, xml, agents, nq, qpos, boards, steps) =
        py.detach(|| play(&path, rules.as_deref(), max_frames.unwrap_or(usize::MAX)))?;
    let d = PyDict::new(py);
    d.set_item("header", header)?;
    d.set_item("model_xml", xml)?;
    d.set_item("agents", agents.to_vec())?;
    let frames = boards.len();
    let arr =
        numpy::ndarray::Array2::from_shape_vec((frames, nq), qpos).expect("one qpos row per frame");
    d.set_item("qpos", PyArray2::from_owned_array(py, arr))?;
    let list: Vec<Bound<'py, PyDict>> = boards
        .iter()
        .map(|b| board_dict(py, b))
        .collect::<PyResult<_>>()?;
    d.set_item("boards", list)?;
    d.set_item("steps", steps)?;
    Ok(d)
}

type Played = (
    String,
    String,
    [String; 2],
    usize,
    Vec<f64>,
    Vec<Board>,
    usize,
);

fn play(path: &Path, rules: Option<&Path>, max_frames: usize) -> PyResult<Played> {
    let replay = Replay::load(path).map_err(to_py)?;
    let mut m = piste_sim::match_for(&replay, rules, path)
        .map_err(|e| raise("ReplayError", e.to_string()))?;
    let nq = m.arena().data().qpos().len();
    let frames = (replay.steps() + 1).min(max_frames);
    let mut qpos = Vec::with_capacity(frames * nq);
    let mut boards = Vec::with_capacity(frames);
    let mut board = Scoreboard::default();
    let verdict = play_replay(&replay, &mut m, |m| {
        if boards.len() < frames {
            qpos.extend_from_slice(m.arena().data().qpos());
            boards.push(board.read(m));
        }
    })
    .map_err(|e| raise("ReplayError", format!("{}: {e}", path.display())))?;
    if let Verification::Differs {
        step,
        expected,
        got,
    } = verdict
    {
        return Err(raise(
            "ReplayError",
            format!(
                "{}: does not re-simulate identically: at step {step} the recorded state hash is {expected:016x}, \
                 the re-simulated one {got:016x} (recorded by another build of piste, or with other rules)",
                path.display()
            ),
        ));
    }
    let header = serde_json::to_string(&replay.header).expect("a replay header always serializes");
    let agents = m.spec().rules().agent_names().map(str::to_string);
    Ok((
        header,
        m.spec().model().xml.clone(),
        agents,
        nq,
        qpos,
        boards,
        replay.steps(),
    ))
}

/// The header of the replay at `path`, as JSON text (the file is read and checked whole).
#[pyfunction]
fn replay_header(py: Python<'_>, path: PathBuf) -> PyResult<String> {
    let replay = py.detach(|| Replay::load(&path)).map_err(to_py)?;
    Ok(serde_json::to_string(&replay.header).expect("a replay header always serializes"))
}

/// The earlier version piste ships of the sport at `path` whose hash is `rules_hash`
/// (`history/<version>/` beside it), as replays find theirs; None when no version matches.
#[pyfunction]
fn earlier_rules(path: PathBuf, rules_hash: &str) -> Option<String> {
    piste_sim::earlier_version_file(&path, rules_hash).map(|p| p.to_string_lossy().into_owned())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(earlier_rules, m)?)?;
    m.add_function(wrap_pyfunction!(replay_playback, m)?)?;
    m.add_function(wrap_pyfunction!(replay_header, m)?)?;
    Ok(())
}
