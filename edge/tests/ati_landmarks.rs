//! Every ATI target the committed prior gives the committed body model lies inside its skin:
//! the centroid and each landmark of every organ, on the body model at its default shape in
//! its rest pose (a **synthetic** body), so that `same probe` can serve every default target.
//!
//! This was issue 6's landmark bug: prior v2, conditioned on bone-label keypoints, read the
//! body model's rig as an unseen skeleton and placed the heart, the lungs and two liver
//! landmarks outside the skin. The prior is now conditioned on the rig of the body model
//! fitted to each cohort skin (`ari::cohort::rig`).

use nalgebra::Point3;
use same_edge::ari::{Options, Prior};
use same_edge::ati::SkinIndex;
use same_edge::body::fit::default_macros;
use same_edge::body::{BodyModel, JointTransform, Pose};
use same_schemas::{Frame, Mesh};

#[test]
fn every_prior_target_of_the_default_body_lies_inside_its_skin() {
    let model = BodyModel::committed().expect("body model");
    let shaped = model.shape(&default_macros()).expect("shape");
    let posed = shaped
        .pose(&Pose::rest(model.joint_count(), JointTransform::identity()))
        .expect("pose");
    let skin = SkinIndex::new(&Mesh {
        frame: Frame::World,
        vertices: posed
            .skin()
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect(),
        triangles: model.skin_triangles().to_vec(),
        normals: None,
    })
    .expect("the body model's skin is closed and outward");
    let instance = Prior::committed()
        .expect("prior")
        .instantiate_rig(&posed.rig(), Options::default())
        .expect("instantiate");
    let mut outside = Vec::new();
    let mut count = 0;
    for organ in &instance.organs {
        for l in &organ.landmarks {
            count += 1;
            let p = Point3::from(l.position);
            if !skin.contains(&p) {
                outside.push(format!(
                    "{}.{} at {:?}",
                    organ.organ, l.location, l.position
                ));
            }
        }
    }
    assert!(count > instance.organs.len(), "landmarks besides centroids");
    assert!(outside.is_empty(), "outside the skin: {outside:#?}");
}
