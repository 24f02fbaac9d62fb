//! Every row of `data/metabolics_cases.csv` (independently computed from the spec and
//! cross-checked against OpenSim's probe) reproduced to 1e-9 relative, and the Umberger
//! 2003 Fig. 1 reference points within 1 W/kg for UMB10 (and missed by KDB18's cap).

use models::metabolics::*;
use std::collections::HashMap;

/// Split one CSV line, honouring double quotes.
fn split_csv(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    for ch in line.chars() {
        match ch {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            c => cur.push(c),
        }
    }
    out.push(cur);
    out
}

fn rows() -> Vec<HashMap<String, String>> {
    let text = include_str!("../../../data/metabolics_cases.csv");
    let mut lines = text.lines();
    let header = split_csv(lines.next().unwrap());
    lines.filter(|l| !l.trim().is_empty()).map(|l| header.iter().cloned().zip(split_csv(l)).collect()).collect()
}

fn num(r: &HashMap<String, String>, k: &str) -> f64 {
    r[k].parse().unwrap_or_else(|_| panic!("{}: column {k} = `{}`", r["case_id"], r[k]))
}

fn model_for(r: &HashMap<String, String>) -> AnyEnergyModel {
    let s = num(r, "S");
    match r["model"].as_str() {
        "CONT18" => AnyEnergyModel::Continuous(Continuous2018 {
            eps: num(r, "eps"),
            recruitment: if r["threshold_recruitment"] == "1" {
                ContinuousRecruitment::Threshold
            } else {
                ContinuousRecruitment::Constant
            },
            work_form: match r["work_form"].as_str() {
                "PowerMax" => WorkForm::PowerMax,
                "ShorteningVelocity" => WorkForm::ShorteningVelocity,
                other => panic!("unknown work form {other}"),
            },
            aerobic_s: s,
        }),
        name => match AnyEnergyModel::from_name(name, 1e-3).unwrap() {
            AnyEnergyModel::Umberger(u) => AnyEnergyModel::Umberger(u.with_aerobic_s(s)),
            m => m,
        },
    }
}

fn params_state(r: &HashMap<String, String>) -> (MuscleEnergyParams, MuscleState<f64>) {
    let p = MuscleEnergyParams {
        fmax: 1.0,
        lceopt: 1.0,
        mass: 1.0 / num(r, "k_w_J_per_kg"),
        fast_twitch: num(r, "FT_fraction"),
        vmax_ft: num(r, "vmaxFT_lopt_per_s"),
        arel: 0.25,
        gmax: 1.5,
    };
    let s = MuscleState {
        excitation: num(r, "u"),
        activation: num(r, "a"),
        lce_norm: num(r, "lce_norm"),
        vce_norm: num(r, "vce_lopt_per_s"),
        fce_norm: num(r, "Fce_over_Fmax"),
        fiso: num(r, "Fiso"),
    };
    (p, s)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn every_case_reproduced() {
    let rows = rows();
    assert!(rows.len() >= 50, "expected the full case table, found {} rows", rows.len());
    let mut failures = Vec::new();
    for r in &rows {
        let (p, s) = params_state(r);
        let m = model_for(r);
        let e = m.rate_checked(&p, &s).unwrap();
        let big_a = match &m {
            AnyEnergyModel::Continuous(c) => continuous_activation_factor(s.excitation, s.activation, c.eps),
            _ => umberger_activation_factor(s.excitation, s.activation),
        };
        for (what, got, col) in [
            ("A", big_a, "A"),
            ("h_AM", e.activation_maintenance, "h_AM_W_per_kg"),
            ("h_SL", e.shortening_lengthening, "h_SL_W_per_kg"),
            ("w_CE", e.work, "w_CE_W_per_kg"),
            ("Edot", e.total, "Edot_W_per_kg"),
        ] {
            let want = num(r, col);
            if !close(got, want) {
                failures.push(format!("{} {}: {what} = {got:.15e}, expected {want:.15e}", r["case_id"], r["model"]));
            }
        }
    }
    assert!(failures.is_empty(), "{} mismatches:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn umberger_2003_figure_1() {
    // UMB10's cap placement reproduces the published figure; KDB18's misses it at fast
    // shortening (v_n ≤ −0.5) by tens of W/kg.
    let mut umb_checked = 0;
    let mut kdb_missed = 0;
    for r in rows().iter().filter(|r| r["case_id"].starts_with("P_")) {
        let (p, s) = params_state(r);
        let e = model_for(r).rate_checked(&p, &s).unwrap().total;
        let reference = num(r, "reference_Edot_W_per_kg");
        let vn = s.vce_norm / 12.0;
        match r["model"].as_str() {
            "UMB10" => {
                assert!((e - reference).abs() < 1.0, "{}: {e} vs figure {reference}", r["case_id"]);
                umb_checked += 1;
            }
            "KDB18" if vn <= -0.5 => {
                assert!((e - reference).abs() > 5.0, "{}: KDB18 should miss the figure", r["case_id"]);
                kdb_missed += 1;
            }
            _ => {}
        }
    }
    assert_eq!((umb_checked, kdb_missed), (8, 4));
}
