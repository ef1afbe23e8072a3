//! After a cut, the surface attachments the hexfem model keeps and the ones
//! it locates again equal locating every vertex on the new model.

use super::HexSim;
use crate::app::cut::CutStage;
use crate::cut::select::{AabbTool, PressureLaw};
use crate::cut::CutParams;
use crate::gpu::Exec;
use crate::scene::Scene;

#[test]
fn kept_attachments_equal_a_fresh_locate() {
    let text = r#"
name = "attach"
[volume]
shape = "box"
size = [0.2, 0.08, 0.08]
voxel = 0.01
[material]
young = 1e5
poisson = 0.3
density = 1000.0
[model]
kind = "hexfem"
levels = 2
[solver]
mode = "dynamic"
dt = 0.01
[surface]
smooth_iterations = 0
[[fixed]]
box = [[-1.0, -1.0, -1.0], [0.005, 1.0, 1.0]]
"#;
    let sc = Scene::from_str(text, "attach.toml").unwrap();
    let exec = Exec::Cpu;
    let mut p = crate::app::init(&sc, &exec).unwrap();
    let mut rest = p.surface.visual.positions.clone();
    let mut sim = HexSim::build(&sc, &exec, &p.grid, &rest).unwrap();
    let mut stage = CutStage::new(&p, 1, PressureLaw::Penalty(1e12), CutParams::default());
    let lo = p.grid.centre(0);
    // Two slabs through the top rows, then one that parts the bar and
    // leaves a one-voxel-thick plate.
    for (k, (x, depth)) in [(5.0, 3.0), (12.0, 8.5), (14.0, 8.5)].iter().enumerate() {
        let top = lo[1] + 7.0 * 0.01;
        let slab = AabbTool {
            lo: [lo[0] + (x - 0.4) * 0.01, top - (depth - 0.5) * 0.01, -1.0],
            hi: [lo[0] + (x + 0.4) * 0.01, top + 0.5 * 0.01, 1.0],
            threshold: Some(0.0),
        };
        let before = rest.clone();
        let n = stage
            .apply_step(k, &[&slab], &sc, &exec, &mut p, &mut sim, &mut rest)
            .unwrap();
        assert!(n > 0, "cut {k} removed nothing");
        let same = (0..rest.len())
            .filter(|&v| before.get(v) == Some(&rest[v]))
            .count();
        assert!(
            same > rest.len() / 2,
            "cut {k}: {same} of {} kept",
            rest.len()
        );
        for (v, x) in rest.iter().enumerate() {
            let fresh = sim.model.locate_near(x.map(|c| c as f64));
            assert_eq!(sim.attach[v], fresh, "cut {k}, vertex {v}");
        }
    }
}
