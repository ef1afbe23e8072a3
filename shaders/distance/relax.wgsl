// One Jacobi Bellman-Ford pass of the k-nearest compliance distance on the
// 26-neighbour graph (gather: each thread owns its voxel and reads the 26
// neighbours' lists from `src`, writes its merged list to `dst`).
// State per slot: (bitcast dist, label); label NONE = unused slot.
// `counter[0]` gets +1 per workgroup that changed something (host clears it
// before the pass it wants to check). Voxels whose neighbourhood did not change
// in the previous pass skip (`flag_prev`, see below).

struct Params {
    nx: u32, ny: u32, nz: u32, k: u32,
    n: u32, order: u32, _p0: u32, _p1: u32,
    h: f32, _f0: f32, _f1: f32, _f2: f32,
    // Z-slab of this dispatch (src/gpu/slab.rs): planes [z0, z1); `src` and
    // `dst` are bound from voxel `base` on. comp and the flags are whole.
    base: u32, z0: u32, z1: u32, _q: u32,
}

const NONE: u32 = 0xffffffffu;
const MAXK: u32 = 8u;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> comp: array<f32>;
@group(0) @binding(2) var<storage, read> src: array<vec2<u32>>;
@group(0) @binding(3) var<storage, read_write> dst: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read_write> counter: array<atomic<u32>>;
// Changed in the previous pass / in this one: tile flags (tiled entries),
// then one flag per voxel. The host clears `flag_cur` before each pass.
@group(0) @binding(5) var<storage, read> flag_prev: array<u32>;
@group(0) @binding(6) var<storage, read_write> flag_cur: array<u32>;

var<private> kd: array<f32, 8>;
var<private> kl: array<u32, 8>;
var<workgroup> wg_changed: atomic<u32>;

fn better(d: f32, l: u32, d2: f32, l2: u32) -> bool {
    return d < d2 || (d == d2 && l < l2);
}

// Inserts (d, l) keeping the list sorted with distinct labels; true if it changed.
fn insert(d: f32, l: u32, k: u32) -> bool {
    // Not better than the worst kept entry: no improvement (a kept entry of
    // label l is at most that far already).
    if (kl[k - 1u] != NONE && !better(d, l, kd[k - 1u], kl[k - 1u])) { return false; }
    var pos = k;
    for (var s = 0u; s < k; s++) {
        if (kl[s] == l) { pos = s; break; }
    }
    if (pos < k) {
        if (!better(d, l, kd[pos], kl[pos])) { return false; }
    } else {
        pos = k - 1u; // the worst entry, beaten (checked above) or unused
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
    let i = P.z0 * P.nx * P.ny + gid.x + gid.y * nwg.x * 256u;
    var changed = false;
    // Active voxels (flags after the tile flags, here none): a voxel none of
    // whose 27-neighbourhood changed in the previous pass would reproduce its
    // value, which both ping-pong buffers already hold: it skips the pass.
    let x = i32(i % P.nx);
    let y = i32((i / P.nx) % P.ny);
    let z = i32(i / (P.nx * P.ny));
    var act = false;
    if (i < P.z1 * P.nx * P.ny) {
        for (var dz = -1; dz <= 1; dz++) {
            for (var dy = -1; dy <= 1; dy++) {
                for (var dx = -1; dx <= 1; dx++) {
                    let xx = x + dx;
                    let yy = y + dy;
                    let zz = z + dz;
                    if (xx < 0 || yy < 0 || zz < 0 || xx >= i32(P.nx) || yy >= i32(P.ny)
                        || zz >= i32(P.nz)) {
                        continue;
                    }
                    if (flag_prev[u32(xx) + P.nx * (u32(yy) + P.ny * u32(zz))] != 0u) {
                        act = true;
                    }
                }
            }
        }
    }
    if (act) {
        let k = P.k;
        for (var s = 0u; s < MAXK; s++) {
            if (s < k) {
                let e = src[(i - P.base) * k + s];
                kd[s] = bitcast<f32>(e.x);
                kl[s] = e.y;
            }
        }
        let ci = comp[i];
        if (ci > 0.0) {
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
                            let e = src[(j - P.base) * k + s];
                            if (e.y == NONE) { break; }
                            if (insert(bitcast<f32>(e.x) + w, e.y, k)) { changed = true; }
                        }
                    }
                }
            }
        }
        for (var s = 0u; s < MAXK; s++) {
            if (s < k) {
                dst[(i - P.base) * k + s] = vec2<u32>(bitcast<u32>(kd[s]), kl[s]);
            }
        }
        if (changed) { flag_cur[i] = 1u; }
    }
    if (changed) { atomicStore(&wg_changed, 1u); }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_changed) != 0u) {
        atomicAdd(&counter[0], 1u);
    }
}

// ---------------------------------------------------------------------------
// Tile-local relaxation, 2 ≤ k ≤ 4 slots, with active tiles and voxels.
// A workgroup owns a TX×TY×TZ tile; it loads the tile's k-lists plus a 1-voxel
// halo from `src` into workgroup memory and repeats Jacobi sweeps of the same
// merge rule as `main` inside it (halo fixed) until the tile stops changing or
// MAX_INNER sweeps, then writes the interior to `dst`. Every entry stays the
// length of a real path from its label and lists only improve, so the fixed
// point is `main`'s (the exact k-nearest graph distance): a global pass only
// carries fronts across tile borders.
// Active tiles and voxels: `flag_prev` holds one flag per tile, then one per
// voxel, set if it changed in the previous pass (all set before the first).
// A tile whose own and 26 neighbours' tile flags are all 0 has the same inputs
// as in the previous pass, which left it unchanged, and both ping-pong buffers
// already hold its values: it returns at once. Inside a tile, a voxel merges
// its neighbours only if one of them changed in the previous sweep (sweep 0:
// itself or a neighbour changed in the previous pass): merging the same
// candidates twice changes nothing. That is the FIM active list, with no
// compaction, and makes the work follow the fronts.

const TX: u32 = 8u;
const TY: u32 = 4u;
const TZ: u32 = 4u;
const HX: u32 = 10u; // TX + 2
const HY: u32 = 6u; // TY + 2
const HN: u32 = 360u; // HX * HY * (TZ + 2)
const TK: u32 = 4u; // slots per halo voxel in workgroup memory
const MAX_INNER: u32 = 8u;

var<workgroup> ts: array<vec2<u32>, 1440>; // HN * TK
var<workgroup> tc: array<f32, 360>;
var<workgroup> tf: array<u32, 360>; // changed in the previous sweep
var<workgroup> t_any: atomic<u32>;
var<workgroup> t_flag: u32;

// 1 if tile (tx, ty, tz) or one of its 26 neighbours changed in the previous pass.
fn tile_active(tx: u32, ty: u32, tz: u32, ntx: u32, nty: u32, ntz: u32) -> u32 {
    var act = 0u;
    for (var dz = -1; dz <= 1; dz++) {
        for (var dy = -1; dy <= 1; dy++) {
            for (var dx = -1; dx <= 1; dx++) {
                let ax = i32(tx) + dx;
                let ay = i32(ty) + dy;
                let az = i32(tz) + dz;
                if (ax < 0 || ay < 0 || az < 0 || ax >= i32(ntx) || ay >= i32(nty)
                    || az >= i32(ntz)) {
                    continue;
                }
                act |= flag_prev[u32(ax) + ntx * (u32(ay) + nty * u32(az))];
            }
        }
    }
    return act;
}

@compute @workgroup_size(128)
fn tiled(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let ntx = (P.nx + TX - 1u) / TX;
    let nty = (P.ny + TY - 1u) / TY;
    let ntz = (P.nz + TZ - 1u) / TZ;
    let ntiles = ntx * nty * ntz;
    let tile = (P.z0 / TZ) * ntx * nty + wid.x + wid.y * nwg.x;
    // Whole workgroups leave together (uniform), before any barrier.
    if (tile >= min(ntiles, ((P.z1 + TZ - 1u) / TZ) * ntx * nty)) { return; }
    let tx = tile % ntx;
    let ty = (tile / ntx) % nty;
    let tz = tile / (ntx * nty);
    if (lid == 0u) { t_flag = tile_active(tx, ty, tz, ntx, nty, ntz); }
    if (workgroupUniformLoad(&t_flag) == 0u) { return; }
    let k = P.k;
    let ox = i32(tx * TX) - 1;
    let oy = i32(ty * TY) - 1;
    let oz = i32(tz * TZ) - 1;
    for (var e = lid; e < HN; e += 128u) {
        let xx = ox + i32(e % HX);
        let yy = oy + i32((e / HX) % HY);
        let zz = oz + i32(e / (HX * HY));
        var c = 0.0;
        let inb = xx >= 0 && yy >= 0 && zz >= 0 && xx < i32(P.nx) && yy < i32(P.ny)
            && zz < i32(P.nz);
        var j = 0u;
        var f = 0u;
        if (inb) {
            j = u32(xx) + P.nx * (u32(yy) + P.ny * u32(zz));
            c = comp[j];
            f = flag_prev[ntiles + j];
        }
        tc[e] = c;
        tf[e] = f;
        for (var s = 0u; s < TK; s++) {
            var v = vec2<u32>(0x7f7fffffu, NONE);
            if (inb && s < k) { v = src[(j - P.base) * k + s]; }
            ts[e * TK + s] = v;
        }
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
    for (var s = 0u; s < MAXK; s++) {
        if (s < k) {
            let e = ts[me * TK + s];
            kd[s] = bitcast<f32>(e.x);
            kl[s] = e.y;
        }
    }
    var any_moved = false;
    for (var it = 0u; it < MAX_INNER; it++) {
        if (lid == 0u) { atomicStore(&t_any, 0u); }
        workgroupBarrier();
        var moved = false;
        var act = false;
        if (live) {
            act = it == 0u && tf[me] != 0u;
            for (var dz = -1; dz <= 1; dz++) {
                for (var dy = -1; dy <= 1; dy++) {
                    for (var dx = -1; dx <= 1; dx++) {
                        let q = u32(i32(me) + dx + i32(HX) * (dy + i32(HY) * dz));
                        if (tf[q] != 0u && q != me) { act = true; }
                    }
                }
            }
        }
        if (act) {
            for (var dz = -1; dz <= 1; dz++) {
                for (var dy = -1; dy <= 1; dy++) {
                    for (var dx = -1; dx <= 1; dx++) {
                        let m = abs(dx) + abs(dy) + abs(dz);
                        if (m == 0) { continue; }
                        let q = u32(i32(me) + dx + i32(HX) * (dy + i32(HY) * dz));
                        let cj = tc[q];
                        if (!(cj > 0.0)) { continue; }
                        var len = 1.0;
                        if (m == 2) { len = 1.4142135623730951; }
                        if (m == 3) { len = 1.7320508075688772; }
                        let w = P.h * len * (0.5 * (ci + cj));
                        for (var s = 0u; s < k; s++) {
                            let e = ts[q * TK + s];
                            if (e.y == NONE) { break; }
                            if (insert(bitcast<f32>(e.x) + w, e.y, k)) { moved = true; }
                        }
                    }
                }
            }
        }
        if (moved) { atomicStore(&t_any, 1u); }
        workgroupBarrier();
        if (moved) {
            any_moved = true;
            for (var s = 0u; s < MAXK; s++) {
                if (s < k) { ts[me * TK + s] = vec2<u32>(bitcast<u32>(kd[s]), kl[s]); }
            }
        }
        // The halo is fixed during the pass: its flags count for sweep 0 only.
        if (it == 0u) {
            for (var e = lid; e < HN; e += 128u) {
                let ex = e % HX;
                let ey = (e / HX) % HY;
                let ez = e / (HX * HY);
                if (ex == 0u || ey == 0u || ez == 0u || ex == HX - 1u || ey == HY - 1u
                    || ez == TZ + 1u) {
                    tf[e] = 0u;
                }
            }
        }
        tf[me] = select(0u, 1u, moved);
        if (lid == 0u) { t_flag = atomicLoad(&t_any); }
        if (workgroupUniformLoad(&t_flag) == 0u) { break; }
    }
    if (inside) {
        let i = u32(gx) + P.nx * (u32(gy) + P.ny * u32(gz));
        for (var s = 0u; s < MAXK; s++) {
            if (s < k) { dst[(i - P.base) * k + s] = vec2<u32>(bitcast<u32>(kd[s]), kl[s]); }
        }
        if (any_moved) { flag_cur[ntiles + i] = 1u; }
    }
    if (lid == 0u) { atomicStore(&wg_changed, 0u); }
    workgroupBarrier();
    if (any_moved) { atomicStore(&wg_changed, 1u); }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_changed) != 0u) {
        atomicAdd(&counter[0], 1u);
        flag_cur[tile] = 1u;
    }
}

// ---------------------------------------------------------------------------
// Tile-local relaxation, nearest source only (k = 1), active tiles only (the
// tile flags below; no per-voxel flags: one slot per voxel is cheap to merge).
// A workgroup owns a TX×TY×TZ tile; it loads the tile plus a 1-voxel halo from
// `src` into workgroup memory and repeats Jacobi min-plus sweeps inside it
// (halo values fixed) until the tile stops changing or MAX_INNER sweeps, then
// writes the interior to `dst`. Every value stays the length of a real path
// and the order of relaxations does not change the fixed point (the update is
// monotone), so the global fixed point is the same as `main`'s: a global pass
// only has to carry fronts across tile borders.

const T1X: u32 = 8u;
const T1Y: u32 = 8u;
const T1Z: u32 = 4u;
const H1X: u32 = 10u; // T1X + 2
const H1Y: u32 = 10u; // T1Y + 2
const H1N: u32 = 600u; // H1X * H1Y * (T1Z + 2)

var<workgroup> td: array<f32, 600>;
var<workgroup> tl: array<u32, 600>;
var<workgroup> tc1: array<f32, 600>;

@compute @workgroup_size(256)
fn tiled1(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let ntx = (P.nx + T1X - 1u) / T1X;
    let nty = (P.ny + T1Y - 1u) / T1Y;
    let ntz = (P.nz + T1Z - 1u) / T1Z;
    let tile = (P.z0 / T1Z) * ntx * nty + wid.x + wid.y * nwg.x;
    // Whole workgroups leave together (uniform), before any barrier.
    if (tile >= min(ntx * nty * ntz, ((P.z1 + T1Z - 1u) / T1Z) * ntx * nty)) { return; }
    let tx = tile % ntx;
    let ty = (tile / ntx) % nty;
    let tz = tile / (ntx * nty);
    if (lid == 0u) { t_flag = tile_active(tx, ty, tz, ntx, nty, ntz); }
    if (workgroupUniformLoad(&t_flag) == 0u) { return; }
    let ox = i32(tx * T1X) - 1;
    let oy = i32(ty * T1Y) - 1;
    let oz = i32(tz * T1Z) - 1;
    for (var e = lid; e < H1N; e += 256u) {
        let xx = ox + i32(e % H1X);
        let yy = oy + i32((e / H1X) % H1Y);
        let zz = oz + i32(e / (H1X * H1Y));
        var c = 0.0;
        var d = bitcast<f32>(0x7f7fffffu);
        var l = NONE;
        if (xx >= 0 && yy >= 0 && zz >= 0 && xx < i32(P.nx) && yy < i32(P.ny) && zz < i32(P.nz)) {
            let j = u32(xx) + P.nx * (u32(yy) + P.ny * u32(zz));
            c = comp[j];
            let s = src[j - P.base];
            d = bitcast<f32>(s.x);
            l = s.y;
        }
        tc1[e] = c;
        td[e] = d;
        tl[e] = l;
    }
    // This thread's interior voxel.
    let lx = lid % T1X + 1u;
    let ly = (lid / T1X) % T1Y + 1u;
    let lz = lid / (T1X * T1Y) + 1u;
    let me = lx + H1X * (ly + H1Y * lz);
    let gx = ox + i32(lx);
    let gy = oy + i32(ly);
    let gz = oz + i32(lz);
    let inside = gx < i32(P.nx) && gy < i32(P.ny) && gz < i32(P.nz);
    workgroupBarrier();
    let ci = tc1[me];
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
                        let q = u32(i32(me) + dx + i32(H1X) * (dy + i32(H1Y) * dz));
                        let lq = tl[q];
                        if (lq == NONE) { continue; }
                        let cj = tc1[q];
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
        dst[i - P.base] = vec2<u32>(bitcast<u32>(bd), bl);
    }
    if (lid == 0u) { atomicStore(&wg_changed, 0u); }
    workgroupBarrier();
    if (inside && (bd != d0 || bl != l0)) { atomicStore(&wg_changed, 1u); }
    workgroupBarrier();
    if (lid == 0u && atomicLoad(&wg_changed) != 0u) {
        atomicAdd(&counter[0], 1u);
        flag_cur[tile] = 1u;
    }
}
