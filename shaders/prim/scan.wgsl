// Exclusive prefix sum of u32, Blelloch style: each workgroup scans 512 values
// in shared memory and writes its block total; the host scans the totals
// recursively and `add_offsets` adds each block's offset back.

struct Params {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;
@group(0) @binding(2) var<storage, read_write> dst: array<u32>;
@group(0) @binding(3) var<storage, read_write> sums: array<u32>;

const WG: u32 = 256u;
const BLOCK: u32 = 512u;
var<workgroup> sh: array<u32, 512>;

fn group_index(wid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return wid.x + wid.y * nwg.x;
}

@compute @workgroup_size(256)
fn scan_blocks(
    @builtin(local_invocation_index) li: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let g = group_index(wid, nwg);
    let base = g * BLOCK;
    // Surplus groups of a 2-D grid own no block (uniform per workgroup).
    if (g > 0u && base >= P.n) { return; }
    let a = base + 2u * li;
    sh[2u * li] = select(0u, src[min(a, P.n - 1u)], a < P.n);
    sh[2u * li + 1u] = select(0u, src[min(a + 1u, P.n - 1u)], a + 1u < P.n);
    // Up-sweep.
    var offset = 1u;
    var d = BLOCK / 2u;
    loop {
        if (d == 0u) { break; }
        workgroupBarrier();
        if (li < d) {
            let ai = offset * (2u * li + 1u) - 1u;
            let bi = offset * (2u * li + 2u) - 1u;
            sh[bi] = sh[bi] + sh[ai];
        }
        offset = offset * 2u;
        d = d / 2u;
    }
    workgroupBarrier();
    if (li == 0u) {
        sums[g] = sh[BLOCK - 1u];
        sh[BLOCK - 1u] = 0u;
    }
    // Down-sweep.
    d = 1u;
    loop {
        if (d >= BLOCK) { break; }
        offset = offset / 2u;
        workgroupBarrier();
        if (li < d) {
            let ai = offset * (2u * li + 1u) - 1u;
            let bi = offset * (2u * li + 2u) - 1u;
            let t = sh[ai];
            sh[ai] = sh[bi];
            sh[bi] = sh[bi] + t;
        }
        d = d * 2u;
    }
    workgroupBarrier();
    if (a < P.n) { dst[a] = sh[2u * li]; }
    if (a + 1u < P.n) { dst[a + 1u] = sh[2u * li + 1u]; }
}

// dst[i] += sums[block(i)], where `sums` now holds the scanned block totals.
@compute @workgroup_size(256)
fn add_offsets(
    @builtin(local_invocation_index) li: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let g = group_index(wid, nwg);
    if (g > 0u && g * BLOCK >= P.n) { return; }
    let a = g * BLOCK + 2u * li;
    let off = sums[g];
    if (a < P.n) { dst[a] = dst[a] + off; }
    if (a + 1u < P.n) { dst[a + 1u] = dst[a + 1u] + off; }
}
