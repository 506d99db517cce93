//! The samples of one dataset root, or of a weighted mixture of several, each with its root.

use crate::error::{Error, Result};
use crate::manifest::Entry;
use crate::paths::InputRoot;
use crate::shard::mixture;

use super::{read_sample, Sample, SampleOptions};

/// One source of [`Samples`]: a root, the entries under it, and its weight in a mixture.
#[derive(Debug, Clone)]
pub struct Source {
    /// The root the entries' paths are relative to.
    pub root: InputRoot,
    /// Its entries, in order.
    pub entries: Vec<Entry>,
    /// Its weight in a mixture (any positive scale).
    pub weight: f64,
}

/// Samples with their roots: the entries of one source in order, or the mixture of several
/// as `goat-shards write --mix` makes it (the same picks and keys: [`mixture::mix`]).
#[derive(Debug, Clone)]
pub struct Samples {
    roots: Vec<InputRoot>,
    samples: Vec<(u32, Entry)>,
}

impl Samples {
    /// One source's entries as they are when there is one source and no `len`; otherwise the
    /// first `len` samples (default: all entries of all sources) of their mixture.
    pub fn new(sources: Vec<Source>, len: Option<usize>) -> Result<Self> {
        if sources.len() > u32::MAX as usize {
            return Err(Error::config("dataset", "more than 2^32 sources"));
        }
        let roots: Vec<InputRoot> = sources.iter().map(|s| s.root.clone()).collect();
        if sources.len() == 1 && len.is_none() {
            let s = sources.into_iter().next().expect("one source");
            let samples: Vec<(u32, Entry)> = s.entries.into_iter().map(|e| (0, e)).collect();
            check_unique(&roots, &samples)?;
            return Ok(Self { roots, samples });
        }
        let mix: Vec<mixture::Source> = sources
            .into_iter()
            .map(|s| mixture::Source {
                name: s.root.path().display().to_string(),
                entries: s.entries,
                weight: s.weight,
            })
            .collect();
        if let Some(bad) = mix
            .iter()
            .find(|s| !(s.weight.is_finite() && s.weight > 0.0))
        {
            return Err(Error::config(
                "mix",
                format!("{}: weight {} is not finite and > 0", bad.name, bad.weight),
            ));
        }
        let samples: Vec<(u32, Entry)> = mixture::mix_indexed(&mix, len)?
            .into_iter()
            .map(|(i, e)| (i as u32, e))
            .collect();
        check_unique(&roots, &samples)?;
        Ok(Self { roots, samples })
    }

    /// Samples from parts [`Samples::parts`] gave (each entry with the index of its root).
    pub fn from_parts(roots: Vec<InputRoot>, samples: Vec<(u32, Entry)>) -> Result<Self> {
        if let Some((i, _)) = samples.iter().find(|(i, _)| *i as usize >= roots.len()) {
            return Err(Error::config(
                "dataset",
                format!("root {i} of {} roots", roots.len()),
            ));
        }
        Ok(Self { roots, samples })
    }

    /// The roots and the entries with the index of their root.
    pub fn parts(&self) -> (&[InputRoot], &[(u32, Entry)]) {
        (&self.roots, &self.samples)
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Sample `i`'s root and entry.
    pub fn get(&self, i: usize) -> Option<(&InputRoot, &Entry)> {
        self.samples
            .get(i)
            .map(|(r, e)| (&self.roots[*r as usize], e))
    }

    /// Reads sample `i` for `epoch`.
    pub fn read(&self, i: usize, epoch: u64, opts: &SampleOptions) -> Result<Sample> {
        let (root, e) = self.get(i).ok_or_else(|| {
            Error::config(
                "dataset",
                format!("index {i} out of range for {} samples", self.len()),
            )
        })?;
        read_sample(root, e, epoch, opts)
    }

    /// A BLAKE3 hash of the samples' sources and keys in order, hex: what a sampler's state
    /// records, so that it is never loaded into a dataset of other samples (the roots' paths
    /// are left out: a dataset that moves keeps its fingerprint).
    pub fn fingerprint(&self) -> String {
        let mut h = blake3::Hasher::new();
        for (r, e) in &self.samples {
            h.update(format!("{r}\t").as_bytes());
            h.update(e.key.as_bytes());
            h.update(b"\n");
        }
        h.finalize().to_hex().to_string()
    }
}

/// Refuses two samples with one key: their randomness (augmentation, crop) is keyed on it, so
/// they would be augmented alike, and a sampler state could not tell them apart.
fn check_unique(roots: &[InputRoot], samples: &[(u32, Entry)]) -> Result<()> {
    let mut seen: std::collections::HashMap<&str, u32> =
        std::collections::HashMap::with_capacity(samples.len());
    for (r, e) in samples {
        if let Some(first) = seen.insert(&e.key, *r) {
            return Err(Error::config(
                "dataset",
                format!(
                    "two samples have the key {:?} (under {} and {}): keys must be unique \
                     (their augmentation is drawn by key); give each source its own layout or \
                     a manifest with distinct keys",
                    e.key,
                    roots[first as usize].path().display(),
                    roots[*r as usize].path().display()
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mixture_has_the_shard_writers_keys_and_each_samples_root() {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let entries = |name: &str, n: usize| -> Vec<Entry> {
            (0..n)
                .map(|i| Entry::new(name, format!("{name}/{i}.png").into(), "r.png".into()))
                .collect()
        };
        let src = |d: &tempfile::TempDir, name: &str, n: usize, weight: f64| Source {
            root: InputRoot::new(d.path(), false).unwrap(),
            entries: entries(name, n),
            weight,
        };
        let s = Samples::new(vec![src(&a, "a", 3, 3.0), src(&b, "b", 2, 1.0)], Some(8)).unwrap();
        let shard_mix = mixture::mix(
            &[
                mixture::Source {
                    name: "a".into(),
                    entries: entries("a", 3),
                    weight: 3.0,
                },
                mixture::Source {
                    name: "b".into(),
                    entries: entries("b", 2),
                    weight: 1.0,
                },
            ],
            Some(8),
        )
        .unwrap();
        assert_eq!(s.len(), 8);
        for (i, want) in shard_mix.iter().enumerate() {
            let (root, e) = s.get(i).unwrap();
            assert_eq!(e, want);
            let dir = if e.dataset == "a" { &a } else { &b };
            assert_eq!(root.path(), dir.path());
        }
        assert_ne!(
            s.fingerprint(),
            Samples::new(vec![src(&a, "a", 3, 1.0)], None)
                .unwrap()
                .fingerprint()
        );
        assert!(Samples::new(vec![src(&a, "a", 3, 0.0), src(&b, "b", 1, 1.0)], None).is_err());
        // The same keys under two roots are refused.
        let err = Samples::new(vec![src(&a, "a", 2, 1.0), src(&b, "a", 2, 1.0)], None).unwrap_err();
        assert!(
            err.to_string().contains("two samples have the key"),
            "{err}"
        );
        assert!(s.read(8, 0, &SampleOptions::default()).is_err());
        let (roots, parts) = s.parts();
        assert!(Samples::from_parts(roots[..1].to_vec(), parts.to_vec()).is_err());
    }
}
