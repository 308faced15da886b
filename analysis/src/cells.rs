//! A uniform cell list for fixed-radius neighbour searches in O(N): a dense grid over the
//! points' bounding box, members stored contiguously per cell (CSR layout).

/// Cells per search radius: cells of side radius/2, searched 2 cells out in each direction,
/// scan 15.6 r^3 of volume per point instead of 27 r^3 with cells of side r.
const SUBDIVISION: i64 = 2;

/// Points tested for reach before the ones in reach are visited.
const BATCH: usize = 64;

/// Runs of slots [`CellList::fold_pairs`] cuts the points into: enough for two to eight
/// threads to share the work evenly.
pub const CHUNKS: usize = 64;

/// Points binned into cubic cells; every pair closer than `radius` is found.
pub struct CellList {
    cell: f64,
    origin: [f64; 3],
    dims: [i64; 3],
    /// `members[start[c]..start[c + 1]]` are the points of cell c.
    start: Vec<usize>,
    members: Vec<usize>,
    /// The points in `members` order, so a scan reads memory in sequence.
    member_points: Vec<[f64; 3]>,
    /// The slot of each point.
    slot_of: Vec<usize>,
}

impl CellList {
    /// The cells of side `radius` (at least) holding `points`.
    pub fn new(points: &[[f64; 3]], radius: f64) -> Self {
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
            cell,
            origin,
            dims,
            start: Vec::new(),
            members: Vec::new(),
            member_points: Vec::new(),
            slot_of: Vec::new(),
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
        list.member_points = members.iter().map(|&k| points[k]).collect();
        list.slot_of = vec![0; points.len()];
        for (slot, &k) in members.iter().enumerate() {
            list.slot_of[k] = slot;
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

    /// The point at each slot: slots number the points in cell order.
    pub fn members(&self) -> &[usize] {
        &self.members
    }

    /// Calls `visit(a, b, r^2)` once for every pair of points closer than `radius`, by their
    /// slots (a < b; see [`Self::members`]). The slots of a column of cells are one run, so
    /// the pairs above a slot are whole runs: no point is looked at twice.
    pub fn for_each_pair(&self, radius: f64, mut visit: impl FnMut(usize, usize, f64)) {
        for a in 0..self.members.len() {
            self.for_each_slot_near(a, radius, a + 1, &mut |b, r2| visit(a, b, r2));
        }
    }

    /// [`Self::for_each_pair`] on the thread pool: the slots are cut into [`CHUNKS`] runs (a
    /// fixed cut, whatever the thread count), each folded into its own state from `init` by
    /// `visit(state, a, b, r^2)` in slot order; the states come back in run order, so merging
    /// them in order gives the same result on any number of threads.
    pub fn fold_pairs<S: Send>(
        &self,
        radius: f64,
        init: impl Fn() -> S + Sync,
        visit: impl Fn(&mut S, usize, usize, f64) + Sync,
    ) -> Vec<S> {
        use rayon::prelude::*;
        let n = self.members.len();
        let runs = CHUNKS.min(n.max(1));
        (0..runs)
            .into_par_iter()
            .map(|k| {
                let mut state = init();
                for a in k * n / runs..(k + 1) * n / runs {
                    self.for_each_slot_near(a, radius, a + 1, &mut |b, r2| {
                        visit(&mut state, a, b, r2)
                    });
                }
                state
            })
            .collect()
    }

    /// Calls `visit(j, r^2)` for every other point j closer to point i than `radius`.
    pub fn for_each_partner(&self, i: usize, radius: f64, mut visit: impl FnMut(usize, f64)) {
        let a = self.slot_of[i];
        self.for_each_slot_near(a, radius, 0, &mut |b, r2| {
            if b != a {
                visit(self.members[b], r2)
            }
        });
    }

    /// `visit(b, r^2)` for every slot b >= `from` whose point is closer to slot a's than
    /// `radius` (at most the radius the list was built for).
    fn for_each_slot_near(
        &self,
        a: usize,
        radius: f64,
        from: usize,
        visit: &mut impl FnMut(usize, f64),
    ) {
        let p = self.member_points[a];
        let c = self.key(p);
        let limit = radius * radius;
        // Cells are at least radius/SUBDIVISION wide (or span the box), so SUBDIVISION cells
        // out covers the radius in x and y; columns wholly beyond it are skipped, and each
        // column is scanned only over the z cells the remaining reach allows. The margin is
        // far above the rounding of a point's cell, so no point within the radius is skipped.
        let margin = 1e-6 * self.cell;
        let reach = |k: usize| {
            (
                (c[k] - SUBDIVISION).max(0),
                (c[k] + SUBDIVISION).min(self.dims[k] - 1),
            )
        };
        let gap = |k: usize, cell: i64| {
            let low = self.origin[k] + cell as f64 * self.cell;
            ((low - p[k]).max(p[k] - (low + self.cell)) - margin).max(0.0)
        };
        let cell_z =
            |z: f64| (((z - self.origin[2]) / self.cell).floor() as i64).clamp(0, self.dims[2] - 1);
        let (x0, x1) = reach(0);
        let (y0, y1) = reach(1);
        let (mut hit_slot, mut hit_r2) = ([0usize; BATCH], [0.0f64; BATCH]);
        for x in x0..=x1 {
            let gx = gap(0, x);
            for y in y0..=y1 {
                let gy = gap(1, y);
                let left = limit - gx * gx - gy * gy;
                if left < 0.0 {
                    continue;
                }
                let dz = left.sqrt() + margin;
                let (z0, z1) = (cell_z(p[2] - dz), cell_z(p[2] + dz));
                let row = self.index([x, y, z0]);
                let end = self.start[row + (z1 - z0) as usize + 1];
                let first = self.start[row].max(from);
                if first >= end {
                    continue;
                }
                // Whether a point is in reach is a coin toss the branch predictor loses, so
                // each batch is first compacted without branches, then visited.
                for batch in (first..end).step_by(BATCH) {
                    let batch_end = (batch + BATCH).min(end);
                    let mut hits = 0;
                    for (b, q) in (batch..batch_end).zip(&self.member_points[batch..batch_end]) {
                        let r2 =
                            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                        hit_slot[hits] = b;
                        hit_r2[hits] = r2;
                        hits += usize::from(r2 <= limit);
                    }
                    for (&b, &r2) in hit_slot[..hits].iter().zip(&hit_r2[..hits]) {
                        visit(b, r2);
                    }
                }
            }
        }
    }
}
