//! Making a scene's clutter in physics: a pile dropped into a box that is then lifted away, a
//! packed row placed where each object touches nothing (the description, [`Clutter`], is the
//! scene's: `scene::clutter`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;

use super::world::{user_data, ColliderRole, World};
use crate::scene::clutter::Clutter;
use crate::scene::spec::{ArrangementSpec, PhysicsSpec};

/// Walls of the temporary box a pile is dropped into.
const WALL_HEIGHT_M: f32 = 0.2;
const WALL_THICKNESS_M: f32 = 0.01;
/// How far above the pile so far each object starts its fall.
const DROP_GAP_M: f32 = 0.05;
/// Longest wait for a dropped object to come to rest before the next one falls (VGN waits 1 s).
const DROP_WAIT_S: f32 = 1.0;
/// How long every object must have been slow for the pile to count as resting between drops.
const DROP_QUIET_S: f32 = 0.05;
/// Times an object that rolled out of a pile's region is dropped onto it again.
const PILE_REDROPS: usize = 3;
/// Placements tried for each packed object before it is left out.
const PACK_TRIES: usize = 200;
/// Least gap between packed objects (m): they stand apart, not pressed together.
const PACK_GAP_M: f32 = 0.001;

impl World {
    /// Lowest and highest z of a body's colliders where it stands now.
    fn body_z_span(&self, body: RigidBodyHandle) -> (f32, f32) {
        let rb = &self.physics.bodies[body];
        rb.colliders()
            .iter()
            .map(|&c| &self.physics.colliders[c])
            .filter(|c| !c.is_sensor())
            .map(|c| {
                let a = c.compute_aabb();
                (a.mins.z, a.maxs.z)
            })
            .fold((f32::MAX, f32::MIN), |(lo, hi), (a, b)| {
                (lo.min(a), hi.max(b))
            })
    }

    fn move_body(&mut self, body: RigidBodyHandle, pose: Pose) {
        let rb = &mut self.physics.bodies[body];
        rb.set_position(pose, true);
        rb.set_linvel(Vector::ZERO, true);
        rb.set_angvel(Vector::ZERO, true);
        // Colliders follow their body at the next step; queries before it need them there now.
        let colliders = rb.colliders().to_vec();
        for c in colliders {
            let co = &mut self.physics.colliders[c];
            if let Some(p) = co.position_wrt_parent().copied() {
                co.set_position(pose * p);
            }
        }
    }

    /// Makes the scene's clutter (called by [`World::build`]). Objects a packed arrangement finds
    /// no room for, and objects that roll out of a pile's region, are taken out of the world;
    /// their names are returned.
    pub fn arrange(&mut self, c: &Clutter, p: &PhysicsSpec) -> Vec<String> {
        let bodies: Vec<(usize, RigidBodyHandle)> = c
            .objects
            .iter()
            .filter_map(|&i| self.objects.get(i).map(|o| (i, o.body)))
            .collect();
        for &(_, b) in &bodies {
            self.physics.bodies[b].set_enabled(false);
        }
        match c.arrangement {
            ArrangementSpec::Scattered => {
                for &(_, b) in &bodies {
                    self.physics.bodies[b].set_enabled(true);
                }
                Vec::new()
            }
            ArrangementSpec::Pile => self.drop_pile(c, &bodies, p),
            ArrangementSpec::Packed => self.pack(c, &bodies),
        }
    }

    fn drop_pile(
        &mut self,
        c: &Clutter,
        bodies: &[(usize, RigidBodyHandle)],
        p: &PhysicsSpec,
    ) -> Vec<String> {
        let half = c.region_m / 2.0;
        let (hw, hh) = (WALL_THICKNESS_M / 2.0, WALL_HEIGHT_M / 2.0);
        let [cx, cy] = c.center_m;
        let walls: Vec<RigidBodyHandle> = [
            ([cx + half + hw, cy], [hw, half + 2.0 * hw]),
            ([cx - half - hw, cy], [hw, half + 2.0 * hw]),
            ([cx, cy + half + hw], [half + 2.0 * hw, hw]),
            ([cx, cy - half - hw], [half + 2.0 * hw, hw]),
        ]
        .iter()
        .map(|&([x, y], [sx, sy])| {
            self.physics
                .insert(
                    RigidBodyBuilder::fixed().translation(Vector::new(x, y, hh)),
                    ColliderBuilder::cuboid(sx, sy, hh)
                        .friction(self.table_spec.friction)
                        .user_data(user_data(0, ColliderRole::Robot)),
                )
                .0
        })
        .collect();
        let mut top = 0.0f32;
        for (k, &(_, b)) in bodies.iter().enumerate() {
            self.physics.bodies[b].set_enabled(true);
            top = self.drop_onto(b, top, &bodies[..=k], p);
        }
        for w in walls {
            self.physics.remove_body(w);
        }
        // Once the box is gone, what rolled out of the region is dropped again over the middle
        // of the pile (up to PILE_REDROPS times) and, failing that, taken away as VGN's
        // `remove_and_wait` does (it would otherwise roll on, off the table or out of view).
        let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
        let outside = |w: &World| -> Vec<RigidBodyHandle> {
            bodies
                .iter()
                .map(|&(_, b)| b)
                .filter(|&b| {
                    let c = w.physics.bodies[b].center_of_mass();
                    (c.x - cx).abs() > half || (c.y - cy).abs() > half || c.z < 0.0
                })
                .collect()
        };
        // The arrangement's own settles keep rapier's clustering whatever happens: a scene's last
        // settle decides whether it settles again part by part (`World::settle`).
        self.settle_round(p);
        for _ in 0..PILE_REDROPS {
            let out = outside(self);
            if out.is_empty() {
                break;
            }
            for b in out {
                let third = c.region_m / 6.0;
                let mut pose = *self.physics.bodies[b].position();
                pose.translation.x = cx + rng.random_range(-third..third);
                pose.translation.y = cy + rng.random_range(-third..third);
                self.move_body(b, pose);
                let top = bodies
                    .iter()
                    .filter(|&&(_, o)| o != b)
                    .map(|&(_, o)| self.body_z_span(o).1)
                    .fold(0.0, f32::max);
                self.drop_onto(b, top, bodies, p);
            }
            self.settle_round(p);
        }
        let gone = outside(self);
        let out: Vec<usize> = self
            .objects
            .iter()
            .enumerate()
            .filter(|(_, o)| gone.contains(&o.body))
            .map(|(i, _)| i)
            .collect();
        let mut names = Vec::new();
        for &i in out.iter().rev() {
            let o = self.objects.remove(i);
            self.physics.remove_body(o.body);
            names.push(o.name);
        }
        names.reverse();
        names
    }

    /// Lifts `b` to fall from [`DROP_GAP_M`] above `top`, steps until `resting` are all at rest
    /// (at most [`DROP_WAIT_S`]) and returns the highest point of `resting` then.
    fn drop_onto(
        &mut self,
        b: RigidBodyHandle,
        top: f32,
        resting: &[(usize, RigidBodyHandle)],
        p: &PhysicsSpec,
    ) -> f32 {
        let mut pose = *self.physics.bodies[b].position();
        self.move_body(b, pose);
        let (lo, _) = self.body_z_span(b);
        pose.translation.z += top + DROP_GAP_M - lo;
        self.move_body(b, pose);
        let dt = self.physics.integration_parameters.dt;
        let quiet_steps = (DROP_QUIET_S / dt).ceil() as usize;
        let mut quiet = 0;
        for _ in 0..(DROP_WAIT_S / dt).ceil() as usize {
            self.step();
            let slow = resting.iter().all(|&(_, b)| {
                let rb = &self.physics.bodies[b];
                rb.linvel().length() < p.settle_linear_mps
                    && rb.angvel().length() < p.settle_angular_radps
            });
            quiet = if slow { quiet + 1 } else { 0 };
            if quiet >= quiet_steps {
                break;
            }
        }
        resting
            .iter()
            .map(|&(_, b)| self.body_z_span(b).1)
            .fold(0.0, f32::max)
    }

    fn pack(&mut self, c: &Clutter, bodies: &[(usize, RigidBodyHandle)]) -> Vec<String> {
        let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
        let mut left_out = Vec::new();
        for &(i, b) in bodies {
            let upright = self.physics.bodies[b].position().rotation;
            let mut placed = false;
            for attempt in 0..PACK_TRIES {
                // VGN's packed scenes stand objects over the middle half of the region; crowded,
                // the spread grows to all of it.
                let spread = c.region_m / 2.0 * (0.5 + 0.5 * attempt as f32 / PACK_TRIES as f32);
                let (x, y) = (
                    c.center_m[0] + rng.random_range(-spread..spread),
                    c.center_m[1] + rng.random_range(-spread..spread),
                );
                let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
                let rot = Rotation::from_rotation_z(yaw) * upright;
                self.physics.bodies[b].set_enabled(true);
                self.move_body(b, Pose::from_parts(Vector::new(x, y, 0.0), rot));
                let (lo, _) = self.body_z_span(b);
                self.move_body(b, Pose::from_parts(Vector::new(x, y, 0.002 - lo), rot));
                if !self.touches_another_object(b) {
                    placed = true;
                    break;
                }
                self.physics.bodies[b].set_enabled(false);
            }
            if !placed {
                left_out.push(i);
            }
        }
        // Highest index first, so the others keep theirs while removing.
        let mut names = Vec::new();
        for &i in left_out.iter().rev() {
            let o = self.objects.remove(i);
            self.physics.remove_body(o.body);
            names.push(o.name);
        }
        names.reverse();
        // Collision detection before the first step leaves new bodies out of rapier's islands
        // (see `World::update_queries`): flag them again so that they move.
        for o in &self.objects {
            if let Some(rb) = self.physics.bodies.get_mut(o.body) {
                rb.wake_up(true);
            }
        }
        names
    }

    /// Whether any collider of `body` is within [`PACK_GAP_M`] of another object's.
    fn touches_another_object(&mut self, body: RigidBodyHandle) -> bool {
        self.physics.detect_collisions(&(), &());
        let own: Vec<ColliderHandle> = self.physics.bodies[body].colliders().to_vec();
        let table = self.table;
        let pw = &self.physics;
        own.iter().any(|&c| {
            pw.narrow_phase.contact_pairs_with(c).any(|pair| {
                let other = if pair.collider1 == c {
                    pair.collider2
                } else {
                    pair.collider1
                };
                let other_body = pw.colliders.get(other).and_then(|o| o.parent());
                other_body != Some(table)
                    && pair
                        .manifolds()
                        .iter()
                        .flat_map(|m| m.points.iter())
                        .any(|pt| pt.dist < PACK_GAP_M)
            })
        })
    }
}
