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
    if world_size == 0 || rank >= world_size {
        return Err(Error::config(
            "sampler",
            format!("rank {rank} of world size {world_size}: a rank is in 0..world_size"),
        ));
    }
    if consumed > order.len() {
        return Err(Error::config(
            "sampler",
            format!(
                "{consumed} samples consumed of an epoch of {}: the state is not of this \
                 dataset",
                order.len()
            ),
        ));
    }
    let rest = &order[consumed..];
    let extra = rest.len() % world_size;
    let (take, padding): (&[usize], Vec<usize>) = if extra == 0 {
        (rest, Vec::new())
    } else if drop_last {
        (&rest[..rest.len() - extra], Vec::new())
    } else {
        let pad = world_size - extra;
        // Fewer samples than ranks: the rest repeats as often as needed.
        (rest, (0..pad).map(|i| rest[i % rest.len()]).collect())
    };
    let indices = take
        .iter()
        .chain(&padding)
        .skip(rank)
        .step_by(world_size)
        .copied()
        .collect();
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
}
