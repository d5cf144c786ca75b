//! Content comparison of real messages: the envelope never matters, the first difference is
//! named by its JSON path.

mod common;

use common::*;
use same_recordings::*;
use same_schemas::AnyMessage;
use serde_json::json;

#[test]
fn envelopes_do_not_count() {
    let a: AnyMessage = anatomy(envelope("s1", 1, 10)).into();
    let b: AnyMessage = anatomy(envelope("s9", 2, 99)).into();
    let c = compare_content(&a, &b, Tolerance::Exact);
    assert_eq!(c.mode, Tolerance::Exact);
    assert!(c.is_equal(), "{:?}", c.difference);
}

#[test]
fn names_the_first_content_difference() {
    let a = probe_init(envelope("s1", 1, 10));
    let mut b = a.clone();
    b.targets[0].p_tar[2] += 1e-9;
    b.targets[0].candidates[1].tilt_rad = 0.5;
    let exact = compare_content(&a, &b, Tolerance::Exact);
    let d = exact.difference.unwrap();
    // Sorted keys: `candidates` comes before `p_tar`.
    assert_eq!(d.path, "$.targets[0].candidates[1].tilt_rad");
    assert_eq!((d.left, d.right), (Some(json!(0.0)), Some(json!(0.5))));

    b.targets[0].candidates[1].tilt_rad = 0.0;
    let exact = compare_content(&a, &b, Tolerance::Exact);
    assert_eq!(exact.difference.unwrap().path, "$.targets[0].p_tar[2]");
    let loose = compare_content(&a, &b, Tolerance::float(1e-6, 0.0).unwrap());
    assert_eq!(
        loose.mode,
        Tolerance::Float {
            abs: 1e-6,
            rel: 0.0
        }
    );
    assert!(loose.is_equal());
}

#[test]
fn different_kinds_differ_at_the_root_members() {
    let a: AnyMessage = command(envelope("s1", 1, 10)).into();
    let b: AnyMessage = status(envelope("s1", 1, 10)).into();
    let d = compare_content(&a, &b, Tolerance::Exact)
        .difference
        .unwrap();
    assert_eq!(d.path, "$.action");
    assert_eq!(d.right, None);
}
