//! How a mesh is discretised and closed: the collocation scheme, and the boundary (open,
//! or periodic through a signed permutation with shift). Both the problem builder and the
//! interval blocks need them, so they live apart from either.

/// Collocation scheme (see the crate docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    /// f(x_b, (x_b − x_a)/h, u_b) = 0.
    BackwardEuler,
    /// f((x_a + x_b)/2, (x_b − x_a)/h, (u_a + u_b)/2) = 0.
    Midpoint,
}

/// A signed permutation with shift: the state after the last node is
/// `x_next[i] = x_sign[i]·x_0[x_index[i]] + x_shift[i]`, the control `u_next[i] = u_0[u_index[i]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct StateMap {
    /// Source state of each state.
    pub x_index: Vec<usize>,
    /// Sign of each state.
    pub x_sign: Vec<f64>,
    /// Shift of each state.
    pub x_shift: Vec<f64>,
    /// Additional shift per second of duration (used when the duration is free, e.g. a
    /// forward translation of v·T/2 over a half gait cycle is `v/2` here and 0 in `x_shift`).
    pub x_shift_per_second: Vec<f64>,
    /// Source control of each control.
    pub u_index: Vec<usize>,
}

impl StateMap {
    /// Plain periodicity: x(T) = x(0), u(T) = u(0).
    pub fn identity(nx: usize, nu: usize) -> Self {
        Self {
            x_index: (0..nx).collect(),
            x_sign: vec![1.0; nx],
            x_shift: vec![0.0; nx],
            x_shift_per_second: vec![0.0; nx],
            u_index: (0..nu).collect(),
        }
    }
}

/// What closes the mesh.
#[derive(Clone, Debug, PartialEq)]
pub enum Boundary {
    /// Nodes 0 … N−1, N−1 intervals; end conditions through node bounds.
    Open,
    /// N intervals: the last one closes onto node 0 through the map.
    Periodic(StateMap),
}
