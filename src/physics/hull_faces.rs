//! The faces of a convex hull as they are, where parry's are not flat.
//!
//! parry merges adjacent triangles of a hull whose normals differ by less than about 1.5° into
//! one face, transitively, and gives the whole of it the first triangle's normal. On a smooth
//! blob that makes a cap of 20 rim vertices 1.2–1.4 mm out of one plane, and on a shallow cone
//! a face whose rim hovers 0.3–0.7 mm above the tip inside it. A contact built from such a
//! face (its rim clipped against the table) holds points that carry nothing while one vertex
//! carries the load, and the object rocks on that vertex for ever. [`UnevenFaces`] keeps the
//! hull's own triangles for the faces that are not flat, so that contact generation can touch
//! with the triangle that really faces the other shape.

use rapier3d::math::{Real, Vector};
use rapier3d::parry::shape::{ConvexPolyhedron, SupportMap};
use std::collections::HashMap;
use std::sync::{Arc, LazyLock, Mutex};

/// A merged face whose vertices stand further than this from its plane is uneven.
pub const FLAT_WITHIN_M: Real = 0.00002;

/// A hull's triangles, kept for the polyhedra that have an uneven face.
pub struct UnevenFaces {
    /// The hull's triangles as indices into the polyhedron's points, with outward unit normals.
    pub triangles: Vec<([u32; 3], Vector)>,
}

impl UnevenFaces {
    /// The triangle whose normal points most along `dir`.
    pub fn facing(&self, dir: Vector) -> usize {
        let mut best = (0, Real::MIN);
        for (i, (_, n)) in self.triangles.iter().enumerate() {
            let d = n.dot(dir);
            if d > best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    fn of(poly: &ConvexPolyhedron) -> Option<UnevenFaces> {
        let points = poly.points();
        let (hull_points, hull_triangles) =
            rapier3d::parry::transformation::try_convex_hull(points).ok()?;
        let index: HashMap<[u32; 3], u32> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (p.to_array().map(f32::to_bits), i as u32))
            .collect();
        let centre = points.iter().copied().sum::<Vector>() / points.len() as Real;
        let mut triangles = Vec::with_capacity(hull_triangles.len());
        for t in hull_triangles {
            let ids = t.map(|k| index.get(&hull_points[k as usize].to_array().map(f32::to_bits)));
            let [Some(&a), Some(&b), Some(&c)] = ids else {
                continue;
            };
            let [pa, pb, pc] = [a, b, c].map(|i| points[i as usize]);
            let mut n = (pb - pa).cross(pc - pa);
            if n.length() < 1e-12 {
                continue;
            }
            n = n.normalize();
            // Outward, whatever the hull's winding.
            if n.dot(pa - centre) < 0.0 {
                triangles.push(([a, c, b], -n));
            } else {
                triangles.push(([a, b, c], n));
            }
        }
        if triangles.is_empty() {
            return None;
        }
        Some(UnevenFaces { triangles })
    }
}

/// Whether parry's face `f` of `poly` is uneven: its rim off its plane, or a vertex standing
/// out in front of it (a tip parry took inside the face).
pub fn is_uneven(poly: &ConvexPolyhedron, f: usize) -> bool {
    let points = poly.points();
    let face = &poly.faces()[f];
    let first = face.first_vertex_or_edge as usize;
    let rim = &poly.vertices_adj_to_face()[first..first + face.num_vertices_or_edges as usize];
    let height = |v: Vector| face.normal.dot(v);
    let (lo, hi) = rim.iter().fold((Real::MAX, Real::MIN), |(lo, hi), &v| {
        let h = height(points[v as usize]);
        (lo.min(h), hi.max(h))
    });
    hi - lo > FLAT_WITHIN_M || height(poly.local_support_point(face.normal)) - hi > FLAT_WITHIN_M
}

struct Known {
    probe: [Vector; 2],
    faces: Option<Arc<UnevenFaces>>,
}

/// Polyhedra with an uneven face seen so far, by the address and length of their points.
/// Built once per shape (worlds cloned for trials share their shapes).
static KNOWN: LazyLock<Mutex<HashMap<(usize, usize), Known>>> =
    LazyLock::new(|| Mutex::new(HashMap::new()));

/// Entries kept before the table is emptied (shapes of finished worlds are never asked again).
const KNOWN_LIMIT: usize = 20_000;

/// The hull's own triangles for `poly`, one of whose faces [`is_uneven`].
pub fn uneven_faces(poly: &ConvexPolyhedron) -> Option<Arc<UnevenFaces>> {
    let points = poly.points();
    let key = (points.as_ptr() as usize, points.len());
    let probe = [points[0], points[points.len() - 1]];
    let mut known = KNOWN.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(k) = known.get(&key) {
        // Another shape may have taken a dropped one's memory.
        if k.probe == probe {
            return k.faces.clone();
        }
    }
    if known.len() >= KNOWN_LIMIT {
        known.clear();
    }
    let faces = UnevenFaces::of(poly).map(Arc::new);
    known.insert(
        key,
        Known {
            probe,
            faces: faces.clone(),
        },
    );
    faces
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shallow_cone_is_one_uneven_face_and_its_tip_faces_down() {
        // A 20 mm rim at z = 0 over a tip 0.6 mm below it, off the middle, and a flat top.
        let mut pts = vec![Vector::new(0.004, -0.003, -0.0006)];
        for i in 0..24 {
            let a = i as f32 / 24.0 * std::f32::consts::TAU;
            for z in [0.0, 0.01] {
                pts.push(Vector::new(0.02 * a.cos(), 0.02 * a.sin(), z));
            }
        }
        let poly = ConvexPolyhedron::from_convex_hull(&pts).unwrap();
        let bottom = (0..poly.faces().len())
            .max_by(|&a, &b| {
                let d = |f: usize| -poly.faces()[f].normal.z;
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        assert!(is_uneven(&poly, bottom), "parry's cone face counted flat");
        let u = uneven_faces(&poly).expect("triangles kept");
        let (ids, n) = u.triangles[u.facing(-Vector::Z)];
        let tip = poly.points().iter().position(|p| p.z < -0.0005).unwrap() as u32;
        assert!(ids.contains(&tip), "{ids:?} misses the tip {tip}");
        assert!(n.z < -0.99, "{n:?}");
        // The flat top is flat.
        let top = (0..poly.faces().len())
            .max_by(|&a, &b| {
                poly.faces()[a]
                    .normal
                    .z
                    .total_cmp(&poly.faces()[b].normal.z)
            })
            .unwrap();
        assert!(!is_uneven(&poly, top));
    }

    #[test]
    fn a_box_has_no_uneven_face() {
        let pts: Vec<Vector> = (0..8)
            .map(|i| {
                Vector::new(
                    [-1.0, 1.0][i & 1],
                    [-1.0, 1.0][(i >> 1) & 1],
                    [-1.0, 1.0][i >> 2],
                ) * 0.02
            })
            .collect();
        let poly = ConvexPolyhedron::from_convex_hull(&pts).unwrap();
        assert_eq!(poly.faces().len(), 6);
        assert!((0..6).all(|f| !is_uneven(&poly, f)));
    }
}
