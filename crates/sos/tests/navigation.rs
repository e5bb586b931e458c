//! Eq. (1) on hand-computed cases and on the toy example of Fig. 5.

use me_sos::navigation::similarity_matrix;
use me_sos::{navigation_score, Sos};

fn v(data: &[f32]) -> Sos {
    Sos {
        rows: data.len(),
        eta: 1,
        data: data.to_vec(),
    }
}

#[test]
fn hand_computed_two_by_two() {
    // d1 = (1, 0), d2 = (0, 1); mean d = (.5, .5); s1 = (1, 0), s2 = (1, 1); mean s = (1, .5).
    // cos: (d1,s1) = 1, (d1,s2) = 1/sqrt2, (d2,s1) = 0, (d2,s2) = 1/sqrt2.
    // centred: d1' = (.5, -.5), d2' = (-.5, .5), s1' = (0, -.5), s2' = (0, .5).
    // cov: d1'.s1' = .25, d1'.s2' = -.25, d2'.s1' = -.25, d2'.s2' = .25.
    // num = 1 * .25 + (1/sqrt2)(-.25) + 0 + (1/sqrt2)(.25) = .25.
    // den = sqrt(2/2 * (.5 + .5) * (.25 + .25)) = sqrt(.5).
    let d = [v(&[1.0, 0.0]), v(&[0.0, 1.0])];
    let s = [v(&[1.0, 0.0]), v(&[1.0, 1.0])];
    let got = navigation_score(&d, &s) as f64;
    let want = 0.25 / 0.5f64.sqrt();
    assert!((got - want).abs() < 1e-6, "{got} vs {want}");
}

#[test]
fn a_perfect_match_scores_one() {
    // Orthonormal tokens seen one per node: cos = 1 on the diagonal, 0 elsewhere;
    // with B = t' = n the score is the correlation, 1.
    let d: Vec<Sos> = (0..3)
        .map(|i| {
            let mut x = vec![0.0; 3];
            x[i] = 1.0;
            v(&x)
        })
        .collect();
    let got = navigation_score(&d, &d);
    assert!((got - 1.0).abs() < 1e-6, "{got}");
}

#[test]
fn degenerate_inputs_score_zero() {
    let d = [v(&[1.0, 0.0])];
    let s = [v(&[1.0, 0.0]), v(&[0.0, 1.0])];
    assert_eq!(navigation_score(&d, &s), 0.0, "one token has no spread");
    assert_eq!(navigation_score(&[], &s), 0.0, "no object words");
    assert_eq!(navigation_score(&s, &[]), 0.0);
    assert_eq!(navigation_score(&s, &s[..1]), 0.0, "one node has no spread");
    let empty = [v(&[0.0, 0.0]), v(&[0.0, 0.0])];
    assert_eq!(navigation_score(&s, &empty), 0.0, "nodes without objects");
}

/// Fig. 5: W = [sculpture, door, bed]; T1 = (v1, v2, A) ends where the bed is, T2 =
/// (v1, v2, B) turns away into a corridor with another door. Rows: sculpture, door, bed;
/// the SOS of a node holds what it sees.
#[test]
fn toy_example_prefers_the_trajectory_that_follows_the_tokens() {
    let tok = |i: usize| {
        let mut x = vec![0.0; 3];
        x[i] = 1.0;
        v(&x)
    };
    let w = [tok(0), tok(1), tok(2)];
    let v1 = v(&[0.9, 0.2, 0.0]); // the sculpture, a door far away
    let v2 = v(&[0.2, 0.9, 0.1]); // at the door, the bed barely visible
    let a = v(&[0.0, 0.2, 0.9]); // inside the bedroom
    let b = v(&[0.1, 0.8, 0.0]); // back in the corridor, another door
    let t1 = [v1.clone(), v2.clone(), a];
    let t2 = [v1, v2, b];
    let (s1, s2) = (navigation_score(&w, &t1), navigation_score(&w, &t2));
    assert!(s1 > s2, "S_nav(T1) = {s1} should beat S_nav(T2) = {s2}");
    // T1's similarity matrix is monotonic: each node's best token comes after the last's.
    let m = similarity_matrix(&w, &t1);
    let best: Vec<usize> = m
        .iter()
        .map(|r| (0..3).max_by(|&i, &j| r[i].total_cmp(&r[j])).unwrap())
        .collect();
    assert_eq!(best, vec![0, 1, 2]);
}

#[test]
fn the_score_ignores_node_order_like_the_equation() {
    let w = [
        v(&[1.0, 0.0, 0.0]),
        v(&[0.0, 1.0, 0.0]),
        v(&[0.0, 0.0, 1.0]),
    ];
    let t = [
        v(&[0.9, 0.1, 0.0]),
        v(&[0.1, 0.7, 0.3]),
        v(&[0.0, 0.1, 0.8]),
    ];
    let rev = [t[2].clone(), t[1].clone(), t[0].clone()];
    assert!((navigation_score(&w, &t) - navigation_score(&w, &rev)).abs() < 1e-6);
}

#[test]
fn the_ordered_score_follows_the_token_order() {
    use me_sos::ordered_navigation_score as ordered;
    let a = v(&[1.0, 0.0]);
    let b = v(&[0.0, 1.0]);
    let none = v(&[0.0, 0.0]);
    let refs = [a.clone(), b.clone()];
    // In order: each token at its own node, mean cosine 1.
    assert_eq!(ordered(&refs, &[a.clone(), b.clone()]), 1.0);
    // Reversed: a matching in order keeps one of the two (a at node 1 and b after it, at a
    // node that shows nothing of b; or b at node 0 with a at node 0): (1 + 0) / 2.
    assert_eq!(ordered(&refs, &[b.clone(), a.clone()]), 0.5);
    // Eq. (1) cannot tell the two orders apart.
    assert_eq!(
        navigation_score(&refs, &[a.clone(), b.clone()]),
        navigation_score(&refs, &[b.clone(), a.clone()])
    );
    // A node between them that matches nothing costs nothing.
    assert_eq!(ordered(&refs, &[a.clone(), none.clone(), b.clone()]), 1.0);
    // A prefix that stops before b loses b's share.
    assert_eq!(ordered(&refs, std::slice::from_ref(&a)), 0.5);
    assert_eq!(ordered(&[], &[a]), 0.0);
}
