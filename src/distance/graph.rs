//! The 26-neighbour compliance graph over material voxels (thesis §4.2.2).
//!
//! Nodes are the material voxels (compliance `c > 0`); an edge joins two
//! material voxels that share a face, edge or corner. Its cost is the step
//! length (`h`, `h√2`, `h√3`) times the mean compliance of its two ends, the
//! trapezoidal rule for `d_c = ∫ c |dx|` (eq. 4.3) along the step. Empty voxels
//! are not in the graph, so cuts (voxels cleared at run time) only remove nodes.

/// The 26 neighbour offsets with their squared lengths in voxels (1, 2 or 3).
pub fn offsets26() -> impl Iterator<Item = ([i64; 3], u32)> {
    (-1i64..=1)
        .flat_map(|z| (-1i64..=1).flat_map(move |y| (-1i64..=1).map(move |x| [x, y, z])))
        .filter(|o| *o != [0, 0, 0])
        .map(|o| (o, (o[0].abs() + o[1].abs() + o[2].abs()) as u32))
}

/// Index arithmetic for a grid: neighbours with bounds checks.
#[derive(Clone, Copy, Debug)]
pub struct Lattice {
    pub dims: [usize; 3],
}

impl Lattice {
    pub fn new(dims: [usize; 3]) -> Self {
        Lattice { dims }
    }
    #[inline]
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    #[inline]
    pub fn coords(&self, i: usize) -> [i64; 3] {
        let [nx, ny, _] = self.dims;
        [
            (i % nx) as i64,
            ((i / nx) % ny) as i64,
            (i / (nx * ny)) as i64,
        ]
    }
    /// Index of `c + o`, or None outside the grid.
    #[inline]
    pub fn offset(&self, c: [i64; 3], o: [i64; 3]) -> Option<usize> {
        let (x, y, z) = (c[0] + o[0], c[1] + o[1], c[2] + o[2]);
        let [nx, ny, nz] = self.dims.map(|d| d as i64);
        if x < 0 || y < 0 || z < 0 || x >= nx || y >= ny || z >= nz {
            None
        } else {
            Some((x + nx * (y + ny * z)) as usize)
        }
    }
    /// Calls `f(j, len2)` for every in-grid 26-neighbour `j` of `i` (in the
    /// order of [`offsets26`]; a plain table and one bounds check per axis:
    /// this is the inner loop of every CPU propagation).
    #[inline]
    pub fn for_26(&self, i: usize, mut f: impl FnMut(usize, u32)) {
        let [nx, ny, nz] = self.dims;
        let (x, y, z) = (i % nx, (i / nx) % ny, i / (nx * ny));
        let ok = |c: usize, d: i8, n: usize| (d >= 0 || c > 0) && (d <= 0 || c + 1 < n);
        let (sy, sz) = (nx as isize, (nx * ny) as isize);
        for &(dx, dy, dz, l2) in OFFSETS26.iter() {
            if ok(x, dx, nx) && ok(y, dy, ny) && ok(z, dz, nz) {
                let j = i as isize + dx as isize + dy as isize * sy + dz as isize * sz;
                f(j as usize, l2 as u32);
            }
        }
    }
}

/// The 26 offsets (x fastest, as [`offsets26`]) with their squared lengths.
const OFFSETS26: [(i8, i8, i8, u8); 26] = {
    let mut t = [(0i8, 0i8, 0i8, 0u8); 26];
    let mut n = 0;
    let mut z = -1i8;
    while z <= 1 {
        let mut y = -1i8;
        while y <= 1 {
            let mut x = -1i8;
            while x <= 1 {
                if !(x == 0 && y == 0 && z == 0) {
                    t[n] = (x, y, z, (x.abs() + y.abs() + z.abs()) as u8);
                    n += 1;
                }
                x += 1;
            }
            y += 1;
        }
        z += 1;
    }
    t
};

/// Edge cost between voxels of compliance `ci`, `cj` at squared step `len2` (voxels).
#[inline]
pub fn edge_cost(h: f64, ci: f64, cj: f64, len2: u32) -> f64 {
    h * (len2 as f64).sqrt() * 0.5 * (ci + cj)
}
