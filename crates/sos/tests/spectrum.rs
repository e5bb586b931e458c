//! SOS on hand-checkable masks (docs/DESIGN.md 3): every expectation is a closed form or an
//! independent direct DFT.

use me_sos::pano::PanoRect;
use me_sos::{scene_object_spectrum, Sos, SosConfig, SosExtractor, ViewBox};
use std::f64::consts::PI;

/// A small config so a direct O(N^4) DFT stays cheap: 64 x 16 cells, eta 8, 3 categories.
fn small() -> SosConfig {
    SosConfig {
        pano_width: 64,
        pano_height: 16,
        downsample: 1,
        eta: 8,
        categories: vec![3, 5, 11],
        ..SosConfig::default()
    }
}

fn rect(u0: f64, u1: f64, r0: f64, r1: f64) -> PanoRect {
    PanoRect { u0, u1, r0, r1 }
}

/// The spec computed the slow way: rasterise, direct 2D DFT, log-magnitude, vertical mean.
fn direct(cells: &[(usize, usize)], w: usize, h: usize, eta: usize) -> Vec<f64> {
    let mut m = vec![vec![0.0; w]; h];
    for &(r, c) in cells {
        m[r][c] = 1.0;
    }
    let norm = (1.0 + (w * h) as f64).ln();
    (0..eta)
        .map(|ku| {
            let mut acc = 0.0;
            for kv in 0..h {
                let (mut re, mut im) = (0.0, 0.0);
                for (r, row) in m.iter().enumerate() {
                    for (c, &x) in row.iter().enumerate() {
                        if x != 0.0 {
                            let a = -2.0 * PI * (kv * r) as f64 / h as f64
                                - 2.0 * PI * (ku * c) as f64 / w as f64;
                            re += a.cos();
                            im += a.sin();
                        }
                    }
                }
                acc += (1.0 + (re * re + im * im).sqrt()).ln();
            }
            acc / h as f64 / norm
        })
        .collect()
}

fn close_row(got: &[f32], want: &[f64]) {
    assert_eq!(got.len(), want.len());
    for (j, (&g, &w)) in got.iter().zip(want).enumerate() {
        assert!((g as f64 - w).abs() < 1e-5, "column {j}: {g} != {w}");
    }
}

fn one_row(ex: &mut SosExtractor, row: usize, rects: Vec<PanoRect>) -> Sos {
    let mut all = vec![Vec::new(); 3];
    all[row] = rects;
    ex.from_rects(&all)
}

#[test]
fn empty_mask_is_all_zero() {
    let (sos, skipped) = scene_object_spectrum(&[], &small()).unwrap();
    assert_eq!((sos.rows, sos.eta), (3, 8));
    assert!(sos.data.iter().all(|&v| v == 0.0));
    assert_eq!(skipped.total(), 0);
    assert!(sos.present().is_empty());
}

#[test]
fn full_mask_is_one_over_h_at_dc_and_zero_elsewhere() {
    // FFT of all ones: W*H at (0, 0), 0 elsewhere -> column 0 = ln(1+WH)/H / ln(1+WH) = 1/H.
    let mut ex = SosExtractor::new(&small()).unwrap();
    let sos = one_row(&mut ex, 1, vec![rect(0.0, 64.0, 0.0, 16.0)]);
    let r = sos.row(1);
    assert!((r[0] as f64 - 1.0 / 16.0).abs() < 1e-6, "{}", r[0]);
    assert!(r[1..].iter().all(|&v| v.abs() < 1e-6), "{r:?}");
    assert!(sos.row(0).iter().chain(sos.row(2)).all(|&v| v == 0.0));
    assert_eq!(sos.present(), vec![1]);
}

/// |D_n(k)| = |sin(pi n k / N) / sin(pi k / N)|, the DFT magnitude of n ones in N (n at k=0).
fn dirichlet(n: usize, k: usize, big_n: usize) -> f64 {
    if k.is_multiple_of(big_n) {
        return n as f64;
    }
    let x = PI * k as f64 / big_n as f64;
    ((n as f64 * x).sin() / x.sin()).abs()
}

#[test]
fn single_box_matches_the_closed_form() {
    // 5 columns x 3 rows: |F(kv, ku)| = |D_3(kv)| |D_5(ku)|.
    let mut ex = SosExtractor::new(&small()).unwrap();
    let sos = one_row(&mut ex, 0, vec![rect(10.0, 15.0, 4.0, 7.0)]);
    let norm = (1.0 + 64.0 * 16.0f64).ln();
    let want: Vec<f64> = (0..8)
        .map(|ku| {
            (0..16)
                .map(|kv| (1.0 + dirichlet(3, kv, 16) * dirichlet(5, ku, 64)).ln())
                .sum::<f64>()
                / 16.0
                / norm
        })
        .collect();
    close_row(sos.row(0), &want);
}

#[test]
fn a_box_wrapping_at_heading_zero_equals_the_same_box_elsewhere() {
    let mut ex = SosExtractor::new(&small()).unwrap();
    let wrapped = one_row(&mut ex, 2, vec![rect(-3.0, 4.0, 2.0, 9.0)]);
    let inside = one_row(&mut ex, 2, vec![rect(30.0, 37.0, 2.0, 9.0)]);
    close_row(
        wrapped.row(2),
        &inside.row(2).iter().map(|&v| v as f64).collect::<Vec<_>>(),
    );
    // And both match the direct DFT of the wrapped cells.
    let cells: Vec<(usize, usize)> = (2..9)
        .flat_map(|r| (-3i64..4).map(move |c| (r, c.rem_euclid(64) as usize)))
        .collect();
    close_row(wrapped.row(2), &direct(&cells, 64, 16, 8));
}

#[test]
fn two_boxes_of_one_category_are_their_union() {
    // Overlapping boxes: the mask is the union (a cell counts once), checked by direct DFT.
    let mut ex = SosExtractor::new(&small()).unwrap();
    let sos = one_row(
        &mut ex,
        0,
        vec![rect(5.0, 12.0, 1.0, 6.0), rect(9.5, 20.2, 4.0, 10.0)],
    );
    let mut cells = Vec::new();
    for r in 0..16 {
        for c in 0..64 {
            let a = (1..6).contains(&r) && (5..12).contains(&c);
            let b = (4..10).contains(&r) && (9..21).contains(&c);
            if a || b {
                cells.push((r, c));
            }
        }
    }
    close_row(sos.row(0), &direct(&cells, 64, 16, 8));
}

#[test]
fn every_entry_lies_in_zero_one_and_the_dc_grows_with_area() {
    let mut ex = SosExtractor::new(&small()).unwrap();
    let a = one_row(&mut ex, 0, vec![rect(0.0, 4.0, 0.0, 4.0)]);
    let b = one_row(&mut ex, 0, vec![rect(0.0, 16.0, 0.0, 8.0)]);
    assert!(a
        .data
        .iter()
        .chain(&b.data)
        .all(|&v| (0.0..=1.0).contains(&v)));
    assert!(b.row(0)[0] > a.row(0)[0]);
}

#[test]
fn view_boxes_go_through_the_camera_model_and_bad_ones_are_counted() {
    let config = SosConfig::default();
    let good = ViewBox {
        category: 3,
        view: 13,
        bbox: [100.0, 200.0, 80.0, 120.0],
    };
    let bad = [
        ViewBox {
            bbox: [f64::NAN, 0.0, 5.0, 5.0],
            ..good
        },
        ViewBox {
            bbox: [0.0, 0.0, -5.0, 5.0],
            ..good
        },
        ViewBox {
            bbox: [900.0, 0.0, 5.0, 5.0],
            ..good
        },
        ViewBox { view: 40, ..good },
        ViewBox {
            category: 0,
            ..good
        },
    ];
    let (alone, s0) = scene_object_spectrum(&[good], &config).unwrap();
    let mut all = vec![good];
    all.extend(bad);
    let (with_bad, s1) = scene_object_spectrum(&all, &config).unwrap();
    assert_eq!(s0.total(), 0);
    assert_eq!(
        (
            s1.not_finite,
            s1.not_positive,
            s1.outside_image,
            s1.bad_view,
            s1.unknown_category
        ),
        (1, 1, 1, 1, 1)
    );
    assert_eq!(alone, with_bad, "skipped boxes change nothing");
    assert_eq!(alone.present(), vec![2], "chair (mpcat40 3) is row 2");
    assert_eq!((alone.rows, alone.eta), (40, 32));
}

#[test]
fn rotating_the_panorama_changes_nothing() {
    // The same box seen in view 13 and view 17 (four headings later): only the phase moves.
    let config = SosConfig::default();
    let b = |view| ViewBox {
        category: 5,
        view,
        bbox: [200.0, 100.0, 150.0, 200.0],
    };
    let (a, _) = scene_object_spectrum(&[b(13)], &config).unwrap();
    let (c, _) = scene_object_spectrum(&[b(17)], &config).unwrap();
    // Columns are fractional, so cell boundaries can differ by one: tolerance, not equality.
    for (x, y) in a.data.iter().zip(&c.data) {
        assert!((x - y).abs() < 0.02, "{x} vs {y}");
    }
}

#[test]
fn an_invalid_config_is_an_error_not_a_panic() {
    let bad = SosConfig {
        downsample: 0,
        ..small()
    };
    let e = SosExtractor::new(&bad).err().expect("rejected");
    assert!(e.to_string().contains("downsample"), "{e}");
    assert!(scene_object_spectrum(&[], &bad).is_err());
}
