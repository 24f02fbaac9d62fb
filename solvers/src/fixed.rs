//! What stays fixed during a solve: the bounds, the variables' scales and the patterns of
//! the derivatives.

use crate::nlp::NlpBounds;
use ad::Pattern;

/// The parts of a problem a solve does not change, borrowed: the bounds (the problem's
/// own), the trust-region scale of each variable, and the patterns of the Jacobian and of
/// the Hessian of the Lagrangian.
#[derive(Clone, Copy)]
pub(crate) struct FixedProblem<'a> {
    pub bounds: NlpBounds<'a>,
    pub scale: &'a [f64],
    pub jpat: &'a Pattern,
    pub hpat: &'a Pattern,
}
