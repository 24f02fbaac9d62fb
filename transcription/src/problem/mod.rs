//! The problem builder and the transcribed NLP, one file per part:
//! - `builder`: [`OcpProblem`], the goals, constraints and bounds of a problem;
//! - `structure`: [`Transcription`], the NLP's variables, rows and patterns, built once;
//! - `evaluation`: the NLP's values and derivatives (the [`Nlp`](solvers::Nlp) impl);
//! - `guess`: packing, initial guesses and the interpolation between meshes.

mod builder;
mod evaluation;
mod guess;
mod structure;

pub use builder::OcpProblem;
pub use structure::Transcription;

/// Misuse of the builder: sizes, bounds or names that do not fit the model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProblemError {
    /// A setting is invalid.
    #[error("invalid problem: {0}")]
    Invalid(String),
    /// A name is not a state or control of the model.
    #[error("`{0}` is not a state or control of the model")]
    UnknownVariable(String),
}
