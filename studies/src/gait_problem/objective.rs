//! What a gait start minimises: muscular effort or the metabolic rate of an energy model.

use crate::error::StudyError;
use ad::{Element, ElementSum, Scalar, VectorFn};
use models::gait2d::{Gait2d, MuscleEnergyPart};
use models::metabolics::AnyEnergyModel;
use models::{element_sum_rows, sum_parts, Model, Part};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use transcription::{Goal, IntervalPoint};

/// Which objective a start minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum GaitObjective {
    /// 1/T ∫ Σ_j a_j² dt.
    Effort,
    /// 1/(T·M) ∫ Σ_j m_j Ė_j dt under the continuous model (CONT18).
    Metabolic,
}

impl GaitObjective {
    /// The name used in files and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Effort => "effort",
            Self::Metabolic => "metabolic",
        }
    }
    /// Parse `effort` or `metabolic`.
    ///
    /// # Errors
    /// A message naming the accepted values.
    pub fn parse(s: &str) -> Result<Self, StudyError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "effort" => Ok(Self::Effort),
            "metabolic" => Ok(Self::Metabolic),
            other => {
                Err(StudyError::setting("objective", format!("`{other}` is not known (known: effort, metabolic)")))
            }
        }
    }
}

/// a² of one activation: an element of the effort goal.
#[derive(Clone, Debug)]
struct Squared;

impl VectorFn for Squared {
    fn n_in(&self) -> usize {
        1
    }
    fn n_out(&self) -> usize {
        1
    }
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]) {
        y[0] = x[0] * x[0];
    }
}

/// Muscular effort Σ_j a_j² (Eq. 11 of the paper summed over the 16 muscles), one element
/// per muscle.
#[derive(Clone, Debug, Default)]
pub struct GaitEffort;

impl Goal<Gait2d> for GaitEffort {
    fn name(&self) -> &str {
        "effort"
    }
    fn integrand<D: Scalar>(&self, _: &Gait2d, p: &IntervalPoint<'_, D>) -> D {
        (34..50).fold(D::cst(0.0), |s, i| s + p.x[i] * p.x[i])
    }
    fn elements(&self, model: &Gait2d) -> Option<Arc<ElementSum>> {
        let n_point = 2 * model.layout().states.len() + model.layout().controls.len();
        let probes = [vec![0.3], vec![0.7]];
        let el = (0..16).map(|j| Element::new(Squared, vec![34 + j], vec![0], &probes)).collect();
        Some(Arc::new(ElementSum::new(n_point, 1, el)))
    }
}

/// The whole-body metabolic rate Σ_j m_j Ė_j / M [W/kg] under an energy model, one part
/// per muscle (the same parts give the value and the structured derivatives).
pub struct GaitMetabolic {
    parts: Vec<Part<MuscleEnergyPart<AnyEnergyModel>>>,
    elements: Arc<ElementSum>,
}

impl GaitMetabolic {
    /// The goal for `model` under `energy`.
    pub fn new(model: &Gait2d, energy: &AnyEnergyModel) -> Self {
        let parts = model.metabolic_parts(energy);
        let elements = Arc::new(element_sum_rows(model.layout(), &parts, 1));
        Self { parts, elements }
    }
}

impl Goal<Gait2d> for GaitMetabolic {
    fn name(&self) -> &str {
        "metabolic"
    }
    fn integrand<D: Scalar>(&self, _: &Gait2d, p: &IntervalPoint<'_, D>) -> D {
        let mut out = [D::cst(0.0)];
        sum_parts(&self.parts, p.x, p.xdot, p.u, &mut out);
        out[0]
    }
    fn elements(&self, _: &Gait2d) -> Option<Arc<ElementSum>> {
        Some(self.elements.clone())
    }
}
