//! Integrity hashes of shards and of their samples (`docs/shards.md`): BLAKE3 by default (SIMD,
//! several GB/s on one core), SHA-256 for tools that only know it, or none. `index.json` records
//! the algorithm by name, so `verify` and `goat-validate` check with the one that wrote it.

use std::io::Write;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::io::hex;

/// A hash algorithm of shards and samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HashAlgorithm {
    /// BLAKE3, 256-bit (the default).
    #[default]
    Blake3,
    /// SHA-256 (what indexes written before BLAKE3 hold).
    Sha256,
    /// No hash: sizes only.
    None,
}

impl HashAlgorithm {
    /// The algorithm of an `index.json` that names none: it was written when SHA-256 was the
    /// only one.
    pub fn legacy() -> Self {
        HashAlgorithm::Sha256
    }

    /// Its name in `index.json` and messages.
    pub fn name(self) -> &'static str {
        match self {
            HashAlgorithm::Blake3 => "blake3",
            HashAlgorithm::Sha256 => "sha256",
            HashAlgorithm::None => "none",
        }
    }

    /// A new hasher.
    pub fn hasher(self) -> Hasher {
        match self {
            HashAlgorithm::Blake3 => Hasher::Blake3(Box::new(blake3::Hasher::new())),
            HashAlgorithm::Sha256 => Hasher::Sha256(Sha256::new()),
            HashAlgorithm::None => Hasher::None,
        }
    }

    /// The hex digest of `bytes` (`None` for [`HashAlgorithm::None`]).
    pub fn digest(self, bytes: &[u8]) -> Option<String> {
        let mut h = self.hasher();
        h.update(bytes);
        h.finish()
    }
}

/// A running hash of one of the algorithms.
pub enum Hasher {
    /// BLAKE3.
    Blake3(Box<blake3::Hasher>),
    /// SHA-256.
    Sha256(Sha256),
    /// Nothing.
    None,
}

impl Hasher {
    /// Adds bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        match self {
            Hasher::Blake3(h) => {
                h.update(bytes);
            }
            Hasher::Sha256(h) => h.update(bytes),
            Hasher::None => {}
        }
    }

    /// The hex digest so far (`None` without an algorithm).
    pub fn finish(&self) -> Option<String> {
        match self {
            Hasher::Blake3(h) => Some(h.finalize().to_hex().to_string()),
            Hasher::Sha256(h) => Some(hex(&h.clone().finalize())),
            Hasher::None => None,
        }
    }
}

/// The hash of one sample, checkable without its shard's other samples: over its members in
/// order, each as its name (`KEY.FIELD`), a 0 byte, its length as 8 little-endian bytes, and its
/// data (`docs/shards.md`, Random access).
pub fn sample_hash<'a>(
    algorithm: HashAlgorithm,
    members: impl IntoIterator<Item = (&'a str, &'a [u8])>,
) -> Option<String> {
    let mut h = algorithm.hasher();
    for (name, data) in members {
        h.update(name.as_bytes());
        h.update(&[0]);
        h.update(&(data.len() as u64).to_le_bytes());
        h.update(data);
    }
    h.finish()
}

/// The length and hash of the file at `path`, read in 1 MiB pieces (a shard may be larger than
/// memory); `None` as the hash without an algorithm. A symbolic link or anything but a regular
/// file is refused: the files hashed here are the run's own outputs.
pub fn hash_file(
    algorithm: HashAlgorithm,
    path: &std::path::Path,
) -> std::io::Result<(u64, Option<String>)> {
    use std::io::Read;
    if !std::fs::symlink_metadata(path)?.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    let mut file = std::fs::File::open(path)?;
    if algorithm == HashAlgorithm::None {
        return Ok((file.metadata()?.len(), None));
    }
    let mut h = algorithm.hasher();
    let (mut buf, mut len) = (vec![0u8; 1 << 20], 0u64);
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            return Ok((len, h.finish()));
        }
        h.update(&buf[..n]);
        len += n as u64;
    }
}

/// A writer that hashes and counts what passes through it.
pub(crate) struct HashingWriter<W: Write> {
    pub inner: W,
    pub hash: Hasher,
    /// Bytes written so far (the position in the file).
    pub bytes: u64,
}

impl<W: Write> Write for HashingWriter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digests_are_the_published_ones() {
        // The empty input's digests (BLAKE3 and SHA-256 specifications' test vectors).
        assert_eq!(
            HashAlgorithm::Blake3.digest(b"").unwrap(),
            "af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262"
        );
        assert_eq!(
            HashAlgorithm::Sha256.digest(b"").unwrap(),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(HashAlgorithm::None.digest(b"x"), None);
        let a = sample_hash(HashAlgorithm::Blake3, [("k.a", &b"1"[..]), ("k.b", b"23")]);
        let b = sample_hash(HashAlgorithm::Blake3, [("k.a", &b"12"[..]), ("k.b", b"3")]);
        assert_ne!(a, b, "member boundaries are part of the hash");
    }
}
