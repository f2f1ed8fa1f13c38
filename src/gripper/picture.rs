//! What `graspsim gripper` shows of a hand: what was read from its files, in words, and a
//! picture of it open and closed, from the side and from below, with the TCP and the axes.

use image::RgbImage;
use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::SharedShape;

use super::{linkage, FingerMotion, Gripper};
use crate::draw;

/// How many times the lever's force a virtual-work pad force may be before it is called a
/// singular pose's artefact rather than a figure.
const PAD_FORCE_SANITY: f32 = 10.0;

impl Gripper {
    /// The conventions and figures read from the config and the URDF.
    pub fn describe(&self) -> String {
        let v = |a: Vector| format!("({:+.3}, {:+.3}, {:+.3})", a.x, a.y, a.z);
        let mut s = format!(
            "{}: palm link {:?} ({} collision shape(s)), URDF {}\n",
            self.config_path.display(),
            self.config.palm_link,
            self.palm_shapes.len(),
            self.files
                .first()
                .map_or("-".into(), |p| p.display().to_string())
        );
        s += &format!(
            "approach axis (palm link frame): {}{}\nclosing axis (palm link frame): {}{}\n",
            v(self.approach_axis_link),
            if self.config.approach_axis.is_some() {
                " (given)"
            } else {
                " (from the finger geometry)"
            },
            v(self.closing_axis_link),
            if self.config.closing_axis.is_some() {
                " (given)"
            } else {
                " (from the finger joints)"
            },
        );
        for (i, f) in self.fingers.iter().enumerate() {
            s += &format!(
                "finger {i}: joint {:?}, limits {} .. {}, open at q = {}, closed at q = {}, \
                 {:.3} kg, {} shape(s){}\n",
                f.joint,
                f.limits[0],
                f.limits[1],
                f.open_q,
                f.closed_q,
                f.mass_kg,
                f.shapes.len(),
                if self.config.open_q.is_some() {
                    " (open_q given)"
                } else {
                    ""
                }
            );
        }
        let closed = self.opening_at([self.closed_q(0), self.closed_q(1)]);
        s += &format!(
            "stroke: the gap between the pads goes from {:.1} mm (open) to {:.1} mm (closed)\n",
            self.max_opening_m * 1000.0,
            closed * 1000.0
        );
        let (rise, turn) = self.pad_rise_and_turn();
        let way = if rise >= 0.0 {
            "towards the palm"
        } else {
            "away from the palm"
        };
        s += &format!(
            "pads: move {:.1} mm {way} from open to closed and turn at most {:.1}° on the way\n",
            rise.abs() * 1000.0,
            turn.to_degrees()
        );
        s += &self.describe_pads();
        for w in &self.warnings {
            s += &format!("warning: {w}\n");
        }
        if self.fingers.iter().any(|f| !f.links.is_empty()) {
            for (i, f) in self.fingers.iter().enumerate() {
                let names: Vec<&str> = f.links.iter().map(|l| l.joint.as_str()).collect();
                s += &format!(
                    "finger {i}: a linkage of {} bodies (joints {}), its loops closed by {} \
                     joint(s) in the world\n",
                    f.links.len() + 1,
                    names.join(", "),
                    f.loops.len()
                );
            }
        }
        s += &self.describe_motors();
        s
    }

    /// The hand open (top row) and closed (bottom row), from the side (closing axis across, the
    /// approach down) and from below; the TCP in red, the closing axis in blue, the approach in
    /// green, with the scale written in.
    pub fn picture(&self) -> RgbImage {
        const PANEL: u32 = 320;
        let states = [
            ("open", [self.open_q(0), self.open_q(1)]),
            ("closed", [self.closed_q(0), self.closed_q(1)]),
        ];
        let all: Vec<_> = states.iter().flat_map(|(_, q)| self.edges(*q)).collect();
        let (mut lo, mut hi) = (self.tcp, self.tcp);
        for (_, e) in &all {
            for p in e {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        let centre = (lo + hi) / 2.0;
        let span = ((hi - lo) / 2.0).max_element().max(0.01);
        let scale = (PANEL as f32 * 0.42) / span;
        let mut img = RgbImage::from_pixel(2 * PANEL, 2 * PANEL, draw::WHITE);
        for (row, (name, q)) in states.iter().enumerate() {
            for col in 0..2 {
                let (ox, oy) = (col as f32 * PANEL as f32, row as f32 * PANEL as f32);
                // Side: x across, z up. Below: x across, y up.
                let to_px = |p: Vector| {
                    let d = p - centre;
                    let up = if col == 0 { d.z } else { d.y };
                    [
                        ox + PANEL as f32 / 2.0 + d.x * scale,
                        oy + PANEL as f32 / 2.0 - up * scale,
                    ]
                };
                for (finger, [a, b]) in self.edges(*q) {
                    let c = if finger { draw::BLUE } else { draw::GREY };
                    draw::thick_line(&mut img, to_px(a), to_px(b), c, 2);
                }
                // The pads' path over the whole stroke, open to closed, from the side.
                if col == 0 {
                    for i in 0..2 {
                        for p in self.pad_path(i, 24) {
                            let [x, y] = to_px(p);
                            draw::thick_line(&mut img, [x - 1.5, y], [x + 1.5, y], draw::ORANGE, 3);
                        }
                    }
                }
                self.draw_marks(&mut img, &to_px, span, col == 0);
                let view = if col == 0 { "side" } else { "from below" };
                draw::text(
                    &mut img,
                    ox as i32 + 6,
                    oy as i32 + 6,
                    &format!("{name}, {view}"),
                    draw::BLACK,
                    1,
                );
            }
        }
        draw::text(
            &mut img,
            6,
            2 * PANEL as i32 - 14,
            &format!(
                "{:.0} px per 10 cm; TCP red, closing blue, approach green, pads' path orange",
                scale * 0.1
            ),
            draw::BLACK,
            1,
        );
        img
    }

    /// Which shapes of each finger grip, and for a hinge what they press with.
    fn describe_pads(&self) -> String {
        let mut s = String::new();
        for (i, f) in self.fingers.iter().enumerate() {
            let (link, n) = match linkage::pad_body(f) {
                0 => (f.pad_link.as_str(), f.pad_shapes.len()),
                b => (f.links[b - 1].joint.as_str(), f.links[b - 1].shapes.len()),
            };
            let whose = if linkage::pad_body(f) == 0 {
                "link"
            } else {
                "the body of joint"
            };
            s += &format!("finger {i}'s pads: {n} shape(s) on {whose} {link:?}\n");
        }
        if self.fingers[0].motion == FingerMotion::Revolute {
            let rating = self.pad_force_rating_n();
            // Near a pose where the pads stop closing (a jaw square to the closing axis) virtual
            // work divides by nearly nothing: a figure far past the lever's is no figure.
            let figure = |closure: f32| {
                let f = self.pad_force_n(closure);
                if f > PAD_FORCE_SANITY * rating {
                    "— (near a singular pose)".to_string()
                } else {
                    format!("{f:.0} N")
                }
            };
            s += &format!(
                "pad force at the motor limit: {} open, {} at 50 mm, {} at 20 mm (by virtual \
                 work; {rating:.0} N by the lever alone)\n",
                figure(0.0),
                figure(self.closure_at(0.05)),
                figure(self.closure_at(0.02)),
            );
        }
        s
    }

    /// The motors' force and speed, and where the TCP and the fingertips are.
    fn describe_motors(&self) -> String {
        let v = |a: Vector| format!("({:+.3}, {:+.3}, {:+.3})", a.x, a.y, a.z);
        let mut s = String::new();
        let (force, speed) = match self.fingers[0].motion {
            FingerMotion::Prismatic => ("N", "m/s"),
            FingerMotion::Revolute => ("N·m at the joint", "rad/s"),
        };
        s += &format!(
            "force {:.1} {force} per finger{}, closing speed {:.3} {speed}{}\n",
            self.max_force_n,
            if self.config.max_force_n.is_some() {
                ""
            } else {
                " (the URDF's effort)"
            },
            self.closing_speed_mps,
            if self.config.closing_speed_mps.is_some() {
                ""
            } else {
                " (the URDF's velocity)"
            },
        );
        s += &format!(
            "TCP {} in the palm link frame; fingertips {:.1} mm beyond it, {:.1} mm beyond the palm\n",
            v(Vector::from(self.config.tcp_m)),
            self.fingertip_below_tcp_m() * 1000.0,
            self.reach_m() * 1000.0,
        );
        s
    }

    /// Every shape's box in its own frame, as twelve edges where it is at `q` (a pivoting jaw's
    /// boxes turn with it); `true` for a finger's.
    fn edges(&self, q: [f32; 2]) -> Vec<(bool, [Vector; 2])> {
        let mut out: Vec<(bool, [Vector; 2])> = Vec::new();
        let mut add = |finger: bool, pose: Pose, s: &SharedShape| {
            let b = s.compute_local_aabb();
            let corner = |k: usize| {
                pose * Vector::new(
                    if k & 1 == 0 { b.mins.x } else { b.maxs.x },
                    if k & 2 == 0 { b.mins.y } else { b.maxs.y },
                    if k & 4 == 0 { b.mins.z } else { b.maxs.z },
                )
            };
            for k in 0..8 {
                for bit in [1, 2, 4] {
                    if k & bit == 0 {
                        out.push((finger, [corner(k), corner(k | bit)]));
                    }
                }
            }
        };
        for (p, s) in &self.palm_shapes {
            add(false, *p, s);
        }
        for (i, f) in self.fingers.iter().enumerate() {
            let poses = super::linkage::body_poses(f, q[i]);
            for (body, shapes) in poses.into_iter().zip(super::linkage::body_shapes(f)) {
                for (p, s) in shapes {
                    add(true, body * *p, s);
                }
            }
        }
        out
    }

    /// The TCP's cross, the closing axis's arrow and, from the side, the approach's.
    fn draw_marks(
        &self,
        img: &mut RgbImage,
        to_px: &dyn Fn(Vector) -> [f32; 2],
        span: f32,
        side: bool,
    ) {
        let t = to_px(self.tcp);
        draw::thick_line(img, [t[0] - 6.0, t[1]], [t[0] + 6.0, t[1]], draw::RED, 2);
        draw::thick_line(img, [t[0], t[1] - 6.0], [t[0], t[1] + 6.0], draw::RED, 2);
        let arrow = 0.3 * span;
        draw::thick_line(img, t, to_px(self.tcp + Vector::X * arrow), draw::BLUE, 1);
        if side {
            draw::thick_line(img, t, to_px(self.tcp - Vector::Z * arrow), draw::GREEN, 1);
        }
    }

    /// The hand open, in an oblique view (the closing axis across, the approach down, the third
    /// axis slanting up to the right), with each of `frames` drawn where it is in the palm frame
    /// (the TCP at [`Gripper::tcp`]): its x red, y green, z blue, and its name.
    pub fn frames_picture(&self, frames: &[(&str, Pose)]) -> RgbImage {
        const SIZE: u32 = 360;
        let q = [self.open_q(0), self.open_q(1)];
        let edges = self.edges(q);
        let oblique = |p: Vector| {
            let (c, s) = (30f32.to_radians().cos(), 30f32.to_radians().sin());
            [p.x + 0.5 * p.y * c, p.z + 0.5 * p.y * s]
        };
        let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
        let points = edges
            .iter()
            .flat_map(|(_, e)| e.iter().copied())
            .chain(frames.iter().map(|(_, f)| f.translation));
        for p in points {
            let [a, b] = oblique(p);
            lo = [lo[0].min(a), lo[1].min(b)];
            hi = [hi[0].max(a), hi[1].max(b)];
        }
        let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let span = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / 2.0).max(0.01);
        let scale = SIZE as f32 * 0.40 / span;
        let to_px = |p: Vector| {
            let [a, b] = oblique(p);
            [
                SIZE as f32 / 2.0 + (a - centre[0]) * scale,
                SIZE as f32 / 2.0 - (b - centre[1]) * scale,
            ]
        };
        let mut img = RgbImage::from_pixel(SIZE, SIZE, draw::WHITE);
        for (finger, [a, b]) in edges {
            let c = if finger { draw::GREY } else { draw::BLACK };
            draw::thick_line(&mut img, to_px(a), to_px(b), c, 1);
        }
        let arrow = 0.25 * span;
        for (k, (name, f)) in frames.iter().enumerate() {
            let o = to_px(f.translation);
            for (axis, colour) in [
                (Vector::X, draw::RED),
                (Vector::Y, draw::GREEN),
                (Vector::Z, draw::BLUE),
            ] {
                let tip = to_px(f.translation + f.rotation * axis * arrow);
                draw::thick_line(&mut img, o, tip, colour, 2);
            }
            // Frames that share an origin (graspnet's and graspsim's) get their names one under
            // the other.
            let y = o[1] as i32 + 4 + 12 * k as i32;
            draw::text(&mut img, o[0] as i32 + 4, y, name, draw::BLACK, 1);
        }
        draw::text(
            &mut img,
            6,
            SIZE as i32 - 14,
            &format!("{:.0} px per 10 cm; x red, y green, z blue", scale * 0.1),
            draw::BLACK,
            1,
        );
        img
    }
}
