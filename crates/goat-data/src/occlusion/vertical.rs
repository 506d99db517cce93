//! The left-right check with vertical disparity: Middlebury 2014's imperfectly rectified scenes
//! ship `disp0GTy.pfm` / `disp1GTy.pfm`, the row offset of each pixel's match, and the SDK's
//! `computemask` (`MiddEval3/code/computemask.cpp`, 5/12/2014 "added ydisps"; summarised in
//! `docs/conventions.md`) takes it into the check: a pixel `(x, y)` of the view labelled, with
//! disparity `d` and vertical disparity `dy`, matches `(x ∓ d, round(y + dy))` of the other view
//! (the row rounded half away from zero, as C's `round`); a row outside the image is out of
//! view. Everything else is the check's own knobs. A pixel with a disparity but no vertical
//! disparity (`dy` not finite) is out of view, as in computemask, where `round(y + inf)` leaves
//! the image and the pixel stays occluded.

use super::{round_half_away, LrCheck, Sample, Side};
use crate::disparity::DisparityMap;
use crate::error::{Error, Result};
use crate::labels::{Label, LabelMap};

impl LrCheck {
    /// Labels of both views with vertical disparity maps of the left view (`left_y`) and of the
    /// right view (`right_y`), each the size of the disparity maps.
    pub fn run_vertical(
        &self,
        left: &DisparityMap,
        right: &DisparityMap,
        left_y: &DisparityMap,
        right_y: &DisparityMap,
    ) -> Result<(LabelMap, LabelMap)> {
        let size = (left.width(), left.height());
        for (name, m) in [
            ("right", right),
            ("left vertical", left_y),
            ("right vertical", right_y),
        ] {
            if (m.width(), m.height()) != size {
                return Err(Error::config(
                    "lr-check",
                    format!(
                        "left disparity is {}x{} but the {name} map is {}x{}",
                        size.0,
                        size.1,
                        m.width(),
                        m.height()
                    ),
                ));
            }
        }
        Ok((
            self.label_vertical(left, left_y, right, Side::Left),
            self.label_vertical(right, right_y, left, Side::Right),
        ))
    }

    fn label_vertical(
        &self,
        src: &DisparityMap,
        src_y: &DisparityMap,
        dst: &DisparityMap,
        side: Side,
    ) -> LabelMap {
        let (w, h) = (src.width(), src.height());
        let (wf, sttr) = (w as f64, self.boundary == super::Boundary::Sttr);
        let unknown_target = self.unknown_target.label();
        let mut out = vec![Label::Unknown; w * h];
        for y in 0..h {
            for x in 0..w {
                let raw = src.get(x, y);
                let d = if raw.is_finite() { raw } else { 0.0 };
                let target = match side {
                    Side::Left => x as f64 - f64::from(d),
                    Side::Right => x as f64 + f64::from(d),
                };
                let sttr_out = sttr
                    && match side {
                        Side::Left => target <= 0.0,
                        Side::Right => target >= wf,
                    };
                let dy = src_y.get(x, y);
                let ty = if dy.is_finite() {
                    round_half_away(y as f64 + f64::from(dy))
                } else {
                    -1
                };
                out[y * w + x] = if sttr_out {
                    Label::OutOfView
                } else if self.known(raw).is_none() {
                    Label::Unknown
                } else if ty < 0 || ty >= h as i64 {
                    Label::OutOfView
                } else {
                    match self.sample(dst.row(ty as usize), target, w) {
                        Sample::OutOfView => Label::OutOfView,
                        Sample::Unknown => unknown_target,
                        Sample::Value(v) => self.consistency(raw, v),
                    }
                };
            }
        }
        LabelMap::new(w, h, out).expect("same dimensions")
    }
}

#[cfg(test)]
mod tests {
    use super::super::Convention;
    use super::*;

    #[test]
    fn zero_vertical_disparity_is_the_plain_check_and_an_offset_moves_the_match() {
        let l = DisparityMap::new(4, 2, vec![1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0]).unwrap();
        let r = DisparityMap::new(4, 2, vec![1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0]).unwrap();
        let zero = DisparityMap::filled(4, 2, 0.0);
        for c in [Convention::Middlebury, Convention::Sttr] {
            let check = c.check();
            assert_eq!(
                check.run_vertical(&l, &r, &zero, &zero).unwrap(),
                check.run(&l, &r).unwrap(),
                "{c:?}"
            );
        }
        // Row 0 of the left view matching row 1 of the right (dy = +0.6 rounds to 1): the
        // right's 2 px against the left's 1 px is inconsistent at Middlebury's threshold.
        let down = DisparityMap::new(4, 2, vec![0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6]).unwrap();
        let check = Convention::Middlebury.check();
        let (ll, _) = check.run_vertical(&l, &r, &down, &zero).unwrap();
        assert_eq!(ll.get(2, 0), Label::Occluded);
        assert_eq!(ll.get(2, 1), Label::OutOfView, "row 2 is outside the image");
        let (plain, _) = check.run(&l, &r).unwrap();
        assert_eq!(plain.get(2, 0), Label::Visible);
        // A size mismatch is an error naming both sizes.
        let small = DisparityMap::filled(3, 2, 0.0);
        let e = check.run_vertical(&l, &r, &small, &zero).unwrap_err();
        assert!(e.message().contains("3x2"), "{e}");
    }
}
