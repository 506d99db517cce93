//! The order in which an epoch visits a dataset's samples, each rank's share of it, and where a
//! stopped run resumes.
//!
//! The order of epoch `e` is a permutation of `0..n` that depends only on `(seed, e, n)`
//! ([`epoch_order`]): not on the number of ranks, workers or threads. A run that consumed the
//! first `consumed` samples of that order (counted over all ranks) resumes with the rest
//! ([`share`]), dealt to any number of ranks: rank `r` of `w` takes positions `r, r + w, ...`
//! of the rest, which is padded at its end with its own first samples when `w` does not divide
//! it (the duplicates are listed), so every rank gets as many samples and every sample is seen
//! once (the elastic resume of MosaicML Streaming, `docs/python.md`).

use crate::error::{Error, Result};
use crate::rng::{derive_seed, Rng};

/// The order of `0..n` in `epoch` for `seed`: a Fisher-Yates shuffle with the generator of
/// (`seed`, `order/epoch{epoch}`), or `0..n` itself when `shuffle` is false.
pub fn epoch_order(n: usize, seed: u64, epoch: u64, shuffle: bool) -> Vec<usize> {
    let mut v: Vec<usize> = (0..n).collect();
    if shuffle {
        let mut rng = Rng::new(derive_seed(seed, &format!("order/epoch{epoch}")));
        for i in (1..n).rev() {
            let j = rng.int(0, i as i64) as usize;
            v.swap(i, j);
        }
    }
    v
}

/// One rank's share of the rest of an epoch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Share {
    /// The sample indices this rank visits, in order.
    pub indices: Vec<usize>,
    /// The samples repeated (over all ranks) to give every rank the same number, in the order
    /// they were appended: the first samples of the rest.
    pub padding: Vec<usize>,
}

/// Where a run stands in an epoch's order: its first `start` positions consumed, and beyond
/// them the positions `beyond` (sorted, distinct, each above `start`). Holes appear where the
/// ranks of a run stopped at different steps: each rank consumed a different number of the
/// samples dealt to it ([`Position::after`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Position {
    /// Every position before this one is consumed.
    pub start: usize,
    /// Positions consumed beyond `start`, sorted, distinct, each above `start`.
    pub beyond: Vec<usize>,
}

impl Position {
    /// The first `consumed` positions consumed, none beyond.
    pub fn at(consumed: usize) -> Self {
        Position {
            start: consumed,
            beyond: Vec::new(),
        }
    }

    /// `start` and `beyond` as a position: `beyond` sorted and deduplicated, and `start`
    /// moved past the positions of `beyond` that continue it.
    pub fn new(start: usize, mut beyond: Vec<usize>) -> Self {
        beyond.sort_unstable();
        beyond.dedup();
        beyond.retain(|&p| p >= start);
        let run = beyond
            .iter()
            .enumerate()
            .take_while(|&(i, &p)| p == start + i)
            .count();
        Position {
            start: start + run,
            beyond: beyond.split_off(run),
        }
    }

    /// How many positions of an epoch of `len` are consumed.
    pub fn consumed(&self) -> usize {
        self.start + self.beyond.len()
    }

    /// Checks that this is a position of an epoch of `len` positions.
    pub fn check(&self, len: usize) -> Result<()> {
        if self.start > len {
            return Err(Error::config(
                "sampler",
                format!(
                    "{} samples consumed of an epoch of {len}: the state is not of this dataset",
                    self.start
                ),
            ));
        }
        let sorted = self.beyond.windows(2).all(|p| p[0] < p[1]);
        let inside = self
            .beyond
            .first()
            .is_none_or(|&p| p > self.start && self.beyond[self.beyond.len() - 1] < len);
        if !sorted || !inside {
            return Err(Error::config(
                "sampler",
                format!(
                    "positions consumed beyond {} must be distinct, sorted and in {}..{len}",
                    self.start,
                    self.start + 1
                ),
            ));
        }
        Ok(())
    }

    /// The positions of an epoch of `len` not yet consumed, in order.
    pub fn rest(&self, len: usize) -> Vec<usize> {
        let mut holes = self.beyond.iter().peekable();
        (self.start..len)
            .filter(|p| {
                if holes.peek() == Some(&p) {
                    holes.next();
                    false
                } else {
                    true
                }
            })
            .collect()
    }

    /// The position reached when rank `r` of `world_size` has consumed the first `counts[r]`
    /// samples of its share from this position, in an epoch of `len` (padding repeats positions
    /// already counted). `counts` has one entry per rank, each at most the share's length.
    pub fn after(
        &self,
        len: usize,
        counts: &[usize],
        world_size: usize,
        drop_last: bool,
    ) -> Result<Position> {
        check_rank(0, world_size)?;
        self.check(len)?;
        if counts.len() != world_size {
            return Err(Error::config(
                "sampler",
                format!(
                    "{} ranks' counts for a world size of {world_size}",
                    counts.len()
                ),
            ));
        }
        let dealt = deal(self.rest(len), world_size, drop_last).0;
        let share = dealt.len() / world_size;
        // One mark per position of the epoch rather than a sort of the consumed ones: a
        // merge stays one pass over the epoch whatever the world size.
        let mut taken = vec![false; len - self.start];
        for &p in &self.beyond {
            taken[p - self.start] = true;
        }
        for (rank, &count) in counts.iter().enumerate() {
            if count > share {
                return Err(Error::config(
                    "sampler",
                    format!("rank {rank} consumed {count} samples of a share of {share}"),
                ));
            }
            for &p in dealt.iter().skip(rank).step_by(world_size).take(count) {
                taken[p - self.start] = true;
            }
        }
        let run = taken.iter().take_while(|&&t| t).count();
        let start = self.start + run;
        let beyond = (run..taken.len())
            .filter(|&i| taken[i])
            .map(|i| self.start + i)
            .collect();
        Ok(Position { start, beyond })
    }
}

fn check_rank(rank: usize, world_size: usize) -> Result<()> {
    if world_size == 0 || rank >= world_size {
        return Err(Error::config(
            "sampler",
            format!("rank {rank} of world size {world_size}: a rank is in 0..world_size"),
        ));
    }
    Ok(())
}

/// `rest` as it is dealt to `world_size` ranks: padded at its end with its own first items to
/// a multiple of `world_size` (or, with `drop_last`, its last `len % world_size` items
/// dropped); rank `r` takes items `r, r + world_size, ...`. Returns (the dealt items, the
/// padding).
fn deal(mut rest: Vec<usize>, world_size: usize, drop_last: bool) -> (Vec<usize>, Vec<usize>) {
    let extra = rest.len() % world_size;
    if extra == 0 {
        return (rest, Vec::new());
    }
    if drop_last {
        rest.truncate(rest.len() - extra);
        return (rest, Vec::new());
    }
    // Fewer samples than ranks: the rest repeats as often as needed.
    let padding: Vec<usize> = (0..world_size - extra)
        .map(|i| rest[i % rest.len()])
        .collect();
    rest.extend_from_slice(&padding);
    (rest, padding)
}

/// Rank `rank` of `world_size`'s share of `order` after its first `consumed` positions; the
/// rest is padded to a multiple of `world_size` unless `drop_last`, which drops its last
/// `len % world_size` positions instead.
pub fn share(
    order: &[usize],
    consumed: usize,
    rank: usize,
    world_size: usize,
    drop_last: bool,
) -> Result<Share> {
    share_at(order, &Position::at(consumed), rank, world_size, drop_last)
}

/// Rank `rank` of `world_size`'s share of the positions of `order` that `at` has not consumed,
/// dealt as [`share`] deals them.
pub fn share_at(
    order: &[usize],
    at: &Position,
    rank: usize,
    world_size: usize,
    drop_last: bool,
) -> Result<Share> {
    check_rank(rank, world_size)?;
    at.check(order.len())?;
    let (dealt, padding) = deal(at.rest(order.len()), world_size, drop_last);
    let indices = dealt
        .iter()
        .skip(rank)
        .step_by(world_size)
        .map(|&p| order[p])
        .collect();
    let padding = padding.iter().map(|&p| order[p]).collect();
    Ok(Share { indices, padding })
}

/// The position in the epoch's order reached when every rank of `world_size` has consumed
/// `per_rank` samples of its share after `consumed` (capped at the epoch's `len`).
pub fn advance(consumed: usize, per_rank: usize, world_size: usize, len: usize) -> usize {
    consumed
        .saturating_add(per_rank.saturating_mul(world_size))
        .min(len)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_order_is_a_pure_function_of_seed_epoch_and_length() {
        let a = epoch_order(100, 7, 0, true);
        assert_eq!(a, epoch_order(100, 7, 0, true));
        assert_ne!(a, epoch_order(100, 7, 1, true));
        assert_ne!(a, epoch_order(100, 8, 0, true));
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..100).collect::<Vec<_>>());
        assert_eq!(epoch_order(5, 7, 3, false), vec![0, 1, 2, 3, 4]);
        assert!(epoch_order(0, 1, 0, true).is_empty());
    }

    #[test]
    fn a_resume_at_another_world_size_sees_every_sample_once() {
        let order = epoch_order(103, 1, 2, true);
        for (w0, w1) in [(1, 3), (4, 1), (2, 5), (3, 3)] {
            // Every rank of w0 consumes 9 samples, then the run resumes at w1.
            let mut seen = Vec::new();
            for r in 0..w0 {
                seen.extend(&share(&order, 0, r, w0, false).unwrap().indices[..9]);
            }
            let at = advance(0, 9, w0, order.len());
            let mut padding = Vec::new();
            for r in 0..w1 {
                let s = share(&order, at, r, w1, false).unwrap();
                seen.extend(s.indices);
                padding = s.padding;
            }
            let mut counts = vec![0usize; order.len()];
            for i in &seen {
                counts[*i] += 1;
            }
            for (i, c) in counts.iter().enumerate() {
                let pads = padding.iter().filter(|p| **p == i).count();
                assert_eq!(*c, 1 + pads, "sample {i}, {w0} -> {w1}");
            }
            assert_eq!(padding.len(), (w1 - (order.len() - at) % w1) % w1);
        }
        let dropped = share(&order, 0, 0, 10, true).unwrap();
        assert_eq!(dropped.indices.len(), 10);
        assert!(share(&order, 0, 3, 3, false).is_err());
        assert!(share(&order, 104, 0, 1, false).is_err());
        // Fewer samples left than ranks.
        let s = share(&[4, 5], 0, 2, 3, false).unwrap();
        assert_eq!((s.indices, s.padding), (vec![4], vec![4]));
    }

    #[test]
    fn ranks_stopped_at_different_steps_leave_holes_that_the_next_share_skips() {
        let len = 23;
        let order = epoch_order(len, 4, 1, true);
        for (ws, drop_last) in [(1, false), (3, false), (4, true), (5, false), (30, false)] {
            let at = Position::at(2);
            let shares: Vec<Share> = (0..ws)
                .map(|r| share_at(&order, &at, r, ws, drop_last).unwrap())
                .collect();
            let n = shares[0].indices.len();
            let counts: Vec<usize> = (0..ws).map(|r| (r * 7 + 1) % (n + 1)).collect();
            let next = at.after(len, &counts, ws, drop_last).unwrap();
            next.check(len).unwrap();
            // The consumed positions, by the definition: rank r's first counts[r] items.
            let pos = |i: usize| order.iter().position(|&o| o == i).unwrap();
            let mut consumed: Vec<usize> = (0..2).collect();
            for (s, &c) in shares.iter().zip(&counts) {
                consumed.extend(s.indices[..c].iter().map(|&i| pos(i)));
            }
            consumed.sort_unstable();
            consumed.dedup();
            let rest = next.rest(len);
            assert_eq!(next.consumed() + rest.len(), len, "ws {ws}");
            assert!(rest.iter().all(|p| consumed.binary_search(p).is_err()));
            assert_eq!(next, Position::new(0, consumed.clone()), "ws {ws}");
            // Resumed on one rank: exactly the positions no rank consumed.
            let resumed = share_at(&order, &next, 0, 1, false).unwrap();
            assert_eq!(
                resumed.indices,
                rest.iter().map(|&p| order[p]).collect::<Vec<_>>()
            );
        }
        // A rank past its share, a wrong number of ranks, unsorted holes: refused.
        assert!(Position::at(0).after(4, &[3, 0], 2, false).is_err());
        assert!(Position::at(0).after(4, &[1], 2, false).is_err());
        let unsorted = Position {
            start: 1,
            beyond: vec![3, 2],
        };
        assert!(share_at(&order, &unsorted, 0, 1, false).is_err());
        let below = Position {
            start: 3,
            beyond: vec![3],
        };
        assert!(below.check(len).is_err());
        let outside = Position {
            start: 3,
            beyond: vec![23],
        };
        assert!(outside.check(len).is_err());
        assert_eq!(
            Position::new(2, vec![5, 2, 3, 3]),
            Position {
                start: 4,
                beyond: vec![5]
            }
        );
    }
}
