//! ATI on a synthetic trunk of about 50k triangles with synthetic ribs: 12 targets (liver and
//! both kidneys, four each), `K = 3`, skeletal clearance on; the BVH pipeline against a naive
//! all-pairs one (every ray against every skin triangle, every entry segment against every
//! bone triangle), measured in the same run. All geometry is synthetic.

#[path = "../tests/ati_support/mod.rs"]
mod ati_support;

use std::hint::black_box;
use std::time::Instant;

use ati_support::*;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::math::Pose;
use parry3d::query;
use parry3d::shape::{Segment, Triangle};
use same_edge::ati::candidates::{cap_directions, cap_half_angle};
use same_edge::ati::scores::s_skel;
use same_edge::ati::views::access_axes;
use same_edge::ati::{Ati, AtiInput, AtiRequest};
use same_schemas::{AnatomyState, BoneState, Mesh, OrganKey, TaskType};

const ROIS: [(&str, [&str; 4]); 3] = [
    (
        "liver",
        ["whole", "porta_hepatis", "hepatic_dome", "right_lobe"],
    ),
    (
        "kidney_left",
        ["whole", "upper_pole", "lower_pole", "renal_hilum"],
    ),
    (
        "kidney_right",
        ["whole", "upper_pole", "lower_pole", "renal_hilum"],
    ),
];

fn requests() -> Vec<AtiRequest> {
    ROIS.iter()
        .map(|(organ, rois)| AtiRequest {
            organ: OrganKey::new(organ).expect("organ key"),
            task: TaskType::Localization,
            rois: rois.iter().map(|r| r.to_string()).collect(),
        })
        .collect()
}

/// Twelve rib-like bars (thin ellipsoids, about 1k triangles each) over the lower chest.
fn skeleton(acs: &Isometry3<f64>) -> Vec<BoneState> {
    let mut bones = Vec::new();
    for (i, y) in [0.06, 0.10, 0.14, 0.18, 0.22, 0.26].iter().enumerate() {
        for (side, name) in [(-1.0, "right"), (1.0, "left")] {
            bones.push(BoneState {
                bone: format!("rib_{name}_{}", 12 - i),
                mesh: ellipsoid(
                    &(acs * Isometry3::translation(side * 0.09, *y, 0.07)),
                    [0.07, 0.006, 0.006],
                    16,
                    36,
                ),
            });
        }
    }
    bones
}

struct Scene {
    anatomy: AnatomyState,
    skin: Mesh,
}

fn scene() -> Scene {
    let acs = placement([0.2, 1.0, 0.1], 0.3, [0.0, 0.1, 1.1]);
    Scene {
        anatomy: anatomy(&acs, skeleton(&acs)),
        skin: ellipsoid(&acs, TRUNK, 128, 200),
    }
}

fn point(v: &[f32; 3]) -> Point3<f64> {
    Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
}

/// Brute-force geometry: no BVH.
struct Naive {
    skin: Vec<[Point3<f64>; 3]>,
    bones: Vec<Triangle>,
}

impl Naive {
    fn new(scene: &Scene) -> Self {
        let tris = |m: &Mesh| -> Vec<[Point3<f64>; 3]> {
            m.triangles
                .iter()
                .map(|t| t.map(|k| point(&m.vertices[k as usize])))
                .collect()
        };
        Naive {
            skin: tris(&scene.skin),
            bones: scene
                .anatomy
                .bones
                .iter()
                .flat_map(|b| tris(&b.mesh))
                .map(|[a, b, c]| {
                    let v = |p: Point3<f64>| {
                        parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32)
                    };
                    Triangle::new(v(a), v(b), v(c))
                })
                .collect(),
        }
    }

    /// Möller–Trumbore against every triangle: the nearest hit, its distance and face normal,
    /// and the number of crossings (for the parity containment test).
    fn cast(&self, o: &Point3<f64>, d: &Vector3<f64>) -> (Option<(f64, Vector3<f64>)>, usize) {
        let mut best: Option<(f64, Vector3<f64>)> = None;
        let mut crossings = 0;
        for [a, b, c] in &self.skin {
            let (e1, e2) = (b - a, c - a);
            let p = d.cross(&e2);
            let det = e1.dot(&p);
            if det.abs() < 1e-15 {
                continue;
            }
            let s = o - a;
            let u = s.dot(&p) / det;
            let qv = s.cross(&e1);
            let v = d.dot(&qv) / det;
            let t = e2.dot(&qv) / det;
            if u < 0.0 || v < 0.0 || u + v > 1.0 || t < 0.0 {
                continue;
            }
            crossings += 1;
            if best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, e1.cross(&e2).normalize()));
            }
        }
        (best, crossings)
    }

    fn clearance(&self, q: &Point3<f64>, p: &Point3<f64>, cap: f64) -> f64 {
        let v = |p: &Point3<f64>| parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32);
        let segment = Segment::new(v(q), v(p));
        self.bones
            .iter()
            .map(|t| {
                query::distance(&Pose::IDENTITY, &segment, &Pose::IDENTITY, t)
                    .map_or(0.0, |d| f64::from(d.distance))
            })
            .fold(cap, f64::min)
    }

    /// The same algorithm as `Ati::initialize` (seeds, caps, every candidate scored, top 3),
    /// returning the best contacts.
    fn run(&self, input: &AtiInput, requests: &[AtiRequest], ati: &Ati) -> Vec<Point3<f64>> {
        let cfg = ati.config();
        let mut best = Vec::new();
        for req in requests {
            let organ = input.organ(req.organ).expect("organ");
            for roi in &req.rois {
                let key = same_schemas::LocationKey::new(roi).expect("key");
                let p = *organ.landmark(&key).unwrap_or(organ.centroid());
                assert!(self.cast(&p, &Vector3::z()).1 % 2 == 1, "inside");
                let mut scored: Vec<(f64, usize, Point3<f64>)> = Vec::new();
                for axis in access_axes(req.organ, input.acs()) {
                    let Some((depth, _)) = self.cast(&p, &axis.direction).0 else {
                        continue;
                    };
                    let seed = p + axis.direction.into_inner() * depth;
                    let half = cap_half_angle(depth, cfg);
                    for d in cap_directions(&axis.direction, half, cfg.cap_samples()) {
                        let Some((t, n)) = self.cast(&p, &d).0 else {
                            continue;
                        };
                        let q = p + d.into_inner() * t;
                        let s_align = n.dot(&d);
                        if (q - seed).norm() > cfg.candidate_radius_m() || s_align <= 0.0 {
                            continue;
                        }
                        let delta = cfg.delta_skel_m();
                        let s = s_align * s_skel(self.clearance(&q, &p, delta), delta);
                        scored.push((s, scored.len(), q));
                    }
                }
                scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
                scored.truncate(cfg.k_cand());
                best.extend(scored.first().map(|s| s.2));
            }
        }
        best
    }
}

fn bench(c: &mut Criterion) {
    let scene = scene();
    let requests = requests();
    let ati = Ati::default();
    let input = AtiInput::from_anatomy(&scene.anatomy, &scene.skin).expect("input");
    let naive = Naive::new(&scene);
    println!(
        "synthetic trunk: {} skin triangles, {} bone triangles in {} bones",
        input.skin().triangle_count(),
        input.skeleton().map_or(0, |s| s.triangle_count()),
        input.skeleton().map_or(0, |s| s.bone_count()),
    );
    let run_bvh = || {
        requests
            .iter()
            .map(|r| ati.initialize(&input, r, envelope()).expect("ATI"))
            .collect::<Vec<_>>()
    };
    // Both implementations pick best contacts within a millimetre of each other (the naive
    // one uses flat face normals, the BVH one blended vertex normals).
    let bvh_best: Vec<Point3<f64>> = run_bvh()
        .iter()
        .flat_map(|p| {
            p.targets
                .iter()
                .map(|t| Point3::from(t.candidates[0].contact))
        })
        .collect();
    let naive_best = naive.run(&input, &requests, &ati);
    let agree = bvh_best
        .iter()
        .zip(&naive_best)
        .filter(|(a, b)| (*a - *b).norm() < 1e-3)
        .count();
    println!(
        "best contacts agreeing within 1 mm: {agree}/{}",
        bvh_best.len()
    );

    let mut group = c.benchmark_group("ati_12_targets_k3_skeleton");
    group.sample_size(10);
    group.bench_function("bvh", |b| b.iter(|| black_box(run_bvh())));
    group.bench_function("naive_all_pairs", |b| {
        b.iter(|| black_box(naive.run(&input, &requests, &ati)))
    });
    group.bench_function("build_indexes", |b| {
        b.iter(|| black_box(AtiInput::from_anatomy(&scene.anatomy, &scene.skin).expect("input")))
    });
    group.finish();

    let time = |f: &dyn Fn()| {
        let start = Instant::now();
        f();
        start.elapsed().as_secs_f64()
    };
    let bvh_s = (0..20)
        .map(|_| time(&|| drop(black_box(run_bvh()))))
        .fold(f64::MAX, f64::min);
    let naive_s = time(&|| drop(black_box(naive.run(&input, &requests, &ati))));
    println!(
        "best of runs: bvh {:.3} ms, naive {:.1} ms, ratio naive/bvh {:.0}x",
        bvh_s * 1e3,
        naive_s * 1e3,
        naive_s / bvh_s
    );
    // The machine may be shared: report its load with the timings.
    if let Ok(load) = std::fs::read_to_string("/proc/loadavg") {
        println!("load average (1, 5, 15 min): {}", load.trim());
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
