//! The sRGB transfer function (IEC 61966-2-1), between 8-bit-style channel values in [0, 1] and
//! linear light: what the LAB colour transfer of GOAT's domain adaptation and goat-synth's
//! renderer both convert through.

/// An sRGB channel value in [0, 1] to linear light.
pub fn to_linear(c: f64) -> f64 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear light to an sRGB channel value, [`to_linear`]'s inverse.
pub fn from_linear(c: f64) -> f64 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_transfer_round_trips_every_8_bit_level() {
        for v in 0..=255u8 {
            let c = f64::from(v) / 255.0;
            assert!((from_linear(to_linear(c)) - c).abs() < 1e-12, "{v}");
        }
        assert_eq!(to_linear(0.0), 0.0);
        assert!((to_linear(1.0) - 1.0).abs() < 1e-12);
    }
}
