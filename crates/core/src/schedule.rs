//! Dynamic scheduling of a batch's pieces over workers: each worker first takes its
//! own contiguous share (the same pieces every batch, so its noise cache serves it),
//! and a worker that runs dry takes over the back half of what the worker with the
//! most left has not started. A slow or busy worker so costs only its own share.
//! Which worker computes a piece never changes its bits ([`crate::reduction`]).

use std::collections::VecDeque;
use std::ops::Range;

use crate::scenario::slices;

/// Each worker's pieces not yet computed, in the order it computes them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PieceQueues {
    queues: Vec<VecDeque<Range<u64>>>,
}

/// Pieces moved from one worker's queue to another's.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Steal {
    /// Whose pieces they were.
    pub victim: usize,
    /// The pieces, now the thief's.
    pub pieces: Range<u64>,
}

impl PieceQueues {
    /// `pieces` cut into one contiguous share per worker.
    pub fn new(pieces: Range<u64>, workers: usize) -> PieceQueues {
        let count = (pieces.end - pieces.start) as usize;
        let mut queues = vec![VecDeque::new(); workers.max(1)];
        for (queue, share) in queues.iter_mut().zip(slices(count, workers.max(1))) {
            queue.push_back(pieces.start + share.start as u64..pieces.start + share.end as u64);
        }
        PieceQueues { queues }
    }

    /// Worker `w`'s queue.
    pub fn queue(&self, w: usize) -> impl Iterator<Item = &Range<u64>> {
        self.queues[w].iter()
    }

    /// Pieces worker `w` has not computed.
    pub fn remaining(&self, w: usize) -> u64 {
        self.queues[w].iter().map(|r| r.end - r.start).sum()
    }

    /// Whether every piece is computed.
    pub fn is_done(&self) -> bool {
        self.queues.iter().all(VecDeque::is_empty)
    }

    /// Gives worker `w` the pieces `range` after those it has.
    pub fn give(&mut self, w: usize, range: Range<u64>) {
        if range.start < range.end {
            self.queues[w].push_back(range);
        }
    }

    /// Adds a worker with an empty queue; returns its number.
    pub fn add_worker(&mut self) -> usize {
        self.queues.push(VecDeque::new());
        self.queues.len() - 1
    }

    /// Takes worker `w`'s next piece off its queue, stealing when it has none.
    pub fn next(&mut self, w: usize) -> Option<u64> {
        if self.queues[w].is_empty() {
            self.steal(w, false)?;
        }
        let front = self.queues[w].front_mut()?;
        let piece = front.start;
        front.start += 1;
        if front.start == front.end {
            self.queues[w].pop_front();
        }
        Some(piece)
    }

    /// Marks `piece` computed, wherever it is queued; returns the worker that held it.
    pub fn complete(&mut self, piece: u64) -> Option<usize> {
        for (w, queue) in self.queues.iter_mut().enumerate() {
            let Some(at) = queue.iter().position(|r| r.contains(&piece)) else {
                continue;
            };
            let range = queue[at].clone();
            let (before, after) = (range.start..piece, piece + 1..range.end);
            queue.remove(at);
            if !after.is_empty() {
                queue.insert(at, after);
            }
            if !before.is_empty() {
                queue.insert(at, before);
            }
            return Some(w);
        }
        None
    }

    /// Moves to `thief`'s queue the back half of the unstarted pieces in the last
    /// range of the worker with the most left. With `first_started`, every worker's
    /// first queued piece counts as under way (a farm worker computes it already) and
    /// stays.
    pub fn steal(&mut self, thief: usize, first_started: bool) -> Option<Steal> {
        let victim = (0..self.queues.len())
            .filter(|&w| w != thief)
            .max_by_key(|&w| (self.remaining(w), std::cmp::Reverse(w)))?;
        let only = self.queues[victim].len() == 1;
        let last = self.queues[victim].back_mut()?;
        let available = (last.end - last.start) - u64::from(first_started && only);
        if available == 0 {
            return None;
        }
        let take = available - available / 2;
        let pieces = last.end - take..last.end;
        last.end -= take;
        if last.start == last.end {
            self.queues[victim].pop_back();
        }
        self.queues[thief].push_back(pieces.clone());
        Some(Steal { victim, pieces })
    }

    /// Empties worker `w`'s queue (a worker that died), returning what it held.
    pub fn take_all(&mut self, w: usize) -> Vec<Range<u64>> {
        self.queues[w].drain(..).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_come_first_then_the_back_half_of_the_fullest() {
        let mut queues = PieceQueues::new(0..16, 2);
        assert_eq!(queues.remaining(0), 8);
        for expected in 0..8 {
            assert_eq!(queues.next(0), Some(expected));
        }
        assert_eq!(queues.next(1), Some(8));
        // Worker 0 is dry: it takes the back half of worker 1's seven.
        assert_eq!(queues.next(0), Some(12));
        assert_eq!(queues.remaining(1), 3);
        assert_eq!(queues.remaining(0), 3);
        let mut seen = Vec::new();
        while let Some(p) = queues.next(1).or_else(|| queues.next(0)) {
            seen.push(p);
        }
        seen.sort();
        assert_eq!(seen, vec![9, 10, 11, 13, 14, 15]);
        assert!(queues.is_done());
    }

    #[test]
    fn a_farm_steal_leaves_the_piece_under_way() {
        let mut queues = PieceQueues::new(0..4, 2);
        queues.complete(0);
        queues.complete(1);
        assert_eq!(
            queues.steal(0, true),
            Some(Steal {
                victim: 1,
                pieces: 3..4
            })
        );
        assert_eq!(
            queues.steal(0, true),
            None,
            "only the piece under way is left"
        );
        assert_eq!(queues.complete(3), Some(0));
        assert_eq!(queues.complete(2), Some(1));
        assert_eq!(queues.complete(2), None);
        assert!(queues.is_done());
    }

    #[test]
    fn completing_a_middle_piece_splits_its_range() {
        let mut queues = PieceQueues::new(0..10, 1);
        assert_eq!(queues.complete(4), Some(0));
        assert_eq!(
            queues.queue(0).cloned().collect::<Vec<_>>(),
            vec![0..4, 5..10]
        );
        queues.give(0, 20..22);
        assert_eq!(queues.take_all(0), vec![0..4, 5..10, 20..22]);
    }
}
