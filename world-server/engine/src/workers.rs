//! The threads a run spreads its per-robot work over (`run --threads N`). Work is split by
//! robot into fixed chunks and every result is written to its robot's own slot, so a run
//! gives the same trajectory with any number of threads.

use std::sync::Arc;

/// Robots per chunk of parallel work; runs with fewer than two chunks' worth stay on the
/// calling thread (a hand-off to the pool would cost more than it saves, and process runs
/// of a few hundred agents leave the cores to the agents).
pub const CHUNK: usize = 512;

/// One thread (no pool), or a pool of `threads` shared by every stage of a run.
#[derive(Clone)]
pub struct Workers {
    pool: Option<Arc<rayon::ThreadPool>>,
    chunk: usize,
}

impl Default for Workers {
    fn default() -> Self {
        Self {
            pool: None,
            chunk: CHUNK,
        }
    }
}

impl std::fmt::Debug for Workers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Workers({})", self.threads())
    }
}

impl Workers {
    /// Everything on the calling thread.
    pub fn serial() -> Self {
        Self::default()
    }

    /// `threads` worker threads (1: none, the calling thread does it all).
    pub fn new(threads: usize) -> Result<Self, String> {
        if threads <= 1 {
            return Ok(Self::serial());
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("rdv-worker-{i}"))
            .build()
            .map_err(|e| format!("could not start {threads} worker threads: {e}"))?;
        Ok(Self {
            pool: Some(Arc::new(pool)),
            chunk: CHUNK,
        })
    }

    /// Chunks of `chunk` robots instead of [`CHUNK`]: tests put small scenarios on the pool
    /// with it.
    pub fn with_chunk(mut self, chunk: usize) -> Self {
        self.chunk = chunk.max(1);
        self
    }

    /// Robots per chunk of parallel work.
    pub fn chunk(&self) -> usize {
        self.chunk
    }

    /// Every core this process may use.
    pub fn all_cores() -> usize {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }

    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// The pool, when `robots` robots are worth spreading over it.
    pub fn pool_for(&self, robots: usize) -> Option<&rayon::ThreadPool> {
        self.pool.as_deref().filter(|_| robots >= 2 * self.chunk)
    }

    /// Runs `f` once: inside the pool with `Some(chunk)` when `robots` robots are worth
    /// spreading (rayon's parallel iterators in `f` then run on the pool's threads), on the
    /// calling thread with `None` otherwise. Several parallel loops in one `f` cost one
    /// hand-off to the pool, which is what a tick pays for most.
    pub fn run<R: Send>(&self, robots: usize, f: impl FnOnce(Option<usize>) -> R + Send) -> R {
        match self.pool_for(robots) {
            Some(pool) => {
                let chunk = self.chunk;
                pool.install(|| f(Some(chunk)))
            }
            None => f(None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pool_only_for_more_than_one_chunk() {
        let w = Workers::new(2).unwrap();
        assert_eq!(w.threads(), 2);
        assert!(w.pool_for(2 * CHUNK).is_some());
        assert!(w.pool_for(2 * CHUNK - 1).is_none());
        assert_eq!(Workers::new(1).unwrap().threads(), 1);
        assert!(Workers::serial().pool_for(1_000_000).is_none());
        assert!(w.clone().with_chunk(2).pool_for(4).is_some());
        // `run` says which: in the pool (a worker thread) or on the caller.
        let on_pool = |w: &Workers, n| w.run(n, |c| (c, rayon::current_thread_index().is_some()));
        assert_eq!(on_pool(&w, 2 * CHUNK), (Some(CHUNK), true));
        assert_eq!(on_pool(&w, 10), (None, false));
        assert_eq!(on_pool(&Workers::serial(), 1_000_000), (None, false));
    }
}
