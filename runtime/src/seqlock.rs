//! Sequence locks: the latest value handed between threads without a lock, without allocation
//! after set-up and without `unsafe` (the workspace denies it). The robot interface hands
//! measurements, targets and commands between its I/O threads and the control loop through
//! them ([`SeqLock`], a size known at compile time), the distributed layer predictions of a
//! size known at run time ([`SeqSlice`]); both are one [`Seq`] over their storage.
//!
//! Writers make the sequence odd, store the words, make it even again; a reader reads the
//! sequence, the words, the sequence again, and keeps the words only if the sequence was even
//! and unchanged. Every access is atomic, so a torn read is detected instead of being undefined
//! behaviour; the fences are those of Boehm's "Can seqlocks get along with programming language
//! memory models?" (2012).
//!
//! - A reader never waits: `try_read` makes one attempt, [`SeqLock::read`] a bounded number,
//!   and reports failure instead of spinning on a busy writer.
//! - A writer never waits for readers; writers exclude each other by a compare-exchange on the
//!   sequence (they spin only while another writer is inside its few stores).
//! - `f64` values travel as their bit patterns ([`f64::to_bits`]), exactly.

use core::hint::spin_loop;
use core::sync::atomic::{AtomicU64, Ordering, fence};

/// A sequence lock over the words `W` (an array or a boxed slice of `AtomicU64`).
#[derive(Debug)]
pub struct Seq<W> {
    /// Twice the number of completed writes, plus one while a write is in progress.
    seq: AtomicU64,
    words: W,
}

/// The latest `N` words, written by any thread, read by any thread.
pub type SeqLock<const N: usize> = Seq<[AtomicU64; N]>;

/// The latest value of a number of words chosen at construction.
pub type SeqSlice = Seq<Box<[AtomicU64]>>;

impl<W: AsRef<[AtomicU64]>> Seq<W> {
    /// Stores the words of `values` (at most as many as there are words; the rest keep theirs)
    /// as the latest value; returns its version (1 for the first write).
    fn write_words(&self, values: impl Iterator<Item = u64>) -> u64 {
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
        for (w, v) in self.words.as_ref().iter().zip(values) {
            w.store(v, Ordering::Relaxed);
        }
        self.seq.store(s + 2, Ordering::Release);
        (s + 2) / 2
    }

    /// One attempt to read a consistent value, word by word into `each(index, word)`: its
    /// version, or `None` if a write was in progress or overlapped the read (then what `each`
    /// received is garbage). Version 0: never written (the words are zero).
    fn read_words(&self, mut each: impl FnMut(usize, u64)) -> Option<u64> {
        let s1 = self.seq.load(Ordering::Acquire);
        if s1 & 1 == 1 {
            return None;
        }
        for (i, w) in self.words.as_ref().iter().enumerate() {
            each(i, w.load(Ordering::Relaxed));
        }
        // The word loads above come before the second sequence load.
        fence(Ordering::Acquire);
        let s2 = self.seq.load(Ordering::Relaxed);
        (s1 == s2).then_some(s1 / 2)
    }

    /// Number of completed writes.
    pub fn version(&self) -> u64 {
        self.seq.load(Ordering::Acquire) / 2
    }

    /// Number of words.
    pub fn len(&self) -> usize {
        self.words.as_ref().len()
    }

    /// Whether it has no words.
    pub fn is_empty(&self) -> bool {
        self.words.as_ref().is_empty()
    }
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
        self.write_words(values.iter().copied())
    }

    /// One attempt to read a consistent value: `(words, version)`, or `None` if a write was in
    /// progress or overlapped the read. Version 0: never written (the words are zero).
    pub fn try_read(&self) -> Option<([u64; N], u64)> {
        let mut out = [0u64; N];
        let version = self.read_words(|i, w| out[i] = w)?;
        Some((out, version))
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

    /// Stores `values` (as bit patterns), see [`SeqLock::write`].
    pub fn write_f64(&self, values: &[f64; N]) -> u64 {
        self.write_words(values.iter().map(|v| v.to_bits()))
    }

    /// Reads values stored by [`SeqLock::write_f64`], see [`SeqLock::read`].
    pub fn read_f64(&self, attempts: usize) -> Option<([f64; N], u64)> {
        self.read(attempts).map(|(w, v)| (w.map(f64::from_bits), v))
    }
}

impl SeqSlice {
    /// `n` zero words, version 0 (allocates: set-up only).
    pub fn new(n: usize) -> Self {
        Self {
            seq: AtomicU64::new(0),
            words: (0..n).map(|_| AtomicU64::new(0)).collect(),
        }
    }

    /// Stores `values` (as bit patterns; at most [`Seq::len`] of them, the rest keep their
    /// words) as the latest value; returns its version.
    pub fn write(&self, values: impl Iterator<Item = f64>) -> u64 {
        self.write_words(values.map(f64::to_bits))
    }

    /// One attempt to read a consistent value into `out` (the first `min(len, out.len())`
    /// words): its version, or `None` if a write was in progress or overlapped (then `out`
    /// holds garbage).
    pub fn try_read(&self, out: &mut [f64]) -> Option<u64> {
        self.read_words(|i, w| {
            if let Some(o) = out.get_mut(i) {
                *o = f64::from_bits(w);
            }
        })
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

    #[test]
    fn slice_round_trip_short_writes_and_reads() {
        let s = SeqSlice::new(4);
        assert_eq!((s.len(), s.version()), (4, 0));
        assert_eq!(s.write([1.0, 2.0, 3.0, 4.0].into_iter()), 1);
        // A shorter write keeps the last words; a shorter read fills only its buffer.
        assert_eq!(s.write([-1.0].into_iter()), 2);
        let mut out = [0.0; 4];
        assert_eq!(s.try_read(&mut out), Some(2));
        assert_eq!(out, [-1.0, 2.0, 3.0, 4.0]);
        let mut short = [0.0; 2];
        assert_eq!(s.try_read(&mut short), Some(2));
        assert_eq!(short, [-1.0, 2.0]);
        assert!(SeqSlice::new(0).is_empty());
    }

    /// One read attempt's words and version.
    type Read = Option<(Vec<u64>, u64)>;

    /// Two writers store values whose words are all equal; the reader must never see a mix,
    /// and versions must never go back. `write(k, w)` stores `(k << 1) | w` in every word;
    /// `read` returns the words of one attempt.
    fn never_torn<L: Send + Sync + 'static>(
        lock: L,
        write: fn(&L, u64),
        read: fn(&L) -> Read,
        version: fn(&L) -> u64,
    ) {
        let l = Arc::new(lock);
        let stop = Arc::new(AtomicBool::new(false));
        let writers: Vec<_> = (0..2u64)
            .map(|w| {
                let (l, stop) = (Arc::clone(&l), Arc::clone(&stop));
                std::thread::spawn(move || {
                    let mut k = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        k += 1;
                        write(&l, (k << 1) | w);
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
            match read(&l) {
                Some((words, v)) => {
                    assert!(words.iter().all(|w| *w == words[0]), "torn: {words:?}");
                    assert!(v >= last);
                    last = v;
                    reads += 1;
                }
                None => misses += 1,
            }
        }
        stop.store(true, Ordering::Relaxed);
        let written: u64 = writers.into_iter().map(|h| h.join().unwrap()).sum();
        assert_eq!(version(&l), written);
        assert!(reads >= 100, "reads {reads}, misses {misses}");
    }

    #[test]
    fn concurrent_writers_never_show_a_torn_value() {
        const N: usize = 16;
        never_torn(
            SeqLock::<N>::new(),
            |l, v| {
                l.write(&[v; N]);
            },
            |l| l.try_read().map(|(w, v)| (w.to_vec(), v)),
            SeqLock::version,
        );
    }

    #[test]
    fn concurrent_writers_never_show_a_torn_slice() {
        const N: usize = 64;
        never_torn(
            SeqSlice::new(N),
            |l, v| {
                // Small integers: exact as f64 bit patterns and back.
                l.write(std::iter::repeat_n(v as f64, N));
            },
            |l| {
                let mut out = [0.0; N];
                l.try_read(&mut out)
                    .map(|v| (out.iter().map(|x| *x as u64).collect(), v))
            },
            SeqSlice::version,
        );
    }
}
