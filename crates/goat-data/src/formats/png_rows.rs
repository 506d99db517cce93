//! The rows of an 8-bit RGB or RGBA PNG down to a crop window's last, inflated and unfiltered
//! here rather than by the `png` crate, for [`super::image::decode_rgb8_window`].
//!
//! Why not the crate: it unfilters one row at a time, the whole width. A Paeth row is one long
//! dependency chain (each pixel waits for its left neighbour), so a row at a time runs at the
//! chain's latency; most PNGs of the field's datasets are Paeth-filtered (docs/python.md, "A
//! crop alone decodes its window only"). Here four rows are unfiltered at once as a wavefront:
//! row `k` of a group runs one pixel behind row `k − 1`, so the pixel above and the one above
//! left are already in a register, and the four chains overlap. Columns right of the window
//! are not unfiltered at all: every PNG filter (ISO/IEC 15948 §9.2, the W3C PNG specification
//! §9) predicts a byte from the pixel to its left, the one above and the one above left, never
//! from a column further right.
//!
//! The bytes are the same as the crate's: the same `fdeflate` decompressor with the crate's
//! settings (the Adler-32 checksum ignored, as the crate does by default; trailing data after
//! the rows not read), the filters computed exactly. The caller has already read the header
//! with the crate and checked the image data's chunks; anything unexpected here (a deflate
//! error, too few bytes, a filter type above 4) returns `None`, and the crate decodes the file
//! and reports it. Tests compare this with the crate on every filter mix, both layouts and
//! windows at the edges.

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

/// The RGB bytes (row-major, 3 per pixel) of the window `x0..x0+cw`, `y0..y0+ch` of a PNG of
/// `width` pixels whose raw (unexpanded) colour type is 8-bit RGB (`bpp` 3) or RGBA (`bpp` 4),
/// not interlaced; `bytes` is the whole file, its image data one run of whole `IDAT` chunks.
/// `None` on anything else and on any error.
pub(super) fn rgb_window(
    bytes: &[u8],
    width: usize,
    bpp: usize,
    (x0, y0): (usize, usize),
    (cw, ch): (usize, usize),
) -> Option<Vec<u8>> {
    if !(bpp == 3 || bpp == 4) || cw == 0 || ch == 0 || x0 + cw > width {
        return None;
    }
    let line = width.checked_mul(bpp)? + 1;
    let rows = y0 + ch;
    let need = rows.checked_mul(line)?;
    let data = image_data(bytes)?;
    let mut raw = vec![0u8; need + PAD];
    inflate(&data, &mut raw[..need])?;

    // Unfiltered rows, only the columns up to the window's right edge.
    let cols = x0 + cw;
    let stride = cols * bpp + PAD;
    let mut out = vec![0u8; rows * stride];
    let zero = vec![0u8; stride];
    let filter = |y: usize| raw[y * line];
    if (0..rows).any(|y| filter(y) > PAETH) {
        return None;
    }
    let mut y = 0;
    while y < rows {
        let group = y + 4 <= rows && (y..y + 4).any(|y| matches!(filter(y), AVG | PAETH));
        let (done, rest) = out.split_at_mut(y * stride);
        let prev: &[u8] = if y == 0 {
            &zero
        } else {
            &done[(y - 1) * stride..]
        };
        if group {
            let (o0, rest) = rest.split_at_mut(stride);
            let (o1, rest) = rest.split_at_mut(stride);
            let (o2, rest) = rest.split_at_mut(stride);
            let o3 = &mut rest[..stride];
            let f = [filter(y), filter(y + 1), filter(y + 2), filter(y + 3)];
            let r = |k: usize| &raw[(y + k) * line + 1..];
            let raws = [r(0), r(1), r(2), r(3)];
            let outs = [o0, o1, o2, o3];
            match (bpp, f == [PAETH; 4]) {
                (3, true) => wave::<3, false>(raws, outs, prev, f, cols),
                (3, false) => wave::<3, true>(raws, outs, prev, f, cols),
                (_, true) => wave::<4, false>(raws, outs, prev, f, cols),
                (_, false) => wave::<4, true>(raws, outs, prev, f, cols),
            }
            y += 4;
        } else {
            let nb = cols * bpp;
            let cur = &raw[y * line + 1..][..nb];
            row(filter(y), cur, &prev[..nb], &mut rest[..nb], bpp);
            y += 1;
        }
    }
    let mut rgb = Vec::with_capacity(cw * ch * 3);
    for y in y0..rows {
        let px = &out[y * stride + x0 * bpp..][..cw * bpp];
        if bpp == 3 {
            rgb.extend_from_slice(px);
        } else {
            px.chunks_exact(4)
                .for_each(|p| rgb.extend_from_slice(&p[..3]));
        }
    }
    Some(rgb)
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

/// Fills `out` from the zlib stream `data` as the `png` crate does (`fdeflate`, the Adler-32
/// checksum ignored, never told the input ended); `None` if the stream fails or ends first.
fn inflate(data: &[u8], out: &mut [u8]) -> Option<()> {
    let mut d = fdeflate::Decompressor::new();
    d.ignore_adler32();
    let (mut pos, mut filled) = (0, 0);
    while filled < out.len() {
        let (used, made) = d.read(&data[pos..], out, filled, false).ok()?;
        pos += used;
        filled += made;
        if filled < out.len() && (d.is_done() || (used == 0 && made == 0)) {
            return None;
        }
    }
    Some(())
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

/// Four rows' channels side by side, four 16-bit lanes per row (a pixel's bytes, the fourth
/// unused for RGB): what the wavefront computes in one step.
type Lanes = [i16; 16];

/// One row's pixel `x`, its four bytes widened.
#[inline(always)]
fn pixel<const BPP: usize>(row: &[u8], x: usize) -> [i16; 4] {
    let p = &row[x * BPP..x * BPP + 4];
    [p[0].into(), p[1].into(), p[2].into(), p[3].into()]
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
    mut out: [&mut [u8]; 4],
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
    let masks = [mask(SUB), mask(UP), mask(AVG), mask(PAETH)];
    let mut left: Lanes = [0; 16];
    let mut above_left: Lanes = [0; 16];
    let head = n.min(3);
    for t in 0..head {
        step::<BPP, MIXED, false>(
            t,
            n,
            &raw,
            &mut out,
            prev,
            &masks,
            &mut left,
            &mut above_left,
        );
    }
    for t in head..n {
        step::<BPP, MIXED, true>(
            t,
            n,
            &raw,
            &mut out,
            prev,
            &masks,
            &mut left,
            &mut above_left,
        );
    }
    for t in n.max(head)..n + 3 {
        step::<BPP, MIXED, false>(
            t,
            n,
            &raw,
            &mut out,
            prev,
            &masks,
            &mut left,
            &mut above_left,
        );
    }
}

/// Step `t` of [`wave`]; `FULL`: all four rows have a pixel at this step (`3 ≤ t < n`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn step<const BPP: usize, const MIXED: bool, const FULL: bool>(
    t: usize,
    n: usize,
    raw: &[&[u8]; 4],
    out: &mut [&mut [u8]; 4],
    prev: &[u8],
    masks: &[Lanes; 4],
    left: &mut Lanes,
    above_left: &mut Lanes,
) {
    let active = |k: usize| FULL || (t >= k && t - k < n);
    let mut above: Lanes = [0; 16];
    if active(0) {
        above[..4].copy_from_slice(&pixel::<BPP>(prev, t));
    }
    above[4..].copy_from_slice(&left[..12]);
    let mut x: Lanes = [0; 16];
    for k in 0..4 {
        if active(k) {
            x[4 * k..4 * k + 4].copy_from_slice(&pixel::<BPP>(raw[k], t - k));
        }
    }
    let mut o: Lanes = [0; 16];
    for i in 0..16 {
        let (a, b, c) = (left[i], above[i], above_left[i]);
        // Paeth without the three distances (as stb_image does it): with `lo`/`hi` the smaller
        // and larger of `a` and `b`, the nearest to `a + b − c` is `lo` when `hi ≤ 3c − (a+b)`,
        // `hi` when `3c − (a+b) ≤ lo`, else `c`; the same choice, ties included.
        let thresh = c * 3 - (a + b);
        let (lo, hi) = (a.min(b), a.max(b));
        let near = if hi <= thresh { lo } else { c };
        let mut pred = if thresh <= lo { hi } else { near };
        if MIXED {
            let [sub, up, avg, pae] = masks;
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
    for (k, row) in out.iter_mut().enumerate() {
        if active(k) {
            let at = (t - k) * BPP;
            let d = &mut row[at..at + 4];
            for j in 0..4 {
                d[j] = o[4 * k + j] as u8;
            }
        }
    }
    *left = o;
    *above_left = above;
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

    /// The wavefront against the one-row path, on every filter combination of four rows (and
    /// random ones), both pixel sizes, every width up to 9 and a long one.
    #[test]
    fn four_rows_at_once_equal_one_at_a_time() {
        let mut rnd = lcg(7);
        let mut combos: Vec<[u8; 4]> = Vec::new();
        for i in 0..625u32 {
            let f = [i % 5, i / 5 % 5, i / 25 % 5, i / 125 % 5].map(|v| v as u8);
            combos.push(f);
        }
        let mut checked = 0;
        for bpp in [3usize, 4] {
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
                    match (bpp, *f == [PAETH; 4]) {
                        (3, true) => wave::<3, false>(r, o, &prev, *f, n),
                        (3, false) => wave::<3, true>(r, o, &prev, *f, n),
                        (_, true) => wave::<4, false>(r, o, &prev, *f, n),
                        (_, false) => wave::<4, true>(r, o, &prev, *f, n),
                    }
                    for k in 0..4 {
                        assert_eq!(got[k][..nb], want[k][..nb], "bpp {bpp} n {n} f {f:?}");
                    }
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 2 * 10 * 625);
    }
}
