//! The models crate's integration tests, one binary (each module one subject).

mod gait2d;
mod gait2d_metabolic;
mod gait2d_structured;
mod metabolics_cases;
mod metabolics_properties;
mod muscle;
