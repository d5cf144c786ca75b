//! `same eval ati`: the paper's ATI evaluation in simulation, on subjects whose internal
//! anatomy is known (the ICRP 110 phantoms' voxels, and virtual subjects warped from them).
//!
//! # Protocol (fixed before any result was seen)
//! * **Subjects.** Real: ICRP AM and AF, each evaluated with a prior trained without it and
//!   without the virtual subjects made from it (leave-one-out; the other phantom is the
//!   reference). Virtual (synthetic): a held-out split of the virtual population
//!   ([`cohort`]), with a prior trained on the real phantoms and the rest of the population.
//! * **Trial.** One seeded perturbation of a subject: body-fit noise on every whitelist joint
//!   ([`Protocol::fit_noise_m`] per axis, standard deviation), and a cranio-caudal breathing
//!   shift of the target organ, `Δ = −A φ e_y` with the amplitude `A ~ N(11.1, 4.8) mm`
//!   (clipped at 0; kidney centre-of-gravity motion, SpringerPlus 2014;3:131, used for the
//!   liver too, a conservative choice below its deep-breathing 35 mm) and the phase
//!   `φ ~ U(0, 1)` (0 = end-expiration). ARI runs on the noisy joints; ATI on the subject's
//!   true skin.
//! * **Probe.** A convex fan ([`fan::FanModel`]): 65°, 3-25 cm, in the plane of the pose's
//!   +z and +x.
//! * **Organ hit.** The target organ fills at least [`HIT_SHARE`] (5 %) of the fan's area,
//!   counting only what is not shadowed by bone, air (lungs, internal air) or the outside
//!   ([`phantom`]). Rates are also reported at half and twice that share.
//! * **Anatomy match.** The designated landmark (the true organ's landmark by the same
//!   geometric rule as the template's, breathing shift applied; the centroid for `whole`)
//!   lies in the imaging plane's field ([`fan::FanModel::in_field`]).
//! * **Arms.** SAMe: the rank-1 candidate of each of the 4 targets (centroid and 3 landmarks)
//!   per organ; "SAMe Hit" = any of the 4 is a hit. The keypoint baseline
//!   ([`super::baseline`]). The ARI-only ablation: the ARI centroid, the probe straight down
//!   the anterior projection (`−e_z`), no candidate search or ranking.
//! * **Statistics.** Trial-level rates with Wilson 95 % intervals (trials of one subject are
//!   correlated, so the intervals are optimistic); BMI strata for the virtual subjects from
//!   their body scales ([`cohort::Warp::bmi_factor`]).

pub mod cohort;
pub mod fan;
pub mod phantom;
pub mod report;

use std::collections::BTreeMap;

use nalgebra::{Point3, Unit, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use same_schemas::{LocationKey, OrganKey, TaskType, ViewPlane};

use self::fan::FanModel;
use self::phantom::Phantom;
use super::error::AtiError;
use super::input::{AtiInput, OrganView};
use super::pose::probe_pose;
use super::skeleton::SkeletonIndex;
use super::skin::SkinIndex;
use super::views::marker_preferences;
use super::{Ati, AtiConfig};
use crate::ari::cohort::Subject;
use crate::ari::decompose::centroid;
use crate::ari::skeleton::{Joint, PartialSkeleton, Skeleton};
use crate::ari::template::{LANDMARKS, Template};
use crate::ari::{AriError, Options, Prior};
use crate::convert::pose_from_wire;

/// The organ-hit share of the fan, fixed before any result.
pub const HIT_SHARE: f64 = 0.05;
/// The organs evaluated (the paper's liver and right kidney).
pub const EVAL_ORGANS: [&str; 2] = ["liver", "kidney_right"];

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("ARI: {0}")]
    Ari(#[from] AriError),
    #[error("ATI: {0}")]
    Ati(#[from] AtiError),
    #[error("subject `{subject}`: {message}")]
    Subject { subject: String, message: String },
}

/// The trial parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Protocol {
    pub fan: FanModel,
    /// The organ-hit share.
    pub hit_share: f64,
    /// Body-fit noise per joint and axis, metres (standard deviation).
    pub fit_noise_m: f64,
    /// Breathing amplitude mean and standard deviation, metres.
    pub breathing_m: (f64, f64),
    /// Trials per real subject.
    pub trials_real: usize,
    /// Trials per virtual subject.
    pub trials_virtual: usize,
    /// Virtual subjects generated per real subject.
    pub virtual_per_subject: usize,
    /// The first this many virtual subjects of each real one train the virtual-split prior;
    /// the rest are held out.
    pub virtual_training: usize,
    pub seed: u64,
}

impl Default for Protocol {
    fn default() -> Self {
        Protocol {
            fan: FanModel::default(),
            hit_share: HIT_SHARE,
            fit_noise_m: 0.01,
            breathing_m: (0.0111, 0.0048),
            trials_real: 20,
            trials_virtual: 5,
            virtual_per_subject: crate::ari::recipe::VIRTUAL_PER_SUBJECT,
            virtual_training: cohort::VIRTUAL_TRAINING,
            seed: 20_240_110,
        }
    }
}

/// What produced a pose.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Arm {
    /// SAMe's rank-1 candidate for this target.
    Same(LocationKey),
    KeypointBaseline,
    /// The ARI centroid, straight anterior projection.
    AriOnly,
}

impl Arm {
    /// A short label for tables.
    pub fn label(&self) -> String {
        match self {
            Arm::Same(l) if l.is_whole() => "SAMe centroid".into(),
            Arm::Same(l) => format!("SAMe {}", l.as_str()),
            Arm::KeypointBaseline => "keypoint baseline".into(),
            Arm::AriOnly => "ARI-only (anterior projection)".into(),
        }
    }
}

/// One pose of one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRecord {
    pub subject: String,
    pub synthetic: bool,
    /// BMI of a virtual subject (kg/m², from the real subject's and the body scales).
    pub bmi: Option<f64>,
    pub trial: u32,
    pub organ: OrganKey,
    pub arm: Arm,
    /// The visible target share of the fan (0 without access).
    pub share: f64,
    pub shadowed: f64,
    pub anatomy_match: bool,
    pub no_access: bool,
}

/// The true anatomy of an evaluation organ.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthOrgan {
    pub centroid: Point3<f64>,
    pub landmarks: BTreeMap<LocationKey, Point3<f64>>,
}

/// A subject ready for trials.
#[derive(Debug, Clone)]
pub struct EvalSubject {
    pub id: String,
    pub synthetic: bool,
    pub bmi: Option<f64>,
    /// The true whitelist joints (from the bone labels).
    pub skeleton: Skeleton,
    pub skin: SkinIndex,
    pub phantom: Phantom,
    pub truth: BTreeMap<OrganKey, TruthOrgan>,
}

fn eval_organs() -> Vec<OrganKey> {
    EVAL_ORGANS
        .iter()
        .filter_map(|k| OrganKey::new(k))
        .collect()
}

impl EvalSubject {
    /// The subject's skin (checked by [`SkinIndex`]), joints and true organs.
    pub fn new(subject: &Subject, phantom: Phantom, bmi: Option<f64>) -> Result<Self, EvalError> {
        let fail = |message: String| EvalError::Subject {
            subject: subject.id.clone(),
            message,
        };
        let skeleton = subject.skeleton.complete()?;
        let skin = subject
            .skin
            .as_ref()
            .ok_or_else(|| fail("no skin".into()))?;
        // The wire mesh is `f32`: marching-cubes slivers can collapse there, so a skin the
        // index refuses is welded and cleaned by the mesh reader first.
        let wire = skin.to_wire(same_schemas::Frame::World);
        let skin = match SkinIndex::new(&wire) {
            Ok(index) => index,
            Err(first) => {
                let cleaned = crate::mesh_io::TriMesh::from_schema(&subject.id, &wire)
                    .map_err(|e| fail(format!("skin: {first}; cleaning: {e}")))?;
                SkinIndex::new(&cleaned.to_schema())
                    .map_err(|e| fail(format!("skin: {first}; cleaned: {e}")))?
            }
        };
        let acs = skeleton.acs();
        let mut truth = BTreeMap::new();
        for organ in eval_organs() {
            let surface = subject
                .organs
                .get(&organ)
                .ok_or_else(|| fail(format!("no {}", organ.as_str())))?;
            let local = Template {
                vertices: surface.vertices().iter().map(|p| acs.to_local(p)).collect(),
                triangles: Vec::new(),
            };
            let landmarks = LANDMARKS
                .iter()
                .filter(|r| r.organ == organ.as_str())
                .filter_map(|r| {
                    Some((
                        LocationKey::new(r.location)?,
                        acs.to_parent(&local.landmark(r)),
                    ))
                })
                .collect();
            truth.insert(
                organ,
                TruthOrgan {
                    centroid: centroid(surface.vertices()),
                    landmarks,
                },
            );
        }
        Ok(EvalSubject {
            id: subject.id.clone(),
            synthetic: subject.is_synthetic(),
            bmi,
            skeleton,
            skin,
            phantom,
            truth,
        })
    }
}

/// A zero-mean normal sample with standard deviation `sd`.
fn gaussian(sd: f64, rng: &mut ChaCha8Rng) -> f64 {
    let z: f64 = rng.sample(StandardNormal);
    z * sd
}

/// The joints with body-fit noise.
fn noisy_skeleton(s: &Skeleton, sd: f64, rng: &mut ChaCha8Rng) -> Result<Skeleton, AriError> {
    let mut p = PartialSkeleton::default();
    for j in Joint::ALL {
        if j == Joint::MidHip {
            continue;
        }
        let v = Vector3::from_fn(|_, _| gaussian(sd, rng));
        p.set(j, s.joint(j) + v);
    }
    p.complete()
}

/// The ARI-only pose: the forward projection of the centroid along `e_z`, probe straight
/// back along the projection.
fn ari_only_pose(
    input: &AtiInput,
    centroid: &Point3<f64>,
    config: &AtiConfig,
) -> Option<nalgebra::Isometry3<f64>> {
    if !input.skin().contains(centroid) {
        return None;
    }
    let axis = Unit::new_normalize(input.acs().axes * Vector3::z());
    let hit = input.skin().first_hit(centroid, &axis)?;
    let markers = marker_preferences(ViewPlane::Sagittal).map(|m| input.acs().axes * m);
    Some(
        probe_pose(
            &hit.point,
            &hit.normal,
            &-axis,
            &markers,
            config.max_tilt_rad(),
        )
        .pose,
    )
}

/// Runs `protocol`'s trials of `subject` with `prior` (which must not have seen it).
pub fn evaluate_subject(
    prior: &Prior,
    subject: &EvalSubject,
    protocol: &Protocol,
    trials: usize,
) -> Result<Vec<TrialRecord>, EvalError> {
    let ati = Ati::new(AtiConfig::default());
    let config = *ati.config();
    let id_hash = subject.id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    });
    let true_acs = *subject.skeleton.acs();
    let mut out = Vec::new();
    for trial in 0..trials {
        let mut rng = ChaCha8Rng::seed_from_u64(
            protocol.seed ^ id_hash ^ (trial as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        );
        let noisy = noisy_skeleton(&subject.skeleton, protocol.fit_noise_m, &mut rng)?;
        let amplitude =
            (protocol.breathing_m.0 + gaussian(protocol.breathing_m.1, &mut rng)).max(0.0);
        let phase: f64 = rng.random();
        let shift = true_acs.axes * Vector3::new(0.0, -amplitude * phase, 0.0);
        let organs = prior.instantiate(&noisy, Options::default());
        let bones = prior.instantiate_bones(&noisy);
        let views = organs
            .iter()
            .map(OrganView::from_state)
            .collect::<Result<Vec<_>, _>>()?;
        let input = AtiInput::new(
            *noisy.acs(),
            subject.skin.clone(),
            SkeletonIndex::new(&bones)?,
            views,
            subject.synthetic,
        );
        let record = |organ: OrganKey,
                      arm: Arm,
                      pose: Option<nalgebra::Isometry3<f64>>,
                      landmark: &Point3<f64>| {
            let (share, shadowed, anatomy_match) = match &pose {
                Some(p) => {
                    let v = protocol.fan.scan(&subject.phantom, p, organ, &shift);
                    (
                        v.target_share,
                        v.shadowed_share,
                        protocol.fan.in_field(p, &(landmark + shift)),
                    )
                }
                None => (0.0, 0.0, false),
            };
            TrialRecord {
                subject: subject.id.clone(),
                synthetic: subject.synthetic,
                bmi: subject.bmi,
                trial: trial as u32,
                organ,
                arm,
                share,
                shadowed,
                anatomy_match,
                no_access: pose.is_none(),
            }
        };
        for organ in eval_organs() {
            let Some(truth) = subject.truth.get(&organ) else {
                continue;
            };
            let view = input.organ(organ).ok_or(AtiError::MissingOrgan(organ))?;
            let mut locations = vec![LocationKey::WHOLE];
            locations.extend(truth.landmarks.keys().cloned());
            for location in locations {
                let pose = match ati.target(&input, view, TaskType::Localization, location.as_str())
                {
                    Ok(t) => t.candidates.first().map(|c| pose_from_wire(&c.pose)),
                    Err(AtiError::TargetOutsideBody { .. }) => None,
                    Err(e) => return Err(e.into()),
                };
                let landmark = truth.landmarks.get(&location).unwrap_or(&truth.centroid);
                out.push(record(organ, Arm::Same(location.clone()), pose, landmark));
            }
            if let Some(model) = prior.keypoint_baseline(organ) {
                let init = model.initialize(&input, &noisy, TaskType::Localization, &config);
                let pose = init.candidates.first().map(|c| pose_from_wire(&c.pose));
                out.push(record(organ, Arm::KeypointBaseline, pose, &truth.centroid));
            }
            let pose = ari_only_pose(&input, view.centroid(), &config);
            out.push(record(organ, Arm::AriOnly, pose, &truth.centroid));
        }
    }
    Ok(out)
}
