//! The invariants of one sensor's event stream: every `start` is followed
//! by exactly one `end` or `cancel` of the same id, nothing refers to an id
//! that is not down, an id is never started again while down, display
//! coordinates are finite, and surface positions lie in the workspace (when
//! it is convex: the centroid of points of a concave polygon may lie
//! outside it).

use std::collections::BTreeSet;

use omnisurf_core::event::{Phase, TouchEvent};
use omnisurf_core::nalgebra::Vector2;

/// Whether `p` is inside `polygon` or within a hair of its boundary
/// (0.01 mm, or 10⁻⁴ of the coordinates' size where they are large).
pub fn in_polygon(polygon: &[Vector2<f32>], p: Vector2<f32>) -> bool {
    let n = polygon.len();
    let mut inside = false;
    let mut near = false;
    for (i, &a) in polygon.iter().enumerate() {
        let b = polygon[(i + 1) % n];
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
        let ab = b - a;
        let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        let d = (a + ab * t - p).norm();
        let scale = 1.0 + a.norm().max(b.norm()).max(p.norm());
        near |= d <= 0.01f32.max(1e-4 * scale);
    }
    inside || near
}

/// Whether every turn of `polygon` goes the same way.
pub fn is_convex(polygon: &[Vector2<f32>]) -> bool {
    let n = polygon.len();
    let mut sign = 0.0f32;
    for i in 0..n {
        let (a, b, c) = (polygon[i], polygon[(i + 1) % n], polygon[(i + 2) % n]);
        let z = (b - a).perp(&(c - b));
        if z != 0.0 {
            if sign != 0.0 && z.signum() != sign {
                return false;
            }
            sign = z.signum();
        }
    }
    true
}

/// The checker: what is down, and how many touches started and finished.
pub struct Invariants {
    down: BTreeSet<u16>,
    workspace: Vec<Vector2<f32>>,
    convex: bool,
    /// Touches started.
    pub starts: usize,
    /// Touches ended or cancelled.
    pub finishes: usize,
}

impl Invariants {
    /// A checker for the events of a sensor with this workspace.
    pub fn new(workspace: &[Vector2<f32>]) -> Self {
        Self {
            down: BTreeSet::new(),
            workspace: workspace.to_vec(),
            convex: is_convex(workspace),
            starts: 0,
            finishes: 0,
        }
    }

    /// Touches down now, as the events say.
    pub fn down(&self) -> usize {
        self.down.len()
    }

    /// The workspace the positions are checked against.
    pub fn workspace(&self) -> &[Vector2<f32>] {
        &self.workspace
    }

    /// Forgets what is down (after events were dropped for capacity, the
    /// stream no longer tells).
    pub fn reset(&mut self) {
        self.down.clear();
    }

    /// Checks one event; the error says which rule it broke.
    pub fn event(&mut self, e: &TouchEvent) -> Result<(), String> {
        if !(e.u.is_finite() && e.v.is_finite()) {
            return Err(format!("event with non-finite display coordinates: {e:?}"));
        }
        match e.phase {
            Phase::Start => {
                self.starts += 1;
                if !self.down.insert(e.id) {
                    return Err(format!("id {} started while down: {e:?}", e.id));
                }
            }
            Phase::Move if !self.down.contains(&e.id) => {
                return Err(format!("move of id {} that is not down: {e:?}", e.id));
            }
            Phase::Move => {}
            Phase::End | Phase::Cancel => {
                self.finishes += 1;
                if !self.down.remove(&e.id) {
                    return Err(format!(
                        "{:?} of id {} that is not down: {e:?}",
                        e.phase, e.id
                    ));
                }
            }
        }
        if self.convex && !in_polygon(&self.workspace, Vector2::new(e.x_mm, e.y_mm)) {
            return Err(format!(
                "event outside the workspace {:?}: {e:?}",
                self.workspace
            ));
        }
        Ok(())
    }
}
