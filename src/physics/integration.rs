//! rapier's integration parameters from a suite's `[physics]` section.

use rapier3d::prelude::*;

use crate::scene::spec::{FrictionModelSpec, PhysicsSpec};

/// rapier's settings from the suite's physics section, Z up.
pub fn integration_parameters(p: &PhysicsSpec) -> IntegrationParameters {
    IntegrationParameters {
        dt: p.dt_s,
        num_solver_iterations: p.solver_iterations,
        num_internal_pgs_iterations: p.pgs_iterations,
        num_internal_stabilization_iterations: p.stabilization_iterations,
        contact_softness: SpringCoefficients::new(
            p.contact_natural_frequency,
            p.contact_damping_ratio,
        ),
        static_contact_softness: SpringCoefficients::new(
            p.static_contact_natural_frequency,
            p.static_contact_damping_ratio,
        ),
        normalized_prediction_distance: p.prediction_distance_m,
        normalized_max_corrective_velocity: p.max_corrective_velocity_mps,
        contact_clustering: p.contact_clustering,
        warmstart_joints: p.warmstart_joints,
        friction_model: match p.friction_model {
            FrictionModelSpec::Simplified => FrictionModel::Simplified,
            FrictionModelSpec::Coulomb => FrictionModel::Coulomb,
        },
        contact_recycling: p.contact_recycling,
        friction_in_bias_pass: p.friction_in_bias_pass,
        ..IntegrationParameters::default()
    }
}
