//! Cross-crate integration tests (in `tests/`), and the README's code examples compiled
//! as doctests so that the README stays true.
#![doc = include_str!("../../README.md")]
