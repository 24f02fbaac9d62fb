//! Study A: single-joint reaching, minimum metabolic rate versus minimum effort
//! (`studies.md` §2). `cargo run --release -p studies --bin reaching -- --help`

use std::path::PathBuf;
use studies::plot::{Figure, Panel, Series};
use studies::reaching::{run, ReachingConfig, ReachingSolution};

const HELP: &str = "reaching [options]
  --nodes N            nodes of the main solutions (even, default 200)
  --eps LIST           epsilon schedule of the metabolic problem (default 1e-2,1e-3)
  --preset NAME        energy model optimised (default CONT18)
  --extra-nodes LIST   node counts of the extra metabolic solutions (default 50,100; 'none')
  --max-iter N         SQP iterations per stage (default 3000)
  --coarse-nodes N     mesh continuation: all stages on N nodes first, then the last
                       stage on the full mesh (default 20; 0 = off)
  --output DIR         output folder (default results/reaching)
  --config FILE        TOML file with any of: nodes, eps_schedule, preset, extra_nodes,
                       max_iter, coarse_nodes, output, duration_s (command-line options override it)
  --verbose            print the SQP iteration tables";

fn parse_list<T: std::str::FromStr>(s: &str, what: &str) -> Result<Vec<T>, String> {
    if s == "none" {
        return Ok(Vec::new());
    }
    s.split(',').map(|v| v.trim().parse().map_err(|_| format!("{what}: `{v}` is not a valid number"))).collect()
}

fn apply_config(cfg: &mut ReachingConfig, path: &str) -> Result<(), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("config {path}: {e}"))?;
    let v: toml::Table = text.parse().map_err(|e| format!("config {path}: {e}"))?;
    for (k, val) in &v {
        let num = || {
            val.as_float()
                .or_else(|| val.as_integer().map(|i| i as f64))
                .ok_or(format!("config {path}: `{k}` must be a number"))
        };
        let list = || -> Result<Vec<f64>, String> {
            val.as_array()
                .ok_or(format!("config {path}: `{k}` must be an array"))?
                .iter()
                .map(|x| {
                    x.as_float()
                        .or_else(|| x.as_integer().map(|i| i as f64))
                        .ok_or(format!("config {path}: `{k}` must hold numbers"))
                })
                .collect()
        };
        match k.as_str() {
            "nodes" => cfg.nodes = num()? as usize,
            "duration_s" => cfg.duration = num()?,
            "eps_schedule" => cfg.eps_schedule = list()?,
            "extra_nodes" => cfg.extra_nodes = list()?.into_iter().map(|x| x as usize).collect(),
            "max_iter" => cfg.max_iter = num()? as usize,
            "coarse_nodes" => cfg.coarse_nodes = num()? as usize,
            "preset" => cfg.preset = val.as_str().ok_or(format!("config {path}: `preset` must be a string"))?.to_string(),
            "output" => cfg.output = PathBuf::from(val.as_str().ok_or(format!("config {path}: `output` must be a string"))?),
            other => return Err(format!("config {path}: unknown key `{other}` (known: nodes, duration_s, eps_schedule, extra_nodes, max_iter, coarse_nodes, preset, output)")),
        }
    }
    Ok(())
}

fn parse_args() -> Result<ReachingConfig, String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut cfg = ReachingConfig::default();
    if let Some(i) = args.iter().position(|a| a == "--config") {
        apply_config(&mut cfg, args.get(i + 1).ok_or("--config needs a file")?)?;
    }
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut val = || it.next().cloned().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--nodes" => cfg.nodes = val()?.parse().map_err(|_| "--nodes needs a whole number")?,
            "--eps" => cfg.eps_schedule = parse_list(&val()?, "--eps")?,
            "--preset" => cfg.preset = val()?,
            "--extra-nodes" => cfg.extra_nodes = parse_list(&val()?, "--extra-nodes")?,
            "--max-iter" => cfg.max_iter = val()?.parse().map_err(|_| "--max-iter needs a whole number")?,
            "--coarse-nodes" => cfg.coarse_nodes = val()?.parse().map_err(|_| "--coarse-nodes needs a whole number")?,
            "--output" => cfg.output = PathBuf::from(val()?),
            "--config" => {
                val()?;
            }
            "--verbose" => cfg.verbose = true,
            "-h" | "--help" => {
                println!("{HELP}");
                std::process::exit(0);
            }
            other => return Err(format!("unknown option `{other}`\n{HELP}")),
        }
    }
    cfg.validate()?;
    Ok(cfg)
}

fn figures(cfg: &ReachingConfig, sols: &[ReachingSolution]) -> Result<Vec<PathBuf>, String> {
    let main: Vec<&ReachingSolution> = sols.iter().filter(|s| s.nodes == cfg.nodes).collect();
    let mut fig = Figure::new("Reaching: minimum effort vs minimum metabolic rate", 2);
    let panels = [
        ("angle", "theta", "angle [rad]"),
        ("angular velocity", "omega", "angular velocity [rad/s]"),
        ("flexor stimulation (dashed) and activation", "a_flexor", "[-]"),
        ("extensor stimulation (dashed) and activation", "a_extensor", "[-]"),
        ("flexor force", "F_flexor_N", "force [N]"),
        ("extensor force", "F_extensor_N", "force [N]"),
        ("metabolic rate (CONT18)", "Edot_total_CONT18_W_per_kg", "rate [W/kg]"),
    ];
    for (title, col, unit) in panels {
        let mut p = Panel::new(title, "time [s]", unit);
        for (k, s) in main.iter().enumerate() {
            let t = &s.trajectory;
            let c = t.column(col).ok_or(format!("column {col} missing"))?;
            p = p.line(Series::new(&s.name, t.time.clone(), t.column_values(c), k));
            if col.starts_with("a_") {
                let u = t.column(&col.replacen("a_", "u_", 1)).ok_or("control column missing")?;
                p = p.line(Series::new(format!("{} (u)", s.name), t.time.clone(), t.column_values(u), k).dashed());
            }
        }
        fig = fig.panel(p);
    }
    let path = cfg.output.join("reaching.svg");
    fig.save(&path)?;
    Ok(vec![path])
}

fn main() {
    let cfg = match parse_args() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("reaching: {e}");
            std::process::exit(2);
        }
    };
    let sols = match run(&cfg) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("reaching: {e}");
            std::process::exit(1);
        }
    };
    println!(
        "\n{:<22} {:>5} {:<16} {:>6} {:>9} {:>12} {:>9} {:>9} {:>9} {:>13} {:>11}",
        "solution",
        "nodes",
        "status",
        "iter",
        "time[s]",
        "objective",
        "CONT18",
        "UMB10",
        "KDB18",
        "peak a (f/e)",
        "peak acc"
    );
    for s in &sols {
        let rate = |k: &str| s.metabolic_rate.iter().find(|(n, _)| n == k).map_or(f64::NAN, |r| r.1);
        println!(
            "{:<22} {:>5} {:<16} {:>6} {:>9.2} {:>12.5e} {:>9.4} {:>9.4} {:>9.4} {:>6.3}/{:<6.3} {:>11.2}",
            s.name,
            s.nodes,
            s.status.as_str(),
            s.iterations,
            s.solve_time_s,
            s.objective_value,
            rate("CONT18"),
            rate("UMB10"),
            rate("KDB18"),
            s.peak_activation[0],
            s.peak_activation[1],
            s.peak_angular_acceleration
        );
    }
    println!("(metabolic rates in W/kg arm mass; peak angular acceleration in rad/s²)");
    match figures(&cfg, &sols) {
        Ok(f) => {
            println!("\nwrote {}/summary.json, one CSV per solution, and", cfg.output.display());
            for p in f {
                println!("  {}", p.display());
            }
        }
        Err(e) => eprintln!("reaching: figures: {e}"),
    }
}
