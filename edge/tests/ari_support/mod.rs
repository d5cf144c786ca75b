//! What the ARI tests and the ARI bench share: the whitelist skeleton of the committed body
//! model's rest rig (a **synthetic** body: male macros, the rest at ½), in `world`.

use same_edge::ari::Skeleton;
use same_edge::body::fit::default_macros;
use same_edge::body::{BodyModel, JointTransform};
use same_schemas::{Frame, MacroParameters};

pub fn rest_skeleton() -> Skeleton {
    let model = BodyModel::committed().expect("committed body model");
    let macros = MacroParameters {
        gender: 1.0,
        ..default_macros()
    };
    let shaped = model.shape(&macros).expect("valid macros");
    Skeleton::from_rig(&shaped.rest_rig(Frame::World, &JointTransform::identity()))
        .expect("the rest rig has the whitelist joints")
}
