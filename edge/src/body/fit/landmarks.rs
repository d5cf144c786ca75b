//! The model's counterparts of the observed keypoints.
//!
//! | keypoint | model point |
//! |---|---|
//! | `{left,right}_shoulder` | head of `upperarm01.{L,R}` |
//! | `{left,right}_elbow` | head of `lowerarm01.{L,R}` |
//! | `{left,right}_wrist` | head of `wrist.{L,R}` |
//! | `{left,right}_hip` | head of `upperleg01.{L,R}` |
//! | `{left,right}_knee` | head of `lowerleg01.{L,R}` |
//! | `{left,right}_ankle` | head of `foot.{L,R}` |
//! | `mid_hip` | mean of the two hip joints |
//! | `neck` | head of `neck01` |
//! | `nose` | skin vertex: the most anterior head vertex within 10 mm of the midline |
//! | `{left,right}_eye` | skin vertex: the most anterior head vertex within 10 mm of x = ±32 mm, 15–60 mm above the nose tip |
//! | `{left,right}_ear` | skin vertex: the most lateral head vertex between 20 mm below and 50 mm above the nose tip |
//!
//! Head vertices are the skin vertices above the head of the `head` joint; the vertices are
//! picked once on the default (all-0.5) body at rest and then follow shape and pose. Every
//! other BlazePose landmark (eye corners, mouth, hands, heels, feet) and the toes have no
//! counterpart and are ignored by the fit. The COCO 17 keypoints are all mapped.

use nalgebra::Point3;
use same_schemas::{KeypointName, MacroParameters};

use super::FitError;
use crate::body::{BodyError, BodyModel};

/// Where a keypoint lies on the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelPoint {
    /// The head of a joint.
    Joint(usize),
    /// The midpoint of the heads of two joints.
    Midpoint(usize, usize),
    /// A skin vertex.
    Vertex(u32),
}

/// The mapping of keypoint names to model points, resolved for one model.
#[derive(Debug, Clone)]
pub struct Landmarks {
    points: Vec<(KeypointName, ModelPoint)>,
}

impl Landmarks {
    /// Resolves the table of the module documentation on `model`.
    pub fn new(model: &BodyModel) -> Result<Self, FitError> {
        use KeypointName as K;
        let joint = |name: &str| {
            model
                .joint_index(name)
                .ok_or_else(|| BodyError::Rig(format!("no joint `{name}` for the keypoints")))
        };
        let mut points = Vec::new();
        for (l, r, bone) in [
            (K::LeftShoulder, K::RightShoulder, "upperarm01"),
            (K::LeftElbow, K::RightElbow, "lowerarm01"),
            (K::LeftWrist, K::RightWrist, "wrist"),
            (K::LeftHip, K::RightHip, "upperleg01"),
            (K::LeftKnee, K::RightKnee, "lowerleg01"),
            (K::LeftAnkle, K::RightAnkle, "foot"),
        ] {
            points.push((l, ModelPoint::Joint(joint(&format!("{bone}.L"))?)));
            points.push((r, ModelPoint::Joint(joint(&format!("{bone}.R"))?)));
        }
        points.push((
            K::MidHip,
            ModelPoint::Midpoint(joint("upperleg01.L")?, joint("upperleg01.R")?),
        ));
        points.push((K::Neck, ModelPoint::Joint(joint("neck01")?)));

        let rest = model.shape(&default_macros())?;
        let head_y = rest.rest_joints()[joint("head")?].head.y;
        let head: Vec<(u32, Point3<f64>)> = rest
            .skin()
            .iter()
            .enumerate()
            .filter(|(_, p)| p.y > head_y)
            .map(|(i, p)| (i as u32, *p))
            .collect();
        let best = |name: &str,
                    keep: &dyn Fn(&Point3<f64>) -> bool,
                    score: &dyn Fn(&Point3<f64>) -> f64| {
            head.iter()
                .filter(|(_, p)| keep(p))
                .max_by(|a, b| score(&a.1).total_cmp(&score(&b.1)))
                .map(|(i, p)| (*i, *p))
                .ok_or_else(|| BodyError::Rig(format!("no head vertex for `{name}`")))
        };
        let (nose, tip) = best("nose", &|p| p.x.abs() < 0.01, &|p| p.z)?;
        points.push((K::Nose, ModelPoint::Vertex(nose)));
        for (name, side) in [(K::LeftEye, 1.0), (K::RightEye, -1.0)] {
            let (v, _) = best(
                name.as_str(),
                &|p| (p.x - side * 0.032).abs() < 0.01 && (0.015..0.06).contains(&(p.y - tip.y)),
                &|p| p.z,
            )?;
            points.push((name, ModelPoint::Vertex(v)));
        }
        for (name, side) in [(K::LeftEar, 1.0), (K::RightEar, -1.0)] {
            let (v, _) = best(
                name.as_str(),
                &|p| (-0.02..0.05).contains(&(p.y - tip.y)),
                &|p| side * p.x,
            )?;
            points.push((name, ModelPoint::Vertex(v)));
        }
        Ok(Landmarks { points })
    }

    /// The model point of `name`, if it has one.
    pub fn get(&self, name: KeypointName) -> Option<ModelPoint> {
        self.points
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, p)| *p)
    }

    /// Every mapped keypoint with its model point.
    pub fn iter(&self) -> impl Iterator<Item = (KeypointName, ModelPoint)> + '_ {
        self.points.iter().copied()
    }
}

/// MakeHuman's default human: every macro parameter 0.5.
pub fn default_macros() -> MacroParameters {
    MacroParameters {
        gender: 0.5,
        age: 0.5,
        muscle: 0.5,
        weight: 0.5,
        height: 0.5,
        proportions: 0.5,
    }
}
