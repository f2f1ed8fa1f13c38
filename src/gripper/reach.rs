//! Where a hand's parts go over its stroke: each pad's path, the fingertips below the TCP, how
//! deep an object may sit between the fingers.

use rapier3d::math::Vector;

use super::{linkage, Gripper};

impl Gripper {
    /// Where finger `i`'s pad meets what it closes on, in the palm frame, at `steps` + 1 points of
    /// the stroke from open to closed: the middle of its innermost face along the closing axis.
    pub fn pad_path(&self, i: usize, steps: usize) -> Vec<Vector> {
        let axis = self.closing_axis();
        let f = &self.fingers[i];
        (0..=steps.max(1))
            .map(|k| {
                let q = self.closure_q(k as f32 / steps.max(1) as f32)[i];
                let (body, shapes) = linkage::pad_at(f, q);
                let corners: Vec<Vector> = shapes
                    .iter()
                    .map(|(p, s)| (body * *p, s))
                    .flat_map(|(pose, s)| {
                        let b = s.compute_local_aabb();
                        (0..8).map(move |c| {
                            pose * Vector::new(
                                if c & 1 == 0 { b.mins.x } else { b.maxs.x },
                                if c & 2 == 0 { b.mins.y } else { b.maxs.y },
                                if c & 4 == 0 { b.mins.z } else { b.maxs.z },
                            )
                        })
                    })
                    .collect();
                // The inner face looks towards the TCP: on a finger lying on the −axis side it is
                // the largest d. Which side is the finger's own (both of a Franka hand's joints
                // sit at one origin, so the closing axis' sign says nothing of which is which).
                let mean = corners
                    .iter()
                    .map(|c| (*c - self.tcp).dot(axis))
                    .sum::<f32>();
                let side = if mean <= 0.0 { 1.0 } else { -1.0 };
                let inner = corners
                    .iter()
                    .map(|c| side * (*c - self.tcp).dot(axis))
                    .fold(f32::MIN, f32::max);
                let face: Vec<&Vector> = corners
                    .iter()
                    .filter(|c| side * (**c - self.tcp).dot(axis) >= inner - 1e-3)
                    .collect();
                face.iter().copied().copied().sum::<Vector>() / face.len().max(1) as f32
            })
            .collect()
    }

    /// How far finger 0's pad moves towards the palm (palm frame +z; negative: away from it)
    /// from open to closed, and the most its pad turns on the way (radians): 0 and 0 for a
    /// parallel jaw, the arc's for a pivoting one, nearly none for a parallel linkage.
    pub fn pad_rise_and_turn(&self) -> (f32, f32) {
        let path = self.pad_path(0, 1);
        let f = &self.fingers[0];
        let open = linkage::pad_at(f, self.open_q(0)).0.rotation;
        let turn = (0..=32)
            .map(|k| {
                let q = self.closure_q(k as f32 / 32.0)[0];
                let r = linkage::pad_at(f, q).0.rotation * open.inverse();
                r.to_axis_angle().1.abs()
            })
            .fold(0.0, f32::max);
        (path[1].z - path[0].z, turn)
    }

    /// The full closing travel of one finger.
    pub fn travel_m(&self, i: usize) -> f32 {
        (self.closed_q(i) - self.open_q(i)).abs()
    }

    /// How far the fingertips reach below the palm's underside: the deepest an object can go
    /// between the fingers.
    pub fn reach_m(&self) -> f32 {
        let mut palm_bottom = self
            .palm_shapes
            .iter()
            .map(|(p, s)| s.compute_aabb(p).mins.z)
            .fold(f32::MAX, f32::min);
        // A linkage's knuckles hang below the palm and swing in as it closes: what lies between
        // the pads must stay below the lowest they come anywhere on the stroke.
        for (i, f) in self.fingers.iter().enumerate() {
            if f.links.is_empty() {
                continue;
            }
            let pad = linkage::pad_body(f);
            for k in 0..=16 {
                let q = self.closure_q(k as f32 / 16.0)[i];
                let poses = linkage::body_poses(f, q);
                for (b, (pose, shapes)) in poses.iter().zip(linkage::body_shapes(f)).enumerate() {
                    if b == pad {
                        continue;
                    }
                    for (p, s) in shapes {
                        palm_bottom = palm_bottom.min(s.compute_aabb(&(*pose * *p)).mins.z);
                    }
                }
            }
        }
        let tip = self.tcp.z - self.fingertip_below_tcp_m();
        if palm_bottom.is_finite() {
            (palm_bottom - tip).max(0.0)
        } else {
            f32::MAX
        }
    }

    /// How far the fingertips reach below the TCP (palm frame −z) with the hand open.
    pub fn fingertip_below_tcp_m(&self) -> f32 {
        self.fingertip_below_tcp_at(0.0)
    }

    /// How far the fingertips reach below the TCP with the hand at `closure` (0 open, 1 closed):
    /// a hinge's and a linkage's change as they close, a slider's do not.
    pub fn fingertip_below_tcp_at(&self, closure: f32) -> f32 {
        let q = self.closure_q(closure);
        let mut min_z = f32::MAX;
        for (i, f) in self.fingers.iter().enumerate() {
            let poses = linkage::body_poses(f, q[i]);
            for (body, shapes) in poses.into_iter().zip(linkage::body_shapes(f)) {
                for (p, s) in shapes {
                    min_z = min_z.min(s.compute_aabb(&(body * *p)).mins.z);
                }
            }
        }
        self.tcp.z - min_z
    }
}
