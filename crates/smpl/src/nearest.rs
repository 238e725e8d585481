//! Exact nearest-vertex queries on a uniform grid, for the fit's ICP-style association.
//!
//! The fit associates each of its depth points with the nearest posed vertex every
//! iteration. Scanning all vertices (5.6k on the open body, 6.9k on SMPL) for each of the
//! 500 points took about 6 % of a whole run with the humans on (docs/humans.md); the grid
//! visits the few cells around a point. The answer is the scan's: the nearest vertex, the smallest index among equally
//! near ones, compared on the same squared distances.

use glam::DVec3;

/// Allowance for the rounding of a vertex's cell and of the search's distance bound, metres:
/// far above both (about 1e-16 of the coordinates), far below any spacing of vertices.
const BOUND_SLACK_M: f64 = 1e-9;

/// Vertices bucketed into cubes of one edge over their bounding box.
pub(crate) struct VertexGrid<'a> {
    vertices: &'a [DVec3],
    origin: DVec3,
    cell: f64,
    dims: [i64; 3],
    /// Vertex indices by cell (x fastest), in ascending order within a cell;
    /// `items[starts[c]..starts[c + 1]]` are cell `c`'s.
    starts: Vec<u32>,
    items: Vec<u32>,
}

impl<'a> VertexGrid<'a> {
    /// The grid over `vertices` with about `per_cell` of them per occupied cell; `None`
    /// when a vertex is not finite, their spread overflows, or there are none (the caller
    /// scans instead).
    pub(crate) fn new(vertices: &'a [DVec3], per_cell: usize) -> Option<Self> {
        if vertices.is_empty() || !vertices.iter().all(|v| v.is_finite()) {
            return None;
        }
        let lo = vertices.iter().fold(DVec3::INFINITY, |a, v| a.min(*v));
        let hi = vertices.iter().fold(DVec3::NEG_INFINITY, |a, v| a.max(*v));
        let extent = (hi - lo).max(DVec3::splat(1e-6));
        if !extent.is_finite() {
            return None;
        }
        // Cells for a box of that volume holding `per_cell` vertices each if they filled it;
        // a surface fills fewer, so its occupied cells hold more, which is what a query's
        // 3×3×3 neighbourhood wants.
        let cells = (vertices.len() / per_cell.max(1)).max(1) as f64;
        let mut cell = (extent.x * extent.y * extent.z / cells).cbrt().max(1e-6);
        let dims_at = |cell: f64| ((extent / cell).floor() + 1.0).as_i64vec3().to_array();
        // A box thin along some axis has more cells along the others than its volume says.
        while dims_at(cell).iter().map(|&d| d as f64).product::<f64>() > 8.0 * cells + 64.0 {
            cell *= 2.0;
        }
        let dims = dims_at(cell);
        let mut grid = Self {
            vertices,
            origin: lo,
            cell,
            dims,
            starts: Vec::new(),
            items: Vec::new(),
        };
        let n = (dims[0] * dims[1] * dims[2]) as usize;
        let of: Vec<usize> = vertices
            .iter()
            .map(|v| grid.index(grid.cell_of(*v)))
            .collect();
        let mut counts = vec![0u32; n + 1];
        for &c in &of {
            counts[c + 1] += 1;
        }
        for c in 0..n {
            counts[c + 1] += counts[c];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; vertices.len()];
        for (i, &c) in of.iter().enumerate() {
            items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        grid.starts = counts;
        grid.items = items;
        Some(grid)
    }

    /// The cell holding `p`, or the nearest border cell for a point outside the grid.
    fn cell_of(&self, p: DVec3) -> [i64; 3] {
        let k = ((p - self.origin) / self.cell).floor().to_array();
        std::array::from_fn(|a| (k[a] as i64).clamp(0, self.dims[a] - 1))
    }

    fn index(&self, [x, y, z]: [i64; 3]) -> usize {
        ((z * self.dims[1] + y) * self.dims[0] + x) as usize
    }

    /// The index of the vertex nearest `p` (the smallest among equally near ones) and its
    /// squared distance.
    pub(crate) fn nearest(&self, p: DVec3) -> (usize, f64) {
        let centre = self.cell_of(p);
        // As the scan: vertex 0 unless one is nearer than infinity.
        let (mut best, mut best_d) = (0, f64::INFINITY);
        let mut ring = 0i64;
        loop {
            self.visit_ring(centre, ring, |i| {
                let e = self.vertices[i].distance_squared(p);
                if e < best_d || (e == best_d && i < best) {
                    (best, best_d) = (i, e);
                }
            });
            // Every vertex not yet seen lies outside the cells within `ring` of the centre:
            // at least the distance from `p` to that box's faces away.
            let covered =
                (0..3).all(|a| centre[a] - ring <= 0 && centre[a] + ring >= self.dims[a] - 1);
            if covered {
                return (best, best_d);
            }
            let lo = self.origin
                + DVec3::new(
                    (centre[0] - ring) as f64,
                    (centre[1] - ring) as f64,
                    (centre[2] - ring) as f64,
                ) * self.cell;
            let hi = lo + DVec3::splat((2 * ring + 1) as f64 * self.cell);
            let inside = (p - lo).min(hi - p).min_element() - BOUND_SLACK_M;
            if inside > 0.0 && best_d < inside * inside {
                return (best, best_d);
            }
            ring += 1;
        }
    }

    /// Calls `f` with every vertex of the cells at Chebyshev distance `ring` from `centre`.
    fn visit_ring(&self, centre: [i64; 3], ring: i64, mut f: impl FnMut(usize)) {
        let range = |a: usize| (centre[a] - ring).max(0)..=(centre[a] + ring).min(self.dims[a] - 1);
        for z in range(2) {
            for y in range(1) {
                let on_shell = (z - centre[2]).abs() == ring || (y - centre[1]).abs() == ring;
                for x in range(0) {
                    if !on_shell && (x - centre[0]).abs() != ring {
                        continue;
                    }
                    let c = self.index([x, y, z]);
                    let cell = &self.items[self.starts[c] as usize..self.starts[c + 1] as usize];
                    for &i in cell {
                        f(i as usize);
                    }
                }
            }
        }
    }
}

/// The nearest of `vertices` to `p` by scanning them all (the smallest index among equally
/// near ones); the reference the grid answers as.
pub(crate) fn nearest_by_scan(vertices: &[DVec3], p: DVec3) -> usize {
    let (mut best, mut d) = (0usize, f64::INFINITY);
    for (i, v) in vertices.iter().enumerate() {
        let e = v.distance_squared(p);
        if e < d {
            (best, d) = (i, e);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A body-sized shell of vertices and query points on, near, inside and far off it.
    #[test]
    fn the_grid_answers_as_the_scan() {
        let mut seed = 7;
        let vertices: Vec<DVec3> = (0..3000)
            .map(|_| {
                let (a, h) = (noise(&mut seed) * std::f64::consts::TAU, noise(&mut seed));
                DVec3::new(0.2 * a.cos(), 1.7 * h - 0.9, 0.12 * a.sin())
            })
            .collect();
        let grid = VertexGrid::new(&vertices, 8).unwrap();
        for k in 0..4000 {
            let spread = [0.02, 0.2, 2.0, 20.0][k % 4];
            let base = vertices[k % vertices.len()];
            let p = base
                + spread
                    * DVec3::new(
                        noise(&mut seed) - 0.5,
                        noise(&mut seed) - 0.5,
                        noise(&mut seed) - 0.5,
                    );
            let (i, d) = grid.nearest(p);
            assert_eq!(i, nearest_by_scan(&vertices, p), "query {k} at {p}");
            assert_eq!(d, vertices[i].distance_squared(p));
        }
    }

    #[test]
    fn equally_near_vertices_give_the_smallest_index_as_the_scan_does() {
        // Duplicates, and a point halfway between two vertices.
        let vertices = vec![
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.5, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 0.0),
        ];
        let grid = VertexGrid::new(&vertices, 1).unwrap();
        for p in [
            DVec3::new(0.5, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.5, 0.5, 0.0),
        ] {
            assert_eq!(grid.nearest(p).0, nearest_by_scan(&vertices, p), "at {p}");
        }
    }

    #[test]
    fn no_grid_over_non_finite_overflowing_or_no_vertices() {
        assert!(VertexGrid::new(&[], 8).is_none());
        assert!(VertexGrid::new(&[DVec3::ZERO, DVec3::NAN], 8).is_none());
        let far = [DVec3::splat(-1e308), DVec3::splat(1e308)];
        assert!(VertexGrid::new(&far, 8).is_none());
    }

    #[test]
    fn a_query_that_is_not_finite_gets_the_scans_answer() {
        let vertices: Vec<DVec3> = (0..50)
            .map(|i| DVec3::new(i as f64 * 0.01, 0.0, 0.0))
            .collect();
        let grid = VertexGrid::new(&vertices, 4).unwrap();
        for p in [DVec3::NAN, DVec3::new(0.1, f64::INFINITY, 0.0)] {
            assert_eq!(grid.nearest(p).0, nearest_by_scan(&vertices, p), "at {p}");
        }
    }
}
