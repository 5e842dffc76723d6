//! Shapes the crates' tests share, so that one test case is written once.

/// The U-shaped obstacle of the paper's Fig. 8 (cavity x 62..72, y 24..34, opening down),
/// counter-clockwise: the concave case every polygon routine must get right.
pub const FIG8_CUP: [[f64; 2]; 8] = [
    [58.0, 24.0],
    [62.0, 24.0],
    [62.0, 34.0],
    [72.0, 34.0],
    [72.0, 24.0],
    [76.0, 24.0],
    [76.0, 38.0],
    [58.0, 38.0],
];
