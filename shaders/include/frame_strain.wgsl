// The frames' strain measures and hyperelastic invariants, shared by
// point_force.wgsl and point_kv.wgsl (CPU twins src/material/strain.rs and
// src/material/law.rs). Needs the includer's uniform `prm` with a field
// `strain` (1: corotational, else Green-Lagrange).

//#include mat3

struct Strain { f: mat3x3<f32>, r: mat3x3<f32>, eps: mat3x3<f32>, j: f32 }

fn strain_eval(f: mat3x3<f32>, r: mat3x3<f32>) -> Strain {
    if (prm.strain == 1u) {
        let u = sym(transpose(r) * f);
        return Strain(f, r, u - ident(), determinant(u));
    }
    return Strain(f, ident(), (transpose(f) * f - ident()) * 0.5, determinant(f));
}

// P = (d eps / dF)^T sigma.
fn strain_pull(st: Strain, sig: mat3x3<f32>) -> mat3x3<f32> {
    if (prm.strain == 1u) { return st.r * sig; }
    return st.f * sig;
}

// sigma = (dC/d eps)^T X.
fn from_cauchy_green(st: Strain, x: mat3x3<f32>) -> mat3x3<f32> {
    if (prm.strain == 1u) {
        let u = ident() + st.eps;
        return x * u + u * x;
    }
    return x * 2.0;
}

// ---- laws (law.rs) ----
// Invariants from D = C - I (small near rest), so that the stress terms,
// which vanish at rest, are sums of small quantities in f32 rather than
// differences of O(1) ones: I - C^-1 i1/3 = D C^-1 - C^-1 tr D / 3 and
// i1 I - C - 2/3 i2 C^-1 = 2 D C^-1 + tr D I - D - 2/3 (2 tr D + q) C^-1 with
// i2 = 3 + 2 tr D + q, q = (tr D^2 - D:D)/2 (same values as law.rs).
struct Inv { c: mat3x3<f32>, ci: mat3x3<f32>, i1: f32, i2: f32, j: f32, s23: f32, a: mat3x3<f32>, b: mat3x3<f32> }

fn cauchy_green_minus_identity(st: Strain) -> mat3x3<f32> {
    if (prm.strain == 1u) { return st.eps * 2.0 + st.eps * st.eps; }
    return st.eps * 2.0;
}

fn invariants(st: Strain) -> Inv {
    let dm = cauchy_green_minus_identity(st);
    let c = ident() + dm;
    let det = determinant(c);
    var ci = ident();
    if (abs(det) > 1e-30) {
        // inverse by cofactors (rows are cross products of columns)
        ci = transpose(mat3x3<f32>(cross(c[1], c[2]), cross(c[2], c[0]), cross(c[0], c[1]))) * (1.0 / det);
    }
    let td = tr3(dm);
    let q = 0.5 * (td * td - ddot(dm, dm));
    let i1 = 3.0 + td;
    let i2 = 3.0 + 2.0 * td + q;
    let ja = max(abs(st.j), 1e-12);
    let s23 = pow(ja, -2.0 / 3.0);
    let dci = dm * ci;
    let a = (dci - ci * (td / 3.0)) * s23;
    let b = (dci * 2.0 + ident() * td - dm - ci * (2.0 / 3.0 * (2.0 * td + q))) * (s23 * s23);
    return Inv(c, ci, i1, i2, st.j, s23, a, b);
}

fn dpsi_dc(v: Inv, c10: f32, c01: f32, k: f32) -> mat3x3<f32> {
    let cc = v.ci * (0.5 * v.j);
    return v.a * c10 + v.b * c01 + cc * (k * (v.j - 1.0));
}
