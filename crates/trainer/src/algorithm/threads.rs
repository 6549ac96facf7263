//! Where per-agent work runs: serially, on rayon's global pool or on a pool of its own — the
//! one dispatch every algorithm's per-agent updates go through.
//!
//! Each agent's work touches only that agent's state and results come back in agent order,
//! so what a run computes does not depend on the thread count or on which thread finishes
//! first.

use std::sync::Arc;

use rayon::prelude::*;

use crate::TrainError;

/// Where an algorithm's per-agent work runs.
#[derive(Debug, Clone, Default)]
pub enum Threads {
    /// One after another on the calling thread.
    Serial,
    /// rayon's global pool.
    #[default]
    Global,
    /// A dedicated pool.
    Pool(Arc<rayon::ThreadPool>),
}

impl Threads {
    /// `None`: the global pool; `Some(1)`: serial; `Some(n)`: a pool of `n` threads;
    /// `Some(0)` is an error (it meant serial, silently).
    pub fn from_count(threads: Option<usize>) -> Result<Self, TrainError> {
        Ok(match threads {
            None => Threads::Global,
            Some(0) => {
                return Err(TrainError::InvalidArgument {
                    argument: "threads",
                    expected: "at least 1 (1 = serial), or none for all cores",
                    found: "0".into(),
                });
            }
            Some(1) => Threads::Serial,
            Some(n) => Threads::Pool(Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|e| TrainError::Threads(e.to_string()))?,
            )),
        })
    }

    /// Whether work on `items` items runs on more than the calling thread.
    pub fn is_parallel(&self, items: usize) -> bool {
        items > 1 && !matches!(self, Threads::Serial)
    }

    /// `f(i, &mut items[i])` for every item, the results in item order. One item, or
    /// [`Threads::Serial`], runs on the calling thread.
    pub fn map<T, R, F>(&self, items: &mut [T], f: F) -> Vec<R>
    where
        T: Send,
        R: Send,
        F: Fn(usize, &mut T) -> R + Sync + Send,
    {
        let parallel = |items: &mut [T]| -> Vec<R> {
            items
                .par_iter_mut()
                .enumerate()
                .map(|(i, t)| f(i, t))
                .collect()
        };
        match self {
            Threads::Global if items.len() > 1 => parallel(items),
            Threads::Pool(pool) if items.len() > 1 => pool.install(|| parallel(items)),
            _ => items.iter_mut().enumerate().map(|(i, t)| f(i, t)).collect(),
        }
    }

    /// [`Threads::map`] for work that may fail: every item runs, and the error of the first
    /// failing item in item order is returned (whichever thread failed first).
    pub fn try_each<T, E, F>(&self, items: &mut [T], f: F) -> Result<(), E>
    where
        T: Send,
        E: Send,
        F: Fn(usize, &mut T) -> Result<(), E> + Sync + Send,
    {
        self.map(items, f).into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_threads_is_an_error_not_serial() {
        let Err(e) = Threads::from_count(Some(0)) else {
            panic!("Some(0) threads was accepted")
        };
        assert!(e.to_string().contains("threads"), "{e}");
        assert!(matches!(Threads::from_count(Some(1)), Ok(Threads::Serial)));
        assert!(matches!(Threads::from_count(None), Ok(Threads::Global)));
    }

    fn check(threads: Threads) {
        let mut items: Vec<u64> = (0..37).collect();
        let squares = threads.map(&mut items, |i, x| {
            *x += 1;
            (i as u64) * (i as u64)
        });
        assert_eq!(squares, (0..37u64).map(|i| i * i).collect::<Vec<_>>());
        assert_eq!(items, (1..38).collect::<Vec<u64>>());
        // every item runs, the first failure in item order is the one returned
        let r: Result<(), usize> = threads.try_each(&mut items, |i, x| {
            *x = 0;
            if i % 10 == 3 { Err(i) } else { Ok(()) }
        });
        assert_eq!(r, Err(3));
        assert!(items.iter().all(|&x| x == 0));
    }

    #[test]
    fn every_kind_of_thread_gives_the_items_in_order() {
        check(Threads::Serial);
        check(Threads::Global);
        check(Threads::from_count(Some(3)).expect("pool"));
        assert!(matches!(Threads::from_count(Some(1)), Ok(Threads::Serial)));
    }
}
