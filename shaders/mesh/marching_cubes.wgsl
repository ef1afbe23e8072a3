// Marching cubes on voxel centres as stream compaction (host: src/mesh/marching_cubes.rs).
// classify -> (3 scans on the host side) -> compact -> emit. Cells of the padded
// lattice: dims + 1 per axis; corner k of cell c is padded sample c + bits(k),
// i.e. voxel c + bits(k) - 1; samples in the padding ring take `outside`.

struct Params {
    dims: vec4<u32>,      // voxel dims (unpadded)
    origin: vec4<f32>,    // xyz, spacing
    level: f32,
    outside: f32,
    nactive: u32,         // number of active cells (compact/emit)
    cells: u32,           // number of cells
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> values: array<f32>;
@group(0) @binding(12) var<storage, read> labels: array<u32>;
@group(0) @binding(2) var<storage, read_write> voff: array<u32>;   // per-cell vertex offsets
// case | owned-cut-mask << 8
@group(0) @binding(3) var<storage, read_write> info: array<u32>;
// Per group of GROUP cells: counts (classify), then their scans (compact).
@group(0) @binding(4) var<storage, read_write> ntri: array<u32>;
@group(0) @binding(5) var<storage, read_write> nvert: array<u32>;
@group(0) @binding(6) var<storage, read_write> act: array<u32>;
@group(0) @binding(7) var<storage, read_write> recs: array<vec4<u32>>; // cell, tri off, vert off, case|mask
@group(0) @binding(8) var<storage, read_write> verts: array<vec4<u32>>; // xyz bits, label
@group(0) @binding(9) var<storage, read_write> vedge: array<u32>;
@group(0) @binding(10) var<storage, read_write> tris: array<vec4<u32>>; // i0 i1 i2 cell

// The case table (src/mesh/tables.rs TRI_TABLE, generated there), uploaded as a
// uniform: two cases per vec4, each low word then high word; 15 nibbles of edge
// indices, triangle count in the top nibble. Not a WGSL `const` array: indexing
// one with a runtime value makes lavapipe copy all 512 words into every
// invocation (measured: ~60 s pipeline build, ~40 us per active cell).
@group(0) @binding(11) var<uniform> TRI: array<vec4<u32>, 128>;

fn tri_word(case_: u32, hi: u32) -> u32 {
    let j = 2u * case_ + hi;
    return TRI[j / 4u][j % 4u];
}

// Corner a of edge e (EDGE_CORNERS[e][0]) as bits: edges 0-3 run along x,
// 4-7 along y, 8-11 along z; the two other coordinates are the bits of e % 4.
fn edge_base(e: u32) -> vec3<u32> {
    let axis = e / 4u;
    let r = e % 4u;
    let b0 = r & 1u;
    let b1 = (r >> 1u) & 1u;
    if (axis == 0u) { return vec3<u32>(0u, b0, b1); }
    if (axis == 1u) { return vec3<u32>(b0, 0u, b1); }
    return vec3<u32>(b0, b1, 0u);
}

fn cell_dims() -> vec3<u32> { return P.dims.xyz + vec3<u32>(1u); }

fn cell_coords(i: u32) -> vec3<u32> {
    let cd = cell_dims();
    return vec3<u32>(i % cd.x, (i / cd.x) % cd.y, i / (cd.x * cd.y));
}

fn cell_index(c: vec3<u32>) -> u32 {
    let cd = cell_dims();
    return c.x + cd.x * (c.y + cd.y * c.z);
}

fn in_grid(p: vec3<u32>) -> bool {
    return all(p >= vec3<u32>(1u)) && all(p <= P.dims.xyz);
}

fn voxel(p: vec3<u32>) -> u32 {
    let q = p - vec3<u32>(1u);
    return q.x + P.dims.x * (q.y + P.dims.y * q.z);
}

fn sample(p: vec3<u32>) -> f32 {
    if (in_grid(p)) { return values[voxel(p)]; }
    return P.outside;
}

fn item(gid: vec3<u32>, nwg: vec3<u32>, wg: u32) -> u32 {
    return gid.x + gid.y * nwg.x * wg;
}

const GROUP: u32 = 8u;

fn classify_cell(i: u32) -> u32 {
    let c = cell_coords(i);
    var case_ = 0u;
    for (var k = 0u; k < 8u; k++) {
        let p = c + vec3<u32>(k & 1u, (k >> 1u) & 1u, (k >> 2u) & 1u);
        if (sample(p) > P.level) { case_ |= 1u << k; }
    }
    let b0 = case_ & 1u;
    let mask = select(0u, 1u, b0 != ((case_ >> 1u) & 1u))
             | select(0u, 2u, b0 != ((case_ >> 2u) & 1u))
             | select(0u, 4u, b0 != ((case_ >> 4u) & 1u));
    return case_ | (mask << 8u);
}

// One thread per group of GROUP consecutive cells: info per cell, sums per group.
@compute @workgroup_size(256)
fn classify(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = item(gid, nwg, 256u);
    let first = g * GROUP;
    if (first >= P.cells) { return; }
    let last = min(first + GROUP, P.cells);
    var nt = 0u;
    var nv = 0u;
    var na = 0u;
    for (var i = first; i < last; i++) {
        let inf = classify_cell(i);
        info[i] = inf;
        let case_ = inf & 255u;
        nt += tri_word(case_, 1u) >> 28u;
        nv += countOneBits(inf >> 8u);
        na += select(0u, 1u, case_ != 0u && case_ != 255u);
    }
    ntri[g] = nt;
    nvert[g] = nv;
    act[g] = na;
}

// After the scans: ntri / nvert / act hold each group's first offsets.
@compute @workgroup_size(256)
fn compact(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = item(gid, nwg, 256u);
    let first = g * GROUP;
    if (first >= P.cells) { return; }
    let last = min(first + GROUP, P.cells);
    var to = ntri[g];
    var vo = nvert[g];
    var r = act[g];
    for (var i = first; i < last; i++) {
        let inf = info[i];
        let case_ = inf & 255u;
        voff[i] = vo;
        if (case_ != 0u && case_ != 255u) {
            recs[r] = vec4<u32>(i, to, vo, inf);
            r++;
        }
        to += tri_word(case_, 1u) >> 28u;
        vo += countOneBits(inf >> 8u);
    }
}

fn nibble(case_: u32, j: u32) -> u32 {
    let w = tri_word(case_, j / 8u);
    return (w >> (4u * (j % 8u))) & 15u;
}

@compute @workgroup_size(64)
fn emit(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let r = item(gid, nwg, 64u);
    if (r >= P.nactive) { return; }
    let rec = recs[r];
    let ci = rec.x;
    let case_ = rec.w & 255u;
    let mask = (rec.w >> 8u) & 7u;
    let c = cell_coords(ci);
    // Owned vertices.
    var k = 0u;
    let a0 = sample(c);
    for (var axis = 0u; axis < 3u; axis++) {
        if (((mask >> axis) & 1u) == 0u) { continue; }
        var q = c;
        q[axis] += 1u;
        let b = sample(q);
        let t = (P.level - a0) / (b - a0);
        var pf = vec3<f32>(c);
        pf[axis] += t;
        let w = P.origin.xyz + (pf - vec3<f32>(0.5)) * P.origin.w;
        let inner = select(q, c, a0 > P.level);
        var lab = 0u;
        if (in_grid(inner)) { lab = labels[voxel(inner)]; }
        let vid = rec.z + k;
        verts[vid] = vec4<u32>(bitcast<vec3<u32>>(w), lab);
        vedge[vid] = ci * 3u + axis;
        k++;
    }
    // Triangles.
    let count = tri_word(case_, 1u) >> 28u;
    for (var t = 0u; t < count; t++) {
        var ids = vec3<u32>(0u);
        for (var j = 0u; j < 3u; j++) {
            let e = nibble(case_, 3u * t + j);
            let axis = e / 4u;
            let oi = cell_index(c + edge_base(e));
            var om = mask;
            if (oi != ci) { om = (info[oi] >> 8u) & 7u; }
            ids[j] = voff[oi] + countOneBits(om & ((1u << axis) - 1u));
        }
        tris[rec.y + t] = vec4<u32>(ids, ci);
    }
}
