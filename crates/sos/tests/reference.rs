//! Reference SOS (docs/DESIGN.md 3.5): medians, the FFT form, the paper's sinc form, and that the
//! two rank categories alike.

use me_sos::pano::PanoRect;
use me_sos::reference::{CategoryStats, StatsBuilder};
use me_sos::stats::spearman;
use me_sos::{reference_sos, ReferenceKind, SosConfig, SosExtractor, SosStats};

fn stats() -> SosStats {
    // Widths / heights in full-resolution panorama pixels; categories 1..=12.
    SosStats {
        source: "test".into(),
        categories: (1..=12u8)
            .map(|k| CategoryStats {
                category: k,
                boxes: 10,
                median_width: 20.0 + 25.0 * k as f64,
                median_height: 30.0 + 10.0 * k as f64,
                median_distance: Some(3.0),
            })
            .collect(),
    }
}

#[test]
fn medians_are_taken_in_full_resolution_pixels() {
    let mut b = StatsBuilder::default();
    // At a 512-wide mask one cell is 4 full-resolution pixels.
    for (w, h) in [(1.0, 2.0), (3.0, 4.0), (10.0, 1.0)] {
        let r = PanoRect {
            u0: 5.0,
            u1: 5.0 + w,
            r0: 0.0,
            r1: h,
        };
        b.add(3, &r, 512, Some(w));
    }
    b.add(
        0,
        &PanoRect {
            u0: 0.0,
            u1: 9.0,
            r0: 0.0,
            r1: 9.0,
        },
        512,
        None,
    );
    let s = b.merge(StatsBuilder::default()).finish("unit");
    assert_eq!(s.categories.len(), 1, "category 0 (unknown) is not counted");
    let c = s.get(3).unwrap();
    assert_eq!((c.boxes, c.median_width, c.median_height), (3, 12.0, 8.0));
    assert_eq!(c.median_distance, Some(3.0));
    let back = SosStats::from_json(&s.to_json()).unwrap();
    assert_eq!(back, s);
    assert!(SosStats::from_json(r#"{"source": "x", "categories": [], "extra": 1}"#).is_err());
}

#[test]
fn fft_reference_is_one_median_box_alone_in_its_row() {
    let config = SosConfig::default();
    let mut ex = SosExtractor::new(&config).unwrap();
    let st = stats();
    let r = reference_sos(4, &st, ReferenceKind::Fft, &mut ex).unwrap();
    assert_eq!(r.present(), vec![3]);
    // Same as placing the median box anywhere: a shift changes only the phase.
    let c = st.get(4).unwrap();
    let (w, h) = (c.median_width / 4.0, c.median_height / 4.0);
    let mut rects = vec![Vec::new(); 40];
    rects[3].push(PanoRect {
        u0: 100.0,
        u1: 100.0 + w,
        r0: 20.0,
        r1: 20.0 + h,
    });
    let shifted = ex.from_rects(&rects);
    for (a, b) in r.data.iter().zip(&shifted.data) {
        assert!((a - b).abs() < 1e-5);
    }
    assert!(
        reference_sos(30, &st, ReferenceKind::Fft, &mut ex).is_none(),
        "no stats"
    );
}

#[test]
fn sinc_reference_is_the_closed_form() {
    let config = SosConfig::default();
    let mut ex = SosExtractor::new(&config).unwrap();
    let st = stats();
    let r = reference_sos(2, &st, ReferenceKind::Sinc, &mut ex).unwrap();
    let lambda = st.get(2).unwrap().median_width / 2048.0;
    let row = r.row(1);
    // j = eta/2 = 16 is sinc(0) = 1; other even j are zeros of sinc.
    assert!((row[16] as f64 - lambda).abs() < 1e-7);
    assert!(row[14].abs() < 1e-7 && row[18].abs() < 1e-7);
    let x: f64 = 17.0 / 2.0 - 8.0;
    let want = lambda * (std::f64::consts::PI * x).sin() / (std::f64::consts::PI * x);
    assert!((row[17] as f64 - want).abs() < 1e-7);
    assert_eq!(r.present(), vec![1]);
}

/// Scenes of boxes at their category's median size, some categories absent, some seen up to
/// three times; the cosine similarity of each scene to each category's reference, both forms.
fn similarities() -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let config = SosConfig::default();
    let mut ex = SosExtractor::new(&config).unwrap();
    let st = stats();
    let refs = |kind, ex: &mut SosExtractor| -> Vec<_> {
        (1..=12u8)
            .map(|k| reference_sos(k, &st, kind, ex).unwrap())
            .collect()
    };
    let (fft, sinc) = (
        refs(ReferenceKind::Fft, &mut ex),
        refs(ReferenceKind::Sinc, &mut ex),
    );
    let cos = |a: &[f32], b: &[f32]| {
        let d: f64 = a.iter().zip(b).map(|(&x, &y)| x as f64 * y as f64).sum();
        let n = |v: &[f32]| v.iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt();
        if n(a) == 0.0 || n(b) == 0.0 {
            0.0
        } else {
            d / (n(a) * n(b))
        }
    };
    let (mut by_fft, mut by_sinc) = (Vec::new(), Vec::new());
    for scene in 0..24u64 {
        let mut rects = vec![Vec::new(); 40];
        for k in 1..=12u64 {
            let copies = (scene * 7 + k * 3 + scene / 4) % 4;
            let c = st.get(k as u8).unwrap();
            for i in 0..copies {
                let u0 = ((scene * 31 + k * 17 + i * 101) % 500) as f64;
                let r0 = ((scene + k + i * 5) % 80) as f64;
                rects[k as usize - 1].push(PanoRect {
                    u0,
                    u1: u0 + c.median_width / 4.0,
                    r0,
                    r1: r0 + c.median_height / 4.0,
                });
            }
        }
        let s = ex.from_rects(&rects);
        by_fft.push(fft.iter().map(|r| cos(&r.data, &s.data)).collect());
        by_sinc.push(sinc.iter().map(|r| cos(&r.data, &s.data)).collect());
    }
    (by_fft, by_sinc)
}

/// What the local-goal search asks of a reference: for one object token, which viewpoint
/// matches it best. Both forms must rank the scenes alike for every category.
#[test]
fn both_reference_forms_rank_viewpoints_alike() {
    let (fft, sinc) = similarities();
    for k in 0..12 {
        let a: Vec<f64> = fft.iter().map(|s| s[k]).collect();
        let b: Vec<f64> = sinc.iter().map(|s| s[k]).collect();
        let rho = spearman(&a, &b);
        eprintln!("category {}: Spearman over scenes {rho:.3}", k + 1);
        assert!(rho > 0.8, "category {}: rho {rho}", k + 1);
    }
}

/// Across categories within one scene both forms put every present category above every
/// absent one. (The order among present categories is not stable between the forms — the
/// sinc row is not the spectrum of a box — which is why the FFT form is the default.)
#[test]
fn both_reference_forms_separate_present_from_absent_categories() {
    let (fft, sinc) = similarities();
    for (a, b) in fft.iter().zip(&sinc) {
        for v in [a, b] {
            let present_min = v
                .iter()
                .copied()
                .filter(|&x| x > 0.0)
                .fold(f64::MAX, f64::min);
            let absent: Vec<f64> = v.iter().copied().filter(|&x| x <= 0.0).collect();
            assert!(absent.iter().all(|&x| x < present_min));
        }
        let pa: Vec<bool> = a.iter().map(|&x| x > 0.0).collect();
        let pb: Vec<bool> = b.iter().map(|&x| x > 0.0).collect();
        assert_eq!(pa, pb);
        eprintln!(
            "within-scene Spearman over categories: {:.3}",
            spearman(a, b)
        );
    }
}
