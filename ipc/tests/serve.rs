//! The engine process end to end: lockstep against the in-process batch, refused input, separate
//! names, permissions, a killed engine. Every test runs under a watchdog (the engine child is
//! killed when the test ends, and a test that takes over its limit aborts the process).

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use piste_ipc::protocol::RequestKind;
use piste_ipc::{Client, ErrorCode, IpcError, Side};
use piste_sim::{
    Batch, BatchSpec, EnvInfo, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, MatchSpec, Outputs, Player,
};

const T: Duration = Duration::from_secs(20);

fn rules() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../rules/sports/foil.rules")
}

fn unique(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "t{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// Kills the engine when dropped; aborts the test process if the test outlives `limit`.
struct Engine {
    child: Child,
    _watchdog: std::sync::mpsc::Sender<()>,
}

impl Engine {
    /// This test binary run again as the engine process (see [`engine_process`]): the engine is a
    /// library here; its command is the Python package's `piste serve` / `piste-engine`.
    fn start(name: &str, n: usize, left: &str, right: &str) -> Engine {
        let child = Command::new(std::env::current_exe().expect("the test binary's path"))
            .args([
                "engine_process",
                "--exact",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(ENGINE_ENV, format!("{name} {n} {left} {right}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("the engine starts");
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        std::thread::spawn(move || {
            if let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
                rx.recv_timeout(Duration::from_secs(120))
            {
                eprintln!("watchdog: test ran over 120 s");
                std::process::abort();
            }
        });
        Engine {
            child,
            _watchdog: tx,
        }
    }
}

/// Tells [`engine_process`] to serve: "NAME N_ENVS LEFT RIGHT".
const ENGINE_ENV: &str = "PISTE_TEST_ENGINE";

/// The engine process of these tests, as `piste serve --threads 2 --seed 5 --attach-timeout 30`
/// runs it; a plain test run (no PISTE_TEST_ENGINE) passes at once.
#[test]
fn engine_process() {
    let Ok(spec) = std::env::var(ENGINE_ENV) else {
        return;
    };
    let f: Vec<&str> = spec.split(' ').collect();
    let args = server_args(f[0], f[1].parse().unwrap(), f[2], f[3]);
    let code = match piste_ipc::Server::new(args, Box::new(|s| eprintln!("{s}")))
        .and_then(|mut s| s.run())
    {
        Ok(stop) => stop.exit_code(),
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    };
    piste_ipc::names::remove_global_segment_if_unused(f[0]);
    std::process::exit(code);
}

fn server_args(name: &str, n_envs: usize, left: &str, right: &str) -> piste_ipc::ServerArgs {
    piste_ipc::ServerArgs {
        rules: rules(),
        n_envs,
        threads: 2,
        name: name.to_string(),
        seed: 5,
        players: [left.to_string(), right.to_string()],
        sets: Vec::new(),
        random_init: 0.0,
        max_episode_steps: None,
        attach_timeout: Duration::from_secs(30),
        on_learner_death: piste_ipc::OnLearnerDeath::Wait,
        record: None,
        rules_seed: None,
    }
}

/// A server that cannot be built says which input is wrong, as a value a caller can match: the
/// opponent's side with the engine's own error, the rules' diagnostics, the engine's error.
#[test]
fn setup_errors_keep_their_types_and_say_what_is_wrong() {
    let build = |a| piste_ipc::Server::new(a, Box::new(|_: &str| {})).unwrap_err();
    let err = build(server_args(&unique("opp"), 1, "learner", "grandmaster"));
    assert!(
        matches!(
            &err,
            IpcError::Opponent {
                side: "right",
                source: piste_sim::SimError::UnknownOpponent { .. }
            }
        ),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.starts_with("--right: unknown opponent `grandmaster`") && msg.contains("stationary"),
        "{msg}"
    );

    let mut a = server_args(&unique("set"), 1, "learner", "stationary");
    a.sets = vec!["no_such_param=1".into()];
    let err = build(a);
    assert!(
        matches!(&err, IpcError::Rules(piste_sim::LoadRulesError::Params(_))),
        "{err:?}"
    );
    assert!(err.to_string().contains("no_such_param"), "{err}");

    let mut a = server_args(&unique("init"), 1, "learner", "stationary");
    a.random_init = -1.0;
    let err = build(a);
    assert!(
        matches!(&err, IpcError::Sim(piste_sim::SimError::RandomInit { .. })),
        "{err:?}"
    );
    assert!(err.to_string().contains("random_init"), "{err}");
}

impl Drop for Engine {
    fn drop(&mut self) {
        unsafe { libc_kill(self.child.id() as i32, 15) };
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

unsafe extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

fn action(seed: u64, step: u64, env: usize, side: usize, j: usize) -> f64 {
    let x = (seed
        ^ (step * 0x9E37_79B9)
        ^ ((env as u64) << 20)
        ^ ((side as u64) << 40)
        ^ ((j as u64) << 48))
        .wrapping_mul(0x2545_F491_4F6C_DD1D);
    ((x >> 11) as f64 / (1u64 << 53) as f64) * 5.0 - 2.5 // some beyond the ±2 range: clamped
}

fn in_process_hashes(n: usize, steps: u64) -> Vec<u64> {
    let (rules, params) = piste_sim::load_rules(&rules(), &[]).unwrap();
    let spec = MatchSpec::new(rules, params, 0.0).unwrap();
    let mut b = Batch::new(
        BatchSpec::new(spec, [Player::External, Player::External])
            .n_envs(n)
            .auto_reset(true),
    )
    .unwrap();
    let t = b.n_terms();
    let (mut obs, mut fo) = (
        vec![0f32; n * 2 * FENCING_OBS_SIZE],
        vec![0f32; n * 2 * FENCING_OBS_SIZE],
    );
    let (mut r, mut terms) = (vec![0f32; n * 2], vec![0f32; n * 2 * t]);
    let (mut te, mut tr, mut info) = (vec![0u8; n], vec![0u8; n], vec![EnvInfo::default(); n]);
    b.reset(11, &mut obs).unwrap();
    let mut a = vec![0f64; n * 2 * FENCING_ACTION_SIZE];
    for s in 1..=steps {
        for e in 0..n {
            for side in 0..2 {
                for j in 0..FENCING_ACTION_SIZE {
                    a[e * 2 * FENCING_ACTION_SIZE + side * FENCING_ACTION_SIZE + j] =
                        action(11, s, e, side, j);
                }
            }
        }
        let mut out = Outputs {
            obs: &mut obs,
            rewards: &mut r,
            terminated: &mut te,
            truncated: &mut tr,
            final_obs: &mut fo,
            terms: &mut terms,
            info: &mut info,
        };
        b.step(&mut a, &mut out).unwrap();
    }
    b.state_hashes()
}

fn learner(name: String, side: Side, n: usize, steps: u64, slow: bool) -> Vec<u64> {
    let mut c = Client::connect(&name, side, T, 3).expect("connect");
    c.reset(Some(11), Some(T)).expect("reset");
    for s in 1..=steps {
        if slow {
            std::thread::sleep(Duration::from_millis(15));
        }
        let si = side.index();
        let req = c
            .send_step(|a| {
                for e in 0..n {
                    for j in 0..FENCING_ACTION_SIZE {
                        a[e * FENCING_ACTION_SIZE + j] = action(11, s, e, si, j);
                    }
                }
            })
            .unwrap();
        c.wait_step(req, Some(T)).expect("step");
        assert_eq!(c.step(), s);
    }
    c.state_hashes(Some(T)).unwrap()
}

#[test]
fn two_learners_in_lockstep_match_the_in_process_batch() {
    let name = unique("lockstep");
    let _e = Engine::start(&name, 3, "learner", "learner");
    let steps = 60;
    let (n1, n2) = (name.clone(), name.clone());
    let left = std::thread::spawn(move || learner(n1, Side::Left, 3, steps, false));
    let right = std::thread::spawn(move || learner(n2, Side::Right, 3, steps, true));
    let (l, r) = (left.join().unwrap(), right.join().unwrap());
    assert_eq!(l, r);
    assert_eq!(l, in_process_hashes(3, steps));
}

#[test]
fn malformed_requests_are_refused_and_step_nothing() {
    let name = unique("bad");
    let _e = Engine::start(&name, 2, "learner", "stationary");
    let mut c = Client::connect(&name, Side::Left, T, 3).unwrap();
    c.reset(Some(1), Some(T)).unwrap();
    // The sizes come from the served sport (fencing's), in the meta and in the layout built from it.
    let (m, l) = (c.meta(), c.layout());
    assert_eq!((m.obs_size, m.action_size), (60, 10));
    assert_eq!(
        (m.action_low.as_slice(), m.action_high.as_slice()),
        ([-2.0; 10].as_slice(), [2.0; 10].as_slice())
    );
    assert_eq!((l.obs_size, l.action_size, l.action_len()), (60, 10, 20));
    // 2 envs' observations, rounded up to the section alignment.
    assert_eq!(l.final_obs - l.obs, (2 * 60 * 4_usize).div_ceil(64) * 64);
    let before = c.state_hashes(Some(T)).unwrap();
    let refused =
        |c: &mut Client, mut h: piste_ipc::protocol::Request, payload: &[f64]| -> ErrorCode {
            h.request += 1000;
            let want = h.request;
            c.send_raw(h, payload).unwrap();
            match c.wait_reply(want, Some(T)) {
                Err(IpcError::Refused { code, .. }) => code,
                other => panic!(
                    "expected a refusal, got {:?}",
                    other.map(|s| s.user_header().kind)
                ),
            }
        };
    let good = vec![0.5; 2 * FENCING_ACTION_SIZE];
    let mut h = c.header(RequestKind::Step);
    h.step = 7; // the next step is 1
    assert_eq!(refused(&mut c, h, &good), ErrorCode::Sequence);
    let mut h = c.header(RequestKind::Step);
    h.step = 1;
    let mut nan = good.clone();
    nan[13] = f64::NAN;
    assert_eq!(refused(&mut c, h, &nan), ErrorCode::Action);
    let mut inf = good.clone();
    inf[0] = f64::INFINITY;
    assert_eq!(refused(&mut c, h, &inf), ErrorCode::Action);
    assert_eq!(
        refused(&mut c, h, &good[..FENCING_ACTION_SIZE]),
        ErrorCode::Malformed
    );
    let mut foreign = h;
    foreign.magic = 0xdead_beef;
    assert_eq!(refused(&mut c, foreign, &good), ErrorCode::Malformed);
    let mut odd = h;
    odd.kind = 99;
    assert_eq!(refused(&mut c, odd, &good), ErrorCode::Malformed);
    let mut stranger = h;
    stranger.value ^= 1; // not the attached learner's node
    assert_eq!(refused(&mut c, stranger, &good), ErrorCode::Config);
    assert_eq!(
        c.state_hashes(Some(T)).unwrap(),
        before,
        "nothing was stepped"
    );
    let req = c.send_step(|a| a.fill(0.5)).unwrap();
    c.wait_step(req, Some(T)).unwrap();
    assert_eq!(c.step(), 1);
    assert_ne!(c.state_hashes(Some(T)).unwrap(), before);
}

#[test]
fn engines_with_different_names_never_see_each_other_and_files_are_private() {
    let (a, b) = (unique("a"), unique("b"));
    let _ea = Engine::start(&a, 1, "learner", "stationary");
    let _eb = Engine::start(&b, 2, "learner", "lunge");
    let ca = Client::connect(&a, Side::Left, T, 3).unwrap();
    let cb = Client::connect(&b, Side::Left, T, 3).unwrap();
    assert_eq!((ca.meta().n_envs, cb.meta().n_envs), (1, 2));
    assert_eq!(cb.meta().players[1], "lunge");
    // A third name has no engine.
    let err =
        Client::connect(&unique("none"), Side::Left, Duration::from_millis(300), 3).unwrap_err();
    assert!(matches!(err, IpcError::NoEngine { .. }), "{err}");
    use std::os::unix::fs::PermissionsExt;
    let mut seen = 0;
    for dir in [
        "/dev/shm",
        "/tmp/iceoryx2",
        "/tmp/iceoryx2/services",
        "/tmp/iceoryx2/nodes",
    ] {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let f = e.file_name().to_string_lossy().into_owned();
            if f.starts_with(&format!("piste_{a}_")) || f.starts_with(&format!("piste_{b}_")) {
                let mode = e.metadata().unwrap().permissions().mode();
                assert_eq!(mode & 0o077, 0, "{dir}/{f} has mode {mode:o}");
                seen += 1;
            }
        }
    }
    assert!(seen > 4, "found {seen} files of the two engines");
}

#[test]
fn a_killed_engine_is_engine_gone_within_5_s() {
    let name = unique("gone");
    let mut e = Engine::start(&name, 1, "learner", "stationary");
    let mut c = Client::connect(&name, Side::Left, T, 3).unwrap();
    c.reset(None, Some(T)).unwrap();
    e.child.kill().unwrap(); // SIGKILL
    e.child.wait().unwrap();
    let start = Instant::now();
    let req = c.send_step(|a| a.fill(0.0)).unwrap();
    let err = c.wait_step(req, None).map(|_| ()).unwrap_err();
    assert!(matches!(err, IpcError::EngineGone { .. }), "{err}");
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "{:?}",
        start.elapsed()
    );
    drop(c);
    // A new engine of the same name starts with no manual cleanup and serves.
    let _e2 = Engine::start(&name, 1, "learner", "stationary");
    let mut c = Client::connect(&name, Side::Left, T, 3).unwrap();
    c.reset(Some(3), Some(T)).unwrap();
    let req = c.send_step(|a| a.fill(0.1)).unwrap();
    c.wait_step(req, Some(T)).unwrap();
}

#[test]
fn a_learner_waiting_on_its_lockstep_peer_is_told_when_the_peer_leaves() {
    let name = unique("peer");
    let _e = Engine::start(&name, 1, "learner", "learner");
    let (go, leave) = std::sync::mpsc::channel::<()>();
    let n2 = name.clone();
    let peer = std::thread::spawn(move || {
        let mut c = Client::connect(&n2, Side::Right, T, 3).expect("connect");
        c.reset(None, Some(T)).expect("reset");
        leave.recv().unwrap();
        // Dropping the client detaches it; a killed learner is tests/test_shm_lifetimes.py's case.
    });
    let mut c = Client::connect(&name, Side::Left, T, 3).unwrap();
    c.reset(None, Some(T)).unwrap();
    let req = c.send_step(|a| a.fill(0.0)).unwrap();
    go.send(()).unwrap();
    peer.join().unwrap();
    match c.wait_step(req, Some(T)) {
        Err(IpcError::Refused {
            code: ErrorCode::PeerGone,
            message,
        }) => {
            assert!(
                message.contains("the right learner") && message.contains("left"),
                "{message}"
            );
        }
        other => panic!(
            "expected PeerGone, got {:?}",
            other.map(|s| s.user_header().kind)
        ),
    }
    assert_eq!(c.step(), 0, "nothing was stepped");
}
