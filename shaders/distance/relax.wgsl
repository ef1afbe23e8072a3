// One Jacobi Bellman-Ford pass of the k-nearest compliance distance on the
// 26-neighbour graph (gather: each thread owns its voxel and reads the 26
// neighbours' lists from `src`, writes its merged list to `dst`).
// State per slot: (bitcast dist, label); label NONE = unused slot.
// `counter[0]` gets +1 per workgroup that changed something (host clears it
// before the pass it wants to check).

struct Params {
    nx: u32, ny: u32, nz: u32, k: u32,
    n: u32, order: u32, _p0: u32, _p1: u32,
    h: f32, _f0: f32, _f1: f32, _f2: f32,
}

const NONE: u32 = 0xffffffffu;
const MAXK: u32 = 8u;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> comp: array<f32>;
@group(0) @binding(2) var<storage, read> src: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read_write> counter: array<atomic<u32>>;

var<private> kd: array<f32, 8>;
var<private> kl: array<u32, 8>;
var<workgroup> wg_changed: atomic<u32>;

fn better(d: f32, l: u32, d2: f32, l2: u32) -> bool {
    return d < d2 || (d == d2 && l < l2);
}

// Inserts (d, l) keeping the list sorted with distinct labels; true if it changed.
fn insert(d: f32, l: u32, k: u32) -> bool {
    var pos = k;
    for (var s = 0u; s < k; s++) {
        if (kl[s] == l) { pos = s; break; }
    }
    if (pos < k) {
        if (!better(d, l, kd[pos], kl[pos])) { return false; }
    } else {
        if (kl[k - 1u] != NONE && !better(d, l, kd[k - 1u], kl[k - 1u])) { return false; }
        pos = k - 1u;
    }
    kd[pos] = d;
    kl[pos] = l;
    loop {
        if (pos == 0u) { break; }
        let q = pos - 1u;
        if (!(kl[q] == NONE || better(d, l, kd[q], kl[q]))) { break; }
        kd[pos] = kd[q];
        kl[pos] = kl[q];
        kd[q] = d;
        kl[q] = l;
        pos = q;
    }
    return true;
}

@compute @workgroup_size(256)
fn main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    if (lid == 0u) { atomicStore(&wg_changed, 0u); }
    workgroupBarrier();
    let i = gid.x + gid.y * nwg.x * 256u;
    var changed = false;
    if (i < P.n) {
        let k = P.k;
        for (var s = 0u; s < MAXK; s++) {
            if (s < k) {
                let e = src[i * k + s];
                kd[s] = bitcast<f32>(e.x);
                kl[s] = e.y;
            }
        }
        let ci = comp[i];
        if (ci > 0.0) {
            let x = i32(i % P.nx);
            let y = i32((i / P.nx) % P.ny);
            let z = i32(i / (P.nx * P.ny));
            for (var dz = -1; dz <= 1; dz++) {
                for (var dy = -1; dy <= 1; dy++) {
                    for (var dx = -1; dx <= 1; dx++) {
                        let m = abs(dx) + abs(dy) + abs(dz);
                        let xx = x + dx;
                        let yy = y + dy;
                        let zz = z + dz;
                        if (m == 0 || xx < 0 || yy < 0 || zz < 0 || xx >= i32(P.nx)
                            || yy >= i32(P.ny) || zz >= i32(P.nz)) {
                            continue;
                        }
                        let j = u32(xx) + P.nx * (u32(yy) + P.ny * u32(zz));
                        let cj = comp[j];
                        if (!(cj > 0.0)) { continue; }
                        var len = 1.0;
                        if (m == 2) { len = 1.4142135623730951; }
                        if (m == 3) { len = 1.7320508075688772; }
                        let w = P.h * len * (0.5 * (ci + cj));
                        for (var s = 0u; s < k; s++) {
                            let e = src[j * k + s];
                            if (e.y == NONE) { break; }
                            if (insert(bitcast<f32>(e.x) + w, e.y, k)) { changed = true; }
                        }
                    }
                }
            }
        }
        for (var s = 0u; s < MAXK; s++) {
            if (s < k) {
                dst[i * k + s] = vec2<u32>(bitcast<u32>(kd[s]), kl[s]);
            }
        }
    }
    if (changed) { atomicStore(&wg_changed, 1u); }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_changed) != 0u) {
        atomicAdd(&counter[0], 1u);
    }
}

// ---------------------------------------------------------------------------
// Tile-local relaxation, nearest source only (k = 1).
// A workgroup owns a TX×TY×TZ tile; it loads the tile plus a 1-voxel halo from
// `src` into workgroup memory and repeats Jacobi min-plus sweeps inside it
// (halo values fixed) until the tile stops changing or MAX_INNER sweeps, then
// writes the interior to `dst`. Every value stays the length of a real path
// and the order of relaxations does not change the fixed point (the update is
// monotone), so the global fixed point is the same as `main`'s: a global pass
// only has to carry fronts across tile borders.

const TX: u32 = 8u;
const TY: u32 = 8u;
const TZ: u32 = 4u;
const HX: u32 = 10u; // TX + 2
const HY: u32 = 10u; // TY + 2
const HN: u32 = 600u; // HX * HY * (TZ + 2)
const MAX_INNER: u32 = 8u;

var<workgroup> td: array<f32, 600>;
var<workgroup> tl: array<u32, 600>;
var<workgroup> tc: array<f32, 600>;
var<workgroup> t_any: atomic<u32>;
var<workgroup> t_flag: u32;

@compute @workgroup_size(256)
fn tiled(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let ntx = (P.nx + TX - 1u) / TX;
    let nty = (P.ny + TY - 1u) / TY;
    let ntz = (P.nz + TZ - 1u) / TZ;
    let tile = wid.x + wid.y * nwg.x;
    // Whole workgroups leave together (uniform), before any barrier.
    if (tile >= ntx * nty * ntz) { return; }
    let ox = i32((tile % ntx) * TX) - 1;
    let oy = i32(((tile / ntx) % nty) * TY) - 1;
    let oz = i32((tile / (ntx * nty)) * TZ) - 1;
    for (var e = lid; e < HN; e += 256u) {
        let xx = ox + i32(e % HX);
        let yy = oy + i32((e / HX) % HY);
        let zz = oz + i32(e / (HX * HY));
        var c = 0.0;
        var d = bitcast<f32>(0x7f7fffffu);
        var l = NONE;
        if (xx >= 0 && yy >= 0 && zz >= 0 && xx < i32(P.nx) && yy < i32(P.ny) && zz < i32(P.nz)) {
            let j = u32(xx) + P.nx * (u32(yy) + P.ny * u32(zz));
            c = comp[j];
            let s = src[j];
            d = bitcast<f32>(s.x);
            l = s.y;
        }
        tc[e] = c;
        td[e] = d;
        tl[e] = l;
    }
    // This thread's interior voxel.
    let lx = lid % TX + 1u;
    let ly = (lid / TX) % TY + 1u;
    let lz = lid / (TX * TY) + 1u;
    let me = lx + HX * (ly + HY * lz);
    let gx = ox + i32(lx);
    let gy = oy + i32(ly);
    let gz = oz + i32(lz);
    let inside = gx < i32(P.nx) && gy < i32(P.ny) && gz < i32(P.nz);
    workgroupBarrier();
    let ci = tc[me];
    let live = inside && ci > 0.0;
    let d0 = td[me];
    let l0 = tl[me];
    var bd = d0;
    var bl = l0;
    for (var it = 0u; it < MAX_INNER; it++) {
        if (lid == 0u) { atomicStore(&t_any, 0u); }
        workgroupBarrier();
        var moved = false;
        if (live) {
            for (var dz = -1; dz <= 1; dz++) {
                for (var dy = -1; dy <= 1; dy++) {
                    for (var dx = -1; dx <= 1; dx++) {
                        let m = abs(dx) + abs(dy) + abs(dz);
                        if (m == 0) { continue; }
                        let q = u32(i32(me) + dx + i32(HX) * (dy + i32(HY) * dz));
                        let lq = tl[q];
                        if (lq == NONE) { continue; }
                        let cj = tc[q];
                        if (!(cj > 0.0)) { continue; }
                        var len = 1.0;
                        if (m == 2) { len = 1.4142135623730951; }
                        if (m == 3) { len = 1.7320508075688772; }
                        let w = P.h * len * (0.5 * (ci + cj));
                        let nd = td[q] + w;
                        if (bl == NONE || better(nd, lq, bd, bl)) {
                            bd = nd;
                            bl = lq;
                            moved = true;
                        }
                    }
                }
            }
        }
        if (moved) { atomicStore(&t_any, 1u); }
        workgroupBarrier();
        if (moved) {
            td[me] = bd;
            tl[me] = bl;
        }
        if (lid == 0u) { t_flag = atomicLoad(&t_any); }
        if (workgroupUniformLoad(&t_flag) == 0u) { break; }
    }
    if (inside) {
        let i = u32(gx) + P.nx * (u32(gy) + P.ny * u32(gz));
        dst[i] = vec2<u32>(bitcast<u32>(bd), bl);
    }
    if (lid == 0u) { atomicStore(&wg_changed, 0u); }
    workgroupBarrier();
    if (inside && (bd != d0 || bl != l0)) { atomicStore(&wg_changed, 1u); }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_changed) != 0u) {
        atomicAdd(&counter[0], 1u);
    }
}
