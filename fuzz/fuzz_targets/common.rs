//! Turning fuzzer bytes into clouds: coordinates on a coarse grid, so that duplicates, ties,
//! collinear and coplanar sets come up often, plus the odd non-finite value.

use glam::DVec3;

/// Reads bytes as a cloud: 3 bytes per point, each a coordinate `(b − 128)/16 · scale` (a grid
/// of step 1/16 in [−8, 8)); the byte 255 stands for NaN and 254 for infinity.
pub fn cloud(bytes: &[u8], scale: f64) -> Vec<DVec3> {
    let coordinate = |b: u8| match b {
        255 => f64::NAN,
        254 => f64::INFINITY,
        _ => (b as f64 - 128.0) / 16.0 * scale,
    };
    bytes.chunks_exact(3).map(|c| DVec3::new(coordinate(c[0]), coordinate(c[1]), coordinate(c[2]))).collect()
}
