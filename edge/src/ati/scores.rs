//! Candidate scores and ranking: `s_align = −n(q)ᵀ r(q)`,
//! `s_skel = min(1, d_skel / delta_skel)`, `s = s_align · s_skel`, and `TopK`.

use super::candidates::SkinCandidate;

/// `s_align(q) = −n(q)ᵀ r(q)`, clamped to `[−1, 1]` against rounding.
pub fn s_align(candidate: &SkinCandidate) -> f64 {
    (-candidate.normal.dot(&candidate.ray)).clamp(-1.0, 1.0)
}

/// `s_skel = min(1, d_skel / delta_skel)`, in `[0, 1]`; `d_skel` and `delta_skel` in metres.
pub fn s_skel(d_skel_m: f64, delta_skel_m: f64) -> f64 {
    (d_skel_m / delta_skel_m).clamp(0.0, 1.0)
}

/// A scored candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scored {
    pub candidate: SkinCandidate,
    /// The candidate's position in `Q` (breaks ties: the earlier wins).
    pub index: usize,
    pub s_align: f64,
    pub s_skel: f64,
    /// `s = s_align · s_skel`.
    pub score: f64,
}

/// `TopK` of `Q` by `s`, best first, ties broken by position in `Q`.
///
/// `s_skel_of` is evaluated lazily, in decreasing `s_align`, and no longer once the `k`-th
/// best score exceeds every remaining `s_align` (`s ≤ s_align` for the forward-facing
/// candidates of `Q`, whose `s_align > 0`): the result equals that of scoring every
/// candidate.
pub fn top_k(
    q: &[SkinCandidate],
    k: usize,
    mut s_skel_of: impl FnMut(&SkinCandidate) -> f64,
) -> Vec<Scored> {
    if k == 0 {
        return Vec::new();
    }
    let mut order: Vec<(usize, f64)> = q.iter().map(s_align).enumerate().collect();
    order.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut best: Vec<Scored> = Vec::with_capacity(k + 1);
    for (index, align) in order {
        if best.len() >= k && best[k - 1].score > align {
            break;
        }
        let skel = s_skel_of(&q[index]);
        let scored = Scored {
            candidate: q[index],
            index,
            s_align: align,
            s_skel: skel,
            score: align * skel,
        };
        let at = best.partition_point(|b| {
            b.score
                .total_cmp(&scored.score)
                .then(scored.index.cmp(&b.index))
                .is_gt()
        });
        best.insert(at, scored);
        best.truncate(k);
    }
    best
}
