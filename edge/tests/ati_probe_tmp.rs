use same_edge::body::{BodyModel, asset};
use std::collections::HashMap;
#[test]
fn skin_topology() {
    let m = BodyModel::load(&asset::committed_dir().join(asset::ASSET_FILE)).unwrap();
    let t = m.skin_triangles();
    let mut e: HashMap<(u32, u32), i32> = HashMap::new();
    for tri in t {
        for k in 0..3 {
            let a = tri[k];
            let b = tri[(k + 1) % 3];
            *e.entry((a, b)).or_default() += 1;
        }
    }
    let mut boundary = 0;
    let mut nonman = 0;
    for (&(a, b), &c) in &e {
        let r = e.get(&(b, a)).copied().unwrap_or(0);
        if r == 0 {
            boundary += 1;
        }
        if c > 1 {
            nonman += 1;
        }
    }
    println!(
        "tris {} verts {} boundary {} nonman {}",
        t.len(),
        m.skin_vertex_count(),
        boundary,
        nonman
    );
}
