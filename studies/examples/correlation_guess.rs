//! How far a subject's start from the reference subject's solution is from feasible: the
//! constraint violation of the guess, summed per residual (l1), worst first. For checking
//! how a solution is moved onto another subject (`correlation::reference_guess`).
//!
//! `cargo run --release -p studies --example correlation_guess -- SUBJECT CONDITION [FOLDER]`
//!
//! CONDITION as in the `correlation_simulation` example; FOLDER the study's output folder
//! holding `runs/reference_<gait>.json` (default `results/correlation`). Three rows: the
//! reference subject itself (feasible), the subject with the fibre lengths as solved for
//! the reference's muscles, and the subject's guess as the study makes it. With
//! `SHOW_MUSCLES=1` it also prints, at nodes 0 and 10, each muscle's path length, tendon
//! slack length, fibre length and tendon force before and after the move.

use solvers::Nlp;
use std::collections::BTreeMap;
use studies::correlation::{build_tracking, reference_guess, reference_subject, simulation_on_disk, CorrelationConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = studies::cli::Positional::from_env();
    let number = |k: usize, default: usize| a.number(k, default);
    let (subject, condition) = (number(1, 1)?, number(2, 2)?);
    let folder = std::path::PathBuf::from(a.text(3, "results/correlation"));
    let cfg = CorrelationConfig {
        subjects: studies::subjects::SubjectDistribution {
            subjects: subject.max(1),
            ..CorrelationConfig::default().subjects
        },
        ..Default::default()
    };
    let (s, c, r) = simulation_on_disk(&cfg, subject, condition, &folder)?;
    let (s, c, r) = (&s, &c, &r);
    let reference = reference_subject(&cfg)?;
    let stage = cfg.problem.stages[0];
    for (who, subj, from) in
        [("reference", &reference, &reference), ("subject, fibres not moved", s, s), ("subject", s, &reference)]
    {
        let t = build_tracking(&cfg, subj, c, &stage)?;
        let y = reference_guess(
            &t,
            &r.solution,
            &from.params,
            subj.height_m / reference.height_m,
            c.speed_m_per_s / r.speed_m_per_s,
        )?;
        if who == "subject" && std::env::var_os("SHOW_MUSCLES").is_some() {
            let t0 = build_tracking(&cfg, &reference, c, &stage)?;
            let (v0, v1) = (t0.unpack(&r.solution), t.unpack(&y));
            for k in [0usize, 10] {
                for (j, (m0, m1)) in reference.params.muscles.iter().zip(&subj.params.muscles).enumerate() {
                    let (r0, r1) = (&v0.values[k], &v1.values[k]);
                    let (l0, l1) = (m0.length(&r0[3..9]), m1.length(&r1[3..9]));
                    println!(
                        "node {k} {:<22} lmt {l0:.4}->{l1:.4} slack {:.4}->{:.4} lce {:.3}->{:.3} see {:.3}->{:.3} (kept {:.3}) a {:.3}",
                        m0.hill.name, m0.hill.see_slack, m1.hill.see_slack, r0[18 + j], r1[18 + j],
                        m0.hill.see_force(l0, r0[18 + j]), m1.hill.see_force(l1, r1[18 + j]), m1.hill.see_force(l1, r0[18 + j]), r0[34+j]
                    );
                }
            }
        }
        let mut g = vec![0.0; t.m()];
        t.constraints(&y, &mut g).map_err(|e| format!("{e:?}"))?;
        let b = t.bounds();
        let mut per: BTreeMap<String, f64> = BTreeMap::new();
        let mut total = 0.0;
        for (i, v) in g.iter().enumerate() {
            let e = (b.g_lower[i] - v).max(v - b.g_upper[i]).max(0.0);
            total += e;
            let name = t.constraint_name(i);
            let name = name.split(": ").nth(1).unwrap_or(&name).to_string();
            *per.entry(name).or_default() += e;
        }
        let mut per: Vec<_> = per.into_iter().collect();
        per.sort_by(|a, b| b.1.total_cmp(&a.1));
        println!("{who} ({:.3} m, {:.1} kg): l1 violation {total:.3e}", subj.height_m, subj.mass_kg);
        for (n, v) in per.iter().take(12) {
            println!("    {n:<28} {v:.3e}");
        }
    }
    Ok(())
}
