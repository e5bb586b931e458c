//! Worker threads for data parallelism (training shards, evaluation batches, instruction
//! encodings). Each worker runs inside a rayon pool of its own with one thread, so the
//! backends' parallel kernels run inline on the worker instead of queueing on the global
//! pool: there, every small kernel of two workers would wait on a cross-thread wake-up, with
//! four threads on two cores (measured: `bench train`'s CPU utilisation with two workers).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// `job(w)` for every worker `w < n`, each on its own thread and one-thread rayon pool; the
/// results in the order of `w`. A worker whose pool cannot be built runs on the global one.
pub fn on_workers<T: Send>(n: usize, job: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let job = &job;
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..n)
            .map(|w| {
                scope.spawn(
                    move || match rayon::ThreadPoolBuilder::new().num_threads(1).build() {
                        Ok(pool) => pool.install(|| job(w)),
                        Err(_) => job(w),
                    },
                )
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    })
}

/// `run(k)` for every `k < n` on up to `workers` workers ([`on_workers`]), each taking the
/// next `k` in turn; the results in the order of `k`. One worker runs on the caller's thread,
/// whose kernels may use the global pool.
pub fn in_turn<T: Send>(n: usize, workers: usize, run: impl Fn(usize) -> T + Sync) -> Vec<T> {
    if workers <= 1 || n <= 1 {
        return (0..n).map(run).collect();
    }
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<T>>> = (0..n).map(|_| Mutex::new(None)).collect();
    on_workers(workers.min(n), |_| loop {
        let k = next.fetch_add(1, Ordering::Relaxed);
        if k >= n {
            break;
        }
        let r = run(k);
        *slots[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
    });
    slots
        .into_iter()
        .map(|s| {
            s.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every k ran")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_turn_returns_every_result_in_order_whatever_the_worker_count() {
        for workers in [0, 1, 2, 5] {
            let out = in_turn(7, workers, |k| k * k);
            assert_eq!(out, vec![0, 1, 4, 9, 16, 25, 36]);
        }
        assert!(in_turn(0, 2, |k| k).is_empty());
    }

    #[test]
    fn each_worker_runs_kernels_on_a_pool_of_its_own() {
        let threads = on_workers(2, |_| rayon::current_num_threads());
        assert_eq!(threads, vec![1, 1]);
    }
}
