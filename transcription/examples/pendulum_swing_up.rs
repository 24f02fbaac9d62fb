//! A user's own model, solved without touching any other crate: a torque-driven pendulum
//! swung up from hanging to upright in 2 s with minimal ∫τ² dt.
//!
//! `cargo run --release -p transcription --example pendulum_swing_up [-- OUTPUT.csv]`

use ad::Scalar;
use models::{Layout, Model, VarInfo};
use solvers::{Sqp, SqpSettings, TablePrinter};
use transcription::{Goal, IntervalPoint, OcpProblem, Scheme};

/// θ̈ m l² + m g l sin θ = τ, written implicitly for every scalar type.
struct Pendulum {
    mass: f64,
    length: f64,
    layout: Layout,
}

impl Pendulum {
    fn new(mass: f64, length: f64) -> Self {
        let layout = Layout {
            states: vec![VarInfo::new("theta", -10.0, 10.0, 1.0), VarInfo::new("omega", -20.0, 20.0, 5.0)],
            controls: vec![VarInfo::new("torque", -4.0, 4.0, 2.0)],
            residuals: vec![VarInfo::new("kinematics", 0.0, 0.0, 1.0), VarInfo::new("dynamics", 0.0, 0.0, 1.0)],
        };
        Self { mass, length, layout }
    }
}

impl Model for Pendulum {
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn residual<D: Scalar>(&self, x: &[D], xd: &[D], u: &[D], f: &mut [D]) {
        let (m, l) = (self.mass, self.length);
        f[0] = xd[0] - x[1];
        f[1] = xd[1] * (m * l * l) + x[0].sin() * (m * 9.81 * l) - u[0];
    }
}

/// ∫ τ² dt.
struct TorqueSquared;

impl Goal<Pendulum> for TorqueSquared {
    fn name(&self) -> &str {
        "torque^2"
    }
    fn integrand<D: Scalar>(&self, _: &Pendulum, p: &IntervalPoint<'_, D>) -> D {
        p.u[0] * p.u[0]
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "results/pendulum_swing_up.csv".into());
    let nodes = 61;
    let mut p = OcpProblem::new(Pendulum::new(1.0, 0.5), nodes, 2.0);
    p.scheme(Scheme::Midpoint).add_goal(TorqueSquared, 1.0);
    p.set_node_bounds(0, "theta", 0.0, 0.0)?.set_node_bounds(0, "omega", 0.0, 0.0)?;
    p.set_node_bounds(nodes - 1, "theta", std::f64::consts::PI, std::f64::consts::PI)?.set_node_bounds(
        nodes - 1,
        "omega",
        0.0,
        0.0,
    )?;
    let nlp = p.transcribe()?;
    // a straight-line guess from hanging to upright
    let guess: Vec<Vec<f64>> =
        (0..nodes).map(|k| vec![std::f64::consts::PI * k as f64 / (nodes - 1) as f64, 0.0, 0.0]).collect();
    let result = Sqp::new(SqpSettings::default()).solve(&nlp, &nlp.pack(&guess), &mut TablePrinter::default());
    if let Some(dir) = std::path::Path::new(&out).parent() {
        std::fs::create_dir_all(dir)?;
    }
    nlp.unpack(&result.x).write_csv(std::path::Path::new(&out))?;
    println!("{}: ∫τ² dt = {:.6} N²m²s; trajectory written to {out}", result.status.as_str(), result.objective);
    Ok(())
}
