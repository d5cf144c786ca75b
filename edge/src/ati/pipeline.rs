//! [`Ati`]: the ATI pipeline from an [`AtiInput`] and an [`AtiRequest`] to a
//! `ProbeInitialization`.

use same_schemas::limits::MAX_TARGETS;
use same_schemas::{
    Candidate, Envelope, ProbeInitialization, SCHEMA_VERSION, TargetFlags, TargetInit, TaskType,
};

use super::candidates::candidate_set;
use super::config::AtiConfig;
use super::error::AtiError;
use super::input::{AtiInput, AtiRequest, OrganView};
use super::pose::probe_pose;
use super::scores::{Scored, s_skel, top_k};
use super::search_region::{population_covariance, search_region, target_covariance};
use super::seed::seeds;
use super::targets::{Target, resolve};
use super::views::{access_axes, marker_preferences, view_plane};
use crate::convert::{pose_to_wire, vec_to_wire};

/// Actionable Target Initialization with a fixed configuration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Ati {
    config: AtiConfig,
}

impl Ati {
    /// ATI with `config`.
    pub fn new(config: AtiConfig) -> Self {
        Ati { config }
    }

    /// The configuration.
    pub fn config(&self) -> &AtiConfig {
        &self.config
    }

    /// `zeta_k` for `request`: one `TargetInit` per ROI, in request order, in `world` (and
    /// `robot_base` when the input has the extrinsic). `envelope` is stamped unchanged.
    pub fn initialize(
        &self,
        input: &AtiInput,
        request: &AtiRequest,
        envelope: Envelope,
    ) -> Result<ProbeInitialization, AtiError> {
        let count = request.rois.len();
        if !(1..=MAX_TARGETS).contains(&count) {
            return Err(AtiError::RoiCount {
                count,
                max: MAX_TARGETS,
            });
        }
        let organ = input
            .organ(request.organ)
            .ok_or(AtiError::MissingOrgan(request.organ))?;
        let targets = request
            .rois
            .iter()
            .map(|roi| self.target(input, organ, request.task, roi))
            .collect::<Result<_, _>>()?;
        Ok(ProbeInitialization {
            schema_version: SCHEMA_VERSION,
            envelope,
            organ: request.organ,
            task: request.task,
            targets,
            tcp_offset_m: self.config.tcp_offset_m(),
            synthetic: input.synthetic(),
        })
    }

    /// The initialization of one ROI of `organ`: target, seeds, candidate set, `TopK`, poses
    /// and search region.
    pub fn target(
        &self,
        input: &AtiInput,
        organ: &OrganView,
        task: TaskType,
        roi: &str,
    ) -> Result<TargetInit, AtiError> {
        let target = resolve(organ, roi)?;
        let p_tar = target.p_tar;
        if !input.skin().contains(&p_tar) {
            return Err(AtiError::TargetOutsideBody {
                organ: organ.organ(),
                location: target.location.as_str().to_owned(),
                p_tar_m: vec_to_wire(&p_tar.coords),
            });
        }
        let acs = input.acs();
        let seeds = seeds(input.skin(), &p_tar, &access_axes(organ.organ(), acs));
        let q = candidate_set(input.skin(), &p_tar, &seeds, &self.config);
        let delta = self.config.delta_skel_m();
        let best = top_k(&q, self.config.k_cand(), |c| match input.skeleton() {
            Some(skeleton) => s_skel(skeleton.clearance_m(&c.contact, &p_tar, delta), delta),
            None => 1.0,
        });
        let region = best.first().map(|b| {
            search_region(
                &b.candidate.contact,
                &b.candidate.normal,
                &target_covariance(organ, acs, &p_tar),
                &population_covariance(organ, acs),
                acs,
            )
        });
        let candidates = best
            .iter()
            .zip(1..)
            .map(|(scored, rank)| self.candidate(input, organ, task, &target, scored, rank))
            .collect::<Vec<_>>();
        Ok(TargetInit {
            flags: TargetFlags {
                fallback_to_centroid: target.fallback_to_centroid,
                no_skeleton: input.skeleton().is_none(),
                no_access: candidates.is_empty(),
            },
            location: target.location,
            requested: target.requested,
            p_tar: vec_to_wire(&p_tar.coords),
            candidates,
            search_region: region,
        })
    }

    fn candidate(
        &self,
        input: &AtiInput,
        organ: &OrganView,
        task: TaskType,
        target: &Target,
        scored: &Scored,
        rank: u32,
    ) -> Candidate {
        let c = &scored.candidate;
        let view = view_plane(organ.organ(), &target.location, task, c.route);
        let markers = marker_preferences(view).map(|m| input.acs().axes * m);
        let probe = probe_pose(
            &c.contact,
            &c.normal,
            &c.ray,
            &markers,
            self.config.max_tilt_rad(),
        );
        Candidate {
            rank,
            contact: vec_to_wire(&c.contact.coords),
            normal: vec_to_wire(&c.normal),
            ray: vec_to_wire(&c.ray),
            pose: pose_to_wire(&probe.pose),
            pose_robot_base: input
                .robot_base()
                .map(|t| pose_to_wire(&(t.isometry() * probe.pose))),
            tilt_rad: probe.tilt_rad,
            s_align: scored.s_align,
            s_skel: scored.s_skel,
            score: scored.score,
            access: c.route,
            view,
        }
    }
}
