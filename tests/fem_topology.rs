//! Virtual nodes, inclusions and local removal (CPU, f64).

use voxframe::fem::{HexModel, HexParams, Load, Region};
use voxframe::gpu::Exec;
use voxframe::voxel::{Material, VoxelGrid};

const H: f64 = 0.01;

fn mat(e: f64) -> Material {
    Material {
        density: 1000.0,
        young: e,
        poisson: 0.3,
    }
}

/// U-shaped part: a base (y < 4) and two prongs at x = 0 and x = 3 (two empty
/// voxels between them), all within one level-2 cell along x.
fn u_shape() -> VoxelGrid {
    let mut g = VoxelGrid::empty([4, 12, 3], H, [0.0; 3]);
    for z in 0..3 {
        for y in 0..12 {
            for x in 0..4 {
                if y < 4 || x == 0 || x == 3 {
                    let i = g.index(x, y, z);
                    g.set(i, mat(1e6), 1);
                }
            }
        }
    }
    g
}

#[test]
fn virtual_nodes_keep_prongs_independent() {
    let g = u_shape();
    for level in 0..=2 {
        let p = HexParams {
            levels: level,
            gravity: [0.0; 3],
            fixed: vec![Region::Box {
                min: [-1.0; 3],
                max: [1.0, 4.0 * H, 1.0],
            }],
            loads: vec![Load {
                min: [0.0, 10.0 * H, 0.0],
                max: [H, 12.0 * H, 1.0],
                force: [0.0, 0.0, 2.0],
            }],
            ..Default::default()
        };
        let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
        m.solve_static().unwrap();
        let a = m.probe([0.5 * H, 11.5 * H, 1.5 * H]).unwrap();
        let b = m.probe([3.5 * H, 11.5 * H, 1.5 * H]).unwrap();
        let na = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        let nb = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        // Elements overlapping one cell: at level 2 the prong cells hold 2 elements each.
        let t = m.topology();
        let cells: std::collections::BTreeSet<_> = t.elements.iter().map(|e| e.cell).collect();
        eprintln!("level {level}: {} elements in {} cells, {} nodes; pushed prong {na:.3e} m, other prong {nb:.3e} m", t.elements.len(), cells.len(), t.node_count);
        assert!(na > 1e-4, "pushed prong did not move");
        assert!(nb <= 1e-12 * na, "the other prong moved: {nb}");
        if level == 2 {
            assert_eq!(
                t.elements.len(),
                5,
                "base cell + 2 cells × 2 prong components"
            );
            assert_eq!(cells.len(), 3);
        }
    }
}

/// Soft gelatine block with two stiff beads; returns mean top displacement (z).
fn compress(beads: bool, level: u32) -> f64 {
    let d = [12, 7, 9];
    let mut g = VoxelGrid::empty(d, H, [0.0; 3]);
    let centres = [[3.5, 3.5, 4.5], [8.5, 3.5, 4.5]];
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                let c = [x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5];
                let inside = centres
                    .iter()
                    .any(|b| (0..3).map(|a| (c[a] - b[a]).powi(2)).sum::<f64>() <= 2.3f64.powi(2));
                let i = g.index(x, y, z);
                g.set(i, mat(if beads && inside { 5e6 } else { 1e5 }), 1);
            }
        }
    }
    let p = HexParams {
        levels: level,
        gravity: [0.0; 3],
        fixed: vec![Region::Box {
            min: [-1.0; 3],
            max: [1.0, 1.0, 0.0],
        }],
        loads: vec![Load {
            min: [-1.0, -1.0, 8.0 * H],
            max: [1.0, 1.0, 1.0],
            force: [0.0, 0.0, -5.0],
        }],
        ..Default::default()
    };
    let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
    m.solve_static().unwrap();
    let mut s = 0.0;
    let mut n = 0;
    for x in 0..d[0] {
        for y in 0..d[1] {
            s += m
                .probe([(x as f64 + 0.5) * H, (y as f64 + 0.5) * H, 9.0 * H])
                .unwrap()[2];
            n += 1;
        }
    }
    -s / n as f64
}

#[test]
fn stiff_inclusions_reduce_deformation_and_coarse_tracks_fine() {
    let (h0, b0) = (compress(false, 0), compress(true, 0));
    let (h1, b1) = (compress(false, 1), compress(true, 1));
    eprintln!("top compression: homogeneous {h0:.4e} / beads {b0:.4e} (fine); {h1:.4e} / {b1:.4e} (level 1)");
    eprintln!(
        "bead/homogeneous ratio: fine {:.3}, level 1 {:.3}",
        b0 / h0,
        b1 / h1
    );
    assert!(b0 < 0.9 * h0, "beads did not stiffen the block (fine)");
    assert!(b1 < 0.9 * h1, "beads did not stiffen the block (coarse)");
    // Condensed coarse elements over-stiffen around stiff inclusions (a stiff
    // bead stiffens its whole coarse element's interpolation space).
    assert!(
        (b1 - b0).abs() < 0.3 * b0 && (h1 - h0).abs() < 0.1 * h0,
        "coarse level far from fine"
    );
    assert!(
        (b1 / h1 - b0 / h0).abs() < 0.2,
        "coarse level misses the inclusions' effect"
    );
}

fn cube() -> VoxelGrid {
    let mut g = VoxelGrid::empty([11, 7, 6], H, [0.0; 3]);
    for i in 0..g.len() {
        let c = g.coords(i);
        g.set(i, mat(1e6 * (1.0 + (c[0] % 3) as f64)), 1);
    }
    g
}

/// Same elements (by voxel set), same matrices, same node sharing.
fn assert_same(a: &HexModel, b: &HexModel) -> f64 {
    let (ta, tb) = (a.topology(), b.topology());
    assert_eq!(ta.elements.len(), tb.elements.len());
    assert_eq!(ta.node_count, tb.node_count);
    let mut map = vec![u32::MAX; ta.node_count];
    let mut worst = 0.0f64;
    for (eb, el) in tb.elements.iter().enumerate() {
        let ea = ta
            .elements
            .iter()
            .position(|x| x.voxels == el.voxels)
            .expect("element missing");
        let (ka, kb) = (
            &a.matrices.stiffness[ea * 576..(ea + 1) * 576],
            &b.matrices.stiffness[eb * 576..(eb + 1) * 576],
        );
        let scale = kb.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        for i in 0..576 {
            worst = worst.max((ka[i] - kb[i]).abs() / scale);
        }
        for k in 0..8 {
            worst = worst.max(
                (a.matrices.mass[ea][k] - b.matrices.mass[eb][k]).abs()
                    / b.matrices.mass[eb].iter().sum::<f64>(),
            );
            let (na, nb) = (ta.elements[ea].nodes[k], el.nodes[k]);
            if map[na as usize] == u32::MAX {
                map[na as usize] = nb;
            }
            assert_eq!(map[na as usize], nb, "node sharing differs");
        }
    }
    worst
}

#[test]
fn local_removal_equals_rebuild() {
    for level in [1, 2] {
        let g = cube();
        let p = HexParams {
            levels: level,
            ..Default::default()
        };
        let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
        let (e0, n0) = (m.element_count(), m.node_count());
        // Cut planes x = 5 and 6 through everything: level-2 cell x∈[4,8) splits in two,
        // and the two halves lose their connection (nodes disconnect).
        let mut cut: Vec<usize> = (0..g.len())
            .filter(|&i| {
                let c = g.coords(i);
                c[0] == 5 || c[0] == 6
            })
            .collect();
        // Empty one whole cell at the corner (x≥8, y≥4, z≥4 at level 1 and 2 ... part of).
        cut.extend((0..g.len()).filter(|&i| {
            let c = g.coords(i);
            c[0] >= 8 && c[1] >= 4 && c[2] >= 4
        }));
        let rep = m.remove_voxels(&cut).unwrap();
        let mut g2 = g.clone();
        for &i in &cut {
            g2.clear(i);
        }
        let r = HexModel::build(&Exec::Cpu, &g2, &p).unwrap();
        let worst = assert_same(&m, &r);
        eprintln!("level {level}: elements {e0} -> {}, nodes {n0} -> {}, {} matrices updated; max relative difference vs rebuild {worst:.2e}", rep.elements_after, rep.nodes_after, rep.updated);
        assert!(worst < 1e-12, "matrices differ from rebuild: {worst}");
        assert!(rep.updated > 0 && rep.removed_voxels == cut.len());
        if level == 2 {
            // x∈[4,8) cells now hold two components each (x=4 and x=7 columns).
            assert!(
                rep.elements_after > e0 - 1,
                "{} -> {}",
                e0,
                rep.elements_after
            );
        }
        // The two halves are disconnected: pushing the right half leaves the left still.
        let mut pm = p.clone();
        pm.gravity = [0.0; 3];
        pm.fixed = vec![
            Region::Box {
                min: [-1.0; 3],
                max: [0.0, 1.0, 1.0],
            },
            Region::Box {
                min: [0.11, -1.0, -1.0],
                max: [1.0; 3],
            },
        ];
        pm.loads = vec![Load {
            min: [0.07, 0.0, 0.0],
            max: [0.08, 0.07, 0.06],
            force: [0.0, 0.0, 1.0],
        }];
        let mut q = HexModel::build(&Exec::Cpu, &g2, &pm).unwrap();
        q.solve_static().unwrap();
        let right = q.probe([0.075, 0.035, 0.015]).unwrap()[2];
        let left = q.probe([0.045, 0.035, 0.015]).unwrap()[2];
        assert!(
            right > 1e-6 && left.abs() <= 1e-12 * right,
            "left {left} right {right}"
        );
    }
}
