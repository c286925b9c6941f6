//! The colours of controllers, the same in every figure and replay of
//! every run.

/// Sixteen distinguishable colours, RGB.
pub const PALETTE: [[u8; 3]; 16] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [148, 103, 189],
    [255, 127, 14],
    [23, 190, 207],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [0, 0, 128],
    [0, 128, 128],
    [204, 153, 0],
    [128, 0, 64],
    [85, 107, 47],
    [60, 60, 60],
];

/// The colour of a controller, by its name: fixed for the shipped names,
/// otherwise chosen by a hash of the name, so that a controller has the same
/// colour in every figure of every run.
#[must_use]
pub fn controller_color(name: &str) -> [u8; 3] {
    let fixed = match name {
        "ctc" => Some(0),
        "ces-mpc" => Some(1),
        "ces-mpc-single" => Some(2),
        "ces-mpc-dual" => Some(3),
        "mpc" => Some(4),
        "mpc33-one-step" => Some(6),
        "mpc33-printed" => Some(8),
        "ces-mpc-terminal" => Some(13),
        "mpc-r1e-8" => Some(5),
        "ces-mpc-r1e-8" => Some(7),
        "ctc-deployable" => Some(9),
        "mpc-deployable" => Some(10),
        "ces-mpc-deployable" => Some(11),
        _ => None,
    };
    // FNV-1a: stable across platforms and releases (unlike std's hasher).
    let hash =
        || name.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
    let spare = [9, 10, 11, 12, 14, 15];
    PALETTE[fixed.unwrap_or_else(|| spare[(hash() % spare.len() as u64) as usize])]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped controllers keep their colours from release to release
    /// (figures and replays of old and new runs compare at a glance), and
    /// another name takes one of the spare colours, the same every time.
    #[test]
    fn the_shipped_names_keep_their_colours() {
        let shipped = [
            ("ctc", 0),
            ("ces-mpc", 1),
            ("ces-mpc-single", 2),
            ("ces-mpc-dual", 3),
            ("mpc", 4),
            ("mpc-r1e-8", 5),
            ("mpc33-one-step", 6),
            ("ces-mpc-r1e-8", 7),
            ("mpc33-printed", 8),
            ("ctc-deployable", 9),
            ("mpc-deployable", 10),
            ("ces-mpc-deployable", 11),
            ("ces-mpc-terminal", 13),
        ];
        for (name, index) in shipped {
            assert_eq!(controller_color(name), PALETTE[index], "{name}");
        }
        // FNV-1a of "my-controller" is 0xaf65_48c8_e0f4_c5a2 (computed in
        // Python), 4 modulo 6: the fifth spare colour.
        let spare = controller_color("my-controller");
        assert_eq!(spare, PALETTE[14]);
        assert_eq!(controller_color("my-controller"), spare);
    }
}
