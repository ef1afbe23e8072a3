// Per-frame passes of the GPU implicit Euler step (eq. 5.5), so that a step
// never reads back: `precondition` (rigid frames: mass block rotated to the
// current orientation, block-Jacobi inverse of cm M + ck K_rest by
// Gauss-Jordan), `rhs` (b = h (f + f_ext - alpha M v - (beta + h) K_s v), with
// the A-form force and K v projected onto the DOFs) and `integrate`
// (v += dv, q += h v; rigid orientation by eq. 5.6, renormalised). With
// more than one nonlinear iteration per step (newton_steps, as on the CPU):
// `accumulate` (v_trial += dv), `trial` (q = q0 + h v_trial) and `residual`
// (g = -M (v_trial - v0) + h (f + f_ext - alpha M v_trial - beta K_s v_trial)
// at the trial state).
// kind: 0 affine/quadratic (DOFs = A-form), 1 rigid linear blending, 2 rigid
// dual quaternions (point kernels already give DOF-form forces in the first 6
// of each frame's 12 slots; external forces are A-form as for kind 1).

// rotating: affine/quadratic frames take the spin of their rate as an exact
// rotation (the CPU's FrameState::apply_rotating), 0 for the linear A + hV.
struct Params { nf: u32, nd: u32, na: u32, kind: u32, h: f32, alpha: f32, beta: f32, cm: f32, ck: f32, rotating: u32, pad1: u32, pad2: u32 }

@group(0) @binding(0) var<uniform> prm: Params;
@group(0) @binding(1) var<storage, read_write> frames: array<f32>;
@group(0) @binding(2) var<storage, read_write> tq: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> vel: array<f32>;
@group(0) @binding(4) var<storage, read> fixed: array<u32>;
// Elastic force then K v (gathered, A-form; DOF-form for kind 2), nf*na each.
@group(0) @binding(5) var<storage, read> fk: array<f32>;
// External force: A-form gravity/loads, then (kind 2) the DOF-form point-load
// force of the current state (first 6 of 12 per frame), nf*na each.
@group(0) @binding(6) var<storage, read> fx: array<f32>;
@group(0) @binding(7) var<storage, read_write> vtrial: array<f32>;
@group(0) @binding(8) var<storage, read_write> mass: array<f32>;
@group(0) @binding(9) var<storage, read_write> rhs_out: array<f32>;
// Rigid: (m, s.xyz), inertia rows (3 vec4, w unused) in the rest orientation.
@group(0) @binding(10) var<storage, read> rigid_mass: array<vec4<f32>>;
@group(0) @binding(11) var<storage, read> krest: array<f32>;
@group(0) @binding(12) var<storage, read_write> minv: array<f32>;
@group(0) @binding(13) var<storage, read> dv: array<f32>;
// Start-of-step state (nonlinear iterations restore and offset from it).
@group(0) @binding(14) var<storage, read> frames0: array<f32>;
@group(0) @binding(15) var<storage, read> tq0: array<vec4<f32>>;

fn rot_of(f: u32) -> mat3x3<f32> {
    let b = f * 12u + 1u;
    return mat3x3<f32>(
        vec3<f32>(frames[b], frames[b + 4u], frames[b + 8u]),
        vec3<f32>(frames[b + 1u], frames[b + 5u], frames[b + 9u]),
        vec3<f32>(frames[b + 2u], frames[b + 6u], frames[b + 10u]));
}

fn skew(v: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(vec3<f32>(0.0, v.z, -v.y), vec3<f32>(-v.z, 0.0, v.x), vec3<f32>(v.y, -v.x, 0.0));
}

@compute @workgroup_size(64)
fn precondition(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let r = rot_of(f);
    let m = rigid_mass[4u * f];
    let i0 = mat3x3<f32>(rigid_mass[4u * f + 1u].xyz, rigid_mass[4u * f + 2u].xyz, rigid_mass[4u * f + 3u].xyz);
    // i0 holds rows as columns: transpose back (the inertia is symmetric anyway).
    let ii = r * transpose(i0) * transpose(r);
    let sx = skew(r * m.yzw);
    var a = array<f32, 72>();
    for (var row = 0u; row < 6u; row++) {
        for (var c = 0u; c < 6u; c++) {
            var mv = 0.0;
            if (row < 3u && c < 3u) { if (row == c) { mv = m.x; } }
            else if (row < 3u) { mv = -sx[c - 3u][row]; }
            else if (c < 3u) { mv = sx[c][row - 3u]; }
            else { mv = ii[c - 3u][row - 3u]; }
            mass[f * 36u + row * 6u + c] = mv;
            a[row * 12u + c] = prm.cm * mv + prm.ck * krest[f * 36u + row * 6u + c];
            a[row * 12u + 6u + c] = select(0.0, 1.0, row == c);
        }
    }
    var ok = fixed[f] == 0u;
    // Gauss-Jordan with partial pivoting on [A | I].
    for (var c = 0u; c < 6u && ok; c++) {
        var piv = c;
        for (var rr = c + 1u; rr < 6u; rr++) {
            if (abs(a[rr * 12u + c]) > abs(a[piv * 12u + c])) { piv = rr; }
        }
        let pv = a[piv * 12u + c];
        if (!(abs(pv) > 1e-30)) { ok = false; break; }
        for (var k = 0u; k < 12u; k++) {
            let t = a[c * 12u + k];
            a[c * 12u + k] = a[piv * 12u + k] / pv;
            if (piv != c) { a[piv * 12u + k] = t; }
        }
        // when piv == c the row was divided in place above
        for (var rr = 0u; rr < 6u; rr++) {
            if (rr == c) { continue; }
            let fct = a[rr * 12u + c];
            for (var k = 0u; k < 12u; k++) { a[rr * 12u + k] -= fct * a[c * 12u + k]; }
        }
    }
    for (var row = 0u; row < 6u; row++) {
        for (var c = 0u; c < 6u; c++) {
            var v = select(0.0, 1.0, row == c);
            if (ok) { v = a[row * 12u + 6u + c]; }
            minv[f * 36u + row * 6u + c] = v;
        }
    }
}

// A-form generalised force of frame f projected onto its DOFs (rigid:
// force and torque sum_c R_c x X_c).
fn project(f: u32, r: mat3x3<f32>, src: u32, i: u32) -> f32 {
    let a = f * prm.na;
    let kvo = prm.nf * prm.na;
    if (prm.kind == 0u) {
        if (src == 0u) { return fk[a + i]; }
        if (src == 1u) { return fk[kvo + a + i]; }
        return fx[a + i];
    }
    if (prm.kind == 2u && src < 2u) {
        if (src == 0u) { return fk[a + i]; }
        return fk[kvo + a + i];
    }
    var x = array<f32, 12>();
    for (var k = 0u; k < 12u; k++) {
        if (src == 0u) { x[k] = fk[a + k]; } else if (src == 1u) { x[k] = fk[kvo + a + k]; } else { x[k] = fx[a + k]; }
    }
    if (i < 3u) { return x[i * 4u]; }
    var tau = vec3<f32>(0.0);
    for (var k = 0u; k < 3u; k++) {
        tau += cross(r[k], vec3<f32>(x[1u + k], x[5u + k], x[9u + k]));
    }
    return tau[i - 3u];
}

// Elastic + external force of frame f, DOF i (projected).
fn force_dof(f: u32, r: mat3x3<f32>, i: u32) -> f32 {
    var fe = project(f, r, 2u, i);
    if (prm.kind == 2u) { fe += fx[prm.nf * prm.na + f * 12u + i]; }
    return project(f, r, 0u, i) + fe;
}

fn frame_rot(f: u32) -> mat3x3<f32> {
    if (prm.kind != 0u) { return rot_of(f); }
    return mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
}

@compute @workgroup_size(64)
fn rhs(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let nd = prm.nd;
    if (fixed[f] != 0u) {
        for (var i = 0u; i < nd; i++) { rhs_out[f * nd + i] = 0.0; }
        return;
    }
    let r = frame_rot(f);
    for (var i = 0u; i < nd; i++) {
        var mv = 0.0;
        for (var j = 0u; j < nd; j++) { mv += mass[(f * nd + i) * nd + j] * vel[f * nd + j]; }
        let ki = project(f, r, 1u, i);
        rhs_out[f * nd + i] = prm.h * (force_dof(f, r, i) - prm.alpha * mv + (prm.beta + prm.h) * ki);
    }
}

// Backward Euler residual at the trial state (K v is K v_trial there).
@compute @workgroup_size(64)
fn residual(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let nd = prm.nd;
    if (fixed[f] != 0u) {
        for (var i = 0u; i < nd; i++) { rhs_out[f * nd + i] = 0.0; }
        return;
    }
    let r = frame_rot(f);
    for (var i = 0u; i < nd; i++) {
        var mv = 0.0;
        var mdv = 0.0;
        for (var j = 0u; j < nd; j++) {
            let m = mass[(f * nd + i) * nd + j];
            mv += m * vtrial[f * nd + j];
            mdv += m * (vtrial[f * nd + j] - vel[f * nd + j]);
        }
        let ki = project(f, r, 1u, i);
        rhs_out[f * nd + i] = -mdv + prm.h * (force_dof(f, r, i) - prm.alpha * mv + prm.beta * ki);
    }
}

// v_trial += dv on free frames (held frames stay 0).
@compute @workgroup_size(64)
fn accumulate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let nd = prm.nd;
    for (var i = 0u; i < nd; i++) {
        var v = 0.0;
        if (fixed[f] == 0u) { v = vtrial[f * nd + i] + dv[f * nd + i]; }
        vtrial[f * nd + i] = v;
    }
}

@compute @workgroup_size(64)
fn integrate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let nd = prm.nd;
    let hold = fixed[f] != 0u;
    for (var i = 0u; i < nd; i++) {
        var v = 0.0;
        if (!hold) { v = vel[f * nd + i] + dv[f * nd + i]; }
        vel[f * nd + i] = v;
    }
    if (hold) { return; }
    let h = prm.h;
    if (prm.kind == 0u) {
        if (prm.rotating != 0u) {
            var a: array<f32, 30>;
            var v: array<f32, 30>;
            for (var i = 0u; i < nd; i++) { a[i] = frames[f * prm.na + i]; v[i] = vel[f * nd + i]; }
            let r = rotate_apply(&a, &v, nd / 3u, h);
            for (var i = 0u; i < nd; i++) { frames[f * prm.na + i] = a[i]; }
            // The rate of a spinning frame turns with it (non-translation columns).
            let d = nd / 3u;
            for (var c = 1u; c < d; c++) {
                let x = r * vec3<f32>(v[c], v[d + c], v[2u * d + c]);
                for (var row = 0u; row < 3u; row++) { vel[f * nd + row * d + c] = x[row]; }
            }
            return;
        }
        for (var i = 0u; i < nd; i++) { frames[f * prm.na + i] += h * vel[f * nd + i]; }
        return;
    }
    let t = tq[2u * f].xyz + h * vec3<f32>(vel[f * 6u], vel[f * 6u + 1u], vel[f * 6u + 2u]);
    let w = 0.5 * h * vec3<f32>(vel[f * 6u + 3u], vel[f * 6u + 4u], vel[f * 6u + 5u]);
    set_rigid(f, t, tq[2u * f + 1u], w);
}

// Rigid frame f: position t, orientation q0 turned by eq. 5.6 with half-angle
// vector w, renormalised; A-form refreshed.
fn set_rigid(f: u32, t: vec3<f32>, q0: vec4<f32>, w: vec3<f32>) {
    let q = normalize(q0 + qmul(vec4<f32>(w, 0.0), q0));
    tq[2u * f] = vec4<f32>(t, 0.0);
    tq[2u * f + 1u] = q;
    let x = q.x; let y = q.y; let z = q.z; let ww = q.w;
    let rm = mat3x3<f32>(
        vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + ww * z), 2.0 * (x * z - ww * y)),
        vec3<f32>(2.0 * (x * y - ww * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + ww * x)),
        vec3<f32>(2.0 * (x * z + ww * y), 2.0 * (y * z - ww * x), 1.0 - 2.0 * (x * x + y * y)));
    for (var row = 0u; row < 3u; row++) {
        frames[f * 12u + row * 4u] = t[row];
        for (var k = 0u; k < 3u; k++) { frames[f * 12u + row * 4u + 1u + k] = rm[k][row]; }
    }
}

// Trial state q0 + h v_trial (held frames keep q0).
@compute @workgroup_size(64)
fn trial(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let nd = prm.nd;
    var s = prm.h;
    if (fixed[f] != 0u) { s = 0.0; }
    if (prm.kind == 0u) {
        if (prm.rotating != 0u) {
            var a: array<f32, 30>;
            var v: array<f32, 30>;
            for (var i = 0u; i < nd; i++) { a[i] = frames0[f * prm.na + i]; v[i] = vtrial[f * nd + i]; }
            let r = rotate_apply(&a, &v, nd / 3u, s);
            for (var i = 0u; i < nd; i++) { frames[f * prm.na + i] = a[i]; }
            return;
        }
        for (var i = 0u; i < nd; i++) { frames[f * prm.na + i] = frames0[f * prm.na + i] + s * vtrial[f * nd + i]; }
        return;
    }
    let t = tq0[2u * f].xyz + s * vec3<f32>(vtrial[f * 6u], vtrial[f * 6u + 1u], vtrial[f * 6u + 2u]);
    let w = 0.5 * s * vec3<f32>(vtrial[f * 6u + 3u], vtrial[f * 6u + 4u], vtrial[f * 6u + 5u]);
    set_rigid(f, t, tq0[2u * f + 1u], w);
}

// Polar rotation of l (Higham iteration; identity when l is singular or
// inverted, where the CPU's robust polar differs only in degenerate cases).
fn polar_rot(l: mat3x3<f32>) -> mat3x3<f32> {
    var r = l;
    for (var it = 0u; it < 16u; it++) {
        let d = determinant(r);
        if (!(d > 1e-20)) {
            return mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
        }
        let it_m = mat3x3<f32>(cross(r[1], r[2]), cross(r[2], r[0]), cross(r[0], r[1])) * (1.0 / d);
        r = (r + it_m) * 0.5;
    }
    return r;
}

// A-form a (3 rows of d) <- the rotating update with rate v over s (the CPU's
// FrameState::apply_rotating): spin Ω = skew(V_L Qᵀ) with Q the polar rotation
// of the linear part L, R = exp(sΩ); translation += s v_0, other columns
// A_c <- R A_c + s (V_c - Ω A_c). Returns R.
fn rotate_apply(a: ptr<function, array<f32, 30>>, v: ptr<function, array<f32, 30>>, d: u32, s: f32) -> mat3x3<f32> {
    let l = mat3x3<f32>(
        vec3<f32>((*a)[1u], (*a)[d + 1u], (*a)[2u * d + 1u]),
        vec3<f32>((*a)[2u], (*a)[d + 2u], (*a)[2u * d + 2u]),
        vec3<f32>((*a)[3u], (*a)[d + 3u], (*a)[2u * d + 3u]));
    let vl = mat3x3<f32>(
        vec3<f32>((*v)[1u], (*v)[d + 1u], (*v)[2u * d + 1u]),
        vec3<f32>((*v)[2u], (*v)[d + 2u], (*v)[2u * d + 2u]),
        vec3<f32>((*v)[3u], (*v)[d + 3u], (*v)[2u * d + 3u]));
    // As on the CPU: only a well-conditioned near-rotation spins (det L >=
    // 0.5 (|L|_F / sqrt 3)^3); others keep the linear update.
    let scale = (dot(l[0], l[0]) + dot(l[1], l[1]) + dot(l[2], l[2])) / 3.0;
    let well = determinant(l) >= 0.5 * scale * sqrt(scale);
    let q = polar_rot(l);
    let w = vl * transpose(q);
    var om = (w - transpose(w)) * 0.5;
    if (!well) { om = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0)); }
    // Ω = skew(ω): ω = (Ω_zy, Ω_xz, Ω_yx); mat3x3 is column-major (m[col][row]).
    let axis = vec3<f32>(om[1][2], om[2][0], om[0][1]);
    let len = length(axis);
    let th = len * s;
    var r = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    if (th > 1e-30) {
        let k = axis / len;
        let kk = skew(k);
        r = r + kk * sin(th) + (kk * kk) * (1.0 - cos(th));
    }
    for (var row = 0u; row < 3u; row++) { (*a)[row * d] = (*a)[row * d] + s * (*v)[row * d]; }
    for (var c = 1u; c < d; c++) {
        let ac = vec3<f32>((*a)[c], (*a)[d + c], (*a)[2u * d + c]);
        let vc = vec3<f32>((*v)[c], (*v)[d + c], (*v)[2u * d + c]);
        let nc = r * ac + (vc - om * ac) * s;
        for (var row = 0u; row < 3u; row++) { (*a)[row * d + c] = nc[row]; }
    }
    return r;
}

// Position-space Newton with a line search (affine/quadratic frames; the
// CPU's frames/newton.rs): the unknown is the end state x (A-form), the
// step's velocity its chord (x - x0)/h. Trials x = retract(xk, dir, alpha h)
// follow the rotating update; `ls_accept` keeps the trial of least
// incremental potential
//   Psi(x) = W(x) + 1/2 (v - v0)^T M (v - v0) - h f_ext.v + 1/2 h alpha v^T M v,
// all on the device (no readback): scal = [Psi of xbest, first iteration
// flag (dir = dv + v0), Psi of the last trial, accepted trials, H0].
struct Ls { step: f32, pad0: f32, pad1: f32, pad2: f32 }
@group(0) @binding(16) var<storage, read_write> xk: array<f32>;
@group(0) @binding(17) var<storage, read_write> xbest: array<f32>;
@group(0) @binding(18) var<storage, read_write> scal: array<f32>;
@group(0) @binding(19) var<storage, read> energy: array<f32>;
@group(0) @binding(20) var<uniform> ls: Ls;

//#include quat

// Step start: xk = xbest = x0, Psi(xbest) = +inf, first iteration.
@compute @workgroup_size(64)
fn ls_reset(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f == 0u) { scal[0] = 3.0e38; scal[1] = 1.0; scal[2] = 0.0; scal[3] = 0.0; scal[4] = 3.0e38; }
    if (f >= prm.nf) { return; }
    for (var i = 0u; i < prm.na; i++) {
        xk[f * prm.na + i] = frames0[f * prm.na + i];
        xbest[f * prm.na + i] = frames0[f * prm.na + i];
    }
}

// Next Newton iteration from xbest: xk = frames = xbest, v_trial its chord.
@compute @workgroup_size(64)
fn ls_begin(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f == 0u) { scal[1] = 0.0; }
    if (f >= prm.nf) { return; }
    let hold = fixed[f] != 0u;
    for (var i = 0u; i < prm.na; i++) {
        let k = f * prm.na + i;
        xk[k] = xbest[k];
        frames[k] = xbest[k];
        vtrial[k] = select((xbest[k] - frames0[k]) / prm.h, 0.0, hold);
    }
}

// Trial state retract(xk, dv (+ v0 on the first iteration), ls.step).
@compute @workgroup_size(64)
fn ls_trial(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let nd = prm.nd;
    var a: array<f32, 30>;
    var v: array<f32, 30>;
    for (var i = 0u; i < nd; i++) {
        a[i] = xk[f * prm.na + i];
        v[i] = dv[f * nd + i] + scal[1] * vel[f * nd + i];
    }
    if (fixed[f] == 0u) {
        if (prm.rotating != 0u) {
            _ = rotate_apply(&a, &v, nd / 3u, ls.step);
        } else {
            for (var i = 0u; i < nd; i++) { a[i] += ls.step * v[i]; }
        }
    }
    for (var i = 0u; i < nd; i++) { frames[f * prm.na + i] = a[i]; }
}

var<workgroup> part: array<vec2<f32>, 64>;
var<workgroup> take_w: u32;

// At `frames` (energies of the force pass there): Psi and the total energy
// H = W + 1/2 v^T M v - h f_ext.v (relative to x0's gravity potential);
// xbest = frames when Psi is lower and H stays within H0 = Psi(x0) =
// W0 + 1/2 v0^T M v0, the step's start energy (the energy safeguard: an
// unconverged iterate never ends a step above it). One workgroup.
@compute @workgroup_size(64)
fn ls_accept(@builtin(local_invocation_id) lid: vec3<u32>) {
    let t = lid.x;
    let nd = prm.nd;
    let h = prm.h;
    var s = vec2<f32>(0.0);
    let n = arrayLength(&energy);
    for (var k = t; k < n; k += 64u) { s += vec2<f32>(energy[k]); }
    for (var f = t; f < prm.nf; f += 64u) {
        if (fixed[f] != 0u) { continue; }
        for (var i = 0u; i < nd; i++) {
            let vi = (frames[f * nd + i] - frames0[f * nd + i]) / h;
            var mv = 0.0;
            var mdv = 0.0;
            for (var j = 0u; j < nd; j++) {
                let m = mass[(f * nd + i) * nd + j];
                let vj = (frames[f * nd + j] - frames0[f * nd + j]) / h;
                mv += m * vj;
                mdv += m * (vj - vel[f * nd + j]);
            }
            let g = h * fx[f * nd + i] * vi;
            s += vec2<f32>(
                0.5 * (vi - vel[f * nd + i]) * mdv - g + 0.5 * h * prm.alpha * vi * mv,
                0.5 * vi * mv - g);
        }
    }
    part[t] = s;
    workgroupBarrier();
    for (var w = 32u; w > 0u; w = w >> 1u) {
        if (t < w) { part[t] += part[t + w]; }
        workgroupBarrier();
    }
    if (t == 0u) {
        let psi = part[0].x;
        let e = part[0].y;
        // The reset's evaluation at x0 sets the bound H0 = Psi(x0).
        if (scal[3] == 0.0) { scal[4] = psi; }
        var tk = 0u;
        // NaN compares false: a non-finite trial is never kept.
        if (psi < scal[0] && e <= scal[4]) { tk = 1u; scal[0] = psi; scal[3] += 1.0; }
        scal[2] = psi;
        take_w = tk;
    }
    let take = workgroupUniformLoad(&take_w);
    if (take != 0u) {
        for (var k = t; k < prm.nf * prm.na; k += 64u) { xbest[k] = frames[k]; }
    }
}

// Step end: frames = xbest, v = its chord (held frames 0).
@compute @workgroup_size(64)
fn ls_finish(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    if (f >= prm.nf) { return; }
    let hold = fixed[f] != 0u;
    for (var i = 0u; i < prm.na; i++) {
        let k = f * prm.na + i;
        frames[k] = xbest[k];
        vel[k] = select((xbest[k] - frames0[k]) / prm.h, 0.0, hold);
    }
}
