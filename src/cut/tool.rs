//! Scene tools (`[[tool]]`) as the cutting sees them: a collision
//! [`Obstacle`] placed at time `t`, with a blade's threshold.

use super::select::CutTool;
use crate::collide::Obstacle;
use crate::error::Result;
use crate::scene::{Scene, ToolKind};

/// A tool of the scene: its obstacle (shape and path) and threshold.
#[derive(Clone, Debug)]
pub struct Tool {
    pub kind: ToolKind,
    /// Pa; `None` for a pusher.
    pub threshold: Option<f64>,
    pub obstacle: Obstacle,
}

impl Tool {
    /// The scene's tools, meshes loaded.
    pub fn from_scene(scene: &Scene) -> Result<Vec<Tool>> {
        scene
            .tools
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let obstacle = t
                    .body
                    .build(|f| scene.resolve(f))
                    .map_err(|e| scene.err_at(&format!("tool[{i}]"), e))?;
                Ok(Tool {
                    kind: t.kind,
                    threshold: match t.kind {
                        ToolKind::Blade => t.threshold,
                        ToolKind::Pusher => None,
                    },
                    obstacle,
                })
            })
            .collect()
    }

    /// The tool placed at time `t`.
    pub fn at(&self, t: f64) -> ToolAt<'_> {
        ToolAt {
            tool: self,
            rigid: self.obstacle.transform_at(t),
            bounds: self.obstacle.aabb_at(t),
        }
    }
}

/// A [`Tool`] at one time.
pub struct ToolAt<'a> {
    tool: &'a Tool,
    rigid: crate::collide::Rigid,
    bounds: crate::collide::Aabb,
}

impl CutTool for ToolAt<'_> {
    fn threshold(&self) -> Option<f64> {
        self.tool.threshold
    }
    fn contains(&self, p: [f64; 3]) -> bool {
        self.tool
            .obstacle
            .shape
            .contains(self.rigid.inverse_apply(p))
    }
    fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        (self.bounds.min, self.bounds.max)
    }
}
