//! The solvers crate's integration tests, one binary (each module one subject).

mod hock_schittkowski;
mod nonmonotone;

use solvers::SqpSettings;

/// `base` with the changes `edit` makes.
fn edited(base: SqpSettings, edit: impl FnOnce(&mut SqpSettings)) -> SqpSettings {
    let mut s = base;
    edit(&mut s);
    s
}
