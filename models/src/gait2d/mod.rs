//! gait2d: the planar 9-DOF, 16-muscle gait model of van den Bogert (implicit form, as in
//! Koelewijn & van den Bogert 2016), specified in `gait2d.md`: 7 segments on the
//! [`PlanarTree`] layer, two smoothed contact points per foot, smoothed passive joint
//! moments, and 16 Hill muscles with constant moment arms.
//!
//! State (50): q (9), q̇ (9), l̃_CE (16), a (16); controls (16): excitations. Residual
//! (50): q̇ − dq/dt, the equations of motion Q − c − M q̈ [N, N m], the 16 contraction
//! residuals \[F_max\] and the 16 activation equations [1/s].

mod params;

pub use params::{Contact, Gait2dParams, PassiveJoint, Segment};

use crate::metabolics::{EnergyModel, MuscleEnergyParams, MuscleState};
use crate::muscle_table::PathMuscle;
use crate::planar::{Body, BodyState, PlanarTree};
use crate::{element_sum, sum_parts, Layout, Model, Part, VarInfo};
use ad::{ElementSum, Scalar, VectorFn};
use std::sync::Arc;

/// Everything the model computes at one instant besides the residual.
#[derive(Clone, Debug)]
pub struct Gait2dOutputs<D> {
    /// Ground reaction forces [Fx_r, Fy_r, Fx_l, Fy_l] (heel + toe) \[N\].
    pub grf: [D; 4],
    /// Joint moments (passive + muscle), hip_r … ankle_l [N m].
    pub joint_moments: [D; 6],
    /// Passive joint moments [N m].
    pub passive_moments: [D; 6],
    /// Muscle (SEE) forces \[N\].
    pub muscle_forces: Vec<D>,
    /// Muscle–tendon lengths \[m\].
    pub muscle_lengths: Vec<D>,
    /// Muscle contraction residuals \[F_max\].
    pub contraction: Vec<D>,
    /// Full muscle outputs (CE force, force–length factor, …).
    pub muscle: Vec<crate::muscle::HillOutputs<D>>,
}

/// The gait2d model.
#[derive(Clone, Debug)]
pub struct Gait2d {
    /// Parameters.
    pub params: Gait2dParams,
    tree: PlanarTree,
    layout: Layout,
    /// The residual as a sum of parts (the one definition of which equation goes where).
    parts: Vec<Part<Gait2dPart>>,
    /// The same parts as differentiable elements.
    elements: Arc<ElementSum>,
}

/// One additive piece of the gait2d residual (see [`Part`]); point indices are
/// `[x (50) | ẋ (50) | u (16)]`.
#[derive(Clone, Debug)]
pub enum Gait2dPart {
    /// q̇_i − dq_i/dt: inputs (q̇_i, dq_i/dt).
    Kinematic,
    /// The inertial and gravity terms of the equations of motion: inputs the 7 angles
    /// q₂…q₈, their 7 speeds and all 9 accelerations (they do not depend on the position
    /// or velocity of the root joint); outputs the 9 equations of motion.
    Multibody(PlanarTree),
    /// Heel and toe contact of one foot: inputs q₁, q₂ and the foot's leg angles, then
    /// q̇₀…q̇₂ and the leg's speeds (11; the ground is flat, so the forces do not depend on
    /// the horizontal position q₀); outputs the generalised forces on q₀…q₂ and the leg.
    Contact {
        /// The tree (for the foot's kinematics).
        tree: PlanarTree,
        /// Contact model.
        contact: Contact,
        /// Foot body.
        body: usize,
        /// Heel and toe in the foot frame.
        points: [[f64; 2]; 2],
        /// Leg offset: 0 right, 3 left.
        side: usize,
    },
    /// One passive joint: inputs (φ, φ̇); output its equation-of-motion row.
    Passive(PassiveJoint),
    /// One muscle: inputs (a, l̃, dl̃/dt, then the angles of the joints it crosses);
    /// outputs its contraction residual and its moments on those joints.
    Muscle(PathMuscle),
    /// Activation dynamics: inputs (ȧ, u, a); output ȧ − rate(u, a).
    Activation(crate::muscle::HillMuscle),
}

impl VectorFn for Gait2dPart {
    fn n_in(&self) -> usize {
        match self {
            Self::Kinematic | Self::Passive(_) => 2,
            Self::Multibody(_) => 23,
            Self::Contact { .. } => 11,
            Self::Muscle(m) => 3 + crossed(m).count(),
            Self::Activation(_) => 3,
        }
    }
    fn n_out(&self) -> usize {
        match self {
            Self::Kinematic | Self::Passive(_) | Self::Activation(_) => 1,
            Self::Multibody(_) => 9,
            Self::Contact { .. } => 6,
            Self::Muscle(m) => 1 + crossed(m).count(),
        }
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let zero = D::cst(0.0);
        match self {
            Self::Kinematic => y[0] = z[0] - z[1],
            Self::Multibody(tree) => {
                let mut q = [zero; 9];
                let mut qd = [zero; 9];
                q[2..9].copy_from_slice(&z[0..7]);
                qd[2..9].copy_from_slice(&z[7..14]);
                let kin = tree.kinematics(&q, &qd, &z[14..23]);
                tree.add_inertial_and_gravity(&kin, &[zero; 6], y);
            }
            Self::Contact { tree, contact, body, points, side } => {
                let mut q = [zero; 9];
                let mut qd = [zero; 9];
                q[1..3].copy_from_slice(&z[..2]);
                q[3 + side..6 + side].copy_from_slice(&z[2..5]);
                qd[..3].copy_from_slice(&z[5..8]);
                qd[3 + side..6 + side].copy_from_slice(&z[8..11]);
                let kin = tree.positions_velocities(&q, &qd);
                let mut gen = [zero; 9];
                for pt in points {
                    let (pos, vel) = tree.point(&kin, *body, *pt);
                    let fxy = contact.force(pos[1], vel[0], vel[1]);
                    tree.add_point_force(&kin, *body, pos, fxy, &mut gen);
                }
                y[..3].copy_from_slice(&gen[..3]);
                y[3..6].copy_from_slice(&gen[3 + side..6 + side]);
            }
            Self::Passive(j) => y[0] = j.moment(z[0], z[1]),
            Self::Muscle(m) => {
                let lmt = mt_length(m, z[3..].iter().copied());
                let o = m.hill.eval(z[0], z[1], z[2], lmt);
                y[0] = o.residual;
                for (i, k) in crossed(m).enumerate() {
                    y[1 + i] = o.force_n * m.moment_arms[k];
                }
            }
            Self::Activation(h) => y[0] = z[0] - h.activation_rate(z[1], z[2]),
        }
    }
}

/// Musculotendon length L0 − Σ_k d_k φ_k from the angles of the joints the muscle crosses
/// (in [`crossed`] order).
fn mt_length<D: Scalar>(m: &PathMuscle, crossed_angles: impl Iterator<Item = D>) -> D {
    crossed(m).zip(crossed_angles).fold(D::cst(m.l0), |l, (k, phi)| l - phi * m.moment_arms[k])
}

/// The joints (0–5) a muscle crosses.
fn crossed(m: &PathMuscle) -> impl Iterator<Item = usize> + '_ {
    (0..6).filter(|&k| m.moment_arms[k] != 0.0)
}

/// The parts of the gait2d residual, with their point inputs and residual rows.
fn gait2d_parts(p: &Gait2dParams, tree: &PlanarTree) -> Vec<Part<Gait2dPart>> {
    const XD: usize = 50;
    const U: usize = 100;
    let part = |f, inputs: Vec<usize>, outputs: Vec<usize>| Part { f, inputs, outputs };
    let mut parts = Vec::new();
    for i in 0..9 {
        parts.push(part(Gait2dPart::Kinematic, vec![9 + i, XD + i], vec![i]));
    }
    let mb_in: Vec<usize> = (2..9).chain(11..18).chain(XD + 9..XD + 18).collect();
    parts.push(part(Gait2dPart::Multibody(tree.clone()), mb_in, (9..18).collect()));
    let [hx, tx, cy] = p.contact_points;
    for (foot, &body) in CONTACT_BODIES.iter().enumerate() {
        let side = 3 * foot;
        let leg = [0, 1, 2, 3 + side, 4 + side, 5 + side];
        let inputs = leg[1..].iter().copied().chain(leg.iter().map(|k| 9 + k)).collect();
        let outputs = leg.iter().map(|k| 9 + k).collect();
        let f =
            Gait2dPart::Contact { tree: tree.clone(), contact: p.contact, body, points: [[hx, cy], [tx, cy]], side };
        parts.push(part(f, inputs, outputs));
    }
    for k in 0..6 {
        parts.push(part(Gait2dPart::Passive(p.passive[k]), vec![3 + k, 12 + k], vec![12 + k]));
    }
    for (j, m) in p.muscles.iter().enumerate() {
        let mut inputs = vec![34 + j, 18 + j, XD + 18 + j];
        let mut outputs = vec![18 + j];
        for k in crossed(m) {
            inputs.push(3 + k);
            outputs.push(12 + k);
        }
        parts.push(part(Gait2dPart::Muscle(m.clone()), inputs, outputs));
        parts.push(part(Gait2dPart::Activation(m.hill.clone()), vec![XD + 34 + j, U + j, 34 + j], vec![34 + j]));
    }
    parts
}

/// One muscle's share of the whole-body metabolic rate, m_j·Ė_j/M [W/kg body]: inputs
/// (u, a, l̃, dl̃/dt, then the angles of the joints it crosses, as [`Gait2dPart::Muscle`]);
/// one output. The metabolic goal of the gait study is the sum of these parts, so the
/// transcription differentiates it per muscle with 4–7 duals instead of over the node.
#[derive(Clone, Debug)]
pub struct MuscleEnergyPart<E> {
    /// The muscle (its Hill model gives the CE force the energy model needs).
    pub muscle: PathMuscle,
    /// Its energy parameters.
    pub params: MuscleEnergyParams,
    /// The energy model.
    pub energy: E,
    /// m_j / M.
    pub weight: f64,
}

impl<E: EnergyModel> VectorFn for MuscleEnergyPart<E> {
    fn n_in(&self) -> usize {
        4 + crossed(&self.muscle).count()
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        let lmt = mt_length(&self.muscle, z[4..].iter().copied());
        let o = self.muscle.hill.eval(z[1], z[2], z[3], lmt);
        let s = MuscleState::from_hill(z[0], z[1], z[2], z[3], &o);
        y[0] = self.energy.rate(&self.params, &s).total * self.weight;
    }
}

impl Gait2d {
    /// The whole-body metabolic rate Σ_j m_j·Ė_j / M [W/kg body] under `energy`, as one
    /// part per muscle over the point `[x | ẋ | u]`, all adding into output row 0.
    pub fn metabolic_parts<E: EnergyModel + Clone>(&self, energy: &E) -> Vec<Part<MuscleEnergyPart<E>>> {
        const XD: usize = 50;
        const U: usize = 100;
        let body_mass = self.params.body.1;
        self.params
            .muscles
            .iter()
            .enumerate()
            .map(|(j, m)| {
                let mut inputs = vec![U + j, 34 + j, 18 + j, XD + 18 + j];
                inputs.extend(crossed(m).map(|k| 3 + k));
                let params = MuscleEnergyParams::from(&m.hill);
                let f = MuscleEnergyPart {
                    muscle: m.clone(),
                    params,
                    energy: energy.clone(),
                    weight: m.hill.mass / body_mass,
                };
                Part { f, inputs, outputs: vec![0] }
            })
            .collect()
    }

    /// The energy-model state of every muscle at (x, ẋ, u), for reports.
    pub fn muscle_states<D: Scalar>(&self, x: &[D], xd: &[D], u: &[D]) -> Vec<MuscleState<D>> {
        self.params
            .muscles
            .iter()
            .enumerate()
            .map(|(j, m)| {
                let lmt = mt_length(m, crossed(m).map(|k| x[3 + k]));
                let o = m.hill.eval(x[34 + j], x[18 + j], xd[18 + j], lmt);
                MuscleState::from_hill(u[j], x[34 + j], x[18 + j], xd[18 + j], &o)
            })
            .collect()
    }
}

/// Contact points: (foot body, heel or toe).
const CONTACT_BODIES: [usize; 2] = [3, 6];

impl Gait2d {
    /// The model from parameters.
    pub fn new(params: Gait2dParams) -> Self {
        let p = &params;
        let body = |name: &str, parent: Option<usize>, joint: [f64; 2], s: &Segment| Body {
            name: name.into(),
            parent,
            joint_in_parent: joint,
            com: s.com,
            mass: s.mass,
            inertia: s.inertia,
        };
        let bodies = vec![
            body("trunk", None, [0.0, 0.0], &p.trunk),
            body("thigh_r", Some(0), [0.0, 0.0], &p.thigh),
            body("shank_r", Some(1), [0.0, -p.thigh.length], &p.shank),
            body("foot_r", Some(2), [0.0, -p.shank.length], &p.foot),
            body("thigh_l", Some(0), [0.0, 0.0], &p.thigh),
            body("shank_l", Some(4), [0.0, -p.thigh.length], &p.shank),
            body("foot_l", Some(5), [0.0, -p.shank.length], &p.foot),
        ];
        let tree = PlanarTree::new(bodies, p.gravity);
        let dofs = ["trunk_x", "trunk_y", "trunk_angle", "hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"];
        let deg = std::f64::consts::PI / 180.0;
        let qb = [
            (-1.0, 4.0),
            (0.5, 1.5),
            (-45.0 * deg, 45.0 * deg),
            (-60.0 * deg, 90.0 * deg),
            (-150.0 * deg, 0.0),
            (-60.0 * deg, 60.0 * deg),
            (-60.0 * deg, 90.0 * deg),
            (-150.0 * deg, 0.0),
            (-60.0 * deg, 60.0 * deg),
        ];
        let mut states = Vec::new();
        for (i, d) in dofs.iter().enumerate() {
            states.push(VarInfo::new(*d, qb[i].0, qb[i].1, 1.0));
        }
        for (i, d) in dofs.iter().enumerate() {
            let (lo, hi, sc) = if i < 2 { (-5.0, 5.0, 1.0) } else { (-20.0, 20.0, 5.0) };
            states.push(VarInfo::new(format!("{d}_vel"), lo, hi, sc));
        }
        for m in &p.muscles {
            states.push(VarInfo::new(format!("lce_{}", m.hill.name), 0.2, 2.0, 1.0));
        }
        for m in &p.muscles {
            states.push(VarInfo::new(format!("a_{}", m.hill.name), 0.0, 1.0, 1.0));
        }
        let controls = p.muscles.iter().map(|m| VarInfo::new(format!("u_{}", m.hill.name), 0.0, 1.0, 1.0)).collect();
        let mut residuals = Vec::new();
        for d in dofs {
            residuals.push(VarInfo::new(format!("kin_{d}"), 0.0, 0.0, 1.0));
        }
        for d in dofs {
            residuals.push(VarInfo::new(format!("eom_{d}"), 0.0, 0.0, 100.0));
        }
        for m in &p.muscles {
            residuals.push(VarInfo::new(format!("contraction_{}", m.hill.name), 0.0, 0.0, 0.01));
        }
        for m in &p.muscles {
            residuals.push(VarInfo::new(format!("activation_{}", m.hill.name), 0.0, 0.0, 10.0));
        }
        let layout = Layout { states, controls, residuals };
        let parts = gait2d_parts(&params, &tree);
        let elements = Arc::new(element_sum(&layout, &parts));
        Self { params, tree, layout, parts, elements }
    }

    /// The multibody tree.
    pub fn tree(&self) -> &PlanarTree {
        &self.tree
    }

    /// Kinematics of every segment.
    pub fn kinematics<D: Scalar>(&self, q: &[D], qd: &[D], qdd: &[D]) -> Vec<BodyState<D>> {
        self.tree.kinematics(q, qd, qdd)
    }

    /// Contact point positions and velocities: [heel_r, toe_r, heel_l, toe_l].
    pub fn contact_points<D: Scalar>(&self, kin: &[BodyState<D>]) -> [([D; 2], [D; 2]); 4] {
        let [hx, tx, cy] = self.params.contact_points;
        [
            self.tree.point(kin, CONTACT_BODIES[0], [hx, cy]),
            self.tree.point(kin, CONTACT_BODIES[0], [tx, cy]),
            self.tree.point(kin, CONTACT_BODIES[1], [hx, cy]),
            self.tree.point(kin, CONTACT_BODIES[1], [tx, cy]),
        ]
    }

    /// Named points for drawing: trunk CoM, hip, R knee, R ankle, R heel, R toe, L knee,
    /// L ankle, L heel, L toe (`gait2d('Stick')` order), plus the shoulder.
    pub fn stick_points(&self, q: &[f64]) -> Vec<[f64; 2]> {
        let z = [0.0; 9];
        let kin = self.kinematics(q, &z, &z);
        let cp = self.contact_points(&kin);
        let shoulder = self.tree.point(&kin, 0, [0.0, self.params.trunk.length]).0;
        vec![
            kin[0].com[0],
            kin[0].joint[0],
            kin[2].joint[0],
            kin[3].joint[0],
            cp[0].0,
            cp[1].0,
            kin[5].joint[0],
            kin[6].joint[0],
            cp[2].0,
            cp[3].0,
            shoulder,
        ]
    }

    /// Residual and outputs at (x, ẋ, u). The residual is the sum of the model's parts
    /// ([`Gait2dPart`]); the outputs are computed from the same functions.
    pub fn evaluate<D: Scalar>(&self, x: &[D], xd: &[D], u: &[D], f: &mut [D]) -> Gait2dOutputs<D> {
        sum_parts(&self.parts, x, xd, u, f);
        let (q, qd, qdd) = (&x[0..9], &x[9..18], &xd[9..18]);
        let kin = self.kinematics(q, qd, qdd);
        let nm = self.params.muscles.len();
        let mut forces = Vec::with_capacity(nm);
        let mut lengths = Vec::with_capacity(nm);
        let mut contraction = Vec::with_capacity(nm);
        let mut mouts = Vec::with_capacity(nm);
        let mut moments = [D::cst(0.0); 6];
        for (j, m) in self.params.muscles.iter().enumerate() {
            let lmt = mt_length(m, crossed(m).map(|k| q[3 + k]));
            let o = m.hill.eval(x[34 + j], x[18 + j], xd[18 + j], lmt);
            for k in crossed(m) {
                moments[k] += o.force_n * m.moment_arms[k];
            }
            forces.push(o.force_n);
            lengths.push(lmt);
            contraction.push(o.residual);
            mouts.push(o);
        }
        let passive: [D; 6] = std::array::from_fn(|k| self.params.passive[k].moment(q[3 + k], qd[3 + k]));
        let tau: [D; 6] = std::array::from_fn(|k| moments[k] + passive[k]);
        let cps = self.contact_points(&kin);
        let mut grf = [D::cst(0.0); 4];
        for (i, (pos, vel)) in cps.iter().enumerate() {
            let fxy = self.params.contact.force(pos[1], vel[0], vel[1]);
            grf[2 * (i / 2)] += fxy[0];
            grf[2 * (i / 2) + 1] += fxy[1];
        }
        Gait2dOutputs {
            grf,
            joint_moments: tau,
            passive_moments: passive,
            muscle_forces: forces,
            muscle_lengths: lengths,
            contraction,
            muscle: mouts,
        }
    }

    /// The parts of the residual (their sum is [`Model::residual`]).
    pub fn parts(&self) -> &[Part<Gait2dPart>] {
        &self.parts
    }

    /// The left/right mirror map of states and controls (for the half-cycle periodicity):
    /// `(state_index, control_index)` permutations.
    pub fn mirror(&self) -> (Vec<usize>, Vec<usize>) {
        let swap = |i: usize, base: usize, half: usize| if i < base + half { i + half } else { i - half };
        let mut xs: Vec<usize> = (0..50).collect();
        for i in 3..9 {
            xs[i] = swap(i, 3, 3);
        }
        for i in 12..18 {
            xs[i] = swap(i, 12, 3);
        }
        for i in 18..34 {
            xs[i] = swap(i, 18, 8);
        }
        for i in 34..50 {
            xs[i] = swap(i, 34, 8);
        }
        let us = (0..16).map(|i| swap(i, 0, 8)).collect();
        (xs, us)
    }
}

/// The full residual at one node as a local function of z = [x (50), ẋ (50), u (16)]:
/// the unit the transcription differentiates, and what benchmarks and tests measure.
pub struct NodeResidual(pub Gait2d);

impl ad::VectorFn for NodeResidual {
    fn n_in(&self) -> usize {
        116
    }
    fn n_out(&self) -> usize {
        50
    }
    fn eval<D: Scalar>(&self, z: &[D], y: &mut [D]) {
        self.0.residual(&z[..50], &z[50..100], &z[100..116], y);
    }
}

impl Model for Gait2d {
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn residual<D: Scalar>(&self, x: &[D], xd: &[D], u: &[D], f: &mut [D]) {
        sum_parts(&self.parts, x, xd, u, f);
    }
    fn elements(&self) -> Option<Arc<ElementSum>> {
        Some(self.elements.clone())
    }
}
