//! Small plane-geometry helpers shared by the track and the cars.

/// A point or vector in metres.
pub type Vec2 = rapier2d::math::Vector;

/// Whether the closed segments `p0 p1` and `a b` intersect.
///
/// Used for checkpoint crossings: `p0 p1` is the car centre's motion during one step and
/// `a b` is the checkpoint line. Computed in f64 so that near-parallel cases are stable.
pub fn segments_cross(p0: Vec2, p1: Vec2, a: Vec2, b: Vec2) -> bool {
    let orient = |o: Vec2, p: Vec2, q: Vec2| -> f64 {
        let (ox, oy) = (o.x as f64, o.y as f64);
        (p.x as f64 - ox) * (q.y as f64 - oy) - (p.y as f64 - oy) * (q.x as f64 - ox)
    };
    let d1 = orient(a, b, p0);
    let d2 = orient(a, b, p1);
    let d3 = orient(p0, p1, a);
    let d4 = orient(p0, p1, b);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on_segment = |o: Vec2, p: Vec2, q: Vec2| -> bool {
        q.x >= o.x.min(p.x) && q.x <= o.x.max(p.x) && q.y >= o.y.min(p.y) && q.y <= o.y.max(p.y)
    };
    (d1 == 0.0 && on_segment(a, b, p0))
        || (d2 == 0.0 && on_segment(a, b, p1))
        || (d3 == 0.0 && on_segment(p0, p1, a))
        || (d4 == 0.0 && on_segment(p0, p1, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f32, y: f32) -> Vec2 {
        Vec2::new(x, y)
    }

    #[test]
    fn crossing_and_missing_segments() {
        assert!(segments_cross(
            v(0.0, -1.0),
            v(0.0, 1.0),
            v(-1.0, 0.0),
            v(1.0, 0.0)
        ));
        assert!(!segments_cross(
            v(0.0, 0.5),
            v(0.0, 1.0),
            v(-1.0, 0.0),
            v(1.0, 0.0)
        ));
        assert!(!segments_cross(
            v(2.0, -1.0),
            v(2.0, 1.0),
            v(-1.0, 0.0),
            v(1.0, 0.0)
        ));
        // Ending exactly on the line counts as a crossing.
        assert!(segments_cross(
            v(0.0, -1.0),
            v(0.0, 0.0),
            v(-1.0, 0.0),
            v(1.0, 0.0)
        ));
    }
}
