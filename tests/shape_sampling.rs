//! Frame placement: rigid parts first, user frames and fixed regions kept, Lloyd
//! energy decreasing, frames in material, unreachable components reported.

mod common;
use common::gpu;
use std::sync::Arc;
use voxframe::gpu::Exec;
use voxframe::sampling::{self, FrameOrigin, SamplingParams};
use voxframe::voxel::{lame, Material, VoxelGrid};

fn mat(e: f64) -> Material {
    Material {
        density: 1000.0,
        young: e,
        poisson: 0.3,
    }
}

/// An L-shaped block with a stiffness gradient along x, a stiff inclusion and a
/// separate small cube (unreachable from the rest).
fn scene() -> VoxelGrid {
    let mut g = VoxelGrid::empty([37, 29, 11], 0.01, [0.0; 3]);
    for i in 0..g.len() {
        let [x, y, z] = g.coords(i);
        let l_shape = (x < 30 && y < 10) || (x < 10 && y < 24);
        let island = (33..36).contains(&x) && (25..28).contains(&y) && (4..7).contains(&z);
        if l_shape {
            let stiff = (4..7).contains(&x) && (15..18).contains(&y);
            let e = if stiff { 1e11 } else { 1e4 * (1.0 + x as f64) };
            g.set(i, mat(e), if stiff { 7 } else { 1 });
        } else if island {
            g.set(i, mat(1e5), 2);
        }
    }
    g
}

fn check_lloyd(pl: &sampling::Placement, g: &VoxelGrid) {
    assert!(
        pl.lloyd_energy.len() >= 2,
        "Lloyd made no progress: {:?}",
        pl.lloyd_energy
    );
    for w in pl.lloyd_energy.windows(2) {
        assert!(w[1] < w[0], "energy rose: {:?}", pl.lloyd_energy);
    }
    for (f, p) in pl.frames.iter().enumerate() {
        let v = g.voxel_at(*p).expect("frame inside the grid");
        assert!(g.is_material(v), "frame {f} outside material");
        assert_eq!(v as u32, pl.voxel[f]);
    }
}

#[test]
fn placement_rules_and_lloyd() {
    let g = scene();
    let c = lame::compute_cpu(&g).compliance;
    let user = g.centre(g.index(28, 2, 5));
    let region: Vec<u32> = (0..g.len())
        .filter(|&i| g.coords(i)[1] >= 22 && g.label[i] == 1)
        .map(|i| i as u32)
        .collect();
    let sp = SamplingParams {
        frames: 9,
        user_frames: vec![user],
        fixed_regions: vec![region.clone()],
        lloyd_iterations: 20,
        ..Default::default()
    };
    let pl = sampling::place(&Exec::Cpu, &g, &c, &sp).unwrap();
    assert_eq!(pl.frames.len(), 9);
    assert_eq!(pl.frames[0], user, "user frame kept exactly");
    assert_eq!(pl.origin[0], FrameOrigin::User);
    assert_eq!(pl.origin[1], FrameOrigin::FixedRegion);
    assert!(pl.fixed[1] && region.contains(&pl.voxel[1]));
    assert_eq!(pl.origin[2], FrameOrigin::Rigid);
    assert_eq!(
        g.label[pl.voxel[2] as usize], 7,
        "rigid frame inside the inclusion"
    );
    assert!(pl.locked[..3].iter().all(|&l| l) && !pl.locked[3..].iter().any(|&l| l));
    check_lloyd(&pl, &g);
    // The island, a material component of its own, gets exactly one frame
    // (placement rule 4, issue 15: every body moves); none is unreached.
    assert_eq!(pl.unreachable_voxels, 0);
    assert!(!pl.warnings.iter().any(|w| w.contains("no frame reaches")));
    let on_island: Vec<usize> = (0..pl.frames.len())
        .filter(|&f| g.label[pl.voxel[f] as usize] == 2)
        .collect();
    assert_eq!(on_island.len(), 1, "{on_island:?}");
    assert_eq!(pl.origin[on_island[0]], FrameOrigin::Sampled);
    eprintln!("lloyd energy {:?}", pl.lloyd_energy);

    // A fixed region on the island forces a frame there.
    let island: Vec<u32> = (0..g.len())
        .filter(|&i| g.label[i] == 2)
        .map(|i| i as u32)
        .collect();
    let sp2 = SamplingParams {
        fixed_regions: vec![island],
        ..sp.clone()
    };
    let pl2 = sampling::place(&Exec::Cpu, &g, &c, &sp2).unwrap();
    assert_eq!(pl2.unreachable_voxels, 0);

    // Bad inputs.
    let bad = SamplingParams {
        user_frames: vec![g.centre(g.index(20, 20, 5))],
        ..sp.clone()
    };
    let e = sampling::place(&Exec::Cpu, &g, &c, &bad).unwrap_err();
    assert!(e.to_string().contains("empty voxel"), "{e}");
    let few = SamplingParams { frames: 2, ..sp };
    assert!(sampling::place(&Exec::Cpu, &g, &c, &few).is_err());
}

#[test]
fn placement_on_gpu() {
    let Some(gpu) = gpu() else { return };
    let g = scene();
    let c = lame::compute_cpu(&g).compliance;
    let sp = SamplingParams {
        frames: 7,
        lloyd_iterations: 10,
        ..Default::default()
    };
    let a = sampling::place(&Exec::Cpu, &g, &c, &sp).unwrap();
    let b = sampling::place(&Exec::Gpu(Arc::clone(&gpu.gpu)), &g, &c, &sp).unwrap();
    check_lloyd(&b, &g);
    // Distances agree to f32 rounding, but farthest-point picks among voxels tied
    // to rounding differ, and Lloyd then settles in a different (equally valid)
    // local optimum: compare the final energies, within 1%.
    let (ea, eb) = (
        a.lloyd_energy.last().unwrap(),
        b.lloyd_energy.last().unwrap(),
    );
    eprintln!(
        "placement cpu {:?} gpu {:?}; energy {ea:.3e} vs {eb:.3e}",
        a.voxel, b.voxel
    );
    assert!((ea - eb).abs() <= 1e-2 * ea);
}

/// The local nearest-frame updates of the CPU placement (insertion, moved
/// frames) equal full Dijkstra runs exactly (same f64 values and labels).
#[test]
fn local_updates_equal_full_dijkstra() {
    use voxframe::distance::{self, dijkstra, DistanceParams, Source};
    use voxframe::sampling::local::Nearest;
    let g = scene();
    let c = lame::compute_cpu(&g).compliance;
    let p = DistanceParams::default();
    let mut frames = vec![g.centre(g.index(2, 2, 5)), g.centre(g.index(25, 5, 5))];
    let src = |fr: &[[f64; 3]], base: u32| -> Vec<Source> {
        distance::sources(&g, &c, fr, &p)
            .unwrap()
            .into_iter()
            .map(|s| Source {
                label: s.label + base,
                ..s
            })
            .collect()
    };
    let mut st = Nearest::new(&g, &c, &src(&frames, 0));
    // Insert two frames one at a time.
    for v in [g.index(5, 20, 3), g.index(15, 3, 8)] {
        frames.push(g.centre(v));
        st.add(
            &g,
            &c,
            &src(&frames[frames.len() - 1..], frames.len() as u32 - 1),
        );
    }
    let full = dijkstra::dijkstra_cpu(&g, &c, &src(&frames, 0), 1);
    assert_eq!(st.field().distance, full.distance, "after insertion");
    assert_eq!(st.field().cell, full.cell, "after insertion");
    // Move frames 1 and 3.
    frames[1] = g.centre(g.index(20, 6, 2));
    frames[3] = g.centre(g.index(12, 8, 9));
    let mut moved = src(&frames[1..2], 1);
    moved.extend(src(&frames[3..4], 3));
    st.moved(&g, &c, &[1, 3], &moved);
    let full = dijkstra::dijkstra_cpu(&g, &c, &src(&frames, 0), 1);
    let f = st.field();
    assert_eq!(f.cell, full.cell, "after moves");
    assert_eq!(f.distance, full.distance, "after moves");
    assert!(st.pops < g.len() as u64, "local: {} pops", st.pops);
}
