//! GLB (binary glTF 2.0) through the `gltf` crate.

use std::path::Path;

use gltf::accessor::{DataType, Dimensions};
use gltf::buffer::Source;
use gltf::mesh::Mode;
use nalgebra::{Matrix4, Point3};

use super::{Format, Limits, MeshError, RawMesh};

/// Deepest node hierarchy followed (a guard against malformed files).
const MAX_DEPTH: usize = 256;

/// Every triangle primitive of the default scene (or of all scenes), node transforms applied,
/// within `limits`: node visits (a node shared by several parents is visited once per path)
/// and the vertices and triangles each primitive declares, checked before it is read.
/// A GLB container (glTF 2.0 binary): the header, the JSON chunk (`json`, padded with spaces)
/// and the BIN chunk (`bin`, padded with zeros), each chunk 4-byte aligned. For tests and the
/// fuzz harness's seeds: SAMe reads GLB, it does not export it.
pub fn container(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let pad = |bytes: &[u8], with: u8| {
        let mut v = bytes.to_vec();
        v.resize(bytes.len().next_multiple_of(4), with);
        v
    };
    let (json, bin) = (pad(json, b' '), pad(bin, 0));
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    for part in [
        &b"glTF"[..],
        &2u32.to_le_bytes(),
        &(total as u32).to_le_bytes(),
        &(json.len() as u32).to_le_bytes(),
        b"JSON",
        &json,
        &(bin.len() as u32).to_le_bytes(),
        b"BIN\0",
        &bin,
    ] {
        out.extend_from_slice(part);
    }
    out
}

pub(super) fn read(path: &Path, bytes: &[u8], limits: &Limits) -> Result<RawMesh, MeshError> {
    let err = |reason: String| MeshError::parse(path, Format::Glb, reason);
    let too_large = |e| MeshError::too_large(path, Format::Glb, e);
    precheck(bytes).map_err(err)?;
    let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| err(e.to_string()))?;
    let blob = gltf.blob.as_deref();
    let mut raw = RawMesh::default();
    let roots: Vec<gltf::Node<'_>> = match gltf.default_scene() {
        Some(scene) => scene.nodes().collect(),
        None => gltf.scenes().flat_map(|s| s.nodes()).collect(),
    };
    let mut stack: Vec<(gltf::Node<'_>, Matrix4<f64>, usize)> = roots
        .into_iter()
        .rev()
        .map(|n| (n, Matrix4::identity(), 0))
        .collect();
    let mut visits = 0u64;
    while let Some((node, parent, depth)) = stack.pop() {
        visits += 1;
        Limits::check("node visits", visits, limits.max_node_visits).map_err(too_large)?;
        if depth > MAX_DEPTH {
            return Err(err(format!("node hierarchy deeper than {MAX_DEPTH}")));
        }
        let local = node.transform().matrix();
        let world = parent * Matrix4::from_fn(|r, c| f64::from(local[c][r]));
        if let Some(mesh) = node.mesh() {
            for primitive in mesh.primitives() {
                let vertices = primitive
                    .get(&gltf::Semantic::Positions)
                    .map_or(0, |a| a.count() as u64);
                let corners = primitive.indices().map_or(vertices, |a| a.count() as u64);
                raw.check_growth(vertices, corners, limits)
                    .map_err(too_large)?;
                read_primitive(&primitive, blob, &world, &mut raw).map_err(|reason| {
                    err(format!(
                        "mesh {} primitive {}: {reason}",
                        mesh.index(),
                        primitive.index()
                    ))
                })?;
            }
        }
        let children: Vec<_> = node.children().collect();
        for child in children.into_iter().rev() {
            stack.push((child, world, depth + 1));
        }
    }
    Ok(raw)
}

/// Checks what the `gltf` crate takes on trust before it parses: a GLB header's length (at
/// least the header's 12 bytes; a shorter one overflows its subtraction), and that every
/// primitive attribute names an existing accessor (its validation indexes them unchecked).
fn precheck(bytes: &[u8]) -> Result<(), String> {
    let json: std::borrow::Cow<'_, [u8]> = if bytes.starts_with(b"glTF") {
        let length = bytes
            .get(8..12)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .ok_or("a GLB header shorter than 12 bytes")?;
        if length < 12 {
            return Err(format!("GLB length {length} is shorter than its header"));
        }
        gltf::Glb::from_slice(bytes)
            .map_err(|e| e.to_string())?
            .json
    } else {
        bytes.into()
    };
    let root = gltf::json::Root::from_slice(&json).map_err(|e| e.to_string())?;
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            for index in primitive.attributes.values() {
                if index.value() >= root.accessors.len() {
                    return Err(format!(
                        "mesh {m} primitive {p}: an attribute names accessor {} of {}",
                        index.value(),
                        root.accessors.len()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Checks what the `gltf` crate's accessor reader computes unchecked: at least one element,
/// no sparse storage, a stride no shorter than an element, and the element and view extents
/// without overflow.
fn check_accessor(a: &gltf::Accessor<'_>, what: &str) -> Result<(), String> {
    let bad = |why: &str| format!("{what} accessor {}: {why}", a.index());
    if a.count() == 0 {
        return Err(bad("no element"));
    }
    if a.sparse().is_some() {
        return Err(bad("sparse storage is not read"));
    }
    if let Some(view) = a.view() {
        let size = a.size();
        let stride = view.stride().unwrap_or(size);
        if stride < size {
            return Err(bad(&format!(
                "stride {stride} is shorter than its {size}-byte element"
            )));
        }
        let end = stride
            .checked_mul(a.count() - 1)
            .and_then(|x| x.checked_add(a.offset()))
            .and_then(|x| x.checked_add(size));
        let view_end = view.offset().checked_add(view.length());
        if end.is_none() || view_end.is_none() {
            return Err(bad("its extent overflows"));
        }
    }
    Ok(())
}

fn read_primitive(
    primitive: &gltf::Primitive<'_>,
    blob: Option<&[u8]>,
    world: &Matrix4<f64>,
    raw: &mut RawMesh,
) -> Result<(), String> {
    let mode = primitive.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Ok(());
    }
    if let Some(a) = primitive.get(&gltf::Semantic::Positions) {
        check_accessor(&a, "POSITION")?;
        if (a.data_type(), a.dimensions()) != (DataType::F32, Dimensions::Vec3) {
            return Err(format!(
                "POSITION accessor {} is {:?} {:?}, not float VEC3",
                a.index(),
                a.data_type(),
                a.dimensions()
            ));
        }
    }
    if let Some(a) = primitive.indices() {
        check_accessor(&a, "index")?;
        if !matches!(a.data_type(), DataType::U8 | DataType::U16 | DataType::U32)
            || a.dimensions() != Dimensions::Scalar
        {
            return Err(format!(
                "index accessor {} is {:?} {:?}, not an unsigned SCALAR",
                a.index(),
                a.data_type(),
                a.dimensions()
            ));
        }
    }
    let reader = primitive.reader(|buffer| match buffer.source() {
        Source::Bin => blob,
        Source::Uri(_) => None,
    });
    let positions = reader
        .read_positions()
        .ok_or("no POSITION data in the GLB's binary chunk (external buffers are not read)")?;
    let base = raw.positions.len() as u64;
    for p in positions {
        let q = world.transform_point(&Point3::new(
            f64::from(p[0]),
            f64::from(p[1]),
            f64::from(p[2]),
        ));
        raw.positions.push([q.x, q.y, q.z]);
    }
    let count = raw.positions.len() as u64 - base;
    let indices: Vec<u64> = match reader.read_indices() {
        Some(ix) => ix.into_u32().map(|i| base + u64::from(i)).collect(),
        None => (base..base + count).collect(),
    };
    // A mirroring transform turns counter-clockwise into clockwise.
    let mirrored = world.fixed_view::<3, 3>(0, 0).determinant() < 0.0;
    let mut push = |a: u64, b: u64, c: u64| {
        raw.triangles
            .push(if mirrored { [a, c, b] } else { [a, b, c] });
    };
    match mode {
        Mode::Triangles => {
            for t in indices.chunks_exact(3) {
                push(t[0], t[1], t[2]);
            }
        }
        Mode::TriangleStrip => {
            for (k, w) in indices.windows(3).enumerate() {
                if k % 2 == 0 {
                    push(w[0], w[1], w[2]);
                } else {
                    push(w[1], w[0], w[2]);
                }
            }
        }
        _ => {
            if let Some((&first, rest)) = indices.split_first() {
                for w in rest.windows(2) {
                    push(first, w[0], w[1]);
                }
            }
        }
    }
    Ok(())
}
