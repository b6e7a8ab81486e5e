//! The engine's replies: a side's results written straight into a loaned sample, or a text reply
//! (an error, the description), and the wake-up that tells the learner.

use piste_sim::EnvInfo;

use super::Server;
use crate::error::{IceExt, IpcError};
use crate::protocol::{Reply, ReplyKind};

impl Server {
    /// Loans a reply sample, writes side `i`'s results into it and sends it.
    pub(super) fn send_results(
        &mut self,
        i: usize,
        kind: ReplyKind,
        request: u64,
        zero_flags: bool,
    ) -> Result<(), IpcError> {
        let l = self.layout;
        let e = &self.engine;
        let side = &self.sides[i];
        let a = side.agent.index();
        let sample = side
            .replies
            .loan_slice_uninit(l.size / 8)
            .ice("loaning a reply sample")?;
        let mut sample = sample.write_from_fn(|_| 0u64);
        {
            let h = sample.user_header_mut();
            *h = Reply::new(kind, request, e.step);
            h.len = l.size as u64;
            if kind == ReplyKind::Step {
                h.engine_ns = e.step_ns;
            }
        }
        let buf = sample.payload_mut();
        let (n, t) = (e.n, e.n_terms);
        // SAFETY: the payload is u64 elements (8-byte aligned) and every section offset is a multiple of 8, so each
        // typed view is aligned; the sections lie inside `l.size` bytes and do not overlap
        // (ResultLayout's test), and `buf` is borrowed mutably for the whole block.
        unsafe {
            let base = buf.as_mut_ptr().cast::<u8>();
            let f32s = |off: usize, len: usize| {
                std::slice::from_raw_parts_mut(base.add(off).cast::<f32>(), len)
            };
            let no = l.obs_size;
            let obs = f32s(l.obs, n * no);
            let final_obs = f32s(l.final_obs, n * no);
            for k in 0..n {
                let src = (k * 2 + a) * no;
                obs[k * no..(k + 1) * no].copy_from_slice(&e.obs[src..src + no]);
                if !zero_flags && (e.terminated[k] != 0 || e.truncated[k] != 0) {
                    final_obs[k * no..(k + 1) * no].copy_from_slice(&e.final_obs[src..src + no]);
                }
            }
            if !zero_flags {
                let rewards = f32s(l.rewards, n);
                let terms = f32s(l.terms, n * t);
                for k in 0..n {
                    rewards[k] = e.rewards[k * 2 + a];
                    let src = (k * 2 + a) * t;
                    terms[k * t..(k + 1) * t].copy_from_slice(&e.terms[src..src + t]);
                }
                std::ptr::copy_nonoverlapping(e.terminated.as_ptr(), base.add(l.terminated), n);
                std::ptr::copy_nonoverlapping(e.truncated.as_ptr(), base.add(l.truncated), n);
                std::ptr::copy_nonoverlapping(
                    e.info.as_ptr(),
                    base.add(l.info).cast::<EnvInfo>(),
                    n,
                );
            } else {
                // A reset's verdict: each env's current state, nothing decided.
                let infos = std::slice::from_raw_parts_mut(base.add(l.info).cast::<EnvInfo>(), n);
                for (k, info) in infos.iter_mut().enumerate() {
                    let m = e.batch.get(k).expect("env index below n_envs");
                    *info = EnvInfo {
                        cause: -1,
                        winner: -1,
                        decided_step: -1,
                        end_step: -1,
                        episode: m.episode(),
                        outcome: -1,
                        ..EnvInfo::default()
                    };
                }
            }
        }
        sample.send().ice("sending a reply")?;
        side.wake.notify().ice("waking a learner")?;
        Ok(())
    }

    pub(super) fn send_bytes(
        &self,
        i: usize,
        kind: ReplyKind,
        request: u64,
        bytes: &[u8],
    ) -> Result<(), IpcError> {
        let side = &self.sides[i];
        let words = bytes.len().div_ceil(8).max(1);
        let sample = side
            .replies
            .loan_slice_uninit(words)
            .ice("loaning a reply sample")?;
        let mut sample = sample.write_from_fn(|k| {
            let mut w = [0u8; 8];
            for (j, b) in w.iter_mut().enumerate() {
                *b = bytes.get(k * 8 + j).copied().unwrap_or(0);
            }
            u64::from_ne_bytes(w)
        });
        *sample.user_header_mut() = Reply::new(kind, request, self.engine.step);
        sample.user_header_mut().len = bytes.len() as u64;
        sample.send().ice("sending a reply")?;
        side.wake.notify().ice("waking a learner")?;
        Ok(())
    }

    pub(super) fn send_text(
        &self,
        i: usize,
        kind: ReplyKind,
        code: u32,
        request: u64,
        text: &str,
    ) -> Result<(), IpcError> {
        let side = &self.sides[i];
        let sample = side
            .replies
            .loan_slice_uninit(1)
            .ice("loaning a reply sample")?;
        let mut sample = sample.write_from_fn(|_| 0);
        let mut h = Reply::new(kind, request, self.engine.step);
        h.code = code;
        h.set_text(text);
        *sample.user_header_mut() = h;
        sample.send().ice("sending a reply")?;
        side.wake.notify().ice("waking a learner")?;
        Ok(())
    }
}
