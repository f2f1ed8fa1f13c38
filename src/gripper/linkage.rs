//! Linkage fingers (the Robotiq 2F-85's): a finger of several bodies, each on a joint of its own
//! that `<mimic>`s the finger's driven joint, with the loops a URDF tree cannot state (the inner
//! knuckle pinned to the fingertip) found from the mimics' kinematics and closed with a joint in
//! the world.
//!
//! A body's pose at the finger's joint value q is its parent's pose, then its joint frame, then
//! its joint turned (or slid) to `multiplier × q + offset`. A loop is a point of one body that
//! stays on a point of another over the whole stroke: where the tree's mimics say the two
//! bodies are pinned together. It is found by least squares over the stroke and kept only where
//! the pin holds within [`PIN_TOLERANCE_M`].

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::SharedShape;

use super::{FingerMotion, FingerSpec};

/// What a linkage body hangs from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parent {
    Palm,
    /// The finger's driven body.
    Finger,
    /// Another of the finger's links (an index into `links`).
    Link(usize),
}

/// One body of a linkage finger.
#[derive(Debug, Clone)]
pub struct LinkSpec {
    pub joint: String,
    pub parent: Parent,
    /// The joint frame in the parent body's frame (the palm frame for [`Parent::Palm`]); the
    /// joint's axis is its local +x.
    pub frame: Pose,
    pub motion: FingerMotion,
    /// `q = multiplier × q_finger + offset`.
    pub multiplier: f32,
    pub offset: f32,
    pub limits: [f32; 2],
    pub shapes: Vec<(Pose, SharedShape)>,
    pub mass_kg: f32,
}

/// A joint in the world that closes a loop: `a`'s point `anchor_a` (in `a`'s frame) pinned to
/// `b`'s `anchor_b`. Bodies are numbered as [`body_poses`] numbers them.
#[derive(Debug, Clone, Copy)]
pub struct LoopClosure {
    pub a: usize,
    pub b: usize,
    pub anchor_a: Vector,
    pub anchor_b: Vector,
}

/// How far a loop's pin may drift over the stroke, as the tree's kinematics move it.
pub const PIN_TOLERANCE_M: f32 = 3e-4;

fn motion_pose(motion: FingerMotion, q: f32) -> Pose {
    match motion {
        FingerMotion::Prismatic => Pose::from_translation(Vector::X * q),
        FingerMotion::Revolute => Pose::from_rotation(Rotation::from_rotation_x(q)),
    }
}

/// Every body of the finger in the palm frame at finger joint value `q`: the driven body first,
/// then its links in order.
pub fn body_poses(f: &FingerSpec, q: f32) -> Vec<Pose> {
    let mut poses = vec![f.body_pose(q)];
    for l in &f.links {
        let parent = match l.parent {
            Parent::Palm => Pose::IDENTITY,
            Parent::Finger => poses[0],
            Parent::Link(i) => poses[i + 1],
        };
        let ql = l.multiplier * q + l.offset;
        poses.push(parent * l.frame * motion_pose(l.motion, ql));
    }
    poses
}

/// Every body's shapes, numbered as [`body_poses`] numbers the bodies.
pub fn body_shapes(f: &FingerSpec) -> Vec<&[(Pose, SharedShape)]> {
    std::iter::once(f.shapes.as_slice())
        .chain(f.links.iter().map(|l| l.shapes.as_slice()))
        .collect()
}

/// The body that carries the finger's pads: the one the most joints away from the palm (a
/// fingertip), the driven body for a one-body finger. Numbered as [`body_poses`] numbers them.
pub fn pad_body(f: &FingerSpec) -> usize {
    let depth = |mut i: usize| {
        let mut d = 1;
        while i > 0 {
            d += 1;
            i = match f.links[i - 1].parent {
                Parent::Palm => return d - 1,
                Parent::Finger => 0,
                Parent::Link(k) => k + 1,
            };
        }
        d
    };
    (0..=f.links.len())
        .max_by_key(|&i| (depth(i), i))
        .unwrap_or(0)
}

/// The pad body's pose in the palm frame at finger joint value `q`, and its shapes.
pub fn pad_at(f: &FingerSpec, q: f32) -> (Pose, &[(Pose, SharedShape)]) {
    let i = pad_body(f);
    let shapes = if i == 0 {
        f.pad_shapes.as_slice()
    } else {
        body_shapes(f)[i]
    };
    (body_poses(f, q)[i], shapes)
}

/// Whether body `a` hangs directly from body `b` (or the other way).
fn jointed(f: &FingerSpec, a: usize, b: usize) -> bool {
    let parent = |i: usize| match i {
        0 => None,
        i => match f.links[i - 1].parent {
            Parent::Palm => None,
            Parent::Finger => Some(0),
            Parent::Link(k) => Some(k + 1),
        },
    };
    parent(a) == Some(b) || parent(b) == Some(a)
}

/// Solves `A x = b` (6 unknowns) by the normal equations; none if singular.
fn least_squares(rows: &[([f32; 6], f32)]) -> Option<[f32; 6]> {
    let mut m = [[0.0f64; 7]; 6];
    for (a, b) in rows {
        for i in 0..6 {
            for j in 0..6 {
                m[i][j] += a[i] as f64 * a[j] as f64;
            }
            m[i][6] += a[i] as f64 * *b as f64;
        }
    }
    // Gauss–Jordan with partial pivoting.
    for c in 0..6 {
        let p = (c..6).max_by(|&x, &y| m[x][c].abs().total_cmp(&m[y][c].abs()))?;
        if m[p][c].abs() < 1e-12 {
            return None;
        }
        m.swap(c, p);
        let pivot = m[c];
        for (r, row) in m.iter_mut().enumerate() {
            if r != c {
                let k = row[c] / pivot[c];
                for (x, p) in row.iter_mut().zip(pivot).skip(c) {
                    *x -= k * p;
                }
            }
        }
    }
    Some(std::array::from_fn(|i| (m[i][6] / m[i][i]) as f32))
}

/// The loops the finger's kinematics imply: for each pair of its bodies not jointed to each
/// other, the pin that stays put in both over the stroke, if there is one near both bodies.
/// `across` is the hinges' common axis in the palm frame (the pin's position along it is not
/// fixed by planar kinematics: it is put at the middle of the two bodies' overlap).
pub fn find_loops(f: &FingerSpec, across: Vector) -> Vec<LoopClosure> {
    let samples: Vec<f32> = (0..=8)
        .map(|k| f.open_q + (f.closed_q - f.open_q) * k as f32 / 8.0)
        .collect();
    let poses: Vec<Vec<Pose>> = samples.iter().map(|&q| body_poses(f, q)).collect();
    let shapes = body_shapes(f);
    let n = shapes.len();
    let mut out = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            if jointed(f, a, b) || shapes[a].is_empty() || shapes[b].is_empty() {
                continue;
            }
            // Pa(q) · pa = Pb(q) · pb for every q: R_a pa − R_b pb = t_b − t_a, three rows a
            // sample, and one more fixing the pin's place along the hinges' axis.
            let mut rows = Vec::new();
            for p in &poses {
                let (ra, rb) = (p[a].rotation, p[b].rotation);
                let cols_a = [ra * Vector::X, ra * Vector::Y, ra * Vector::Z];
                let cols_b = [rb * Vector::X, rb * Vector::Y, rb * Vector::Z];
                let rhs = p[b].translation - p[a].translation;
                for k in 0..3 {
                    let row = [
                        cols_a[0][k],
                        cols_a[1][k],
                        cols_a[2][k],
                        -cols_b[0][k],
                        -cols_b[1][k],
                        -cols_b[2][k],
                    ];
                    rows.push((row, rhs[k]));
                }
            }
            let mid = centre(shapes[a], poses[0][a]).lerp(centre(shapes[b], poses[0][b]), 0.5);
            let la = poses[0][a].rotation.inverse() * across;
            let lb = poses[0][b].rotation.inverse() * across;
            let wa = (poses[0][a].inverse() * mid).dot(la);
            let wb = (poses[0][b].inverse() * mid).dot(lb);
            rows.push(([la.x, la.y, la.z, 0.0, 0.0, 0.0], wa));
            rows.push(([0.0, 0.0, 0.0, lb.x, lb.y, lb.z], wb));
            let Some(x) = least_squares(&rows) else {
                continue;
            };
            let (pa, pb) = (Vector::new(x[0], x[1], x[2]), Vector::new(x[3], x[4], x[5]));
            let drift = poses
                .iter()
                .map(|p| (p[a] * pa - p[b] * pb).length())
                .fold(0.0, f32::max);
            let near = |i: usize, point: Vector| {
                shapes[i].iter().any(|(sp, s)| {
                    let aabb = s.compute_aabb(&(poses[0][i] * *sp));
                    let outside = (aabb.mins - point).max(point - aabb.maxs).max(Vector::ZERO);
                    outside.length() < 0.01
                })
            };
            let world = poses[0][a] * pa;
            if drift <= PIN_TOLERANCE_M && near(a, world) && near(b, world) {
                out.push(LoopClosure {
                    a,
                    b,
                    anchor_a: pa,
                    anchor_b: pb,
                });
            }
        }
    }
    out
}

fn centre(shapes: &[(Pose, SharedShape)], body: Pose) -> Vector {
    let mut sum = Vector::ZERO;
    for (p, s) in shapes {
        let aabb = s.compute_aabb(&(body * *p));
        sum += (aabb.mins + aabb.maxs) / 2.0;
    }
    sum / shapes.len().max(1) as f32
}
