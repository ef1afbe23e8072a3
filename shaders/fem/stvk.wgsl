// St Venant-Kirchhoff on fine voxels, matrix-free by gather (no atomics): one
// thread per node sums, over incident voxels and their 8 Gauss points,
// -w h^2 P(F) gradN_c (force) or its derivative dP = dF S + F dS (K v).
// Same layout as corot.wgsl (binding 2 rot unused); binding 10 holds (lambda, mu)
// per element. kmat (rest stiffness) only feeds the block-Jacobi preconditioner.

struct Params {
    nn: u32,
    ne: u32,
    elem_off: u32,
    mode: u32,
    size: f32,
    s_f: f32,
    c_m: f32,
    c_k: f32,
    mc: f32,
    kc: f32,
    load: f32,
    h: f32,
    c_d: f32,     // rhs -= c_d m (v - v0): Newton iterations of a step
    _p0: u32,
    _p1: u32,
    _p2: u32,
}

//#include mat3

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> topo: array<u32>;
@group(0) @binding(3) var<storage, read_write> state: array<f32>;
@group(0) @binding(4) var<storage, read> node: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> kmat: array<f32>;
@group(0) @binding(6) var<storage, read_write> outb: array<f32>;
@group(0) @binding(7) var<storage, read_write> minv: array<f32>;
@group(0) @binding(8) var<storage, read> xin: array<f32>;
@group(0) @binding(10) var<storage, read> lame: array<vec2<f32>>;

//#include hex_nodes

fn x_of(n: u32) -> vec3<f32> {
    if (node[n].w < 0.0) { return vec3<f32>(0.0); }
    return vec3<f32>(xin[3u * n], xin[3u * n + 1u], xin[3u * n + 2u]);
}

// Unit-cube gradient of N_k at Gauss point gp.
fn grad(k: u32, gp: u32) -> vec3<f32> {
    let lo = 0.5 - 0.5 / sqrt(3.0);
    let hi = 0.5 + 0.5 / sqrt(3.0);
    let p = vec3<f32>(select(lo, hi, (gp & 1u) != 0u), select(lo, hi, (gp & 2u) != 0u), select(lo, hi, (gp & 4u) != 0u));
    let c = vec3<bool>((k & 1u) != 0u, (k & 2u) != 0u, (k & 4u) != 0u);
    let f = select(vec3<f32>(1.0) - p, p, c);
    let d = select(vec3<f32>(-1.0), vec3<f32>(1.0), c);
    return vec3<f32>(d.x * f.y * f.z, f.x * d.y * f.z, f.x * f.y * d.z);
}

fn svk(e: mat3x3<f32>, lm: vec2<f32>) -> mat3x3<f32> {
    let tr = e[0].x + e[1].y + e[2].z;
    return ident() * (lm.x * tr) + e * (2.0 * lm.y);
}

// Force (dv_from = 0) or K-hat product contributions of element e at its corner c.
// Returns (-P g_c summed, dP g_c summed) scaled by w h^2.
struct Pair {
    f: vec3<f32>,
    kv: vec3<f32>,
}

fn element(e: u32, c: u32, with_force: bool, use_state_v: bool) -> Pair {
    let lm = lame[e];
    var ue: array<vec3<f32>, 8>;
    var ve: array<vec3<f32>, 8>;
    for (var j = 0u; j < 8u; j = j + 1u) {
        let nj = enode(e, j);
        ue[j] = u_of(nj);
        if (use_state_v) { ve[j] = v_of(nj); } else { ve[j] = x_of(nj); }
    }
    let s = 0.125 * P.size * P.size;
    var out = Pair(vec3<f32>(0.0), vec3<f32>(0.0));
    for (var gp = 0u; gp < 8u; gp = gp + 1u) {
        var f = ident();
        var df = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
        for (var j = 0u; j < 8u; j = j + 1u) {
            let g = grad(j, gp) / P.size;
            f = f + mat3x3<f32>(ue[j] * g.x, ue[j] * g.y, ue[j] * g.z);
            df = df + mat3x3<f32>(ve[j] * g.x, ve[j] * g.y, ve[j] * g.z);
        }
        let e_gl = (transpose(f) * f - ident()) * 0.5;
        let st = svk(e_gl, lm);
        let gc = grad(c, gp);
        if (with_force) {
            out.f = out.f - (f * st) * gc * s;
        }
        let ftdf = transpose(f) * df;
        let de = (ftdf + transpose(ftdf)) * 0.5;
        let dp = df * st + f * svk(de, lm);
        out.kv = out.kv + dp * gc * s;
    }
    return out;
}

fn diag_block(e: u32, c: u32) -> mat3x3<f32> {
    let base = e * 576u + 3u * c * 24u + 3u * c;
    return mat3x3<f32>(
        vec3<f32>(kmat[base], kmat[base + 24u], kmat[base + 48u]),
        vec3<f32>(kmat[base + 1u], kmat[base + 25u], kmat[base + 49u]),
        vec3<f32>(kmat[base + 2u], kmat[base + 26u], kmat[base + 50u]));
}

@compute @workgroup_size(256)
fn rhs(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let n = item(gid, nwg);
    if (n >= P.nn) { return; }
    let nd = node[n];
    if (nd.w < 0.0) {
        for (var i = 0u; i < 3u; i = i + 1u) { outb[3u * n + i] = 0.0; }
        for (var i = 0u; i < 9u; i = i + 1u) { minv[9u * n + i] = select(0.0, 1.0, i % 4u == 0u); }
        return;
    }
    var acc_f = vec3<f32>(0.0);
    var acc_v = vec3<f32>(0.0);
    var blk = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    for (var i = topo[n]; i < topo[n + 1u]; i = i + 1u) {
        let ec = topo[P.nn + 1u + i];
        let e = ec / 8u;
        let c = ec % 8u;
        let r = element(e, c, true, true);
        acc_f = acc_f + r.f;
        acc_v = acc_v + r.kv;
        blk = blk + diag_block(e, c);
    }
    var kv = acc_v;
    if (P.c_k == 0.0) { kv = vec3<f32>(0.0); }
    let vn = v_of(n);
    let b = P.s_f * (P.load * nd.xyz + acc_f) - P.c_m * nd.w * vn - P.c_k * kv
        - P.c_d * nd.w * (vn - v0_of(n));
    outb[3u * n] = b.x;
    outb[3u * n + 1u] = b.y;
    outb[3u * n + 2u] = b.z;
    let a = blk * P.kc + ident() * (P.mc * nd.w);
    let d = determinant(a);
    var inv = ident();
    if (abs(d) > 0.0) {
        inv = transpose(mat3x3<f32>(cross(a[1], a[2]) / d, cross(a[2], a[0]) / d, cross(a[0], a[1]) / d));
    }
    for (var rr = 0u; rr < 3u; rr = rr + 1u) {
        for (var cc = 0u; cc < 3u; cc = cc + 1u) {
            minv[9u * n + 3u * rr + cc] = inv[cc][rr];
        }
    }
}

@compute @workgroup_size(256)
fn apply(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let n = item(gid, nwg);
    if (n >= P.nn) { return; }
    let xn = vec3<f32>(xin[3u * n], xin[3u * n + 1u], xin[3u * n + 2u]);
    let nd = node[n];
    if (nd.w < 0.0) {
        outb[3u * n] = xn.x;
        outb[3u * n + 1u] = xn.y;
        outb[3u * n + 2u] = xn.z;
        return;
    }
    var acc = vec3<f32>(0.0);
    for (var i = topo[n]; i < topo[n + 1u]; i = i + 1u) {
        let ec = topo[P.nn + 1u + i];
        acc = acc + element(ec / 8u, ec % 8u, false, false).kv;
    }
    let y = P.mc * nd.w * xn + P.kc * acc;
    outb[3u * n] = y.x;
    outb[3u * n + 1u] = y.y;
    outb[3u * n + 2u] = y.z;
}
