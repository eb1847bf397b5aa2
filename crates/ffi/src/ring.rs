//! A bounded single-producer single-consumer ring of `Copy` values: the lock-free hand-over of
//! commands from the background solver thread to `step()`.
//!
//! The storage is allocated once; [`Producer::push`], [`Consumer::front`] and
//! [`Consumer::advance`] are two atomic loads and one store each, never block and never allocate.
//! The single-producer, single-consumer rule is enforced by the types: [`channel`] returns one
//! [`Producer`] and one [`Consumer`], neither of which is `Clone`, and both need `&mut self`.

use std::cell::UnsafeCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Ring<T> {
    slots: Box<[UnsafeCell<T>]>,
    mask: usize,
    /// Index of the next value to read; written by the consumer only.
    head: AtomicUsize,
    /// Index of the next value to write; written by the producer only.
    tail: AtomicUsize,
}

// SAFETY: a slot is written by the producer only while it is outside `head..tail` (so the consumer
// does not read it), and read by the consumer only while it is inside (so the producer does not
// write it); `tail`'s release store publishes the write before the consumer's acquire load sees it,
// and `head`'s release store retires the read before the producer reuses the slot.
unsafe impl<T: Copy + Send> Sync for Ring<T> {}

/// The writing end.
pub struct Producer<T> {
    ring: Arc<Ring<T>>,
}

/// The reading end.
pub struct Consumer<T> {
    ring: Arc<Ring<T>>,
}

/// A ring of at least `capacity` slots (rounded up to a power of two), filled with `fill`.
pub fn channel<T: Copy + Send>(capacity: usize, fill: T) -> (Producer<T>, Consumer<T>) {
    let n = capacity.max(2).next_power_of_two();
    let slots = (0..n).map(|_| UnsafeCell::new(fill)).collect();
    let ring = Arc::new(Ring {
        slots,
        mask: n - 1,
        head: AtomicUsize::new(0),
        tail: AtomicUsize::new(0),
    });
    (Producer { ring: ring.clone() }, Consumer { ring })
}

impl<T: Copy> Ring<T> {
    fn filled(&self) -> usize {
        self.tail
            .load(Ordering::Acquire)
            .wrapping_sub(self.head.load(Ordering::Acquire))
    }
}

impl<T: Copy> Producer<T> {
    /// Appends `value`; returns false (and drops it) when the ring is full.
    pub fn push(&mut self, value: T) -> bool {
        let ring = &*self.ring;
        let tail = ring.tail.load(Ordering::Relaxed);
        let head = ring.head.load(Ordering::Acquire);
        if tail.wrapping_sub(head) > ring.mask {
            return false;
        }
        // SAFETY: `tail` is outside `head..tail`, so the consumer does not read this slot (see
        // the `Sync` impl); we are the only producer (`&mut self`, not `Clone`).
        unsafe { *ring.slots[tail & ring.mask].get() = value };
        ring.tail.store(tail.wrapping_add(1), Ordering::Release);
        true
    }

    /// Values written and not yet consumed.
    pub fn filled(&self) -> usize {
        self.ring.filled()
    }
}

impl<T: Copy> Consumer<T> {
    /// A copy of the oldest unread value, without consuming it.
    pub fn front(&mut self) -> Option<T> {
        let ring = &*self.ring;
        let head = ring.head.load(Ordering::Relaxed);
        let tail = ring.tail.load(Ordering::Acquire);
        if head == tail {
            return None;
        }
        // SAFETY: `head` is inside `head..tail`, published by the producer's release store of
        // `tail` that the acquire load above saw; the producer does not write it until we move
        // `head` past it.
        Some(unsafe { *ring.slots[head & ring.mask].get() })
    }

    /// Consumes the oldest value (no-op when empty).
    pub fn advance(&mut self) {
        let ring = &*self.ring;
        let head = ring.head.load(Ordering::Relaxed);
        if head != ring.tail.load(Ordering::Acquire) {
            ring.head.store(head.wrapping_add(1), Ordering::Release);
        }
    }

    /// Values written and not yet consumed.
    pub fn filled(&self) -> usize {
        self.ring.filled()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_order_capacity_and_threads() {
        let (mut p, mut c) = channel(3, 0u64);
        assert!(p.push(1) && p.push(2) && p.push(3) && p.push(4));
        assert!(!p.push(5), "capacity rounds up to 4, no more");
        assert_eq!(c.front(), Some(1));
        c.advance();
        assert_eq!((c.front(), c.filled()), (Some(2), 3));
        for _ in 0..3 {
            c.advance();
        }
        assert_eq!(c.front(), None);

        // Two threads: every value arrives once and in order.
        let (mut p, mut c) = channel(8, 0u64);
        let n = 200_000u64;
        let writer = std::thread::spawn(move || {
            let mut i = 1;
            while i <= n {
                if p.push(i) {
                    i += 1;
                } else {
                    std::hint::spin_loop();
                }
            }
        });
        let mut expected = 1;
        while expected <= n {
            if let Some(v) = c.front() {
                assert_eq!(v, expected);
                c.advance();
                expected += 1;
            }
        }
        writer.join().unwrap();
    }
}
