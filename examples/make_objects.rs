//! Writes the mesh objects of the `unseen` suite (`scenes/objects/*.obj`): shapes of revolution,
//! swept tubes and extrusions, none of them from a training family.
//!
//! `cargo run --example make_objects` regenerates them; the files are committed.

use std::f32::consts::{PI, TAU};
use std::fmt::Write as _;
use std::path::Path;

type V = [f32; 3];

#[derive(Default)]
struct Mesh {
    vertices: Vec<V>,
    faces: Vec<[usize; 3]>,
}

impl Mesh {
    /// Appends a closed part; its faces are turned to face outwards (positive signed volume).
    fn add_part(&mut self, vertices: Vec<V>, faces: Vec<[usize; 3]>) {
        let vol: f32 = faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| vertices[i]);
                a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0])
            })
            .sum();
        let base = self.vertices.len();
        self.vertices.extend(vertices);
        self.faces.extend(faces.into_iter().map(|[a, b, c]| {
            if vol >= 0.0 {
                [a + base, b + base, c + base]
            } else {
                [a + base, c + base, b + base]
            }
        }));
    }

    fn write(&self, path: &Path, comment: &str) {
        let mut s = format!("# {comment}\n# written by `cargo run --example make_objects`\n");
        for v in &self.vertices {
            writeln!(s, "v {:.5} {:.5} {:.5}", v[0], v[1], v[2]).unwrap();
        }
        for f in &self.faces {
            writeln!(s, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1).unwrap();
        }
        std::fs::write(path, s).unwrap();
    }
}

/// A ring-by-ring tube: `rings[i]` are points around the axis; consecutive rings are joined, the
/// ends closed with a fan unless `closed` (a torus).
fn loft(rings: &[Vec<V>], closed: bool) -> (Vec<V>, Vec<[usize; 3]>) {
    let n = rings[0].len();
    let mut v: Vec<V> = rings.iter().flatten().copied().collect();
    let mut f = Vec::new();
    let count = if closed { rings.len() } else { rings.len() - 1 };
    for i in 0..count {
        let (r0, r1) = (i * n, ((i + 1) % rings.len()) * n);
        for j in 0..n {
            let k = (j + 1) % n;
            f.push([r0 + j, r1 + j, r1 + k]);
            f.push([r0 + j, r1 + k, r0 + k]);
        }
    }
    if !closed {
        for (ring, flip) in [(0, true), (rings.len() - 1, false)] {
            let c = rings[ring].iter().fold([0.0; 3], |a, p| {
                [
                    a[0] + p[0] / n as f32,
                    a[1] + p[1] / n as f32,
                    a[2] + p[2] / n as f32,
                ]
            });
            let ci = v.len();
            v.push(c);
            for j in 0..n {
                let (a, b) = (ring * n + j, ring * n + (j + 1) % n);
                f.push(if flip { [ci, b, a] } else { [ci, a, b] });
            }
        }
    }
    (v, f)
}

/// A solid of revolution about +Z from a profile of (radius, z), bottom to top.
fn revolve(profile: &[(f32, f32)], segments: usize) -> (Vec<V>, Vec<[usize; 3]>) {
    let rings: Vec<Vec<V>> = profile
        .iter()
        .map(|&(r, z)| {
            (0..segments)
                .map(|j| {
                    let a = TAU * j as f32 / segments as f32;
                    [r * a.cos(), r * a.sin(), z]
                })
                .collect()
        })
        .collect();
    loft(&rings, false)
}

/// A circular tube of radius `r` along `path` (points in space).
fn sweep(path: &[V], r: f32, segments: usize, closed: bool) -> (Vec<V>, Vec<[usize; 3]>) {
    let sub = |a: V, b: V| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let norm = |a: V| {
        let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        [a[0] / l, a[1] / l, a[2] / l]
    };
    let cross = |a: V, b: V| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let n = path.len();
    let rings: Vec<Vec<V>> = (0..n)
        .map(|i| {
            let (prev, next) = if closed {
                (path[(i + n - 1) % n], path[(i + 1) % n])
            } else {
                (path[i.saturating_sub(1)], path[(i + 1).min(n - 1)])
            };
            let t = norm(sub(next, prev));
            // Paths here lie in planes containing a horizontal or vertical line, so one of
            // these is never parallel to the tangent.
            let up = if t[2].abs() < 0.9 {
                [0.0, 0.0, 1.0]
            } else {
                [1.0, 0.0, 0.0]
            };
            let b1 = norm(cross(t, up));
            let b2 = cross(t, b1);
            (0..segments)
                .map(|j| {
                    let a = TAU * j as f32 / segments as f32;
                    let (c, s) = (a.cos() * r, a.sin() * r);
                    let p = path[i];
                    [
                        p[0] + c * b1[0] + s * b2[0],
                        p[1] + c * b1[1] + s * b2[1],
                        p[2] + c * b1[2] + s * b2[2],
                    ]
                })
                .collect()
        })
        .collect();
    loft(&rings, closed)
}

/// A prism of height `h` over a polygon that is star-shaped about the origin.
fn extrude(outline: &[(f32, f32)], h: f32) -> (Vec<V>, Vec<[usize; 3]>) {
    let rings: Vec<Vec<V>> = [0.0, h]
        .iter()
        .map(|&z| outline.iter().map(|&(x, y)| [x, y, z]).collect())
        .collect();
    loft(&rings, false)
}

fn cuboid(c: V, half: V) -> (Vec<V>, Vec<[usize; 3]>) {
    let v: Vec<V> = (0..8)
        .map(|i| {
            let s = |bit: usize, k: usize| if i >> bit & 1 == 1 { half[k] } else { -half[k] };
            [c[0] + s(0, 0), c[1] + s(1, 1), c[2] + s(2, 2)]
        })
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let f = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    (v, f)
}

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/objects");
    std::fs::create_dir_all(&dir).unwrap();
    let seg = 28;
    let save = |name: &str, comment: &str, parts: Vec<(Vec<V>, Vec<[usize; 3]>)>| {
        let mut m = Mesh::default();
        for (v, f) in parts {
            m.add_part(v, f);
        }
        m.write(&dir.join(format!("{name}.obj")), comment);
        println!("{name}.obj: {} triangles", m.faces.len());
    };

    let bottle = [
        (0.026, 0.0),
        (0.028, 0.004),
        (0.028, 0.075),
        (0.024, 0.09),
        (0.012, 0.105),
        (0.011, 0.125),
        (0.012, 0.128),
    ];
    save(
        "bottle",
        "a bottle, 5.6 cm wide, 12.8 cm tall",
        vec![revolve(&bottle, seg)],
    );

    let vase: Vec<(f32, f32)> = (0..=12)
        .map(|i| {
            let t = i as f32 / 12.0;
            (0.018 + 0.012 * (PI * (0.2 + 1.3 * t)).sin().abs(), 0.1 * t)
        })
        .collect();
    save(
        "vase",
        "a vase of varying girth, 10 cm tall",
        vec![revolve(&vase, seg)],
    );

    let pear: Vec<(f32, f32)> = (0..=14)
        .map(|i| {
            let t = i as f32 / 14.0;
            let r = 0.03 * (PI * t).sin().max(0.0).powf(0.8) * (1.0 - 0.45 * t) + 0.002;
            (r, 0.085 * t)
        })
        .collect();
    save(
        "pear",
        "a pear-shaped solid, 8.5 cm tall",
        vec![revolve(&pear, seg)],
    );

    // A mug: a hollow cup (outer wall, rim, inner wall, floor) and a handle loop.
    let cup = [
        (0.0, 0.0),
        (0.028, 0.0),
        (0.028, 0.085),
        (0.024, 0.085),
        (0.024, 0.008),
        (0.0, 0.008),
    ];
    let handle: Vec<V> = (0..=12)
        .map(|i| {
            let a = -PI / 2.0 + PI * i as f32 / 12.0;
            [0.026 + 0.022 * a.cos(), 0.0, 0.045 + 0.025 * a.sin()]
        })
        .collect();
    save(
        "mug",
        "a mug, 5.6 cm across the cup, with a handle",
        vec![revolve(&cup, seg), sweep(&handle, 0.005, 10, false)],
    );

    let banana: Vec<V> = (0..=16)
        .map(|i| {
            let a = -0.6 + 1.2 * i as f32 / 16.0;
            [0.11 * a.sin(), 0.11 * (1.0 - a.cos()) - 0.02, 0.016]
        })
        .collect();
    save(
        "banana",
        "a curved tube, 2.8 cm thick, 14 cm long",
        vec![sweep(&banana, 0.014, 16, false)],
    );

    let ring: Vec<V> = (0..24)
        .map(|i| {
            let a = TAU * i as f32 / 24.0;
            [0.034 * a.cos(), 0.034 * a.sin(), 0.012]
        })
        .collect();
    save(
        "ring",
        "a torus, 9.2 cm across, 2.4 cm thick",
        vec![sweep(&ring, 0.012, 14, true)],
    );

    let star: Vec<(f32, f32)> = (0..10)
        .map(|i| {
            let a = TAU * i as f32 / 10.0;
            let r = if i % 2 == 0 { 0.045 } else { 0.02 };
            (r * a.cos(), r * a.sin())
        })
        .collect();
    save(
        "star",
        "a five-pointed star prism, 3 cm thick",
        vec![extrude(&star, 0.03)],
    );

    let w = 0.011;
    let cross: Vec<(f32, f32)> = [
        (w, w),
        (0.045, w),
        (0.045, -w),
        (w, -w),
        (w, -0.045),
        (-w, -0.045),
        (-w, -w),
        (-0.045, -w),
        (-0.045, w),
        (-w, w),
        (-w, 0.045),
        (w, 0.045),
    ]
    .to_vec();
    save(
        "cross",
        "a plus-shaped prism, 3.5 cm thick",
        vec![extrude(&cross, 0.035)],
    );

    let shaft: Vec<V> = (0..=6)
        .map(|i| [-0.07 + 0.1 * i as f32 / 6.0, 0.0, 0.013])
        .collect();
    save(
        "hammer",
        "a mallet: a round handle and a block head",
        vec![
            sweep(&shaft, 0.011, 14, false),
            cuboid([0.045, 0.0, 0.02], [0.018, 0.045, 0.02]),
        ],
    );
}
