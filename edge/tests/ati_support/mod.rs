//! Synthetic ATI geometry (shared by the ATI tests and the benchmark): ellipsoid trunks, box
//! bones and a three-organ anatomy. Everything here is made up and labelled synthetic.
#![allow(dead_code)]

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use same_schemas::examples::{producer, route};
use same_schemas::{
    AnatomyState, BoneState, Envelope, Frame, Landmark, LocationKey, Mesh, OrganKey, OrganState,
    SCHEMA_VERSION, Transform,
};

/// Semi-axes of the default trunk (lateral, superior, anterior), metres.
pub const TRUNK: [f64; 3] = [0.17, 0.32, 0.12];

/// A closed, outward-wound UV ellipsoid with `rings` latitude bands and `sectors` longitudes
/// (`2 sectors (rings − 1)` triangles), its axes the columns of `pose`'s rotation.
pub fn ellipsoid(pose: &Isometry3<f64>, semi: [f64; 3], rings: usize, sectors: usize) -> Mesh {
    let local = |v: Vector3<f64>| pose * Point3::from(v.component_mul(&Vector3::from(semi)));
    let mut vertices = vec![local(Vector3::new(0.0, 0.0, 1.0))];
    for i in 1..rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..sectors {
            let phi = std::f64::consts::TAU * j as f64 / sectors as f64;
            vertices.push(local(Vector3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            )));
        }
    }
    vertices.push(local(Vector3::new(0.0, 0.0, -1.0)));
    let south = (vertices.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * sectors + j % sectors) as u32;
    let mut triangles = Vec::new();
    for j in 0..sectors {
        triangles.push([0, ring(1, j), ring(1, j + 1)]);
        triangles.push([south, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..sectors {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            triangles.push([a, c, d]);
            triangles.push([a, d, b]);
        }
    }
    Mesh {
        frame: Frame::World,
        vertices: vertices
            .iter()
            .map(|p| p.coords.map(|x| x as f32).into())
            .collect(),
        triangles,
        normals: None,
    }
}

/// An axis-aligned (in `pose`) closed box, outward wound.
pub fn cuboid(pose: &Isometry3<f64>, half: [f64; 3]) -> Mesh {
    let corner = |i: usize| {
        let s = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
        pose * Point3::new(s(1) * half[0], s(2) * half[1], s(4) * half[2])
    };
    let triangles = vec![
        [0, 2, 3],
        [0, 3, 1], // -z
        [4, 5, 7],
        [4, 7, 6], // +z
        [0, 1, 5],
        [0, 5, 4], // -y
        [2, 6, 7],
        [2, 7, 3], // +y
        [0, 4, 6],
        [0, 6, 2], // -x
        [1, 3, 7],
        [1, 7, 5], // +x
    ];
    Mesh {
        frame: Frame::World,
        vertices: (0..8)
            .map(|i| corner(i).coords.map(|x| x as f32).into())
            .collect(),
        triangles,
        normals: None,
    }
}

/// The ACS as the schema transform `body` in `world`.
pub fn acs_transform(pose: &Isometry3<f64>) -> Transform {
    let q = pose.rotation;
    Transform {
        parent: Frame::World,
        child: Frame::Body,
        translation: pose.translation.vector.into(),
        rotation: same_schemas::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// A test envelope.
pub fn envelope() -> Envelope {
    Envelope::new(route(), producer())
}

fn loc(key: &str) -> LocationKey {
    LocationKey::new(key).expect("a valid location key")
}

/// An organ at `centroid` (`body` coordinates) with `landmarks` (`body` coordinates), mapped to
/// `world` by `acs`; isotropic `sigma_pos` (m) and `sigma_scale` (log units).
pub fn organ(
    acs: &Isometry3<f64>,
    key: &str,
    centroid: [f64; 3],
    landmarks: &[(&str, [f64; 3])],
    sigma_pos: f64,
    sigma_scale: f64,
) -> OrganState {
    let world = |p: [f64; 3]| -> [f64; 3] { (acs * Point3::from(p)).coords.into() };
    let i3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    OrganState {
        organ: OrganKey::new(key).expect("a valid organ key"),
        mesh: None,
        centroid: world(centroid),
        log_scale: [0.0; 3],
        rotation: i3,
        sigma_dc: i3.map(|r| r.map(|x| x * 4e-4)),
        sigma2_pos: [sigma_pos * sigma_pos; 3],
        sigma2_scale: [sigma_scale * sigma_scale; 3],
        landmarks: landmarks
            .iter()
            .map(|(k, p)| Landmark {
                location: loc(k),
                position: world(*p),
            })
            .collect(),
        prior_real_subjects: 40,
        single_subject_prior: false,
    }
}

/// Liver and both kidneys, four targets each (`whole` plus three landmarks), in `body`
/// coordinates of the default trunk.
pub fn organs(acs: &Isometry3<f64>) -> Vec<OrganState> {
    let kidney = |key: &str, s: f64| {
        organ(
            acs,
            key,
            [0.07 * s, -0.02, -0.04],
            &[
                ("upper_pole", [0.075 * s, 0.03, -0.045]),
                ("lower_pole", [0.065 * s, -0.07, -0.035]),
                ("renal_hilum", [0.05 * s, -0.02, -0.03]),
            ],
            0.01,
            0.05,
        )
    };
    vec![
        organ(
            acs,
            "liver",
            [-0.07, 0.10, 0.02],
            &[
                ("porta_hepatis", [-0.03, 0.08, 0.0]),
                ("hepatic_dome", [-0.06, 0.17, 0.02]),
                ("right_lobe", [-0.10, 0.08, 0.02]),
            ],
            0.01,
            0.05,
        ),
        kidney("kidney_left", 1.0),
        kidney("kidney_right", -1.0),
    ]
}

/// A synthetic anatomy on the default trunk placed by `acs`, with `bones`.
pub fn anatomy(acs: &Isometry3<f64>, bones: Vec<BoneState>) -> AnatomyState {
    AnatomyState {
        schema_version: SCHEMA_VERSION,
        envelope: envelope(),
        acs: acs_transform(acs),
        organs: organs(acs),
        bones,
        synthetic: true,
    }
}

/// Synthetic "ribs": thin bars across the anterior and lateral lower chest, `body`
/// coordinates mapped by `acs`.
pub fn ribs(acs: &Isometry3<f64>) -> Vec<BoneState> {
    [0.12, 0.16, 0.20]
        .iter()
        .enumerate()
        .map(|(i, &y)| BoneState {
            bone: format!("rib_right_{}", 8 + i),
            mesh: cuboid(
                &(acs * Isometry3::translation(-0.08, y, 0.08)),
                [0.07, 0.006, 0.006],
            ),
        })
        .collect()
}

/// A body pose: a rotation about `axis` by `angle` and a translation.
pub fn placement(axis: [f64; 3], angle: f64, t: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Vector3::from(t).into(),
        UnitQuaternion::from_scaled_axis(Vector3::from(axis).normalize() * angle),
    )
}
