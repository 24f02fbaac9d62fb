//! Reading criterion's estimates back, so benchmarks can print cost *ratios* measured in
//! the same run (criterion itself prints only absolute times).

/// Mean time \[ns\] of benchmark `group/function/parameter` from criterion's
/// `target/criterion/.../new/estimates.json`, if it exists.
pub fn criterion_mean_ns(target_dir: &str, group: &str, function: &str, parameter: &str) -> Option<f64> {
    let path = format!("{target_dir}/criterion/{group}/{function}/{parameter}/new/estimates.json");
    let text = std::fs::read_to_string(path).ok()?;
    // {"mean":{"confidence_interval":{...},"point_estimate":X,...},...}
    let mean = &text[text.find("\"mean\"")?..];
    let pe = &mean[mean.find("\"point_estimate\":")? + "\"point_estimate\":".len()..];
    let end = pe.find([',', '}'])?;
    pe[..end].trim().parse().ok()
}

/// The cargo target directory as benchmarks see it.
pub fn target_dir(manifest_dir: &str) -> String {
    std::env::var("CARGO_TARGET_DIR").unwrap_or_else(|_| format!("{manifest_dir}/../target"))
}
