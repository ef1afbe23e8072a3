//! Marching cubes on voxel centres (§3.2.3) as a stream-compaction pipeline
//! (`shaders/mesh/marching_cubes.wgsl`):
//!
//! 1. `classify`: per cell of the padded lattice, the case (8 inside bits), its
//!    triangle count, and the 3-bit mask of its *owned* edges that are cut (the
//!    x, y, z edges leaving its corner 0);
//! 2. three exclusive scans ([`Scan`]): triangle offsets, vertex offsets, and
//!    active-cell ranks; each thread of `classify` sums [`GROUP`] consecutive
//!    cells, so the scans run over `cells / GROUP` partial sums;
//! 3. `compact`: each thread walks its group again, giving every cell its vertex
//!    offset and every active cell a record (cell, offsets, case);
//! 4. `emit`: per active cell, its owned vertices (position, nearest-voxel label,
//!    edge id) and its triangles, whose corners are resolved through the owning
//!    cell's vertex offset plus the rank of the edge in the owner's mask.
//!
//! The mesh is therefore indexed (one vertex per cut lattice edge, shared by the
//! up to 4 cells around it) and its order is fixed by the cell order: the CPU
//! twin [`marching_cubes_cpu`] makes the *same* arrays (positions to f32
//! rounding: the GPU interpolates in f32, the CPU in f64).
//!
//! The case table ([`tables::TRI_TABLE`]) reaches the kernels as a 2 KiB uniform
//! buffer rather than a WGSL `const` array: runtime indexing of a const array
//! made lavapipe copy it into every invocation (60 s pipeline build, 75x slower).
//!
//! Vertex id of an edge = `vert_offset[owner] + popcount(mask[owner] & ((1 << axis) - 1))`;
//! global edge id = `owner * 3 + axis` (cells numbered `x + cx*(y + cy*z)`).
//!
//! ```
//! use voxframe::mesh::{marching_cubes::marching_cubes_cpu, volume::McVolume};
//! use voxframe::voxel::{Material, VoxelGrid};
//! let mut g = VoxelGrid::empty([3, 3, 3], 1.0, [0.0; 3]);
//! g.set(g.index(1, 1, 1), Material::default(), 7);
//! let m = marching_cubes_cpu(&McVolume::occupancy(&g, false).unwrap()).unwrap();
//! assert_eq!(m.mesh.positions.len(), 6); // an octahedron around the voxel
//! assert_eq!(m.mesh.triangles.len(), 8);
//! assert!(m.mesh.labels.iter().all(|&l| l == 7));
//! ```

use super::tables::{self, EDGE_CORNERS};
use super::volume::McVolume;
use super::TriMesh;
use crate::error::{Error, Result};
use crate::gpu::{buffer, kernel, Exec, Gpu};
use crate::prim::scan::Scan;
use rayon::prelude::*;
use std::sync::OnceLock;
use std::time::Instant;

pub const SOURCE: kernel::KernelSource = crate::kernel_source!("mesh", "marching_cubes");

/// A marching-cubes mesh with the per-element lattice ids the topology maps need.
#[derive(Clone, Debug, Default)]
pub struct McMesh {
    pub mesh: TriMesh,
    /// Global edge id (`owner_cell * 3 + axis`) of each vertex.
    pub vertex_edge: Vec<u32>,
    /// Cell of the padded lattice holding each triangle.
    pub triangle_cell: Vec<u32>,
    pub stats: McStats,
}

/// Diagnostics of one run.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct McStats {
    pub cells: usize,
    pub active_cells: usize,
    pub vertices: usize,
    pub triangles: usize,
    /// Wall time of the whole call (upload, kernels, readback on the GPU path).
    pub ms: f64,
    /// GPU path: host-timed kernel phases (classify + scans up to the 12-byte
    /// totals readback, then compact + emit up to completion), excluding buffer
    /// creation/upload and the mesh readback. 0 on the CPU path.
    pub kernels_ms: f64,
    /// GPU path: reading the mesh back.
    pub readback_ms: f64,
}

/// The packed triangle table (see [`tables`]).
pub fn packed_table() -> &'static [u64; 256] {
    static T: OnceLock<[u64; 256]> = OnceLock::new();
    T.get_or_init(|| {
        let mut t = [0u64; 256];
        for (k, w) in t.iter_mut().enumerate() {
            *w = tables::TRI_TABLE[2 * k] as u64 | (tables::TRI_TABLE[2 * k + 1] as u64) << 32;
        }
        t
    })
}

/// Marching cubes on `exec`.
pub fn marching_cubes(exec: &Exec, vol: &McVolume) -> Result<McMesh> {
    match exec {
        Exec::Cpu => marching_cubes_cpu(vol),
        Exec::Gpu(g) => marching_cubes_gpu(g, vol),
    }
}

/// Cell index of cell coordinates.
#[inline]
pub fn cell_index(cd: [usize; 3], c: [usize; 3]) -> usize {
    c[0] + cd[0] * (c[1] + cd[1] * c[2])
}

/// Cell coordinates of a cell index.
#[inline]
pub fn cell_coords(cd: [usize; 3], i: usize) -> [usize; 3] {
    [i % cd[0], (i / cd[0]) % cd[1], i / (cd[0] * cd[1])]
}

/// Owner cell offset and axis of edge `e` of a cell.
#[inline]
pub fn edge_owner(e: usize) -> ([usize; 3], usize) {
    let k = EDGE_CORNERS[e][0] as usize;
    ([k & 1, (k >> 1) & 1, (k >> 2) & 1], e / 4)
}

/// Inside test of a padded sample.
#[inline]
pub fn inside(vol: &McVolume, p: [usize; 3]) -> bool {
    vol.sample(p) > vol.level
}

/// Case (8 inside bits) of cell `c`.
pub fn cell_case(vol: &McVolume, c: [usize; 3]) -> usize {
    let mut case = 0;
    for k in 0..8 {
        let p = [c[0] + (k & 1), c[1] + ((k >> 1) & 1), c[2] + ((k >> 2) & 1)];
        if inside(vol, p) {
            case |= 1 << k;
        }
    }
    case
}

/// Mask of the cut edges a cell owns (bit = axis).
pub fn owned_mask(vol: &McVolume, c: [usize; 3]) -> usize {
    let i0 = inside(vol, c);
    let mut m = 0;
    for a in 0..3 {
        let mut q = c;
        q[a] += 1;
        if inside(vol, q) != i0 {
            m |= 1 << a;
        }
    }
    m
}

/// Position (f64 interpolation, rounded to f32) and label of the vertex on the
/// edge leaving padded sample `o` along `axis`. The label is the voxel at the
/// inside end (the material voxel of the edge).
pub fn edge_vertex(vol: &McVolume, o: [usize; 3], axis: usize) -> ([f32; 3], u32) {
    let mut q = o;
    q[axis] += 1;
    let (a, b) = (vol.sample(o) as f64, vol.sample(q) as f64);
    let t = (vol.level as f64 - a) / (b - a);
    let mut p = [o[0] as f64, o[1] as f64, o[2] as f64];
    p[axis] += t;
    let w = vol.sample_pos(p);
    let inner = if a > vol.level as f64 { o } else { q };
    let label = vol.voxel_of(inner).map_or(0, |i| vol.labels[i]);
    (w.map(|x| x as f32), label)
}

/// Triangles of cell `c` as edge indices (0..12), in table order.
pub fn cell_triangles(case: usize) -> impl Iterator<Item = [usize; 3]> {
    let w = packed_table()[case];
    (0..tables::packed_count(w)).map(move |t| [0, 1, 2].map(|k| tables::packed_edge(w, 3 * t + k)))
}

/// A column code (bits: the samples at `(y, z)` = `(0,0)`, `(1,0)`, `(0,1)`,
/// `(1,1)` of one x plane of a cell) spread onto the cube's corners 0, 2, 4, 6;
/// shifted left by one, onto corners 1, 3, 5, 7.
const SPREAD: [u8; 16] = {
    let mut t = [0u8; 16];
    let mut c = 0;
    while c < 16 {
        t[c] = ((c & 1) | (c & 2) << 1 | (c & 4) << 2 | (c & 8) << 3) as u8;
        c += 1;
    }
    t
};

/// `v` cut into consecutive chunks of the given sizes (which sum to its length).
fn split_sizes<T>(mut v: &mut [T], sizes: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    for n in sizes {
        let (a, b) = std::mem::take(&mut v).split_at_mut(n);
        out.push(a);
        v = b;
    }
    out
}

/// CPU twin: the same arrays as the GPU pipeline, in the same order.
pub fn marching_cubes_cpu(vol: &McVolume) -> Result<McMesh> {
    vol.validate()?;
    let t0 = Instant::now();
    let cd = vol.cell_dims();
    let pd = vol.dims.map(|d| d + 2);
    let ncell = cd.iter().product::<usize>();
    // Inside bits on the padded sample lattice, one z plane per task.
    let mut ins = vec![false; pd.iter().product()];
    let plane = pd[0] * pd[1];
    ins.par_chunks_mut(plane)
        .enumerate()
        .filter(|(z, _)| (1..=vol.dims[2]).contains(z))
        .for_each(|(z, pl)| {
            for y in 1..=vol.dims[1] {
                let row = vol.dims[0] * ((y - 1) + vol.dims[1] * (z - 1));
                for x in 1..=vol.dims[0] {
                    pl[pd[0] * y + x] = vol.values[row + x - 1] > vol.level;
                }
            }
        });
    let sidx = |p: [usize; 3]| p[0] + pd[0] * (p[1] + pd[1] * p[2]);
    let (sx, sy, sz) = (1, pd[0], pd[0] * pd[1]);
    let table = packed_table();
    // Pass 1: cases and owned masks per cell, vertex offsets within each z
    // slice of cells (one task each), then the slices' offsets by a scan.
    let slice = cd[0] * cd[1];
    // Rows of cells all outside or all inside have no case and no vertex:
    // they are skipped (their `info` stays 0, read as "no triangles", and no
    // triangle looks up their offsets). Offsets are local to their slice.
    let mut info = vec![0u16; ncell];
    let mut vert_off = vec![0u32; ncell];
    let mut active_row = vec![false; cd[1] * cd[2]];
    let counts: Vec<[usize; 3]> = info
        .par_chunks_mut(slice.max(1))
        .zip(vert_off.par_chunks_mut(slice.max(1)))
        .zip(active_row.par_chunks_mut(cd[1].max(1)))
        .enumerate()
        .map(|(z, ((info, off), active))| {
            let (mut nv, mut nt, mut na) = (0usize, 0usize, 0usize);
            for y in 0..cd[1] {
                // A cell's x+1 corners are the next cell's x corners: read each
                // column of four samples once, as a 4-bit code.
                let s0 = sidx([0, y, z]);
                let column = |x: usize| {
                    let s = s0 + x * sx;
                    ins[s] as usize
                        | (ins[s + sy] as usize) << 1
                        | (ins[s + sz] as usize) << 2
                        | (ins[s + sy + sz] as usize) << 3
                };
                let mut left = column(0);
                if (left == 0 || left == 15) && (1..=cd[0]).all(|x| column(x) == left) {
                    continue;
                }
                active[y] = true;
                for x in 0..cd[0] {
                    let right = column(x + 1);
                    let case = SPREAD[left] as usize | (SPREAD[right] as usize) << 1;
                    // Owned edges leave corner 0 along x, y, z (corners 1, 2, 4).
                    let b0 = left & 1;
                    let mask = (b0 ^ (right & 1))
                        | (b0 ^ (left >> 1 & 1)) << 1
                        | (b0 ^ (left >> 2 & 1)) << 2;
                    left = right;
                    let ci = x + cd[0] * y;
                    info[ci] = (case | mask << 8) as u16;
                    off[ci] = nv as u32;
                    nv += mask.count_ones() as usize;
                    let c = tables::packed_count(table[case]);
                    nt += c;
                    na += (c > 0) as usize;
                }
            }
            [nv, nt, na]
        })
        .collect();
    let mut base = Vec::with_capacity(counts.len());
    let (mut nv, mut nt, mut na) = (0usize, 0usize, 0usize);
    for c in &counts {
        base.push(nv as u32);
        nv += c[0];
        nt += c[1];
        na += c[2];
    }
    // Pass 2: each slice writes its vertices and triangles straight into its
    // own range of the outputs (the serial order; no per-slice arrays).
    let mut out = McMesh {
        mesh: TriMesh {
            positions: vec![[0.0; 3]; nv],
            triangles: vec![[0; 3]; nt],
            labels: vec![0; nv],
        },
        vertex_edge: vec![0; nv],
        triangle_cell: vec![0; nt],
        stats: McStats::default(),
    };
    let nvs = counts.iter().map(|c| c[0]);
    let nts = counts.iter().map(|c| c[1]);
    let jobs: Vec<_> = split_sizes(&mut out.mesh.positions, nvs.clone())
        .into_iter()
        .zip(split_sizes(&mut out.mesh.labels, nvs.clone()))
        .zip(split_sizes(&mut out.vertex_edge, nvs))
        .zip(split_sizes(&mut out.mesh.triangles, nts.clone()))
        .zip(split_sizes(&mut out.triangle_cell, nts))
        .enumerate()
        .collect();
    jobs.into_par_iter()
        .for_each(|(z, ((((pos, lab), edge), tris), tcell))| {
            let (mut v, mut t) = (0, 0);
            let rows = (0..cd[1]).filter(|&y| active_row[y + cd[1] * z]);
            for ci in rows.flat_map(|y| {
                let r = z * slice + y * cd[0];
                r..r + cd[0]
            }) {
                let case = (info[ci] & 255) as usize;
                if tables::packed_count(table[case]) == 0 {
                    continue;
                }
                let c = cell_coords(cd, ci);
                let mask = (info[ci] >> 8) as usize;
                for a in 0..3 {
                    if mask >> a & 1 == 1 {
                        (pos[v], lab[v]) = edge_vertex(vol, c, a);
                        edge[v] = (ci * 3 + a) as u32;
                        v += 1;
                    }
                }
                for tri in cell_triangles(case) {
                    tris[t] = tri.map(|e| {
                        let (off, a) = edge_owner(e);
                        let oi = cell_index(cd, [c[0] + off[0], c[1] + off[1], c[2] + off[2]]);
                        let m = (info[oi] >> 8) as u32;
                        base[oi / slice] + vert_off[oi] + (m & ((1 << a) - 1)).count_ones()
                    });
                    tcell[t] = ci as u32;
                    t += 1;
                }
            }
        });
    out.stats = McStats {
        cells: ncell,
        active_cells: na,
        vertices: nv,
        triangles: nt,
        ms: t0.elapsed().as_secs_f64() * 1e3,
        ..Default::default()
    };
    Ok(out)
}

/// The uniform of every entry point.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
struct McParams {
    /// Voxel dims (unpadded).
    dims: [u32; 4],
    /// origin xyz, spacing.
    origin: [f32; 4],
    /// level, outside, active-cell count (as u32 bits), cell count (as u32 bits).
    level: f32,
    outside: f32,
    active: u32,
    cells: u32,
}

/// Cells per classify/compact thread: the scans run over `cells / GROUP`
/// partial sums (a software adapter spends most of its time in the scans).
pub const GROUP: usize = 8;

/// GPU pipeline (see module docs). Allocates per call; reads back the three totals
/// once (to size the outputs) and the mesh at the end.
pub fn marching_cubes_gpu(gpu: &Gpu, vol: &McVolume) -> Result<McMesh> {
    vol.validate()?;
    let t0 = Instant::now();
    let cd = vol.cell_dims();
    let ncell = cd.iter().product::<usize>();
    let ngroup = ncell.div_ceil(GROUP);
    let max_bind = gpu.limits.max_storage_buffer_binding_size as u64;
    if (ncell as u64) * 4 > max_bind || (vol.values.len() as u64) * 4 > max_bind {
        return Err(Error::Gpu(format!(
            "marching cubes: {ncell} cells exceed the adapter's {max_bind}-byte binding limit"
        )));
    }
    let mut prm = McParams {
        dims: [
            vol.dims[0] as u32,
            vol.dims[1] as u32,
            vol.dims[2] as u32,
            0,
        ],
        origin: [
            vol.origin[0] as f32,
            vol.origin[1] as f32,
            vol.origin[2] as f32,
            vol.spacing as f32,
        ],
        level: vol.level,
        outside: vol.outside,
        active: 0,
        cells: ncell as u32,
    };
    let uni = buffer::uniform(gpu, "mc-params", &prm);
    let table = buffer::uniform(gpu, "mc-table", &tables::TRI_TABLE);
    let values = buffer::storage(gpu, "mc-values", &vol.values);
    let labels = buffer::storage(gpu, "mc-labels", &vol.labels);
    let info = buffer::storage_zeroed(gpu, "mc-info", ncell * 4);
    let ntri = buffer::storage_zeroed(gpu, "mc-ntri", ngroup * 4);
    let nvert = buffer::storage_zeroed(gpu, "mc-nvert", ngroup * 4);
    let act = buffer::storage_zeroed(gpu, "mc-active", ngroup * 4);
    let classify = gpu.pipeline(&SOURCE, "classify")?;
    let bg = kernel::bind_at(
        gpu,
        &classify,
        0,
        &[
            (0, &uni),
            (1, &values),
            (3, &info),
            (4, &ntri),
            (5, &nvert),
            (6, &act),
            (11, &table),
        ],
    );
    let s_tri = Scan::new(gpu, &ntri, ngroup as u32)?;
    let s_vert = Scan::new(gpu, &nvert, ngroup as u32)?;
    let s_act = Scan::new(gpu, &act, ngroup as u32)?;
    let totals = buffer::storage_zeroed(gpu, "mc-totals", 16);
    let grid = kernel::grid_1d(ngroup as u32, 256);
    gpu.wait()?;
    let tk = Instant::now();
    let mut enc = gpu.device.create_command_encoder(&Default::default());
    kernel::dispatch(&mut enc, &classify, &[&bg], grid, None);
    s_tri.encode(&mut enc);
    s_vert.encode(&mut enc);
    s_act.encode(&mut enc);
    enc.copy_buffer_to_buffer(s_tri.total(), 0, &totals, 0, 4);
    enc.copy_buffer_to_buffer(s_vert.total(), 0, &totals, 4, 4);
    enc.copy_buffer_to_buffer(s_act.total(), 0, &totals, 8, 4);
    gpu.queue.submit([enc.finish()]);
    let t = buffer::read::<u32>(gpu, &totals, 3)?;
    let (nt, nv, na) = (t[0] as usize, t[1] as usize, t[2] as usize);
    let mut kernels_ms = tk.elapsed().as_secs_f64() * 1e3;
    let mut readback_ms = 0.0;
    drop((ntri, nvert));
    let mut out = McMesh {
        stats: McStats {
            cells: ncell,
            active_cells: na,
            vertices: nv,
            triangles: nt,
            ..Default::default()
        },
        ..Default::default()
    };
    if na > 0 {
        prm.active = na as u32;
        buffer::write(gpu, &uni, &[prm]);
        let recs = buffer::storage_zeroed(gpu, "mc-records", na * 16);
        let voff = buffer::storage_zeroed(gpu, "mc-vert-offsets", ncell * 4);
        let verts = buffer::storage_zeroed(gpu, "mc-verts", nv * 16);
        let vedge = buffer::storage_zeroed(gpu, "mc-vedge", nv * 4);
        let tris = buffer::storage_zeroed(gpu, "mc-tris", nt * 16);
        let compact = gpu.pipeline(&SOURCE, "compact")?;
        let emit = gpu.pipeline(&SOURCE, "emit")?;
        // compact: info(3), group offsets (4, 5, 6) -> records(7), per-cell vertex offsets(2)
        let bgc = kernel::bind_at(
            gpu,
            &compact,
            0,
            &[
                (0, &uni),
                (2, &voff),
                (3, &info),
                (4, s_tri.output()),
                (5, s_vert.output()),
                (6, s_act.output()),
                (7, &recs),
                (11, &table),
            ],
        );
        // emit: values(1), labels(12), info(3), per-cell vertex offsets(2), records(7), outputs 8, 9, 10
        let bge = kernel::bind_at(
            gpu,
            &emit,
            0,
            &[
                (0, &uni),
                (1, &values),
                (2, &voff),
                (3, &info),
                (7, &recs),
                (8, &verts),
                (9, &vedge),
                (10, &tris),
                (11, &table),
                (12, &labels),
            ],
        );
        gpu.wait()?;
        let tk = Instant::now();
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        kernel::dispatch(&mut enc, &compact, &[&bgc], grid, None);
        kernel::dispatch(
            &mut enc,
            &emit,
            &[&bge],
            kernel::grid_1d(na as u32, 64),
            None,
        );
        gpu.queue.submit([enc.finish()]);
        gpu.wait()?;
        kernels_ms += tk.elapsed().as_secs_f64() * 1e3;
        let tr0 = Instant::now();
        let v = buffer::read::<[u32; 4]>(gpu, &verts, nv)?;
        let tr = buffer::read::<[u32; 4]>(gpu, &tris, nt)?;
        out.vertex_edge = buffer::read::<u32>(gpu, &vedge, nv)?;
        out.mesh.positions = v
            .iter()
            .map(|w| [0, 1, 2].map(|k| f32::from_bits(w[k])))
            .collect();
        out.mesh.labels = v.iter().map(|w| w[3]).collect();
        out.mesh.triangles = tr.iter().map(|w| [w[0], w[1], w[2]]).collect();
        out.triangle_cell = tr.iter().map(|w| w[3]).collect();
        readback_ms = tr0.elapsed().as_secs_f64() * 1e3;
    }
    out.stats.ms = t0.elapsed().as_secs_f64() * 1e3;
    out.stats.kernels_ms = kernels_ms;
    out.stats.readback_ms = readback_ms;
    Ok(out)
}
