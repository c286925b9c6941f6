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
