//! Grasp-frame conventions: where the grasp sets and detectors users bring put a hand's frame,
//! mapped onto graspsim's canonical grasp frame (at the TCP, x along the closing axis, −z along
//! the approach). A 4 × 4 pose given in a convention becomes a [`GraspPose`] with a frame.
//!
//! Each preset says where its definition comes from (the public code that draws or builds its
//! gripper); docs/grasp-frames.md has them side by side with a picture of each on the hand.

use rapier3d::math::{Pose, Rotation, Vector};

use super::{GraspPose, ROTATION_TOLERANCE};

/// A grasp-frame convention.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Convention {
    /// graspsim's own: the frame at the TCP, x closing, −z approaching.
    Graspsim,
    /// ACRONYM's Franka hand: origin at the hand's base, approach +z, fingers along ±x.
    Acronym,
    /// Contact-GraspNet's output: ACRONYM's Franka frame (it is trained on ACRONYM).
    ContactGraspnet,
    /// GraspGen's Franka hand: the hand's base frame, approach +z, fingers along ±x.
    GraspgenFranka,
    /// GraspGen's Robotiq 2F-140: the hand's base frame, approach +z, fingers along ±x.
    GraspgenRobotiq2f140,
    /// graspnetAPI (GraspNet-1Billion, AnyGrasp, GSNet): origin at the grasp point between the
    /// fingers, approach +x, closing along y.
    Graspnet,
}

impl Convention {
    pub const ALL: [Convention; 6] = [
        Convention::Graspsim,
        Convention::Acronym,
        Convention::ContactGraspnet,
        Convention::GraspgenFranka,
        Convention::GraspgenRobotiq2f140,
        Convention::Graspnet,
    ];

    /// The name a file, a flag or a detector's answer gives it.
    pub fn name(self) -> &'static str {
        match self {
            Convention::Graspsim => "graspsim",
            Convention::Acronym => "acronym",
            Convention::ContactGraspnet => "contact-graspnet",
            Convention::GraspgenFranka => "graspgen-franka",
            Convention::GraspgenRobotiq2f140 => "graspgen-robotiq-2f-140",
            Convention::Graspnet => "graspnet",
        }
    }

    pub fn parse(name: &str) -> Result<Convention, String> {
        Convention::ALL
            .into_iter()
            .find(|c| c.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Convention::ALL.iter().map(|c| c.name()).collect();
                format!(
                    "unknown grasp-frame convention {name:?} (known: {})",
                    names.join(", ")
                )
            })
    }

    /// Where the definition comes from.
    pub fn source(self) -> &'static str {
        match self {
            Convention::Graspsim => "graspsim's canonical palm frame (src/gripper/mod.rs)",
            Convention::Acronym => {
                "NVlabs/acronym, acronym_tools/acronym.py create_gripper_marker: fingers at \
                 x = ±0.041 m from z = 0.066 to 0.112 m; TCP at Contact-GraspNet's 0.1034 m"
            }
            Convention::ContactGraspnet => {
                "NVlabs/contact_graspnet, contact_graspnet.py build_6d_grasp: the frame \
                 gripper_depth = 0.1034 m behind the contact baseline along its z (approach), \
                 its x the closing direction; gripper_control_points/panda_gripper_coords.yml"
            }
            Convention::GraspgenFranka => {
                "NVlabs/GraspGen, config/grippers/franka_panda.yaml: approach +z, the ACRONYM \
                 Franka hand; TCP at 0.1034 m"
            }
            Convention::GraspgenRobotiq2f140 => {
                "NVlabs/GraspGen, config/grippers/robotiq_2f_140.yaml: approach [0, 0, 1], \
                 contact points at x = ±0.068 m, z = 0.195 m (its closing region's centre)"
            }
            Convention::Graspnet => {
                "graspnet/graspnetAPI, graspnetAPI/utils/utils.py plot_gripper_pro_max: the \
                 fingers' inner faces at y = ±width/2 reaching to x = depth, the base behind \
                 the origin along −x"
            }
        }
    }

    /// How far along the approach the TCP lies from this convention's origin (m).
    pub fn tcp_depth_m(self) -> f32 {
        match self {
            Convention::Graspsim | Convention::Graspnet => 0.0,
            Convention::Acronym | Convention::ContactGraspnet | Convention::GraspgenFranka => {
                0.1034
            }
            Convention::GraspgenRobotiq2f140 => 0.195,
        }
    }

    /// graspsim's canonical grasp frame in this convention's frame.
    pub fn canonical_in_convention(self) -> Pose {
        match self {
            Convention::Graspsim => Pose::IDENTITY,
            // Approach +z and closing x: the canonical frame is the origin moved the TCP's depth
            // along z and turned half round x (x stays, z points back at the hand).
            Convention::Acronym
            | Convention::ContactGraspnet
            | Convention::GraspgenFranka
            | Convention::GraspgenRobotiq2f140 => Pose::from_parts(
                Vector::new(0.0, 0.0, self.tcp_depth_m()),
                Rotation::from_rotation_x(std::f32::consts::PI),
            ),
            // Approach +x, closing y: canonical x = y, canonical z = −x, canonical y = −z.
            Convention::Graspnet => Pose::from_rotation(Rotation::from_mat3(
                &rapier3d::glamx::Mat3::from_cols(Vector::Y, -Vector::Z, -Vector::X),
            )),
        }
    }

    /// The grasp whose hand frame, in this convention, is at `pose` (world), opened
    /// `opening_m`.
    pub fn grasp(self, pose: &Pose, opening_m: f32) -> GraspPose {
        let tcp = *pose * self.canonical_in_convention();
        GraspPose::from_frame(
            tcp.translation.to_array(),
            tcp.rotation.to_array(),
            opening_m,
        )
    }
}

/// A 4 × 4 homogeneous transform (rows, as numpy writes one) as a pose; refused when its
/// rotation part is not a rotation (not orthonormal within [`ROTATION_TOLERANCE`], or a
/// reflection), a number is not finite, or its last row is not 0 0 0 1.
pub fn pose_from_matrix(m: &[[f32; 4]; 4]) -> Result<Pose, String> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err(format!(
            "the 4 × 4 pose {m:?} has a number that is not finite"
        ));
    }
    if m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(format!(
            "the 4 × 4 pose's last row is {:?}: a pose's is [0, 0, 0, 1]",
            m[3]
        ));
    }
    let col = |j: usize| Vector::new(m[0][j], m[1][j], m[2][j]);
    let r = rapier3d::glamx::Mat3::from_cols(col(0), col(1), col(2));
    let off = (r.transpose() * r - rapier3d::glamx::Mat3::IDENTITY)
        .to_cols_array()
        .iter()
        .fold(0.0f32, |a, v| a.max(v.abs()));
    if off > ROTATION_TOLERANCE || r.determinant() < 0.0 {
        return Err(format!(
            "the 4 × 4 pose's rotation part {:?} is not a rotation ({})",
            [&m[0][..3], &m[1][..3], &m[2][..3]],
            if off > ROTATION_TOLERANCE {
                format!("its columns are {off:.3} from orthonormal")
            } else {
                "it is a reflection: determinant −1".to_string()
            }
        ));
    }
    Ok(Pose::from_parts(
        col(3),
        Rotation::from_mat3(&r).normalize(),
    ))
}

/// A pose from a position and a unit quaternion (x, y, z, w).
pub fn pose_from_quaternion(position_m: [f32; 3], rotation: [f32; 4]) -> Result<Pose, String> {
    let probe = GraspPose::from_frame(position_m, rotation, 1.0);
    if let Some(p) = probe.problem() {
        return Err(p);
    }
    Ok(Pose::from_parts(
        Vector::from(position_m),
        Rotation::from_array(rotation).normalize(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_convention_closes_along_its_own_closing_axis_and_approaches_along_its_approach() {
        for c in Convention::ALL {
            let f = c.canonical_in_convention();
            let closing = f.rotation * Vector::X;
            let approach = f.rotation * -Vector::Z;
            let (want_closing, want_approach) = match c {
                Convention::Graspsim => (Vector::X, -Vector::Z),
                Convention::Graspnet => (Vector::Y, Vector::X),
                _ => (Vector::X, Vector::Z),
            };
            assert!(
                (closing - want_closing).length() < 1e-6,
                "{c:?} {closing:?}"
            );
            assert!(
                (approach - want_approach).length() < 1e-6,
                "{c:?} {approach:?}"
            );
            assert!(
                (f.translation - approach * c.tcp_depth_m()).length() < 1e-6,
                "{c:?}"
            );
            assert_eq!(Convention::parse(c.name()), Ok(c));
        }
        assert!(Convention::parse("franka")
            .unwrap_err()
            .contains("contact-graspnet"));
    }

    #[test]
    fn a_matrix_that_is_not_a_rotation_is_refused_naming_why() {
        let mut m = [
            [1.0, 0.0, 0.0, 0.1],
            [0.0, 1.0, 0.0, 0.2],
            [0.0, 0.0, 1.0, 0.3],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let p = pose_from_matrix(&m).unwrap();
        assert_eq!(p.translation, Vector::new(0.1, 0.2, 0.3));
        m[0][0] = 2.0;
        assert!(pose_from_matrix(&m).unwrap_err().contains("orthonormal"));
        m[0][0] = -1.0;
        assert!(pose_from_matrix(&m).unwrap_err().contains("reflection"));
        m[0][0] = f32::NAN;
        assert!(pose_from_matrix(&m).unwrap_err().contains("not finite"));
        m[0][0] = 1.0;
        m[3] = [0.0, 0.0, 1.0, 1.0];
        assert!(pose_from_matrix(&m).unwrap_err().contains("last row"));
        assert!(pose_from_quaternion([0.0; 3], [0.0, 0.0, 0.0, 2.0])
            .unwrap_err()
            .contains("not a rotation"));
    }

    #[test]
    fn a_top_down_frame_has_a_vertical_approach_and_keeps_its_yaw() {
        let r = Rotation::from_rotation_z(30f32.to_radians());
        let g = GraspPose::from_frame([0.1, 0.0, 0.05], r.to_array(), 0.05);
        assert!(g.approach_from_vertical_deg() < 1e-3);
        assert!((g.yaw_deg - 30.0).abs() < 1e-4, "{}", g.yaw_deg);
        // From the side: the approach level, 90° from vertical.
        let side = Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2);
        let g = GraspPose::from_frame([0.0; 3], side.to_array(), 0.05);
        assert!((g.approach_from_vertical_deg() - 90.0).abs() < 1e-3);
    }
}
