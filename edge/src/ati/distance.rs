//! Closed-form `f64` kernels of ATI's BVH leaf tests: the ray–triangle intersection
//! (Möller–Trumbore, two-sided) and the segment–triangle distance. Metres; any frame.
//!
//! They replace parry's generic leaf queries (GJK for the distance) in the two hot loops of
//! ATI, the candidate rays and the skeletal clearance; the tests check them against parry.

use nalgebra::{Point3, Vector3};

/// The parameter `t >= 0` at which `origin + t * direction` crosses the triangle `[a, b, c]`
/// (either side), or `None`. Edges and vertices count as inside.
pub fn ray_triangle(
    origin: &Point3<f64>,
    direction: &Vector3<f64>,
    [a, b, c]: &[Point3<f64>; 3],
) -> Option<f64> {
    let (e1, e2) = (b - a, c - a);
    let p = direction.cross(&e2);
    let det = e1.dot(&p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - a;
    let u = s.dot(&p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(&e1);
    let v = direction.dot(&q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(&q) * inv;
    (t >= 0.0).then_some(t)
}

/// The closest point of the triangle `[a, b, c]` to `p` (Ericson, *Real-Time Collision
/// Detection*, 5.1.5).
pub fn closest_on_triangle(p: &Point3<f64>, [a, b, c]: &[Point3<f64>; 3]) -> Point3<f64> {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return *a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return *b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return *c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

/// The distance between the segments `[p1, q1]` and `[p2, q2]` (Ericson, 5.1.9).
pub fn segment_segment(
    p1: &Point3<f64>,
    q1: &Point3<f64>,
    p2: &Point3<f64>,
    q2: &Point3<f64>,
) -> f64 {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let eps = 1e-30;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let s = if denom > 0.0 {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t = (b * s + f) / e;
            if t < 0.0 {
                ((-c / a).clamp(0.0, 1.0), 0.0)
            } else if t > 1.0 {
                (((b - c) / a).clamp(0.0, 1.0), 1.0)
            } else {
                (s, t)
            }
        }
    };
    ((p1 + d1 * s) - (p2 + d2 * t)).norm()
}

/// The distance between the segment `[p, q]` and the triangle `tri`: zero when the segment
/// crosses it, otherwise the least of the endpoint–face and segment–edge distances.
pub fn segment_triangle(p: &Point3<f64>, q: &Point3<f64>, tri: &[Point3<f64>; 3]) -> f64 {
    let d = q - p;
    if ray_triangle(p, &d, tri).is_some_and(|t| t <= 1.0) {
        return 0.0;
    }
    let [a, b, c] = tri;
    [
        (closest_on_triangle(p, tri) - p).norm(),
        (closest_on_triangle(q, tri) - q).norm(),
        segment_segment(p, q, a, b),
        segment_segment(p, q, b, c),
        segment_segment(p, q, c, a),
    ]
    .into_iter()
    .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::point_to_parry;
    use parry3d::math::Pose;
    use parry3d::query::{self, Ray, RayCast};
    use parry3d::shape::{Segment, Triangle};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_point(rng: &mut ChaCha8Rng) -> Point3<f64> {
        Point3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
    }

    fn parry_triangle(t: &[Point3<f64>; 3]) -> Triangle {
        Triangle::new(
            point_to_parry(&t[0]),
            point_to_parry(&t[1]),
            point_to_parry(&t[2]),
        )
    }

    #[test]
    fn segment_triangle_distance_agrees_with_parry() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut near = 0;
        for i in 0..4000 {
            let tri = [0; 3].map(|_| random_point(&mut rng));
            let p = random_point(&mut rng);
            // Every other segment ends within a few centimetres of the triangle's centre.
            let q = if i % 2 == 0 {
                random_point(&mut rng)
            } else {
                let centre = Point3::from((tri[0].coords + tri[1].coords + tri[2].coords) / 3.0);
                centre + random_point(&mut rng).coords * 0.04
            };
            let ours = segment_triangle(&p, &q, &tri);
            let segment = Segment::new(point_to_parry(&p), point_to_parry(&q));
            let theirs = query::distance(
                &Pose::IDENTITY,
                &segment,
                &Pose::IDENTITY,
                &parry_triangle(&tri),
            )
            .expect("supported")
            .distance;
            // Both are distances of actual point pairs, so neither is below the true one;
            // parry's GJK stops at a relative tolerance, which shows only at large
            // distances, and parry reports grazing contacts (tens of µm) as touching. Below
            // 5 cm, where `d_skel` matters, they agree to 0.1 mm (1 % of `delta_skel`).
            let theirs = f64::from(theirs);
            assert!(ours <= theirs + 1e-4, "{ours} vs {theirs}");
            if theirs < 0.05 {
                near += 1;
                assert!((ours - theirs).abs() < 1e-4, "{ours} vs {theirs}");
            }
        }
        assert!(near > 500, "{near} near pairs");
    }

    #[test]
    fn ray_triangle_agrees_with_parry() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (mut hits, mut grazing) = (0, 0);
        for _ in 0..2000 {
            let tri = [0; 3].map(|_| random_point(&mut rng));
            let o = random_point(&mut rng);
            let d = (random_point(&mut rng) - o).normalize();
            let ours = ray_triangle(&o, &d, &tri);
            let ray = Ray::new(point_to_parry(&o), crate::convert::to_parry(&d));
            let theirs = parry_triangle(&tri).cast_local_ray(&ray, f32::MAX, false);
            match (ours, theirs) {
                (Some(a), Some(b)) => {
                    hits += 1;
                    assert!((a - f64::from(b)).abs() < 1e-4, "{a} vs {b}");
                }
                (None, None) => {}
                // Grazing hits (on an edge) may differ between f32 and f64.
                _ => grazing += 1,
            }
        }
        assert!(
            hits > 100 && grazing <= 2,
            "{hits} hits, {grazing} disagreements"
        );
    }
}
