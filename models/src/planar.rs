//! A small planar multibody layer, generic over the scalar: a tree of rigid bodies on a
//! floating base (x, y, rotation of the root) with one hinge per further body, and the
//! equations of motion in implicit form
//!
//! f_k(q, q̇, q̈) = Σ_b ∂r_b/∂q_k·m_b(g − a_b) − ∂θ_b/∂q_k·I_b α_b + Σ_p ∂r_p/∂q_k·F_p + τ_k = 0,
//!
//! i.e. Q − c − M q̈ (Kane's form), evaluated in O(bodies × coordinates) without forming M.
//! Coordinates: q₀, q₁ the root joint position, q₂ the root angle, q_{2+i} the hinge angle
//! of body i (relative to its parent, counter-clockwise positive).

use ad::Scalar;

/// A rigid body of the tree.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// Name (for messages and drawing).
    pub name: String,
    /// Parent body (`None` for the root, which must be body 0).
    pub parent: Option<usize>,
    /// Position of this body's proximal joint in the parent's frame \[m\].
    pub joint_in_parent: [f64; 2],
    /// Centre of mass in this body's frame (origin at its proximal joint) \[m\].
    pub com: [f64; 2],
    /// Mass \[kg\].
    pub mass: f64,
    /// Moment of inertia about the centre of mass [kg m²].
    pub inertia: f64,
}

/// Absolute kinematics of one body.
#[derive(Clone, Copy, Debug)]
pub struct BodyState<D> {
    /// Absolute angle, angular velocity and acceleration.
    pub angle: D,
    /// Angular velocity [rad/s].
    pub omega: D,
    /// Angular acceleration [rad/s²].
    pub alpha: D,
    /// Proximal joint position, velocity, acceleration.
    pub joint: [[D; 2]; 3],
    /// Centre-of-mass position, velocity, acceleration.
    pub com: [[D; 2]; 3],
}

/// A planar tree of bodies.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanarTree {
    /// Bodies, root first, parents before children.
    pub bodies: Vec<Body>,
    /// Gravitational acceleration along −y [m/s²].
    pub gravity: f64,
    /// For each body, whether it lies in the subtree of each body (`subtree[j][b]`).
    subtree: Vec<Vec<bool>>,
}

fn rot<D: Scalar>(c: D, s: D, v: [f64; 2]) -> [D; 2] {
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

impl PlanarTree {
    /// Build the tree; bodies must be ordered with parents first.
    ///
    /// # Panics
    /// If body 0 has a parent or a parent index does not precede its child (a
    /// construction error in code, not input).
    pub fn new(bodies: Vec<Body>, gravity: f64) -> Self {
        assert!(bodies.first().is_some_and(|b| b.parent.is_none()), "body 0 must be the root");
        let n = bodies.len();
        let mut subtree = vec![vec![false; n]; n];
        for b in 0..n {
            if b > 0 {
                assert!(bodies[b].parent.is_some_and(|p| p < b), "parents must precede children");
            }
            let mut a = Some(b);
            while let Some(j) = a {
                subtree[j][b] = true;
                a = bodies[j].parent;
            }
        }
        Self { bodies, gravity, subtree }
    }

    /// Number of generalised coordinates: 3 + bodies − 1.
    pub fn n_dof(&self) -> usize {
        self.bodies.len() + 2
    }

    /// Kinematics of every body at (q, q̇, q̈).
    pub fn kinematics<D: Scalar>(&self, q: &[D], qd: &[D], qdd: &[D]) -> Vec<BodyState<D>> {
        self.kinematics_impl(q, qd, Some(qdd))
    }

    /// Positions and velocities of every body at (q, q̇); the accelerations are left
    /// zero (for forces that depend on position and velocity only, such as contact,
    /// whose derivatives would otherwise pay for unused acceleration terms).
    pub fn positions_velocities<D: Scalar>(&self, q: &[D], qd: &[D]) -> Vec<BodyState<D>> {
        self.kinematics_impl(q, qd, None)
    }

    fn kinematics_impl<D: Scalar>(&self, q: &[D], qd: &[D], qdd: Option<&[D]>) -> Vec<BodyState<D>> {
        let zero = D::cst(0.0);
        let acc = |i: usize| qdd.map_or(zero, |a| a[i]);
        let mut out: Vec<BodyState<D>> = Vec::with_capacity(self.bodies.len());
        for (i, b) in self.bodies.iter().enumerate() {
            let (angle, omega, alpha, joint) = match b.parent {
                None => (q[2], qd[2], acc(2), [[q[0], q[1]], [qd[0], qd[1]], [acc(0), acc(1)]]),
                Some(p) => {
                    let ps = &out[p];
                    let (s, c) = ps.angle.sin_cos();
                    let r = rot(c, s, b.joint_in_parent);
                    let jp = [ps.joint[0][0] + r[0], ps.joint[0][1] + r[1]];
                    // v = v_p + ω × r, a = a_p + α × r − ω² r
                    let jv = [ps.joint[1][0] - ps.omega * r[1], ps.joint[1][1] + ps.omega * r[0]];
                    let ja = if qdd.is_some() {
                        let w2 = ps.omega * ps.omega;
                        [ps.joint[2][0] - ps.alpha * r[1] - w2 * r[0], ps.joint[2][1] + ps.alpha * r[0] - w2 * r[1]]
                    } else {
                        [zero; 2]
                    };
                    (ps.angle + q[2 + i], ps.omega + qd[2 + i], ps.alpha + acc(2 + i), [jp, jv, ja])
                }
            };
            let (s, c) = angle.sin_cos();
            let r = rot(c, s, b.com);
            let com_acc = if qdd.is_some() {
                let w2 = omega * omega;
                [joint[2][0] - alpha * r[1] - w2 * r[0], joint[2][1] + alpha * r[0] - w2 * r[1]]
            } else {
                [zero; 2]
            };
            let com = [
                [joint[0][0] + r[0], joint[0][1] + r[1]],
                [joint[1][0] - omega * r[1], joint[1][1] + omega * r[0]],
                com_acc,
            ];
            out.push(BodyState { angle, omega, alpha, joint, com });
        }
        out
    }

    /// Position and velocity of a point given in a body's frame.
    pub fn point<D: Scalar>(&self, kin: &[BodyState<D>], body: usize, local: [f64; 2]) -> ([D; 2], [D; 2]) {
        let k = &kin[body];
        let (s, c) = k.angle.sin_cos();
        let r = rot(c, s, local);
        ([k.joint[0][0] + r[0], k.joint[0][1] + r[1]], [k.joint[1][0] - k.omega * r[1], k.joint[1][1] + k.omega * r[0]])
    }

    /// Add the generalised force of a force `f` acting at position `r` on `body` to `out`.
    pub fn add_point_force<D: Scalar>(&self, kin: &[BodyState<D>], body: usize, r: [D; 2], f: [D; 2], out: &mut [D]) {
        out[0] += f[0];
        out[1] += f[1];
        for j in 0..self.bodies.len() {
            if self.subtree[j][body] {
                // pivot of coordinate 2 + j (the root's rotation pivots about its joint too)
                let p = kin[j].joint[0];
                // ∂r/∂q = e_z × (r − p) = (−(r_y − p_y), r_x − p_x)
                out[2 + j] += -(r[1] - p[1]) * f[0] + (r[0] - p[0]) * f[1];
            }
        }
    }

    /// The equations of motion residual Q − c − M q̈ with hinge torques `tau`
    /// (`tau[i − 1]` for body i) and external point forces applied by the caller through
    /// [`PlanarTree::add_point_force`] into `out` beforehand (or afterwards).
    pub fn add_inertial_and_gravity<D: Scalar>(&self, kin: &[BodyState<D>], tau: &[D], out: &mut [D]) {
        for (b, body) in self.bodies.iter().enumerate() {
            let k = &kin[b];
            let f = [-(k.com[2][0] * body.mass), -(k.com[2][1] * body.mass) - self.gravity * body.mass];
            self.add_point_force(kin, b, k.com[0], f, out);
            let t = -(k.alpha * body.inertia);
            for j in 0..self.bodies.len() {
                if self.subtree[j][b] {
                    out[2 + j] += t;
                }
            }
        }
        for (i, &t) in tau.iter().enumerate() {
            out[3 + i] += t;
        }
    }
}
