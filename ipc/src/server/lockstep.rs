//! Lockstep: a step or reset runs once every learner side has asked for it, with the same seed or
//! for the same step; otherwise each learner is refused and nothing runs.

use std::time::Instant;

use piste_sim::{EnvInfo, Outputs};

use super::{Pending, Server, pending_request};
use crate::error::IpcError;
use crate::protocol::{ErrorCode, ReplyKind};

impl Server {
    /// Runs the step or reset every learner side asked for, once all have asked.
    pub(super) fn advance(&mut self) -> Result<(), IpcError> {
        let learners: Vec<usize> = (0..2).filter(|&i| self.sides[i].learner_role).collect();
        if learners
            .iter()
            .any(|&i| self.sides[i].pending.is_none() || self.sides[i].learner.is_none())
        {
            return Ok(());
        }
        let steps = learners
            .iter()
            .filter(|&&i| matches!(self.sides[i].pending, Some(Pending::Step { .. })))
            .count();
        if steps == learners.len() {
            let e = &mut self.engine;
            let mut out = Outputs {
                obs: &mut e.obs,
                rewards: &mut e.rewards,
                terminated: &mut e.terminated,
                truncated: &mut e.truncated,
                final_obs: &mut e.final_obs,
                terms: &mut e.terms,
                info: &mut e.info,
            };
            let t0 = Instant::now();
            let stepped = e.batch.step(&mut e.actions, &mut out);
            e.step_ns = u32::try_from(t0.elapsed().as_nanos()).unwrap_or(u32::MAX);
            if let Err(err) = stepped {
                // Every row was checked on arrival; an error here steps nothing all the same.
                let msg = err.to_string();
                for &i in &learners {
                    let request = pending_request(&self.sides[i].pending);
                    self.sides[i].pending = None;
                    self.send_text(i, ReplyKind::Error, ErrorCode::Action as u32, request, &msg)?;
                }
                return Ok(());
            }
            e.step += 1;
            e.started = true;
            self.arm_recordings();
            for &i in &learners {
                let request = pending_request(&self.sides[i].pending);
                self.sides[i].pending = None;
                self.send_results(i, ReplyKind::Step, request, false)?;
            }
        } else if steps == 0 {
            let seeds: Vec<u64> = learners
                .iter()
                .filter_map(|&i| {
                    if let Some(Pending::Reset { seed, .. }) = self.sides[i].pending {
                        seed
                    } else {
                        None
                    }
                })
                .collect();
            if seeds.windows(2).any(|w| w[0] != w[1]) {
                return self.refuse_all(
                    &learners,
                    &format!(
                        "the learners asked for resets with different seeds ({} and {})",
                        seeds[0], seeds[1]
                    ),
                );
            }
            self.reset(seeds.first().copied())?;
            self.arm_recordings();
            for &i in &learners {
                let request = pending_request(&self.sides[i].pending);
                self.sides[i].pending = None;
                self.send_results(i, ReplyKind::Reset, request, true)?;
            }
        } else {
            let msg = format!(
                "lockstep broken: one learner asked for a reset while the other sent actions for step {}; both must reset together",
                self.engine.step + 1
            );
            return self.refuse_all(&learners, &msg);
        }
        Ok(())
    }

    pub(super) fn refuse_all(&mut self, learners: &[usize], msg: &str) -> Result<(), IpcError> {
        self.say(&format!("refused: {msg}"));
        for &i in learners {
            let request = pending_request(&self.sides[i].pending);
            self.sides[i].pending = None;
            self.send_text(
                i,
                ReplyKind::Error,
                ErrorCode::Lockstep as u32,
                request,
                msg,
            )?;
        }
        Ok(())
    }

    /// With a seed, env i starts episode 0 of (seed, i); without, each env starts its next episode
    /// (as the in-process engine does).
    pub(super) fn reset(&mut self, seed: Option<u64>) -> Result<(), piste_sim::SimError> {
        let e = &mut self.engine;
        match seed {
            Some(seed) => e.batch.reset(seed, &mut e.obs)?,
            None => {
                let no = e.batch.obs_size();
                for (k, obs) in e.obs.chunks_mut(2 * no).enumerate() {
                    let m = e.batch.get(k).expect("env index below n_envs");
                    let episode = if m.step_count() == 0 {
                        m.episode()
                    } else {
                        m.episode() + 1
                    };
                    let (s, index) = (m.seed(), m.env_index());
                    e.batch.reset_env(k, s, index, episode, obs)?;
                }
            }
        }
        e.rewards.fill(0.0);
        e.terminated.fill(0);
        e.truncated.fill(0);
        e.terms.fill(0.0);
        e.info.fill(EnvInfo::default());
        e.started = true;
        Ok(())
    }
}
