//! The rows of a PNG whose stored pixels are 1 to 4 bytes (8-bit grey, grey-alpha, RGB, RGBA;
//! 16-bit grey), inflated and unfiltered here rather than by the `png` crate: a crop window's
//! rows for [`super::image::decode_rgb8_window`], whole images for [`super::image::decode_rgb8`]
//! and for every map codec's row loop (`png_io`).
//!
//! Why not the crate: it unfilters one row at a time, the whole width. A Paeth or Average row
//! is one long dependency chain (each pixel waits for its left neighbour), so a row at a time
//! runs at the chain's latency; such rows are common (goat-synth's images are all Paeth,
//! Middlebury's mostly Paeth and Average; KITTI's are Sub). Here a group of four rows with an
//! Average or Paeth row among them is unfiltered at once as a wavefront: row `k` runs one pixel
//! behind row `k − 1`, so the pixel above and the one above left are already in a register,
//! and the four chains overlap. Other rows go one at a time, a Sub row as a running sum a
//! block of pixels at a time. Columns right of a window are not unfiltered at all: every PNG
//! filter (ISO/IEC 15948 §9.2, the W3C PNG specification §9) predicts a byte from the pixel to
//! its left, the one above and the one above left, never from a column further right.
//!
//! The bytes are the same as the crate's: the same `fdeflate` decompressor with the crate's
//! settings (the Adler-32 checksum ignored, as the crate does by default), the filters computed
//! exactly. The caller has already read the header with the crate and checked the image data's
//! chunks ([`idat_intact`]); anything unexpected here (a deflate error, too few bytes, a filter
//! type above 4) ends in [`Outcome::Declined`], and the crate reads the rest and reports it.
//! Memory: the inflated stream's last 32 KiB and a few rows. Tests compare this with the crate
//! on every filter mix, five layouts, damaged streams and windows at the edges.

use std::borrow::Cow;

use multiversion::multiversion;

/// Filter types (the first byte of each row).
const NONE: u8 = 0;
const SUB: u8 = 1;
const UP: u8 = 2;
const AVG: u8 = 3;
const PAETH: u8 = 4;

/// Bytes past a row's last pixel that the kernels may read or write (a pixel is moved as four
/// bytes even when it has three).
const PAD: usize = 4;

/// How [`for_each_row`] ended.
#[derive(Debug)]
pub(super) enum Outcome<E> {
    /// Every row was handed over.
    Done,
    /// The handler refused row `row`: its error.
    Refused {
        /// The row refused (rows before it were handed over).
        row: usize,
        /// The handler's error.
        error: E,
    },
    /// Something this path does not take (a deflate error, too few bytes, a filter type above
    /// 4): the first `delivered` rows were handed over, the rest are the `png` crate's to read
    /// (and its error to report).
    Declined {
        /// Rows handed over before.
        delivered: usize,
    },
}

/// Hands `f` rows `0..rows` of a non-interlaced PNG whose stored pixels are `bpp` bytes (1 to
/// 4: 8-bit grey, grey-alpha or 16-bit grey, RGB, RGBA), top first, each unfiltered up to its
/// first `cols` pixels (`cols·bpp` bytes). `bytes` is the whole file; the caller has read its
/// header with the `png` crate and checked its image data's chunks ([`idat_intact`]). Memory:
/// the inflated stream's last 32 KiB and a few rows.
pub(super) fn for_each_row<E>(
    bytes: &[u8],
    (width, bpp): (usize, usize),
    (cols, rows): (usize, usize),
    mut f: impl FnMut(&[u8]) -> Result<(), E>,
) -> Outcome<E> {
    let declined = |delivered| Outcome::Declined { delivered };
    let Some(line) = width.checked_mul(bpp).map(|b| b + 1) else {
        return declined(0);
    };
    if !(1..=4).contains(&bpp) || cols > width {
        return declined(0);
    }
    let Some(mut z) = image_data(bytes).and_then(|data| Inflater::new(data, line, rows)) else {
        return declined(0);
    };
    let stride = cols * bpp + PAD;
    let nb = cols * bpp;
    // The row above the group first, then the group's (at most four).
    let mut out = vec![0u8; 5 * stride];
    let mut y = 0;
    while y < rows {
        let n = (rows - y).min(4);
        if z.ensure(n * line).is_none() {
            return declined(y);
        }
        let filter = |k: usize| z.buf[z.start + k * line];
        if (0..n).any(|k| filter(k) > PAETH) {
            return declined(y);
        }
        let f4 = [0, 1, 2, 3].map(|k| if k < n { filter(k) } else { NONE });
        let (prev, group) = out.split_at_mut(stride);
        let raw = |k: usize| &z.buf[z.start + k * line + 1..];
        let g = if n == 4 && f4.iter().any(|&t| matches!(t, AVG | PAETH)) {
            let (o0, rest) = group.split_at_mut(stride);
            let (o1, rest) = rest.split_at_mut(stride);
            let (o2, o3) = rest.split_at_mut(stride);
            let raws = [raw(0), raw(1), raw(2), raw(3)];
            four_rows(bpp, raws, [o0, o1, o2, o3], prev, f4, cols);
            4
        } else {
            let (cur, above, to) = (&raw(0)[..nb], &prev[..nb], &mut group[..nb]);
            match (f4[0], bpp) {
                (SUB, 1) => sub::<1>(cur, to),
                (SUB, 2) => sub::<2>(cur, to),
                (SUB, 3) => sub::<3>(cur, to),
                (SUB, _) => sub::<4>(cur, to),
                (f, _) => row(f, cur, above, to, bpp),
            }
            1
        };
        for k in 0..g {
            if let Err(error) = f(&group[k * stride..][..nb]) {
                return Outcome::Refused { row: y + k, error };
            }
        }
        out.copy_within(g * stride..(g + 1) * stride, 0);
        z.start += g * line;
        y += g;
    }
    Outcome::Done
}

/// The RGB bytes (row-major, 3 per pixel) of the window `x0..x0+cw`, `y0..y0+ch` of a PNG of
/// `width` pixels stored as 8-bit RGB (`bpp` 3) or RGBA (`bpp` 4), not interlaced, its image
/// data checked ([`idat_intact`]); `None` where [`for_each_row`] declines.
pub(super) fn rgb_window(
    bytes: &[u8],
    (width, bpp): (usize, usize),
    (x0, y0): (usize, usize),
    (cw, ch): (usize, usize),
) -> Option<Vec<u8>> {
    if !(bpp == 3 || bpp == 4) || x0 + cw > width {
        return None;
    }
    let mut rgb = Vec::with_capacity(cw * ch * 3);
    let mut y = 0;
    let rows = for_each_row(bytes, (width, bpp), (x0 + cw, y0 + ch), |row| {
        if y >= y0 {
            let px = &row[x0 * bpp..];
            if bpp == 3 {
                rgb.extend_from_slice(&px[..cw * 3]);
            } else {
                px.chunks_exact(4)
                    .for_each(|p| rgb.extend_from_slice(&p[..3]));
            }
        }
        y += 1;
        Ok::<(), ()>(())
    });
    matches!(rows, Outcome::Done).then_some(rgb)
}

/// Whether a PNG's image data is one run of whole `IDAT` chunks with their checksums right,
/// followed by a chunk header (what the whole decode reads to finish), and no `IDAT` comes
/// after the run (up to `IEND` or where the chunks stop being whole): what the `png` crate
/// checks of the chunks on its way through the rows, and what a decode that stops before the
/// last row still checks. The crate reads the image data up to the end of the first run only,
/// so data that a later run holds, or a run that ends before the rows do, is its to refuse.
pub(super) fn idat_intact(bytes: &[u8]) -> bool {
    let mut p = bytes.get(8..).unwrap_or_default();
    // 0: before the run, 1: in it, 2: after it.
    let mut run = 0u8;
    while p.len() >= 8 {
        let len = u32::from_be_bytes([p[0], p[1], p[2], p[3]]) as usize;
        let kind = &p[4..8];
        match (kind == b"IDAT", run) {
            (true, 2) => return false,
            (true, _) => run = 1,
            (false, 1) => run = 2,
            (false, _) => {}
        }
        if kind == b"IEND" {
            break;
        }
        let Some(chunk) = len.checked_add(12).and_then(|n| p.get(..n)) else {
            // A chunk cut short: inside the run the decode needs it, after it not.
            return run == 2;
        };
        if kind == b"IDAT" {
            let stored = u32::from_be_bytes(chunk[8 + len..].try_into().expect("4 bytes"));
            let mut crc = flate2::Crc::new();
            crc.update(&chunk[4..8 + len]);
            if crc.sum() != stored {
                return false;
            }
        }
        p = &p[12 + len..];
    }
    run == 2
}

/// The data of the file's first run of `IDAT` chunks, borrowed when the run is one chunk.
fn image_data(bytes: &[u8]) -> Option<Cow<'_, [u8]>> {
    let mut p = bytes.get(8..)?;
    let mut parts: Vec<&[u8]> = Vec::new();
    while p.len() >= 12 {
        let len = u32::from_be_bytes(p[..4].try_into().ok()?) as usize;
        let kind = &p[4..8];
        let data = p.get(8..8usize.checked_add(len)?)?;
        if kind == b"IDAT" {
            parts.push(data);
        } else if !parts.is_empty() {
            break;
        }
        p = p.get(12 + len..)?;
    }
    match parts.as_slice() {
        [] => None,
        [one] => Some(Cow::Borrowed(one)),
        many => Some(Cow::Owned(many.concat())),
    }
}

/// How much inflated data `fdeflate` needs before the position it writes at (the deflate
/// window; the `png` crate keeps as much).
const LOOKBACK: usize = 32 * 1024;

/// The zlib stream of the image data inflated as the `png` crate does it (`fdeflate`, the
/// Adler-32 checksum ignored, never told the input ended), into a buffer that keeps the last
/// [`LOOKBACK`] bytes and the rows not yet taken.
struct Inflater<'a> {
    data: Cow<'a, [u8]>,
    pos: usize,
    d: fdeflate::Decompressor,
    /// `buf[start..filled]`: inflated, not taken; `PAD` bytes past the end always there.
    buf: Vec<u8>,
    start: usize,
    filled: usize,
}

impl<'a> Inflater<'a> {
    /// Room for the lookback and eight rows of `line` bytes (all `rows` if fewer).
    fn new(data: Cow<'a, [u8]>, line: usize, rows: usize) -> Option<Self> {
        let all = line.checked_mul(rows)?;
        let size = all.min(LOOKBACK.checked_add(line.checked_mul(8)?)?);
        let mut d = fdeflate::Decompressor::new();
        d.ignore_adler32();
        Some(Self {
            data,
            pos: 0,
            d,
            buf: vec![0; size + PAD],
            start: 0,
            filled: 0,
        })
    }

    /// Makes `buf[start..start + n]` inflated; `None` if the stream fails or ends first.
    fn ensure(&mut self, n: usize) -> Option<()> {
        if self.start + n + PAD > self.buf.len() {
            let from = self.start.saturating_sub(LOOKBACK);
            self.buf.copy_within(from..self.filled, 0);
            self.start -= from;
            self.filled -= from;
            if self.start + n + PAD > self.buf.len() {
                self.buf.resize(self.start + n + PAD, 0);
            }
        }
        let end = self.buf.len() - PAD;
        while self.filled < self.start + n {
            let out = &mut self.buf[..end];
            let (used, made) = self
                .d
                .read(&self.data[self.pos..], out, self.filled, false)
                .ok()?;
            self.pos += used;
            self.filled += made;
            if self.filled < self.start + n && (self.d.is_done() || (used == 0 && made == 0)) {
                return None;
            }
        }
        Some(())
    }
}

/// The PNG specification's Paeth predictor (§9.4): the one of `a` (left), `b` (above), `c`
/// (above left) nearest to `a + b − c`, ties in that order.
fn paeth(a: u8, b: u8, c: u8) -> u8 {
    let (ia, ib, ic) = (i16::from(a), i16::from(b), i16::from(c));
    let p = ia + ib - ic;
    let (pa, pb, pc) = ((p - ia).abs(), (p - ib).abs(), (p - ic).abs());
    if pa <= pb && pa <= pc {
        a
    } else if pb <= pc {
        b
    } else {
        c
    }
}

/// Unfilters one row (`cur`, `prev` and `out` of the same length) with filter `f`.
fn row(f: u8, cur: &[u8], prev: &[u8], out: &mut [u8], bpp: usize) {
    match f {
        NONE => out.copy_from_slice(cur),
        SUB => {
            out[..bpp].copy_from_slice(&cur[..bpp]);
            for i in bpp..out.len() {
                out[i] = cur[i].wrapping_add(out[i - bpp]);
            }
        }
        UP => {
            for ((o, &x), &b) in out.iter_mut().zip(cur).zip(prev) {
                *o = x.wrapping_add(b);
            }
        }
        AVG => {
            for i in 0..out.len() {
                let a = if i >= bpp { u16::from(out[i - bpp]) } else { 0 };
                out[i] = cur[i].wrapping_add(((a + u16::from(prev[i])) >> 1) as u8);
            }
        }
        _ => {
            for i in 0..out.len() {
                let (a, c) = if i >= bpp {
                    (out[i - bpp], prev[i - bpp])
                } else {
                    (0, 0)
                };
                out[i] = cur[i].wrapping_add(paeth(a, prev[i], c));
            }
        }
    }
}

/// [`row`]'s Sub filter, a running sum of the pixels (each byte modulo 256), `16 / BPP`
/// pixels at a time: within a block the sum is three shifted additions (by 1, 2, 4 pixels;
/// 8 too for one-byte pixels), and the block's last pixel carries into the next, one addition
/// on the chain where the plain loop has one per byte.
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma", "x86_64+sse4.1"))]
fn sub<const BPP: usize>(cur: &[u8], out: &mut [u8]) {
    let block = 16 / BPP * BPP;
    let mut carry = [0u8; 16];
    let (mut cs, mut os) = (cur.chunks_exact(block), out.chunks_exact_mut(block));
    for (c, o) in (&mut cs).zip(&mut os) {
        let mut v = [0u8; 16];
        v[..block].copy_from_slice(c);
        let mut shift = BPP;
        while shift < block {
            let prev = v;
            for j in shift..16 {
                v[j] = v[j].wrapping_add(prev[j - shift]);
            }
            shift *= 2;
        }
        for j in 0..16 {
            v[j] = v[j].wrapping_add(carry[j]);
        }
        o.copy_from_slice(&v[..block]);
        carry = std::array::from_fn(|j| v[block - BPP + j % BPP]);
    }
    let (c, o) = (cs.remainder(), os.into_remainder());
    let mut left = [0u8; 4];
    left[..BPP].copy_from_slice(&carry[..BPP]);
    for (i, (o, &x)) in o.iter_mut().zip(c).enumerate() {
        *o = x.wrapping_add(left[i % BPP]);
        left[i % BPP] = *o;
    }
}

/// Four rows' channels side by side, four 16-bit lanes per row (a pixel's bytes, the fourth
/// unused for RGB): what the wavefront computes in one step.
type Lanes = [i16; 16];

/// One row's pixel `x`, its four bytes widened.
#[inline(always)]
fn pixel<const BPP: usize>(row: &[u8], x: usize) -> [i16; 4] {
    let p = &row[x * BPP..x * BPP + 4];
    [p[0].into(), p[1].into(), p[2].into(), p[3].into()]
}

/// [`wave`] of `bpp`-byte pixels, its Paeth-only form where all four rows are Paeth.
fn four_rows(bpp: usize, raw: [&[u8]; 4], out: [&mut [u8]; 4], prev: &[u8], f: [u8; 4], n: usize) {
    match (bpp, f == [PAETH; 4]) {
        (1, true) => wave::<1, false>(raw, out, prev, f, n),
        (1, false) => wave::<1, true>(raw, out, prev, f, n),
        (2, true) => wave::<2, false>(raw, out, prev, f, n),
        (2, false) => wave::<2, true>(raw, out, prev, f, n),
        (3, true) => wave::<3, false>(raw, out, prev, f, n),
        (3, false) => wave::<3, true>(raw, out, prev, f, n),
        (_, true) => wave::<4, false>(raw, out, prev, f, n),
        (_, false) => wave::<4, true>(raw, out, prev, f, n),
    }
}

/// Unfilters four consecutive rows, filter `f[k]` for row `k`, their first `n` pixels:
/// `raw[k]` the row's filtered bytes (after its filter byte, at least `PAD` bytes past the
/// last pixel readable), `out[k]` where it goes (as long, the same), `prev` the unfiltered row
/// above the first. Step `t` computes pixel `t − k` of row `k`, so a row's left neighbour is
/// the step before's result in its own lanes and the pixel above it the step before's in the
/// lanes of the row above. `MIXED`: the rows' filters are not all Paeth.
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma", "x86_64+sse4.1"))]
fn wave<const BPP: usize, const MIXED: bool>(
    raw: [&[u8]; 4],
    out: [&mut [u8]; 4],
    prev: &[u8],
    f: [u8; 4],
    n: usize,
) {
    // Per-lane masks of each row's filter (all ones where it applies).
    let mask = |t: u8| -> Lanes {
        let mut m = [0; 16];
        for k in 0..4 {
            if f[k] == t {
                m[4 * k..4 * k + 4].fill(-1);
            }
        }
        m
    };
    let mut w = Wave {
        raw,
        out,
        prev,
        masks: [mask(SUB), mask(UP), mask(AVG), mask(PAETH)],
        n,
        left: [0; 16],
        above_left: [0; 16],
    };
    let head = n.min(3);
    for t in 0..head {
        w.step::<BPP, MIXED, false>(t);
    }
    for t in head..n {
        w.step::<BPP, MIXED, true>(t);
    }
    for t in n.max(head)..n + 3 {
        w.step::<BPP, MIXED, false>(t);
    }
}

/// The rows and state of one [`wave`].
struct Wave<'r, 'o> {
    raw: [&'r [u8]; 4],
    out: [&'o mut [u8]; 4],
    prev: &'r [u8],
    /// Lanes of the rows filtered by Sub, Up, Average, Paeth.
    masks: [Lanes; 4],
    /// Pixels per row.
    n: usize,
    /// The last step's results: each row's left neighbour, and the pixel above the next row's.
    left: Lanes,
    /// The last step's pixels above: each row's pixel above left.
    above_left: Lanes,
}

impl Wave<'_, '_> {
    /// Step `t`; `FULL`: all four rows have a pixel at this step (`3 ≤ t < n`).
    #[inline(always)]
    fn step<const BPP: usize, const MIXED: bool, const FULL: bool>(&mut self, t: usize) {
        let n = self.n;
        let active = |k: usize| FULL || (t >= k && t - k < n);
        let (left, above_left) = (self.left, self.above_left);
        let mut above: Lanes = [0; 16];
        if active(0) {
            above[..4].copy_from_slice(&pixel::<BPP>(self.prev, t));
        }
        above[4..].copy_from_slice(&left[..12]);
        let mut x: Lanes = [0; 16];
        for k in 0..4 {
            if active(k) {
                x[4 * k..4 * k + 4].copy_from_slice(&pixel::<BPP>(self.raw[k], t - k));
            }
        }
        let mut o: Lanes = [0; 16];
        for i in 0..16 {
            let (a, b, c) = (left[i], above[i], above_left[i]);
            // Paeth without the three distances (as stb_image does it): with `lo`/`hi` the
            // smaller and larger of `a` and `b`, the nearest to `a + b − c` is `lo` when
            // `hi ≤ 3c − (a+b)`, `hi` when `3c − (a+b) ≤ lo`, else `c`; the same choice, ties
            // included.
            let thresh = c * 3 - (a + b);
            let (lo, hi) = (a.min(b), a.max(b));
            let near = if hi <= thresh { lo } else { c };
            let mut pred = if thresh <= lo { hi } else { near };
            if MIXED {
                let [sub, up, avg, pae] = &self.masks;
                pred = (pred & pae[i]) | (a & sub[i]) | (b & up[i]) | (((a + b) >> 1) & avg[i]);
            }
            o[i] = (x[i] + pred) & 0xff;
        }
        if !FULL {
            // Rows not started yet keep a zero left and above-left for their first pixel.
            for k in 1..4 {
                if t < k {
                    o[4 * k..4 * k + 4].fill(0);
                    above[4 * k..4 * k + 4].fill(0);
                }
            }
        }
        for (k, row) in self.out.iter_mut().enumerate() {
            if active(k) {
                let at = (t - k) * BPP;
                let d = &mut row[at..at + 4];
                for j in 0..4 {
                    d[j] = o[4 * k + j] as u8;
                }
            }
        }
        self.left = o;
        self.above_left = above;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: u64) -> impl FnMut() -> u64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            s >> 33
        }
    }

    #[test]
    fn the_blockwise_sub_is_the_bytewise_one() {
        let mut rnd = lcg(3);
        let mut checked = 0;
        for bpp in 1..=4 {
            for pixels in 0..80 {
                let n = pixels * bpp;
                let cur: Vec<u8> = (0..n).map(|_| rnd() as u8).collect();
                let mut want = vec![0u8; n];
                if n > 0 {
                    row(SUB, &cur, &vec![0; n], &mut want, bpp);
                }
                let mut got = vec![0u8; n];
                match bpp {
                    1 => sub::<1>(&cur, &mut got),
                    2 => sub::<2>(&cur, &mut got),
                    3 => sub::<3>(&cur, &mut got),
                    _ => sub::<4>(&cur, &mut got),
                }
                assert_eq!(got, want, "bpp {bpp} pixels {pixels}");
                checked += 1;
            }
        }
        assert_eq!(checked, 4 * 80);
    }

    #[test]
    fn the_shortcut_paeth_is_the_specifications_for_every_byte_triple() {
        for a in 0..=255u8 {
            for b in 0..=255u8 {
                for c in 0..=255u8 {
                    let (ia, ib, ic) = (i16::from(a), i16::from(b), i16::from(c));
                    let thresh = ic * 3 - (ia + ib);
                    let (lo, hi) = (ia.min(ib), ia.max(ib));
                    let near = if hi <= thresh { lo } else { ic };
                    let pred = if thresh <= lo { hi } else { near };
                    assert_eq!(pred as u8, paeth(a, b, c), "a {a} b {b} c {c}");
                }
            }
        }
    }

    /// The wavefront against the one-row path, on every filter combination of four rows, every
    /// pixel size, every width up to 9 and a long one.
    #[test]
    fn four_rows_at_once_equal_one_at_a_time() {
        let mut rnd = lcg(7);
        let mut combos: Vec<[u8; 4]> = Vec::new();
        for i in 0..625u32 {
            let f = [i % 5, i / 5 % 5, i / 25 % 5, i / 125 % 5].map(|v| v as u8);
            combos.push(f);
        }
        let mut checked = 0;
        for bpp in [1usize, 2, 3, 4] {
            for n in (1..10).chain([97]) {
                for f in &combos {
                    let nb = n * bpp;
                    let stride = nb + PAD;
                    let raws: Vec<Vec<u8>> = (0..4)
                        .map(|_| (0..stride).map(|_| rnd() as u8).collect())
                        .collect();
                    let prev: Vec<u8> = (0..stride).map(|_| rnd() as u8).collect();
                    let mut want = vec![vec![0u8; stride]; 4];
                    for k in 0..4 {
                        let (done, rest) = want.split_at_mut(k);
                        let above = if k == 0 { &prev } else { &done[k - 1] };
                        row(f[k], &raws[k][..nb], &above[..nb], &mut rest[0][..nb], bpp);
                    }
                    let mut got = vec![vec![0u8; stride]; 4];
                    let [g0, g1, g2, g3] = &mut got[..] else {
                        unreachable!()
                    };
                    let r = [&raws[0][..], &raws[1][..], &raws[2][..], &raws[3][..]];
                    let o = [&mut g0[..], &mut g1[..], &mut g2[..], &mut g3[..]];
                    four_rows(bpp, r, o, &prev, *f, n);
                    for k in 0..4 {
                        assert_eq!(got[k][..nb], want[k][..nb], "bpp {bpp} n {n} f {f:?}");
                    }
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 4 * 10 * 625);
    }
}
