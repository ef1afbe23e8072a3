// Linearised penalty contact inside a GPU implicit step (host:
// src/solve/gpu_contact.rs; CPU twin: src/solve/contact.rs). Per term t,
// with its sparse gradient g in the model's unknowns:
//   V(u) = max(0, V0 + (g·u − g·u0)),  force −K V g,  stiffness −K g gᵀ while V > 0.
// force_dots (a workgroup per term) reduces g·u and g·v, force_scatter (a
// thread per touched free unknown, gathering over its terms: no atomics)
// adds a_f (−K V) g to out[off_f..] and a_v (−K (g·v)) g to out[off_kv..];
// op_dots / op_scatter add kc K g (g·p) to the CG product q. Entries of held
// unknowns (bit 31 of their index) count in g·u only: u there is constant, so
// they cancel against g·u0 as on the CPU, and v, p are zero there.

struct Params {
    nt: u32,      // terms
    ns: u32,      // free unknowns some term touches
    o_eidx: u32,  // offsets into idx: [tptr (nt+1) | eidx | sptr (ns+1) | sdof | sterm]
    o_sptr: u32,
    o_sdof: u32,
    o_sterm: u32,
    o_eg: u32,    // offsets into val: [(K, V0, g·u0) per term | eg | sg]
    o_sg: u32,
    off_u: u32,   // u_i = ub[off_u + i], v_i = vb[off_v + i]
    off_v: u32,
    off_f: u32,
    off_kv: u32,
    a_f: f32,
    a_v: f32,
    kc: f32,
    _p: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> idx: array<u32>;
@group(0) @binding(2) var<storage, read> val: array<f32>;
// Per term: −K V, −K_on (g·v), K_on (K while pressed, else 0), kc K_on (g·p).
@group(0) @binding(3) var<storage, read_write> coef: array<f32>;
@group(0) @binding(4) var<storage, read> ub: array<f32>;
@group(0) @binding(5) var<storage, read> vb: array<f32>;
@group(0) @binding(6) var<storage, read_write> outb: array<f32>;
@group(0) @binding(7) var<storage, read> pb: array<f32>;
@group(0) @binding(8) var<storage, read_write> qb: array<f32>;

const WG: u32 = 64u;
const HELD: u32 = 0x80000000u;
var<workgroup> sh: array<vec2<f32>, 64>;

// Workgroup tree sum of x (called in uniform control flow).
fn reduce2(li: u32, x: vec2<f32>) -> vec2<f32> {
    sh[li] = x;
    workgroupBarrier();
    var s = WG / 2u;
    loop {
        if (s == 0u) { break; }
        if (li < s) { sh[li] = sh[li] + sh[li + s]; }
        workgroupBarrier();
        s = s / 2u;
    }
    return sh[0];
}

fn item(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WG;
}

@compute @workgroup_size(64)
fn force_dots(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let t = wid.x;
    var acc = vec2<f32>(0.0);
    for (var k = idx[t] + li; k < idx[t + 1u]; k = k + WG) {
        let raw = idx[P.o_eidx + k];
        let i = raw & ~HELD;
        let g = val[P.o_eg + k];
        acc.x = acc.x + g * ub[P.off_u + i];
        if ((raw & HELD) == 0u) { acc.y = acc.y + g * vb[P.off_v + i]; }
    }
    let s = reduce2(li, acc);
    if (li == 0u) {
        let kk = val[3u * t];
        let vol = max(0.0, val[3u * t + 1u] + (s.x - val[3u * t + 2u]));
        let kon = select(0.0, kk, vol > 0.0);
        coef[4u * t] = -kk * vol;
        coef[4u * t + 1u] = -kon * s.y;
        coef[4u * t + 2u] = kon;
    }
}

@compute @workgroup_size(64)
fn force_scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = item(gid, nwg);
    if (s >= P.ns) { return; }
    let i = idx[P.o_sdof + s];
    var f = 0.0;
    var kv = 0.0;
    for (var k = idx[P.o_sptr + s]; k < idx[P.o_sptr + s + 1u]; k = k + 1u) {
        let t = idx[P.o_sterm + k];
        let g = val[P.o_sg + k];
        f = f + coef[4u * t] * g;
        kv = kv + coef[4u * t + 1u] * g;
    }
    outb[P.off_f + i] = outb[P.off_f + i] + P.a_f * f;
    outb[P.off_kv + i] = outb[P.off_kv + i] + P.a_v * kv;
}

@compute @workgroup_size(64)
fn op_dots(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let t = wid.x;
    var acc = vec2<f32>(0.0);
    for (var k = idx[t] + li; k < idx[t + 1u]; k = k + WG) {
        let raw = idx[P.o_eidx + k];
        if ((raw & HELD) == 0u) { acc.x = acc.x + val[P.o_eg + k] * pb[raw]; }
    }
    let s = reduce2(li, acc);
    if (li == 0u) {
        coef[4u * t + 3u] = P.kc * coef[4u * t + 2u] * s.x;
    }
}

@compute @workgroup_size(64)
fn op_scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = item(gid, nwg);
    if (s >= P.ns) { return; }
    let i = idx[P.o_sdof + s];
    var y = 0.0;
    for (var k = idx[P.o_sptr + s]; k < idx[P.o_sptr + s + 1u]; k = k + 1u) {
        y = y + coef[4u * idx[P.o_sterm + k] + 3u] * val[P.o_sg + k];
    }
    qb[i] = qb[i] + y;
}
