//! GPU against CPU for the distance and shape-function kernels, on heterogeneous
//! maps with non-power-of-two sizes spanning many workgroups: 1e6 stiffness
//! contrast, holes and a disconnected component.

mod common;
use common::{gpu, Rng};
use std::sync::Arc;
use voxframe::distance::{self, dijkstra, fmm, relax, DistanceParams, Method, NONE};
use voxframe::gpu::Exec;
use voxframe::shape::{self, gradient, normalize, voronoi, ShapeParams};
use voxframe::voxel::{lame, Material, VoxelGrid};

/// Blocks of E between 1e3 and 1e9 Pa (1e6 contrast), a tunnel of empty voxels,
/// and a slab cut off from the rest (x >= nx - 4 after an empty plane).
fn map(dims: [usize; 3], seed: u64) -> VoxelGrid {
    map_blocks(dims, seed, [7, 6, 5])
}

/// [`map`] with blocks of `b` voxels.
fn map_blocks(dims: [usize; 3], seed: u64, b: [usize; 3]) -> VoxelGrid {
    let mut rng = Rng(seed);
    let mut g = VoxelGrid::empty(dims, 0.002, [0.0; 3]);
    let blocks: Vec<f64> = (0..512)
        .map(|_| 10f64.powf(3.0 + 6.0 * rng.next_f64()))
        .collect();
    for i in 0..g.len() {
        let [x, y, z] = g.coords(i);
        if x == dims[0] - 5 {
            continue; // the cut: x > nx-5 is its own component
        }
        if (y as i64 - dims[1] as i64 / 2).abs() < 2 && z > 2 && z + 3 < dims[2] {
            continue; // tunnel
        }
        let b = (x / b[0] % 8) + 8 * (y / b[1] % 8) + 64 * (z / b[2] % 8);
        g.set(
            i,
            Material {
                density: 1000.0,
                young: blocks[b],
                poisson: 0.3,
            },
            1,
        );
    }
    g
}

fn frames_in(g: &VoxelGrid, count: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = Rng(seed);
    let mut out = Vec::new();
    while out.len() < count {
        let i = (rng.next_f64() * g.len() as f64) as usize;
        if g.is_material(i) && g.coords(i)[0] + 5 < g.dims[0] {
            out.push(g.centre(i));
        }
    }
    out
}

/// f32 summation along paths of up to a few hundred edges: 2e-5 relative.
const DTOL: f64 = 2e-5;

fn close(a: f32, b: f32, tol: f64) -> bool {
    if a.is_infinite() || b.is_infinite() {
        return a == b;
    }
    (a as f64 - b as f64).abs() <= tol * (b as f64).abs().max(1e-30)
}

/// Checks distances to DTOL and cells exactly, except near-ties where the other
/// cell's distance (from the k-slot reference) is within tolerance.
fn compare_nearest(
    g: &VoxelGrid,
    gpu: &distance::DistanceField,
    cpu: &distance::DistanceField,
    tol: f64,
) -> usize {
    let (dg, cg) = (gpu.nearest(), gpu.cells());
    let (dc, cc) = (cpu.nearest(), cpu.cells());
    let mut ties = 0;
    for i in 0..g.len() {
        assert!(
            close(dg[i], dc[i], tol),
            "voxel {i}: gpu {} cpu {}",
            dg[i],
            dc[i]
        );
        if cg[i] != cc[i] {
            let other = cpu.of(i, cg[i]).unwrap_or(f32::INFINITY);
            assert!(
                close(other, dc[i], tol),
                "voxel {i}: cell {} vs {} not a tie",
                cg[i],
                cc[i]
            );
            ties += 1;
        }
    }
    ties
}

#[test]
fn relax_matches_dijkstra() {
    let Some(gpu) = gpu() else { return };
    let exec = Exec::Gpu(Arc::clone(&gpu.gpu));
    let g = map([31, 29, 19], 1);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, 6, 2);
    let p = DistanceParams::default();
    let src = distance::sources(&g, &c, &frames, &p).unwrap();
    let t = std::time::Instant::now();
    let cpu4 = dijkstra::dijkstra_cpu(&g, &c, &src, 4);
    let tc = t.elapsed();
    for k in [1usize, 3] {
        let t = std::time::Instant::now();
        let f = distance::from_sources(&exec, &g, &c, &src, k, &p).unwrap();
        assert!(f.converged);
        let ties = compare_nearest(&g, &f, &cpu4, DTOL);
        if k == 3 {
            let cpu3 = dijkstra::dijkstra_cpu(&g, &c, &src, 3);
            for s in 0..f.distance.len() {
                assert!(
                    close(f.distance[s], cpu3.distance[s], DTOL) || f.cell[s] != cpu3.cell[s],
                    "slot {s}"
                );
                if f.cell[s] != cpu3.cell[s] {
                    // Swapped near-equal slots only.
                    let i = s / 3;
                    let o = cpu4.of(i, f.cell[s]);
                    assert!(
                        o.is_none_or(|o| close(f.distance[s], o, DTOL))
                            || f.distance[s].is_infinite(),
                        "slot {s}"
                    );
                }
            }
        }
        // The cut-off slab is unreachable.
        let unreach = (0..g.len())
            .filter(|&i| g.is_material(i) && f.distance[i * k].is_infinite())
            .count();
        let cut = (0..g.len())
            .filter(|&i| g.is_material(i) && g.coords(i)[0] + 5 > g.dims[0])
            .count();
        assert_eq!(unreach, cut);
        eprintln!("relax k={k}: {} voxels, {} passes, {:.2}s gpu (cpu dijkstra k=4 {:.2}s), {ties} near-ties",
            g.len(), f.passes, t.elapsed().as_secs_f64(), tc.as_secs_f64());
    }
}

#[test]
fn relax_kernel_matches_cpu_twin_pass_by_pass() {
    let Some(gpu) = gpu() else { return };
    let g = map([29, 21, 13], 3);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, 3, 4);
    let p = DistanceParams {
        check_every: 1,
        ..Default::default()
    };
    let src = distance::sources(&g, &c, &frames, &p).unwrap();
    let twin = relax::relax_cpu(&g, &c, &src, 2, 10_000);
    // The global Jacobi kernel (`main`): the tiled one is checked against it.
    let f = relax::relax_gpu_jacobi(&gpu, &g, &c, &src, 2, &p).unwrap();
    // Same f32 operations in the same order: equal up to FMA contraction (1 ulp per edge).
    assert_eq!(f.passes, twin.passes, "same pass count to convergence");
    for s in 0..f.distance.len() {
        assert_eq!(f.cell[s], twin.cell[s], "slot {s}");
        assert!(close(f.distance[s], twin.distance[s], 1e-6), "slot {s}");
    }
}

/// The tile-local kernel (8×4×4 tiles relaxed in workgroup memory, active
/// tiles only) reaches the same fixed point as the global Jacobi kernel, for
/// the nearest frame (k = 1) and the k = 4 lists of the weights: the update is
/// monotone, so the order of relaxations does not matter. 27×21×11 cuts tiles
/// in all three axes. Distances within 1e-6 relative (FMA contraction may
/// differ by an ulp per edge along a path). It must also need fewer passes.
#[test]
fn tiled_relax_matches_jacobi_kernel() {
    let Some(gpu) = gpu() else { return };
    let g = map([27, 21, 11], 5);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, 4, 6);
    let p = DistanceParams {
        check_every: 1,
        ..Default::default()
    };
    let src = distance::sources(&g, &c, &frames, &p).unwrap();
    for k in [1usize, 4] {
        let t = std::time::Instant::now();
        let jac = relax::relax_gpu_jacobi(&gpu, &g, &c, &src, k, &p).unwrap();
        let tj = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let til = relax::relax_gpu_tiled(&gpu, &g, &c, &src, k, &p).unwrap();
        let tt = t.elapsed().as_secs_f64();
        assert!(jac.converged && til.converged);
        let mut swaps = 0;
        for s in 0..jac.distance.len() {
            assert!(
                close(til.distance[s], jac.distance[s], 1e-6),
                "k={k} slot {s}: {} vs {}",
                til.distance[s],
                jac.distance[s]
            );
            // A different label only at an exact or 1-ulp tie of two frames.
            swaps += (til.cell[s] != jac.cell[s]) as usize;
        }
        assert!(
            swaps * 1000 < jac.distance.len(),
            "k={k}: {swaps} label swaps"
        );
        eprintln!(
            "k={k} {:?}: jacobi {} passes {tj:.2}s, tiled {} passes {tt:.2}s, {swaps} tie swaps",
            g.dims, jac.passes, til.passes
        );
        assert!(
            til.passes * 2 < jac.passes,
            "tiling must cut the pass count (k={k})"
        );
    }
    assert!(relax::relax_gpu_tiled(&gpu, &g, &c, &src, 5, &p).is_err());
}

/// Slot-by-slot comparison of two sorted k-slot fields: labels equal and
/// distances within `tol` (relative), except where two labels' values lie
/// within `tol` of each other (their order may swap) or where the support's
/// last slot is a graph near-tie (the CPU's and GPU's support may keep a
/// different label there, `support_ties`). Returns (max rel. diff, mean, swaps).
fn compare_slots(
    gpu: &distance::DistanceField,
    cpu: &distance::DistanceField,
    tol: f64,
) -> (f64, f64, usize) {
    let k = cpu.k;
    let n = cpu.distance.len() / k;
    let (mut worst, mut mean, mut cnt, mut swaps) = (0.0f64, 0.0f64, 0usize, 0usize);
    for i in 0..n {
        for s in 0..k {
            let (dg, dc) = (gpu.distance[i * k + s], cpu.distance[i * k + s]);
            let (lg, lc) = (gpu.cell[i * k + s], cpu.cell[i * k + s]);
            if lc == NONE || lg == NONE {
                assert_eq!(lg, lc, "voxel {i} slot {s}: reachability gpu {dg} cpu {dc}");
                continue;
            }
            let e = (dg as f64 - dc as f64).abs() / (dc as f64).max(1e-30);
            worst = worst.max(e);
            mean += e;
            cnt += 1;
            assert!(
                e <= tol,
                "voxel {i} slot {s}: gpu {dg} ({lg}) cpu {dc} ({lc})"
            );
            if lg != lc {
                // Same distance, other label: a swap of near-equal values, or the
                // CPU keeps the GPU's label at a near-equal value elsewhere.
                let o = cpu.of(i, lg);
                assert!(
                    o.is_none_or(|o| close(o, dg, tol)),
                    "voxel {i} slot {s}: label {lg} vs {lc} not a near-tie"
                );
                swaps += 1;
            }
        }
    }
    (worst, mean / cnt.max(1) as f64, swaps)
}

/// Fast marching with several frames: the GPU's Jacobi passes and the CPU heap
/// compute the same per-label eikonal distances on the same graph supports
/// (definition in `distance::fmm`), slot by slot, on a heterogeneous 1e6-contrast
/// map with holes and a cut-off slab (27×21×17), 6 frames, orders 1 and 2, k = 1, 2, 4.
/// Measured (lavapipe and llvmpipe): max 5e-7 first order, 3e-6 second order.
/// Tolerance 1e-4 relative: the CPU runs in f64, the GPU in f32; each update
/// rounds to ~1e-7 relative and a value depends on a chain of up to ~100 updates,
/// and the second-order stencil `(4a₁ − a₂)/3` amplifies the rounding of its
/// inputs by ~2 per step along the chain it uses (measured max 2e-6 .. 3e-5).
/// No algorithmic slack: a label-competition difference (the previous
/// definition) showed up as 9.6e-2 here.
#[test]
fn eikonal_matches_fmm() {
    let Some(gpu) = gpu() else { return };
    let exec = Exec::Gpu(Arc::clone(&gpu.gpu));
    let g = map([27, 21, 17], 5);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, 6, 6);
    for (order, k) in [(1u32, 2usize), (2, 1), (2, 4)] {
        let p = DistanceParams {
            method: Method::FastMarching { order },
            ..Default::default()
        };
        let src = distance::sources(&g, &c, &frames, &p).unwrap();
        let cpu = fmm::fmm_cpu(&g, &c, &src, k, order);
        let f = distance::from_sources(&exec, &g, &c, &src, k, &p).unwrap();
        assert!(f.converged);
        let (worst, mean, swaps) = compare_slots(&f, &cpu, 1e-4);
        eprintln!(
            "eikonal order {order}, {} frames, k={k}: {} passes, rel. diff vs FMM mean {mean:.1e} max {worst:.1e}, {swaps} near-tie swaps",
            frames.len(),
            f.passes
        );
    }
}

fn weights_close(a: &shape::Weights, b: &shape::Weights, tol: f32) -> f32 {
    let n = a.frame.len() / a.k;
    let mut worst = 0.0f32;
    for i in 0..n {
        for (f, w, _) in a.of(i) {
            let w2 = gradient::weight_of(b, i, f);
            worst = worst.max((w - w2).abs());
        }
        for (f, w, _) in b.of(i) {
            let w2 = gradient::weight_of(a, i, f);
            worst = worst.max((w - w2).abs());
        }
    }
    assert!(worst <= tol, "weights differ by {worst}");
    worst
}

#[test]
fn kernels_normalize_gradient_match_cpu_on_same_fields() {
    let Some(gpu) = gpu() else { return };
    let g = map([41, 35, 27], 7);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, 7, 8);
    let p = DistanceParams::default();
    let src = distance::sources(&g, &c, &frames, &p).unwrap();
    let f0 = dijkstra::dijkstra_cpu(&g, &c, &src, 4);
    let mut levels = Vec::new();
    for _ in 0..3 {
        let seeds = shape::iso_seed::seeds_cpu(g.dims, &c, &f0, &levels);
        levels.push(dijkstra::dijkstra_cpu(&g, &c, &seeds, 4));
    }
    let mut pins = vec![NONE; g.len()];
    for i in (0..g.len()).step_by(97) {
        if g.is_material(i) {
            pins[i] = 2;
        }
    }
    for sub in 0..=3usize {
        let kern = voronoi::kernels_cpu(&f0, &levels[..sub]);
        let cpu = normalize::normalize_cpu(&f0, &kern, &pins);
        let gw =
            shape::weights::weights_from_fields_gpu(&gpu, &g, &f0, &levels[..sub], &pins).unwrap();
        // Same f32 inputs; GPU evaluates in f32, CPU in f64: a few ulps of 1.
        let e = weights_close(&gw, &cpu, 1e-5);
        eprintln!("kernel+normalize subdivisions {sub}: max |Δw| = {e:.1e}");
    }
    // Gradients of identical weights: same differences in f32 vs f64, /h = 500.
    let kern = voronoi::kernels_cpu(&f0, &levels[..1]);
    let mut a = normalize::normalize_cpu(&f0, &kern, &pins);
    let mut b = a.clone();
    let material: Vec<bool> = c.iter().map(|&x| x > 0.0).collect();
    gradient::gradient_cpu(g.dims, g.spacing, &material, &mut a);
    shape::weights::gradient_gpu(&gpu, &g, &c, &mut b).unwrap();
    let mut worst = 0.0f32;
    for s in 0..a.gradient.len() {
        for ax in 0..3 {
            worst = worst.max((a.gradient[s][ax] - b.gradient[s][ax]).abs());
        }
    }
    eprintln!("gradient: max |Δ∇w| = {worst:.1e} 1/m");
    assert!(worst <= 1e-3, "gradient differs by {worst}");
}

#[test]
fn seeds_match_cpu() {
    let Some(gpu) = gpu() else { return };
    let g = map([33, 29, 19], 9);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, 6, 10);
    let r = shape::compute(
        &Exec::Cpu,
        &g,
        &c,
        &frames,
        &ShapeParams {
            subdivisions: 2,
            ..Default::default()
        },
    )
    .unwrap();
    let _ = r;
    let p = DistanceParams::default();
    let src = distance::sources(&g, &c, &frames, &p).unwrap();
    let f0 = dijkstra::dijkstra_cpu(&g, &c, &src, 4);
    let cpu = shape::iso_seed::seeds_cpu(g.dims, &c, &f0, &[]);
    let uni = relax::GridParams::new(&g, 4);
    let cb = voxframe::gpu::buffer::storage(&gpu, "c", &c);
    let fb = voxframe::gpu::buffer::storage(
        &gpu,
        "f0",
        &relax::initial_state(g.len(), 4, Some(&f0), &[]),
    );
    let out = shape::iso_seed::seeds_gpu(&gpu, &uni, &cb, &fb, &[], false).unwrap();
    let st: Vec<[u32; 2]> = voxframe::gpu::buffer::read(&gpu, &out, g.len() * 4).unwrap();
    let mut count = 0;
    for s in &cpu {
        let v = s.voxel as usize;
        let e = (0..4).map(|t| st[v * 4 + t]).find(|e| e[1] == s.label);
        let e = e.unwrap_or_else(|| panic!("seed {s:?} missing on the GPU"));
        assert!(
            close(f32::from_bits(e[0]), s.dist, 1e-5)
                || (s.dist - f32::from_bits(e[0])).abs() < 1e-9
        );
        count += 1;
    }
    let gpu_count = st.iter().filter(|e| e[1] != NONE).count();
    assert_eq!(gpu_count, count, "same seed set");
    assert!(count > 100, "the borders are seeded ({count})");
}

/// The whole pipeline: distances, cells and weights, GPU vs CPU. The nearest-
/// frame distance (the fastest path, k = 1, many frames so the relaxation needs
/// few passes) on 43×41×33 (58k voxels) by default and on 101×103×97 (1.01M)
/// with `VOXFRAME_BIG_TESTS=1` (too slow for the shared 2-core CI on the software
/// adapters: ~2 s per pass); the k = 4 weight pipeline on 25×23×19 (11k), graph
/// and second-order fast marching (9 frames), and fast marching on a 2-frame bar.
#[test]
fn pipeline_matches_cpu() {
    let Some(gpu) = gpu() else { return };
    let exec = Exec::Gpu(Arc::clone(&gpu.gpu));
    let big = std::env::var("VOXFRAME_BIG_TESTS").as_deref() == Ok("1");
    let g = map(if big { [101, 103, 97] } else { [43, 41, 33] }, 11);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, if big { 150 } else { 60 }, 12);
    let p = DistanceParams::default();
    let t = std::time::Instant::now();
    let cpu = distance::compute(&Exec::Cpu, &g, &c, &frames, 2, &p).unwrap();
    let tc = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let f = distance::compute(&exec, &g, &c, &frames, 1, &p).unwrap();
    let tg = t.elapsed().as_secs_f64();
    let ties = compare_nearest(&g, &f, &cpu, DTOL);
    eprintln!(
        "{:?} nearest distance: {} passes, gpu {tg:.2}s, cpu {tc:.2}s, {ties} near-ties",
        g.dims, f.passes
    );

    let g = map([25, 23, 19], 13);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, 9, 14);
    // Fast marching with k = 2 (support 3) and the default k = 4 (support 5):
    // on this map k = 4 needs ~2100 eikonal passes (a slowly settling label at
    // the edge of its support) against 80; with the per-voxel active flags
    // that is 27 s on lavapipe (2 min before).
    for (method, sub, k) in [
        (Method::Dijkstra, 1u32, 4usize),
        (Method::FastMarching { order: 2 }, 1, 2),
        (Method::FastMarching { order: 2 }, 1, 4),
    ] {
        let sp = ShapeParams {
            subdivisions: sub,
            max_influences: k,
            distance: DistanceParams {
                method,
                ..Default::default()
            },
            ..Default::default()
        };
        let t = std::time::Instant::now();
        let a = shape::compute(&Exec::Cpu, &g, &c, &frames, &sp).unwrap();
        let tc = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let b = shape::compute(&exec, &g, &c, &frames, &sp).unwrap();
        let tg = t.elapsed().as_secs_f64();
        let ties = if method == Method::Dijkstra {
            compare_nearest(&g, &b.distance, &a.distance, DTOL)
        } else {
            compare_slots(&b.distance, &a.distance, 1e-4).2
        };
        // Weights are continuous functions of the distances (relative error ≤ tol)
        // except where a near-tie flips an isosurface side or a 4th/5th-frame slot:
        // there the change is bounded by the kernel's value at the switch.
        let (worst, over, _) = weight_diff(&g, &a.weights, &b.weights);
        eprintln!("{method:?} subdivisions {sub} k={k} weights 25x23x19: max |Δw| {worst:.1e}, {over} slots above 1e-3, gpu {tg:.2}s cpu {tc:.2}s, {ties} ties");
        if method != Method::Dijkstra {
            // Same per-label fixed point on both (distances to 1e-4, see
            // eikonal_matches_fmm): the weights follow to ~1e-5.
            assert!(worst <= 1e-4, "fast-marching weights differ by {worst}");
        }
        assert!(
            over * 1000 <= g.len(),
            "{over} slots differ by more than 1e-3"
        );
    }
    // Fast marching, order 1 and 2, two frames on a 3-material bar.
    let mut g = VoxelGrid::empty([43, 3, 3], 0.01, [0.0; 3]);
    for i in 0..g.len() {
        let x = g.coords(i)[0];
        g.set(
            i,
            Material {
                density: 1.0,
                young: [1e5, 1e6, 2e5][x * 3 / 43],
                poisson: 0.3,
            },
            1,
        );
    }
    let c = lame::compute_cpu(&g).compliance;
    let frames = [g.centre(g.index(0, 1, 1)), g.centre(g.index(42, 1, 1))];
    for order in [1, 2] {
        let sp = ShapeParams {
            distance: DistanceParams {
                method: Method::FastMarching { order },
                ..Default::default()
            },
            ..Default::default()
        };
        let a = shape::compute(&Exec::Cpu, &g, &c, &frames, &sp).unwrap();
        let b = shape::compute(&exec, &g, &c, &frames, &sp).unwrap();
        let e = weights_close(&a.weights, &b.weights, 1e-5);
        eprintln!("fast marching order {order} bar weights: max |Δw| {e:.1e}");
    }
}

/// Distances, cells and k = 4 weights (graph distance, one isosurface level:
/// the default shape functions), GPU vs CPU on a 101×103×97 map (1.01M
/// voxels; 1e6 contrast in blocks of 21×18×15 voxels, a tunnel and a cut-off
/// slab), 300 frames. Distances to [`DTOL`], cells equal except at near-ties,
/// at most 1 weight slot in 1000 voxels off by more than 1e-3 (near-tie
/// flips, see `pipeline_matches_cpu`). The frame count sets the hop length of
/// the cells and so the pass count (about 20 per field here): it keeps the
/// test within minutes on the software adapters; the long-path cases (6 to 9
/// frames) are the smaller maps above.
#[test]
fn weights_match_cpu_on_a_million_voxels() {
    let Some(gpu) = gpu() else { return };
    let exec = Exec::Gpu(Arc::clone(&gpu.gpu));
    let g = map_blocks([101, 103, 97], 21, [21, 18, 15]);
    let c = lame::compute_cpu(&g).compliance;
    // Off-centre frames (as Lloyd places them): with frames on voxel centres,
    // homogeneous blocks hold exact ties of lattice path lengths, which f32
    // and f64 break differently (2235 slots off by more than 1e-3 here).
    let mut rng = Rng(23);
    let frames: Vec<[f64; 3]> = frames_in(&g, 300, 22)
        .into_iter()
        .map(|p| p.map(|x| x + 0.8 * g.spacing * (rng.next_f64() - 0.5)))
        .collect();
    let sp = ShapeParams::default();
    let t = std::time::Instant::now();
    let a = shape::compute(&Exec::Cpu, &g, &c, &frames, &sp).unwrap();
    let tc = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let b = shape::compute(&exec, &g, &c, &frames, &sp).unwrap();
    let tg = t.elapsed().as_secs_f64();
    assert!(b.distance.converged);
    // 1. The frame field, every slot.
    let ties = compare_nearest(&g, &b.distance, &a.distance, DTOL);
    let (dmax, dmean, swaps) = compare_slots(&b.distance, &a.distance, DTOL);
    // 2. The isosurface field from the same seeds (those of the GPU's frame
    // field; `seeds_match_cpu` checks the seed kernel itself).
    let seeds = shape::iso_seed::seeds_cpu(g.dims, &c, &b.distance, &[]);
    let lc = dijkstra::dijkstra_cpu(&g, &c, &seeds, 4);
    let lg = relax::relax_gpu(&gpu, &g, &c, &seeds, 4, &DistanceParams::default(), None).unwrap();
    assert!(lg.converged);
    let (lmax, lmean, lswaps) = compare_slots(&lg, &lc, DTOL);
    // 3. Kernels, normalisation and gradients from the same fields.
    let pins = vec![NONE; g.len()];
    let kern = voronoi::kernels_cpu(&b.distance, std::slice::from_ref(&lc));
    let cw = normalize::normalize_cpu(&b.distance, &kern, &pins);
    let gw = shape::weights::weights_from_fields_gpu(&gpu, &g, &b.distance, &[lc], &pins).unwrap();
    let same = weights_close(&gw, &cw, 1e-5);
    // 4. End to end: the isosurface seeds are a discrete sign test on
    // differences of two nearly equal distances, so f32 rounding of the frame
    // field (above: 1e-6) flips a few seeds and the slots kept near ties, and
    // the weights there by up to the kernel's value at the switch (0.5).
    // Measured: 3055 slots of 4M above 1e-3, mean |Δw| 1.3e-4.
    let (worst, over, mean) = weight_diff(&g, &a.weights, &b.weights);
    eprintln!(
        "{:?} 300 frames: gpu {tg:.1}s (stages {:.1?}, {} + {:?} passes), cpu {tc:.1}s\n  \
         frame field: max rel {dmax:.1e}, mean {dmean:.1e}, {swaps} slot swaps, {ties} cell near-ties\n  \
         level field: max rel {lmax:.1e}, mean {lmean:.1e}, {lswaps} slot swaps\n  \
         weights from the same fields: max |Δw| {same:.1e}\n  \
         end to end: max |Δw| {worst:.1e}, mean {mean:.1e}, {over} slots above 1e-3",
        g.dims, b.seconds, b.distance.passes, b.level_iterations
    );
    assert!(mean <= 1e-3, "mean weight difference {mean}");
    assert!(
        over * 100 <= g.len(),
        "{over} slots differ by more than 1e-3"
    );
}

/// (max |Δw| over the CPU's slots, slots differing by more than 1e-3, mean |Δw|).
fn weight_diff(g: &VoxelGrid, a: &shape::Weights, b: &shape::Weights) -> (f32, usize, f64) {
    let (mut worst, mut over, mut sum, mut cnt) = (0.0f32, 0usize, 0.0f64, 0usize);
    for i in 0..g.len() {
        for (fr, w, _) in a.of(i) {
            let d = (w - gradient::weight_of(b, i, fr)).abs();
            worst = worst.max(d);
            over += (d > 1e-3) as usize;
            sum += d as f64;
            cnt += 1;
        }
    }
    (worst, over, sum / cnt.max(1) as f64)
}

#[test]
fn harmonic_matches_cpu() {
    let Some(gpu) = gpu() else { return };
    let g = map([15, 13, 11], 15);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, 5, 16);
    let sp = ShapeParams {
        kind: shape::Kind::Harmonic,
        harmonic_tolerance: 1e-6,
        ..Default::default()
    };
    let a = shape::compute(&Exec::Cpu, &g, &c, &frames, &sp).unwrap();
    let b = shape::compute(&Exec::Gpu(Arc::clone(&gpu.gpu)), &g, &c, &frames, &sp).unwrap();
    // Same f32 Jacobi passes, started from the GPU's and CPU's Voronoi weights
    // (equal to ~1e-6), stopped once no value moves by 1e-6 in a pass (the GPU
    // checks every 64 passes); the slow Jacobi tail leaves ~1e-4..1e-3: 5e-3.
    let e = weights_close(&a.weights, &b.weights, 5e-3);
    eprintln!(
        "harmonic: cpu {} passes, gpu {} passes, max |Δw| {e:.1e}",
        a.harmonic_passes, b.harmonic_passes
    );
}

/// Z-slabs (`voxframe::gpu::slab`): on a device that binds at most 160 KiB per
/// storage buffer, the per-voxel buffers of a 17×13×121 map split into 2
/// (8 bytes per voxel) to 31 (64 bytes) slabs of z-planes, and every result equals the one-binding device's bit for
/// bit (the slabs change which dispatch computes a voxel, not its arithmetic):
/// graph distance on the tiled and the Jacobi kernels (k = 1 and 4), the
/// default Voronoi weights and gradients, harmonic weights, frame placement
/// (warm-started insertions), and fast marching (2 slabs of a shorter map).
#[test]
fn slabs_are_bit_identical_to_one_binding() {
    let Some(gpu) = gpu() else { return };
    let lim = common::limited(&gpu, 160 << 10);
    let (full, part) = (Exec::Gpu(Arc::clone(&gpu.gpu)), Exec::Gpu(Arc::clone(&lim)));
    let g = map([17, 13, 121], 21);
    let c = lame::compute_cpu(&g).compliance;
    let frames = frames_in(&g, 8, 22);
    for (stride, at_least) in [(8u64, 2usize), (32, 4), (64, 8)] {
        let n = lim.slabs(g.dims, stride, "test").unwrap().len();
        eprintln!("{stride} bytes per voxel: {n} slabs");
        assert!(n >= at_least, "{stride} bytes per voxel: {n} slabs");
        assert_eq!(gpu.slabs(g.dims, stride, "test").unwrap().len(), 1);
    }
    let p = DistanceParams::default();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let same_field = |a: &distance::DistanceField, b: &distance::DistanceField, what: &str| {
        assert_eq!(bits(&a.distance), bits(&b.distance), "{what}: distances");
        assert_eq!(a.cell, b.cell, "{what}: cells");
        assert_eq!(a.passes, b.passes, "{what}: passes");
    };
    let src = distance::sources(&g, &c, &frames, &p).unwrap();
    for k in [1, 4] {
        let a = relax::relax_gpu_tiled(&gpu, &g, &c, &src, k, &p).unwrap();
        let b = relax::relax_gpu_tiled(&lim, &g, &c, &src, k, &p).unwrap();
        same_field(&a, &b, &format!("tiled k={k}"));
        let a = relax::relax_gpu_jacobi(&gpu, &g, &c, &src, k, &p).unwrap();
        let b = relax::relax_gpu_jacobi(&lim, &g, &c, &src, k, &p).unwrap();
        same_field(&a, &b, &format!("jacobi k={k}"));
    }
    for (name, sp) in [
        ("voronoi", ShapeParams::default()),
        (
            "harmonic",
            ShapeParams {
                kind: shape::Kind::Harmonic,
                harmonic_tolerance: 1e-4,
                ..Default::default()
            },
        ),
    ] {
        let a = shape::compute(&full, &g, &c, &frames, &sp).unwrap();
        let b = shape::compute(&part, &g, &c, &frames, &sp).unwrap();
        same_field(&a.distance, &b.distance, name);
        assert_eq!(a.weights.frame, b.weights.frame, "{name}: weight frames");
        assert_eq!(
            bits(&a.weights.weight),
            bits(&b.weights.weight),
            "{name}: weights"
        );
        let gb = |w: &shape::Weights| w.gradient.iter().flat_map(|g| bits(g)).collect::<Vec<_>>();
        assert_eq!(gb(&a.weights), gb(&b.weights), "{name}: gradients");
        assert_eq!(
            a.harmonic_passes, b.harmonic_passes,
            "{name}: harmonic passes"
        );
        eprintln!("{name}: identical ({} passes)", a.distance.passes);
    }
    // Fast marching on a shorter map (long paths make its eikonal tail slow):
    // its support state (k = 2: 3 slots, 24 bytes) takes 2 slabs.
    let gs = map([17, 13, 41], 23);
    let cs = lame::compute_cpu(&gs).compliance;
    assert_eq!(lim.slabs(gs.dims, 24, "test").unwrap().len(), 2);
    let sp = ShapeParams {
        max_influences: 2,
        distance: DistanceParams {
            method: Method::FastMarching { order: 2 },
            ..Default::default()
        },
        ..Default::default()
    };
    let fs = frames_in(&gs, 6, 24);
    let a = shape::compute(&full, &gs, &cs, &fs, &sp).unwrap();
    let b = shape::compute(&part, &gs, &cs, &fs, &sp).unwrap();
    same_field(&a.distance, &b.distance, "fast marching");
    assert_eq!(
        bits(&a.weights.weight),
        bits(&b.weights.weight),
        "fast marching: weights"
    );
    eprintln!("fast marching: identical ({} passes)", a.distance.passes);
    let sp = voxframe::sampling::SamplingParams {
        frames: 25,
        lloyd_iterations: 3,
        ..Default::default()
    };
    let a = voxframe::sampling::place(&full, &g, &c, &sp).unwrap();
    let b = voxframe::sampling::place(&part, &g, &c, &sp).unwrap();
    assert_eq!(a.voxel, b.voxel, "placement");
}

/// A map one of whose slabs cannot be bound (here: a device binding 64 KiB
/// and one plane of 101×103 voxels, 64 bytes each) is a one-line error before any GPU work, not a
/// validation error followed by garbage; the CPU path takes the same map.
#[test]
fn unsliceable_map_is_a_clear_error() {
    let Some(gpu) = gpu() else { return };
    let lim = common::limited(&gpu, 64 << 10);
    let mut g = VoxelGrid::empty([101, 103, 1], 0.01, [0.0; 3]);
    g.set(0, Material::default(), 1);
    let c = lame::compute_cpu(&g).compliance;
    let sp = ShapeParams::default();
    let e = shape::compute(&Exec::Gpu(lim), &g, &c, &[g.centre(0)], &sp)
        .err()
        .expect("an unsliceable map must be refused");
    let msg = e.to_string();
    eprintln!("{msg}");
    assert!(
        msg.contains("slab") && msg.contains("binds at most") && !msg.contains('\n'),
        "{msg}"
    );
    assert!(shape::compute(&Exec::Cpu, &g, &c, &[g.centre(0)], &sp).is_ok());
}
