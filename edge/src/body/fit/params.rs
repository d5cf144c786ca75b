//! The parameter vector of the fit and its meaning.
//!
//! `x = [free macros…, ω_W (3), t_W (3), ω_j (3) per free joint…, δ]`: macro parameters in
//! `[0, 1]`; the placement `W` has rotation `exp(ω_W) R₀` (`R₀` the initial rotation, `ω_W`
//! an axis-angle vector in radians) and translation `t_W` in metres; each free joint's local
//! rotation is `exp(ω_j)` in its rest frame. Every other joint stays at rest. `δ`, present
//! when [`FitOptions::inflation`](super::FitOptions::inflation) is on, is the soft-tissue
//! offset in metres: every rest skin vertex moves by `δ` along its rest normal (a uniformly
//! thicker or thinner body than the macros give), boxed to [`INFLATION_BOUNDS_M`].

use nalgebra::{DVector, UnitQuaternion, Vector3};
use same_schemas::MacroParameters;

use crate::body::{JointTransform, Pose};

/// A macro parameter the fit may change.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Macro {
    Gender,
    Muscle,
    Weight,
    Height,
    Proportions,
}

impl Macro {
    fn get(self, m: &MacroParameters) -> f64 {
        match self {
            Macro::Gender => m.gender,
            Macro::Muscle => m.muscle,
            Macro::Weight => m.weight,
            Macro::Height => m.height,
            Macro::Proportions => m.proportions,
        }
    }

    fn set(self, m: &mut MacroParameters, v: f64) {
        match self {
            Macro::Gender => m.gender = v,
            Macro::Muscle => m.muscle = v,
            Macro::Weight => m.weight = v,
            Macro::Height => m.height = v,
            Macro::Proportions => m.proportions = v,
        }
    }
}

/// Bounds of the soft-tissue offset `δ`, metres.
pub const INFLATION_BOUNDS_M: (f64, f64) = (-0.03, 0.06);

/// Which parameters are free, and the fixed values of the others.
#[derive(Debug, Clone)]
pub(super) struct Layout {
    pub macros: Vec<Macro>,
    /// Model indices of the free joints.
    pub joints: Vec<usize>,
    pub joint_count: usize,
    /// Values of the macro parameters that are not free.
    pub fixed: MacroParameters,
    /// `R₀`.
    pub base_rotation: UnitQuaternion<f64>,
    /// Whether `δ` is free.
    pub inflation: bool,
}

impl Layout {
    pub fn len(&self) -> usize {
        self.macros.len() + 6 + 3 * self.joints.len() + usize::from(self.inflation)
    }

    /// Index one past the last joint rotation.
    pub fn joint_end(&self) -> usize {
        self.joint_offset() + 3 * self.joints.len()
    }

    /// The soft-tissue offset `δ` of `x`, metres (0 when not free).
    pub fn inflation(&self, x: &DVector<f64>) -> f64 {
        if self.inflation {
            x[self.joint_end()]
        } else {
            0.0
        }
    }

    /// Index of `ω_W`.
    pub fn placement_offset(&self) -> usize {
        self.macros.len()
    }

    /// Index of the first free joint's `ω_j`.
    pub fn joint_offset(&self) -> usize {
        self.macros.len() + 6
    }

    /// The vector of `macros`, the placement `(exp(ω_W) R₀, t)` with `ω_W = 0`, and rest joints.
    pub fn initial(&self, macros: &MacroParameters, translation: &Vector3<f64>) -> DVector<f64> {
        let mut x = DVector::zeros(self.len());
        for (i, m) in self.macros.iter().enumerate() {
            x[i] = m.get(macros);
        }
        let o = self.placement_offset() + 3;
        x.fixed_rows_mut::<3>(o).copy_from(translation);
        x
    }

    /// Lower and upper bound of each parameter (the macros are boxed to `[0, 1]`).
    pub fn bounds(&self) -> Vec<(f64, f64)> {
        (0..self.len())
            .map(|i| {
                if i < self.macros.len() {
                    (0.0, 1.0)
                } else if self.inflation && i == self.joint_end() {
                    INFLATION_BOUNDS_M
                } else {
                    (f64::NEG_INFINITY, f64::INFINITY)
                }
            })
            .collect()
    }

    /// Finite-difference step of each parameter.
    pub fn steps(&self) -> DVector<f64> {
        DVector::from_fn(
            self.len(),
            |i, _| if i < self.macros.len() { 1e-4 } else { 1e-6 },
        )
    }

    /// The macro parameters of `x`.
    pub fn macros(&self, x: &DVector<f64>) -> MacroParameters {
        let mut m = self.fixed;
        for (i, k) in self.macros.iter().enumerate() {
            k.set(&mut m, x[i]);
        }
        m
    }

    /// The pose of `x`.
    pub fn pose(&self, x: &DVector<f64>) -> Pose {
        let o = self.placement_offset();
        let omega: Vector3<f64> = x.fixed_rows::<3>(o).into_owned();
        let t: Vector3<f64> = x.fixed_rows::<3>(o + 3).into_owned();
        let placement = JointTransform::from_rigid_parts(
            UnitQuaternion::from_scaled_axis(omega) * self.base_rotation,
            t,
        );
        let mut pose = Pose::rest(self.joint_count, placement);
        for (k, &j) in self.joints.iter().enumerate() {
            let w: Vector3<f64> = x.fixed_rows::<3>(self.joint_offset() + 3 * k).into_owned();
            pose.rotations[j] = UnitQuaternion::from_scaled_axis(w);
        }
        pose
    }
}
