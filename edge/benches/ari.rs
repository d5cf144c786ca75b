//! ARI instantiation from the committed prior on the committed body model's rest rig
//! (default macros; synthetic): every organ of the prior (target under 1 ms; the paper
//! reports 0.76 s on CPU), the liver alone (target under 0.1 ms; paper 0.08 s), both with
//! and without meshes, and the skeleton prior. Baseline in the same run: ATI's keypoint
//! baseline for the liver (a fixed offset from the keypoints), the cheapest placement.
//!
//! `cargo bench -p same-edge --bench ari`

#[path = "../tests/ari_support/mod.rs"]
mod ari_support;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use same_edge::ari::{Options, Prior};
use same_schemas::OrganKey;

fn bench(c: &mut Criterion) {
    let prior = Prior::committed().expect("committed prior");
    let skeleton = ari_support::rest_skeleton();
    let liver = OrganKey::new("liver").expect("organ key");
    let organs = prior.organs().count();
    let meshes = Options { meshes: true };
    let mut group = c.benchmark_group("ari");
    group.bench_function("keypoint baseline, liver (baseline)", |b| {
        let model = prior.keypoint_baseline(liver).expect("liver baseline");
        b.iter(|| black_box(model.predict(black_box(&skeleton))))
    });
    group.bench_function(format!("all {organs} organs"), |b| {
        b.iter(|| black_box(prior.instantiate(black_box(&skeleton), Options::default())))
    });
    group.bench_function(format!("all {organs} organs with meshes"), |b| {
        b.iter(|| black_box(prior.instantiate(black_box(&skeleton), meshes)))
    });
    group.bench_function("liver", |b| {
        b.iter(|| {
            black_box(
                prior
                    .instantiate_organ(black_box(&skeleton), liver, Options::default())
                    .expect("liver"),
            )
        })
    });
    group.bench_function("liver with mesh", |b| {
        b.iter(|| {
            black_box(
                prior
                    .instantiate_organ(black_box(&skeleton), liver, meshes)
                    .expect("liver"),
            )
        })
    });
    group.bench_function("skeleton prior (5 bone groups, meshes)", |b| {
        b.iter(|| black_box(prior.instantiate_bones(black_box(&skeleton))))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
