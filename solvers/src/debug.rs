//! Diagnostics on request: the `SQP_DEBUG` environment variable. Its own module because
//! both the SQP iteration and the Newton steps print under it.

/// Whether `SQP_DEBUG` is set: the solver then prints to standard error why Newton
/// attempts are given up, the reductions of every QP trial step and the largest dual
/// residuals (read once per process).
pub(crate) fn debug_enabled() -> bool {
    static DEBUG: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *DEBUG.get_or_init(|| std::env::var_os("SQP_DEBUG").is_some())
}
