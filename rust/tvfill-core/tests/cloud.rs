//! The kd-tree against brute force.
mod common;

use common::Rng;
use glam::DVec3;
use tvfill_core::sampling::{quantized_sum, spacing_from_sum};
use tvfill_core::{Cloud, KdTree};

/// Brute-force k nearest: sorted by (distance², index), `skip` excluded.
fn brute_knn(points: &[DVec3], query: DVec3, k: usize, skip: Option<usize>) -> Vec<(f64, u32)> {
    let mut all: Vec<(f64, u32)> = points
        .iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != skip)
        .map(|(i, p)| ((*p - query).length_squared(), i as u32))
        .collect();
    all.sort_by(|a, b| a.partial_cmp(b).unwrap());
    all.truncate(k);
    all
}

fn clouds() -> Vec<Vec<DVec3>> {
    let mut rng = Rng::new(7);
    let random: Vec<DVec3> = (0..700).map(|_| rng.point()).collect();
    // A grid has many exactly equal distances (ties), plus exact duplicates.
    let mut grid: Vec<DVec3> =
        (0..343).map(|i| DVec3::new((i % 7) as f64, (i / 7 % 7) as f64, (i / 49) as f64)).collect();
    grid.extend_from_slice(&grid.clone()[..40]);
    let planar: Vec<DVec3> = (0..500).map(|_| DVec3::new(rng.signed(), rng.signed(), 0.0)).collect();
    vec![random, grid, planar, vec![DVec3::ONE; 5]]
}

#[test]
fn knn_matches_brute_force_including_ties_and_duplicates() {
    for points in clouds() {
        for k in [1, 4, points.len() - 1] {
            let found = Cloud::new(&points).and_then(|cloud| cloud.knn(k, None)).unwrap();
            for (i, &p) in points.iter().enumerate() {
                let expected = brute_knn(&points, p, k, Some(i));
                for (slot, &(d2, j)) in expected.iter().enumerate() {
                    // The tie-break (smaller index first) makes the answer unique.
                    assert_eq!(found.indices[i * k + slot], j, "cloud of {} points, k={k}", points.len());
                    assert_eq!(found.distances[i * k + slot], d2.sqrt());
                }
            }
        }
    }
}

#[test]
fn knn_from_external_queries() {
    let mut rng = Rng::new(3);
    let points: Vec<DVec3> = (0..400).map(|_| rng.point()).collect();
    let queries: Vec<DVec3> = (0..100).map(|_| rng.point() * 1.5).collect();
    let found = Cloud::new(&points).and_then(|cloud| cloud.knn(9, Some(&queries))).unwrap();
    for (q, &query) in queries.iter().enumerate() {
        let expected = brute_knn(&points, query, 9, None);
        let got: Vec<u32> = found.indices[q * 9..(q + 1) * 9].to_vec();
        assert_eq!(got, expected.iter().map(|e| e.1).collect::<Vec<_>>());
    }
}

#[test]
fn radius_query_matches_brute_force() {
    let mut rng = Rng::new(11);
    let points: Vec<DVec3> = (0..2000).map(|_| rng.point()).collect();
    let tree = KdTree::new(&points).unwrap();
    for _ in 0..50 {
        let query = rng.point();
        let radius = 0.4 * rng.uniform();
        let mut found: Vec<u32> = Vec::new();
        tree.for_each_within(query, radius, |j, d2| {
            assert!(d2 <= radius * radius);
            found.push(tree.original()[j]);
        });
        found.sort_unstable();
        let expected: Vec<u32> = (0..points.len() as u32)
            .filter(|&i| (points[i as usize] - query).length_squared() <= radius * radius)
            .collect();
        assert_eq!(found, expected);
    }
}

#[test]
fn tree_is_a_function_of_the_point_set() {
    let mut rng = Rng::new(5);
    let points: Vec<DVec3> = (0..3000).map(|_| rng.point()).collect();
    let mut shuffled = points.clone();
    shuffled.reverse();
    shuffled.rotate_left(1234);
    let (a, b) = (KdTree::new(&points).unwrap(), KdTree::new(&shuffled).unwrap());
    assert_eq!(a.points(), b.points());
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let points = vec![DVec3::ZERO, DVec3::X, DVec3::Y];
    assert!(Cloud::new(&[]).and_then(|cloud| cloud.knn(1, None)).is_err());
    assert!(Cloud::new(&points).and_then(|cloud| cloud.knn(0, None)).is_err());
    assert!(Cloud::new(&points).and_then(|cloud| cloud.knn(3, None)).is_err()); // only 2 other points
    assert!(Cloud::new(&points).and_then(|cloud| cloud.knn(3, Some(&[DVec3::ZERO]))).is_ok());
    assert!(Cloud::new(&points).and_then(|cloud| cloud.knn(4, Some(&[DVec3::ZERO]))).is_err());
    assert!(Cloud::new(&[DVec3::ZERO, DVec3::splat(f64::NAN)]).and_then(|cloud| cloud.knn(1, None)).is_err());
    assert!(Cloud::new(&points)
        .and_then(|cloud| cloud.knn(1, Some(&[DVec3::splat(f64::INFINITY)])))
        .is_err());
    assert!(Cloud::new(&[DVec3::ZERO]).and_then(|cloud| cloud.spacing()).is_err());
    let message = Cloud::new(&[DVec3::ZERO, DVec3::new(0.0, f64::NAN, 0.0)])
        .and_then(|cloud| cloud.knn(1, None))
        .unwrap_err()
        .to_string();
    assert!(message.contains("row 1"), "{message}");
}

#[test]
fn spacing_of_a_grid() {
    let grid: Vec<DVec3> =
        (0..100).map(|i| DVec3::new((i % 10) as f64 * 0.5, (i / 10) as f64 * 0.5, 0.0)).collect();
    assert_eq!(Cloud::new(&grid).and_then(|cloud| cloud.spacing()).unwrap(), 0.5);
}

#[test]
fn spacing_estimated_from_spread_points() {
    // Up to 1024 points it is every point: the spacing itself, but for the rounding.
    let mut rng = Rng::new(41);
    let small: Vec<DVec3> = (0..700).map(|_| rng.point() * DVec3::new(10.0, 10.0, 0.0)).collect();
    let estimate = Cloud::new(&small).unwrap().sampling().spacing_estimate;
    let exact = Cloud::new(&small).and_then(|cloud| cloud.spacing()).unwrap();
    assert!((estimate / exact - 1.0).abs() < 1e-12, "{estimate} against {exact}");
    // From 1024 of 200,000 uniformly random points: within 5 %.
    let large: Vec<DVec3> = (0..200_000).map(|_| rng.point() * DVec3::new(100.0, 100.0, 0.0)).collect();
    let (estimate, exact) = (
        Cloud::new(&large).unwrap().sampling().spacing_estimate,
        Cloud::new(&large).and_then(|cloud| cloud.spacing()).unwrap(),
    );
    assert!((estimate / exact - 1.0).abs() < 0.05, "{estimate} against {exact}");
}

#[test]
fn sampling_and_spacing_are_the_same_for_any_order_and_any_split_of_the_points() {
    let mut rng = Rng::new(7);
    let points: Vec<DVec3> = (0..30_000).map(|_| rng.point() * DVec3::new(100.0, 100.0, 1.0)).collect();
    let mut turned = points.clone();
    turned.reverse();
    turned.swap(5, 20_000);
    let (a, b) = (Cloud::new(&points).unwrap(), Cloud::new(&turned).unwrap());
    let (sa, sb) = (a.sampling(), b.sampling());
    assert_eq!(
        (sa.area_per_point, sa.duplicate_floor2, sa.duplicate_share, sa.nearest_variation),
        (sb.area_per_point, sb.duplicate_floor2, sb.duplicate_share, sb.nearest_variation)
    );
    assert_eq!(a.spacing().unwrap(), b.spacing().unwrap());
    // The spacing's sum over two parts of the distances is the whole's, to the last bit.
    let distances = a.distinct_distances();
    let quantum = sa.quantum();
    let parts = quantized_sum(distances[..12_345].iter().copied(), quantum)
        + quantized_sum(distances[12_345..].iter().rev().copied(), quantum);
    assert_eq!(spacing_from_sum(parts, distances.len(), quantum), a.spacing().unwrap());
}

#[test]
fn nearest_beyond_a_floor_matches_brute_force() {
    for points in clouds() {
        let tree = KdTree::new(&points).unwrap();
        // The tree's position of each input point, to exclude the query itself.
        let mut position = vec![0; points.len()];
        for (p, &i) in tree.original().iter().enumerate() {
            position[i as usize] = p;
        }
        for floor2 in [-1.0, 0.0, 0.5, 1.0] {
            for (i, &p) in points.iter().enumerate().step_by(7) {
                let mut best = [(0.0, 0); 3];
                let found = tree.nearest_beyond(p, Some(position[i]), floor2, &mut best);
                let expected: Vec<(f64, u32)> = brute_knn(&points, p, points.len(), Some(i))
                    .into_iter()
                    .filter(|&(d2, _)| d2 > floor2)
                    .take(3)
                    .collect();
                assert_eq!(&best[..found], &expected[..], "floor² {floor2}, cloud of {}", points.len());
            }
        }
    }
}
