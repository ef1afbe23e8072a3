//! Axis-aligned boxes: the broad phase keeps one per body and intersects pairs.

/// An axis-aligned box `[min, max]` (empty when some `min > max`).
///
/// ```
/// use voxframe::collide::Aabb;
/// let a = Aabb::new([0.0; 3], [1.0; 3]);
/// let b = Aabb::new([0.5, 0.0, 0.0], [2.0, 1.0, 1.0]);
/// assert_eq!(a.intersection(&b).unwrap().size(), [0.5, 1.0, 1.0]);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Aabb {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Aabb {
    pub fn new(min: [f64; 3], max: [f64; 3]) -> Self {
        Aabb { min, max }
    }

    /// Bounds of a point set; `None` when empty.
    pub fn of_points<'a>(mut pts: impl Iterator<Item = &'a [f32; 3]>) -> Option<Self> {
        let p = pts.next()?.map(f64::from);
        Some(pts.fold(Aabb::new(p, p), |b, q| b.including(q.map(f64::from))))
    }

    /// The box grown to contain `p`.
    pub fn including(self, p: [f64; 3]) -> Self {
        Aabb::new(
            [0, 1, 2].map(|a| self.min[a].min(p[a])),
            [0, 1, 2].map(|a| self.max[a].max(p[a])),
        )
    }

    /// The common part, `None` when the boxes are disjoint or only touch.
    pub fn intersection(&self, o: &Aabb) -> Option<Aabb> {
        let b = Aabb::new(
            [0, 1, 2].map(|a| self.min[a].max(o.min[a])),
            [0, 1, 2].map(|a| self.max[a].min(o.max[a])),
        );
        (0..3).all(|a| b.min[a] < b.max[a]).then_some(b)
    }

    /// Edge lengths.
    pub fn size(&self) -> [f64; 3] {
        [0, 1, 2].map(|a| self.max[a] - self.min[a])
    }

    /// The box grown by `d` on every side.
    pub fn inflated(&self, d: f64) -> Aabb {
        Aabb::new(self.min.map(|x| x - d), self.max.map(|x| x + d))
    }

    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|a| self.min[a] <= p[a] && p[a] <= self.max[a])
    }
}
