"""What a family's parity script adds up over the files it compares and prints last (one home for
the totals and the verdict the `*_compare.py` scripts share; docs/parity.md)."""

import numpy as np


class Tally:
    """Files compared, pixels valid in both readings, the largest relative difference, and the
    pixels whose validity the two readings disagree on."""

    def __init__(self, theirs, allowed):
        """`theirs` names the other reading in the lines printed; `allowed` is the largest
        relative difference that passes."""
        self.theirs, self.allowed = theirs, allowed
        self.files, self.pixels, self.worst, self.validity = 0, 0, 0.0, 0

    def file(self, path, ours, theirs, both, validity, detail):
        """Adds one file and prints its line: `ours` and `theirs` compared where `both` is
        true, relative to `theirs`; `validity` pixels on which the two validities disagree;
        `detail` what the family's script adds to the line."""
        rel = np.abs(ours[both] - theirs[both]) / np.maximum(np.abs(theirs[both]), 1e-12)
        diff = float(rel.max()) if both.any() else 0.0
        self.files += 1
        self.pixels += int(both.sum())
        self.worst = max(self.worst, diff)
        self.validity += validity
        print(f"{path}: {int(both.sum())} pixels valid in both, max |goat-data - {self.theirs}| "
              f"{diff:.3g} relative (allowed {self.allowed:g}); {detail}")

    def verdict(self):
        """Prints the totals and returns the exit code: 0 when files were compared, no relative
        difference exceeds the allowed one and every validity pixel agrees."""
        print(f"{self.files} files, {self.pixels} pixels compared, max relative {self.worst:.3g}, "
              f"{self.validity} validity pixels differ")
        return 0 if self.files and self.worst <= self.allowed and not self.validity else 1
