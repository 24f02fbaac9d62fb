//! Experiment: one start of the gait study with the iteration table (development aid).
//! `cargo run --release -p studies --example gait_probe -- effort 1 [stages]`
use models::gait2d::Gait2dParams;
use studies::gait::{solve_start, GaitData, GaitObjective, GaitProblemConfig, InitialGuess};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let obj = GaitObjective::parse(a.get(1).map_or("effort", |s| s)).unwrap();
    let seed: u64 = a.get(2).map_or(1, |s| s.parse().unwrap());
    let mut cfg = GaitProblemConfig::default();
    if let Some(n) = a.get(3) {
        cfg.stages.truncate(n.parse().unwrap());
    }
    if let Some(n) = a.get(4) {
        cfg.max_iter_per_stage = n.parse().unwrap();
    }
    let mut p = Gait2dParams::recommended();
    if let Ok(v) = std::env::var("Y0") {
        p.contact.y0 = v.parse().unwrap();
    }
    let guess = if seed == 0 {
        InitialGuess::Data(GaitData::parse(studies::gait::WINTER_WALKING_CSV, "winter").unwrap())
    } else {
        InitialGuess::Random(seed)
    };
    let r =
        solve_start(&cfg, &p, obj, &guess, &mut |s| Box::new(solvers::TablePrinter::with_prefix(format!("[{s}] "))))
            .unwrap();
    worst_rows(&r.transcription, &r.y);
    for s in &r.stages {
        println!("{s:?}");
    }
}

#[allow(dead_code)]
fn worst_rows(t: &transcription::Transcription<models::gait2d::Gait2d>, y: &[f64]) {
    use models::Model;
    use solvers::Nlp;
    let mut c = vec![0.0; t.m()];
    t.constraints(y, &mut c).unwrap();
    let names: Vec<String> = t.problem().model().layout().residuals.iter().map(|v| v.name.clone()).collect();
    let mut idx: Vec<usize> = (0..c.len()).collect();
    idx.sort_by(|a, b| c[*b].abs().total_cmp(&c[*a].abs()));
    for &i in idx.iter().take(15) {
        println!("row {i}: interval {} {} = {:.3e}", i / 50, names[i % 50], c[i]);
    }
    let model = t.problem().model();
    let pts = t.collocation_points(y);
    for (k, (x, xd, u)) in pts.iter().enumerate() {
        let mut f = vec![0.0; 50];
        let o = model.evaluate(x, xd, u, &mut f);
        let sp = model.stick_points(&x[..9]);
        println!(
            "iv {k:2}: hip y {:.3} vy {:.2} ay {:.1} grf_y {:.0} {:.0} | pts y {:?}",
            x[1],
            x[10],
            xd[10],
            o.grf[1],
            o.grf[3],
            sp.iter().map(|p| (p[1] * 1000.0).round() / 1000.0).collect::<Vec<_>>()
        );
    }
}
