//! Point-triangle kernels: closest point (with the feature it lies on) and solid angle.

use crate::math::{Point3, Real};

/// The feature of a triangle `(a, b, c)` that a closest point lies on.
///
/// Edge `i` joins corner `i` to corner `(i + 1) % 3`: edge 0 is `ab`, 1 is `bc`, 2 is `ca`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feature {
    /// The interior of the face.
    Face,
    /// The interior of edge `i`.
    Edge(u8),
    /// Corner `i`.
    Vertex(u8),
}

/// Closest point of triangle `(a, b, c)` to `p`, and the feature it lies on.
///
/// Voronoi-region walk of Ericson, *Real-Time Collision Detection*, 5.1.5: no square root, no
/// division until the region is known, so it is exact on the corners and edges it reports.
#[inline]
#[must_use]
pub fn closest_point(p: &Point3, a: &Point3, b: &Point3, c: &Point3) -> (Point3, Feature) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (*a, Feature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (*b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, Feature::Edge(0));
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (*c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, Feature::Edge(1));
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, Feature::Face)
}

/// Signed solid angle of triangle `(a, b, c)` seen from `p` (Van Oosterom & Strackee 1983).
///
/// Positive when `p` is behind the triangle, i.e. on the side opposite its counter-clockwise
/// normal, so a closed outward-oriented mesh sums to `4 pi` inside and `0` outside.
#[inline]
#[must_use]
pub fn solid_angle(p: &Point3, a: &Point3, b: &Point3, c: &Point3) -> Real {
    let (va, vb, vc) = (a - p, b - p, c - p);
    let (la, lb, lc) = (va.norm(), vb.norm(), vc.norm());
    let numerator = va.dot(&vb.cross(&vc));
    let denominator = la * lb * lc + va.dot(&vb) * lc + vb.dot(&vc) * la + vc.dot(&va) * lb;
    2.0 * numerator.atan2(denominator)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> (Point3, Point3, Point3) {
        (
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
        )
    }

    #[test]
    fn regions_are_classified() {
        let (a, b, c) = tri();
        let cases = [
            (
                Point3::new(0.2, 0.2, 1.0),
                Feature::Face,
                Point3::new(0.2, 0.2, 0.0),
            ),
            (Point3::new(-1.0, -1.0, 0.5), Feature::Vertex(0), a),
            (Point3::new(2.0, -0.5, 0.0), Feature::Vertex(1), b),
            (Point3::new(-0.5, 2.0, 0.0), Feature::Vertex(2), c),
            (
                Point3::new(0.5, -1.0, 0.0),
                Feature::Edge(0),
                Point3::new(0.5, 0.0, 0.0),
            ),
            (
                Point3::new(1.0, 1.0, 0.0),
                Feature::Edge(1),
                Point3::new(0.5, 0.5, 0.0),
            ),
            (
                Point3::new(-1.0, 0.5, 0.0),
                Feature::Edge(2),
                Point3::new(0.0, 0.5, 0.0),
            ),
        ];
        for (p, feature, expected) in cases {
            let (q, f) = closest_point(&p, &a, &b, &c);
            assert_eq!(f, feature, "{p:?}");
            assert!((q - expected).norm() < 1e-12, "{p:?}: {q:?}");
        }
    }

    #[test]
    fn solid_angle_of_an_octant_is_a_eighth_of_the_sphere() {
        // The triangle spanning the three unit axes covers one octant seen from the origin.
        let a = Point3::new(1.0, 0.0, 0.0);
        let b = Point3::new(0.0, 1.0, 0.0);
        let c = Point3::new(0.0, 0.0, 1.0);
        let omega = solid_angle(&Point3::origin(), &a, &b, &c);
        assert!((omega - 4.0 * std::f64::consts::PI / 8.0).abs() < 1e-12);
        assert!((solid_angle(&Point3::origin(), &a, &c, &b) + omega).abs() < 1e-12);
    }
}
