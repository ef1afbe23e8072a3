// Corotational hexahedral FEM, matrix-free by gather (no atomics): one thread per
// element computes its rotation; one thread per node gathers, over the elements
// incident to it (CSR), the rows of R K (R^T x - X) that belong to it.
//
// topo (u32): [inc_ptr (nn+1) | incidences e*8+corner | element nodes (8 per element)]
// rot: 3 vec4 rows of R per element. state: [u (3nn) | v (3nn) | v at step start (3nn)].
// node: (fext.xyz, mass); mass < 0 marks a fixed node (|mass| is its mass).
// kmat: 24x24 row-major rest stiffness per element (condensed on coarse levels).

struct Params {
    nn: u32,
    ne: u32,
    elem_off: u32,
    mode: u32,    // integrate: 0 first dynamic iteration (v0 = v, v += dv, u += h v),
                  // 1 static (u += du), 2 later Newton iterations (v += dv, u += h dv)
    size: f32,    // element edge length
    s_f: f32,     // rhs = s_f (load fext + f_el) - c_m m v - c_k Khat v
    c_m: f32,
    c_k: f32,
    mc: f32,      // operator = mc M + kc Khat
    kc: f32,
    load: f32,
    h: f32,
    c_d: f32,     // rhs -= c_d m (v - v0): Newton iterations of a step
    _p0: u32,
    _p1: u32,
    _p2: u32,
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> topo: array<u32>;
@group(0) @binding(2) var<storage, read_write> rot: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> state: array<f32>;
@group(0) @binding(4) var<storage, read> node: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> kmat: array<f32>;
@group(0) @binding(6) var<storage, read_write> outb: array<f32>;
@group(0) @binding(7) var<storage, read_write> minv: array<f32>;
@group(0) @binding(8) var<storage, read> xin: array<f32>;
@group(0) @binding(9) var<storage, read> dv: array<f32>;

//#include hex_nodes

fn corner(k: u32) -> vec3<f32> {
    return vec3<f32>(f32(k & 1u), f32((k >> 1u) & 1u), f32((k >> 2u) & 1u));
}

// Polar rotation of F (Higham iteration, fixed count; identity if det <= 0).
fn polar(f: mat3x3<f32>) -> mat3x3<f32> {
    var r = f;
    for (var it = 0u; it < 12u; it = it + 1u) {
        let d = determinant(r);
        if (!(d > 1e-12)) {
            return mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
        }
        // inverse transpose = cofactor / det
        let c0 = cross(r[1], r[2]);
        let c1 = cross(r[2], r[0]);
        let c2 = cross(r[0], r[1]);
        let it_m = mat3x3<f32>(c0, c1, c2) * (1.0 / d);
        r = (r + it_m) * 0.5;
    }
    return r;
}

@compute @workgroup_size(256)
fn rotations(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let e = item(gid, nwg);
    if (e >= P.ne) { return; }
    // F = sum_k x_k (outer) gradN_k(centre) / size; mat3x3 is column-major: F[b] = column b.
    var f = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    let u0 = u_of(enode(e, 0u));
    for (var k = 0u; k < 8u; k = k + 1u) {
        let c = corner(k);
        let x = (c - vec3<f32>(0.5)) * P.size + (u_of(enode(e, k)) - u0);
        let g = (c * 2.0 - vec3<f32>(1.0)) * (0.25 / P.size);
        f = f + mat3x3<f32>(x * g.x, x * g.y, x * g.z);
    }
    let r = polar(f);
    // store rows of R
    rot[3u * e] = vec4<f32>(r[0].x, r[1].x, r[2].x, 0.0);
    rot[3u * e + 1u] = vec4<f32>(r[0].y, r[1].y, r[2].y, 0.0);
    rot[3u * e + 2u] = vec4<f32>(r[0].z, r[1].z, r[2].z, 0.0);
}

struct Rot {
    r0: vec3<f32>,
    r1: vec3<f32>,
    r2: vec3<f32>,
}

fn rot_of(e: u32) -> Rot {
    return Rot(rot[3u * e].xyz, rot[3u * e + 1u].xyz, rot[3u * e + 2u].xyz);
}

fn rmul(r: Rot, g: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(r.r0, g), dot(r.r1, g), dot(r.r2, g));
}

fn rtmul(r: Rot, x: vec3<f32>) -> vec3<f32> {
    return r.r0 * x.x + r.r1 * x.y + r.r2 * x.z;
}

// Rows 3c..3c+2 of K_e times the 24-vector w (given per corner).
fn krows(e: u32, c: u32, w: array<vec3<f32>, 8>) -> vec3<f32> {
    var g = vec3<f32>(0.0);
    let base = e * 576u + 3u * c * 24u;
    for (var j = 0u; j < 8u; j = j + 1u) {
        let wj = w[j];
        for (var a = 0u; a < 3u; a = a + 1u) {
            let o = base + a * 24u + 3u * j;
            g[a] = g[a] + kmat[o] * wj.x + kmat[o + 1u] * wj.y + kmat[o + 2u] * wj.z;
        }
    }
    return g;
}

fn is_fixed(n: u32) -> bool {
    return node[n].w < 0.0;
}

// Right-hand side and block-Jacobi inverse of (mc M + kc Khat), one node per thread.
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
    let m = nd.w;
    var acc_f = vec3<f32>(0.0);
    var acc_v = vec3<f32>(0.0);
    var b0 = vec3<f32>(0.0);
    var b1 = vec3<f32>(0.0);
    var b2 = vec3<f32>(0.0);
    for (var i = topo[n]; i < topo[n + 1u]; i = i + 1u) {
        let ec = topo[P.nn + 1u + i];
        let e = ec / 8u;
        let c = ec % 8u;
        let r = rot_of(e);
        // K annihilates translations, so the element's mean displacement and
        // velocity are taken out before the product: in f32 a rigid drift of
        // 1e-2 m times K (~E h) would otherwise leave forces far above the
        // elastic ones (the static solve stalled at 3e-2 relative residual).
        // Corners are centred on the element for the same reason.
        var ubar = vec3<f32>(0.0);
        var vbar = vec3<f32>(0.0);
        for (var j = 0u; j < 8u; j = j + 1u) {
            let nj = enode(e, j);
            ubar = ubar + u_of(nj);
            vbar = vbar + v_of(nj);
        }
        ubar = ubar * 0.125;
        vbar = vbar * 0.125;
        var wx: array<vec3<f32>, 8>;
        var wv: array<vec3<f32>, 8>;
        for (var j = 0u; j < 8u; j = j + 1u) {
            let nj = enode(e, j);
            let cj = (corner(j) - vec3<f32>(0.5)) * P.size;
            wx[j] = (rtmul(r, cj) - cj) + rtmul(r, u_of(nj) - ubar);
            wv[j] = rtmul(r, v_of(nj) - vbar);
        }
        acc_f = acc_f + rmul(r, krows(e, c, wx));
        if (P.c_k != 0.0) {
            acc_v = acc_v + rmul(r, krows(e, c, wv));
        }
        // Diagonal block R K_cc R^T, column b = R K_cc (row b of R).
        let base = e * 576u + 3u * c * 24u + 3u * c;
        let kc = mat3x3<f32>(
            vec3<f32>(kmat[base], kmat[base + 24u], kmat[base + 48u]),
            vec3<f32>(kmat[base + 1u], kmat[base + 25u], kmat[base + 49u]),
            vec3<f32>(kmat[base + 2u], kmat[base + 26u], kmat[base + 50u]));
        b0 = b0 + rmul(r, kc * r.r0);
        b1 = b1 + rmul(r, kc * r.r1);
        b2 = b2 + rmul(r, kc * r.r2);
    }
    let f = P.load * nd.xyz - acc_f;
    let vn = v_of(n);
    let b = P.s_f * f - P.c_m * m * vn - P.c_k * acc_v - P.c_d * m * (vn - v0_of(n));
    outb[3u * n] = b.x;
    outb[3u * n + 1u] = b.y;
    outb[3u * n + 2u] = b.z;
    // A block (columns b0, b1, b2), inverted by cofactors.
    let a = mat3x3<f32>(b0 * P.kc, b1 * P.kc, b2 * P.kc)
        + mat3x3<f32>(vec3<f32>(P.mc * m, 0.0, 0.0), vec3<f32>(0.0, P.mc * m, 0.0), vec3<f32>(0.0, 0.0, P.mc * m));
    let d = determinant(a);
    var inv = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    if (abs(d) > 0.0) {
        // inverse = transpose(cofactor) / det; rows of inverse are cross products of columns.
        let i0 = cross(a[1], a[2]) / d;
        let i1 = cross(a[2], a[0]) / d;
        let i2 = cross(a[0], a[1]) / d;
        // i0, i1, i2 are the ROWS of the inverse.
        inv = transpose(mat3x3<f32>(i0, i1, i2));
    }
    for (var rr = 0u; rr < 3u; rr = rr + 1u) {
        for (var cc = 0u; cc < 3u; cc = cc + 1u) {
            minv[9u * n + 3u * rr + cc] = inv[cc][rr];
        }
    }
}

// CG operator: y = mc M x + kc Khat x on free nodes (x taken as 0 at fixed ones), y = x at fixed.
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
        let e = ec / 8u;
        let c = ec % 8u;
        let r = rot_of(e);
        // As in rhs: the element mean is a translation, which K annihilates.
        var xe: array<vec3<f32>, 8>;
        var xbar = vec3<f32>(0.0);
        for (var j = 0u; j < 8u; j = j + 1u) {
            let nj = enode(e, j);
            var xj = vec3<f32>(xin[3u * nj], xin[3u * nj + 1u], xin[3u * nj + 2u]);
            if (is_fixed(nj)) { xj = vec3<f32>(0.0); }
            xe[j] = xj;
            xbar = xbar + xj;
        }
        xbar = xbar * 0.125;
        var w: array<vec3<f32>, 8>;
        for (var j = 0u; j < 8u; j = j + 1u) {
            w[j] = rtmul(r, xe[j] - xbar);
        }
        acc = acc + rmul(r, krows(e, c, w));
    }
    let y = P.mc * nd.w * xn + P.kc * acc;
    outb[3u * n] = y.x;
    outb[3u * n + 1u] = y.y;
    outb[3u * n + 2u] = y.z;
}

// State update from the solver's solution dv (one thread per node).
@compute @workgroup_size(256)
fn integrate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let n = item(gid, nwg);
    if (n >= P.nn) { return; }
    let fixed = node[n].w < 0.0;
    let o = 3u * P.nn;
    for (var a = 0u; a < 3u; a = a + 1u) {
        let i = 3u * n + a;
        if (fixed) {
            state[i] = 0.0;
            state[o + i] = 0.0;
        } else if (P.mode == 0u) {
            let v0 = state[o + i];
            state[2u * o + i] = v0;
            let v = v0 + dv[i];
            state[o + i] = v;
            state[i] = state[i] + P.h * v;
        } else if (P.mode == 2u) {
            state[o + i] = state[o + i] + dv[i];
            state[i] = state[i] + P.h * dv[i];
        } else {
            state[i] = state[i] + dv[i];
        }
    }
}
