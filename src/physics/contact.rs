//! Contact generation for the worlds graspsim builds: parry's, with one limitation mended.
//!
//! parry 0.31 gives a convex polyhedron's support face as at most four vertices, and takes the
//! face's *first* four (its own TODO: "select four vertices that maximize the area"). A face with
//! more — the cap of a 32-sided cylinder, a prism's end, coplanar facets of a hull — then touches
//! through a quarter of its rim: measured on a standing cylinder, four of the five table contacts
//! sat on one 30° arc, and the cylinder rocked and walked 53 mm in 2 s where PyBullet keeps it
//! still. The same faces under a finger pad put the grip on one corner. [`ContactDispatcher`]
//! hands parry's own manifold code the four vertices that span the largest area instead, and,
//! against a box, a face parry merged that is not flat as the hull's own triangle facing the box
//! ([`super::hull_faces`]: a blob rocked for ever on the one vertex such a face hid).

use rapier3d::geometry::{ContactData, ContactManifoldData};
use rapier3d::math::{Pose, Real, Vector};
use rapier3d::parry::query::details::{
    contact_manifold_pfm_pfm, contact_manifolds_composite_shape_composite_shape,
    contact_manifolds_composite_shape_shape, NormalConstraints,
};
use rapier3d::parry::query::{
    ClosestPoints, Contact, ContactManifold, ContactManifoldsWorkspace, DefaultQueryDispatcher,
    NonlinearRigidMotion, PersistentQueryDispatcher, QueryDispatcher, ShapeCastHit,
    ShapeCastOptions, ShapeDistance, ShapeIntersection, TrackedContact, Unsupported,
};
use rapier3d::parry::shape::{
    ConvexPolyhedron, PackedFeatureId, PolygonalFeature, PolygonalFeatureMap, Shape, ShapeType,
    SupportMap,
};

/// A convex polyhedron whose support faces keep their widest four vertices.
struct WideFaces<'a> {
    poly: &'a ConvexPolyhedron,
    /// Whether an uneven face touches by the hull's own triangle ([`super::hull_faces`]): against
    /// a box, where the face meets a plane.
    own_triangles: bool,
}

impl SupportMap for WideFaces<'_> {
    fn local_support_point(&self, dir: Vector) -> Vector {
        self.poly.local_support_point(dir)
    }
}

impl PolygonalFeatureMap for WideFaces<'_> {
    fn local_support_feature(&self, dir: Vector, out: &mut PolygonalFeature) {
        let p = self.poly;
        let faces = p.faces();
        let (best, _) = faces
            .iter()
            .enumerate()
            .map(|(i, f)| (i, f.normal.dot(dir)))
            .fold((0, Real::MIN), |a, b| if b.1 > a.1 { b } else { a });
        // An uneven face touches by the hull's own triangle that faces `dir`.
        if self.own_triangles && super::hull_faces::is_uneven(p, best) {
            if let Some(u) = super::hull_faces::uneven_faces(p) {
                let t = u.facing(dir);
                let (ids, _) = u.triangles[t];
                // Ids past parry's own, so that contacts keep their identity from step to step.
                let (ne, nf) = (p.edges().len() as u32, faces.len() as u32);
                for (k, &v) in ids.iter().enumerate() {
                    out.vertices[k] = p.points()[v as usize];
                    out.vids[k] = PackedFeatureId::vertex(v);
                    out.eids[k] = PackedFeatureId::edge(ne + 3 * t as u32 + k as u32);
                }
                out.fid = PackedFeatureId::face(nf + t as u32);
                out.num_vertices = 3;
                return;
            }
        }
        let face = &faces[best];
        let first = face.first_vertex_or_edge as usize;
        let n = face.num_vertices_or_edges as usize;
        let vids = &p.vertices_adj_to_face()[first..first + n];
        let eids = &p.edges_adj_to_face()[first..first + n];
        let points = p.points();
        let picked = widest_quad(n, |i| points[vids[i] as usize], face.normal);
        for (k, &i) in picked.iter().enumerate() {
            out.vertices[k] = points[vids[i] as usize];
            out.vids[k] = PackedFeatureId::vertex(vids[i]);
            // The polygon's edges are chords of the face; the edge leaving each picked vertex
            // names it, so contacts keep their identity from step to step.
            out.eids[k] = PackedFeatureId::edge(eids[i]);
        }
        out.fid = PackedFeatureId::face(best as u32);
        out.num_vertices = picked.len();
    }

    fn is_convex_polyhedron(&self) -> bool {
        true
    }
}

/// Indices (in face order) of up to four of a convex face's `n` vertices spanning the largest
/// area: every choice for small faces, evenly spaced ones at the best offset for larger.
fn widest_quad(n: usize, vertex: impl Fn(usize) -> Vector, normal: Vector) -> Vec<usize> {
    if n <= 4 {
        return (0..n).collect();
    }
    let area = |q: [usize; 4]| {
        let [a, b, c, d] = q.map(&vertex);
        // A convex quadrilateral in order: half the cross product of its diagonals.
        0.5 * (c - a).cross(d - b).dot(normal).abs()
    };
    let mut best = ([0, 1, 2, 3], Real::MIN);
    if n <= 12 {
        for a in 0..n {
            for b in a + 1..n {
                for c in b + 1..n {
                    for d in c + 1..n {
                        let s = area([a, b, c, d]);
                        if s > best.1 {
                            best = ([a, b, c, d], s);
                        }
                    }
                }
            }
        }
    } else {
        for offset in 0..n.div_ceil(4) {
            let q = [0, 1, 2, 3].map(|k| (offset + k * n / 4) % n);
            let mut q = q;
            q.sort_unstable();
            let s = area(q);
            if s > best.1 {
                best = (q, s);
            }
        }
    }
    best.0.to_vec()
}

/// parry's dispatcher, with [`WideFaces`] for polyhedra and exact polyhedron–box and hull–hull
/// depths.
#[derive(Debug, Clone, Copy)]
pub struct ContactDispatcher {
    /// Polyhedron–box and hull–hull manifolds that claim a penetration deeper than this are
    /// checked against the separating axes (`[physics] exact_contact_check_m`).
    pub exact_check_m: Real,
}

/// The feature map a shape is given to parry's manifold code with: [`WideFaces`] for polyhedra,
/// parry's own for cuboids (their faces have four vertices already). A value, not a box: this
/// runs for every convex pair at every step.
enum FeatureMap<'a> {
    Wide(WideFaces<'a>),
    Parry(&'a dyn PolygonalFeatureMap),
}

fn polygonal<'a>(shape: &'a dyn Shape, other: &dyn Shape) -> Option<(FeatureMap<'a>, Real)> {
    if let Some(poly) = shape.as_convex_polyhedron() {
        let own_triangles = other.shape_type() == ShapeType::Cuboid;
        return Some((
            FeatureMap::Wide(WideFaces {
                poly,
                own_triangles,
            }),
            0.0,
        ));
    }
    match shape.shape_type() {
        ShapeType::Cuboid => shape
            .as_polygonal_feature_map()
            .map(|(m, r)| (FeatureMap::Parry(m), r)),
        _ => None,
    }
}

/// Whether [`polygonal`] takes the shape, without building its feature map.
fn is_polygonal(shape: &dyn Shape) -> bool {
    shape.as_convex_polyhedron().is_some() || shape.shape_type() == ShapeType::Cuboid
}

impl SupportMap for FeatureMap<'_> {
    fn local_support_point(&self, dir: Vector) -> Vector {
        match self {
            FeatureMap::Wide(w) => w.local_support_point(dir),
            FeatureMap::Parry(m) => m.local_support_point(dir),
        }
    }
}

impl PolygonalFeatureMap for FeatureMap<'_> {
    fn local_support_feature(&self, dir: Vector, out: &mut PolygonalFeature) {
        match self {
            FeatureMap::Wide(w) => w.local_support_feature(dir, out),
            FeatureMap::Parry(m) => m.local_support_feature(dir, out),
        }
    }

    fn is_convex_polyhedron(&self) -> bool {
        match self {
            FeatureMap::Wide(w) => w.is_convex_polyhedron(),
            FeatureMap::Parry(m) => m.is_convex_polyhedron(),
        }
    }
}

impl QueryDispatcher for ContactDispatcher {
    fn intersection_test(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeIntersection, Unsupported> {
        DefaultQueryDispatcher.intersection_test(pos12, g1, g2)
    }

    fn distance(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
    ) -> Result<ShapeDistance, Unsupported> {
        DefaultQueryDispatcher.distance(pos12, g1, g2)
    }

    fn contact(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
    ) -> Result<Option<Contact>, Unsupported> {
        DefaultQueryDispatcher.contact(pos12, g1, g2, prediction)
    }

    fn closest_points(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        max_dist: Real,
    ) -> Result<ClosestPoints, Unsupported> {
        DefaultQueryDispatcher.closest_points(pos12, g1, g2, max_dist)
    }

    fn cast_shapes(
        &self,
        pos12: &Pose,
        local_vel12: Vector,
        g1: &dyn Shape,
        g2: &dyn Shape,
        options: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes(pos12, local_vel12, g1, g2, options)
    }

    fn cast_shapes_nonlinear(
        &self,
        motion1: &NonlinearRigidMotion,
        g1: &dyn Shape,
        motion2: &NonlinearRigidMotion,
        g2: &dyn Shape,
        start_time: Real,
        end_time: Real,
        stop_at_penetration: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes_nonlinear(
            motion1,
            g1,
            motion2,
            g2,
            start_time,
            end_time,
            stop_at_penetration,
        )
    }
}

impl PersistentQueryDispatcher<ContactManifoldData, ContactData> for ContactDispatcher {
    fn contact_manifolds(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
        manifolds: &mut Vec<ContactManifold<ContactManifoldData, ContactData>>,
        workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        // Compounds are taken apart here so that their parts come back to this dispatcher.
        match (g1.as_composite_shape(), g2.as_composite_shape()) {
            (Some(c1), Some(c2)) => {
                contact_manifolds_composite_shape_composite_shape(
                    self, pos12, c1, c2, prediction, manifolds, workspace,
                );
                Ok(())
            }
            (Some(c1), None) if is_plain(g2) => {
                contact_manifolds_composite_shape_shape(
                    self, pos12, c1, g2, prediction, manifolds, workspace, false,
                );
                Ok(())
            }
            (None, Some(c2)) if is_plain(g1) => {
                contact_manifolds_composite_shape_shape(
                    self,
                    &pos12.inverse(),
                    c2,
                    g1,
                    prediction,
                    manifolds,
                    workspace,
                    true,
                );
                Ok(())
            }
            (None, None) if is_polygonal(g1) && is_polygonal(g2) => {
                if manifolds.is_empty() {
                    manifolds.push(ContactManifold::new());
                }
                self.contact_manifold_convex_convex(
                    pos12,
                    g1,
                    g2,
                    None,
                    None,
                    prediction,
                    &mut manifolds[0],
                )
            }
            _ => DefaultQueryDispatcher
                .contact_manifolds(pos12, g1, g2, prediction, manifolds, workspace),
        }
    }

    fn contact_manifold_convex_convex(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        normal_constraints1: Option<&dyn NormalConstraints>,
        normal_constraints2: Option<&dyn NormalConstraints>,
        prediction: Real,
        manifold: &mut ContactManifold<ContactManifoldData, ContactData>,
    ) -> Result<(), Unsupported> {
        let both_boxes =
            g1.shape_type() == ShapeType::Cuboid && g2.shape_type() == ShapeType::Cuboid;
        let before = (!manifold.points.is_empty()).then_some(manifold.local_n1);
        match (polygonal(g1, g2), polygonal(g2, g1)) {
            (Some((m1, r1)), Some((m2, r2))) if !both_boxes => contact_manifold_pfm_pfm(
                pos12,
                &m1,
                r1,
                normal_constraints1,
                &m2,
                r2,
                normal_constraints2,
                prediction,
                manifold,
            ),
            _ => DefaultQueryDispatcher.contact_manifold_convex_convex(
                pos12,
                g1,
                g2,
                normal_constraints1,
                normal_constraints2,
                prediction,
                manifold,
            )?,
        }
        // A touching pair whose contact normal swings far in one step, or whose contact vanishes,
        // is checked too: parry's warm-started search can land on a wrong axis that claims the
        // shapes apart (measured: a finger gripping a polyhedron's 0.4 mm-deep sloped face got a
        // normal mirrored about the face, 2.3 mm apart, and the object was thrown out of the grip).
        let jumped = before.is_some_and(|n| {
            manifold.points.is_empty() || n.dot(manifold.local_n1) < NORMAL_JUMP_COS
        });
        let check = ExactCheck {
            deeper_than: self.exact_check_m,
            jumped,
            fresh: before.is_none(),
        };
        if !exact_convex(pos12, g1, g2, prediction, check, manifold) {
            check_penetration(pos12, g1, g2, prediction, manifold);
        }
        Ok(())
    }
}

/// A first contact claiming a gap below this is checked (the trial's touch threshold,
/// `trial::TOUCH_GAP_M`).
const FRESH_TOUCH_M: Real = 0.0005;

/// How much deeper than the separating axes allow a manifold may claim to be before it is rebuilt.
const DEPTH_TOLERANCE_M: Real = 0.0002;

/// cos 30°: a contact normal turning further than this in one step is checked.
const NORMAL_JUMP_COS: Real = 0.866;

/// The pairs whose separation [`exact_convex`] computes exactly.
enum Exact<'a> {
    /// A polyhedron and a box's half extents; true when the box is the first shape.
    PolyhedronBox(&'a ConvexPolyhedron, Vector, bool),
    /// Two polyhedra.
    Hulls(&'a ConvexPolyhedron, &'a ConvexPolyhedron),
}

/// Which manifolds [`exact_convex`] checks.
#[derive(Debug, Clone, Copy)]
struct ExactCheck {
    /// Those claiming a penetration deeper than this.
    deeper_than: Real,
    /// This one whatever it claims (its normal jumped, or its contact vanished).
    jumped: bool,
    /// A manifold that had no point the step before: checked if it claims to touch. parry's
    /// polygonal search starts from the manifold's last normal even when the manifold was
    /// emptied, and from a wrong one it can claim a touch between shapes 3 mm apart (measured:
    /// a finger coming down beside a scanned blob's VHACD part, pushed 4–8 N off it, the
    /// approach check's 1 N fired; PyBullet and MuJoCo held those grasps). Checking first
    /// touches keeps the check off resting and gripping contacts, which persist.
    fresh: bool,
}

/// A polyhedron against a box or another polyhedron: a manifold that claims penetration is
/// checked against the exact separation ([`sat`](super::sat)) and, where parry's depth is off,
/// rebuilt from the two shapes' support features along the separating axis. False when the pair
/// is neither (then [`check_penetration`] takes it).
fn exact_convex(
    pos12: &Pose,
    g1: &dyn Shape,
    g2: &dyn Shape,
    prediction: Real,
    check: ExactCheck,
    manifold: &mut ContactManifold<ContactManifoldData, ContactData>,
) -> bool {
    let deepest = manifold
        .points
        .iter()
        .map(|p| p.dist)
        .fold(Real::MAX, Real::min);
    let pair = match (
        g1.as_convex_polyhedron(),
        g1.as_cuboid(),
        g2.as_convex_polyhedron(),
        g2.as_cuboid(),
    ) {
        (Some(p), _, _, Some(b)) => Exact::PolyhedronBox(p, b.half_extents, false),
        (_, Some(b), Some(p), _) => Exact::PolyhedronBox(p, b.half_extents, true),
        (Some(p1), _, Some(p2), _) => Exact::Hulls(p1, p2),
        _ => return false,
    };
    // Resting and gripping contacts sit within a fraction of a millimetre; checking only deeper
    // claims keeps the cost of the check off every resting contact (measured: a check of every
    // penetrating manifold cost a fifth of the trial rate for +1.5 points of agreement).
    // parry's distance query is no better judge for these pairs (it said 0 where the shapes
    // were 0.5 mm apart), so shallower claims stand, but for a first touch (`ExactCheck::fresh`).
    let first_touch = check.fresh && deepest < FRESH_TOUCH_M;
    if deepest >= -check.deeper_than && !check.jumped && !first_touch {
        return true;
    }
    let (separation, n1) = match pair {
        Exact::PolyhedronBox(poly, half, true) => {
            let s = super::sat::polyhedron_cuboid(poly, half, &pos12.inverse());
            (s.gap, -(pos12.rotation * s.axis))
        }
        Exact::PolyhedronBox(poly, half, false) => {
            let s = super::sat::polyhedron_cuboid(poly, half, pos12);
            (s.gap, s.axis)
        }
        Exact::Hulls(p1, p2) => {
            let s = super::sat::polyhedron_polyhedron(p1, p2, pos12);
            (s.gap, s.axis)
        }
    };
    let too_shallow = check.jumped && deepest.min(prediction) > separation + DEPTH_TOLERANCE_M;
    if deepest >= separation - DEPTH_TOLERANCE_M && !too_shallow {
        return true;
    }
    manifold.points.clear();
    if separation > prediction {
        return true;
    }
    let (Some((m1, _)), Some((m2, _))) = (polygonal(g1, g2), polygonal(g2, g1)) else {
        return true;
    };
    let n2 = pos12.rotation.inverse() * -n1;
    let mut f1 = PolygonalFeature::default();
    let mut f2 = PolygonalFeature::default();
    m1.local_support_feature(n1, &mut f1);
    m2.local_support_feature(n2, &mut f2);
    PolygonalFeature::contacts(pos12, &pos12.inverse(), n1, n2, &f1, &f2, manifold, false);
    if manifold.points.is_empty() {
        let p1 = m1.local_support_point(n1);
        let p2 = m2.local_support_point(n2);
        manifold.points.push(TrackedContact::new(
            p1,
            p2,
            PackedFeatureId::UNKNOWN,
            PackedFeatureId::UNKNOWN,
            separation,
        ));
    }
    manifold.local_n1 = n1;
    manifold.local_n2 = n2;
    true
}

/// Shapes at least this far apart by parry's distance query are apart, whatever the manifold says.
const APART_M: Real = 0.0002;

/// parry's polygonal-feature manifold can report a deep penetration between shapes that are apart:
/// measured, a finger 9.3 mm from a 32-sided cylinder's rim got a contact 4.3 mm deep along a
/// diagonal normal, and the solver pushed the cylinder away — an approach collision with nothing
/// touching. parry's intersection test and single contact agree with the manifold there; only
/// its distance query (9.3 mm, as the geometry says) is right; shallower false claims are as
/// common (checking only those deeper than 1 mm cost 3 points of agreement). So a manifold that
/// claims penetration is checked against the distance; if the shapes are apart, it is replaced by the
/// one contact between their closest points (or none beyond `prediction`).
fn check_penetration(
    pos12: &Pose,
    g1: &dyn Shape,
    g2: &dyn Shape,
    prediction: Real,
    manifold: &mut ContactManifold<ContactManifoldData, ContactData>,
) {
    if !manifold.points.iter().any(|p| p.dist < 0.0) {
        return;
    }
    let Ok(d) = DefaultQueryDispatcher.distance(pos12, g1, g2) else {
        return;
    };
    // Resting contacts hover about zero: replacing their manifold by one point whenever the
    // distance came out a hair positive made a flat polyhedron rock for ever.
    if d.distance <= APART_M {
        return;
    }
    manifold.points.clear();
    if d.distance > prediction {
        return;
    }
    if let Ok(ClosestPoints::WithinMargin(p1, p2_in_2)) =
        DefaultQueryDispatcher.closest_points(pos12, g1, g2, prediction)
    {
        let p2 = pos12.transform_point(p2_in_2);
        let n1 = (p2 - p1).normalize_or_zero();
        if n1 == Vector::ZERO {
            return;
        }
        manifold.local_n1 = n1;
        manifold.local_n2 = pos12.rotation.inverse() * -n1;
        manifold.points.push(TrackedContact::new(
            p1,
            p2_in_2,
            PackedFeatureId::UNKNOWN,
            PackedFeatureId::UNKNOWN,
            d.distance,
        ));
    }
}

/// Not a triangle mesh, height field or voxel set (parry's own dispatcher takes those).
fn is_plain(shape: &dyn Shape) -> bool {
    !matches!(
        shape.shape_type(),
        ShapeType::TriMesh | ShapeType::HeightField | ShapeType::Voxels
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    type Manifold = ContactManifold<ContactManifoldData, ContactData>;

    /// The deepest point a manifold claims (metres; negative inside).
    fn deepest(m: &Manifold) -> Real {
        m.points.iter().map(|p| p.dist).fold(Real::MAX, Real::min)
    }

    /// The manifold graspsim's dispatcher makes of a hull and a finger pad, with the checks at
    /// their default depth and 2 mm of prediction.
    fn with_our_checks(pos12: &Pose, hull: &dyn Shape, pad: &dyn Shape, m: &mut Manifold) {
        ContactDispatcher {
            exact_check_m: 0.0005,
        }
        .contact_manifold_convex_convex(pos12, hull, pad, None, None, 0.002, m)
        .unwrap();
    }

    const DEEP_CLAIMS: ExactCheck = ExactCheck {
        deeper_than: 0.0005,
        jumped: false,
        fresh: false,
    };

    #[test]
    fn a_polygon_cap_touches_through_its_widest_quad() {
        // A regular 32-gon: parry's first four vertices span 0.8 % of it, the widest four 64 %.
        let n = 32;
        let v = |i: usize| {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            Vector::new(a.cos(), a.sin(), 0.0)
        };
        let q = widest_quad(n, v, Vector::Z);
        let [a, b, c, d] = [q[0], q[1], q[2], q[3]].map(v);
        let area = 0.5 * (c - a).cross(d - b).z.abs();
        assert!((area - 2.0).abs() < 1e-3, "area {area} of {q:?}");
        // A pentagon: the best four of five by brute force.
        let p = widest_quad(5, |i| v(i * 32 / 5), Vector::Z);
        assert_eq!(p.len(), 4);
        assert_eq!(widest_quad(3, v, Vector::Z), vec![0, 1, 2]);
    }

    /// A manifold of one point claiming `dist` (parry's false claim, planted).
    fn false_claim(dist: Real) -> Manifold {
        let mut m = ContactManifold::new();
        m.points.push(TrackedContact::new(
            Vector::ZERO,
            Vector::ZERO,
            PackedFeatureId::UNKNOWN,
            PackedFeatureId::UNKNOWN,
            dist,
        ));
        m
    }

    /// A VHACD part of scenes/objects/bottle.obj and where a finger pad stood against it in a
    /// cross-check trial (the pad's pose in the part's frame).
    fn bottle_part_and_pad_pose() -> (ConvexPolyhedron, Pose) {
        let points: Vec<Vector> = [
            [0.02189, -0.01746, 0.004],
            [0.021777777, -0.017572222, 0.004],
            [0.027379347, 0.0055238097, 0.075],
            [0.027379347, 0.0055238097, 0.004],
            [0.021777777, -0.017370079, 0.00371225],
            [0.021777777, -0.017572222, 0.075],
            [0.021777777, -0.017370366, 0.07553781],
            [0.024205457, 0.0055238097, 0.08690208],
            [0.025379883, 0.0055238097, 0.0],
            [0.026, 0.0, 0.0],
            [0.028, 0.0, 0.004],
            [0.02430248, -0.008698412, 0.08260262],
            [0.021777777, 0.0055238097, 0.09184916],
            [0.021777777, 0.004969801, 0.09207977],
            [0.023335466, 0.0055238097, 0.09],
            [0.02523, -0.01215, 0.075],
            [0.02189, -0.01746, 0.075],
            [0.02523, -0.01215, 0.004],
            [0.021777777, 0.0055238097, 0.0],
            [0.0234, 0.00534, 0.09],
            [0.028, 0.0, 0.075],
            [0.021777777, 0.0, 0.09277778],
            [0.021777777, -0.004969801, 0.09207977],
            [0.024, 0.0, 0.09],
            [0.0234, -0.00534, 0.09],
            [0.0273, -0.00623, 0.075],
            [0.021777777, -0.009960601, 0.09],
            [0.021777777, -0.010486048, 0.08934442],
            [0.02535, -0.00579, 0.0],
            [0.0273, -0.00623, 0.004],
            [0.02343, -0.01128, 0.0],
            [0.021777777, -0.013907567, 0.0],
            [0.021777777, -0.015010413, 0.0011818585],
        ]
        .iter()
        .map(|p: &[f32; 3]| Vector::new(p[0], p[1], p[2]))
        .collect();
        let hull = ConvexPolyhedron::from_convex_hull(&points).unwrap();
        let pos12 = Pose::from_parts(
            Vector::new(0.02967401, 0.0040597515, 0.11306341),
            rapier3d::math::Rotation::from_xyzw(
                -1.0495041e-5,
                -6.7533797e-6,
                0.06787001,
                0.99769413,
            ),
        );
        (hull, pos12)
    }

    #[test]
    fn a_false_deep_manifold_on_a_thin_hull_is_rebuilt_from_the_separating_axes() {
        // A VHACD part of scenes/objects/bottle.obj and the parallel-jaw finger pad, as a
        // cross-check trial had them: the separating axes put them 0.5 mm apart, parry's manifold
        // 17 mm inside each other (the finger was then thrown into the bottle).
        let (hull, pos12) = bottle_part_and_pad_pose();
        let pad = rapier3d::parry::shape::Cuboid::new(Vector::new(0.005, 0.01, 0.025));
        let sat = crate::physics::sat::polyhedron_cuboid(&hull, pad.half_extents, &pos12);
        assert!((sat.gap - 0.0005).abs() < 1e-4, "{sat:?}");

        let mut ours = ContactManifold::new();
        // parry starts from the normal of the step before (the pad's face, along +x).
        ours.local_n1 = Vector::new(1.0, 0.02, 0.01).normalize();
        let mut theirs = ours.clone();
        DefaultQueryDispatcher
            .contact_manifold_convex_convex(&pos12, &hull, &pad, None, None, 0.002, &mut theirs)
            .unwrap();
        assert!(
            deepest(&theirs) < -0.003,
            "parry alone: {:?}",
            theirs.points
        );
        with_our_checks(&pos12, &hull, &pad, &mut ours);
        assert!(deepest(&ours) > -0.0002, "{:?}", ours.points);
        assert!(
            ours.points.iter().all(|p| p.dist < 0.0025),
            "{:?}",
            ours.points
        );

        // The same pair the other way round (the pad first), as rapier may hand it over, with
        // parry's false claim planted: the rebuilt manifold is the same one, seen from the pad.
        let mut flipped = false_claim(-0.017);
        assert!(exact_convex(
            &pos12.inverse(),
            &pad,
            &hull,
            0.002,
            DEEP_CLAIMS,
            &mut flipped
        ));
        assert!(deepest(&flipped) > -0.0002, "{:?}", flipped.points);
        let mut planted = ContactManifold::new();
        planted.points = flipped.points.clone();
        planted.points.iter_mut().for_each(|p| p.dist = -0.017);
        assert!(exact_convex(
            &pos12,
            &hull,
            &pad,
            0.002,
            DEEP_CLAIMS,
            &mut planted
        ));
        assert!(
            (flipped.local_n1 - planted.local_n2).length() < 1e-4,
            "{flipped:?} {planted:?}"
        );
    }

    #[test]
    fn a_false_deep_manifold_between_two_hulls_is_rebuilt_from_the_separating_axes() {
        // The same part against the same pad given as a hull (as the 2F-85's pads are): two
        // polyhedra, checked like a polyhedron and a box, and a planted 17 mm claim rebuilt at the
        // separating axes' 0.5 mm.
        let (hull, pos12) = bottle_part_and_pad_pose();
        let h = Vector::new(0.005, 0.01, 0.025);
        let pad = crate::physics::sat::box_hull(h);
        let sat = crate::physics::sat::polyhedron_polyhedron(&hull, &pad, &pos12);
        let boxed = crate::physics::sat::polyhedron_cuboid(&hull, h, &pos12);
        assert!((sat.gap - boxed.gap).abs() < 1e-5, "{sat:?} {boxed:?}");
        for (pose, first, second) in [(pos12, &hull, &pad), (pos12.inverse(), &pad, &hull)] {
            let mut planted = false_claim(-0.017);
            assert!(exact_convex(
                &pose,
                first,
                second,
                0.002,
                DEEP_CLAIMS,
                &mut planted
            ));
            assert!(deepest(&planted) > -0.0002, "{:?}", planted.points);
            assert!(
                !planted.points.is_empty(),
                "0.5 mm apart is within the prediction"
            );
        }
    }

    #[test]
    fn a_false_separation_after_a_normal_jump_is_rebuilt_from_the_separating_axes() {
        // A 4 cm octahedron pressed 0.4 mm into a finger pad's face; the manifold claims the
        // shapes 2.3 mm apart along a mirrored normal, as parry's search once did mid-grip.
        let s = 0.02;
        let points: Vec<Vector> = [
            [s, 0.0, 0.0],
            [-s, 0.0, 0.0],
            [0.0, s, 0.0],
            [0.0, -s, 0.0],
            [0.0, 0.0, s],
            [0.0, 0.0, -s],
        ]
        .iter()
        .map(|p: &[f32; 3]| Vector::new(p[0], p[1], p[2]))
        .collect();
        let hull = ConvexPolyhedron::from_convex_hull(&points).unwrap();
        let pad = rapier3d::parry::shape::Cuboid::new(Vector::new(0.005, 0.01, 0.025));
        // The pad's -x face 0.4 mm inside the octahedron's +x vertex.
        let pos12 = Pose::from_translation(Vector::new(s + 0.005 - 0.0004, 0.0, 0.0));
        let claim = || {
            let mut m = ContactManifold::<ContactManifoldData, ContactData>::new();
            m.local_n1 = Vector::new(0.87, 0.16, -0.46).normalize();
            m.local_n2 = -m.local_n1;
            m.points.push(TrackedContact::new(
                Vector::new(s, 0.0, 0.0),
                Vector::new(-0.005, 0.0, 0.0),
                PackedFeatureId::UNKNOWN,
                PackedFeatureId::UNKNOWN,
                0.0023,
            ));
            m
        };
        // Unless the normal jumped, a claim of separation stands (checking all costs too much).
        let mut kept = claim();
        assert!(exact_convex(
            &pos12,
            &hull,
            &pad,
            0.002,
            DEEP_CLAIMS,
            &mut kept
        ));
        assert_eq!(deepest(&kept), 0.0023);
        let mut rebuilt = claim();
        let jumped = ExactCheck {
            jumped: true,
            ..DEEP_CLAIMS
        };
        assert!(exact_convex(
            &pos12,
            &hull,
            &pad,
            0.002,
            jumped,
            &mut rebuilt
        ));
        assert!(
            (deepest(&rebuilt) + 0.0004).abs() < 1e-4,
            "{:?}",
            rebuilt.points
        );
        assert!(rebuilt.local_n1.x > 0.99, "{:?}", rebuilt.local_n1);
        // A contact that vanished while the shapes still touch comes back too.
        let mut vanished = claim();
        vanished.points.clear();
        assert!(exact_convex(
            &pos12,
            &hull,
            &pad,
            0.002,
            jumped,
            &mut vanished
        ));
        assert!((deepest(&vanished) + 0.0004).abs() < 1e-4);
    }

    #[test]
    fn a_false_first_touch_on_a_scanned_part_is_checked_by_the_separating_axes() {
        // A VHACD part of a cross-check scanned blob and the parallel-jaw finger pad coming down
        // beside it in a tight grasp: the separating axes put them millimetres apart, but parry's
        // first manifold claims a touch (a 4-8 N push the approach check took for a collision,
        // where PyBullet and MuJoCo felt none).
        let points: Vec<[f32; 3]> =
            serde_json::from_str(include_str!("testdata/scan_blob_part.json")).unwrap();
        let points: Vec<Vector> = points
            .iter()
            .map(|p| Vector::new(p[0], p[1], p[2]))
            .collect();
        let hull = ConvexPolyhedron::from_convex_hull(&points).unwrap();
        let pad = rapier3d::parry::shape::Cuboid::new(Vector::new(0.005, 0.01, 0.025));
        let pos12 = Pose::from_parts(
            Vector::new(-0.009153156, 0.043415703, 0.010878335),
            rapier3d::math::Rotation::from_xyzw(-0.27379838, 0.071913704, 0.7140945, 0.6402594),
        );
        let sat = crate::physics::sat::polyhedron_cuboid(&hull, pad.half_extents, &pos12);
        // The manifold holds no point (the step before, parry had claimed the two 15 mm deep, and
        // the deep-claim check had emptied it), but the search starts from the normal it kept.
        let mut ours = ContactManifold::new();
        ours.local_n1 = Vector::new(-0.08387566, 0.89128673, -0.44561517);
        let mut theirs = ours.clone();
        let (Some((m1, r1)), Some((m2, r2))) = (polygonal(&hull, &pad), polygonal(&pad, &hull))
        else {
            panic!("both are polygonal");
        };
        contact_manifold_pfm_pfm(&pos12, &m1, r1, None, &m2, r2, None, 0.002, &mut theirs);
        assert!(sat.gap > 0.001, "{sat:?}");
        assert!(
            deepest(&theirs) < FRESH_TOUCH_M,
            "parry alone: {:?}",
            theirs.points
        );
        with_our_checks(&pos12, &hull, &pad, &mut ours);
        assert!(
            ours.points.iter().all(|p| p.dist > FRESH_TOUCH_M),
            "{:?}",
            ours.points
        );
    }
}
