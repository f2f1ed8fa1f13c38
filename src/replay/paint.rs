//! Pictures of the recorded world: every `/world` primitive as shaded triangles, painted back to
//! front in an orthographic view from above or from the side.

use foxglove::messages::{Pose as FgPose, SceneUpdate};
use image::{Rgb, RgbImage};

/// A view direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// Looking down −Z: image right is +X, image up is +Y.
    Top,
    /// Looking along +Y: image right is +X, image up is +Z.
    Side,
}

struct Tri {
    p: [[f64; 3]; 3],
    color: [f64; 3],
    /// The gripper's: drawn see-through from above, so that what it holds shows.
    robot: bool,
}

type M3 = [[f64; 3]; 3];

fn rotation(p: &FgPose) -> (M3, [f64; 3]) {
    let t = p.position.as_ref().map_or([0.0; 3], |v| [v.x, v.y, v.z]);
    let (x, y, z, w) = p
        .orientation
        .as_ref()
        .map_or((0.0, 0.0, 0.0, 1.0), |q| (q.x, q.y, q.z, q.w));
    let n = (x * x + y * y + z * z + w * w).sqrt().max(1e-12);
    let (x, y, z, w) = (x / n, y / n, z / n, w / n);
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    (r, t)
}

fn apply((r, t): &(M3, [f64; 3]), p: [f64; 3]) -> [f64; 3] {
    let mut o = *t;
    for (i, oi) in o.iter_mut().enumerate() {
        *oi += r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2];
    }
    o
}

const SEGMENTS: usize = 16;

fn push_quad(out: &mut Vec<[[f64; 3]; 3]>, a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) {
    out.push([a, b, c]);
    out.push([a, c, d]);
}

/// Triangles of a unit-size primitive in its own frame.
fn cube(size: [f64; 3]) -> Vec<[[f64; 3]; 3]> {
    let h = size.map(|s| s / 2.0);
    let v = |i: usize| {
        [
            if i & 1 == 1 { h[0] } else { -h[0] },
            if i & 2 == 2 { h[1] } else { -h[1] },
            if i & 4 == 4 { h[2] } else { -h[2] },
        ]
    };
    let mut t = Vec::new();
    for f in [
        [0, 1, 3, 2],
        [4, 6, 7, 5],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 5, 7, 3],
    ] {
        push_quad(&mut t, v(f[0]), v(f[1]), v(f[2]), v(f[3]));
    }
    t
}

fn cylinder(size: [f64; 3]) -> Vec<[[f64; 3]; 3]> {
    let (rx, ry, hz) = (size[0] / 2.0, size[1] / 2.0, size[2] / 2.0);
    let ring = |k: usize, z: f64| {
        let a = std::f64::consts::TAU * k as f64 / SEGMENTS as f64;
        [rx * a.cos(), ry * a.sin(), z]
    };
    let mut t = Vec::new();
    for k in 0..SEGMENTS {
        let (a0, a1, b0, b1) = (ring(k, -hz), ring(k + 1, -hz), ring(k, hz), ring(k + 1, hz));
        push_quad(&mut t, a0, a1, b1, b0);
        t.push([[0.0, 0.0, hz], b0, b1]);
        t.push([[0.0, 0.0, -hz], a1, a0]);
    }
    t
}

fn sphere(size: [f64; 3]) -> Vec<[[f64; 3]; 3]> {
    let (stacks, slices) = (8, SEGMENTS);
    let p = |i: usize, j: usize| {
        let th = std::f64::consts::PI * i as f64 / stacks as f64;
        let ph = std::f64::consts::TAU * j as f64 / slices as f64;
        [
            size[0] / 2.0 * th.sin() * ph.cos(),
            size[1] / 2.0 * th.sin() * ph.sin(),
            size[2] / 2.0 * th.cos(),
        ]
    };
    let mut t = Vec::new();
    for i in 0..stacks {
        for j in 0..slices {
            push_quad(&mut t, p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
        }
    }
    t
}

fn vec3(v: &Option<foxglove::messages::Vector3>) -> [f64; 3] {
    v.as_ref().map_or([0.0; 3], |v| [v.x, v.y, v.z])
}

/// Every primitive of the update as world-frame triangles (entities in the world frame).
fn triangles(update: &SceneUpdate) -> Vec<Tri> {
    let mut out = Vec::new();
    let mut add = |pose: &Option<FgPose>,
                   local: Vec<[[f64; 3]; 3]>,
                   color: &Option<foxglove::messages::Color>,
                   robot: bool| {
        let m = rotation(&pose.unwrap_or_default());
        let c = color.as_ref().map_or([0.6; 3], |c| [c.r, c.g, c.b]);
        for tri in local {
            out.push(Tri {
                p: tri.map(|v| apply(&m, v)),
                color: c,
                robot,
            });
        }
    };
    for e in &update.entities {
        let robot = e.id.starts_with("gripper/");
        for c in &e.cubes {
            add(&c.pose, cube(vec3(&c.size)), &c.color, robot);
        }
        for c in &e.cylinders {
            add(&c.pose, cylinder(vec3(&c.size)), &c.color, robot);
        }
        for s in &e.spheres {
            add(&s.pose, sphere(vec3(&s.size)), &s.color, robot);
        }
        for t in &e.triangles {
            let pts: Vec<[f64; 3]> = t.points.iter().map(|p| [p.x, p.y, p.z]).collect();
            let idx: Vec<usize> = if t.indices.is_empty() {
                (0..pts.len()).collect()
            } else {
                t.indices.iter().map(|&i| i as usize).collect()
            };
            let local = idx
                .chunks_exact(3)
                .filter(|c| c.iter().all(|&i| i < pts.len()))
                .map(|c| [pts[c[0]], pts[c[1]], pts[c[2]]])
                .collect();
            add(&t.pose, local, &t.color, robot);
        }
    }
    out
}

/// The region a picture shows, in metres: (horizontal min, max, vertical min, max).
#[derive(Debug, Clone, Copy)]
pub struct Window {
    pub u: (f64, f64),
    pub v: (f64, f64),
}

fn project(view: View, p: [f64; 3]) -> (f64, f64, f64) {
    // (image right, image up, nearness to the viewer)
    match view {
        View::Top => (p[0], p[1], p[2]),
        View::Side => (p[0], p[2], -p[1]),
    }
}

/// The top of the gripper in the update (metres above the world origin); none without one.
/// The whole hand moves with its palm, so this follows the palm's height through a trial.
pub fn robot_top_m(update: &SceneUpdate) -> Option<f64> {
    triangles(update)
        .iter()
        .filter(|t| t.robot)
        .flat_map(|t| t.p.iter().map(|p| p[2]))
        .reduce(f64::max)
}

/// A window around every entity but `skip` (the table) over all updates, padded, square.
pub fn window(updates: &[&SceneUpdate], view: View, skip: &str) -> Window {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for u in updates {
        let only = SceneUpdate {
            deletions: Vec::new(),
            entities: u
                .entities
                .iter()
                .filter(|e| e.id != skip)
                .cloned()
                .collect(),
        };
        for t in triangles(&only) {
            for p in t.p {
                let (a, b, _) = project(view, p);
                lo = [lo[0].min(a), lo[1].min(b)];
                hi = [hi[0].max(a), hi[1].max(b)];
            }
        }
    }
    if !lo[0].is_finite() {
        return Window {
            u: (-0.15, 0.15),
            v: (-0.15, 0.15),
        };
    }
    let half = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / 2.0 * 1.15).max(0.02);
    let (cu, cv) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
    Window {
        u: (cu - half, cu + half),
        v: (cv - half, cv + half),
    }
}

/// Paints the update as seen in `view` through `win` into a `size`×`size` picture.
pub fn paint(update: &SceneUpdate, view: View, win: Window, size: u32) -> RgbImage {
    let mut img = RgbImage::from_pixel(size, size, Rgb([250, 250, 252]));
    let s = size as f64;
    let to_px = |p: [f64; 3]| {
        let (a, b, d) = project(view, p);
        (
            (a - win.u.0) / (win.u.1 - win.u.0) * s,
            (1.0 - (b - win.v.0) / (win.v.1 - win.v.0)) * s,
            d,
        )
    };
    let light = {
        let l: [f64; 3] = [0.3, -0.5, 0.8];
        let n = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
        [l[0] / n, l[1] / n, l[2] / n]
    };
    // (depth, screen corners, shaded colour)
    type Flat = (f64, [(f64, f64); 3], Rgb<u8>, f32);
    let mut tris: Vec<Flat> = triangles(update)
        .into_iter()
        .filter_map(|t| {
            let q = t.p.map(to_px);
            if q.iter()
                .any(|c| !(c.0.is_finite() && c.1.is_finite() && c.2.is_finite()))
            {
                return None;
            }
            let (a, b, c) = (t.p[0], t.p[1], t.p[2]);
            let (e1, e2) = (
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
            );
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let lambert = if len > 0.0 {
                ((n[0] * light[0] + n[1] * light[1] + n[2] * light[2]) / len).abs()
            } else {
                0.5
            };
            let k = 0.45 + 0.55 * lambert;
            let color = Rgb(t.color.map(|c| (c * k * 255.0).clamp(0.0, 255.0) as u8));
            let depth = (q[0].2 + q[1].2 + q[2].2) / 3.0;
            let opacity = if t.robot && view == View::Top {
                0.35
            } else {
                1.0
            };
            Some((depth, q.map(|c| (c.0, c.1)), color, opacity))
        })
        .collect();
    tris.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (_, q, color, opacity) in tris {
        fill(&mut img, q, color, opacity);
    }
    img
}

/// Fills a triangle (pixel centres inside it), blended over what is there by `opacity`.
fn fill(img: &mut RgbImage, q: [(f64, f64); 3], color: Rgb<u8>, opacity: f32) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let minx = q
        .iter()
        .map(|p| p.0)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0) as i64;
    let maxx = (q
        .iter()
        .map(|p| p.0)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil() as i64)
        .min(w - 1);
    let miny = q
        .iter()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0) as i64;
    let maxy = (q
        .iter()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil() as i64)
        .min(h - 1);
    let edge = |a: (f64, f64), b: (f64, f64), p: (f64, f64)| {
        (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0)
    };
    let area = edge(q[0], q[1], q[2]);
    if area.abs() < 1e-9 {
        return;
    }
    for y in miny..=maxy {
        for x in minx..=maxx {
            let p = (x as f64 + 0.5, y as f64 + 0.5);
            let (a, b, c) = (
                edge(q[1], q[2], p),
                edge(q[2], q[0], p),
                edge(q[0], q[1], p),
            );
            let inside = if area > 0.0 {
                a >= 0.0 && b >= 0.0 && c >= 0.0
            } else {
                a <= 0.0 && b <= 0.0 && c <= 0.0
            };
            if inside {
                let under = img.get_pixel(x as u32, y as u32).0;
                let mix =
                    |a: u8, b: u8| (a as f32 * opacity + b as f32 * (1.0 - opacity)).round() as u8;
                img.put_pixel(
                    x as u32,
                    y as u32,
                    Rgb([
                        mix(color[0], under[0]),
                        mix(color[1], under[1]),
                        mix(color[2], under[2]),
                    ]),
                );
            }
        }
    }
}
