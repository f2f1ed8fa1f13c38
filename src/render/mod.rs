//! Stage 2, rendering: a top-down RGB-D camera (orthographic or pinhole) over the settled world,
//! one ray per pixel through rapier's query pipeline, with a real sensor's noise where the suite
//! asks for it.

pub mod camera;

use std::path::Path;

use image::{ImageBuffer, Luma, RgbImage};
use rapier3d::math::Vector;
use rapier3d::prelude::*;
use rayon::prelude::*;

pub use camera::{Camera, CameraFile, CameraInfo, Intrinsics, CAMERA_FRAME};

use crate::image_io::{self, write_png, ImageIoError};
use crate::physics::world::{decode_user_data, ColliderRole, World};
use crate::scene::mesh::Surface;
use crate::scene::{NoiseSpec, RenderSpec};

/// Colour of what lies beyond the table edge.
const BACKGROUND: [f32; 3] = [0.12, 0.12, 0.13];

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    File(#[from] ImageIoError),
}

/// What the camera saw.
#[derive(Debug, Clone)]
pub struct Frame {
    pub camera: Camera,
    pub rgb: RgbImage,
    /// Depth in metres: distance from the camera plane along its axis (−z), row-major, as a depth
    /// camera gives it (the table top reads `camera.height_m`); 0 where a ray hit nothing.
    pub depth_m: Vec<f32>,
    /// Instance ids, row-major: 0 for the table or background, k for the world's object k − 1.
    /// For labelling and evaluation only: detectors never see it (docs/architecture.md, the fairness rule).
    pub mask: Vec<u32>,
}

impl Frame {
    pub fn index(&self, u: u32, v: u32) -> usize {
        v as usize * self.camera.width_px as usize + u as usize
    }
    pub fn depth_at(&self, u: u32, v: u32) -> f32 {
        self.depth_m[self.index(u, v)]
    }

    /// Height above the table top at a pixel (0 where nothing was hit).
    pub fn height_at(&self, u: u32, v: u32) -> f32 {
        let d = self.depth_at(u, v);
        if d > 0.0 {
            self.camera.height_at(u as f32, v as f32, d)
        } else {
            0.0
        }
    }
    pub fn mask_at(&self, u: u32, v: u32) -> u32 {
        self.mask[self.index(u, v)]
    }

    /// The world grasp of a rectangle in this frame: through the depth under its centre (the
    /// table plane where there is none), as a robot would convert its detector's output.
    pub fn grasp_pose(&self, g: &crate::grasp::Grasp) -> crate::grasp::GraspPose {
        let (u, v) = (g.x.round(), g.y.round());
        let inside = u >= 0.0
            && v >= 0.0
            && u < self.camera.width_px as f32
            && v < self.camera.height_px as f32;
        let d = if inside {
            self.depth_at(u as u32, v as u32)
        } else {
            0.0
        };
        if d > 0.0 {
            self.camera.grasp_pose_at_depth(g, d)
        } else {
            self.camera.grasp_pose(g)
        }
    }

    /// Depth as the 16-bit PNG image (0.1 mm units, saturating at 6.5 m).
    pub fn depth_image(&self) -> ImageBuffer<Luma<u16>, Vec<u16>> {
        image_io::depth_png_image(self.camera.width_px, self.camera.height_px, &self.depth_m)
    }

    pub fn mask_image(&self) -> ImageBuffer<Luma<u16>, Vec<u16>> {
        let data = self
            .mask
            .iter()
            .map(|&m| m.min(u16::MAX as u32) as u16)
            .collect();
        ImageBuffer::from_raw(self.camera.width_px, self.camera.height_px, data)
            .expect("buffer size matches the camera")
    }

    /// Writes `rgb.png`, `depth.png`, `mask.png` and `camera.json` into `dir`, each whole or not
    /// at all.
    pub fn write_dir(&self, dir: &Path) -> Result<(), RenderError> {
        std::fs::create_dir_all(dir).map_err(|source| ImageIoError::Write {
            path: dir.into(),
            source,
        })?;
        write_png(&dir.join("rgb.png"), &self.rgb)?;
        write_png(&dir.join("depth.png"), &self.depth_image())?;
        write_png(&dir.join("mask.png"), &self.mask_image())?;
        let json = serde_json::to_string_pretty(&CameraFile::new(self.camera))
            .expect("plain data serialises");
        let path = dir.join("camera.json");
        Ok(image_io::write_bytes(&path, json.as_bytes())?)
    }
}

/// A deterministic hash of integers to [0, 1).
fn hash01(seed: u64, a: u64, b: u64) -> f32 {
    let h = crate::util::mix_seed(crate::util::mix_seed(seed, a), b);
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Smooth value noise in [0, 1) with cells of `cell` pixels.
fn value_noise(seed: u64, u: f32, v: f32, cell: f32) -> f32 {
    let (x, y) = (u / cell, v / cell);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let c = |dx: f32, dy: f32| hash01(seed, (x0 + dx) as i64 as u64, (y0 + dy) as i64 as u64);
    let top = c(0.0, 0.0) * (1.0 - sx) + c(1.0, 0.0) * sx;
    let bottom = c(0.0, 1.0) * (1.0 - sx) + c(1.0, 1.0) * sx;
    top * (1.0 - sy) + bottom * sy
}

/// Lighting and colours for one frame, after domain randomisation.
struct Look {
    light: Vector,
    ambient: f32,
    table: [f32; 3],
    objects: Vec<[f32; 3]>,
    /// By mask id: a textured or multi-material mesh's look, and the shift the domain
    /// randomisation gave its object's colour (applied to the surface's colours alike).
    surfaces: Vec<Option<(std::sync::Arc<Surface>, [f32; 3])>>,
    table_noise: f32,
    seed: u64,
}

impl Look {
    fn new(world: &World, spec: &RenderSpec, seed: u64) -> Look {
        let mut light = Vector::from(spec.light_dir);
        // By mask id: objects taken out of the world (a cleared clutter) keep the others' colours.
        let ids = world.objects.iter().map(|o| o.mask_id).max().unwrap_or(0) as usize;
        let mut objects = vec![[1.0, 0.0, 1.0]; ids];
        for o in &world.objects {
            objects[o.mask_id as usize - 1] = o.color;
        }
        let plain = objects.clone();
        let mut table = world.table_spec.color;
        if spec.randomize {
            let j = |k: u64| hash01(seed, 1, k) * 2.0 - 1.0;
            light += Vector::new(j(0), j(1), 0.0) * spec.light_jitter;
            for (i, c) in objects.iter_mut().enumerate() {
                for (ch, v) in c.iter_mut().enumerate() {
                    *v =
                        (*v + spec.color_jitter * j(10 + 3 * i as u64 + ch as u64)).clamp(0.0, 1.0);
                }
            }
            let t = spec.color_jitter * j(2);
            table = table.map(|v| (v + t).clamp(0.0, 1.0));
        }
        if light.z <= 0.05 {
            light.z = 0.05;
        }
        let mut surfaces = vec![None; ids];
        for o in &world.objects {
            if let Some(sf) = &o.surface {
                let k = o.mask_id as usize - 1;
                let shift = [0, 1, 2].map(|ch| objects[k][ch] - plain[k][ch]);
                surfaces[k] = Some((sf.clone(), shift));
            }
        }
        Look {
            light: light.normalize(),
            ambient: spec.ambient,
            table,
            objects,
            surfaces,
            table_noise: if spec.randomize {
                spec.table_noise
            } else {
                0.0
            },
            seed,
        }
    }

    /// An object's colour where a ray met it: its surface's (material, texture) where it has
    /// one and the ray met its visual mesh, else its flat colour.
    fn object_color(
        &self,
        id: u32,
        collider: &Collider,
        ray: &Ray,
        hit: &RayIntersection,
    ) -> [f32; 3] {
        let k = id as usize - 1;
        let flat = self.objects.get(k).copied().unwrap_or([1.0, 0.0, 1.0]);
        let Some(Some((surface, shift))) = self.surfaces.get(k) else {
            return flat;
        };
        let Some(mesh) = collider.shape().as_trimesh() else {
            return flat;
        };
        let t = hit.subshape as usize;
        let Some(&indices) = mesh.indices().get(t) else {
            return flat;
        };
        let local = collider
            .position()
            .inverse_transform_point(ray.point_at(hit.time_of_impact));
        let bary = barycentric(mesh.triangle(t as u32), local);
        match surface.color(indices, t, bary) {
            Some(c) => [0, 1, 2].map(|ch| (c[ch] + shift[ch]).clamp(0.0, 1.0)),
            None => flat,
        }
    }

    fn shade(&self, base: [f32; 3], normal: Vector) -> [f32; 3] {
        let lambert = normal.dot(self.light).max(0.0);
        let k = self.ambient + (1.0 - self.ambient) * lambert;
        base.map(|c| c * k)
    }
}

/// Renders RGB, depth and mask. `seed` drives domain randomisation when the spec enables it, and
/// the sensor noise when `noise` is given.
/// The world's broad phase must be current: call [`World::update_queries`] after moving bodies.
pub fn render(
    world: &World,
    camera: &Camera,
    spec: &RenderSpec,
    noise: Option<&NoiseSpec>,
    seed: u64,
) -> Frame {
    let look = Look::new(world, spec, seed);
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    let mut rgb = vec![0u8; w * h * 3];
    let mut depth_m = vec![0f32; w * h];
    let mut mask = vec![0u32; w * h];
    // Cosine between each hit's surface normal and the way back to the camera.
    let mut facing = vec![1f32; w * h];
    let pw = &world.physics;
    // A tilted camera sees the table further off than its height.
    let reach = if camera.is_top_down() { 1.0 } else { 4.0 };
    let max_toi = (camera.height_m + world.table_spec.thickness_m + 1.0) * reach;
    let seen = |_: ColliderHandle, c: &Collider| {
        let (_, role) = decode_user_data(c.user_data);
        matches!(role, ColliderRole::Solid | ColliderRole::VisualOnly)
    };
    let exposure = noise.map_or(1.0, |n| {
        1.0 + n.exposure_jitter * (2.0 * hash01(seed ^ 0xE7, 3, 5) - 1.0)
    });
    let rgb_sigma = noise.map_or(0.0, |n| n.rgb_sigma);
    rgb.par_chunks_mut(w * 3)
        .zip(depth_m.par_chunks_mut(w))
        .zip(mask.par_chunks_mut(w))
        .zip(facing.par_chunks_mut(w))
        .enumerate()
        .for_each(|(v, (((rgb_row, depth_row), mask_row), facing_row))| {
            let qp = world.query_pipeline(&seen);
            for u in 0..w {
                let (o, d) = camera.ray(u as f32, v as f32);
                // The direction's component along the optical axis is 1, so the time of impact
                // is the depth.
                let ray = Ray::new(Vector::new(o[0], o[1], o[2]), Vector::new(d[0], d[1], d[2]));
                let (color, depth, id) = match qp.cast_ray_and_get_normal(&ray, max_toi, true) {
                    Some((handle, hit)) => {
                        let (id, _) = decode_user_data(pw.colliders[handle].user_data);
                        let mut n = hit.normal;
                        if n.z < 0.0 && id != 0 {
                            // Rays starting inside nothing hit outer faces; a back face means a
                            // thin or open mesh seen from inside: light it as its front.
                            n = -n;
                        }
                        facing_row[u] = -n.dot(ray.dir.normalize());
                        let base = if id == 0 {
                            let mut c = look.table;
                            if look.table_noise > 0.0 {
                                let nz = value_noise(look.seed, u as f32, v as f32, 9.0) - 0.5
                                    + 0.5 * (hash01(look.seed ^ 0x55, u as u64, v as u64) - 0.5);
                                c = c.map(|x| (x + look.table_noise * nz).clamp(0.0, 1.0));
                            }
                            c
                        } else {
                            look.object_color(id, &pw.colliders[handle], &ray, &hit)
                        };
                        (look.shade(base, n), hit.time_of_impact, id)
                    }
                    None => (BACKGROUND, 0.0, 0),
                };
                for (ch, c) in color.iter().enumerate() {
                    let mut c = c * exposure;
                    if rgb_sigma > 0.0 {
                        c += rgb_sigma * gaussian(seed ^ 0xC0, (v * w + u) as u64, ch as u64);
                    }
                    rgb_row[u * 3 + ch] = (c.clamp(0.0, 1.0) * 255.0).round() as u8;
                }
                depth_row[u] = depth;
                mask_row[u] = id;
            }
        });
    if let Some(n) = noise {
        depth_m = noisy_depth(&depth_m, &facing, w, h, n, seed);
    }
    Frame {
        camera: *camera,
        rgb: RgbImage::from_raw(camera.width_px, camera.height_px, rgb)
            .expect("buffer size matches the camera"),
        depth_m,
        mask,
    }
}

/// Barycentric coordinates of `p` (on or near the triangle's plane) in `tri`.
fn barycentric(tri: Triangle, p: Vector) -> [f32; 3] {
    let (e0, e1, ep) = (tri.b - tri.a, tri.c - tri.a, p - tri.a);
    let (d00, d01, d11) = (e0.dot(e0), e0.dot(e1), e1.dot(e1));
    let (d20, d21) = (ep.dot(e0), ep.dot(e1));
    let det = d00 * d11 - d01 * d01;
    if det.abs() < f32::EPSILON * d00.max(d11).max(f32::MIN_POSITIVE) {
        return [1.0, 0.0, 0.0];
    }
    let v = (d11 * d20 - d01 * d21) / det;
    let w = (d00 * d21 - d01 * d20) / det;
    [1.0 - v - w, v, w]
}

/// A standard normal deviate from integers (Box–Muller on two hashes).
fn gaussian(seed: u64, a: u64, b: u64) -> f32 {
    let u1 = hash01(seed, a, 2 * b).max(1e-7);
    let u2 = hash01(seed, a, 2 * b + 1);
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// What a structured-light or stereo depth sensor returns of an ideal depth image: no return
/// at silhouette edges (a neighbour's depth jumps by more than `edge_jump_m`) and on faces
/// turned away from the camera, an error whose σ grows with the square of the depth, and
/// readings rounded to the sensor's step.
fn noisy_depth(
    depth: &[f32],
    facing: &[f32],
    w: usize,
    h: usize,
    n: &NoiseSpec,
    seed: u64,
) -> Vec<f32> {
    let steep_cos = n.steep_deg.to_radians().cos();
    let mut out = vec![0f32; depth.len()];
    out.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, out) in row.iter_mut().enumerate() {
            let i = v * w + u;
            let d = depth[i];
            if d <= 0.0 || facing[i] < steep_cos {
                continue;
            }
            let edge = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]
                .iter()
                .any(|&(du, dv)| {
                    let (nu, nv) = (u as i64 + du, v as i64 + dv);
                    if nu < 0 || nv < 0 || nu >= w as i64 || nv >= h as i64 {
                        return false;
                    }
                    let e = depth[nv as usize * w + nu as usize];
                    e <= 0.0 || (e - d).abs() > n.edge_jump_m
                });
            if edge {
                continue;
            }
            let mut z = d + n.depth_sigma_at_1m_m * d * d * gaussian(seed ^ 0xDE, i as u64, 0);
            if n.depth_step_m > 0.0 {
                z = (z / n.depth_step_m).round() * n.depth_step_m;
            }
            *out = z.max(0.0);
        }
    });
    out
}
