//! A bounded FIFO whose overflow is counted, never silent: the only queue the kernel uses
//! (component outboxes, async input ports, the event and response buses).

use heapless::Deque;

/// A bounded FIFO of capacity `N`. A push onto a full queue drops the new item and counts it.
#[derive(Debug)]
pub struct Queue<T, const N: usize> {
    items: Deque<T, N>,
    /// The number of items, kept beside the deque (an emptiness test is one load).
    len: usize,
    dropped: u32,
    high_water: u16,
}

impl<T, const N: usize> Default for Queue<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T, const N: usize> Queue<T, N> {
    /// An empty queue.
    pub const fn new() -> Self {
        Self {
            items: Deque::new(),
            len: 0,
            dropped: 0,
            high_water: 0,
        }
    }

    /// Appends `item`; returns `false` (and counts a drop) when the queue is full.
    pub fn push(&mut self, item: T) -> bool {
        match self.items.push_back(item) {
            Ok(()) => {
                self.len += 1;
                let len = u16::try_from(self.len).unwrap_or(u16::MAX);
                self.high_water = self.high_water.max(len);
                true
            }
            Err(_) => {
                self.dropped = self.dropped.saturating_add(1);
                false
            }
        }
    }

    /// Removes the oldest item.
    pub fn pop(&mut self) -> Option<T> {
        let item = self.items.pop_front();
        if item.is_some() {
            self.len -= 1;
        }
        item
    }

    /// The number of items waiting.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is waiting.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The capacity.
    pub const fn capacity(&self) -> usize {
        N
    }

    /// How many pushes were dropped because the queue was full, since creation.
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// The most items ever waiting at once.
    pub fn high_water(&self) -> usize {
        usize::from(self.high_water)
    }

    /// Iterates over the waiting items, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &T> {
        self.items.iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overflow_is_counted_and_keeps_the_oldest() {
        let mut q: Queue<u32, 2> = Queue::new();
        assert!(q.push(1));
        assert!(q.push(2));
        assert!(!q.push(3));
        assert_eq!(q.dropped(), 1);
        assert_eq!(q.high_water(), 2);
        assert_eq!(q.pop(), Some(1));
        assert_eq!(q.pop(), Some(2));
        assert_eq!(q.pop(), None);
    }
}
