//! `piste-engine`: a batch of matches served to learners through shared memory (started by
//! `piste serve`). Exit status: 0 after SIGINT/SIGTERM, 1 on a setup error, 3 when no learner
//! attached in time, 4 when a learner died and `--on-learner-death exit` was given.

use std::io::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Parser, ValueEnum};
use piste_ipc::{OnLearnerDeath, Server, ServerArgs};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Death {
    Wait,
    Exit,
}

/// Serve a batch of piste matches to learners through iceoryx2 shared memory.
#[derive(Debug, Parser)]
#[command(name = "piste-engine", version)]
struct Args {
    /// The rule file.
    #[arg(long)]
    rules: PathBuf,
    #[arg(long, default_value_t = 1)]
    n_envs: usize,
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// The service name learners connect to (1-64 ASCII letters, digits, '-', '_').
    #[arg(long)]
    name: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// `learner`, a built-in opponent or an actor file.
    #[arg(long, default_value = "learner")]
    left: String,
    #[arg(long, default_value = "stationary")]
    right: String,
    /// A rule parameter override, NAME=VALUE (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Start noise U(-r, r) on joint states.
    #[arg(long, default_value_t = 0.0)]
    random_init: f64,
    /// Truncate episodes after this many steps (a limit from outside the rules).
    #[arg(long)]
    max_episode_steps: Option<u32>,
    /// Seconds to wait for each learner side's first learner.
    #[arg(long, default_value_t = 60.0)]
    attach_timeout: f64,
    /// What to do when a learner dies: wait for a new one, or exit with status 4.
    #[arg(long, value_enum, default_value = "wait")]
    on_learner_death: Death,
    /// Record replays of the first episodes into this folder (env{i}_{k}.replay).
    #[arg(long)]
    record: Option<PathBuf>,
    /// How many episodes to record with --record.
    #[arg(long, default_value_t = 1, requires = "record")]
    record_count: usize,
}

fn main() {
    let a = Args::parse();
    if !(a.attach_timeout.is_finite() && a.attach_timeout >= 0.0) {
        eprintln!("error: --attach-timeout must be a finite number of seconds >= 0");
        std::process::exit(1);
    }
    if !(a.random_init.is_finite() && a.random_init >= 0.0) {
        eprintln!("error: --random-init must be a finite number >= 0");
        std::process::exit(1);
    }
    let args = ServerArgs {
        rules: a.rules,
        n_envs: a.n_envs,
        threads: a.threads,
        name: a.name,
        seed: a.seed,
        players: [a.left, a.right],
        sets: a.sets,
        random_init: a.random_init,
        max_episode_steps: a.max_episode_steps,
        attach_timeout: Duration::from_secs_f64(a.attach_timeout),
        on_learner_death: match a.on_learner_death {
            Death::Wait => OnLearnerDeath::Wait,
            Death::Exit => OnLearnerDeath::Exit,
        },
        record: a.record.map(|dir| (dir, a.record_count)),
    };
    let log = Box::new(|s: &str| {
        let mut e = std::io::stderr().lock();
        let _ = writeln!(e, "{s}");
    });
    let name = args.name.clone();
    let code = match Server::new(args, log).and_then(|mut s| s.run()) {
        Ok(stop) => stop.exit_code(),
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    };
    // The server and its node are dropped by now; iceoryx2 has removed their files.
    piste_ipc::names::remove_global_segment_if_unused(&name);
    std::process::exit(code);
}
