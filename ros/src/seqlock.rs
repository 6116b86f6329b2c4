//! A sequence lock over `N` words of atomics: the latest value handed between threads without
//! a lock, without allocation and without `unsafe` (the workspace denies it).
//!
//! Writers (the ROS I/O threads) make the sequence odd, store the words, make it even again;
//! a reader (the control loop) reads the sequence, the words, the sequence again, and keeps
//! the words only if the sequence was even and unchanged. Every access is atomic, so a torn
//! read is detected instead of being undefined behaviour; the fences are those of Boehm's
//! "Can seqlocks get along with programming language memory models?" (2012).
//!
//! - A reader never waits: [`SeqLock::try_read`] makes one attempt, [`SeqLock::read`] a
//!   bounded number, and reports failure instead of spinning on a busy writer.
//! - A writer never waits for readers; writers exclude each other by a compare-exchange on
//!   the sequence (they spin only while another writer is inside its few stores).
//! - `f64` values travel as their bit patterns ([`f64::to_bits`]), exactly.

use core::hint::spin_loop;
use core::sync::atomic::{AtomicU64, Ordering, fence};

/// The latest `N` words, written by any thread, read by any thread.
#[derive(Debug)]
pub struct SeqLock<const N: usize> {
    /// Twice the number of completed writes, plus one while a write is in progress.
    seq: AtomicU64,
    words: [AtomicU64; N],
}

impl<const N: usize> Default for SeqLock<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> SeqLock<N> {
    /// All words zero, version 0 (never written).
    pub fn new() -> Self {
        Self {
            seq: AtomicU64::new(0),
            words: core::array::from_fn(|_| AtomicU64::new(0)),
        }
    }

    /// Stores `values` as the latest value; returns its version (1 for the first write).
    pub fn write(&self, values: &[u64; N]) -> u64 {
        let mut s = self.seq.load(Ordering::Relaxed);
        loop {
            if s & 1 == 1 {
                // Another writer is inside its stores.
                spin_loop();
                s = self.seq.load(Ordering::Relaxed);
                continue;
            }
            // Acquire: the previous writer's stores come before ours.
            match self
                .seq
                .compare_exchange_weak(s, s + 1, Ordering::Acquire, Ordering::Relaxed)
            {
                Ok(_) => break,
                Err(now) => s = now,
            }
        }
        // A reader that sees any of the stores below also sees the odd sequence.
        fence(Ordering::Release);
        for (w, v) in self.words.iter().zip(values) {
            w.store(*v, Ordering::Relaxed);
        }
        self.seq.store(s + 2, Ordering::Release);
        (s + 2) / 2
    }

    /// One attempt to read a consistent value: `(words, version)`, or `None` if a write was in
    /// progress or overlapped the read. Version 0: never written (the words are zero).
    pub fn try_read(&self) -> Option<([u64; N], u64)> {
        let s1 = self.seq.load(Ordering::Acquire);
        if s1 & 1 == 1 {
            return None;
        }
        let mut out = [0u64; N];
        for (o, w) in out.iter_mut().zip(&self.words) {
            *o = w.load(Ordering::Relaxed);
        }
        // The word loads above come before the second sequence load.
        fence(Ordering::Acquire);
        let s2 = self.seq.load(Ordering::Relaxed);
        (s1 == s2).then_some((out, s1 / 2))
    }

    /// Up to `attempts` of [`SeqLock::try_read`] (at least one); never blocks longer.
    pub fn read(&self, attempts: usize) -> Option<([u64; N], u64)> {
        for _ in 1..attempts.max(1) {
            if let Some(r) = self.try_read() {
                return Some(r);
            }
            spin_loop();
        }
        self.try_read()
    }

    /// Number of completed writes.
    pub fn version(&self) -> u64 {
        self.seq.load(Ordering::Acquire) / 2
    }

    /// Stores `values` (as bit patterns), see [`SeqLock::write`].
    pub fn write_f64(&self, values: &[f64; N]) -> u64 {
        self.write(&values.map(f64::to_bits))
    }

    /// Reads values stored by [`SeqLock::write_f64`], see [`SeqLock::read`].
    pub fn read_f64(&self, attempts: usize) -> Option<([f64; N], u64)> {
        self.read(attempts).map(|(w, v)| (w.map(f64::from_bits), v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;

    #[test]
    fn round_trip_and_versions() {
        let l = SeqLock::<3>::new();
        assert_eq!(l.try_read(), Some(([0; 3], 0)));
        assert_eq!(l.write_f64(&[1.5, f64::NAN, -0.0]), 1);
        let (v, n) = l.read_f64(1).unwrap();
        assert_eq!(n, 1);
        assert_eq!(v[0], 1.5);
        assert!(v[1].is_nan());
        assert_eq!(v[2].to_bits(), (-0.0f64).to_bits());
        assert_eq!(l.write(&[7; 3]), 2);
        assert_eq!(l.version(), 2);
    }

    /// Two writers store arrays whose words are all equal; the reader must never see a mix,
    /// and versions must never go back.
    #[test]
    fn concurrent_writers_never_show_a_torn_value() {
        const N: usize = 16;
        let l = Arc::new(SeqLock::<N>::new());
        let stop = Arc::new(AtomicBool::new(false));
        let writers: Vec<_> = (0..2u64)
            .map(|w| {
                let (l, stop) = (Arc::clone(&l), Arc::clone(&stop));
                std::thread::spawn(move || {
                    let mut k = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        k += 1;
                        l.write(&[(k << 1) | w; N]);
                        // Three busy threads on a two-core CI machine: leave the reader
                        // windows now and then, or it may almost never complete a read.
                        if k.is_multiple_of(16) {
                            std::thread::yield_now();
                        }
                    }
                    k
                })
            })
            .collect();
        let (mut reads, mut misses, mut last) = (0u64, 0u64, 0u64);
        let start = std::time::Instant::now();
        // At least 300 ms, then until the reader has seen enough values (bounded).
        let enough = |reads: u64, t: std::time::Duration| {
            t > std::time::Duration::from_secs(10)
                || (t > std::time::Duration::from_millis(300) && reads >= 1000)
        };
        while !enough(reads, start.elapsed()) {
            match l.try_read() {
                Some((words, version)) => {
                    assert!(words.iter().all(|w| *w == words[0]), "torn: {words:?}");
                    assert!(version >= last);
                    last = version;
                    reads += 1;
                }
                None => misses += 1,
            }
        }
        stop.store(true, Ordering::Relaxed);
        let written: u64 = writers.into_iter().map(|h| h.join().unwrap()).sum();
        assert_eq!(l.version(), written);
        assert!(reads >= 100, "reads {reads}, misses {misses}");
    }
}
