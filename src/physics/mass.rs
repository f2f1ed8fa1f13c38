//! Mass properties of a collider, with its principal axes where they belong.
//!
//! rapier turns a collider's `mass` into mass properties by computing them at density 1 and
//! rescaling, and parry diagonalises each hull's inertia tensor with glamx's 3 × 3 eigen solver,
//! which gives up on an eigenvector when the squared cross products of the shifted tensor's
//! columns fall under an absolute 1e-20 and answers the x axis. A 10 cm hull at density 1 has an
//! inertia of ~1e-8 kg·m², its cross products ~1e-32: every mesh object given by mass kept the
//! right moments about the wrong axes. Measured: a standing can's smallest moment (about its
//! axis) was put about x, so graspsim spun the can about its axis as if it lay on its side. At a
//! density that scales the tensor to about 1, the solver's tolerance is far below every entry;
//! the moments are then rescaled to the real mass, which leaves the axes alone.

use rapier3d::math::{Matrix, Real, Vector};
use rapier3d::parry::mass_properties::MassProperties;
use rapier3d::parry::shape::Shape;

/// `shape`'s mass properties for a total mass of `mass_kg`, in the shape's frame.
pub fn with_mass(shape: &dyn Shape, mass_kg: Real) -> MassProperties {
    // At density 1 the mass is the volume; that much is exact whatever the eigen solver does.
    let volume = shape.mass_properties(1.0).mass();
    let half = shape.compute_local_aabb().half_extents();
    let r2 = half.length_squared();
    if !(volume > 0.0 && r2 > 0.0 && volume.is_finite() && r2.is_finite()) {
        let mut mp = shape.mass_properties(1.0);
        mp.set_mass(mass_kg, true);
        return mp;
    }
    // Inertia ~ density × volume × r²: about 1 at this density.
    let mut mp = shape.mass_properties(1.0 / (volume * r2));
    mp.set_mass(mass_kg, true);
    mp
}

/// Mass properties from a stated inertia tensor about `com` (the object's axes), as a URDF's
/// `<inertial>` gives them; refused when no rigid body could have it.
pub fn with_inertia_tensor(
    com: Vector,
    mass_kg: Real,
    tensor: Matrix,
) -> Result<MassProperties, String> {
    let scale = tensor
        .to_cols_array()
        .iter()
        .fold(0.0, |a: Real, v| a.max(v.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return Err("the tensor is zero".into());
    }
    // Diagonalised at unit scale, for the eigen solver's absolute tolerance (module docs).
    let unit = MassProperties::with_inertia_matrix(com, mass_kg, tensor * (1.0 / scale));
    let moments = unit.principal_inertia();
    let [a, b, c] = moments.to_array();
    // Negative eigenvalues come back as 0.
    if moments.min_element() < 1e-6 {
        return Err("its principal moments must all be positive".into());
    }
    // A mass distribution's moments obey the triangle inequality; 1 % slack for rounded figures.
    if a > 1.01 * (b + c) || b > 1.01 * (a + c) || c > 1.01 * (a + b) {
        return Err(format!(
            "its principal moments ({:.3e}, {:.3e}, {:.3e}) kg·m² break the triangle inequality \
             (each must be at most the sum of the other two): no rigid body has them",
            a * scale,
            b * scale,
            c * scale
        ));
    }
    Ok(MassProperties::with_principal_inertia_frame(
        com,
        mass_kg,
        moments * scale,
        unit.principal_inertia_local_frame,
    ))
}

/// `shape`'s mass properties at a density (kg/m³).
pub fn with_density(shape: &dyn Shape, density_kgpm3: Real) -> MassProperties {
    with_mass(shape, density_kgpm3 * shape.mass_properties(1.0).mass())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::math::{Pose, Rotation, Vector};
    use rapier3d::prelude::SharedShape;

    /// A 2 × 2 × 10 cm bar standing along z, built as a hull lying along y turned upright inside
    /// a compound (as a mesh object with an `<origin>` is built).
    fn standing_bar() -> SharedShape {
        let mut pts = Vec::new();
        for x in [-0.01f32, 0.01] {
            for y in [-0.05f32, 0.05] {
                for z in [-0.01f32, 0.01] {
                    pts.push(Vector::new(x, y, z));
                }
            }
        }
        let hull = SharedShape::convex_hull(&pts).unwrap();
        let upright = Rotation::from_axis_angle(Vector::X, std::f32::consts::FRAC_PI_2);
        SharedShape::compound(vec![(Pose::from_rotation(upright), hull)])
    }

    #[test]
    fn a_standing_bar_given_by_mass_spins_easily_about_its_own_axis() {
        let mp = with_mass(&*standing_bar(), 0.1);
        let moments = mp.principal_inertia();
        let axis = mp.principal_inertia_local_frame * Vector::X;
        // 0.1 kg × (0.02² + 0.02²) / 12 about the bar's axis, z.
        assert!((mp.mass() - 0.1).abs() < 1e-5);
        assert!((moments.x - 6.667e-6).abs() < 1e-7, "{moments:?}");
        assert!(
            axis.z.abs() > 0.999,
            "smallest moment about {axis:?}, not z"
        );
        // What rapier's own path (density 1, then rescaled) makes of the same bar.
        let mut naive = standing_bar().mass_properties(1.0);
        naive.set_mass(0.1, true);
        let naive_axis = naive.principal_inertia_local_frame * Vector::X;
        assert!(
            naive_axis.z.abs() < 0.5,
            "rapier's path got the axis right ({naive_axis:?}): this module may no longer be needed"
        );
    }

    #[test]
    fn density_and_mass_agree() {
        let bar = standing_bar();
        let a = with_density(&*bar, 500.0);
        let b = with_mass(&*bar, 500.0 * 0.02 * 0.02 * 0.1);
        assert!((a.mass() - b.mass()).abs() < 1e-6);
        assert!((a.principal_inertia() - b.principal_inertia()).length() < 1e-9);
    }
}
