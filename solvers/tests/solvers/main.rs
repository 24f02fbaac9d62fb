//! The solvers crate's integration tests, one binary (each module one subject).

mod hock_schittkowski;
mod nonmonotone;
