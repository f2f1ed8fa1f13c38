//! Mesh files (OBJ, STL) and their convex decomposition, cached on disk.
//!
//! VHACD costs 150–400 ms for a 2k-triangle mesh, far more than settling a scene, so hulls are
//! computed once per (file content, scale, parameters) and kept in a cache folder.

use std::fs;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use parry3d::transformation::vhacd::{VHACDParameters, VHACD};
use rapier3d::math::Vector;
use rapier3d::prelude::SharedShape;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::SceneError;

/// How a mesh collides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshCollision {
    /// Convex decomposition (parry's VHACD): non-convex objects keep their concavities.
    Vhacd,
    /// One convex hull: fast, exact for convex meshes.
    Hull,
    /// One convex hull per object (`o`/`g` group) of the file: what PyBullet builds from a mesh,
    /// and how object URDFs made of convex parts are meant to collide.
    Parts,
}

impl MeshCollision {
    pub fn parse(s: &str) -> Result<MeshCollision, super::object::SpecError> {
        match s {
            "vhacd" => Ok(MeshCollision::Vhacd),
            "hull" => Ok(MeshCollision::Hull),
            "parts" => Ok(MeshCollision::Parts),
            other => Err(super::object::SpecError(format!(
                "unknown `collision` {other:?}: use \"vhacd\", \"hull\" or \"parts\""
            ))),
        }
    }
}

/// A triangle mesh in metres, in the object frame.
#[derive(Debug, Clone)]
pub struct TriMeshData {
    pub vertices: Vec<Vector>,
    pub indices: Vec<[u32; 3]>,
    /// Where each of the file's objects starts in `indices` (one entry for STL).
    pub part_starts: Vec<usize>,
    /// How it looks, where the file says (an OBJ's MTL materials).
    pub surface: Option<Surface>,
    /// What the file states that could not be used and what was used instead (a material
    /// library or texture that is named but missing), each naming the file.
    pub warnings: Vec<String>,
}

/// A mesh's look from its OBJ materials: each triangle's material, and texture coordinates per
/// vertex where a material has a texture map.
#[derive(Debug, Clone, Default)]
pub struct Surface {
    pub materials: Vec<SurfaceMaterial>,
    /// Per triangle, an index into `materials` or [`OWN_COLOR`].
    pub triangle_material: Vec<u32>,
    /// Per vertex (OBJ's `vt`, v up from the image's bottom); empty when the file has none.
    pub uv: Vec<[f32; 2]>,
}

/// A triangle without a material (a URDF part whose mesh has none): the object's flat colour.
pub const OWN_COLOR: u32 = u32::MAX;

#[derive(Debug, Clone)]
pub struct SurfaceMaterial {
    /// MTL `Kd`.
    pub diffuse: [f32; 3],
    /// MTL `map_Kd`, multiplied by the diffuse colour as renderers do.
    pub texture: Option<std::sync::Arc<image::RgbImage>>,
}

impl SurfaceMaterial {
    /// The colour at texture coordinates `uv` (repeating; bilinear).
    pub fn color_at(&self, uv: [f32; 2]) -> [f32; 3] {
        let Some(t) = &self.texture else {
            return self.diffuse;
        };
        let (w, h) = (t.width() as f32, t.height() as f32);
        let x = uv[0].rem_euclid(1.0) * w - 0.5;
        let y = (1.0 - uv[1].rem_euclid(1.0)) * h - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let texel = |dx: f32, dy: f32| {
            let px = (x0 + dx).rem_euclid(w) as u32;
            let py = (y0 + dy).rem_euclid(h) as u32;
            t.get_pixel(px.min(t.width() - 1), py.min(t.height() - 1)).0
        };
        let mut out = [0.0; 3];
        for (ch, o) in out.iter_mut().enumerate() {
            let c = |dx, dy| texel(dx, dy)[ch] as f32 / 255.0;
            let top = c(0.0, 0.0) * (1.0 - fx) + c(1.0, 0.0) * fx;
            let bottom = c(0.0, 1.0) * (1.0 - fx) + c(1.0, 1.0) * fx;
            *o = (top * (1.0 - fy) + bottom * fy) * self.diffuse[ch];
        }
        out
    }
}

impl Surface {
    /// The colour of triangle `triangle` at barycentric coordinates `bary` (of its three
    /// vertices, in `indices` order); `None` for the object's own colour.
    pub fn color(&self, indices: [u32; 3], triangle: usize, bary: [f32; 3]) -> Option<[f32; 3]> {
        let m = self
            .materials
            .get(*self.triangle_material.get(triangle)? as usize)?;
        if m.texture.is_none() || self.uv.is_empty() {
            return Some(m.diffuse);
        }
        let mut uv = [0.0; 2];
        for (k, &i) in indices.iter().enumerate() {
            let t = self.uv.get(i as usize)?;
            uv[0] += bary[k] * t[0];
            uv[1] += bary[k] * t[1];
        }
        Some(m.color_at(uv))
    }

    /// Appends `other` (whose triangles and vertices follow this one's).
    pub fn extend(&mut self, other: &Surface, vertices_before: usize, vertices_after: usize) {
        let offset = self.materials.len() as u32;
        self.materials.extend(other.materials.iter().cloned());
        self.triangle_material
            .extend(other.triangle_material.iter().map(|&m| {
                if m == OWN_COLOR {
                    m
                } else {
                    m + offset
                }
            }));
        if !other.uv.is_empty() || !self.uv.is_empty() {
            self.uv.resize(vertices_before, [0.0; 2]);
            self.uv.extend(other.uv.iter().copied());
            self.uv.resize(vertices_after, [0.0; 2]);
        }
    }
}

fn mesh_err(path: &Path, message: impl Into<String>) -> SceneError {
    SceneError::Mesh {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Loads an OBJ or STL file (by extension) and scales it.
pub fn load_mesh(path: &Path, scale: Vector) -> Result<TriMeshData, SceneError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let mut m = match ext.as_str() {
        "obj" => load_obj(path)?,
        "stl" => load_stl(path)?,
        _ => {
            return Err(mesh_err(
                path,
                format!("unsupported mesh format {ext:?}: use .obj or .stl"),
            ))
        }
    };
    for v in &mut m.vertices {
        *v *= scale;
    }
    m.validate(path)?;
    Ok(m)
}

fn load_obj(path: &Path) -> Result<TriMeshData, SceneError> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, materials) =
        tobj::load_obj(path, &opts).map_err(|e| mesh_err(path, format!("cannot read OBJ: {e}")))?;
    // A collision mesh's look does not matter and exporters leave stale `mtllib` lines: a
    // material library or texture that cannot be read is a warning, and the object its own colour.
    let mut warnings = Vec::new();
    let materials = materials.unwrap_or_else(|e| {
        warnings.push(format!(
            "mesh {}: its material library (mtllib) cannot be read ({e}); it takes the object's \
             colour instead",
            path.display()
        ));
        Vec::new()
    });
    let dir = path.parent().unwrap_or(Path::new("."));
    let materials = materials
        .iter()
        .map(|m| {
            let texture = match m.diffuse_texture.as_deref() {
                Some(name) => match load_texture(path, &dir.join(name)) {
                    Ok(t) => Some(std::sync::Arc::new(t)),
                    Err(e) => {
                        warnings.push(format!(
                            "{e}; material {:?} takes its diffuse colour (Kd) instead",
                            m.name
                        ));
                        None
                    }
                },
                None => None,
            };
            SurfaceMaterial {
                diffuse: m.diffuse.unwrap_or([0.8; 3]).map(|c| c.clamp(0.0, 1.0)),
                texture,
            }
        })
        .collect::<Vec<_>>();
    let mut data = TriMeshData {
        vertices: Vec::new(),
        indices: Vec::new(),
        part_starts: Vec::new(),
        surface: None,
        warnings,
    };
    let mut triangle_material = Vec::new();
    let mut uv = Vec::new();
    for model in models {
        data.part_starts.push(data.indices.len());
        let base = data.vertices.len() as u32;
        let m = &model.mesh;
        let n = m.positions.len() / 3;
        data.vertices.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Vector::new(p[0], p[1], p[2])),
        );
        // With `single_index` the texture coordinates follow the positions.
        if m.texcoords.len() == 2 * n {
            uv.resize(base as usize, [0.0; 2]);
            uv.extend(m.texcoords.chunks_exact(2).map(|t| [t[0], t[1]]));
        }
        for tri in m.indices.chunks_exact(3) {
            data.indices
                .push([base + tri[0], base + tri[1], base + tri[2]]);
            // A group without `usemtl` takes the first material, as viewers show it.
            triangle_material.push(m.material_id.unwrap_or(0) as u32);
        }
    }
    if !materials.is_empty() {
        if !uv.is_empty() {
            uv.resize(data.vertices.len(), [0.0; 2]);
        }
        data.surface = Some(Surface {
            materials,
            triangle_material,
            uv,
        });
    }
    Ok(data)
}

/// A texture map: PNG or JPEG, named by an MTL file beside `mesh`.
fn load_texture(mesh: &Path, file: &Path) -> Result<image::RgbImage, SceneError> {
    image::ImageReader::open(file)
        .and_then(|r| r.with_guessed_format())
        .map_err(|e| mesh_err(mesh, format!("texture {}: {e}", file.display())))?
        .decode()
        .map(|i| i.to_rgb8())
        .map_err(|e| {
            mesh_err(
                mesh,
                format!("texture {} cannot be decoded: {e}", file.display()),
            )
        })
}

fn load_stl(path: &Path) -> Result<TriMeshData, SceneError> {
    let file = fs::File::open(path).map_err(|e| mesh_err(path, format!("cannot open: {e}")))?;
    let mesh = stl_io::read_stl(&mut BufReader::new(file))
        .map_err(|e| mesh_err(path, format!("cannot read STL: {e}")))?;
    Ok(TriMeshData {
        vertices: mesh
            .vertices
            .iter()
            .map(|v| Vector::new(v.0[0], v.0[1], v.0[2]))
            .collect(),
        indices: mesh
            .faces
            .iter()
            .map(|f| f.vertices.map(|i| i as u32))
            .collect(),
        part_starts: vec![0],
        surface: None,
        warnings: Vec::new(),
    })
}

impl TriMeshData {
    fn validate(&self, path: &Path) -> Result<(), SceneError> {
        if self.indices.is_empty() {
            return Err(mesh_err(path, "the mesh has no triangles"));
        }
        if self.vertices.iter().any(|v| !v.is_finite()) {
            return Err(mesh_err(
                path,
                "the mesh has a vertex that is not a finite number",
            ));
        }
        let n = self.vertices.len() as u32;
        if let Some(t) = self.indices.iter().find(|t| t.iter().any(|&i| i >= n)) {
            return Err(mesh_err(
                path,
                format!("triangle {t:?} refers to a missing vertex"),
            ));
        }
        Ok(())
    }

    /// The exact surface, for rendering.
    pub fn visual_shape(&self, path: &Path) -> Result<SharedShape, SceneError> {
        SharedShape::trimesh(self.vertices.clone(), self.indices.clone())
            .map_err(|e| mesh_err(path, format!("not a usable triangle mesh: {e}")))
    }

    fn convex_hull(&self, path: &Path) -> Result<SharedShape, SceneError> {
        solid_hull(&self.vertices)
            .ok_or_else(|| mesh_err(path, "the mesh has no volume (flat or degenerate)"))
    }

    /// One hull per object of the file; objects without volume are skipped (none left is an error).
    fn part_hulls(&self, path: &Path) -> Result<Vec<SharedShape>, SceneError> {
        let mut ends: Vec<usize> = self.part_starts.iter().skip(1).copied().collect();
        ends.push(self.indices.len());
        let hulls: Vec<SharedShape> = self
            .part_starts
            .iter()
            .zip(ends)
            .filter_map(|(&a, b)| {
                let pts: Vec<Vector> = self.indices[a..b]
                    .iter()
                    .flatten()
                    .map(|&i| self.vertices[i as usize])
                    .collect();
                solid_hull(&pts)
            })
            .collect();
        if hulls.is_empty() {
            return Err(mesh_err(
                path,
                "no part of the mesh has a volume (flat or degenerate)",
            ));
        }
        Ok(hulls)
    }
}

/// Parameters of the decomposition; part of the cache key.
fn vhacd_params() -> VHACDParameters {
    VHACDParameters {
        resolution: 64,
        max_convex_hulls: 16,
        ..Default::default()
    }
}

#[derive(Serialize, Deserialize)]
struct CachedHulls {
    key: String,
    hulls: Vec<Vec<[f32; 3]>>,
}

/// Where decompositions are kept. `None` disables the disk cache (decompose every time).
#[derive(Debug, Clone, Default)]
pub struct MeshCache {
    pub dir: Option<PathBuf>,
}

impl MeshCache {
    /// `$GRASPSIM_CACHE`, else `$XDG_CACHE_HOME/graspsim`, else `~/.cache/graspsim`.
    pub fn from_env() -> MeshCache {
        let dir = std::env::var_os("GRASPSIM_CACHE")
            .map(PathBuf::from)
            .or_else(|| {
                std::env::var_os("XDG_CACHE_HOME").map(|d| PathBuf::from(d).join("graspsim"))
            })
            .or_else(|| std::env::var_os("HOME").map(|d| PathBuf::from(d).join(".cache/graspsim")));
        MeshCache { dir }
    }

    /// Convex pieces for a mesh.
    pub fn collision_hulls(
        &self,
        path: &Path,
        scale: Vector,
        mode: MeshCollision,
        mesh: &TriMeshData,
    ) -> Result<Vec<SharedShape>, SceneError> {
        match mode {
            MeshCollision::Hull => return Ok(vec![mesh.convex_hull(path)?]),
            MeshCollision::Parts => return mesh.part_hulls(path),
            MeshCollision::Vhacd => {}
        }
        let bytes = fs::read(path).map_err(|e| mesh_err(path, format!("cannot read: {e}")))?;
        let params = vhacd_params();
        let mut h = Sha256::new();
        h.update(&bytes);
        for c in scale.to_array() {
            h.update(c.to_le_bytes());
        }
        h.update(format!(
            "{:?}/{}/{}",
            mode, params.resolution, params.max_convex_hulls
        ));
        let key = format!("{:x}", h.finalize());
        let file = self
            .dir
            .as_ref()
            .map(|d| d.join("vhacd").join(format!("{key}.json")));

        if let Some(f) = &file {
            if let Ok(text) = fs::read_to_string(f) {
                if let Ok(c) = serde_json::from_str::<CachedHulls>(&text) {
                    if c.key == key {
                        let shapes = hulls_to_shapes(&c.hulls);
                        if !shapes.is_empty() {
                            return Ok(shapes);
                        }
                    }
                }
            }
        }
        let decomp = VHACD::decompose(&params, &mesh.vertices, &mesh.indices, true);
        let hulls: Vec<Vec<[f32; 3]>> = decomp
            .compute_exact_convex_hulls(&mesh.vertices, &mesh.indices)
            .into_iter()
            .map(|(pts, _)| pts.iter().map(|p| p.to_array()).collect())
            .collect();
        let shapes = hulls_to_shapes(&hulls);
        if shapes.is_empty() {
            // VHACD finds no volume in open or flat meshes; one hull is the honest fallback.
            return Ok(vec![mesh.convex_hull(path)?]);
        }
        if let Some(f) = &file {
            // A cache write failure costs time next run, nothing else: not an error.
            let c = CachedHulls { key, hulls };
            if let Ok(text) = serde_json::to_string(&c) {
                let _ = crate::util::write_atomic(f, text.as_bytes());
            }
        }
        Ok(shapes)
    }
}

/// The convex hull of `points` if it encloses a volume (parry returns flat hulls for coplanar
/// points, which would be massless bodies).
pub fn solid_hull(points: &[Vector]) -> Option<SharedShape> {
    let hull = SharedShape::convex_hull(points)?;
    let volume = hull.mass_properties(1.0).mass();
    (volume.is_finite() && volume > 1e-12).then_some(hull)
}

fn hulls_to_shapes(hulls: &[Vec<[f32; 3]>]) -> Vec<SharedShape> {
    hulls
        .iter()
        .filter_map(|h| {
            let pts: Vec<Vector> = h.iter().map(|p| Vector::from(*p)).collect();
            solid_hull(&pts)
        })
        .collect()
}
