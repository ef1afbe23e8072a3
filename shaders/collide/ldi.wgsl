// Layered depth images of one pair of closed surfaces along x, y and z
// (src/collide/ldi_gpu.rs; CPU twin src/collide/ldi.rs, fill rule src/collide/grid.rs).
//
// raster: one thread per (axis, triangle) appends a fragment to every pixel whose
//   centre its projection covers, through a u32 atomic per pixel.
// walk:   one thread per pixel sorts its fragments, walks the two winding numbers,
//   writes a workgroup partial of the overlap length (workgroups never straddle
//   two axes: each axis' pixels start at a multiple of WG) and adds the gradient
//   in fixed point (i32 atomics, `scale` units per pixel area: no float atomics).

struct Params {
    lo: vec4<f32>,       // box min (xyz)
    dims: vec4<u32>,     // nu0, nv0, nu1, nv1
    dims2: vec4<u32>,    // nu2, nv2, slots, ntri
    offs: vec4<u32>,     // first pixel of each axis (multiples of WG), total pixels
    scale: vec4<f32>,    // fixed-point units per pixel area (x)
    inv: vec4<f32>,      // inverse cell edge per world axis (xyz)
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> tris: array<vec4<u32>>;   // i0, i1, i2, body
@group(0) @binding(3) var<storage, read_write> count: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> frags: array<vec4<u32>>; // depth, tri|exit<<31, b0, b1
@group(0) @binding(5) var<storage, read_write> partial: array<f32>;
@group(0) @binding(6) var<storage, read_write> grad: array<atomic<i32>>;
@group(0) @binding(7) var<storage, read_write> stats: array<atomic<u32>>; // overflow, fragments

const WG: u32 = 64u;
const MAX_SLOTS: u32 = 64u;

fn axis_dims(k: u32) -> vec2<u32> {
    if (k == 0u) { return P.dims.xy; }
    if (k == 1u) { return P.dims.zw; }
    return P.dims2.xy;
}

fn axis_off(k: u32) -> u32 {
    if (k == 0u) { return P.offs.x; }
    if (k == 1u) { return P.offs.y; }
    return P.offs.z;
}

fn comp(p: vec3<f32>, a: u32) -> f32 {
    if (a == 0u) { return p.x; }
    if (a == 1u) { return p.y; }
    return p.z;
}

fn project(k: u32, p: vec3<f32>) -> vec2<f32> {
    let u = (k + 1u) % 3u;
    let v = (k + 2u) % 3u;
    let m = P.lo.xyz;
    let inv = P.inv.xyz;
    return vec2<f32>((comp(p, u) - comp(m, u)) * comp(inv, u) - 0.5, (comp(p, v) - comp(m, v)) * comp(inv, v) - 0.5);
}

fn lex_le(a: vec2<f32>, b: vec2<f32>) -> bool {
    return a.x < b.x || (a.x == b.x && a.y <= b.y);
}

// Canonical edge function (endpoints in lexicographic order), unperturbed.
fn side(a0: vec2<f32>, b0: vec2<f32>, p: vec2<f32>) -> f32 {
    var a = a0;
    var b = b0;
    if (!lex_le(a0, b0)) { a = b0; b = a0; }
    return (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
}

// The same, moved off zero by the symbolic (eps, eps^2) shift of p.
fn edge(a0: vec2<f32>, b0: vec2<f32>, p: vec2<f32>) -> f32 {
    var a = a0;
    var b = b0;
    if (!lex_le(a0, b0)) { a = b0; b = a0; }
    let e = (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
    if (e != 0.0) { return e; }
    if (b.y != a.y) { return a.y - b.y; }
    return b.x - a.x;
}

fn inside(s: f32, e: f32) -> bool {
    return s != 0.0 && ((e > 0.0) == (s > 0.0));
}

@compute @workgroup_size(64)
fn raster(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let item = gid.x + gid.y * nwg.x * WG;
    let ntri = P.dims2.w;
    if (item >= 3u * ntri) { return; }
    let k = item / ntri;
    let ti = item % ntri;
    let t = tris[ti];
    let p0 = pos[t.x].xyz;
    let p1 = pos[t.y].xyz;
    let p2 = pos[t.z].xyz;
    let q0 = project(k, p0);
    let q1 = project(k, p1);
    let q2 = project(k, p2);
    let d = axis_dims(k);
    let lo = max(ceil(min(min(q0, q1), q2)), vec2<f32>(0.0));
    let hi = min(floor(max(max(q0, q1), q2)), vec2<f32>(f32(d.x) - 1.0, f32(d.y) - 1.0));
    if (lo.x > hi.x || lo.y > hi.y) { return; }
    let s0 = side(q0, q1, q2);
    let s1 = side(q1, q2, q0);
    let s2 = side(q2, q0, q1);
    let area = (q1.x - q0.x) * (q2.y - q0.y) - (q1.y - q0.y) * (q2.x - q0.x);
    if (area == 0.0) { return; }
    let exit_bit = select(1u << 31u, 0u, area < 0.0);
    let z0 = comp(p0, k);
    let z1 = comp(p1, k);
    let z2 = comp(p2, k);
    let slots = P.dims2.z;
    let off = axis_off(k);
    for (var j = u32(lo.y); j <= u32(hi.y); j++) {
        for (var i = u32(lo.x); i <= u32(hi.x); i++) {
            let c = vec2<f32>(f32(i), f32(j));
            if (!(inside(s0, edge(q0, q1, c)) && inside(s1, edge(q1, q2, c)) && inside(s2, edge(q2, q0, c)))) {
                continue;
            }
            let b0 = ((q2.x - q1.x) * (c.y - q1.y) - (q2.y - q1.y) * (c.x - q1.x)) / area;
            let b1 = ((q0.x - q2.x) * (c.y - q2.y) - (q0.y - q2.y) * (c.x - q2.x)) / area;
            let depth = b0 * z0 + b1 * z1 + (1.0 - b0 - b1) * z2;
            let px = off + i + d.x * j;
            let n = atomicAdd(&count[px], 1u);
            if (n < slots) {
                frags[px * slots + n] = vec4<u32>(bitcast<u32>(depth), ti | exit_bit, bitcast<u32>(b0), bitcast<u32>(b1));
            }
        }
    }
}

var<workgroup> sh: array<f32, 64>;

// Strict order of two fragments: depth, then triangle (body a's triangles first).
fn before(a: vec4<u32>, b: vec4<u32>) -> bool {
    let da = bitcast<f32>(a.x);
    let db = bitcast<f32>(b.x);
    if (da != db) { return da < db; }
    return (a.y & 0x7fffffffu) < (b.y & 0x7fffffffu);
}

fn add_grad(f: vec4<u32>, k: u32, w: f32) {
    let t = tris[f.y & 0x7fffffffu];
    let b0 = bitcast<f32>(f.z);
    let b1 = bitcast<f32>(f.w);
    let s = w * P.scale.x;
    atomicAdd(&grad[3u * t.x + k], i32(round(s * b0)));
    atomicAdd(&grad[3u * t.y + k], i32(round(s * b1)));
    atomicAdd(&grad[3u * t.z + k], i32(round(s * (1.0 - b0 - b1))));
}

@compute @workgroup_size(64)
fn walk(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) li: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let group = wid.x + wid.y * nwg.x;
    let px = group * WG + li;
    var len = 0.0;
    var k = 0u;
    if (px >= P.offs.y) { k = 1u; }
    if (px >= P.offs.z) { k = 2u; }
    let d = axis_dims(k);
    let local = px - axis_off(k);
    let slots = P.dims2.z;
    if (px < P.offs.w && local < d.x * d.y) {
        let n = atomicLoad(&count[px]);
        if (n > slots) {
            atomicAdd(&stats[0], n - slots);
            atomicAdd(&stats[1], slots);
        } else if (n > 0u) {
            atomicAdd(&stats[1], n);
            var list: array<vec4<u32>, MAX_SLOTS>;
            for (var i = 0u; i < n; i++) {
                let f = frags[px * slots + i];
                var j = i;
                loop {
                    // Two tests: naga may not short-circuit `||`.
                    if (j == 0u) { break; }
                    if (!before(f, list[j - 1u])) { break; }
                    list[j] = list[j - 1u];
                    j--;
                }
                list[j] = f;
            }
            var wa = 0i;
            var wb = 0i;
            var prev = 0.0;
            for (var i = 0u; i < n; i++) {
                let f = list[i];
                let depth = bitcast<f32>(f.x);
                let was = wa > 0 && wb > 0;
                if (was) { len += depth - prev; }
                let delta = select(1i, -1i, (f.y >> 31u) == 1u);
                if (tris[f.y & 0x7fffffffu].w == 0u) { wa += delta; } else { wb += delta; }
                let now = wa > 0 && wb > 0;
                if (was != now) { add_grad(f, k, select(-1.0, 1.0, was)); }
                prev = depth;
            }
        }
    }
    sh[li] = len;
    workgroupBarrier();
    for (var s = WG / 2u; s > 0u; s = s / 2u) {
        if (li < s) { sh[li] += sh[li + s]; }
        workgroupBarrier();
    }
    if (li == 0u) { partial[group] = sh[0]; }
}
