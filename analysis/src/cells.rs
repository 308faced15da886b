//! A uniform cell list for fixed-radius neighbour searches in O(N): a dense grid over the
//! points' bounding box, members stored contiguously per cell (CSR layout).

/// Cells per search radius: cells of side radius/2, searched 2 cells out in each direction,
/// scan 15.6 r^3 of volume per point instead of 27 r^3 with cells of side r.
const SUBDIVISION: i64 = 2;

/// Points binned into cubic cells; every pair closer than `radius` is found.
pub struct CellList<'a> {
    points: &'a [[f64; 3]],
    cell: f64,
    origin: [f64; 3],
    dims: [i64; 3],
    /// `members[start[c]..start[c + 1]]` are the points of cell c.
    start: Vec<usize>,
    members: Vec<usize>,
}

impl<'a> CellList<'a> {
    pub fn new(points: &'a [[f64; 3]], radius: f64) -> Self {
        let mut origin = [f64::INFINITY; 3];
        let mut top = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                origin[k] = origin[k].min(p[k]);
                top[k] = top[k].max(p[k]);
            }
        }
        if points.is_empty() {
            origin = [0.0; 3];
            top = [0.0; 3];
        }
        // Finite cells even for an unbounded radius; at most ~2^21 cells.
        let extent = (0..3).map(|k| top[k] - origin[k]).fold(0.0, f64::max);
        let cell = (radius / SUBDIVISION as f64)
            .min(extent.max(1e-12))
            .max(extent / 128.0)
            .max(1e-12);
        let dims = std::array::from_fn(|k| ((top[k] - origin[k]) / cell).floor() as i64 + 1);
        let mut list = CellList {
            points,
            cell,
            origin,
            dims,
            start: Vec::new(),
            members: Vec::new(),
        };
        let cell_of: Vec<usize> = points.iter().map(|&p| list.index(list.key(p))).collect();
        let cells = (dims[0] * dims[1] * dims[2]) as usize;
        let mut start = vec![0usize; cells + 1];
        for &c in &cell_of {
            start[c + 1] += 1;
        }
        for c in 0..cells {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut members = vec![0usize; points.len()];
        for (k, &c) in cell_of.iter().enumerate() {
            members[fill[c]] = k;
            fill[c] += 1;
        }
        list.start = start;
        list.members = members;
        list
    }

    fn key(&self, p: [f64; 3]) -> [i64; 3] {
        std::array::from_fn(|k| {
            (((p[k] - self.origin[k]) / self.cell).floor() as i64).clamp(0, self.dims[k] - 1)
        })
    }

    fn index(&self, c: [i64; 3]) -> usize {
        ((c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]) as usize
    }

    /// Calls `visit(j, r^2)` for every j > i closer to point i than `radius`.
    pub fn for_each_partner_above(&self, i: usize, radius: f64, mut visit: impl FnMut(usize, f64)) {
        let p = self.points[i];
        let c = self.key(p);
        let limit = radius * radius;
        // Cells are at least radius/2 wide (or span the box), so two cells out covers radius.
        let reach = |k: usize| {
            (
                (c[k] - SUBDIVISION).max(0),
                (c[k] + SUBDIVISION).min(self.dims[k] - 1),
            )
        };
        let (x0, x1) = reach(0);
        let (y0, y1) = reach(1);
        let (z0, z1) = reach(2);
        for x in x0..=x1 {
            for y in y0..=y1 {
                let row = self.index([x, y, z0]);
                for &j in &self.members[self.start[row]..self.start[row + (z1 - z0) as usize + 1]] {
                    if j > i {
                        let q = self.points[j];
                        let r2 =
                            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                        if r2 <= limit {
                            visit(j, r2);
                        }
                    }
                }
            }
        }
    }
}
