//! The parallel CPU path gives bit-identical results for any thread count
//! (issue #19): hexfem forces, stiffness products and dynamic steps, CG, and
//! marching cubes, and the LDI collision twin, run in rayon pools of 1, 2 and
//! 3 threads.
//!
//! Sizes exceed the parallel grain (64 elements, 8192 CG entries, one z slice of
//! cells per task) so that the pools really split the work.

use voxframe::fem::{HexModel, HexParams, Law, Region};
use voxframe::gpu::Exec;
use voxframe::mesh::marching_cubes::marching_cubes_cpu;
use voxframe::mesh::volume::McVolume;
use voxframe::solve::Mechanical;
use voxframe::voxel::{Material, VoxelGrid};

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// A 19×5×3 cantilever with a stiff middle third (heterogeneous, so that
/// summation order would show in the last bits).
fn beam() -> VoxelGrid {
    let mut g = VoxelGrid::empty([19, 5, 3], 0.01, [0.0; 3]);
    for i in 0..g.len() {
        let x = g.centre(i)[0];
        let young = if (0.06..0.13).contains(&x) { 3e7 } else { 2e5 };
        g.set(
            i,
            Material {
                density: 1000.0,
                young,
                poisson: 0.35,
            },
            1,
        );
    }
    g
}

fn params(law: Law) -> HexParams {
    HexParams {
        law,
        fixed: vec![Region::Box {
            min: [-1.0, -1.0, -1.0],
            max: [0.0001, 1.0, 1.0],
        }],
        ..Default::default()
    }
}

/// Force, a stiffness product, the energy and (corotational) the
/// preconditioner blocks and two dynamic steps, as raw bits.
fn hex_run(law: Law) -> Vec<u64> {
    let mut m = HexModel::build(&Exec::Cpu, &beam(), &params(law)).unwrap();
    let n = m.dim();
    let u: Vec<f64> = (0..n)
        .map(|i| 1e-4 * ((i * 7919 % 101) as f64 / 101.0 - 0.5))
        .collect();
    let mut f = vec![0.0; n];
    m.force(&u, 1.0, &mut f);
    let mut kv = vec![0.0; n];
    m.df_du(&u, &mut kv);
    let mut out: Vec<f64> = f.into_iter().chain(kv).collect();
    out.push(m.elastic_energy(&u));
    if law == Law::Corotational {
        out.extend(m.stiffness_blocks().unwrap());
        for _ in 0..2 {
            m.step().unwrap();
        }
        out.extend(&m.u);
        out.extend(&m.v);
    }
    out.into_iter().map(f64::to_bits).collect()
}

#[test]
fn hexfem_is_bit_identical_for_any_thread_count() {
    for law in [Law::Corotational, Law::StVenantKirchhoff] {
        let one = in_pool(1, || hex_run(law));
        for t in [2, 3] {
            let other = in_pool(t, || hex_run(law));
            assert!(one == other, "{law:?}: {t} threads differ from 1");
        }
    }
}

#[test]
fn marching_cubes_is_identical_for_any_thread_count() {
    let (n, h) = ([37, 29, 23], 1.0 / 32.0);
    let mut v = Vec::new();
    for z in 0..n[2] {
        for y in 0..n[1] {
            for x in 0..n[0] {
                let p = [x, y, z].map(|c| (c as f64 + 0.5) * h);
                let r =
                    ((p[0] - 0.55).powi(2) + (p[1] - 0.45).powi(2) + (p[2] - 0.35).powi(2)).sqrt();
                v.push((0.3 - r + 0.05 * (9.0 * p[0]).sin()) as f32);
            }
        }
    }
    let vol = McVolume::scalar(n, h, [0.0; 3], v, None, 0.0).unwrap();
    let run = || {
        let m = marching_cubes_cpu(&vol).unwrap();
        (
            m.mesh.positions,
            m.mesh.triangles,
            m.vertex_edge,
            m.triangle_cell,
        )
    };
    let one = in_pool(1, run);
    assert!(one.1.len() > 1000, "the test surface is too small to split");
    for t in [2, 3] {
        assert!(one == in_pool(t, run), "{t} threads differ from 1");
    }
}

#[test]
fn cg_is_bit_identical_for_any_thread_count() {
    use voxframe::solve::{pcg, BlockJacobi, CgParams, Csr};
    // A 1-D Laplacian plus a varying diagonal, 3·8195 unknowns (several chunks).
    let n = 3 * 8195;
    let mut t = Vec::new();
    for i in 0..n {
        t.push((i as u32, i as u32, 2.5 + (i % 13) as f64 * 0.1));
        if i + 1 < n {
            t.push((i as u32, i as u32 + 1, -1.0));
            t.push((i as u32 + 1, i as u32, -1.0));
        }
    }
    let a = Csr::from_triplets(n, t);
    let pre = BlockJacobi::from_blocks(3, &a.diagonal_blocks(3)).unwrap();
    let b: Vec<f64> = (0..n).map(|i| ((i * 31) % 17) as f64 - 8.0).collect();
    let run = || {
        let mut x = vec![0.0; n];
        let p = CgParams {
            tolerance: 1e-10,
            ..Default::default()
        };
        let r = pcg(&a, &pre, &b, &mut x, &p).unwrap();
        (
            r.iterations,
            x.into_iter().map(f64::to_bits).collect::<Vec<_>>(),
        )
    };
    let one = in_pool(1, run);
    assert!(one.0 > 5);
    for t in [2, 3] {
        assert!(one == in_pool(t, run), "{t} threads differ from 1");
    }
}

#[test]
fn ldi_is_bit_identical_for_any_thread_count() {
    use voxframe::collide::ldi::{pair_cpu, LdiParams};
    let (a, b) = voxframe::bench::fixtures::sphere_pair(9_000);
    let p = LdiParams {
        resolution: 45,
        ..Default::default()
    };
    let run = || {
        let c = pair_cpu(&a, &b, &p);
        let g: Vec<u64> = c
            .gradient
            .iter()
            .flatten()
            .flatten()
            .map(|x| x.to_bits())
            .collect();
        (c.axis_volume.map(f64::to_bits), g, c.fragments, c.overflow)
    };
    let one = in_pool(1, run);
    assert!(
        one.2 > 1000 && one.0.iter().all(|&v| v != 0),
        "no overlap to split"
    );
    for t in [2, 3] {
        assert!(one == in_pool(t, run), "{t} threads differ from 1");
    }
}

/// Second-order fast marching (k = 4 on a heterogeneous ellipsoid, 7 frames):
/// its labels run as parallel problems, bit-identical for any thread count.
#[test]
fn fast_marching_is_bit_identical_for_any_thread_count() {
    use voxframe::distance::{self, DistanceParams, Method};
    let g = voxframe::bench::fixtures::blob([37, 29, 23]);
    let c = voxframe::voxel::lame::compute_cpu(&g).compliance;
    let mat: Vec<usize> = (0..g.len()).filter(|&i| g.is_material(i)).collect();
    let frames: Vec<[f64; 3]> = (0..7)
        .map(|f| g.centre(mat[(f * 7919) % mat.len()]))
        .collect();
    let p = DistanceParams {
        method: Method::FastMarching { order: 2 },
        ..Default::default()
    };
    let run = || {
        let d = distance::compute(&Exec::Cpu, &g, &c, &frames, 4, &p).unwrap();
        let bits: Vec<u32> = d.distance.iter().map(|x| x.to_bits()).collect();
        (d.iterations, bits, d.cell)
    };
    let one = in_pool(1, run);
    assert!(one.0 > 10_000, "too small to split");
    for t in [2, 3] {
        assert!(one == in_pool(t, run), "{t} threads differ from 1");
    }
}
