//! Weighted mixtures of datasets in one shard set (`goat-shards write --mix FILE:WEIGHT ...`).
//!
//! The large stereo mixtures train on several datasets at fixed proportions. A mixture here is a
//! sequence of samples that is a pure function of its manifests, their weights and its length:
//! sources are picked by smooth weighted round robin (each step every source gains its weight,
//! the one with the most credit is picked and pays the total; over any run the counts follow the
//! weights to within one sample, with no random numbers involved), and each source gives its
//! entries in manifest order, starting over when it runs out. A repeated entry's key gains
//! `_r{N}` (its N-th repetition), so every key of the mixture is unique; its `dataset` field
//! says where it came from.

use crate::error::{Error, Result};
use crate::manifest::Entry;
use crate::Limits;

/// One source of a mixture: its entries and its weight.
#[derive(Debug, Clone)]
pub struct Source {
    /// Its name (the manifest's file), for messages.
    pub name: String,
    /// Its entries, in order.
    pub entries: Vec<Entry>,
    /// Its weight (any positive scale: only the proportions count).
    pub weight: f64,
}

/// Parses a `FILE:WEIGHT` argument.
pub fn parse_spec(spec: &str) -> Result<(std::path::PathBuf, f64)> {
    let bad = || {
        Error::config(
            "mix",
            format!("{spec:?} is not FILE:WEIGHT with a finite weight > 0 (e.g. kitti.jsonl:0.2)"),
        )
    };
    let (file, w) = spec.rsplit_once(':').ok_or_else(bad)?;
    let w: f64 = w.parse().map_err(|_| bad())?;
    if file.is_empty() || !(w.is_finite() && w > 0.0) {
        return Err(bad());
    }
    Ok((file.into(), w))
}

/// The first `len` samples (default: all) of the mixture of the manifests that `specs` name
/// as `FILE:WEIGHT` ([`parse_spec`]), in the order given.
pub fn read_specs(specs: &[String], len: Option<usize>) -> Result<Vec<Entry>> {
    let mut sources = Vec::new();
    for spec in specs {
        let (file, weight) = parse_spec(spec)?;
        sources.push(Source {
            name: file.display().to_string(),
            entries: crate::manifest::read(&file)?,
            weight,
        });
    }
    mix(&sources, len)
}

/// The bytes one sample of a mixture of `sources` may take in memory, at most: its entry, and
/// its line of the manifest the writer renders (for the parameters hash).
pub fn sample_bytes(sources: &[Source]) -> usize {
    let line = sources
        .iter()
        .flat_map(|s| &s.entries)
        .map(|e| serde_json::to_string(e).map_or(0, |t| t.len() + 1))
        .max()
        .unwrap_or(0);
    std::mem::size_of::<Entry>() + line
}

/// The first `len` samples of the mixture of `sources` (`len` defaults to the sources' total
/// entries). Every source must have an entry. A `len` whose entries, or their rendered
/// manifest, would not fit one buffer of the allocation limit ([`Limits::max_alloc`]) is
/// refused before anything is allocated, naming `--mix-samples` and the bound.
pub fn mix(sources: &[Source], len: Option<usize>) -> Result<Vec<Entry>> {
    Ok(mix_indexed(sources, len)?
        .into_iter()
        .map(|(_, e)| e)
        .collect())
}

/// [`mix`], with the index of each sample's source.
pub fn mix_indexed(sources: &[Source], len: Option<usize>) -> Result<Vec<(usize, Entry)>> {
    if let Some(s) = sources.iter().find(|s| s.entries.is_empty()) {
        return Err(Error::config("mix", format!("{} has no sample", s.name)));
    }
    if sources.is_empty() {
        return Err(Error::config("mix", "no source"));
    }
    let len = len.unwrap_or_else(|| sources.iter().map(|s| s.entries.len()).sum());
    let (per, limit) = (sample_bytes(sources), Limits::default().max_alloc);
    let max = (limit / per as u64) as usize;
    if len > max {
        return Err(Error::limit(
            "mix",
            format!(
                "--mix-samples {len}: a sample of this mixture takes up to {per} bytes in memory \
                 (its entry and its manifest line), so at most {max} fit the {limit}-byte \
                 allocation limit"
            ),
        ));
    }
    let weights: Vec<f64> = sources.iter().map(|s| s.weight).collect();
    let lens: Vec<usize> = sources.iter().map(|s| s.entries.len()).collect();
    Ok(picks(&weights, &lens, len)
        .into_iter()
        .map(|(source, i, round)| {
            let mut e = sources[source].entries[i].clone();
            e.key = repeat_key(&e.key, round);
            (source, e)
        })
        .collect())
}

/// The key of the `round`-th repetition of an entry of key `key` in a mixture: `key` itself the
/// first time, `{key}_r{round}` after.
pub fn repeat_key(key: &str, round: usize) -> String {
    if round == 0 {
        key.to_string()
    } else {
        format!("{key}_r{round}")
    }
}

/// The first `len` picks of the smooth weighted round robin over sources of `weights` (each
/// finite and positive) holding `lens` entries (each at least one): for each sample, its
/// source, the index of its entry there and the round (how many times that source has started
/// over).
pub fn picks(weights: &[f64], lens: &[usize], len: usize) -> Vec<(usize, usize, usize)> {
    let total: f64 = weights.iter().sum();
    let mut credit = vec![0.0f64; weights.len()];
    let mut next = vec![0usize; weights.len()];
    let mut out = Vec::with_capacity(len);
    for _ in 0..len {
        for (c, w) in credit.iter_mut().zip(weights) {
            *c += w;
        }
        // The most credit wins; ties go to the earlier source (a total order: no NaN here).
        let pick = (0..weights.len())
            .max_by(|&a, &b| credit[a].total_cmp(&credit[b]).then(b.cmp(&a)))
            .expect("a source");
        credit[pick] -= total;
        let (round, i) = (next[pick] / lens[pick], next[pick] % lens[pick]);
        next[pick] += 1;
        out.push((pick, i, round));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source(name: &str, n: usize, weight: f64) -> Source {
        Source {
            name: name.into(),
            entries: (0..n)
                .map(|i| Entry::new(name, format!("{name}/{i}.png").into(), "r.png".into()))
                .collect(),
            weight,
        }
    }

    #[test]
    fn counts_follow_the_weights_and_keys_stay_unique() {
        let s = [source("a", 3, 0.75), source("b", 2, 0.25)];
        let m = mix(&s, Some(400)).unwrap();
        let a = m.iter().filter(|e| e.dataset == "a").count();
        assert_eq!((a, m.len() - a), (300, 100));
        // Every prefix is within one sample of the proportions.
        for n in 1..=400 {
            let got = m[..n].iter().filter(|e| e.dataset == "a").count() as f64;
            assert!((got - 0.75 * n as f64).abs() <= 1.0, "{n}");
        }
        let keys: std::collections::HashSet<&str> = m.iter().map(|e| e.key.as_str()).collect();
        assert_eq!(keys.len(), m.len());
        assert_eq!(
            mix(&s, Some(400)).unwrap(),
            m,
            "a pure function of its inputs"
        );
        assert_eq!(mix(&s, None).unwrap().len(), 5);
        assert!(parse_spec("a.jsonl:0").is_err() && parse_spec("a.jsonl").is_err());
        assert_eq!(parse_spec("c:/x.jsonl:2").unwrap().1, 2.0);
        assert!(mix(&[source("e", 0, 1.0)], None).is_err());
    }

    #[test]
    fn a_mixture_too_large_for_memory_is_refused_before_it_is_made() {
        let s = [source("a", 3, 1.0)];
        let max = (Limits::default().max_alloc / sample_bytes(&s) as u64) as usize;
        let err = mix(&s, Some(100_000_000)).unwrap_err().to_string();
        assert!(
            err.contains("--mix-samples 100000000") && err.contains(&format!("at most {max}")),
            "{err}"
        );
        assert!(mix(&s, Some(max + 1)).is_err());
        assert!(max > 1_000_000, "a large mixture still fits: {max}");
    }
}
