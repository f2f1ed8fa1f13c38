//! Exact separation of a convex polyhedron and a box by the separating-axis theorem.
//!
//! parry 0.31 finds the normal and depth of penetrating convex pairs with EPA, and between a
//! finger pad and the thin hulls of a decomposed mesh it is often far off: measured on a bottle's
//! VHACD parts, manifolds 17–38 mm deep along a diagonal where the separating axes put the
//! shapes 0.5 mm apart or at most 1.6 mm into each other. The solver pushed the finger into the
//! object with hundreds of newtons (665 N under a 40 N motor) and the trial ended in a
//! `penetration` fault or a slip where PyBullet held. A polyhedron and a box have few candidate
//! axes — the polyhedron's faces, the box's three, and each polyhedron edge against each box edge
//! direction. A box's extent along any axis is analytic and a vertex bounds the polyhedron's, so
//! the vertices are scanned only for axes that could be the deepest; still, checking every
//! penetrating manifold cost a fifth of the trial rate, which is why the dispatcher checks only
//! deep claims.

use rapier3d::math::{Pose, Real, Vector};
use rapier3d::parry::shape::ConvexPolyhedron;

/// The deepest-separating axis between a polyhedron (frame 1) and a box of half extents `half`
/// at `pos12` (its pose in frame 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Separation {
    /// Signed gap along `axis`: > 0 apart (by at least this much), < 0 overlapping by exactly
    /// this much (the penetration depth).
    pub gap: Real,
    /// Unit axis in frame 1, pointing from the polyhedron towards the box.
    pub axis: Vector,
}

/// See the module comment. Every projection is exact, so the best gap is the exact penetration
/// depth of overlapping shapes and a lower bound on the distance of separate ones.
pub fn polyhedron_cuboid(poly: &ConvexPolyhedron, half: Vector, pos12: &Pose) -> Separation {
    let c = pos12.translation;
    let u = [
        pos12.rotation * Vector::X,
        pos12.rotation * Vector::Y,
        pos12.rotation * Vector::Z,
    ];
    let box_min = |n: Vector| {
        c.dot(n)
            - half.x * u[0].dot(n).abs()
            - half.y * u[1].dot(n).abs()
            - half.z * u[2].dot(n).abs()
    };
    let points = poly.points();
    let mut best = Separation {
        gap: Real::MIN,
        axis: Vector::Z,
    };
    let consider = |best: &mut Separation, gap: Real, axis: Vector| {
        if gap > best.gap {
            *best = Separation { gap, axis };
        }
    };

    // The box's own axes: the polyhedron's extent along each by a scan of its vertices.
    for (axis, h) in u.iter().zip([half.x, half.y, half.z]) {
        let (lo, hi) = points
            .iter()
            .map(|p| p.dot(*axis))
            .fold((Real::MAX, Real::MIN), |(lo, hi), d| (lo.min(d), hi.max(d)));
        let centre = c.dot(*axis);
        consider(&mut best, centre - h - hi, *axis);
        consider(&mut best, lo - (centre + h), -*axis);
    }
    // Along any other axis `m`, a vertex `p` of the polyhedron bounds the gap from above; only a
    // bound that beats the best gap so far is worth the exact support (a scan of the vertices).
    let exact = |best: &mut Separation, m: Vector, p: Vector| {
        let low = box_min(m);
        if low - p.dot(m) > best.gap {
            let support = points.iter().map(|q| q.dot(m)).fold(Real::MIN, Real::max);
            consider(best, low - support, m);
        }
    };
    // The polyhedron's faces. parry keeps the faces of degenerate triangles, with a zero normal,
    // and merges nearly coplanar triangles into one face under the first one's normal, so a
    // face's own vertex bounds the support along its normal but need not be it.
    let face_vertices = poly.vertices_adj_to_face();
    let faces = poly.faces();
    for f in faces.iter().filter(|f| f.normal.length_squared() > 0.5) {
        exact(
            &mut best,
            f.normal,
            points[face_vertices[f.first_vertex_or_edge as usize] as usize],
        );
    }
    // Each polyhedron edge against each box edge direction: the axes d × w. Only those within the
    // edge's normal cone (the arc between its two faces' normals) are faces of the Minkowski
    // difference; the others cannot be the deepest. parry's edge list also keeps the edges
    // inside merged faces, so edges are taken from the faces' vertex loops; an edge whose two
    // faces cannot be told is tried both ways.
    let edges = poly.edges();
    let face_edges = poly.edges_adj_to_face();
    for (fi, f) in faces.iter().enumerate() {
        let first = f.first_vertex_or_edge as usize;
        let n = f.num_vertices_or_edges as usize;
        for i in 0..n {
            let p = points[face_vertices[first + i] as usize];
            let d = points[face_vertices[first + (i + 1) % n] as usize] - p;
            let other = edges.get(face_edges[first + i] as usize).and_then(|e| {
                let [a, b] = e.faces.map(|x| x as usize);
                match (a == fi, b == fi) {
                    (true, false) if b < faces.len() => Some(b),
                    (false, true) if a < faces.len() => Some(a),
                    _ => None,
                }
            });
            for w in &u {
                let m = d.cross(*w);
                let len = m.length();
                if len < 1.0e-9 {
                    continue;
                }
                let m = m / len;
                match other {
                    Some(g) if g < fi => {} // taken from face g already
                    Some(g) if faces[g].normal.dot(d).abs() < 1.0e-3 * d.length() => {
                        let (a, b) = (f.normal, faces[g].normal);
                        let turn = a.cross(b).dot(d);
                        if turn.abs() < 1.0e-9
                            || a.length_squared() < 0.5
                            || b.length_squared() < 0.5
                        {
                            continue; // a flat or degenerate edge: its faces' axes cover it
                        }
                        let m = if m.dot(a + b) < 0.0 { -m } else { m };
                        if a.cross(m).dot(d) * turn >= -1.0e-9
                            && m.cross(b).dot(d) * turn >= -1.0e-9
                        {
                            exact(&mut best, m, p);
                        }
                    }
                    _ => {
                        exact(&mut best, m, p);
                        exact(&mut best, -m, p);
                    }
                }
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::math::Rotation;

    fn cube(h: Real) -> ConvexPolyhedron {
        let mut pts = Vec::new();
        for x in [-h, h] {
            for y in [-h, h] {
                for z in [-h, h] {
                    pts.push(Vector::new(x, y, z));
                }
            }
        }
        ConvexPolyhedron::from_convex_hull(&pts).unwrap()
    }

    #[test]
    fn face_gaps_and_depths_are_exact() {
        let poly = cube(0.01);
        let half = Vector::splat(0.005);
        let apart = polyhedron_cuboid(
            &poly,
            half,
            &Pose::from_translation(Vector::new(0.02, 0.0, 0.0)),
        );
        assert!((apart.gap - 0.005).abs() < 1e-6, "{apart:?}");
        assert!((apart.axis - Vector::X).length() < 1e-5);
        let inside = polyhedron_cuboid(
            &poly,
            half,
            &Pose::from_translation(Vector::new(0.0, 0.013, 0.0)),
        );
        assert!((inside.gap + 0.002).abs() < 1e-6, "{inside:?}");
        assert!((inside.axis - Vector::Y).length() < 1e-5);
    }

    #[test]
    fn an_edge_against_an_edge_is_found() {
        // The polyhedron turned 45° about Z, the box about Y: the closest features are a vertical
        // and a horizontal edge, 2 mm apart along X.
        let r = 0.01 * std::f32::consts::SQRT_2;
        let gap = 0.002;
        let pos12 = Pose::from_parts(
            Vector::new(r + r + gap, 0.0, 0.0),
            Rotation::from_rotation_y(std::f32::consts::FRAC_PI_4),
        );
        let rotated = ConvexPolyhedron::from_convex_hull(
            &cube(0.01)
                .points()
                .iter()
                .map(|p| Rotation::from_rotation_z(std::f32::consts::FRAC_PI_4) * *p)
                .collect::<Vec<_>>(),
        )
        .unwrap();
        let s = polyhedron_cuboid(&rotated, Vector::splat(0.01), &pos12);
        assert!((s.gap - gap).abs() < 1e-5, "{s:?}");
        assert!((s.axis - Vector::X).length() < 1e-4, "{s:?}");
    }
}
