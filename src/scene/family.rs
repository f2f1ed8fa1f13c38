//! Procedural object families, seeded.
//!
//! Families are how training objects are kept apart from unseen ones: a suite for training draws
//! from some families, an evaluation suite from others. Sizes straddle what an 8 cm parallel-jaw
//! gripper can hold, so some objects are too wide to grasp in any direction.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::object::BoxPart;
use super::spec::ObjectSpec;

/// Every family, with what it makes.
pub const FAMILIES: &[(&str, &str)] = &[
    ("boxes", "cuboids 2-11 cm, any yaw"),
    ("cylinders", "cylinders standing and lying, radius 1.2-5 cm"),
    (
        "polyhedra",
        "random convex polyhedra (hulls of 8-16 points)",
    ),
    (
        "compounds",
        "non-convex box compounds: L, T, U shapes and handled blocks",
    ),
    ("blobs", "smooth convex superquadric blobs"),
    (
        "prisms",
        "regular n-gon prisms (3-8 sides), standing and lying",
    ),
    ("spheres", "balls and capsules"),
];

/// What a family's objects are made of: the ranges each object's density (kg/m³) and friction
/// coefficient are drawn from, uniformly, and the real objects the ranges stand for.
pub struct Material {
    pub density_kgpm3: (f32, f32),
    pub friction: (f32, f32),
    pub like: &'static str,
}

/// Every family's material, and `mesh` for meshes drawn into a pool.
pub const MATERIALS: &[(&str, Material)] = &[
    (
        "boxes",
        Material {
            density_kgpm3: (150.0, 700.0),
            friction: (0.4, 0.8),
            like: "packaging from cereal boxes to wooden blocks",
        },
    ),
    (
        "cylinders",
        Material {
            density_kgpm3: (300.0, 1000.0),
            friction: (0.4, 0.9),
            like: "cans and bottles, near empty to full",
        },
    ),
    (
        "polyhedra",
        Material {
            density_kgpm3: (400.0, 1200.0),
            friction: (0.5, 1.0),
            like: "moulded plastic parts, stones",
        },
    ),
    (
        "compounds",
        Material {
            density_kgpm3: (400.0, 800.0),
            friction: (0.5, 0.9),
            like: "wooden and plastic toys, brackets",
        },
    ),
    (
        "blobs",
        Material {
            density_kgpm3: (600.0, 1100.0),
            friction: (0.4, 0.8),
            like: "fruit and vegetables (mostly water), waxy to dry skins",
        },
    ),
    (
        "prisms",
        Material {
            density_kgpm3: (300.0, 900.0),
            friction: (0.4, 0.9),
            like: "pencils, erasers, extrusions",
        },
    ),
    (
        "spheres",
        Material {
            density_kgpm3: (200.0, 1100.0),
            friction: (0.5, 1.0),
            like: "foam to rubber balls",
        },
    ),
    (
        "mesh",
        Material {
            density_kgpm3: (300.0, 1000.0),
            friction: (0.4, 0.9),
            like: "household items: bottles, mugs, fruit, tools",
        },
    ),
];

pub fn material(family: &str) -> &'static Material {
    MATERIALS
        .iter()
        .find(|(n, _)| *n == family)
        .map(|(_, m)| m)
        .unwrap_or(&MATERIALS[MATERIALS.len() - 1].1)
}

/// The generator that draws objects' materials: a stream of its own beside the shapes', so
/// drawing them leaves every shape, pose and colour as the seed made it before materials were
/// drawn.
fn material_rng(seed: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(1);
    rng
}

/// Draws `o`'s density and friction from `family`'s ranges (rounded to 10 kg/m³ and 0.01, as a
/// person would write them).
fn draw_material(o: &mut ObjectSpec, family: &str, rng: &mut ChaCha8Rng) {
    let m = material(family);
    let density = uniform(rng, m.density_kgpm3.0, m.density_kgpm3.1);
    let friction = uniform(rng, m.friction.0, m.friction.1);
    o.density_kgpm3 = Some((density / 10.0).round() * 10.0);
    o.friction = Some((friction * 100.0).round() / 100.0);
}

pub fn is_family(name: &str) -> bool {
    FAMILIES.iter().any(|(n, _)| *n == name)
}

fn uniform(rng: &mut ChaCha8Rng, lo: f32, hi: f32) -> f32 {
    rng.random_range(lo..hi)
}

/// A saturated, mid-bright colour that stands out against a light table.
fn color(rng: &mut ChaCha8Rng) -> [f32; 3] {
    let h = uniform(rng, 0.0, 6.0);
    let (s, v) = (uniform(rng, 0.45, 0.85), uniform(rng, 0.45, 0.8));
    let c = v * s;
    let x = c * (1.0 - ((h % 2.0) - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m]
}

/// One object of `family`, at the origin; the caller places it.
fn make(family: &str, rng: &mut ChaCha8Rng) -> ObjectSpec {
    let mut o = ObjectSpec {
        color: Some(color(rng)),
        ..Default::default()
    };
    o.yaw_deg = uniform(rng, -180.0, 180.0);
    match family {
        "boxes" => {
            o.shape = "box".into();
            o.size_m = Some([
                uniform(rng, 0.02, 0.11),
                uniform(rng, 0.02, 0.09),
                uniform(rng, 0.02, 0.08),
            ]);
        }
        "cylinders" => {
            o.shape = "cylinder".into();
            let lying = rng.random_bool(0.4);
            let r = uniform(rng, 0.012, 0.05);
            o.radius_m = Some(if lying { r.min(0.035) } else { r });
            o.height_m = Some(if lying {
                uniform(rng, 0.06, 0.14)
            } else {
                uniform(rng, 0.03, 0.12)
            });
            if lying {
                o.roll_deg = 90.0;
            }
        }
        "polyhedra" => {
            o.shape = "hull".into();
            let axes = [
                uniform(rng, 0.015, 0.055),
                uniform(rng, 0.015, 0.045),
                uniform(rng, 0.012, 0.035),
            ];
            let n = rng.random_range(8..=16);
            let pts = (0..n)
                .map(|_| {
                    let z: f32 = uniform(rng, -1.0, 1.0);
                    let a = uniform(rng, 0.0, std::f32::consts::TAU);
                    let r = (1.0 - z * z).sqrt();
                    let k = uniform(rng, 0.75, 1.0);
                    [
                        axes[0] * r * a.cos() * k,
                        axes[1] * r * a.sin() * k,
                        axes[2] * z * k,
                    ]
                })
                .collect();
            o.points_m = Some(pts);
        }
        "compounds" => {
            o.shape = "compound".into();
            let t = uniform(rng, 0.015, 0.03);
            let h = uniform(rng, 0.02, 0.05);
            let a = uniform(rng, 0.05, 0.11);
            let b = uniform(rng, 0.04, 0.09);
            let part = |sx: f32, sy: f32, ox: f32, oy: f32| BoxPart {
                size_m: [sx, sy, h],
                offset_m: [ox, oy, 0.0],
                yaw_deg: 0.0,
            };
            o.parts = Some(match rng.random_range(0..4) {
                // L: a bar and a leg at one end.
                0 => vec![
                    part(a, t, 0.0, 0.0),
                    part(t, b, -a / 2.0 + t / 2.0, b / 2.0 - t / 2.0),
                ],
                // T: a bar and a leg in the middle.
                1 => vec![
                    part(a, t, 0.0, 0.0),
                    part(t, b, 0.0, -b / 2.0 - t / 2.0 + t),
                ],
                // U: a base and two legs.
                2 => vec![
                    part(a, t, 0.0, 0.0),
                    part(t, b, -a / 2.0 + t / 2.0, b / 2.0 - t / 2.0),
                    part(t, b, a / 2.0 - t / 2.0, b / 2.0 - t / 2.0),
                ],
                // A block with a handle loop on one side.
                _ => {
                    let w = uniform(rng, 0.04, 0.07);
                    let hl = uniform(rng, 0.02, 0.035);
                    let ht = t * 0.6;
                    vec![
                        BoxPart {
                            size_m: [w, w, h],
                            offset_m: [0.0, 0.0, 0.0],
                            yaw_deg: 0.0,
                        },
                        BoxPart {
                            size_m: [hl, ht, h * 0.6],
                            offset_m: [w / 2.0 + hl / 2.0, w / 4.0, 0.0],
                            yaw_deg: 0.0,
                        },
                        BoxPart {
                            size_m: [hl, ht, h * 0.6],
                            offset_m: [w / 2.0 + hl / 2.0, -w / 4.0, 0.0],
                            yaw_deg: 0.0,
                        },
                        BoxPart {
                            size_m: [ht, w / 2.0 + ht, h * 0.6],
                            offset_m: [w / 2.0 + hl, 0.0, 0.0],
                            yaw_deg: 0.0,
                        },
                    ]
                }
            });
        }
        "blobs" => {
            o.shape = "hull".into();
            let [ax, ay, az] = [
                uniform(rng, 0.015, 0.05),
                uniform(rng, 0.015, 0.045),
                uniform(rng, 0.012, 0.035),
            ];
            // Superellipsoid exponents below 2 keep the surface convex; below 1 it turns boxy.
            let (e1, e2) = (uniform(rng, 0.35, 1.6), uniform(rng, 0.35, 1.6));
            let sp = |c: f32, e: f32| c.signum() * c.abs().powf(e);
            let mut pts = Vec::new();
            for i in 0..=10 {
                let eta = -std::f32::consts::FRAC_PI_2 + std::f32::consts::PI * i as f32 / 10.0;
                for j in 0..20 {
                    let om = std::f32::consts::TAU * j as f32 / 20.0;
                    pts.push([
                        ax * sp(eta.cos(), e1) * sp(om.cos(), e2),
                        ay * sp(eta.cos(), e1) * sp(om.sin(), e2),
                        az * sp(eta.sin(), e1),
                    ]);
                }
            }
            o.points_m = Some(pts);
        }
        "prisms" => {
            o.shape = "hull".into();
            let n = rng.random_range(3..=8);
            let r = uniform(rng, 0.015, 0.045);
            let len = uniform(rng, 0.03, 0.12);
            let mut pts = Vec::new();
            for i in 0..n {
                let a = std::f32::consts::TAU * i as f32 / n as f32;
                for z in [-len / 2.0, len / 2.0] {
                    pts.push([r * a.cos(), r * a.sin(), z]);
                }
            }
            o.points_m = Some(pts);
            if rng.random_bool(0.5) {
                o.roll_deg = 90.0;
            }
        }
        "spheres" => {
            o.radius_m = Some(uniform(rng, 0.012, 0.04));
            if rng.random_bool(0.5) {
                o.shape = "sphere".into();
            } else {
                o.shape = "capsule".into();
                o.height_m = Some(uniform(rng, 0.02, 0.08));
                o.roll_deg = 90.0;
            }
        }
        _ => unreachable!("family names are checked by the caller"),
    }
    o
}

/// A bounding radius in the table plane, for keeping generated objects apart.
fn footprint_radius(o: &ObjectSpec) -> f32 {
    let r = match o.shape.as_str() {
        "box" => o.size_m.map(|s| (s[0].hypot(s[1])) / 2.0),
        "cylinder" | "capsule" if o.roll_deg != 0.0 => Some(
            (o.height_m.unwrap_or(0.0) / 2.0 + o.radius_m.unwrap_or(0.0))
                .max(o.radius_m.unwrap_or(0.0)),
        ),
        "cylinder" | "sphere" | "capsule" => o.radius_m,
        "hull" => o.points_m.as_ref().map(|p| {
            p.iter()
                .map(|q| q[0].hypot(q[1]).max(q[2].abs()))
                .fold(0.0, f32::max)
        }),
        "compound" => o.parts.as_ref().map(|ps| {
            ps.iter()
                .map(|p| p.offset_m[0].hypot(p.offset_m[1]) + p.size_m[0].hypot(p.size_m[1]) / 2.0)
                .fold(0.0, f32::max)
        }),
        _ => None,
    };
    r.unwrap_or(0.05)
}

/// `count` objects of `family` at the origin, named `{family}-{i}`; `None` for an unknown family.
pub fn generate(family: &str, count: usize, seed: u64) -> Option<Vec<ObjectSpec>> {
    if !is_family(family) {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut materials = material_rng(seed);
    Some(
        (0..count)
            .map(|i| {
                let mut o = make(family, &mut rng);
                o.name = Some(format!("{family}-{i}"));
                draw_material(&mut o, family, &mut materials);
                o
            })
            .collect(),
    )
}

/// What a mixed generator draws each object from.
#[derive(Debug, Clone, PartialEq)]
pub enum PoolItem {
    Family(String),
    /// A mesh file, as written in the suite.
    Mesh(String),
}

/// `count` objects, each drawn uniformly from `pool` (family names checked by the caller), named
/// `{family or mesh stem}-{i}`, with the family (or `mesh`) they came from. Meshes come at scale
/// 0.85 or 1 (the scales the unseen suite decomposes, so the hull cache serves them).
pub fn generate_from_pool(
    pool: &[PoolItem],
    count: usize,
    seed: u64,
) -> Vec<(ObjectSpec, Option<String>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut materials = material_rng(seed);
    (0..count)
        .map(|i| match &pool[rng.random_range(0..pool.len())] {
            PoolItem::Family(f) => {
                let mut o = make(f, &mut rng);
                o.name = Some(format!("{f}-{i}"));
                draw_material(&mut o, f, &mut materials);
                (o, Some(f.clone()))
            }
            PoolItem::Mesh(path) => {
                let stem = std::path::Path::new(path)
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "mesh".into());
                let mut o = ObjectSpec {
                    name: Some(format!("{stem}-{i}")),
                    shape: "mesh".into(),
                    path: Some(path.clone()),
                    scale: Some(if rng.random_bool(0.5) { 0.85 } else { 1.0 }),
                    yaw_deg: uniform(&mut rng, -180.0, 180.0),
                    color: Some(color(&mut rng)),
                    ..Default::default()
                };
                draw_material(&mut o, "mesh", &mut materials);
                (o, Some("mesh".into()))
            }
        })
        .collect()
}

/// Places `objects` without overlap within `area_radius_m` of `center_m`, keeping clear of the
/// `fixed` (hand-placed) objects. A lone object goes near the centre.
pub fn place(
    objects: &mut [ObjectSpec],
    fixed: &[ObjectSpec],
    center_m: [f32; 2],
    area_radius_m: f32,
    seed: u64,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut placed: Vec<([f32; 2], f32)> = fixed
        .iter()
        .map(|o| ([o.x_m, o.y_m], footprint_radius(o)))
        .collect();
    let alone = objects.len() == 1 && fixed.is_empty();
    for o in objects.iter_mut() {
        let r = footprint_radius(o);
        let mut pos = [
            center_m[0] + uniform(&mut rng, -0.01, 0.01),
            center_m[1] + uniform(&mut rng, -0.01, 0.01),
        ];
        if !alone {
            // Rejection sampling, growing the area when crowded; failing that, the spot with the
            // most clearance.
            let mut best = (f32::MIN, pos);
            for attempt in 0..400 {
                let grow = 1.0 + attempt as f32 / 200.0;
                let a = uniform(&mut rng, 0.0, std::f32::consts::TAU);
                let d = (area_radius_m * grow - r).max(0.0) * uniform(&mut rng, 0.0, 1.0f32).sqrt();
                let p = [center_m[0] + d * a.cos(), center_m[1] + d * a.sin()];
                let clearance = placed
                    .iter()
                    .map(|(q, rq)| (p[0] - q[0]).hypot(p[1] - q[1]) - rq - r)
                    .fold(f32::MAX, f32::min);
                if clearance > best.0 {
                    best = (clearance, p);
                }
                if clearance > 0.005 {
                    break;
                }
            }
            pos = best.1;
        }
        placed.push((pos, r));
        o.x_m = pos[0];
        o.y_m = pos[1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_family_draws_its_materials_from_its_stated_ranges() {
        for (family, _) in FAMILIES {
            let m = material(family);
            assert!(
                MATERIALS.iter().any(|(n, _)| n == family),
                "{family} has no material"
            );
            let objects = generate(family, 40, 11).unwrap();
            let densities: Vec<f32> = objects.iter().map(|o| o.density_kgpm3.unwrap()).collect();
            let frictions: Vec<f32> = objects.iter().map(|o| o.friction.unwrap()).collect();
            for (d, f) in densities.iter().zip(&frictions) {
                assert!(
                    (m.density_kgpm3.0..=m.density_kgpm3.1).contains(d),
                    "{family}: {d}"
                );
                assert!((m.friction.0..=m.friction.1).contains(f), "{family}: {f}");
            }
            let spread = |v: &[f32]| {
                v.iter().cloned().fold(f32::MIN, f32::max)
                    - v.iter().cloned().fold(f32::MAX, f32::min)
            };
            // Drawn, not one constant: 40 draws cover most of each range.
            assert!(spread(&densities) > 0.6 * (m.density_kgpm3.1 - m.density_kgpm3.0));
            assert!(spread(&frictions) > 0.6 * (m.friction.1 - m.friction.0));
        }
    }

    #[test]
    fn drawing_materials_leaves_the_shapes_as_the_seed_made_them() {
        // The shapes' generator never sees the materials' draws: the same objects come out of
        // `make` alone.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let alone: Vec<ObjectSpec> = (0..6).map(|_| make("polyhedra", &mut rng)).collect();
        let generated = generate("polyhedra", 6, 5).unwrap();
        for (a, g) in alone.iter().zip(&generated) {
            assert_eq!(a.points_m, g.points_m);
            assert_eq!(a.yaw_deg, g.yaw_deg);
            assert_eq!(a.color, g.color);
        }
    }
}
