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

/// The most ranks a share is dealt to: the padding of a rest is up to `world_size − 1`
/// positions, so an absurd world size (from a hostile state) would be an absurd allocation.
/// The largest training runs have about 10⁵ ranks.
pub const MAX_WORLD_SIZE: usize = 1 << 20;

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

    /// How many positions are consumed.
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

    /// The positions of an epoch of `len` not yet consumed, in order (a position that passed
    /// [`Self::check`]).
    pub fn rest(&self, len: usize) -> impl Iterator<Item = usize> + '_ {
        let mut holes = self.beyond.iter().peekable();
        (self.start..len).filter(move |p| {
            if holes.peek() == Some(&p) {
                holes.next();
                false
            } else {
                true
            }
        })
    }

    /// The rest of an epoch of `len` as it is dealt to `world_size` ranks ([`share_at`]):
    /// each dealt item as (rank, step, position), in order, the padding included.
    fn dealt(
        &self,
        len: usize,
        world_size: usize,
        drop_last: bool,
    ) -> Result<(Dealing, impl Iterator<Item = (usize, usize, usize)> + '_)> {
        check_rank(0, world_size)?;
        self.check(len)?;
        let d = Dealing::new(len - self.consumed(), world_size, drop_last);
        // The padding repeats the rest's first positions (cyclically, where fewer remain than
        // ranks): at most `world_size − 1` of them are kept.
        let firsts: Vec<usize> = self.rest(len).take(d.padding.min(d.rest)).collect();
        let padding = (0..d.padding).map(move |j| firsts[j % firsts.len()]);
        let items = self.rest(len).take(d.dealt.min(d.rest)).chain(padding);
        let (mut rank, mut step) = (0, 0);
        let items = items.map(move |p| {
            let item = (rank, step, p);
            rank += 1;
            if rank == world_size {
                (rank, step) = (0, step + 1);
            }
            item
        });
        Ok((d, items))
    }

    /// The position reached when rank `r` of `world_size` has consumed the first `counts[r]`
    /// samples of its share from this position, in an epoch of `len` (padding repeats positions
    /// already counted). `counts` has one entry per rank, each at most the share's length.
    /// One pass over the rest, one mark per position of the epoch.
    pub fn after(
        &self,
        len: usize,
        counts: &[usize],
        world_size: usize,
        drop_last: bool,
    ) -> Result<Position> {
        let (d, items) = self.dealt(len, world_size, drop_last)?;
        if counts.len() != world_size {
            return Err(Error::config(
                "sampler",
                format!(
                    "{} ranks' counts for a world size of {world_size}",
                    counts.len()
                ),
            ));
        }
        let share = d.dealt / world_size;
        if let Some((rank, &count)) = counts.iter().enumerate().find(|&(_, &c)| c > share) {
            return Err(Error::config(
                "sampler",
                format!("rank {rank} consumed {count} samples of a share of {share}"),
            ));
        }
        // One mark per position rather than a sort of the consumed ones.
        let mut taken = vec![false; len - self.start];
        for &p in &self.beyond {
            taken[p - self.start] = true;
        }
        for (rank, step, p) in items {
            if step < counts[rank] {
                taken[p - self.start] = true;
            }
        }
        let run = taken.iter().take_while(|&&t| t).count();
        let beyond = (run..taken.len())
            .filter(|&i| taken[i])
            .map(|i| self.start + i)
            .collect();
        Ok(Position {
            start: self.start + run,
            beyond,
        })
    }
}

fn check_rank(rank: usize, world_size: usize) -> Result<()> {
    if world_size == 0 || world_size > MAX_WORLD_SIZE || rank >= world_size {
        return Err(Error::config(
            "sampler",
            format!(
                "rank {rank} of world size {world_size}: a world size is in 1..={MAX_WORLD_SIZE} \
                 and a rank in 0..world_size"
            ),
        ));
    }
    Ok(())
}

/// How a rest of `rest` positions is dealt to `world_size` ranks: padded at its end with its
/// own first items to a multiple of `world_size` (or, with `drop_last`, its last
/// `rest % world_size` items dropped); rank `r` takes items `r, r + world_size, ...`.
struct Dealing {
    /// Positions in the rest.
    rest: usize,
    /// Items dealt, the padding included: a multiple of the world size.
    dealt: usize,
    /// Items of padding.
    padding: usize,
}

impl Dealing {
    fn new(rest: usize, world_size: usize, drop_last: bool) -> Self {
        let extra = rest % world_size;
        let (dealt, padding) = if extra == 0 {
            (rest, 0)
        } else if drop_last {
            (rest - extra, 0)
        } else {
            (rest + world_size - extra, world_size - extra)
        };
        Dealing {
            rest,
            dealt,
            padding,
        }
    }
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
/// dealt as [`share`] deals them. The rest is walked, never copied: memory is the share's.
pub fn share_at(
    order: &[usize],
    at: &Position,
    rank: usize,
    world_size: usize,
    drop_last: bool,
) -> Result<Share> {
    check_rank(rank, world_size)?;
    let (d, items) = at.dealt(order.len(), world_size, drop_last)?;
    let mut indices = Vec::with_capacity(d.dealt / world_size);
    let mut padding = Vec::with_capacity(d.padding);
    for (i, (r, _, p)) in items.enumerate() {
        if r == rank {
            indices.push(order[p]);
        }
        if i >= d.rest {
            padding.push(order[p]);
        }
    }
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
            let rest: Vec<usize> = next.rest(len).collect();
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
        // A world size past the limit (its padding would be a huge allocation): refused; at the
        // limit, the padding cycles through the rest (8, 9, 8, ...): the last rank takes padding
        // item 2^20 - 3, which is 9.
        assert!(share(&order, 0, 0, MAX_WORLD_SIZE + 1, false).is_err());
        let most = share(&[7, 8, 9], 1, MAX_WORLD_SIZE - 1, MAX_WORLD_SIZE, false).unwrap();
        assert_eq!(
            (most.indices, most.padding.len()),
            (vec![9], MAX_WORLD_SIZE - 2)
        );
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
