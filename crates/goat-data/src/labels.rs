//! Per-pixel occlusion labels and the masks derived from them.
//!
//! A label says what happens to a pixel's match in the other view. Binary occlusion masks and
//! Middlebury-style masks (255 visible, 128 occluded, 0 unknown) are both views of a
//! [`LabelMap`], so the conventions can never drift apart.

use crate::disparity::Mask;

/// What happens to a pixel's match in the other view.
///
/// The values are chosen so that bit 1 is set exactly for the labels that
/// [`Label::is_occluded`]; `formats::encode_occlusion` turns eight labels at a time into mask
/// bytes with that.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Label {
    /// No ground truth at this pixel.
    Unknown = 0,
    /// The match is seen in the other view.
    Visible = 1,
    /// The match falls inside the other image but a nearer surface hides it.
    Occluded = 2,
    /// The match falls outside the other image.
    OutOfView = 3,
}

impl Label {
    /// Every label, each at the index of its value (`Label::ALL[l as usize] == l`): the codes
    /// under which [`crate::LrCheck::run_rows_coded`] writes the labels themselves, and with
    /// `.map(f)` those of any per-label value (`Label::ALL.map(Label::is_occluded)`, a mask).
    pub const ALL: [Label; 4] = [
        Label::Unknown,
        Label::Visible,
        Label::Occluded,
        Label::OutOfView,
    ];

    /// Middlebury `mask0nocc.png` grey level: 255 visible, 128 occluded or out of view, 0 unknown.
    pub fn middlebury_level(self) -> u8 {
        match self {
            Label::Visible => 255,
            Label::Occluded | Label::OutOfView => 128,
            Label::Unknown => 0,
        }
    }

    /// The grey level of goat-synth's label PNGs: 255 visible, 128 occluded, 64 out of view,
    /// 0 unknown. Distinct from Middlebury's so the two kinds of occlusion can be told apart.
    pub fn label_level(self) -> u8 {
        match self {
            Label::Visible => 255,
            Label::Occluded => 128,
            Label::OutOfView => 64,
            Label::Unknown => 0,
        }
    }

    /// Whether the match is not seen in the other view (occluded or out of view).
    pub fn is_occluded(self) -> bool {
        matches!(self, Label::Occluded | Label::OutOfView)
    }
}

/// A dense, row-major map of [`Label`]s.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelMap {
    width: usize,
    height: usize,
    data: Vec<Label>,
}

impl LabelMap {
    crate::disparity::grid!(
        "labels",
        Label,
        "Builds a label map; fails unless `data.len() == width * height`.",
        "Row-major labels."
    );

    /// The labels, row-major, giving up the map.
    pub fn into_data(self) -> Vec<Label> {
        self.data
    }

    /// Number of pixels with label `l`.
    pub fn count(&self, l: Label) -> usize {
        self.data.iter().filter(|&&v| v == l).count()
    }

    /// Binary occlusion mask: true where the match is occluded or out of view.
    pub fn occlusion_mask(&self) -> Mask {
        let data = self.data.iter().map(|l| l.is_occluded()).collect();
        Mask::new(self.width, self.height, data).expect("same dimensions")
    }

    /// Middlebury grey levels (255 visible, 128 occluded, 0 unknown), row-major.
    pub fn middlebury_levels(&self) -> Vec<u8> {
        self.data.iter().map(|l| l.middlebury_level()).collect()
    }

    /// goat-synth label grey levels (see [`Label::label_level`]), row-major.
    pub fn label_levels(&self) -> Vec<u8> {
        self.data.iter().map(|l| l.label_level()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bit_one_of_a_label_is_whether_it_is_occluded() {
        for l in [
            Label::Unknown,
            Label::Visible,
            Label::Occluded,
            Label::OutOfView,
        ] {
            assert_eq!((l as u8 >> 1) & 1 == 1, l.is_occluded(), "{l:?}");
        }
    }
}
