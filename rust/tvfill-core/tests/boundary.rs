//! The per-point boundary criteria on a plane with a hole: rim points score high, interior
//! points low, and the result does not depend on the input order or the number of threads.

mod common;

use glam::DVec3;
use tvfill_core::{boundary_criteria, with_threads, Cloud};

/// A jittered grid of spacing 1 on z = 0, 41 x 41, without the points within `radius` of the origin.
fn holed_plane(radius: f64) -> Vec<DVec3> {
    let mut rng = common::Rng::new(7);
    let mut points = Vec::new();
    for i in -20..=20 {
        for j in -20..=20 {
            let p = DVec3::new(i as f64 + 0.1 * rng.signed(), j as f64 + 0.1 * rng.signed(), 0.0);
            if p.length() > radius {
                points.push(p);
            }
        }
    }
    points
}

#[test]
fn rim_scores_high_and_interior_low() {
    let points = holed_plane(6.0);
    let found = Cloud::new(&points).and_then(|cloud| boundary_criteria(&cloud, 16)).unwrap();
    for (i, p) in points.iter().enumerate() {
        let from_rim = p.length() - 6.0;
        let inside_patch = p.x.abs() < 15.0 && p.y.abs() < 15.0;
        if from_rim < 0.5 {
            assert!(found.angle[i] > 0.5, "rim point {p} has angle criterion {}", found.angle[i]);
            // The gap points into the hole, towards the origin.
            assert!(found.gap_direction[i].dot(-*p) > 0.5 * p.length());
        } else if from_rim > 3.0 && inside_patch {
            assert!(found.angle[i] < 0.3 && found.half_disc[i] < 0.5, "interior point {p}");
        }
        assert!((found.normal[i].z.abs() - 1.0).abs() < 1e-9);
    }
}

#[test]
fn same_result_in_any_order_and_on_any_thread_count() {
    let points = holed_plane(4.0);
    let one = with_threads(Some(1), || Cloud::new(&points).and_then(|cloud| boundary_criteria(&cloud, 16)))
        .unwrap()
        .unwrap();
    let two = with_threads(Some(2), || Cloud::new(&points).and_then(|cloud| boundary_criteria(&cloud, 16)))
        .unwrap()
        .unwrap();
    assert_eq!(one, two);
    let reversed: Vec<DVec3> = points.iter().rev().copied().collect();
    let back = Cloud::new(&reversed).and_then(|cloud| boundary_criteria(&cloud, 16)).unwrap();
    let n = points.len();
    for i in 0..n {
        assert_eq!(one.angle[i], back.angle[n - 1 - i]);
        assert_eq!(one.half_disc[i], back.half_disc[n - 1 - i]);
    }
}

#[test]
fn bad_input_is_an_error() {
    assert!(Cloud::new(&[DVec3::ZERO; 10]).and_then(|cloud| boundary_criteria(&cloud, 16)).is_err());
    assert!(Cloud::new(&holed_plane(3.0)).and_then(|cloud| boundary_criteria(&cloud, 2)).is_err());
    let mut points = holed_plane(3.0);
    points[5].x = f64::NAN;
    assert!(Cloud::new(&points)
        .and_then(|cloud| boundary_criteria(&cloud, 16))
        .unwrap_err()
        .to_string()
        .contains("NaN"));
}

#[test]
fn a_point_above_the_plane_stands_off_its_neighbours_plane() {
    let mut points = holed_plane(4.0);
    let above = DVec3::new(10.3, -7.6, 2.5);
    points.push(above);
    let found = Cloud::new(&points).and_then(|cloud| boundary_criteria(&cloud, 16)).unwrap();
    let last = points.len() - 1;
    // Its neighbours are the plane's points: their plane is z = 0, flat, 2.5 below it.
    assert!((found.height[last] - 2.5).abs() < 1e-9, "height {}", found.height[last]);
    assert!(found.roughness[last] < 1e-9, "roughness {}", found.roughness[last]);
    for i in 0..last {
        // Plane points: on their neighbours' plane, unless the point above is among them.
        if (points[i] - above).length() > 4.0 {
            assert!(found.height[i] < 1e-9 && found.roughness[i] < 1e-9, "plane point {}", points[i]);
        }
    }
}
