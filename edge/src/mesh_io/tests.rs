//! Reader tests on small files of every format written here, and on the HuBMAP skin when
//! the shared data is present.

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};
use same_schemas::Validate;

use super::*;

/// Corners of the cube `[0, s]³`, corner `i` at `(i & 1, i >> 1 & 1, i >> 2 & 1) · s`.
fn corners(s: f64) -> Vec<[f64; 3]> {
    (0..8)
        .map(|i| {
            [
                (i & 1) as f64 * s,
                ((i >> 1) & 1) as f64 * s,
                ((i >> 2) & 1) as f64 * s,
            ]
        })
        .collect()
}

/// The cube's faces, counter-clockwise seen from outside.
const QUADS: [[u32; 4]; 6] = [
    [0, 4, 6, 2],
    [1, 3, 7, 5],
    [0, 1, 5, 4],
    [2, 6, 7, 3],
    [0, 2, 3, 1],
    [4, 5, 7, 6],
];

fn triangles(inward: bool) -> Vec<[u32; 3]> {
    QUADS
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .map(|t| if inward { [t[0], t[2], t[1]] } else { t })
        .collect()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Checks a read cube of side `s` m: welded to 8 corners, closed, outward.
fn assert_cube(mesh: &TriMesh, s: f64) {
    assert_eq!(mesh.vertices().len(), 8);
    assert_eq!(mesh.triangles().len(), 12);
    assert!(mesh.is_closed());
    assert!((mesh.signed_volume() - s * s * s).abs() < 1e-9 * s * s * s);
    assert!((mesh.area() - 6.0 * s * s).abs() < 1e-9 * s * s);
    let centre = Point3::new(s / 2.0, s / 2.0, s / 2.0);
    for (p, n) in mesh.vertices().iter().zip(mesh.normals()) {
        assert!((n.norm() - 1.0).abs() < 1e-12);
        let outward = (p - centre).normalize();
        // Area weighting over the fan triangulation tilts corner normals off the diagonal.
        assert!(n.dot(&outward) > 0.8, "corner normal {n:?} at {p:?}");
    }
    mesh.to_schema().validate().unwrap();
}

fn obj_text(s: f64, inward: bool) -> String {
    let mut text = String::from("# cube\no cube\n");
    for c in corners(s) {
        text += &format!("v {} {} {}\n", c[0], c[1], c[2]);
    }
    for q in QUADS {
        let q = if inward { [q[0], q[3], q[2], q[1]] } else { q };
        text += &format!("f {} {} {} {}\n", q[0] + 1, q[1] + 1, q[2] + 1, q[3] + 1);
    }
    text
}

#[test]
fn obj_quads_are_triangulated_and_an_inward_cube_is_turned_outward() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "cube.OBJ", obj_text(0.5, true).as_bytes());
    assert_cube(&read(&path, Units::M).unwrap(), 0.5);
}

#[test]
fn millimetres_become_metres() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "cube.obj", obj_text(500.0, false).as_bytes());
    let mesh = read(&path, Units::Mm).unwrap();
    assert_cube(&mesh, 0.5);
    assert_eq!("mm".parse::<Units>(), Ok(Units::Mm));
    assert!("cm".parse::<Units>().is_err());
}

fn ply_header(format: &str, faces: usize) -> String {
    format!(
        "ply\nformat {format} 1.0\ncomment written by the test\nelement vertex 8\n\
         property double x\nproperty double y\nproperty double z\nproperty uchar red\n\
         element face {faces}\nproperty list uchar int vertex_indices\nproperty float quality\n\
         element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
    )
}

fn ply_binary(big_endian: bool) -> Vec<u8> {
    let mut bytes = ply_header(
        if big_endian {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        },
        6,
    )
    .into_bytes();
    let put = |b: &mut Vec<u8>, le: &[u8], be: &[u8]| {
        b.extend_from_slice(if big_endian { be } else { le });
    };
    for c in corners(0.5) {
        for x in c {
            put(&mut bytes, &x.to_le_bytes(), &x.to_be_bytes());
        }
        bytes.push(200);
    }
    for q in QUADS {
        bytes.push(4);
        for i in q {
            let i = i as i32;
            put(&mut bytes, &i.to_le_bytes(), &i.to_be_bytes());
        }
        put(&mut bytes, &1.5f32.to_le_bytes(), &1.5f32.to_be_bytes());
    }
    for i in [0i32, 1] {
        put(&mut bytes, &i.to_le_bytes(), &i.to_be_bytes());
    }
    bytes
}

#[test]
fn ply_ascii_and_both_binary_byte_orders() {
    let dir = tempfile::tempdir().unwrap();
    let mut ascii = ply_header("ascii", 6);
    for c in corners(0.5) {
        ascii += &format!("{} {} {} 200\n", c[0], c[1], c[2]);
    }
    for q in QUADS {
        ascii += &format!("4 {} {} {} {} 1.5\n", q[0], q[1], q[2], q[3]);
    }
    ascii += "0 1\n";
    let a = read(&write(dir.path(), "a.ply", ascii.as_bytes()), Units::M).unwrap();
    let le = read(&write(dir.path(), "le.ply", &ply_binary(false)), Units::M).unwrap();
    let be = read(&write(dir.path(), "be.ply", &ply_binary(true)), Units::M).unwrap();
    assert_cube(&a, 0.5);
    assert_eq!(a, le);
    assert_eq!(a, be);
}

#[test]
fn stl_ascii_and_binary_weld_their_facet_corners() {
    let dir = tempfile::tempdir().unwrap();
    let c = corners(0.5);
    let facets: Vec<stl_io::Triangle> = triangles(false)
        .iter()
        .map(|t| stl_io::Triangle {
            normal: stl_io::Normal::new([0.0; 3]),
            vertices: t.map(|i| stl_io::Vertex::new(c[i as usize].map(|x| x as f32))),
        })
        .collect();
    let mut binary = Vec::new();
    stl_io::write_stl(&mut binary, facets.iter()).unwrap();
    let mut ascii = String::from("solid cube\n");
    for t in triangles(false) {
        ascii += "facet normal 0 0 0\nouter loop\n";
        for i in t {
            let p = c[i as usize];
            ascii += &format!("vertex {} {} {}\n", p[0], p[1], p[2]);
        }
        ascii += "endloop\nendfacet\n";
    }
    ascii += "endsolid cube\n";
    let b = read(&write(dir.path(), "b.stl", &binary), Units::M).unwrap();
    let a = read(&write(dir.path(), "a.stl", ascii.as_bytes()), Units::M).unwrap();
    assert_cube(&b, 0.5);
    assert_cube(&a, 0.5);
}

/// A GLB of the cube without its +z face (an open box), in two primitives under a
/// translated parent node and a mirroring child node.
fn glb_open_box() -> Vec<u8> {
    let c = corners(0.5);
    let tris: Vec<[u32; 3]> = triangles(false).into_iter().take(10).collect();
    let mut bin = Vec::new();
    for p in &c {
        for x in p {
            bin.extend_from_slice(&(*x as f32).to_le_bytes());
        }
    }
    let pos_len = bin.len();
    for t in &tris {
        for i in t {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let half = 5 * 3 * 4;
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{{"translation":[1,2,3],"children":[1]}},{{"scale":[-1,1,1],"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}},
                                 {{"attributes":{{"POSITION":0}},"indices":2}}]}}],
        "buffers":[{{"byteLength":{total}}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{pos_len}}},
                       {{"buffer":0,"byteOffset":{pos_len},"byteLength":{half}}},
                       {{"buffer":0,"byteOffset":{second},"byteLength":{half}}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":8,"type":"VEC3",
                       "min":[0,0,0],"max":[0.5,0.5,0.5]}},
                     {{"bufferView":1,"componentType":5125,"count":15,"type":"SCALAR"}},
                     {{"bufferView":2,"componentType":5125,"count":15,"type":"SCALAR"}}]}}"#,
        total = bin.len(),
        second = pos_len + half,
    );
    super::glb::container(json.as_bytes(), &bin)
}

#[test]
fn glb_applies_node_transforms_and_keeps_mirrored_faces_outward() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = read(&write(dir.path(), "box.glb", &glb_open_box()), Units::M).unwrap();
    assert_eq!(mesh.vertices().len(), 8);
    assert_eq!(mesh.triangles().len(), 10);
    assert!(!mesh.is_closed());
    let (lo, hi) = mesh.bounding_box();
    assert!((lo - Point3::new(0.5, 2.0, 3.0)).norm() < 1e-6, "{lo:?}");
    assert!((hi - Point3::new(1.0, 2.5, 3.5)).norm() < 1e-6, "{hi:?}");
    let centre = nalgebra::center(&lo, &hi);
    for t in mesh.triangles() {
        let [a, b, c] = t.map(|i| mesh.vertices()[i as usize]);
        let n: Vector3<f64> = (b - a).cross(&(c - a));
        let mid = Point3::from((a.coords + b.coords + c.coords) / 3.0);
        assert!(n.dot(&(mid - centre)) > 0.0, "face {t:?} winds inward");
    }
}

#[test]
fn typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let unknown = write(dir.path(), "cube.3ds", b"");
    assert!(matches!(
        read(&unknown, Units::M),
        Err(MeshError::UnknownExtension { .. })
    ));
    let empty = write(dir.path(), "empty.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    assert!(matches!(
        read(&empty, Units::M),
        Err(MeshError::Empty { .. })
    ));
    let degenerate = write(
        dir.path(),
        "flat.ply",
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
          property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
          0 0 0\n0 0 0\n1 0 0\n3 0 1 2\n",
    );
    assert!(matches!(
        read(&degenerate, Units::M),
        Err(MeshError::Empty { .. })
    ));
    let header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                  property float z\nelement face 1\nproperty list uchar int vertex_indices\n\
                  end_header\n";
    let bad = write(
        dir.path(),
        "bad.ply",
        format!("{header}0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n").as_bytes(),
    );
    assert!(matches!(
        read(&bad, Units::M),
        Err(MeshError::BadIndex {
            triangle: 0,
            index: 9,
            vertices: 3,
            ..
        })
    ));
    let nan = write(
        dir.path(),
        "nan.ply",
        format!("{header}0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n").as_bytes(),
    );
    assert!(matches!(
        read(&nan, Units::M),
        Err(MeshError::NonFinite { vertex: 1, .. })
    ));
    let truncated = write(
        dir.path(),
        "cut.ply",
        format!("{header}0 0 0\n1 0").as_bytes(),
    );
    assert!(matches!(
        read(&truncated, Units::M),
        Err(MeshError::Parse { .. })
    ));
    let not_glb = write(dir.path(), "x.glb", b"glTF garbage");
    assert!(matches!(
        read(&not_glb, Units::M),
        Err(MeshError::Parse { .. })
    ));
    let missing = dir.path().join("missing.stl");
    assert!(matches!(
        read(&missing, Units::M),
        Err(MeshError::Io { .. })
    ));
}

#[test]
fn a_millimetre_skin_read_as_metres_is_wrongly_scaled() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "tall.obj", obj_text(1800.0, false).as_bytes());
    let err = read_skin(&path, Units::M).unwrap_err();
    assert!(matches!(
        err,
        MeshError::WronglyScaled {
            units: Units::M,
            ..
        }
    ));
    assert!(
        err.to_string().contains("did you mean --units mm?"),
        "{err}"
    );
    assert!(read_skin(&path, Units::Mm).is_ok());
}

fn shared_skin() -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/anatomy/hubmap_vh_male/VH_M_Skin.glb");
    same_schemas::local::require(path, same_schemas::local::SHARED)
}

#[test]
fn hubmap_male_skin() {
    let Some(path) = shared_skin() else {
        return;
    };
    let mesh = read_skin(&path, Units::M).unwrap();
    let (lo, hi) = mesh.bounding_box();
    // README: y −915.0…914.9 mm, x ±523.2 mm.
    assert!(
        (hi.y - lo.y - 1.8299).abs() < 2e-3,
        "stature {}",
        hi.y - lo.y
    );
    assert!((hi.x - lo.x - 1.0464).abs() < 2e-3, "span {}", hi.x - lo.x);
    let centroid = mesh
        .vertices()
        .iter()
        .map(|p| p.coords)
        .sum::<Vector3<f64>>()
        / mesh.vertices().len() as f64;
    // Outward: normals point away from the body's axis for most vertices.
    let outward = mesh
        .vertices()
        .iter()
        .zip(mesh.normals())
        .filter(|(p, n)| {
            let radial = Vector3::new(p.x - centroid.x, 0.0, p.z - centroid.z);
            n.dot(&radial) > 0.0
        })
        .count();
    assert!(
        outward * 10 > mesh.vertices().len() * 7,
        "{outward} outward"
    );
    mesh.to_schema().validate().unwrap();
    let err = read_skin(&path, Units::Mm).unwrap_err();
    assert!(err.to_string().contains("did you mean --units m?"), "{err}");
}
