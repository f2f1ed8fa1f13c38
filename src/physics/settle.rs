//! Settling a scene under gravity: stepping until every object is still, tipping objects off
//! points and edges they balance on, and, for a scene that will not rest with rapier's contact
//! clustering, settling it once more without.

use rapier3d::math::{Pose, Real, Vector};
use serde::{Deserialize, Serialize};

use super::world::World;
use crate::scene::spec::PhysicsSpec;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SettleReport {
    /// True when every object came to rest before the time limit.
    pub at_rest: bool,
    pub time_s: f32,
    /// Names of objects that left the table top.
    pub fell_off: Vec<String>,
    /// Names of objects whose state became non-finite.
    pub unstable: Vec<String>,
    /// Names of objects still moving when the time limit ran out.
    pub moving: Vec<String>,
    /// True when objects had to be damped to come to rest.
    #[serde(default)]
    pub assisted: bool,
    /// Names of objects that came to a standstill on a point or an edge (a balance no real object
    /// keeps) and, tipped off it, settled somewhere else.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tipped: Vec<String>,
    /// True when the scene was still moving at the limit with rapier's contact clustering and
    /// settled again (and runs its trials) without it ([`World::settle`]).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub unclustered: bool,
}

/// Contact points this close count as touching for the balance check (as a trial's touch).
const SUPPORT_GAP_M: Real = 0.0005;
/// Touching contacts within this of one line count as a point or an edge to balance on.
pub const BALANCE_LINE_M: Real = 0.0005;
/// How far [`World::settle`] tips an object off a point or an edge it balances on.
pub const BALANCE_TILT_DEG: Real = 3.0;
/// An object tipped off a point that settles back within this of its old orientation (and 2 mm)
/// was at rest there.
const RETURNED_DEG: Real = 1.5;
/// Tips per settle; an object still after the last stays where the tips left it.
const MAX_BALANCE_TILTS: usize = 4;

/// Whether a shape is or holds a ball, capsule, cylinder or cone (a round surface).
fn has_round_part(shape: &dyn rapier3d::parry::shape::Shape) -> bool {
    use rapier3d::parry::shape::ShapeType as T;
    match shape.shape_type() {
        T::Ball | T::Capsule | T::Cylinder | T::Cone | T::RoundCylinder | T::RoundCone => true,
        T::Compound => shape
            .as_compound()
            .is_some_and(|c| c.shapes().iter().any(|(_, s)| has_round_part(s.as_ref()))),
        _ => false,
    }
}

impl World {
    /// Steps until every object has been slower than the thresholds for `settle_quiet_s`, or
    /// `settle_max_s` has passed; an object still on a point or an edge then is tipped off it
    /// and the settle starts again (up to [`MAX_BALANCE_TILTS`] times). A scene still moving at
    /// the limit settles once more without contact clustering, and its world keeps it off.
    pub fn settle(&mut self, p: &PhysicsSpec) -> SettleReport {
        let first = self.settle_round(p);
        if first.at_rest || !self.physics.integration_parameters.contact_clustering {
            return first;
        }
        // rapier merges a pair's manifolds whose normals agree within 5° into one and solves four
        // of its points: the deepest, the farthest from it and the two farthest off their line,
        // counting points up to the prediction distance above the table. An object of several
        // convex parts along a bent axis (a banana's VHACD pieces) touches the table at six or
        // more points along 18 cm; the four chosen include some that do not touch, the touching
        // ones left out sink until they are the deepest, and the choice flips for ever (measured
        // on tests/fixtures/bent_parts.obj: 0.5–2 rad/s at the 5 s limit, damping or not). Solved
        // part by part the same object rests within a second. Only such a scene is changed:
        // every other keeps rapier's clustering, and its physics, as it was.
        self.physics.integration_parameters.contact_clustering = false;
        let mut second = self.settle_round(p);
        second.time_s += first.time_s;
        second.assisted |= first.assisted;
        for name in first.tipped {
            if !second.tipped.contains(&name) {
                second.tipped.push(name);
            }
        }
        second.unclustered = true;
        second
    }

    /// One settle with the world's contact settings as they are.
    pub(super) fn settle_round(&mut self, p: &PhysicsSpec) -> SettleReport {
        let dt = self.physics.integration_parameters.dt;
        let max_steps = (p.settle_max_s / dt).ceil() as usize;
        let quiet_steps = (p.settle_quiet_s / dt).ceil().max(1.0) as usize;
        let mut quiet = 0;
        let mut at_rest = false;
        let mut moving_names = Vec::new();
        let start = self.time_s;
        let assist_step = (p.settle_assist_after_s / dt).ceil() as usize;
        let mut assisted = false;
        let mut tilts = 0;
        // Each tipped object's pose before its first tip, and before the latest one.
        let mut first_tipped: Vec<(usize, Pose)> = Vec::new();
        let mut tipped_from: Vec<(usize, Pose)> = Vec::new();
        let mut stable: Vec<usize> = Vec::new();
        // A tip starts the clock again: the tipped object gets a whole settle of its own.
        let mut round_start = 0;
        let mut k = 0;
        while k < round_start + max_steps {
            k += 1;
            if k == round_start + assist_step && quiet == 0 {
                assisted = true;
                self.set_object_damping(p.settle_assist_damping);
            }
            let before: Vec<Pose> = (0..self.objects.len())
                .map(|i| self.object_pose(i))
                .collect();
            self.step();
            // Speeds from how far bodies actually moved: the solver's velocities can stay non-zero
            // on a body that is held still by its contacts (measured on a resting compound).
            moving_names = self
                .objects
                .iter()
                .zip(&before)
                .filter(|(o, was)| {
                    let now = self.physics.bodies[o.body].position();
                    let lin = (now.translation - was.translation).length() / dt;
                    let turn = now.rotation * was.rotation.inverse();
                    // From the vector part: acos of w is all rounding noise for small turns.
                    let ang = 2.0 * turn.xyz().length().min(1.0).asin() / dt;
                    !(lin < p.settle_linear_mps && ang < p.settle_angular_radps)
                        && now.translation.is_finite()
                })
                .map(|(o, _)| o.name.clone())
                .collect();
            quiet = if moving_names.is_empty() {
                quiet + 1
            } else {
                0
            };
            if quiet >= quiet_steps {
                // Still is not at rest when an object stands on a point or an edge: dropped
                // square, a blob lands on one vertex with its centre of mass above it, and a
                // topple that has not yet started looks like rest. Tipped off it, it settles on.
                // One that came back to where it stood before the tip rests there (a round blob
                // on a small facet rolls back), and one still after the last tip stays where the
                // tips left it (propped by a neighbour: a balance would not hold two poses).
                for (i, before) in std::mem::take(&mut tipped_from) {
                    if Self::same_pose(&self.object_pose(i), &before) {
                        stable.push(i);
                    }
                }
                let balanced: Vec<_> = self
                    .balanced_objects()
                    .into_iter()
                    .filter(|(i, ..)| !stable.contains(i))
                    .collect();
                if balanced.is_empty() || tilts >= MAX_BALANCE_TILTS {
                    at_rest = true;
                    break;
                }
                for &(i, axis, pivot) in &balanced {
                    tipped_from.push((i, self.object_pose(i)));
                    if !first_tipped.iter().any(|&(j, _)| j == i) {
                        first_tipped.push((i, self.object_pose(i)));
                    }
                    self.tilt_object(i, axis, pivot, tilts);
                }
                tilts += 1;
                quiet = 0;
                round_start = k;
            }
        }
        if assisted {
            self.set_object_damping(0.0);
        }
        let tipped = first_tipped
            .iter()
            .filter(|(i, was)| !Self::same_pose(&self.object_pose(*i), was))
            .map(|&(i, _)| self.objects[i].name.clone())
            .collect();
        // Let a settled world start every later stage from zero velocity.
        for o in &self.objects {
            if let Some(b) = self.physics.bodies.get_mut(o.body) {
                b.set_linvel(Vector::ZERO, false);
                b.set_angvel(Vector::ZERO, false);
            }
        }
        SettleReport {
            at_rest,
            time_s: self.time_s - start,
            fell_off: self
                .objects_off_table()
                .into_iter()
                .map(|i| self.objects[i].name.clone())
                .collect(),
            unstable: self
                .objects
                .iter()
                .filter(|o| !self.physics.bodies[o.body].position().is_finite())
                .map(|o| o.name.clone())
                .collect(),
            moving: if at_rest { Vec::new() } else { moving_names },
            assisted,
            tipped,
            unclustered: false,
        }
    }

    /// Whether an object stands within [`RETURNED_DEG`] and 2 mm of where it stood.
    fn same_pose(now: &Pose, was: &Pose) -> bool {
        now.rotation.angle_between(was.rotation) < RETURNED_DEG.to_radians()
            && (now.translation - was.translation).length() < 0.002
    }

    /// Objects whose touching contacts (within [`SUPPORT_GAP_M`]) all lie on one line (a point or
    /// an edge, within [`BALANCE_LINE_M`]), with the axis to tip each about and the point to tip
    /// it at. Touching, not load-bearing: the solver may load two diagonal corners of a face. Balls and
    /// capsules rest on a point or a line by their nature and are left alone.
    pub fn balanced_objects(&self) -> Vec<(usize, Vector, Vector)> {
        let pw = &self.physics;
        let mut out = Vec::new();
        for (i, o) in self.objects.iter().enumerate() {
            let body = &pw.bodies[o.body];
            if body
                .colliders()
                .iter()
                .any(|&c| has_round_part(pw.colliders[c].shape()))
            {
                continue;
            }
            let mut points = Vec::new();
            for &c in body.colliders() {
                for pair in pw.narrow_phase.contact_pairs_with(c) {
                    let c1 = &pw.colliders[pair.collider1];
                    for m in pair.manifolds() {
                        for sc in m.data.solver_contacts.iter() {
                            let Some(p) = m.points.get(sc.contact_indices()[0] as usize) else {
                                continue;
                            };
                            if p.dist <= SUPPORT_GAP_M {
                                points.push(c1.position().transform_point(p.local_p1));
                            }
                        }
                    }
                }
            }
            if points.is_empty() {
                continue;
            }
            // The two points farthest apart span the support; the rest must lie on their line.
            let (mut from, mut to) = (points[0], points[0]);
            for (k, p) in points.iter().enumerate() {
                for q in &points[k + 1..] {
                    if (*q - *p).length() > (to - from).length() {
                        (from, to) = (*p, *q);
                    }
                }
            }
            let span = to - from;
            let axis = if span.length() < BALANCE_LINE_M {
                // On a point it falls about any level axis.
                Vector::X
            } else {
                let u = span.normalize();
                let off_line = points
                    .iter()
                    .map(|p| (*p - from).cross(u).length())
                    .fold(0.0, Real::max);
                let level = Vector::new(u.x, u.y, 0.0);
                if off_line >= BALANCE_LINE_M || level.length() < 0.1 {
                    continue;
                }
                // Along an edge it falls about the edge.
                level.normalize()
            };
            let lowest = points
                .iter()
                .fold(points[0], |a, p| if p.z < a.z { *p } else { a });
            out.push((i, axis, lowest));
        }
        out
    }

    /// Tips an object by [`BALANCE_TILT_DEG`] about a level `axis` through `pivot`, the
    /// direction alternating with `round` so that a second try goes the other way.
    fn tilt_object(&mut self, i: usize, axis: Vector, pivot: Vector, round: usize) {
        let sign = if round % 2 == 0 { 1.0 } else { -1.0 };
        let turn =
            rapier3d::math::Rotation::from_axis_angle(axis, sign * BALANCE_TILT_DEG.to_radians());
        let body = &mut self.physics.bodies[self.objects[i].body];
        let pose = *body.position();
        let moved = Pose::from_parts(
            pivot + turn * (pose.translation - pivot),
            turn * pose.rotation,
        );
        body.set_position(moved, true);
        body.set_linvel(Vector::ZERO, true);
        body.set_angvel(Vector::ZERO, true);
    }

    fn set_object_damping(&mut self, d: f32) {
        for o in &self.objects {
            if let Some(b) = self.physics.bodies.get_mut(o.body) {
                b.set_linear_damping(d);
                b.set_angular_damping(d);
            }
        }
    }
}
