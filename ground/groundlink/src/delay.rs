//! The delay line: what goes in comes out `delay` later (plus up to `jitter`), or is lost,
//! duplicated or held back behind later ones (reordered), each with its probability, from
//! a seeded generator (same seed, same fate for the same sequence of messages). A library
//! for in-process use (tests, demos) and the core of `ground relay`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BinaryHeap;
use std::time::{Duration, Instant};

/// How a delay line treats what goes through it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DelayConfig {
    /// The delay (s).
    pub delay_s: f64,
    /// Extra delay, uniform in `0..jitter` (s).
    pub jitter_s: f64,
    /// Probability that a message is lost.
    pub loss: f64,
    /// Probability that a message is delivered twice.
    pub dup: f64,
    /// Probability that a message is held back (by `delay/10 + 50 ms`) behind later ones.
    pub reorder: f64,
    /// The generator's seed.
    pub seed: u64,
}

impl DelayConfig {
    /// A pure delay of `delay_s`.
    pub fn delay(delay_s: f64) -> Self {
        Self {
            delay_s,
            jitter_s: 0.0,
            loss: 0.0,
            dup: 0.0,
            reorder: 0.0,
            seed: 1,
        }
    }
}

/// What happened to the messages so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DelayStats {
    /// Messages in.
    pub received: u64,
    /// Lost on purpose.
    pub lost: u64,
    /// Delivered twice.
    pub duplicated: u64,
    /// Held back.
    pub reordered: u64,
    /// Delivered (copies included).
    pub delivered: u64,
}

#[derive(Debug, PartialEq, Eq)]
struct Item {
    due: Instant,
    n: u64,
    data: Vec<u8>,
}

impl Ord for Item {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // Earliest first out of a max-heap.
        o.due.cmp(&self.due).then(o.n.cmp(&self.n))
    }
}

impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

/// A delay line.
#[derive(Debug)]
pub struct DelayLine {
    cfg: DelayConfig,
    rng: ChaCha8Rng,
    heap: BinaryHeap<Item>,
    n: u64,
    /// What happened so far.
    pub stats: DelayStats,
}

impl DelayLine {
    /// An empty line.
    pub fn new(cfg: DelayConfig) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cfg,
            heap: BinaryHeap::new(),
            n: 0,
            stats: DelayStats::default(),
        }
    }

    fn secs(s: f64) -> Duration {
        Duration::from_secs_f64(s.max(0.0))
    }

    /// A message enters at `now`.
    pub fn push(&mut self, now: Instant, data: &[u8]) {
        self.stats.received += 1;
        if self.rng.random::<f64>() < self.cfg.loss {
            self.stats.lost += 1;
            return;
        }
        let copies = if self.rng.random::<f64>() < self.cfg.dup {
            2
        } else {
            1
        };
        self.stats.duplicated += copies - 1;
        for _ in 0..copies {
            let mut d = self.cfg.delay_s + self.rng.random::<f64>() * self.cfg.jitter_s;
            if self.rng.random::<f64>() < self.cfg.reorder {
                d += self.cfg.delay_s / 10.0 + 0.05;
                self.stats.reordered += 1;
            }
            self.n += 1;
            self.heap.push(Item {
                due: now + Self::secs(d),
                n: self.n,
                data: data.to_vec(),
            });
        }
    }

    /// When the next message is due.
    pub fn next_due(&self) -> Option<Instant> {
        self.heap.peek().map(|i| i.due)
    }

    /// Takes every message due by `now`, in order of due time.
    pub fn pop_due(&mut self, now: Instant, f: &mut dyn FnMut(&[u8])) -> usize {
        let mut k = 0;
        while self.heap.peek().is_some_and(|i| i.due <= now) {
            if let Some(i) = self.heap.pop() {
                f(&i.data);
                k += 1;
                self.stats.delivered += 1;
            }
        }
        k
    }

    /// Messages in the line.
    pub fn len(&self) -> usize {
        self.heap.len()
    }

    /// True when the line is empty.
    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }
}
