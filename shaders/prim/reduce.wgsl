// Workgroup tree reduction: each workgroup folds 512 inputs into one partial.
// The host repeats the pass until one value remains (no float atomics).
// op: 0 sum, 1 max, 2 min, 3 min over strictly positive values (E_ref).

struct Params {
    n: u32,
    op: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var<storage, read_write> dst: array<f32>;

const WG: u32 = 256u;
var<workgroup> sh: array<f32, 256>;

fn identity(op: u32) -> f32 {
    if (op == 0u) { return 0.0; }
    if (op == 1u) { return bitcast<f32>(0xff800000u); } // -inf
    return bitcast<f32>(0x7f800000u);                     // +inf
}

fn combine(a: f32, b: f32, op: u32) -> f32 {
    if (op == 0u) { return a + b; }
    if (op == 1u) { return max(a, b); }
    return min(a, b);
}

fn load(i: u32, op: u32) -> f32 {
    if (i >= P.n) { return identity(op); }
    let v = src[i];
    if (op == 3u && !(v > 0.0)) { return identity(op); }
    return v;
}

@compute @workgroup_size(256)
fn main(
    @builtin(local_invocation_index) li: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let op = P.op;
    let group = wid.x + wid.y * nwg.x;
    // Surplus groups of a 2-D grid own no input (uniform per workgroup).
    if (group > 0u && group * (2u * WG) >= P.n) { return; }
    let i0 = group * (2u * WG) + li;
    sh[li] = combine(load(i0, op), load(i0 + WG, op), op);
    workgroupBarrier();
    var s = WG / 2u;
    loop {
        if (s == 0u) { break; }
        if (li < s) {
            sh[li] = combine(sh[li], sh[li + s], op);
        }
        workgroupBarrier();
        s = s / 2u;
    }
    if (li == 0u) {
        dst[group] = sh[0];
    }
}
