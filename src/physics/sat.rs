//! Exact separation of a convex polyhedron and a box, or of two convex polyhedra, by the
//! separating-axis theorem.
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
//!
//! Between two hulls EPA is as far off (measured: the real 2F-85's pad hulls against a bottle's
//! VHACD parts, 13–21 mm claimed where the faces bound the overlap at 0.7–2.6 mm, and pad forces of
//! 0.6–3 kN under a 2.5 N·m motor; objects in a pile pressed into each other likewise). Two
//! polyhedra's candidate axes are each one's faces and the pairs of edges whose arcs on the Gauss
//! map cross (the faces of the Minkowski difference). parry merges nearly coplanar triangles into
//! one face under the first one's normal, so the arcs are approximate and each pair's gap is
//! settled by the vertices where it could win.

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
    for LoopEdge {
        start: p,
        direction: d,
        faces,
    } in loop_edges(poly)
    {
        for w in &u {
            let m = d.cross(*w);
            let len = m.length();
            if len < 1.0e-9 {
                continue;
            }
            let m = m / len;
            match faces {
                Some((a, b)) => {
                    let turn = a.cross(b).dot(d);
                    if turn.abs() < 1.0e-9 || a.length_squared() < 0.5 || b.length_squared() < 0.5 {
                        continue; // a flat or degenerate edge: its faces' axes cover it
                    }
                    let m = if m.dot(a + b) < 0.0 { -m } else { m };
                    if a.cross(m).dot(d) * turn >= -1.0e-9 && m.cross(b).dot(d) * turn >= -1.0e-9 {
                        exact(&mut best, m, p);
                    }
                }
                None => {
                    exact(&mut best, m, p);
                    exact(&mut best, -m, p);
                }
            }
        }
    }
    best
}

/// An edge of a polyhedron's face loops, in its own frame, with the normals of its two faces where
/// they can be told (parry's face list gives the other face, and its normal is square to the edge).
struct LoopEdge {
    start: Vector,
    direction: Vector,
    faces: Option<(Vector, Vector)>,
}

/// A polyhedron's edges, each once, taken from its faces' vertex loops: parry's edge list also
/// keeps the edges inside merged faces.
fn loop_edges(poly: &ConvexPolyhedron) -> Vec<LoopEdge> {
    let points = poly.points();
    let faces = poly.faces();
    let face_vertices = poly.vertices_adj_to_face();
    let face_edges = poly.edges_adj_to_face();
    let edges = poly.edges();
    let mut out = Vec::new();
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
            let faces = match other {
                Some(g) if g < fi => continue, // taken from face g already
                Some(g) if faces[g].normal.dot(d).abs() < 1.0e-3 * d.length() => {
                    Some((f.normal, faces[g].normal))
                }
                _ => None,
            };
            out.push(LoopEdge {
                start: p,
                direction: d,
                faces,
            });
        }
    }
    out
}

/// One edge of a polyhedron with the outward normals of its two faces (`None` where parry's face
/// lists cannot tell them, or the edge is flat; such an edge is tried along both signs with exact
/// supports).
struct HullEdge {
    start: Vector,
    direction: Vector,
    normals: Option<Arc>,
}

/// An edge's normal cone on the Gauss map: the arc between its faces' normals, and the normal of
/// the arc's great circle (kept: every pair of edges tests against it).
#[derive(Clone, Copy)]
struct Arc {
    from: Vector,
    to: Vector,
    plane: Vector,
}

impl Arc {
    fn new(from: Vector, to: Vector) -> Arc {
        Arc {
            from,
            to,
            plane: to.cross(from),
        }
    }

    /// The arc seen from the other polyhedron (the Minkowski difference negates its normals).
    fn negated(self) -> Arc {
        Arc::new(-self.from, -self.to)
    }

    /// Whether two arcs cross on the unit sphere: then the edges they are the normal cones of make
    /// a face of the Minkowski difference (Gregorius, "The Separating Axis Test between Convex
    /// Polyhedra", GDC 2013). Most pairs fail the first test, so it goes first.
    fn crosses(&self, other: &Arc) -> bool {
        let c1a = other.from.dot(self.plane);
        let c2a = other.to.dot(self.plane);
        if c1a * c2a >= 0.0 {
            return false;
        }
        let a1c = self.from.dot(other.plane);
        let a2c = self.to.dot(other.plane);
        a1c * a2c < 0.0 && c1a * a2c > 0.0
    }
}

/// [`loop_edges`] mapped by `pose`, without the flat and degenerate ones (their faces' axes
/// cover them).
fn hull_edges(poly: &ConvexPolyhedron, pose: &Pose) -> Vec<HullEdge> {
    loop_edges(poly)
        .into_iter()
        .filter(|e| {
            e.faces.is_none_or(|(a, b)| {
                a.length_squared() >= 0.5
                    && b.length_squared() >= 0.5
                    && a.cross(b).length() >= 1.0e-6
            })
        })
        .map(|e| HullEdge {
            start: pose.transform_point(e.start),
            direction: pose.rotation * e.direction,
            normals: e
                .faces
                .map(|(a, b)| Arc::new(pose.rotation * a, pose.rotation * b)),
        })
        .collect()
}

/// The gap along `m` between `below` (the first polyhedron's points) and `above` (the second's),
/// or None once a vertex shows it cannot beat `best`. `hint` is the projection of one point of
/// `below` (`Low`) or of `above` (`High`), which bounds the gap before either is scanned; each
/// test is on the difference itself, so an axis is dropped only where the full scan's gap would
/// not have been greater (the results are the scans' to the bit).
fn gap_beating(
    below: &[Vector],
    above: &[Vector],
    m: Vector,
    hint: Hint,
    best: Real,
) -> Option<Real> {
    let (lo, hi) = match hint {
        Hint::Low(h) => {
            let lo = extreme(above, m, |d| d - h <= best, Real::min)?;
            (lo, extreme(below, m, |d| lo - d <= best, Real::max)?)
        }
        Hint::High(h) => {
            let hi = extreme(below, m, |d| h - d <= best, Real::max)?;
            (extreme(above, m, |d| d - hi <= best, Real::min)?, hi)
        }
    };
    Some(lo - hi)
}

/// The corners of the points' axis-aligned box.
fn bounds(points: &[Vector]) -> (Vector, Vector) {
    points.iter().fold(
        (Vector::splat(Real::MAX), Vector::splat(Real::MIN)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    )
}

/// A projection known before the scans (see [`gap_beating`]).
#[derive(Clone, Copy)]
enum Hint {
    Low(Real),
    High(Real),
}

/// The extreme (by `pick`) of the points' projections on `m`, or None at the first that `hopeless`.
fn extreme(
    points: &[Vector],
    m: Vector,
    hopeless: impl Fn(Real) -> bool,
    pick: fn(Real, Real) -> Real,
) -> Option<Real> {
    let mut out: Option<Real> = None;
    for p in points {
        let d = p.dot(m);
        if hopeless(d) {
            return None;
        }
        out = Some(out.map_or(d, |o| pick(o, d)));
    }
    out
}

/// The deepest-separating axis between two polyhedra, `second` at `pos12` in the first's frame.
/// As [`polyhedron_cuboid`]: exact depth when they overlap, a lower bound on their distance when
/// apart; the axis points from the first towards the second.
pub fn polyhedron_polyhedron(
    first: &ConvexPolyhedron,
    second: &ConvexPolyhedron,
    pos12: &Pose,
) -> Separation {
    let a = first.points();
    let b: Vec<Vector> = second
        .points()
        .iter()
        .map(|p| pos12.transform_point(*p))
        .collect();
    let mut best = Separation {
        gap: Real::MIN,
        axis: Vector::Z,
    };
    let consider = |best: &mut Separation, gap: Real, axis: Vector| {
        if gap > best.gap {
            *best = Separation { gap, axis };
        }
    };
    // Each one's faces, with exact supports (merged faces keep their first triangle's normal, so a
    // face's own vertex need not be the support along it, but it bounds it). Most face axes of
    // overlapping hulls are far from the deepest, and a scan stops at the first vertex that shows
    // an axis cannot beat the best so far.
    let first_vertices = first.vertices_adj_to_face();
    for f in first.faces() {
        let n = f.normal;
        if n.length_squared() > 0.5 {
            let v = a[first_vertices[f.first_vertex_or_edge as usize] as usize];
            if let Some(gap) = gap_beating(a, &b, n, Hint::Low(n.dot(v)), best.gap) {
                consider(&mut best, gap, n);
            }
        }
    }
    let second_vertices = second.vertices_adj_to_face();
    for f in second.faces() {
        if f.normal.length_squared() > 0.5 {
            let m = -(pos12.rotation * f.normal);
            let v = b[second_vertices[f.first_vertex_or_edge as usize] as usize];
            if let Some(gap) = gap_beating(a, &b, m, Hint::High(m.dot(v)), best.gap) {
                consider(&mut best, gap, m);
            }
        }
    }
    // Edge pairs. Where both edges know their faces, only the pairs whose Gauss-map arcs cross can
    // be the deepest, and along their axis each edge is its polyhedron's support; the others are
    // bounded by their edges' points and given exact supports when the bound could win.
    //
    // Overlapping hulls are pushed apart along their deepest axis by its depth, and the points
    // that meet then lie one on each of its edges: an edge pair can beat the faces' best only if
    // each edge comes within that depth of the other hull. Of two resting hulls' edges that
    // leaves the few around the contact (measured, `perf` of `random` on `pile`: the SAT's share
    // of the run 47 → 32 %).
    let reach = if best.gap < 0.0 {
        Some(-best.gap * 1.001 + 1.0e-6)
    } else {
        None
    };
    let near = |edges: Vec<HullEdge>, other: &[Vector]| match reach {
        Some(r) => {
            let (lo, hi) = bounds(other);
            let (lo, hi) = (lo - Vector::splat(r), hi + Vector::splat(r));
            edges
                .into_iter()
                .filter(|e| {
                    let end = e.start + e.direction;
                    e.start.min(end).cmple(hi).all() && e.start.max(end).cmpge(lo).all()
                })
                .collect()
        }
        None => edges,
    };
    let edges1 = near(hull_edges(first, &Pose::IDENTITY), &b);
    let mut edges2 = near(hull_edges(second, pos12), a);
    for e in &mut edges2 {
        e.normals = e.normals.map(Arc::negated);
    }
    for e1 in &edges1 {
        for e2 in &edges2 {
            let crossing = match (&e1.normals, &e2.normals) {
                (Some(n1), Some(n2)) if !n1.crosses(n2) => continue,
                (Some(n1), Some(_)) => Some(n1.from + n1.to),
                _ => None,
            };
            let m = e1.direction.cross(e2.direction);
            let len = m.length();
            if len < 1.0e-6 * e1.direction.length() * e2.direction.length() {
                continue; // parallel edges: the faces' axes cover them
            }
            let m = m / len;
            match crossing {
                Some(outward) => {
                    // The edges' own points give the gap exactly only where the arcs are the
                    // faces' true normals; parry merges triangles within about 1.5° into one face
                    // under the first one's normal, so there the edges need not be the supports
                    // (measured: gaps up to centimetres too shallow on 200-point hulls). Their
                    // points bound the gap from above, and the scans settle the ones that could win.
                    let m = if m.dot(outward) < 0.0 { -m } else { m };
                    if (e2.start - e1.start).dot(m) > best.gap {
                        let hint = Hint::Low(e1.start.dot(m));
                        if let Some(gap) = gap_beating(a, &b, m, hint, best.gap) {
                            consider(&mut best, gap, m);
                        }
                    }
                }
                None => {
                    for m in [m, -m] {
                        let hint = Hint::Low(e1.start.dot(m));
                        if let Some(gap) = gap_beating(a, &b, m, hint, best.gap) {
                            consider(&mut best, gap, m);
                        }
                    }
                }
            }
        }
    }
    best
}

/// A box of half extents `half` as a hull (tests compare the two kinds of pair on it).
#[cfg(test)]
pub(crate) fn box_hull(half: Vector) -> ConvexPolyhedron {
    let corners: Vec<Vector> = (0..8)
        .map(|i| {
            let sign = |bit: i32| if i & bit == 0 { -1.0 } else { 1.0 };
            Vector::new(sign(1) * half.x, sign(2) * half.y, sign(4) * half.z)
        })
        .collect();
    ConvexPolyhedron::from_convex_hull(&corners).unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::math::Rotation;

    fn cube(h: Real) -> ConvexPolyhedron {
        box_hull(Vector::splat(h))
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

    #[test]
    fn two_hulls_face_to_face_and_edge_to_edge_are_exact() {
        let apart = polyhedron_polyhedron(
            &cube(0.01),
            &cube(0.005),
            &Pose::from_translation(Vector::new(0.0, 0.0, 0.02)),
        );
        assert!((apart.gap - 0.005).abs() < 1e-6, "{apart:?}");
        assert!((apart.axis - Vector::Z).length() < 1e-5);
        // The crossed edges of the box test, both shapes hulls: 2 mm apart along X.
        let r = 0.01 * std::f32::consts::SQRT_2;
        let turned = |poly: ConvexPolyhedron, rot: Rotation| {
            ConvexPolyhedron::from_convex_hull(
                &poly.points().iter().map(|p| rot * *p).collect::<Vec<_>>(),
            )
            .unwrap()
        };
        let first = turned(
            cube(0.01),
            Rotation::from_rotation_z(std::f32::consts::FRAC_PI_4),
        );
        for gap in [0.002, -0.003] {
            let pos12 = Pose::from_parts(
                Vector::new(r + r + gap, 0.0, 0.0),
                Rotation::from_rotation_y(std::f32::consts::FRAC_PI_4),
            );
            let s = polyhedron_polyhedron(&first, &cube(0.01), &pos12);
            assert!((s.gap - gap).abs() < 1e-5, "{gap}: {s:?}");
            assert!((s.axis - Vector::X).length() < 1e-4, "{gap}: {s:?}");
        }
    }

    /// Every gap the SAT gives is a projection gap along its axis, and for overlapping shapes the
    /// best one beats every other direction's: checked against the box test (exact by its own,
    /// analytic, route) for boxes as hulls at random poses, and against sampled directions.
    #[test]
    fn two_hulls_agree_with_the_box_test_and_beat_every_sampled_axis() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let v = |rng: &mut rand_chacha::ChaCha8Rng, s: Real| {
            Vector::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        let mut overlapping = 0;
        for _ in 0..300 {
            let half_a = v(&mut rng, 0.02).abs() + Vector::splat(0.002);
            let half_b = v(&mut rng, 0.02).abs() + Vector::splat(0.002);
            let axis = v(&mut rng, 1.0).normalize_or(Vector::X);
            let angle = rng.random_range(-3.0..3.0);
            let pos12 = Pose::from_parts(v(&mut rng, 0.03), Rotation::from_axis_angle(axis, angle));
            let (a, b) = (box_hull(half_a), box_hull(half_b));
            let hulls = polyhedron_polyhedron(&a, &b, &pos12);
            let exact = polyhedron_cuboid(&a, half_b, &pos12);
            assert!(
                (hulls.gap - exact.gap).abs() < 2e-5,
                "{hulls:?} vs {exact:?}"
            );
            overlapping += usize::from(exact.gap < 0.0);
            // Apart, a vertex–vertex or vertex–edge pair can be nearer than any candidate axis
            // says (the gap is then a lower bound); overlapping, the deepest axis is a candidate.
            for _ in 0..if exact.gap < 0.0 { 200 } else { 0 } {
                let m = v(&mut rng, 1.0).normalize_or(Vector::Z);
                let gap = gap_along(&a, &b, &pos12, m);
                assert!(gap <= hulls.gap + 1e-5, "axis {m:?} beats {hulls:?}");
            }
            let gap = gap_along(&a, &b, &pos12, hulls.axis);
            assert!(
                (gap - hulls.gap).abs() < 1e-5,
                "the gap is not along its axis: {hulls:?} {gap} {exact:?}"
            );
        }
        assert!(
            overlapping > 50,
            "the poses should overlap often: {overlapping}"
        );
    }

    /// Irregular hulls (no face with an opposite twin, so a face axis taken with the wrong sign
    /// cannot hide): the gap is along its axis, no sampled direction overlaps less, and any
    /// sampled direction that separates the shapes means the SAT separates them too.
    #[test]
    fn irregular_hulls_get_their_deepest_axis() {
        irregular_hulls(12, false, 11);
    }

    /// The same for 200 points on a sphere, whose hull parry merges into faces of several nearly
    /// coplanar triangles under one normal (as a scanned mesh's parts): the Gauss-map arcs are
    /// then approximate, and an edge pair's own points are not always the supports.
    #[test]
    fn hulls_with_merged_faces_get_their_deepest_axis() {
        irregular_hulls(200, true, 12);
    }

    /// The gap between hull `a` and hull `b` (placed by `pos12`) along `m`: `b`'s least
    /// extent minus `a`'s greatest.
    fn gap_along(a: &ConvexPolyhedron, b: &ConvexPolyhedron, pos12: &Pose, m: Vector) -> Real {
        let lo = b
            .points()
            .iter()
            .map(|p| pos12.transform_point(*p).dot(m))
            .fold(Real::MAX, Real::min);
        let hi = a
            .points()
            .iter()
            .map(|p| p.dot(m))
            .fold(Real::MIN, Real::max);
        lo - hi
    }

    fn irregular_hulls(points: usize, on_sphere: bool, seed: u64) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let v = |rng: &mut rand_chacha::ChaCha8Rng, s: Real| {
            Vector::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        let (mut overlapping, mut apart) = (0, 0);
        for _ in 0..300 {
            let cloud = |rng: &mut rand_chacha::ChaCha8Rng| {
                let pts: Vec<Vector> = (0..points)
                    .map(|_| match on_sphere {
                        true => v(rng, 1.0).normalize_or(Vector::X) * 0.02,
                        false => v(rng, 0.02),
                    })
                    .collect();
                ConvexPolyhedron::from_convex_hull(&pts).unwrap()
            };
            let (a, b) = (cloud(&mut rng), cloud(&mut rng));
            let axis = v(&mut rng, 1.0).normalize_or(Vector::X);
            let angle = rng.random_range(-3.0..3.0);
            let pos12 = Pose::from_parts(v(&mut rng, 0.04), Rotation::from_axis_angle(axis, angle));
            let s = polyhedron_polyhedron(&a, &b, &pos12);
            assert!(
                (gap_along(&a, &b, &pos12, s.axis) - s.gap).abs() < 1e-5,
                "not along its axis: {s:?}"
            );
            let sampled = (0..400)
                .map(|_| gap_along(&a, &b, &pos12, v(&mut rng, 1.0).normalize_or(Vector::Z)))
                .fold(Real::MIN, Real::max);
            if sampled > 0.0 {
                assert!(
                    s.gap > 0.0,
                    "a sampled axis separates them, the SAT does not: {s:?}"
                );
                apart += 1;
            } else {
                assert!(
                    sampled <= s.gap + 1e-5,
                    "a sampled axis overlaps less: {sampled} vs {s:?}"
                );
                overlapping += usize::from(s.gap < 0.0);
            }
        }
        assert!(
            overlapping > 50 && apart > 50,
            "{overlapping} overlapping, {apart} apart"
        );
    }
}
