//! The studies crate's integration tests, one binary (each module one subject).

mod correlation_study;
mod gait_converges;
mod gait_study;
mod reaching_pipeline;
mod workers;
