//! Checks of the inputs shared by several stages: each names the argument and the problem.

use glam::DVec3;

use crate::{Error, Result};

/// Checks that `points` can be indexed: not too many and all finite.
pub(crate) fn check_points(points: &[DVec3], name: &str) -> Result<()> {
    if points.len() >= u32::MAX as usize {
        return Err(Error::value(format!("{name}: at most {} points are supported", u32::MAX - 1)));
    }
    match points.iter().position(|p| !p.is_finite()) {
        Some(row) => Err(Error::NonFinite { name: name.to_string(), row, what: "coordinates" }),
        None => Ok(()),
    }
}

/// Checks a voting scale: positive and finite.
pub(crate) fn check_sigma(sigma: f64) -> Result<()> {
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(Error::parameter(format!("sigma must be a positive finite number, got {sigma}")));
    }
    Ok(())
}

/// Checks a distance that may be 0: finite and not negative.
pub(crate) fn check_distance(value: f64, name: &str) -> Result<()> {
    if !(value.is_finite() && value >= 0.0) {
        return Err(Error::parameter(format!("{name} must be a finite number >= 0, got {value}")));
    }
    Ok(())
}
