//! Study A: single-joint reaching, minimum metabolic rate versus minimum effort
//! (`studies.md` §2). `cargo run --release -p studies --bin reaching -- --help`

use studies::reaching::{figures, run, ReachingConfig};
use studies::StudyError;

use clap::Parser;
use studies::cli::{or_exit, print_config, StudyArgs};

/// Single-joint reaching: minimum metabolic rate versus minimum effort, with extra metabolic
/// solutions on other meshes. Every option can also be set in a TOML config (`--config`);
/// the command line overrides it.
#[derive(Parser, Debug)]
#[command(name = "reaching", version)]
struct Args {
    #[command(flatten)]
    study: StudyArgs,
    /// Nodes of the main solutions (even; default 200).
    #[arg(long)]
    nodes: Option<usize>,
    /// Epsilon schedule of the metabolic problem, comma-separated (default 1e-2,1e-3).
    #[arg(long, value_delimiter = ',')]
    eps: Option<Vec<f64>>,
    /// Energy model optimised (default CONT18).
    #[arg(long)]
    preset: Option<String>,
    /// Node counts of the extra metabolic solutions, comma-separated, or `none`
    /// (default 50,100).
    #[arg(long, value_parser = node_list)]
    extra_nodes: Option<NodeList>,
    /// SQP iterations per stage (default 3000).
    #[arg(long)]
    max_iter: Option<usize>,
    /// Mesh continuation: every stage on N nodes first, then the last stage on the full
    /// mesh (default 20; 0: off).
    #[arg(long)]
    coarse_nodes: Option<usize>,
    /// Print the SQP iteration tables.
    #[arg(long)]
    verbose: bool,
}

/// A list of node counts (clap needs one type for the whole value).
#[derive(Clone, Debug)]
struct NodeList(Vec<usize>);

fn node_list(s: &str) -> Result<NodeList, String> {
    if s == "none" {
        return Ok(NodeList(Vec::new()));
    }
    s.split(',')
        .map(|v| v.trim().parse().map_err(|_| format!("`{v}` is not a whole number")))
        .collect::<Result<_, _>>()
        .map(NodeList)
}

fn config(a: &Args) -> Result<ReachingConfig, StudyError> {
    let mut cfg = a.study.read(ReachingConfig::read, |c| &mut c.output)?;
    if let Some(v) = a.nodes {
        cfg.nodes = v;
    }
    if let Some(v) = &a.eps {
        cfg.eps_schedule = v.clone();
    }
    if let Some(v) = &a.preset {
        cfg.preset = v.clone();
    }
    if let Some(v) = &a.extra_nodes {
        cfg.extra_nodes = v.0.clone();
    }
    if let Some(v) = a.max_iter {
        cfg.max_iter = v;
    }
    if let Some(v) = a.coarse_nodes {
        cfg.coarse_nodes = v;
    }
    cfg.verbose = a.verbose;
    cfg.validate()?;
    Ok(cfg)
}

fn main() {
    let args = Args::parse();
    let cfg = or_exit("reaching", config(&args));
    if args.study.print_config {
        print_config("reaching", &cfg);
        return;
    }
    let sols = or_exit("reaching", run(&cfg));
    println!(
        "\n{:<22} {:>5} {:<16} {:>6} {:>9} {:>12} {:>9} {:>9} {:>9} {:>9} {:>9} {:>13} {:>11}",
        "solution",
        "nodes",
        "status",
        "iter",
        "time[s]",
        "objective",
        "CONT18",
        "UMB10",
        "KDB18",
        "CONT18TR",
        "CONT18TRC",
        "peak a (f/e)",
        "peak acc"
    );
    for s in &sols {
        let rate = |k: &str| s.metabolic_rate.iter().find(|(n, _)| n == k).map_or(f64::NAN, |r| r.1);
        println!(
            "{:<22} {:>5} {:<16} {:>6} {:>9.2} {:>12.5e} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>6.3}/{:<6.3} {:>11.2}",
            s.name,
            s.nodes,
            s.status.as_str(),
            s.iterations,
            s.solve_time_s,
            s.objective_value,
            rate("CONT18"),
            rate("UMB10"),
            rate("KDB18"),
            rate("CONT18TR"),
            rate("CONT18TRC"),
            s.peak_activation[0],
            s.peak_activation[1],
            s.peak_angular_acceleration
        );
    }
    println!(
        "(metabolic rates in W/kg arm mass, {} kg (summary.json also has them in W); CONT18TR: CONT18 with threshold \
         recruitment, CONT18TRC: with it smoothed; peak angular acceleration in rad/s²)",
        models::arm::TwoMuscleArm::paper().mass
    );
    if sols.iter().any(|s| s.stages.iter().any(|st| st.reused)) {
        println!("(iter and time count the stages each solve ran: the later metabolic solves start from the first one's coarse-mesh stages)");
    }
    match figures(&cfg.output, cfg.nodes, &sols) {
        Ok(f) => {
            println!("\nwrote {}/summary.json, one CSV per solution, and", cfg.output.display());
            for p in f {
                println!("  {}", p.display());
            }
        }
        Err(e) => eprintln!("reaching: figures: {e}"),
    }
}
