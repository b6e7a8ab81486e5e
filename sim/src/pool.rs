//! The threads a batch steps on. The thread that builds a batch of `threads > 1` is one of its
//! workers: a step starts on the caller at once and the caller takes back any share no other worker
//! has picked up yet, so a step never waits for a sleeping worker to be woken (on a busy machine that
//! wait can be longer than the step). Such a pool stays with its thread for the thread's life (rayon
//! cannot release a thread from a pool), so batches built on one thread with one thread count share
//! it. A batch stepped from another thread than the one that built it steps on a pool of its own.

use std::cell::RefCell;
use std::sync::Arc;
use std::thread::ThreadId;

use rayon::{ThreadPool, ThreadPoolBuilder};

use crate::error::SimError;

thread_local! {
    /// This thread's pools by process and thread count, each with this thread as its worker 0. The
    /// process id keeps a forked child (which has none of the parent's workers) off the parent's pools.
    static JOINED: RefCell<Vec<(u32, usize, Arc<ThreadPool>)>> = const { RefCell::new(Vec::new()) };
}

pub(crate) struct Pool {
    threads: usize,
    /// The pool `builder` takes part in.
    joined: Option<(ThreadId, Arc<ThreadPool>)>,
    /// A plain pool of `threads` workers, for steps from any other thread (built when first needed).
    plain: Option<ThreadPool>,
}

fn plain(threads: usize) -> Result<ThreadPool, SimError> {
    ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|source| SimError::ThreadPool { threads, source })
}

impl Pool {
    pub(crate) fn new(threads: usize) -> Result<Pool, SimError> {
        let joined = JOINED.with(|j| {
            let mut j = j.borrow_mut();
            let pid = std::process::id();
            if let Some((_, _, p)) = j.iter().find(|(id, t, _)| *id == pid && *t == threads) {
                return Some(p.clone());
            }
            // Fails when this thread already works in a pool (of another thread count, of the parent
            // process, or as a rayon worker): then this batch uses a plain pool.
            let p = ThreadPoolBuilder::new()
                .num_threads(threads)
                .use_current_thread()
                .build()
                .ok()
                .map(Arc::new)?;
            j.push((pid, threads, p.clone()));
            Some(p)
        });
        let me = std::thread::current().id();
        Ok(match joined {
            Some(p) => Pool {
                threads,
                joined: Some((me, p)),
                plain: None,
            },
            None => Pool {
                threads,
                joined: None,
                plain: Some(plain(threads)?),
            },
        })
    }

    /// The pool for a step from the current thread.
    pub(crate) fn get(&mut self) -> Result<&ThreadPool, SimError> {
        let me = std::thread::current().id();
        if matches!(&self.joined, Some((owner, _)) if *owner == me) {
            return Ok(&self.joined.as_ref().expect("matched above").1);
        }
        if self.plain.is_none() {
            self.plain = Some(plain(self.threads)?);
        }
        Ok(self.plain.as_ref().expect("built above"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joins(p: &Pool) -> bool {
        p.joined.is_some() && p.plain.is_none()
    }

    #[test]
    fn the_building_thread_joins_one_pool_per_thread_count() {
        std::thread::spawn(|| {
            let (a, b) = (Pool::new(2).unwrap(), Pool::new(2).unwrap());
            assert!(joins(&a) && joins(&b));
            assert!(
                Arc::ptr_eq(&a.joined.unwrap().1, &b.joined.unwrap().1),
                "shared"
            );
            // This thread works in the pool of 2 now: a pool of 3 cannot take it in.
            let c = Pool::new(3).unwrap();
            assert!(!joins(&c) && c.plain.as_ref().unwrap().current_num_threads() == 3);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn another_thread_steps_on_a_plain_pool() {
        let mut p = std::thread::spawn(|| Pool::new(2).unwrap()).join().unwrap();
        assert!(joins(&p));
        let n = p.get().unwrap().current_num_threads();
        assert_eq!(n, 2);
        assert!(p.plain.is_some(), "a plain pool for this thread");
    }
}
